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

    /// An empty untextured mesh, with the old one's buffers where no one else holds it
    /// (emptied by hand: `Mesh::clear` lets go of the vertex buffer).
    fn recycled(&mut self) -> Mesh {
        let mut mesh = self
            .mesh
            .take()
            .and_then(|m| Arc::try_unwrap(m).ok())
            .unwrap_or_default();
        mesh.indices.clear();
        mesh.vertices.clear();
        mesh.texture_id = egui::TextureId::default();
        mesh
    }
}

/// Two 1×1 white textures, kept in the context's memory, that the lines of a plot take
/// in turn ([`line_texture`]).
#[derive(Clone)]
struct LineTextures([egui::TextureHandle; 2]);

/// The texture the `k`-th line of a plot draws with: one of two white 1×1 textures, in
/// turn. egui's tessellator appends each shape to the mesh of the shape before it while
/// their clip rectangle and texture agree, growing one buffer per plot by doubling and
/// copying; a line whose texture differs from its neighbours' starts a mesh of its own,
/// which its vertices are copied into once, at their size. White under the vertex colours
/// draws the same pixels as egui's own white texel.
pub(super) fn line_texture(ctx: &egui::Context, k: usize) -> egui::TextureId {
    let id = egui::Id::new("iom_plot_line_textures");
    let textures = ctx.data(|d| d.get_temp::<LineTextures>(id));
    let textures = textures.unwrap_or_else(|| {
        let t = LineTextures(std::array::from_fn(|i| {
            ctx.load_texture(
                format!("iom_plot_line_{i}"),
                egui::ColorImage::filled([1, 1], egui::Color32::WHITE),
                egui::TextureOptions::NEAREST,
            )
        }));
        ctx.data_mut(|d| d.insert_temp(id, t.clone()));
        t
    });
    textures.0[k % 2].id()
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
        let u = (t - self.t0) / self.dt;
        // Truncation is the floor for u ≥ 0 (and a cast, where `floor` is a libm call).
        if u > 0.0 {
            (u as usize).min(self.count - 1)
        } else {
            0
        }
    }

    /// The column of `t`, the point after one in column `prev`: [`Self::of`], except
    /// that a point within a millionth of a column of the boundary after `prev`'s next
    /// column is taken as that next column's. The decimation computes its boundaries as
    /// t0 + c·dt from its own origin (while following, another multiple of dt than
    /// `t0`), so a sample that lies on a boundary can land on the other side of it here
    /// by a rounding, which would read as an empty column, a gap.
    fn after(&self, prev: usize, t: f64) -> usize {
        // Past `prev`'s end by the caller's test, whatever the division rounds to.
        let c = self.of(t).max(prev + 1);
        let boundary = self.t0 + (prev + 2) as f64 * self.dt;
        if c == prev + 2 && (t - boundary).abs() <= 1e-6 * self.dt {
            prev + 1
        } else {
            c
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
/// through the same min/max points covers, in four vertices per drawn column instead of
/// egui's path tessellation of two points per column, and with the columns that straight
/// edges draw to a tenth of a pixel left out, so a plot that follows a running session
/// re-draws its lines every frame cheaply and hands egui few vertices to copy. A gap of
/// up to [`BRIDGED_COLUMNS`] empty columns (a few missing or non-finite samples) is
/// bridged as if the columns were neighbours. Sparser lines (zoomed in past the samples,
/// longer gaps) take egui's tessellator with the context's options.
pub(super) struct CachedLine<'a> {
    line: Line<'a>,
    pts: &'a [PlotPoint],
    columns: Option<Columns>,
    color: egui::Color32,
    width: f32,
    slot: &'a RefCell<MeshSlot>,
    /// See [`line_texture`].
    texture: egui::TextureId,
    options: TessellationOptions,
    pixels_per_point: f32,
}

/// How an envelope band is drawn: the line's width and anti-aliasing fringe, its colour,
/// and how far (points) a dropped column's edges may lie from the straight edges drawn
/// across it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Band {
    pub width: f32,
    pub feather: f32,
    pub color: egui::Color32,
    pub tolerance: f32,
}

/// [`envelope_into`] a new mesh, `None` where there is no envelope.
#[cfg(test)]
pub(super) fn envelope_mesh(
    pts: &[PlotPoint],
    cols: &Columns,
    transform: &PlotTransform,
    band: &Band,
) -> Option<Mesh> {
    let mut mesh = Mesh::default();
    envelope_into(&mut mesh, pts, cols, transform, band).then_some(mesh)
}

/// One column of a band on screen: its x and the y of its top and bottom edges
/// (top ≤ bottom), before thickening.
#[derive(Debug, Clone, Copy)]
struct BandColumn {
    x: f32,
    top: f32,
    bottom: f32,
}

/// Drops the columns whose edges a straight band edge from the last kept column to a
/// later one passes within `tolerance` of (both edges, every dropped column): a flat or
/// straight stretch of a line costs two columns, a curve as many as its bend needs at
/// that tolerance. One pass: for the kept column a and the columns i after it, the slopes
/// a line from a may have to pass within the tolerance of i form an interval; a column c
/// extends the stretch while its own slope from a lies in every interval of the columns
/// between (for the top and the bottom edge).
struct Straighten {
    tolerance: f32,
    anchor: Option<BandColumn>,
    last: Option<BandColumn>,
    /// The slopes allowed by the columns between the anchor and `last`: top (lo, hi),
    /// bottom (lo, hi).
    cone: [f32; 4],
}

impl Straighten {
    const OPEN: [f32; 4] = [
        f32::NEG_INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::INFINITY,
    ];

    fn new(tolerance: f32) -> Self {
        Self {
            tolerance,
            anchor: None,
            last: None,
            cone: Self::OPEN,
        }
    }

    /// Take the next column; `keep` gets each column that must be drawn, in order.
    #[inline(always)]
    fn push(&mut self, c: BandColumn, mut keep: impl FnMut(BandColumn)) {
        let Some(a) = self.anchor else {
            keep(c);
            self.anchor = Some(c);
            return;
        };
        if let Some(l) = self.last {
            // `l` becomes a column between the anchor and `c`.
            let inv = 1.0 / (l.x - a.x);
            let tol = self.tolerance;
            let k = &mut self.cone;
            k[0] = k[0].max((l.top - tol - a.top) * inv);
            k[1] = k[1].min((l.top + tol - a.top) * inv);
            k[2] = k[2].max((l.bottom - tol - a.bottom) * inv);
            k[3] = k[3].min((l.bottom + tol - a.bottom) * inv);
            let dx = c.x - a.x;
            let inv = 1.0 / dx;
            let (st, sb) = ((c.top - a.top) * inv, (c.bottom - a.bottom) * inv);
            let inside = dx > 0.0 && k[0] <= st && st <= k[1] && k[2] <= sb && sb <= k[3];
            if !inside {
                keep(l);
                self.anchor = Some(l);
                self.cone = Self::OPEN;
            }
        }
        self.last = Some(c);
    }

    /// The end of the line: its last column is drawn.
    fn finish(&mut self, keep: impl FnOnce(BandColumn)) {
        if let Some(l) = self.last.take() {
            keep(l);
        }
    }
}

/// The most empty columns between two with values that an envelope joins across, as it
/// joins neighbouring columns (the band at the later one reaches back to the value
/// before): over so few pixels that looks as the polyline's segment does.
const BRIDGED_COLUMNS: usize = 2;

/// Append to `mesh` the envelope band of `pts` over `cols` in `transform`'s screen space;
/// `false` (and `mesh` in an unspecified state) where more than [`BRIDGED_COLUMNS`]
/// columns in a row between the first and the last one have no value, or a value is not
/// finite (then the polyline is drawn). Columns
/// that the straight edges between their neighbours draw to within `band.tolerance` are
/// left out ([`Straighten`]).
fn envelope_into(
    mesh: &mut Mesh,
    pts: &[PlotPoint],
    cols: &Columns,
    transform: &PlotTransform,
    band: &Band,
) -> bool {
    if pts.len() < 2 || cols.count < 2 || cols.dt.is_nan() || cols.dt <= 0.0 {
        return false;
    }
    if !pts.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
        return false;
    }
    let base = mesh.vertices.len() as u32;
    let mut n_cols = 0u32;
    let (width, feather) = (band.width, band.feather);
    // egui's own line widths: a core of width − feather, faded out over the feather on
    // each side (so the line covers its width on average); a line thinner than the
    // feather is all fringe, its colour thinned in proportion.
    let (inner, outer, color) = if width > feather {
        (0.5 * (width - feather), 0.5 * (width + feather), band.color)
    } else {
        (
            0.0,
            feather,
            band.color
                .gamma_multiply(width / feather.max(f32::MIN_POSITIVE)),
        )
    };
    mesh.reserve_vertices(4 * cols.count);
    let mut emit = |c: BandColumn| {
        for (y, col) in [
            (c.top - outer, egui::Color32::TRANSPARENT),
            (c.top - inner, color),
            (c.bottom + inner, color),
            (c.bottom + outer, egui::Color32::TRANSPARENT),
        ] {
            mesh.colored_vertex(egui::pos2(c.x, y), col);
        }
        n_cols += 1;
    };
    // The band's screen y range per column: (top, bottom), top < bottom on screen. The
    // transform is affine on each axis: its two coefficients once, not a call per value.
    let affine = |f: &dyn Fn(f64) -> f32, a: f64, b: f64| {
        let (fa, fb) = (f(a) as f64, f(b) as f64);
        let m = (fb - fa) / (b - a);
        (fa - m * a, m)
    };
    let (x0, sx) = affine(
        &|t| transform.position_from_point_x(t),
        cols.t0 + 0.5 * cols.dt,
        cols.t0 + (cols.count as f64 - 0.5) * cols.dt,
    );
    let bounds = transform.bounds();
    let (y_min, y_max) = (bounds.min()[1], bounds.max()[1]);
    let (y0, sy) = if y_max > y_min {
        affine(&|v| transform.position_from_point_y(v), y_min, y_max)
    } else {
        (transform.position_from_point_y(y_min) as f64, 0.0)
    };
    let column = |c: usize, lo: f64, hi: f64| {
        let x = (x0 + sx * (cols.t0 + (c as f64 + 0.5) * cols.dt)) as f32;
        let (ya, yb) = ((y0 + sy * hi) as f32, (y0 + sy * lo) as f32);
        BandColumn {
            x,
            top: ya.min(yb),
            bottom: ya.max(yb),
        }
    };

    let mut straighten = Straighten::new(band.tolerance);
    let mut i = 0;
    let mut prev: Option<(usize, f64)> = None;
    while i < pts.len() {
        // The column's end, t0 + (c + 1)·dt as the decimation computes its boundaries;
        // the column's points are those before it (a comparison a point, no division).
        let end_of = |c: usize| {
            if c + 1 < cols.count {
                cols.t0 + (c + 1) as f64 * cols.dt
            } else {
                f64::INFINITY
            }
        };
        let (c, end) = match prev {
            Some((pc, _)) => {
                // Usually the next column: then its end decides, without a division.
                let next_end = end_of(pc + 1);
                if pts[i].x < next_end {
                    (pc + 1, next_end)
                } else {
                    let c = cols.after(pc, pts[i].x);
                    (c, end_of(c))
                }
            }
            None => {
                let c = cols.of(pts[i].x);
                (c, end_of(c))
            }
        };
        let (mut lo, mut hi, mut last) = (pts[i].y, pts[i].y, pts[i].y);
        let mut j = i + 1;
        while j < pts.len() && pts[j].x < end {
            lo = lo.min(pts[j].y);
            hi = hi.max(pts[j].y);
            last = pts[j].y;
            j += 1;
        }
        if let Some((pc, pv)) = prev {
            if c <= pc || c > pc + 1 + BRIDGED_COLUMNS {
                return false;
            }
            lo = lo.min(pv);
            hi = hi.max(pv);
        }
        straighten.push(column(c, lo, hi), &mut emit);
        prev = Some((c, last));
        i = j;
    }
    straighten.finish(&mut emit);
    // Three quads between consecutive kept columns: fringe, core, fringe (written into
    // the buffer at its final size rather than pushed).
    let start = mesh.indices.len();
    let quads = n_cols.saturating_sub(1) as usize;
    mesh.indices.resize(start + 18 * quads, 0);
    for (k, ix) in mesh.indices[start..].chunks_exact_mut(18).enumerate() {
        let a = base + 4 * k as u32;
        let b = a + 4;
        for (r, tri) in (0..3u32).zip(ix.chunks_exact_mut(6)) {
            tri.copy_from_slice(&[a + r, a + r + 1, b + r, a + r + 1, b + r + 1, b + r]);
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
        texture: egui::TextureId,
    ) -> Self {
        Self {
            texture,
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

/// Hand egui `mesh` if it has triangles. A line of one drawn column has vertices and no
/// indices; with its own texture it would be a mesh of its own, which egui's tessellator
/// keeps (it drops only meshes without vertices too) and egui-wgpu cannot draw (an empty
/// index buffer slice panics).
fn push_drawable(shapes: &mut Vec<Shape>, mesh: &Arc<Mesh>) {
    if !mesh.indices.is_empty() {
        shapes.push(Shape::Mesh(mesh.clone()));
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
                push_drawable(shapes, mesh);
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
        let band = Band {
            width,
            feather,
            color: self.color,
            // A tenth of a pixel: the straightened edges are where the column's would be.
            tolerance: 0.1 / self.pixels_per_point,
        };
        let envelope = self
            .columns
            .is_some_and(|cols| envelope_into(&mut mesh, self.pts, &cols, transform, &band));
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
        mesh.texture_id = self.texture;
        let mesh = Arc::new(mesh);
        let mut slot = self.slot.borrow_mut();
        slot.key = Some(key);
        push_drawable(shapes, &mesh);
        slot.mesh = Some(mesh);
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

    fn band(width: f32, feather: f32, tolerance: f32) -> Band {
        Band {
            width,
            feather,
            color: egui::Color32::RED,
            tolerance,
        }
    }

    /// Two points a column (its min and max), in time order, as columns_into gives.
    fn sampled(f: impl Fn(f64) -> f64, n: usize) -> Vec<PlotPoint> {
        let mut pts = Vec::new();
        for c in 0..n {
            let (a, b) = (c as f64 * 0.01 + 0.002, c as f64 * 0.01 + 0.007);
            pts.push(PlotPoint::new(a, f(a)));
            pts.push(PlotPoint::new(b, f(b)));
        }
        pts
    }

    /// The band covers every point of its column and the segment from the column before
    /// (thickened as egui thickens a line: a core of width − feather, a fringe of the
    /// feather), no more than that: at every column, kept or not, the drawn edges (straight
    /// between the kept columns) are within the tolerance of that column's own.
    #[test]
    fn envelope_covers_the_points_and_joins_the_columns() {
        let cols = Columns {
            t0: 0.0,
            dt: 0.01,
            count: 400,
        };
        let wiggly = |t: f64| (7.0 * t).sin() * 0.8 + 0.1 * (90.0 * t).cos();
        let smooth = |t: f64| (1.3 * t).sin() * 0.6;
        let steps = |t: f64| if (t * 2.0).fract() < 0.5 { 0.4 } else { -0.3 };
        let tr = transform();
        for (name, pts) in [
            ("wiggly", sampled(wiggly, 400)),
            ("smooth", sampled(smooth, 400)),
            ("steps", sampled(steps, 400)),
        ] {
            for tolerance in [0.0, 0.1, 0.5] {
                let (width, feather) = (1.5, 1.0);
                let b = band(width, feather, tolerance);
                let m = envelope_mesh(&pts, &cols, &tr, &b).unwrap();
                let n = m.vertices.len() / 4;
                assert_eq!(m.vertices.len(), 4 * n);
                assert_eq!(m.indices.len(), 18 * (n - 1));
                if tolerance == 0.0 && name == "wiggly" {
                    assert_eq!(n, 400, "nothing straight to leave out");
                }
                let kept: Vec<&[egui::epaint::Vertex]> = m.vertices.chunks(4).collect();
                for v in &kept {
                    assert!((v[0].pos.y - (v[1].pos.y - feather)).abs() < 1e-3);
                    assert!((v[3].pos.y - (v[2].pos.y + feather)).abs() < 1e-3);
                    assert_eq!(
                        (v[0].color, v[1].color),
                        (egui::Color32::TRANSPARENT, egui::Color32::RED)
                    );
                }
                let mut k = 0;
                for c in 0..400 {
                    let x = tr.position_from_point_x((c as f64 + 0.5) * 0.01);
                    while k + 2 < kept.len() && kept[k + 1][0].pos.x < x - 1e-3 {
                        k += 1;
                    }
                    // The drawn core edges at x, on the segment between two kept columns.
                    let (a, b) = (kept[k], kept[(k + 1).min(kept.len() - 1)]);
                    let s = if b[1].pos.x > a[1].pos.x {
                        ((x - a[1].pos.x) / (b[1].pos.x - a[1].pos.x)).clamp(0.0, 1.0)
                    } else {
                        0.0
                    };
                    let top = a[1].pos.y + s * (b[1].pos.y - a[1].pos.y);
                    let bottom = a[2].pos.y + s * (b[2].pos.y - a[2].pos.y);
                    // The values the column must show: its own points and the last one
                    // before.
                    let mut ys: Vec<f32> = pts[2 * c..2 * c + 2]
                        .iter()
                        .map(|p| tr.position_from_point_y(p.y))
                        .collect();
                    if c > 0 {
                        ys.push(tr.position_from_point_y(pts[2 * c - 1].y));
                    }
                    let lo = ys.iter().copied().fold(f32::INFINITY, f32::min);
                    let hi = ys.iter().copied().fold(f32::NEG_INFINITY, f32::max);
                    let tol = tolerance + 2e-3;
                    assert!(
                        (top - (lo - 0.25)).abs() <= tol,
                        "{name} tol {tolerance} column {c}: {top} vs {lo}"
                    );
                    assert!(
                        (bottom - (hi + 0.25)).abs() <= tol,
                        "{name} tol {tolerance} column {c}: {bottom} vs {hi}"
                    );
                }
            }
        }
    }

    /// A flat line is two columns, a ramp three, a slow curve well under a third of its
    /// 400 at a tenth of a pixel.
    #[test]
    fn straight_stretches_cost_few_columns() {
        let cols = Columns {
            t0: 0.0,
            dt: 0.01,
            count: 400,
        };
        let tr = transform();
        let kept = |f: &dyn Fn(f64) -> f64| {
            let m = envelope_mesh(&sampled(f, 400), &cols, &tr, &band(1.5, 1.0, 0.1)).unwrap();
            m.vertices.len() / 4
        };
        assert_eq!(kept(&|_| 0.25), 2);
        // A ramp's first column reaches back to no value before it, so its band is
        // shorter than the rest: one more column.
        assert_eq!(kept(&|t| 0.4 * t - 0.8), 3);
        let curve = kept(&|t| (1.3 * t).sin() * 0.6);
        assert!((3..=120).contains(&curve), "{curve} columns");
    }

    /// More than two columns without a value between two with values, or a non-finite
    /// value: no envelope (the polyline is drawn instead); up to two are bridged.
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
        let b = band(1.0, 1.0, 0.1);
        assert!(envelope_mesh(&at(&[0.001, 0.011, 0.021]), &cols, &tr, &b).is_some());
        assert!(envelope_mesh(&at(&[0.001, 0.011, 0.031]), &cols, &tr, &b).is_some());
        assert!(envelope_mesh(&at(&[0.001, 0.011, 0.041]), &cols, &tr, &b).is_some());
        assert!(envelope_mesh(&at(&[0.001, 0.011, 0.051]), &cols, &tr, &b).is_none());
        // A sample a rounding past a boundary after an empty-looking column is that
        // column's (the decimation's own boundary was a rounding later); a millionth of a
        // column further it is the next column's. Values on a curve and no tolerance, so
        // that every column is drawn and the count says which columns there are.
        let curved = |ts: &[f64]| {
            ts.iter()
                .map(|&t| PlotPoint::new(t, 900.0 * t * t - 0.5))
                .collect::<Vec<_>>()
        };
        let exact = band(1.0, 1.0, 0.0);
        let columns = |ts: &[f64]| {
            envelope_mesh(&curved(ts), &cols, &tr, &exact).map(|m| m.vertices.len() / 4)
        };
        assert_eq!(columns(&[0.005, 0.02 + 1e-13, 0.025, 0.035]), Some(4));
        assert_eq!(columns(&[0.005, 0.02 + 1e-7, 0.025, 0.035]), Some(3));
        let mut nan = at(&[0.001, 0.011, 0.021]);
        nan[1].y = f64::NAN;
        assert!(envelope_mesh(&nan, &cols, &tr, &b).is_none());
        assert!(envelope_mesh(&at(&[0.001]), &cols, &tr, &b).is_none());
    }
}
