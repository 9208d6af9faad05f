//! An independent brute-force foot of perpendicular, for tests and benchmarks.
//!
//! It shares with the closed forms only the problem statement (eq 11) and three small
//! helpers of `so3`: `hat` (the skew matrix of κ), `to_matrix` (quaternion to matrix) and
//! `wrap_angle` (θ into (−π, π]); it never calls exp, log, distance or either closed
//! form. Rotations along the curve are 3×3 matrices built with Rodrigues' formula, the objective is the trace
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

/// Brute-force foot of perpendicular by the distance itself, for cases near the
/// degenerate set, with `samples` samples over (−π, π] (at least 16).
///
/// There [`fop_brute`]'s trace objective is −1 + O(margin²) and its variation over θ sinks
/// below the ~1e-15 rounding of a 3×3 product once the margin is under ~1e-7, so its θ —
/// and with it its distance — can be off by up to the margin. Here the objective is
/// [`matrix_angle`] of R_sᵀR_m exp(θκ), whose sine is read from the antisymmetric part
/// and so is accurate to ~1e-16 absolute even at π: the distance comes out to a few
/// 1e-16 at any margin. d(θ) is even about θ_min and increases with |θ − θ_min| up to π
/// (cos(d/2) = cos(d_min/2)·|cos((θ − θ_min)/2)|), so the sign of d(θ + h) − d(θ − h)
/// brackets θ_min for the bisection; θ itself is pinned only to ~1e-16/(margin·h), which is
/// all the problem allows there.
pub fn fop_brute_distance(r_m: &Rot, r_s: &Rot, kappa: &Axis, samples: usize) -> BruteFop {
    let n = samples.max(16);
    let a = so3::to_matrix(r_s).transpose() * so3::to_matrix(r_m);
    let dist = |theta: f64| matrix_angle(&(a * rodrigues(kappa, theta)));
    let step = 2.0 * PI / n as f64;
    let mut best = (f64::INFINITY, 0.0);
    for i in 0..n {
        let t = -PI + step * (i + 1) as f64;
        let d = dist(t);
        if d < best.0 {
            best = (d, t);
        }
    }
    let h = 0.25;
    let slope = |t: f64| dist(t + h) - dist(t - h);
    let (mut lo, mut hi) = (best.1 - step, best.1 + step);
    // A minimum: the difference is < 0 on the left, > 0 on the right. Where rounding hides
    // the bracket (margins ≲ 1e-12), the best sample is already within rounding of d_min.
    if slope(lo) < 0.0 && slope(hi) > 0.0 {
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if slope(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let t = 0.5 * (lo + hi);
        let d = dist(t);
        if d <= best.0 {
            best = (d, t);
        }
    }
    let theta = so3::wrap_angle(best.1);
    BruteFop {
        theta_min: theta,
        distance: dist(theta),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Unit, Vector3};

    /// R_m exp(θ0 κ) exp((π − m) u), u ⊥ κ: d_min = π − m at θ_min = θ0 (the algebra is in
    /// tests/geometry_degenerate_band.rs).
    fn band_case(m: f64) -> (Rot, Rot, Axis, f64) {
        let r_m = so3::exp(&Vector3::new(0.3, -1.1, 0.4));
        let k = Unit::new_normalize(Vector3::new(0.2, 0.9, -0.4));
        let (u, _) = so3::perpendicular_basis(&k);
        let theta0 = -2.5;
        let r_s = r_m * so3::exp(&(theta0 * k.into_inner())) * so3::exp(&((PI - m) * u));
        (r_m, r_s, k, theta0)
    }

    #[test]
    fn by_distance_is_exact_in_the_degenerate_band() {
        for m in [1e-4, 1e-7, 1e-9, 1e-12] {
            let (r_m, r_s, k, theta0) = band_case(m);
            let b = fop_brute_distance(&r_m, &r_s, &k, 180);
            assert!((b.distance - (PI - m)).abs() < 1e-14, "{m:e}: {b:?}");
            // θ is pinned like 1e-16/(m·h): well above the band, to ~1e-11.
            if m >= 1e-4 {
                assert!(so3::wrap_angle(b.theta_min - theta0).abs() < 1e-10, "{b:?}");
            }
        }
    }

    #[test]
    fn by_distance_agrees_with_the_trace_form_away_from_the_set() {
        let r_m = so3::exp(&Vector3::new(0.3, -1.1, 0.4));
        let r_s = so3::exp(&Vector3::new(-0.7, 0.2, 1.3));
        let k = Unit::new_normalize(Vector3::new(0.2, 0.9, -0.4));
        let a = fop_brute(&r_m, &r_s, &k, 720);
        let b = fop_brute_distance(&r_m, &r_s, &k, 720);
        assert!(
            so3::wrap_angle(a.theta_min - b.theta_min).abs() < 1e-9,
            "{a:?} {b:?}"
        );
        assert!((a.distance - b.distance).abs() < 1e-14, "{a:?} {b:?}");
        assert!(a.distance > 0.1 && PI - a.distance > 0.1, "{a:?}");
    }
}
