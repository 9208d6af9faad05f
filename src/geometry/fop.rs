//! The foot of perpendicular R⊥ from R_s to the curve γ_{R_m,κ}(θ) = R_m exp(θκ)
//! (paper Definitions 3–5, eq 9–11, Lemma 1 eq 13–17), computed two ways, and the
//! degenerate set where it is not unique.
//!
//! Both ways work on q = quat(R_mᵀR_s) (eq 18: the problem is the same as the distance
//! from exp(ω1) to the curve γ_{I,κ}).
//!
//! # The degenerate set
//! Write q = (w, v) with w ≥ 0, b = v·κ and c = ‖v × κ‖. Then on the curve the best
//! quaternion is (w, bκ)/s with s = √(w² + b²) = cos(d_min/2), and c = sin(d_min/2).
//! If s = 0 — R_mᵀR_s is a rotation by π about an axis ⊥ κ — every θ is at distance π and
//! R⊥ is not unique. The distance of R_mᵀR_s from that set (a circle in SO(3)) is exactly
//! π − d_min = 2·atan2(s, c), which we report as [`Fop::degenerate_margin`]. Near the set
//! θ_min moves by about 2/margin rad per rad of input, so below a documented threshold
//! ([`FopOptions::degenerate_below`]) the answer is reported [`Degeneracy::Degenerate`].
//! Every θ is then within the margin of optimal (d(θ) ∈ [π − margin, π]), and θ is:
//! - the caller's previous θ when there is one (a [`crate::geometry::Mapper`] with
//!   history, i.e. a stream or session), which keeps the mapping continuous where the
//!   closed form's θ would follow rounding noise; the cost is at most the margin in
//!   distance;
//! - without one, the closed form's own θ_min: optimal to rounding in distance (a fixed
//!   θ such as 0 would lose up to the margin), and determined to a few 1e-16/margin rad
//!   (~1e-9 at 1e-6, ~1e-3 at 1e-12);
//! - 0 (R⊥ = R_m, nothing discarded) without one where the reported margin is 0 to its
//!   resolution, one ulp of π (for the swing–twist form s = 0 or within rounding of it): every θ is at distance π
//!   there, and the closed form's θ is 0/0 or pure rounding noise.
//!
//! The result is always deterministic and finite.

use std::f64::consts::PI;

use nalgebra::{Quaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::so3::{self, Axis, Rot};

/// Default for [`FopOptions::degenerate_below`], in radians.
///
/// At a margin m, a rounding error of ~1e-16 in q moves θ_min by ~4e-16/m: at m = 1e-6
/// that is ~4e-10 rad, just inside the project's 1e-9 rad tolerance. Below it θ_min is
/// flagged degenerate: less well determined than that, and moved by input noise more
/// than a stream should follow (see the module docs for what θ is then).
pub const DEFAULT_DEGENERATE_BELOW: f64 = 1e-6;

/// Default for [`FopOptions::warn_below`], in radians: at 0.05 rad the FOP swings ~40 rad
/// per rad of master motion, which an operator sees as the slave wrist spinning.
pub const DEFAULT_WARN_BELOW: f64 = 0.05;

/// Lemma 1's branch test `log(R_c) × κ = 0` is done as `‖log(R_c) × κ‖ < PAPER_BRANCH_TOL`.
///
/// R_c is the midpoint of the shorter arc between exp(ω1) and its mirror exp(ω2); that
/// midpoint commutes with the π rotation about κ, so it is either on the curve (then the
/// cross product is 0) or a rotation by π about an axis ⊥ κ (then its log has norm π and
/// is ⊥ κ, so the cross product has norm π). No other value is possible, so the test
/// uses the midpoint π/2 as an absolute tolerance: it cannot be tipped by rounding, also
/// when R_c sits exactly on the cut ‖log‖ = π where the half-sphere rule picks the sign.
pub const PAPER_BRANCH_TOL: f64 = PI / 2.0;

/// How close R_mᵀR_s is to the degenerate set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Degeneracy {
    /// Unique, well-conditioned foot of perpendicular.
    #[default]
    Regular,
    /// Unique, but θ_min is sensitive (margin below [`FopOptions::warn_below`]).
    NearDegenerate,
    /// Margin below [`FopOptions::degenerate_below`]: θ_min is determined to no better
    /// than ~4e-16/margin rad (not at all at margin 0); θ is the previous one where the
    /// caller has one (see the module docs).
    Degenerate,
}

/// Options of the foot-of-perpendicular computation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FopOptions {
    /// Margin (rad) under which the case is [`Degeneracy::Degenerate`].
    pub degenerate_below: f64,
    /// Margin (rad) under which the case is [`Degeneracy::NearDegenerate`].
    pub warn_below: f64,
}

impl Default for FopOptions {
    fn default() -> Self {
        Self {
            degenerate_below: DEFAULT_DEGENERATE_BELOW,
            warn_below: DEFAULT_WARN_BELOW,
        }
    }
}

impl FopOptions {
    /// Classify a margin.
    pub fn classify(&self, margin: f64) -> Degeneracy {
        if margin < self.degenerate_below {
            Degeneracy::Degenerate
        } else if margin < self.warn_below {
            Degeneracy::NearDegenerate
        } else {
            Degeneracy::Regular
        }
    }
}

/// The foot of perpendicular and what goes with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fop {
    /// θ_min ∈ (−π, π] of eq 11.
    pub theta_min: f64,
    /// R⊥ = R_m exp(θ_min κ) (eq 10).
    pub r_perp: Rot,
    /// d∠(R_s, R⊥), the distance from R_s to the curve (eq 9), in [0, π].
    pub distance: f64,
    /// π − d∠(R_s, R⊥): the angle from R_mᵀR_s to the degenerate set.
    pub degenerate_margin: f64,
    /// Classification of the margin.
    pub status: Degeneracy,
}

/// Which closed form computes R⊥.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FopMethod {
    /// Swing–twist closed form (production path).
    #[default]
    Twist,
    /// Lemma 1 of the paper, literally (eq 13–17).
    Paper,
}

/// R_m exp(θκ) (eq 8) as a quaternion, without going through a generic exp.
pub fn on_curve(r_m: &Rot, kappa: &Axis, theta: f64) -> Rot {
    let (s, c) = (0.5 * theta).sin_cos();
    r_m * Rot::new_unchecked(Quaternion::new(c, s * kappa.x, s * kappa.y, s * kappa.z))
}

/// Foot of perpendicular by the swing–twist closed form.
///
/// With q = quat(R_mᵀR_s) = (w, v), w ≥ 0, b = v·κ: the quaternion of exp(θκ) is
/// (cos θ/2, sin θ/2 κ) and |⟨q, ·⟩| = |w cos θ/2 + b sin θ/2| = cos(d/2) is largest
/// for (cos θ/2, sin θ/2) ∝ (w, b), i.e. θ_min = 2·atan2(b, w) — the twist of q about
/// κ (Reynolds 2022). R⊥ = R_m·(w, bκ)/s needs no trigonometry at all.
///
/// `previous_theta` is used only in the degenerate case: `Some` finite θ is held (wrapped
/// into (−π, π]); `None` gives this θ_min, or 0 where the margin is 0 to its resolution (see the
/// module docs).
#[inline]
pub fn fop_twist(
    r_m: &Rot,
    r_s: &Rot,
    kappa: &Axis,
    opts: &FopOptions,
    previous_theta: Option<f64>,
) -> Fop {
    let q = r_m.inverse() * r_s;
    let q = q.quaternion();
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let k: &Vector3<f64> = kappa;
    let b = v.dot(k);
    let c = v.cross(k).norm();
    // |w|, |b| ≤ 1, so the plain root cannot overflow and is ~5× cheaper than hypot.
    let s = (w * w + b * b).sqrt();
    // One division serves the distance and R⊥ (divisions and roots are what this
    // function waits on). 1/0 = +∞ gives atan(+∞) = π/2 exactly, so d = π when s = 0
    // (then c = 1, so no 0·∞).
    let inv = 1.0 / s;
    // atan of a quotient instead of atan2: here the denominators are ≥ 0 (w ≥ 0 and
    // s ≥ 0), the only case where the two agree, and glibc's atan is ~2× faster than its
    // atan2. Accuracy stays ~1 ulp absolute.
    let distance = 2.0 * (c * inv).atan();
    // π − d is exact to ulp(π) ≈ 4e-16 absolute, all the classification needs, and saves
    // the second atan2 (margin = 2·atan2(s, c)).
    let margin = PI - distance;
    let status = opts.classify(margin);
    // margin = 0 covers s = 0 (then d = π exactly), also when the options put the
    // threshold at 0, and keeps 0/0 out of b/w below.
    if (status == Degeneracy::Degenerate || margin <= 0.0)
        && let Some(theta) = degenerate_theta(margin, previous_theta)
    {
        return degenerate_fop(r_m, r_s, kappa, margin, theta);
    }
    // 2·atan(b/w) ∈ [−π, π] (w = 0 gives ±∞ and ±π); only −π needs mapping into (−π, π].
    let theta = 2.0 * (b / w).atan();
    let theta = if theta <= -PI { PI } else { theta };
    let t = Quaternion::new(w * inv, b * inv * k.x, b * inv * k.y, b * inv * k.z);
    Fop {
        theta_min: theta,
        r_perp: r_m * Rot::new_unchecked(t),
        distance,
        degenerate_margin: margin,
        status,
    }
}

/// Intermediate quantities of Lemma 1 (eq 14–17), for the visualiser's construction view.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LemmaOne {
    /// ω1 = log(R_mᵀR_s) (eq 14).
    pub omega1: Vector3<f64>,
    /// ω2 = 2κᵀω1κ − ω1, the mirror of ω1 about the diameter θκ (eq 15).
    pub omega2: Vector3<f64>,
    /// ω̄ = log(exp(ω1)ᵀexp(ω2)) (eq 16).
    pub omega_bar: Vector3<f64>,
    /// R_c = exp(ω1)exp(ω̄/2), midpoint of the shorter arc (eq 17).
    pub r_c: Rot,
    /// `true` if the first branch of eq 13 was taken (R_c on the curve).
    pub first_branch: bool,
    /// R̄⊥ = R_mᵀR⊥ (eq 24), the FOP in the ball of R_mᵀR_s.
    pub r_perp_bar: Rot,
}

/// Lemma 1's construction, literally (eq 14–17 and 24).
///
/// In the degenerate case ω̄ = 0 and R_c is off the curve, so the second branch of eq 24
/// would divide by zero; then `r_perp_bar` is exp(ω1) itself (not on the curve), and
/// [`fop_paper`] replaces it according to the degenerate rule. Near that case ω̄ is short
/// and `r_perp_bar` is on the curve only to ~ε/margin.
pub fn lemma_one(r_m: &Rot, r_s: &Rot, kappa: &Axis) -> LemmaOne {
    let k: &Vector3<f64> = kappa;
    let r1 = r_m.inverse() * r_s;
    let omega1 = so3::log(&r1);
    let omega2 = 2.0 * k.dot(&omega1) * k - omega1;
    let omega_bar = so3::log(&(so3::exp(&omega1).inverse() * so3::exp(&omega2)));
    let r_c = so3::exp(&omega1) * so3::exp(&(0.5 * omega_bar));
    let first_branch = so3::log(&r_c).cross(k).norm() < PAPER_BRANCH_TOL;
    let r_perp_bar = if first_branch {
        r_c
    } else {
        let n = omega_bar.norm();
        if n > 0.0 {
            so3::exp(&omega1) * so3::exp(&(-(2.0 * PI - n) / (2.0 * n) * omega_bar))
        } else {
            so3::exp(&omega1)
        }
    };
    LemmaOne {
        omega1,
        omega2,
        omega_bar,
        r_c,
        first_branch,
        r_perp_bar,
    }
}

/// Foot of perpendicular by Lemma 1 of the paper (eq 13), as written.
///
/// θ_min is read back as κ·log(R̄⊥) (R̄⊥ lies on exp(θκ)). The distance is d∠(R_s, R⊥),
/// and the margin π − distance (0 where ω̄ = 0 off the curve). Degenerate cases follow the
/// same rule as [`fop_twist`], on this margin: the previous θ when given, else this θ_min
/// (with R⊥ rebuilt on the curve from it), else 0 where the margin is 0 to its resolution (one ulp of π).
pub fn fop_paper(
    r_m: &Rot,
    r_s: &Rot,
    kappa: &Axis,
    opts: &FopOptions,
    previous_theta: Option<f64>,
) -> Fop {
    let l = lemma_one(r_m, r_s, kappa);
    let k: &Vector3<f64> = kappa;
    // Both branches put R̄⊥ on exp(θκ); its log is θκ up to rounding.
    let theta = so3::wrap_angle(so3::log(&l.r_perp_bar).dot(k));
    let degenerate_case = !l.first_branch && l.omega_bar.norm() == 0.0;
    let r_perp = r_m * l.r_perp_bar;
    let distance = so3::distance(r_s, &r_perp);
    let margin = if degenerate_case { 0.0 } else { PI - distance };
    let status = opts.classify(margin);
    if status == Degeneracy::Degenerate || margin <= 0.0 {
        // Held, zero, or (no history, margin > 0) the Lemma's own θ; R⊥ is then rebuilt
        // on the curve from θ, because eq 24's second branch puts R̄⊥ on the curve only to
        // ~ε/margin here (it steers by the direction of the short ω̄).
        let theta = degenerate_theta(margin, previous_theta).unwrap_or(theta);
        return degenerate_fop(r_m, r_s, kappa, margin, theta);
    }
    Fop {
        theta_min: theta,
        r_perp,
        distance,
        degenerate_margin: margin,
        status,
    }
}

/// The resolution of a computed margin: π − d carries the rounding of d, one ulp of π
/// (2⁻⁵¹ ≈ 4.4e-16). A margin at or below it is 0 as far as the arithmetic can tell: the
/// input is on the degenerate set and its θ_min is noise.
const MARGIN_RESOLUTION: f64 = 2.0 * f64::EPSILON;

/// θ of a [`Degeneracy::Degenerate`] case, where it is not the closed form's own (see the
/// module docs): `previous_theta` (wrapped) when it is finite; else 0 when the margin is
/// 0 to its resolution ([`MARGIN_RESOLUTION`]: every θ is at distance π); else `None`,
/// meaning the closed form's θ_min.
fn degenerate_theta(margin: f64, previous_theta: Option<f64>) -> Option<f64> {
    match previous_theta {
        Some(t) if t.is_finite() => Some(so3::wrap_angle(t)),
        _ if margin <= MARGIN_RESOLUTION => Some(0.0),
        _ => None,
    }
}

/// A [`Degeneracy::Degenerate`] answer at a given θ: R⊥ = R_m exp(θκ) and the distance
/// from R_s to it.
#[cold]
fn degenerate_fop(r_m: &Rot, r_s: &Rot, kappa: &Axis, margin: f64, theta: f64) -> Fop {
    let r_perp = on_curve(r_m, kappa, theta);
    let distance = so3::distance(r_s, &r_perp);
    Fop {
        theta_min: theta,
        r_perp,
        distance,
        degenerate_margin: margin,
        status: Degeneracy::Degenerate,
    }
}

/// Foot of perpendicular by the chosen closed form.
#[inline]
pub fn fop(
    method: FopMethod,
    r_m: &Rot,
    r_s: &Rot,
    kappa: &Axis,
    opts: &FopOptions,
    previous_theta: Option<f64>,
) -> Fop {
    match method {
        FopMethod::Twist => fop_twist(r_m, r_s, kappa, opts, previous_theta),
        FopMethod::Paper => fop_paper(r_m, r_s, kappa, opts, previous_theta),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::so3::axis_from;

    #[test]
    fn on_the_curve_is_its_own_foot() {
        let r_m = so3::exp(&Vector3::new(0.2, -0.7, 0.4));
        let k = axis_from("k", [0.3, 0.1, -0.9]).unwrap();
        for th in [-3.0, -1.0, 0.0, 0.5, 3.1] {
            let r_s = on_curve(&r_m, &k, th);
            for m in [FopMethod::Twist, FopMethod::Paper] {
                let f = fop(m, &r_m, &r_s, &k, &FopOptions::default(), None);
                assert!((f.theta_min - th).abs() < 1e-12, "{m:?} {th} {f:?}");
                assert!(f.distance < 1e-12);
            }
        }
    }

    #[test]
    fn exactly_degenerate_is_finite_and_keeps_previous() {
        let r_m = Rot::identity();
        let k = axis_from("k", [0.0, 0.0, 1.0]).unwrap();
        let r_s = Rot::new_unchecked(Quaternion::new(0.0, 1.0, 0.0, 0.0));
        for m in [FopMethod::Twist, FopMethod::Paper] {
            let f = fop(m, &r_m, &r_s, &k, &FopOptions::default(), None);
            assert_eq!(f.status, Degeneracy::Degenerate);
            assert_eq!(f.theta_min, 0.0);
            assert!((f.distance - PI).abs() < 1e-15);
            let f = fop(m, &r_m, &r_s, &k, &FopOptions::default(), Some(0.7));
            assert_eq!(f.theta_min, 0.7);
            assert!(f.r_perp.coords.iter().all(|x| x.is_finite()));
        }
    }
}
