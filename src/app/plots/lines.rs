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

/// The last tessellation of one line and what it was made for (`None` once its points
/// changed). The mesh itself stays after that: once egui has let go of it, the next
/// tessellation reuses its buffers, so a plot that follows a running session does not
/// allocate (and have the kernel zero) fresh vertex memory every frame.
#[derive(Debug, Default)]
pub(super) struct MeshSlot {
    key: Option<MeshKey>,
    mesh: Option<Arc<Mesh>>,
}

impl MeshSlot {
    /// Forget what the mesh was made for (the points changed).
    pub fn clear(&mut self) {
        self.key = None;
    }

    /// An empty mesh, with the old one's buffers where no one else holds it.
    fn recycled(&mut self) -> Mesh {
        let mut mesh = self
            .mesh
            .take()
            .and_then(|m| Arc::try_unwrap(m).ok())
            .unwrap_or_default();
        mesh.clear();
        mesh
    }
}

/// The time columns a line's points were decimated onto (see
/// [`crate::session::history::Window::columns_into`]): column c is
/// [t0 + c·dt, t0 + (c + 1)·dt).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Columns {
    pub t0: f64,
    pub dt: f64,
    pub count: usize,
}

impl Columns {
    /// The column of time `t` (clamped into the columns).
    fn of(&self, t: f64) -> usize {
        let c = ((t - self.t0) / self.dt).floor();
        if c > 0.0 {
            (c as usize).min(self.count - 1)
        } else {
            0
        }
    }
}

/// An egui_plot [`Line`] over borrowed points that hands egui the mesh it tessellated
/// last time while the plot's transform, the highlight and the scale are unchanged: a
/// paused or idle plot costs a copy of its vertices instead of a tessellation.
///
/// A line decimated onto pixel columns with a value in every column between its first
/// and last (the usual case: more samples than columns) is drawn as its envelope, a band
/// from each column's smallest to its largest value (joined to the column before),
/// thickened by the line's width and feathered like egui's own lines: what a polyline
/// through the same min/max points covers, in four vertices per column instead of
/// egui's path tessellation of two points per column, so a plot that follows a running
/// session re-draws its lines every frame cheaply. Sparser lines (zoomed in past the
/// samples, gaps) take egui's tessellator with the context's options.
pub(super) struct CachedLine<'a> {
    line: Line<'a>,
    pts: &'a [PlotPoint],
    columns: Option<Columns>,
    color: egui::Color32,
    width: f32,
    slot: &'a RefCell<MeshSlot>,
    options: TessellationOptions,
    pixels_per_point: f32,
}

/// [`envelope_into`] a new mesh, `None` where there is no envelope.
#[cfg(test)]
pub(super) fn envelope_mesh(
    pts: &[PlotPoint],
    cols: &Columns,
    transform: &PlotTransform,
    width: f32,
    feather: f32,
    color: egui::Color32,
) -> Option<Mesh> {
    let mut mesh = Mesh::default();
    envelope_into(&mut mesh, pts, cols, transform, width, feather, color).then_some(mesh)
}

/// Append to `mesh` the envelope band of `pts` over `cols` in `transform`'s screen space;
/// `false` (and `mesh` in an unspecified state) where a column between the first and the
/// last one has no value or a value is not finite (then the polyline is drawn). `width`
/// is the line's width and `feather` the anti-aliasing fringe, points.
fn envelope_into(
    mesh: &mut Mesh,
    pts: &[PlotPoint],
    cols: &Columns,
    transform: &PlotTransform,
    width: f32,
    feather: f32,
    color: egui::Color32,
) -> bool {
    if pts.len() < 2 || cols.count < 2 || cols.dt.is_nan() || cols.dt <= 0.0 {
        return false;
    }
    let base = mesh.vertices.len() as u32;
    let mut n_cols = 0u32;
    // egui's own line widths: a core of width − feather, faded out over the feather on
    // each side (so the line covers its width on average); a line thinner than the
    // feather is all fringe, its colour thinned in proportion.
    let (inner, outer, color) = if width > feather {
        (0.5 * (width - feather), 0.5 * (width + feather), color)
    } else {
        (
            0.0,
            feather,
            color.gamma_multiply(width / feather.max(f32::MIN_POSITIVE)),
        )
    };
    // The band's screen y range per column: (top, bottom), top < bottom on screen.
    let mut push = |mesh: &mut Mesh, c: usize, lo: f64, hi: f64| {
        let x = transform.position_from_point_x(cols.t0 + (c as f64 + 0.5) * cols.dt);
        let (ya, yb) = (
            transform.position_from_point_y(hi),
            transform.position_from_point_y(lo),
        );
        let (top, bottom) = (ya.min(yb), ya.max(yb));
        for (y, col) in [
            (top - outer, egui::Color32::TRANSPARENT),
            (top - inner, color),
            (bottom + inner, color),
            (bottom + outer, egui::Color32::TRANSPARENT),
        ] {
            mesh.colored_vertex(egui::pos2(x, y), col);
        }
        n_cols += 1;
    };
    mesh.reserve_vertices(4 * cols.count);
    mesh.reserve_triangles(6 * cols.count);
    let mut i = 0;
    let mut prev: Option<(usize, f64)> = None;
    if !pts.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
        return false;
    }
    while i < pts.len() {
        let c = cols.of(pts[i].x);
        let (mut lo, mut hi, mut last) = (pts[i].y, pts[i].y, pts[i].y);
        let mut j = i + 1;
        while j < pts.len() && cols.of(pts[j].x) == c {
            lo = lo.min(pts[j].y);
            hi = hi.max(pts[j].y);
            last = pts[j].y;
            j += 1;
        }
        if let Some((pc, pv)) = prev {
            if c != pc + 1 {
                return false;
            }
            lo = lo.min(pv);
            hi = hi.max(pv);
        }
        push(mesh, c, lo, hi);
        prev = Some((c, last));
        i = j;
    }
    // Three quads between consecutive columns: fringe, core, fringe.
    for k in 1..n_cols {
        let (a, b) = (base + 4 * (k - 1), base + 4 * k);
        for r in 0..3 {
            mesh.add_triangle(a + r, a + r + 1, b + r);
            mesh.add_triangle(a + r + 1, b + r + 1, b + r);
        }
    }
    true
}

impl<'a> CachedLine<'a> {
    /// The line `pts` in `style`, its mesh kept in `slot`.
    pub fn new(
        ctx: &egui::Context,
        style: Style,
        pts: &'a [PlotPoint],
        columns: Option<Columns>,
        slot: &'a RefCell<MeshSlot>,
    ) -> Self {
        Self {
            line: Line::new(style.name, pts)
                .color(style.color)
                .width(style.width),
            pts,
            columns,
            color: style.color,
            width: style.width,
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
        {
            let slot = self.slot.borrow();
            if let (Some(k), Some(mesh)) = (&slot.key, &slot.mesh)
                && *k == key
            {
                shapes.push(Shape::Mesh(mesh.clone()));
                return;
            }
        }
        let mut mesh = self.slot.borrow_mut().recycled();
        // A highlighted line (legend hover) is drawn twice as wide, as egui_plot does.
        let width = if key.highlight {
            2.0 * self.width
        } else {
            self.width
        };
        let feather = if self.options.feathering {
            self.options.feathering_size_in_pixels / self.pixels_per_point
        } else {
            0.0
        };
        let envelope = self.columns.is_some_and(|cols| {
            envelope_into(
                &mut mesh, self.pts, &cols, transform, width, feather, self.color,
            )
        });
        if !envelope {
            mesh.clear();
            let mut own = Vec::new();
            PlotItem::shapes(&self.line, ui, transform, &mut own);
            // Line paths only: no text, so no font texture size or prepared discs needed.
            let mut tess =
                Tessellator::new(self.pixels_per_point, self.options, [1, 1], Vec::new());
            for s in own {
                tess.tessellate_shape(s, &mut mesh);
            }
        }
        let mesh = Arc::new(mesh);
        let mut slot = self.slot.borrow_mut();
        slot.key = Some(key);
        slot.mesh = Some(mesh.clone());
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

#[cfg(test)]
mod tests {
    use super::*;
    use egui_plot::PlotBounds;

    fn transform() -> PlotTransform {
        PlotTransform::new(
            egui::Rect::from_min_size(egui::pos2(10.0, 20.0), egui::vec2(400.0, 200.0)),
            PlotBounds::from_min_max([0.0, -1.0], [4.0, 1.0]),
            false,
        )
    }

    /// The band covers every point of its column and the segment from the column before
    /// (thickened as egui thickens a line: a core of width − feather, a fringe of the
    /// feather), no more than that, and has four vertices a column.
    #[test]
    fn envelope_covers_the_points_and_joins_the_columns() {
        let cols = Columns {
            t0: 0.0,
            dt: 0.01,
            count: 400,
        };
        // Two points a column (its min and max), in time order, as columns_into gives.
        let f = |t: f64| (7.0 * t).sin() * 0.8 + 0.1 * (90.0 * t).cos();
        let mut pts = Vec::new();
        for c in 0..400 {
            let (a, b) = (c as f64 * 0.01 + 0.002, c as f64 * 0.01 + 0.007);
            pts.push(PlotPoint::new(a, f(a)));
            pts.push(PlotPoint::new(b, f(b)));
        }
        let tr = transform();
        let (width, feather) = (1.5, 1.0);
        let m = envelope_mesh(&pts, &cols, &tr, width, feather, egui::Color32::RED).unwrap();
        assert_eq!(m.vertices.len(), 4 * 400);
        assert_eq!(m.indices.len(), 18 * 399);
        for c in 0..400 {
            let v = &m.vertices[4 * c..4 * c + 4];
            let x = tr.position_from_point_x((c as f64 + 0.5) * 0.01);
            assert!(v.iter().all(|v| (v.pos.x - x).abs() < 1e-3));
            let (top, bottom) = (v[1].pos.y, v[2].pos.y);
            // egui's widths: a core of width − feather, a fringe out to width + feather.
            assert!((v[0].pos.y - (top - feather)).abs() < 1e-3);
            assert!((v[3].pos.y - (bottom + feather)).abs() < 1e-3);
            assert_eq!(
                (v[0].color, v[1].color),
                (egui::Color32::TRANSPARENT, egui::Color32::RED)
            );
            // The values the column must show: its own points and the last one before.
            let mut ys: Vec<f32> = pts[2 * c..2 * c + 2]
                .iter()
                .map(|p| tr.position_from_point_y(p.y))
                .collect();
            if c > 0 {
                ys.push(tr.position_from_point_y(pts[2 * c - 1].y));
            }
            let lo = ys.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = ys.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            assert!(
                (top - (lo - 0.25)).abs() < 1e-3,
                "column {c}: {top} vs {lo}"
            );
            assert!(
                (bottom - (hi + 0.25)).abs() < 1e-3,
                "column {c}: {bottom} vs {hi}"
            );
        }
    }

    /// A column without a value between two with values, or a non-finite value: no
    /// envelope (the polyline is drawn instead).
    #[test]
    fn envelope_refuses_gaps_and_non_finite_values() {
        let cols = Columns {
            t0: 0.0,
            dt: 0.01,
            count: 400,
        };
        let tr = transform();
        let at = |ts: &[f64]| {
            ts.iter()
                .map(|&t| PlotPoint::new(t, 0.5))
                .collect::<Vec<_>>()
        };
        let red = egui::Color32::RED;
        assert!(envelope_mesh(&at(&[0.001, 0.011, 0.021]), &cols, &tr, 1.0, 1.0, red).is_some());
        assert!(envelope_mesh(&at(&[0.001, 0.011, 0.031]), &cols, &tr, 1.0, 1.0, red).is_none());
        let mut nan = at(&[0.001, 0.011, 0.021]);
        nan[1].y = f64::NAN;
        assert!(envelope_mesh(&nan, &cols, &tr, 1.0, 1.0, red).is_none());
        assert!(envelope_mesh(&at(&[0.001]), &cols, &tr, 1.0, 1.0, red).is_none());
    }
}
