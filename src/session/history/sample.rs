//! What the history keeps of one step record, and the plotted quantities.

use nalgebra::Vector3;

use crate::geometry::Degeneracy;
use crate::session::StepRecord;

/// What the plots keep of one [`StepRecord`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// log(R_sᵀR_sd), wrist frame, rad (Fig. 7a, Fig. 9 c/f/i).
    pub e_track: [f32; 3],
    /// log(R_mᵀR_sd), wrist frame, rad: what the mapping discarded (Fig. 7b).
    pub e_bias: [f32; 3],
    /// log(R_mᵀR_s), wrist frame, rad: master–slave error (Fig. 6).
    pub e_ms: [f32; 3],
    /// κ̄ of eq 31, rad.
    pub kappa_bar: [f32; 3],
    /// θ_min, rad (`None` for EPDM).
    pub theta_min: Option<f32>,
    /// π − d∠(R_s, R⊥), rad: distance from the degenerate set (`None` unless IOM).
    pub margin: Option<f32>,
    /// Degeneracy status of the step.
    pub status: Degeneracy,
}

fn v3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

impl Sample {
    /// The compact form of a record.
    pub fn from_record(r: &StepRecord) -> Self {
        Self {
            t: r.t,
            e_track: v3(&r.e_track),
            e_bias: v3(&r.e_bias),
            e_ms: v3(&r.e_master_slave()),
            kappa_bar: v3(&r.kappa_bar),
            theta_min: r.theta_min.map(|x| x as f32),
            margin: r.degenerate_margin.map(|x| x as f32),
            status: r.status,
        }
    }
}

/// One plotted quantity of a [`Sample`] (component index 0, 1, 2 = x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Series {
    /// A component of log(R_sᵀR_sd).
    Track(usize),
    /// A component of log(R_mᵀR_sd).
    Bias(usize),
    /// A component of log(R_mᵀR_s).
    MasterSlave(usize),
    /// A component of κ̄ (eq 31).
    KappaBar(usize),
    /// θ_min.
    ThetaMin,
    /// Distance from the degenerate set.
    Margin,
}

impl Series {
    /// Position in the decimation blocks' arrays; `None` for a component index above 2.
    pub(super) fn index(self) -> Option<usize> {
        let c = |base: usize, i: usize| (i < 3).then_some(base + i);
        match self {
            Series::Track(i) => c(0, i),
            Series::Bias(i) => c(3, i),
            Series::MasterSlave(i) => c(6, i),
            Series::KappaBar(i) => c(9, i),
            Series::ThetaMin => Some(12),
            Series::Margin => Some(13),
        }
    }

    /// The value in a sample; `None` where the lane has none (or it is not finite).
    pub fn value(self, s: &Sample) -> Option<f64> {
        let comp = |v: &[f32; 3], i: usize| v.get(i).copied();
        let v = match self {
            Series::Track(i) => comp(&s.e_track, i),
            Series::Bias(i) => comp(&s.e_bias, i),
            Series::MasterSlave(i) => comp(&s.e_ms, i),
            Series::KappaBar(i) => comp(&s.kappa_bar, i),
            Series::ThetaMin => s.theta_min,
            Series::Margin => s.margin,
        }?;
        v.is_finite().then_some(v as f64)
    }
}
