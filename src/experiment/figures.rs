//! The figures of `iom-viz experiment`, in the layout of the paper's Figs. 6, 7 and 9:
//! orientation-error components over time, with the scaled κ̄ of eq 31 overlaid where the
//! paper overlays it. Drawn with plotters into PNG and SVG; text uses the DejaVu Sans
//! font committed under `assets/fonts/` (through plotters' `ab_glyph` feature), so no
//! system fonts are needed.
//!
//! Colours follow the paper's Fig. 9(g): e_ωx cyan, e_ωy black, e_ωz magenta; κ̄_x red,
//! κ̄_y green, κ̄_z blue. κ̄ is drawn dashed on top of the (thicker) error curves, so
//! "overlapping perfectly" shows as dashes lying on the solid line.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Experiment, Run};
use crate::geometry::Method;
use crate::geometry::so3::RotVec;
use crate::session::StepRecord;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType file checked into the repository; if registration
        // failed anyway, plotters would report the missing font as a drawing error.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Plot one point in `DECIMATE` steps (100 Hz at 1 kHz): plenty for the eye, and keeps
/// the SVGs small.
pub const DECIMATE: usize = 10;

/// One curve.
#[derive(Debug, Clone)]
pub struct FigureSeries {
    /// Legend text.
    pub label: String,
    /// Colour.
    pub color: RGBColor,
    /// Dashed (κ̄) or solid (errors).
    pub dashed: bool,
    /// (t, value) points.
    pub points: Vec<(f64, f64)>,
}

/// One panel (a subplot).
#[derive(Debug, Clone)]
pub struct Panel {
    /// Caption, e.g. "(a) DMM: log(R_mᵀR_s)".
    pub title: String,
    /// The curves.
    pub series: Vec<FigureSeries>,
    /// Vertical markers (t, text), e.g. configuration boundaries.
    pub markers: Vec<(f64, String)>,
}

/// A figure: panels in a grid, row-major.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Overall title.
    pub title: String,
    /// Grid rows.
    pub rows: usize,
    /// Grid columns.
    pub cols: usize,
    /// `rows × cols` panels.
    pub panels: Vec<Panel>,
    /// Pixel size.
    pub size: (u32, u32),
}

const E_COLORS: [RGBColor; 3] = [
    RGBColor(0, 190, 210),
    RGBColor(0, 0, 0),
    RGBColor(220, 0, 220),
];
const K_COLORS: [RGBColor; 3] = [
    RGBColor(230, 0, 0),
    RGBColor(0, 170, 0),
    RGBColor(0, 0, 230),
];
const AXES: [&str; 3] = ["x", "y", "z"];

/// The three components of a per-step vector, as series (time shifted by `t0`).
fn vector_series(
    out: &mut [FigureSeries; 3],
    records: &[StepRecord],
    t0: f64,
    f: impl Fn(&StepRecord) -> RotVec,
) {
    for r in records.iter().step_by(DECIMATE) {
        let v = f(r);
        for i in 0..3 {
            out[i].points.push((r.t + t0, v[i]));
        }
    }
}

fn new_series(prefix: &str, colors: &[RGBColor; 3], dashed: bool) -> [FigureSeries; 3] {
    std::array::from_fn(|i| FigureSeries {
        label: format!("{prefix}{}", AXES[i]),
        color: colors[i],
        dashed,
        points: Vec::new(),
    })
}

/// What a panel shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Quantity {
    /// log(R_mᵀR_s): master vs slave (Fig. 6).
    MasterSlave,
    /// log(R_mᵀR_sd): what the mapping discarded (Fig. 7b).
    Bias,
    /// log(R_sᵀR_sd): tracking error (Fig. 7a).
    Tracking,
}

impl Quantity {
    fn label(self) -> &'static str {
        match self {
            Quantity::MasterSlave => "log(R_mᵀR_s)",
            Quantity::Bias => "log(R_mᵀR_sd)",
            Quantity::Tracking => "log(R_sᵀR_sd)",
        }
    }
}

/// A panel of one quantity over one or more consecutive runs (the configurations of
/// Fig. 9 are laid end to end, as the paper marks them in one plot).
fn panel(title: String, runs: &[&Run], q: Quantity, with_kappa: bool) -> Panel {
    let mut e = new_series("e_ω", &E_COLORS, false);
    let mut k = new_series("κ̄ ", &K_COLORS, true);
    let mut markers = Vec::new();
    let mut t0 = 0.0;
    for run in runs {
        if let Some(c) = run.configuration {
            markers.push((t0, format!("config {}", c.number())));
        }
        vector_series(&mut e, &run.records, t0, |r| match q {
            Quantity::MasterSlave => r.e_master_slave(),
            Quantity::Bias => r.e_bias,
            Quantity::Tracking => r.e_track,
        });
        if with_kappa {
            vector_series(&mut k, &run.records, t0, |r| r.kappa_bar);
        }
        t0 += run.records.last().map(|r| r.t).unwrap_or(0.0) + 0.5;
    }
    let mut series: Vec<FigureSeries> = e.into_iter().collect();
    if with_kappa {
        series.extend(k);
    }
    Panel {
        title,
        series,
        markers,
    }
}

fn display_name(m: Method) -> &'static str {
    match m {
        Method::Iom => "IOM",
        Method::IomPaper => "IOM (Lemma 1)",
        Method::Dmm => "DMM",
        Method::Epdm(crate::geometry::EpdmAxis::X) => "EPDM-x",
        Method::Epdm(crate::geometry::EpdmAxis::Y) => "EPDM-y",
        Method::Epdm(crate::geometry::EpdmAxis::Z) => "EPDM-z",
    }
}

fn letter(i: usize) -> char {
    (b'a' + i as u8) as char
}

/// The figures of an experiment, as (file stem, figure).
pub fn figures(experiment: Experiment, runs: &[Run]) -> Vec<(String, Figure)> {
    let of = |m: Method| -> Vec<&Run> {
        runs.iter()
            .filter(|r| r.experiment == experiment && r.method == m)
            .collect()
    };
    match experiment {
        Experiment::Fig6 => {
            let dmm = of(Method::Dmm);
            let iom = of(Method::Iom);
            vec![(
                "fig6".into(),
                Figure {
                    title: "Fig. 6: orientation error between R_s and R_m, κ = x (free motion)"
                        .into(),
                    rows: 3,
                    cols: 1,
                    panels: vec![
                        panel(
                            "(a) DMM: log(R_mᵀR_s)".into(),
                            &dmm,
                            Quantity::MasterSlave,
                            false,
                        ),
                        panel(
                            "(b) IOM: log(R_mᵀR_s) with scaled κ̄ (eq 31)".into(),
                            &iom,
                            Quantity::MasterSlave,
                            true,
                        ),
                        // Not in the paper: where DMM's failure shows in this simulation
                        // (its least-squares controller already keeps (a) close to (b)).
                        panel(
                            "(c) not in the paper: DMM tracking error log(R_sᵀR_sd)".into(),
                            &dmm,
                            Quantity::Tracking,
                            false,
                        ),
                    ],
                    size: (1200, 1250),
                },
            )]
        }
        Experiment::Fig7 => {
            let iom = of(Method::Iom);
            vec![(
                "fig7".into(),
                Figure {
                    title: "Fig. 7: IOM, κ = x (free motion)".into(),
                    rows: 2,
                    cols: 1,
                    panels: vec![
                        panel(
                            "(a) tracking error log(R_sᵀR_sd)".into(),
                            &iom,
                            Quantity::Tracking,
                            false,
                        ),
                        panel(
                            "(b) discarded log(R_mᵀR_sd) with scaled κ̄ (eq 31)".into(),
                            &iom,
                            Quantity::Bias,
                            true,
                        ),
                    ],
                    size: (1200, 900),
                },
            )]
        }
        Experiment::Fig9 => {
            let mut panels = Vec::new();
            let cols = [Quantity::MasterSlave, Quantity::Bias, Quantity::Tracking];
            for (row, m) in experiment.methods().iter().enumerate() {
                let rs = of(*m);
                for (col, q) in cols.iter().enumerate() {
                    let kappa = *m != Method::Dmm && *q != Quantity::Tracking;
                    let title = format!(
                        "({}) {}: {}{}",
                        letter(row * 3 + col),
                        display_name(*m),
                        q.label(),
                        if kappa { " + κ̄" } else { "" }
                    );
                    panels.push(panel(title, &rs, *q, kappa));
                }
            }
            vec![(
                "fig9".into(),
                Figure {
                    title: "Fig. 9: DMM / EPDM-x / IOM in the three configurations of Fig. 8"
                        .into(),
                    rows: 3,
                    cols: 3,
                    panels,
                    size: (1800, 1300),
                },
            )]
        }
    }
}

fn y_range(p: &Panel) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for s in &p.series {
        for &(_, y) in &s.points {
            if y.is_finite() {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !lo.is_finite() {
        return (-0.01, 0.01);
    }
    // A floor on the span so that an identically-zero quantity still gets an axis, small
    // enough that IOM's ~1e-3 rad tracking error keeps its shape (the labels give scale).
    let span = (hi - lo).max(2e-3);
    let mid = 0.5 * (hi + lo);
    (mid - 0.55 * span, mid + 0.55 * span)
}

fn x_range(p: &Panel) -> (f64, f64) {
    let hi = p
        .series
        .iter()
        .filter_map(|s| s.points.last().map(|x| x.0))
        .fold(0.0, f64::max);
    (0.0, hi.max(1e-3))
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let (x0, x1) = x_range(p);
    let (y0, y1) = y_range(p);
    // Enough decimals for ~10 ticks over the span, and no "-0.0" label.
    let decimals = ((-((y1 - y0) / 10.0).log10()).ceil().max(0.0) as usize).min(8);
    let y_fmt = move |v: &f64| {
        let s = format!("{v:.decimals$}");
        if s.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            "0".to_string()
        } else {
            s
        }
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 22))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("rad")
        .y_label_formatter(&y_fmt)
        .label_style(("sans-serif", 16))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(|e| e.to_string())?;
    for (t, text) in &p.markers {
        let style = ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(vec![(*t, y0), (*t, y1)], 6, 4, style))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(std::iter::once(Text::new(
                text.clone(),
                (*t + 0.01 * (x1 - x0), y1 - 0.04 * (y1 - y0)),
                ("sans-serif", 16).into_font().color(&RGBColor(80, 80, 80)),
            )))
            .map_err(|e| e.to_string())?;
    }
    for s in &p.series {
        if s.dashed {
            let style = ShapeStyle::from(&s.color).stroke_width(2);
            chart
                .draw_series(DashedLineSeries::new(s.points.iter().copied(), 6, 5, style))
                .map_err(|e| e.to_string())?;
        } else {
            let style = ShapeStyle::from(&s.color).stroke_width(2);
            chart
                .draw_series(LineSeries::new(s.points.iter().copied(), style))
                .map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

/// Width of the legend strip right of each chart, px.
const LEGEND_WIDTH: u32 = 95;

fn draw_legend<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, p: &Panel) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    let font = ("sans-serif", 17).into_font();
    for (i, s) in p.series.iter().enumerate() {
        let y = 45 + 24 * i as i32;
        let style = ShapeStyle::from(&s.color).stroke_width(3);
        if s.dashed {
            for k in 0..3 {
                let x = 4 + 9 * k;
                area.draw(&PathElement::new(vec![(x, y), (x + 5, y)], style))
                    .map_err(|e| e.to_string())?;
            }
        } else {
            area.draw(&PathElement::new(vec![(4, y), (28, y)], style))
                .map_err(|e| e.to_string())?;
        }
        area.draw(&Text::new(s.label.clone(), (34, y - 9), font.clone()))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, fig: &Figure) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    register_font();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(&fig.title, ("sans-serif", 28))
        .map_err(|e| e.to_string())?;
    let areas = root.split_evenly((fig.rows, fig.cols));
    for (a, p) in areas.iter().zip(&fig.panels) {
        let (w, _) = a.dim_in_pixel();
        let (chart, legend) = a.split_horizontally(w.saturating_sub(LEGEND_WIDTH));
        draw_panel(&chart, p)?;
        draw_legend(&legend, p)?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Draw a figure to a PNG file.
pub fn write_png(path: &Path, fig: &Figure) -> Result<(), String> {
    draw(BitMapBackend::new(path, fig.size).into_drawing_area(), fig)
}

/// Draw a figure to an SVG file.
pub fn write_svg(path: &Path, fig: &Figure) -> Result<(), String> {
    draw(SVGBackend::new(path, fig.size).into_drawing_area(), fig)
}
