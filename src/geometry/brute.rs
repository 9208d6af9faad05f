//! An independent brute-force foot of perpendicular, for tests and benchmarks.
//!
//! It shares nothing with the closed forms but the problem statement (eq 11): rotations
//! are 3×3 matrices built with Rodrigues' formula, the objective is the trace
//! tr(R_sᵀR_m exp(θκ)) = 1 + 2 cos d∠ (eq 6), maximised by dense sampling and then refined
//! by bisection on the sign of a central difference f(θ+h) − f(θ−h). Minimising the
//! distance itself would only pin θ to ~√ε ≈ 1e-8 because the minimum is flat; the sign
//! change of the difference is pinned to ~1e-13 away from the degenerate set.
//!
//! The objective is a constant plus a sinusoid in θ (Rodrigues: sin θ and cos θ terms
//! only), so the central difference vanishes exactly at its maximum for any h; a wide
//! h = 0.25 makes the difference large compared with rounding, which is what limits the
//! precision.

use nalgebra::Matrix3;
use std::f64::consts::PI;

use super::so3::{self, Axis, Rot};

/// Result of the brute-force search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BruteFop {
    /// θ_min ∈ (−π, π].
    pub theta_min: f64,
    /// d∠(R_s, R_m exp(θ_min κ)) from the matrices.
    pub distance: f64,
}

fn rodrigues(kappa: &Axis, theta: f64) -> Matrix3<f64> {
    let k = so3::hat(kappa);
    Matrix3::identity() + theta.sin() * k + (1.0 - theta.cos()) * (k * k)
}

/// Robust matrix rotation angle: atan2(‖vee(M − Mᵀ)‖/2, (tr M − 1)/2).
pub fn matrix_angle(m: &Matrix3<f64>) -> f64 {
    let sx = m[(2, 1)] - m[(1, 2)];
    let sy = m[(0, 2)] - m[(2, 0)];
    let sz = m[(1, 0)] - m[(0, 1)];
    let sin = 0.5 * (sx * sx + sy * sy + sz * sz).sqrt();
    let cos = 0.5 * (m.trace() - 1.0);
    sin.atan2(cos)
}

/// Brute-force θ_min with `samples` samples over (−π, π] (at least 16).
pub fn fop_brute(r_m: &Rot, r_s: &Rot, kappa: &Axis, samples: usize) -> BruteFop {
    let n = samples.max(16);
    let a = so3::to_matrix(r_s).transpose() * so3::to_matrix(r_m);
    let objective = |theta: f64| (a * rodrigues(kappa, theta)).trace();
    let step = 2.0 * PI / n as f64;
    let mut best = (f64::NEG_INFINITY, 0.0);
    for i in 0..n {
        let t = -PI + step * (i + 1) as f64;
        let f = objective(t);
        if f > best.0 {
            best = (f, t);
        }
    }
    let h = 0.25;
    let slope = |t: f64| objective(t + h) - objective(t - h);
    let (mut lo, mut hi) = (best.1 - step, best.1 + step);
    // A maximum: slope > 0 on the left, < 0 on the right. If the sampling grid put the
    // bracket off (it cannot for a sinusoid sampled this finely), keep the sample.
    if slope(lo) > 0.0 && slope(hi) < 0.0 {
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if slope(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        best.1 = 0.5 * (lo + hi);
    }
    let theta = so3::wrap_angle(best.1);
    let d = matrix_angle(&(a * rodrigues(kappa, theta)));
    BruteFop {
        theta_min: theta,
        distance: d,
    }
}
