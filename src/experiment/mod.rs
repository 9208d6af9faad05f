//! The paper's Section VI experiments, headless: run the scripted operator through the
//! session engine, and summarise and serialise what was recorded.
//!
//! - `fig6` (Section VI-B, Fig. 6): free motion, κ fixed to x, DMM vs IOM.
//! - `fig7` (Fig. 7): the same run, IOM only (its tracking error and what it discarded).
//! - `fig9` (Section VI-C, Fig. 9): the rotation script in each of Fig. 8's three
//!   configurations (the slave placed there and clutched), κ from q5, DMM vs EPDM-x vs IOM.
//!
//! Everything here is pure (strings, not files); the figures and the file writing are in
//! the `cli` feature ([`figures`] and `cli::experiment`).

#[cfg(feature = "cli")]
pub mod figures;

use std::fmt::{self, Write as _};
use std::str::FromStr;

use nalgebra::Vector3;
use serde::Serialize;

use crate::geometry::so3::rot_to_wxyz;
use crate::geometry::{Axis, Degeneracy, EpdmAxis, Method};
use crate::robot::Configuration;
use crate::session::script::{self, Script};
use crate::session::{KappaMode, RecordBuffer, Session, SessionConfig, SessionError, StepRecord};

/// One of the paper's experiments.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Experiment {
    /// Fig. 6: DMM vs IOM, κ = x.
    Fig6,
    /// Fig. 7: IOM, κ = x.
    Fig7,
    /// Fig. 9: DMM vs EPDM-x vs IOM in three configurations.
    Fig9,
}

impl Experiment {
    /// All, in order.
    pub const ALL: [Experiment; 3] = [Experiment::Fig6, Experiment::Fig7, Experiment::Fig9];

    /// `fig6`, `fig7`, `fig9`.
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Fig6 => "fig6",
            Experiment::Fig7 => "fig7",
            Experiment::Fig9 => "fig9",
        }
    }

    /// The methods compared, in the figure's row order.
    pub fn methods(self) -> &'static [Method] {
        match self {
            Experiment::Fig6 => &[Method::Dmm, Method::Iom],
            Experiment::Fig7 => &[Method::Iom],
            Experiment::Fig9 => &[Method::Dmm, Method::Epdm(EpdmAxis::X), Method::Iom],
        }
    }
}

impl fmt::Display for Experiment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown experiment name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown experiment {0:?}; expected fig6, fig7 or fig9")]
pub struct UnknownExperiment(pub String);

impl FromStr for Experiment {
    type Err = UnknownExperiment;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Experiment::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| UnknownExperiment(s.to_string()))
    }
}

/// The recorded steps of one method in one experiment (and configuration).
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Which experiment.
    pub experiment: Experiment,
    /// Fig. 8 configuration (fig9 only).
    pub configuration: Option<Configuration>,
    /// The mapping method.
    pub method: Method,
    /// One record per step.
    pub records: Vec<StepRecord>,
}

impl Run {
    /// File stem, e.g. `fig9_config3_epdm-x`.
    pub fn stem(&self) -> String {
        match self.configuration {
            Some(c) => format!("{}_config{}_{}", self.experiment, c.number(), self.method),
            None => format!("{}_{}", self.experiment, self.method),
        }
    }
}

/// Run a script with several methods side by side; one record list per method.
///
/// `max_steps` shortens the run (for quick tests); `None` runs the whole script.
pub fn run_script(
    script: &Script,
    config: SessionConfig,
    methods: &[Method],
    max_steps: Option<usize>,
) -> Result<Vec<Vec<StepRecord>>, SessionError> {
    let dt = config.controller.dt;
    let n = script.steps(dt).min(max_steps.unwrap_or(usize::MAX));
    let q0 = script.q0_for(&config.model);
    let mut session = Session::new(config, methods, q0)?;
    let mut rec = RecordBuffer::new(methods.len(), n);
    for k in 0..n {
        session.step_with(&script.sample(k as f64 * dt), &mut rec)?;
    }
    Ok((0..methods.len()).map(|i| rec.lane(i).to_vec()).collect())
}

/// Run one experiment (all its methods and configurations).
pub fn run(experiment: Experiment, max_steps: Option<usize>) -> Result<Vec<Run>, SessionError> {
    let methods = experiment.methods();
    let mut runs = Vec::new();
    let mut push = |conf: Option<Configuration>, lanes: Vec<Vec<StepRecord>>| {
        for (m, records) in methods.iter().zip(lanes) {
            runs.push(Run {
                experiment,
                configuration: conf,
                method: *m,
                records,
            });
        }
    };
    match experiment {
        Experiment::Fig6 | Experiment::Fig7 => {
            let config = SessionConfig {
                kappa: KappaMode::Fixed(Axis::new_unchecked(Vector3::x())),
                ..SessionConfig::default()
            };
            push(
                None,
                run_script(&script::free_motion(), config, methods, max_steps)?,
            );
        }
        Experiment::Fig9 => {
            for c in Configuration::ALL {
                push(
                    Some(c),
                    run_script(
                        &script::rotations(c),
                        SessionConfig::default(),
                        methods,
                        max_steps,
                    )?,
                );
            }
        }
    }
    Ok(runs)
}

/// One row of `summary.json` / `summary.md`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// `fig6`, `fig7`, `fig9`.
    pub experiment: String,
    /// 1, 2, 3 for fig9; `null` for fig6/fig7 (κ fixed to x, no Fig. 8 configuration).
    pub configuration: Option<u8>,
    /// Method name.
    pub method: String,
    /// RMS over the steps of ‖log(R_sᵀR_sd)‖, rad.
    pub tracking_error_rms_rad: f64,
    /// Max over the steps of ‖log(R_sᵀR_sd)‖, rad.
    pub tracking_error_max_rad: f64,
    /// Max angle between log(R_mᵀR_sd) and ±κ over the steps where ‖log(R_mᵀR_sd)‖ > 1e-6
    /// (0 when there are none), rad.
    pub kappa_alignment_max_rad: f64,
    /// Number of steps.
    pub steps: usize,
}

/// Summarise a run.
pub fn summarise(run: &Run) -> RunSummary {
    let mut sq = 0.0;
    let mut max: f64 = 0.0;
    let mut align: f64 = 0.0;
    for r in &run.records {
        let e = r.tracking_error();
        sq += e * e;
        max = max.max(e);
        if let Some(a) = r.kappa_misalignment() {
            align = align.max(a);
        }
    }
    let n = run.records.len();
    RunSummary {
        experiment: run.experiment.name().to_string(),
        configuration: run.configuration.map(Configuration::number),
        method: run.method.name().to_string(),
        tracking_error_rms_rad: if n > 0 { (sq / n as f64).sqrt() } else { 0.0 },
        tracking_error_max_rad: max,
        kappa_alignment_max_rad: align,
        steps: n,
    }
}

#[derive(Serialize)]
struct SummaryFile<'a> {
    runs: &'a [RunSummary],
}

/// `summary.json`: `{"runs":[…]}`.
pub fn summary_json(rows: &[RunSummary]) -> String {
    // Serialising plain structs of numbers and strings cannot fail; keep a fallback anyway.
    serde_json::to_string_pretty(&SummaryFile { runs: rows })
        .unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
}

/// `summary.md`: the same rows as a Markdown table.
pub fn summary_md(rows: &[RunSummary]) -> String {
    let mut s = String::from(
        "# iom-viz experiment summary\n\n\
         Tracking error: ‖log(R_sᵀR_sd)‖. κ alignment: the largest angle between \
         log(R_mᵀR_sd) and ±κ over the steps where ‖log(R_mᵀR_sd)‖ > 1e-6 (0 if none).\n\n\
         | experiment | configuration | method | tracking error RMS (rad) | tracking error max (rad) | κ alignment max (rad) | steps |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.3e} | {:.3e} | {:.3e} | {} |",
            r.experiment,
            r.configuration
                .map(|c| c.to_string())
                .unwrap_or_else(|| "–".into()),
            r.method,
            r.tracking_error_rms_rad,
            r.tracking_error_max_rad,
            r.kappa_alignment_max_rad,
            r.steps
        );
    }
    s
}

/// The CSV header (quaternions Hamilton w, x, y, z; rotation vectors in the wrist frame).
pub const CSV_HEADER: &str = "t,p_m_x,p_m_y,p_m_z,r_m_w,r_m_x,r_m_y,r_m_z,\
p_sd_x,p_sd_y,p_sd_z,r_sd_w,r_sd_x,r_sd_y,r_sd_z,\
p_s_x,p_s_y,p_s_z,r_s_w,r_s_x,r_s_y,r_s_z,\
q1,q2,q3,q4,q5,kappa_x,kappa_y,kappa_z,theta_min,status,\
e_track_x,e_track_y,e_track_z,e_bias_x,e_bias_y,e_bias_z,\
kappa_bar_x,kappa_bar_y,kappa_bar_z";

/// A number in its shortest round-trip form: plain decimal for moderate magnitudes,
/// scientific otherwise (Rust's `{}` would print 1e-17 with seventeen zeros).
fn push_num(s: &mut String, x: f64) {
    let a = x.abs();
    let _ = if a == 0.0 || (1e-4..1e7).contains(&a) {
        write!(s, "{x}")
    } else {
        write!(s, "{x:e}")
    };
}

fn push_vals(s: &mut String, v: &[f64]) {
    for &x in v {
        s.push(',');
        push_num(s, x);
    }
}

/// One CSV line (no newline) for a record; numbers in Rust's shortest round-trip form.
pub fn csv_row(r: &StepRecord, s: &mut String) {
    push_num(s, r.t);
    push_vals(s, r.p_m.as_slice());
    push_vals(s, &rot_to_wxyz(&r.r_m));
    push_vals(s, r.p_sd.as_slice());
    push_vals(s, &rot_to_wxyz(&r.r_sd));
    push_vals(s, r.p_s.as_slice());
    push_vals(s, &rot_to_wxyz(&r.r_s));
    push_vals(s, r.q.as_slice());
    push_vals(s, r.kappa.as_slice());
    match r.theta_min {
        Some(t) => {
            s.push(',');
            push_num(s, t);
        }
        None => s.push(','),
    }
    s.push_str(match r.status {
        Degeneracy::Regular => ",regular",
        Degeneracy::NearDegenerate => ",near_degenerate",
        Degeneracy::Degenerate => ",degenerate",
    });
    push_vals(s, r.e_track.as_slice());
    push_vals(s, r.e_bias.as_slice());
    push_vals(s, r.kappa_bar.as_slice());
}

/// The whole CSV of a run.
pub fn csv(run: &Run) -> String {
    let mut s = String::with_capacity(400 * (run.records.len() + 1));
    s.push_str(CSV_HEADER);
    s.push('\n');
    for r in &run.records {
        csv_row(r, &mut s);
        s.push('\n');
    }
    s
}
