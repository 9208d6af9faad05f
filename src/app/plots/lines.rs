//! The plots' series as egui_plot items: which series a column draws, their lines and
//! colours, and the y range that frames them.

use eframe::egui;
use egui_plot::{HLine, LineStyle};

use super::Quantity;
use crate::app::render::palette::{
    PLOT_AXIS_COLORS, PLOT_KAPPA_COLORS, PLOT_MARGIN, PLOT_THETA, PLOT_THRESHOLD,
};
use crate::session::history::Series;

const AXES: [&str; 3] = ["x", "y", "z"];

/// One item of a plot.
pub(super) enum Item {
    /// A named series.
    Line {
        name: String,
        pts: Vec<[f64; 2]>,
        color: egui::Color32,
        width: f32,
    },
    /// A threshold across the plot.
    HLine(HLine),
}

fn line(name: String, pts: Vec<[f64; 2]>, color: egui::Color32, width: f32) -> Item {
    Item::Line {
        name,
        pts,
        color,
        width,
    }
}

/// The y range of the lines, with a floor on the span so that an identically-zero
/// quantity (DMM's log(R_m^T R_sd), rounding noise of 1e-16) is drawn flat instead of
/// blown up, while IOM's ~1e-3 rad tracking error keeps its shape (as the headless
/// figures do).
pub(super) fn y_range(items: &[Item]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for it in items {
        if let Item::Line { pts, .. } = it {
            for p in pts {
                lo = lo.min(p[1]);
                hi = hi.max(p[1]);
            }
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (-0.01, 0.01);
    }
    let span = (hi - lo).max(2e-3);
    let mid = 0.5 * (hi + lo);
    (mid - 0.55 * span, mid + 0.55 * span)
}

/// The series a column draws, in drawing order (κ̄ under the errors it overlaps).
pub(super) fn series_of(q: Quantity) -> Vec<Series> {
    let v = |f: fn(usize) -> Series| (0..3).map(f).collect::<Vec<_>>();
    match q {
        Quantity::Tracking => v(Series::Track),
        Quantity::MasterSlave => v(Series::MasterSlave),
        Quantity::Bias => [v(Series::KappaBar), v(Series::Bias)].concat(),
        Quantity::Theta => vec![Series::ThetaMin, Series::Margin],
    }
}

/// The lines of one column from its decimated series (as [`series_of`] lists them).
pub(super) fn lines(q: Quantity, mut data: Vec<Vec<[f64; 2]>>, warn_below: f64) -> Vec<Item> {
    let mut out = Vec::new();
    let mut take = |i: usize| std::mem::take(&mut data[i]);
    let vector = |out: &mut Vec<Item>, take: &mut dyn FnMut(usize) -> Vec<[f64; 2]>, at: usize| {
        for (i, axis) in AXES.iter().enumerate() {
            out.push(line(
                format!("e_{axis}"),
                take(at + i),
                PLOT_AXIS_COLORS[i],
                1.5,
            ));
        }
    };
    match q {
        Quantity::Tracking | Quantity::MasterSlave => vector(&mut out, &mut take, 0),
        Quantity::Bias => {
            // κ̄ wide and translucent underneath: where the discarded part lies along κ
            // (IOM) the error line runs inside it. (A dashed line would cost a shape per
            // dash, thousands per frame.)
            for (i, axis) in AXES.iter().enumerate() {
                out.push(line(
                    format!("κ_{axis}"),
                    take(i),
                    PLOT_KAPPA_COLORS[i],
                    5.0,
                ));
            }
            vector(&mut out, &mut take, 3);
        }
        Quantity::Theta => {
            out.push(line("θ_min".into(), take(0), PLOT_THETA, 1.5));
            let margin = take(1);
            if !margin.is_empty() {
                out.push(line("margin".into(), margin, PLOT_MARGIN, 1.5));
                out.push(Item::HLine(
                    HLine::new("warn below", warn_below)
                        .color(PLOT_THRESHOLD)
                        .style(LineStyle::Dashed { length: 4.0 }),
                ));
            }
        }
    }
    out
}
