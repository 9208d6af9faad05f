//! CSV export of a history window.

use std::fmt::Write as _;

use super::History;
use crate::geometry::Degeneracy;

impl History {
    /// The samples of the given lanes with t ∈ [t0, t1] as CSV: a header line with units,
    /// then one row per sample, lane by lane, oldest first. Columns without a value
    /// (θ_min of EPDM, the margin of DMM/EPDM) are empty.
    pub fn to_csv(&self, lanes: &[usize], t0: f64, t1: f64) -> String {
        let mut out = String::from(CSV_HEADER);
        out.push('\n');
        let opt = |v: Option<f32>| v.map(|x| format!("{x:?}")).unwrap_or_default();
        for &lane in lanes {
            let name = self.lane_name(lane);
            for s in self.window(lane, t0, t1).iter() {
                let _ = write!(out, "{lane},{name},{}", s.t);
                for v in [&s.e_track, &s.e_bias, &s.e_ms, &s.kappa_bar] {
                    for x in v {
                        let _ = write!(out, ",{x:?}");
                    }
                }
                let status = match s.status {
                    Degeneracy::Regular => "regular",
                    Degeneracy::NearDegenerate => "near_degenerate",
                    Degeneracy::Degenerate => "degenerate",
                };
                let _ = writeln!(out, ",{},{},{status}", opt(s.theta_min), opt(s.margin));
            }
        }
        out
    }
}

/// The header line of [`History::to_csv`] (units in brackets).
pub const CSV_HEADER: &str = "lane,method,t[s],\
e_track_x[rad],e_track_y[rad],e_track_z[rad],\
e_bias_x[rad],e_bias_y[rad],e_bias_z[rad],\
e_ms_x[rad],e_ms_y[rad],e_ms_z[rad],\
kappa_bar_x[rad],kappa_bar_y[rad],kappa_bar_z[rad],\
theta_min[rad],margin[rad],status";
