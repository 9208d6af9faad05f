//! The plots' series as egui_plot items: which series a column draws, their names and
//! colours, the y range that frames them, and a line item that keeps its tessellated
//! mesh while neither its points nor the plot's transform change.

use std::cell::RefCell;
use std::sync::Arc;

use eframe::egui;
use eframe::egui::epaint::{Mesh, Shape, TessellationOptions, Tessellator};
use egui_plot::{
    ClosestElem, HLine, Line, LineStyle, PlotBounds, PlotGeometry, PlotItem, PlotItemBase,
    PlotPoint, PlotTransform,
};

use super::Quantity;
use crate::app::render::palette::{
    PLOT_AXIS_COLORS, PLOT_KAPPA_COLORS, PLOT_MARGIN, PLOT_THETA, PLOT_THRESHOLD,
};
use crate::session::history::Series;

/// How one series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Style {
    pub name: &'static str,
    pub color: egui::Color32,
    pub width: f32,
}

const E: [&str; 3] = ["e_x", "e_y", "e_z"];
const K: [&str; 3] = ["κ_x", "κ_y", "κ_z"];

/// The series a column draws with their styles, in drawing order (κ̄ under the errors
/// it overlaps).
pub(super) fn series_of(q: Quantity) -> Vec<(Series, Style)> {
    let vector =
        |f: fn(usize) -> Series, names: [&'static str; 3], colors: [egui::Color32; 3], width| {
            (0..3)
                .map(move |i| {
                    (
                        f(i),
                        Style {
                            name: names[i],
                            color: colors[i],
                            width,
                        },
                    )
                })
                .collect::<Vec<_>>()
        };
    match q {
        Quantity::Tracking => vector(Series::Track, E, PLOT_AXIS_COLORS, 1.5),
        Quantity::MasterSlave => vector(Series::MasterSlave, E, PLOT_AXIS_COLORS, 1.5),
        // κ̄ wide and translucent underneath: where the discarded part lies along κ
        // (IOM) the error line runs inside it. (A dashed line would cost a shape per
        // dash, thousands per frame.)
        Quantity::Bias => [
            vector(Series::KappaBar, K, PLOT_KAPPA_COLORS, 5.0),
            vector(Series::Bias, E, PLOT_AXIS_COLORS, 1.5),
        ]
        .concat(),
        Quantity::Theta => vec![
            (
                Series::ThetaMin,
                Style {
                    name: "θ_min",
                    color: PLOT_THETA,
                    width: 1.5,
                },
            ),
            (
                Series::Margin,
                Style {
                    name: "margin",
                    color: PLOT_MARGIN,
                    width: 1.5,
                },
            ),
        ],
    }
}

/// The warning threshold under the margin line (drawn only where there is a margin).
pub(super) fn threshold(warn_below: f64) -> HLine {
    HLine::new("warn below", warn_below)
        .color(PLOT_THRESHOLD)
        .style(LineStyle::Dashed { length: 4.0 })
}

/// The y range of the lines, with a floor on the span so that an identically-zero
/// quantity (DMM's log(R_m^T R_sd), rounding noise of 1e-16) is drawn flat instead of
/// blown up, while IOM's ~1e-3 rad tracking error keeps its shape (as the headless
/// figures do).
pub(super) fn y_range<'a>(lines: impl IntoIterator<Item = &'a [PlotPoint]>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for pts in lines {
        for p in pts {
            lo = lo.min(p.y);
            hi = hi.max(p.y);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (-0.01, 0.01);
    }
    let span = (hi - lo).max(2e-3);
    let mid = 0.5 * (hi + lo);
    (mid - 0.55 * span, mid + 0.55 * span)
}

/// What a tessellated line depends on besides its points.
#[derive(Debug, Clone, Copy, PartialEq)]
struct MeshKey {
    frame: egui::Rect,
    bounds: PlotBounds,
    highlight: bool,
    pixels_per_point: f32,
}

/// The last tessellation of one line (emptied when its points change).
#[derive(Debug, Default)]
pub(super) struct MeshSlot(Option<(MeshKey, Arc<Mesh>)>);

impl MeshSlot {
    /// Forget the mesh (the points changed).
    pub fn clear(&mut self) {
        self.0 = None;
    }
}

/// An egui_plot [`Line`] over borrowed points that hands egui the mesh it tessellated
/// last time while the plot's transform, the highlight and the scale are unchanged: a
/// paused or idle plot costs a copy of its vertices instead of a tessellation. The mesh
/// comes from egui's own tessellator with the context's options, so it is the one egui
/// would have made.
pub(super) struct CachedLine<'a> {
    line: Line<'a>,
    slot: &'a RefCell<MeshSlot>,
    options: TessellationOptions,
    pixels_per_point: f32,
}

impl<'a> CachedLine<'a> {
    /// The line `pts` in `style`, its mesh kept in `slot`.
    pub fn new(
        ctx: &egui::Context,
        style: Style,
        pts: &'a [PlotPoint],
        slot: &'a RefCell<MeshSlot>,
    ) -> Self {
        Self {
            line: Line::new(style.name, pts)
                .color(style.color)
                .width(style.width),
            slot,
            options: ctx.tessellation_options(|o| *o),
            pixels_per_point: ctx.pixels_per_point(),
        }
    }
}

impl PlotItem for CachedLine<'_> {
    fn shapes(&self, ui: &egui::Ui, transform: &PlotTransform, shapes: &mut Vec<Shape>) {
        let key = MeshKey {
            frame: *transform.frame(),
            bounds: *transform.bounds(),
            highlight: self.highlighted(),
            pixels_per_point: self.pixels_per_point,
        };
        if let Some((k, mesh)) = &self.slot.borrow().0
            && *k == key
        {
            shapes.push(Shape::Mesh(mesh.clone()));
            return;
        }
        let mut own = Vec::new();
        PlotItem::shapes(&self.line, ui, transform, &mut own);
        // Line paths only: no text, so no font texture size or prepared discs needed.
        let mut tess = Tessellator::new(self.pixels_per_point, self.options, [1, 1], Vec::new());
        let mut mesh = Mesh::default();
        for s in own {
            tess.tessellate_shape(s, &mut mesh);
        }
        let mesh = Arc::new(mesh);
        self.slot.borrow_mut().0 = Some((key, mesh.clone()));
        shapes.push(Shape::Mesh(mesh));
    }

    fn initialize(&mut self, x_range: std::ops::RangeInclusive<f64>) {
        PlotItem::initialize(&mut self.line, x_range);
    }

    fn color(&self) -> egui::Color32 {
        PlotItem::color(&self.line)
    }

    fn geometry(&self) -> PlotGeometry<'_> {
        PlotItem::geometry(&self.line)
    }

    fn bounds(&self) -> PlotBounds {
        PlotItem::bounds(&self.line)
    }

    fn base(&self) -> &PlotItemBase {
        self.line.base()
    }

    fn base_mut(&mut self) -> &mut PlotItemBase {
        self.line.base_mut()
    }

    fn find_closest(&self, point: egui::Pos2, transform: &PlotTransform) -> Option<ClosestElem> {
        PlotItem::find_closest(&self.line, point, transform)
    }
}
