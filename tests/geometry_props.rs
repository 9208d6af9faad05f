//! Property tests of the geometry core against independent computation.
//!
//! Tolerance: 1e-9 rad, on cases whose margin from the degenerate set is at least
//! `MARGIN` (near the set θ_min is ill-conditioned by ~2/margin; see `geometry::fop`).

#[path = "geometry_support/mod.rs"]
mod geometry_support;

use std::f64::consts::PI;

use geometry_support::{axis, rot};
use iom_viz::geometry::{
    Degeneracy, FopMethod, FopOptions, MapInput, Method, Rot,
    brute::fop_brute,
    curve::{missing_dof_curve, perpendicular_curve},
    fop::{fop, fop_paper, fop_twist},
    mapping::map,
    so3::{self, wrap_angle},
};
use nalgebra::{Quaternion, Unit, Vector3};
use proptest::prelude::*;

const TOL: f64 = 1e-9;
const MARGIN: f64 = 0.05;

fn angle_diff(a: f64, b: f64) -> f64 {
    wrap_angle(a - b).abs()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn twist_paper_and_brute_force_agree(r_m in rot(), r_s in rot(), k in axis()) {
        let o = FopOptions::default();
        let t = fop_twist(&r_m, &r_s, &k, &o, None);
        prop_assume!(t.degenerate_margin > MARGIN);
        let p = fop_paper(&r_m, &r_s, &k, &o, None);
        let b = fop_brute(&r_m, &r_s, &k, 720);
        prop_assert!(angle_diff(t.theta_min, p.theta_min) < TOL, "twist {t:?} paper {p:?}");
        prop_assert!(angle_diff(t.theta_min, b.theta_min) < TOL, "twist {t:?} brute {b:?}");
        prop_assert!(so3::distance(&t.r_perp, &p.r_perp) < TOL);
        prop_assert!((t.distance - b.distance).abs() < TOL);
        prop_assert!((t.distance - p.distance).abs() < TOL);
        // The margin against two expressions that do not go through π − d: π minus the
        // brute force's matrix distance, and the closed form 2·atan2(s, c) of the degenerate
        // set's distance (see geometry::fop), from q = quat(R_mᵀR_s) here.
        // Measured over 2000 cases: ≤ 8.9e-16 and ≤ 4.4e-16 (1 ulp of π).
        let from_brute = PI - b.distance;
        prop_assert!((t.degenerate_margin - from_brute).abs() < 4e-15, "margin {} vs π − brute {from_brute}", t.degenerate_margin);
        let q = (r_m.inverse() * r_s).into_inner();
        let kv = k.into_inner();
        // s = √(w² + b²) and c = ‖v × κ‖ are unchanged by q → −q, so no sign choice.
        let (s, c) = (q.w.hypot(q.imag().dot(&kv)), q.imag().cross(&kv).norm());
        let closed = 2.0 * s.atan2(c);
        prop_assert!((t.degenerate_margin - closed).abs() < 2e-15, "margin {} vs 2·atan2(s, c) {closed}", t.degenerate_margin);
        prop_assert!(t.theta_min > -PI && t.theta_min <= PI);
        prop_assert!(p.theta_min > -PI && p.theta_min <= PI);
    }

    /// Nearer the degenerate set the two closed forms still agree, to a tolerance that
    /// grows like the conditioning 1/margin.
    #[test]
    fn closed_forms_agree_near_degenerate(r_m in rot(), k in axis(), u in axis(), e in 1e-5f64..0.05, th in -PI..PI) {
        // R_mᵀR_s = exp(θκ)·exp((π − e)u⊥): margin e by construction.
        let up = u.cross(&k);
        prop_assume!(up.norm() > 1e-3);
        let uperp = Unit::new_normalize(up);
        let r_s = r_m * so3::exp(&(th * k.into_inner())) * so3::exp(&((PI - e) * uperp.into_inner()));
        let o = FopOptions::default();
        let t = fop_twist(&r_m, &r_s, &k, &o, None);
        let p = fop_paper(&r_m, &r_s, &k, &o, None);
        // Rounding of the construction and of π − d only: measured ≤ 1.6e-15.
        prop_assert!((t.degenerate_margin - e).abs() < 8e-15, "margin {} vs {e}", t.degenerate_margin);
        prop_assert!(angle_diff(t.theta_min, p.theta_min) < 1e-12 / e);
        prop_assert!(angle_diff(t.theta_min, th) < 1e-12 / e);
    }

    /// The paper's claims for IOM: log(R_mᵀR_sd) ∥ κ, and R_sd is the closest point of the
    /// curve (eq 11): no θ is closer to R_s.
    #[test]
    fn iom_discards_only_kappa_and_is_closest(r_m in rot(), r_s in rot(), k in axis(), th in -PI..PI) {
        for m in [Method::Iom, Method::IomPaper] {
            let out = map(m, &MapInput { r_m, r_s, kappa: k, p_m: Vector3::zeros() }, &FopOptions::default(), None);
            let e = so3::log(&so3::between(&r_m, &out.r_sd));
            prop_assert!(e.cross(&k).norm() < TOL, "{m}: {e:?} not along {k:?}");
            // The distance of the R_sd returned, not the distance reported with it.
            let d = so3::distance(&r_s, &out.r_sd);
            let other = so3::distance(&r_s, &missing_dof_curve(&r_m, &k, th));
            prop_assert!(d <= other + 1e-12, "{m}: {d} > {other} at θ={th}");
            for i in 0..64 {
                let t = -PI + (i as f64 + 0.5) * PI / 32.0;
                prop_assert!(d <= so3::distance(&r_s, &missing_dof_curve(&r_m, &k, t)) + 1e-12);
            }
            // And the reported distance is that one (measured ≤ 6.7e-16).
            prop_assert!((out.distance - d).abs() < 4e-15, "{m}: reported {} vs {d}", out.distance);
        }
    }

    /// The perpendicular curve (eq 12) runs from R_s to R⊥ at constant speed, and is
    /// perpendicular to the curve at R⊥: moving along the curve from R⊥ only increases the
    /// distance to second order.
    #[test]
    fn perpendicular_curve_is_the_shortest_path(r_m in rot(), r_s in rot(), k in axis()) {
        let f = fop_twist(&r_m, &r_s, &k, &FopOptions::default(), None);
        prop_assume!(f.degenerate_margin > MARGIN);
        prop_assert!(so3::distance(&perpendicular_curve(&r_s, &f.r_perp, 0.0), &r_s) < 1e-12);
        prop_assert!(so3::distance(&perpendicular_curve(&r_s, &f.r_perp, 1.0), &f.r_perp) < 1e-12);
        let half = perpendicular_curve(&r_s, &f.r_perp, 0.5);
        prop_assert!((so3::distance(&r_s, &half) - 0.5 * f.distance).abs() < 1e-12);
        let h = 1e-4;
        let dp = so3::distance(&r_s, &missing_dof_curve(&r_m, &k, f.theta_min + h)) - f.distance;
        let dm = so3::distance(&r_s, &missing_dof_curve(&r_m, &k, f.theta_min - h)) - f.distance;
        prop_assert!(dp >= -1e-13 && dm >= -1e-13);
        prop_assert!((dp - dm).abs() < 1e-10, "first-order term {}", (dp - dm) / (2.0 * h));
    }

    /// Never NaN, for any finite input, every method, with or without a previous θ.
    #[test]
    fn no_nan(r_m in rot(), r_s in rot(), k in axis(), prev in proptest::option::of(-10.0f64..10.0)) {
        for m in Method::ALL {
            let out = map(m, &MapInput { r_m, r_s, kappa: k, p_m: Vector3::new(1.0, 2.0, 3.0) }, &FopOptions::default(), prev);
            prop_assert!(out.r_sd.coords.iter().all(|x| x.is_finite()));
            prop_assert!(out.distance.is_finite());
            prop_assert!(out.theta_min.is_none_or(|t| t.is_finite() && t > -PI && t <= PI));
        }
    }

    /// Exact degenerate cases (R_mᵀR_s a π rotation about an axis ⊥ κ) are finite,
    /// reported, deterministic and keep the previous θ.
    #[test]
    fn degenerate_cases(r_m in rot(), k in axis(), u in axis(), prev in -PI..PI) {
        let uperp = k.cross(&u);
        prop_assume!(uperp.norm() > 1e-3);
        let uperp = uperp.normalize();
        let r_s = r_m * Rot::new_unchecked(Quaternion::new(0.0, uperp.x, uperp.y, uperp.z));
        for fm in [FopMethod::Twist, FopMethod::Paper] {
            let o = FopOptions::default();
            let a = fop(fm, &r_m, &r_s, &k, &o, None);
            let b = fop(fm, &r_m, &r_s, &k, &o, None);
            prop_assert_eq!(a, b);
            prop_assert_eq!(a.status, Degeneracy::Degenerate);
            // Exactly degenerate up to the rounding of R_m·q and R_mᵀR_s: margin measured
            // ≤ 1.8e-15 and |d − π| ≤ 4.4e-16 (any θ is then within the margin of π).
            prop_assert!(a.degenerate_margin < 1e-14, "margin {}", a.degenerate_margin);
            prop_assert!((a.distance - PI).abs() < 1e-14, "distance {}", a.distance);
            let c = fop(fm, &r_m, &r_s, &k, &o, Some(prev));
            prop_assert!(angle_diff(c.theta_min, prev) < 1e-15);
            prop_assert!(so3::distance(&c.r_perp, &missing_dof_curve(&r_m, &k, prev)) < 1e-12);
        }
    }

    #[test]
    fn exp_log_round_trip(q in rot()) {
        let w = so3::log(&q);
        prop_assert!(w.norm() <= PI);
        // Near π the angle itself is only representable to ulp(π) ≈ 4.4e-16, so a
        // round trip is exact to a few of those.
        prop_assert!(so3::distance(&so3::exp(&w), &q) < 4e-15);
        prop_assert!((so3::angle(&q) - w.norm()).abs() < 1e-15);
    }

    #[test]
    fn log_exp_inside_the_ball(w in (-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), r in 0.0f64..(PI - 1e-6)) {
        let v = Vector3::new(w.0, w.1, w.2);
        prop_assume!(v.norm() > 1e-6);
        let v = v.normalize() * r;
        prop_assert!((so3::log(&so3::exp(&v)) - v).norm() < 1e-14);
    }

    /// Proposition 1 (eq 5) and the agreement of eq 4 with eq 6 away from 0 and π.
    #[test]
    fn distance_is_invariant_and_matches_trace(a in rot(), b in rot(), c in rot()) {
        let d = so3::distance(&a, &b);
        prop_assert!((so3::distance(&(c * a), &(c * b)) - d).abs() < 1e-14);
        prop_assume!(d > 1e-3 && d < PI - 1e-3);
        let m = so3::to_matrix(&a).transpose() * so3::to_matrix(&b);
        let d6 = ((m.trace() - 1.0) / 2.0).clamp(-1.0, 1.0).acos();
        prop_assert!((d - d6).abs() < 1e-10);
    }

    #[test]
    fn matrix_round_trip(q in rot()) {
        prop_assert!(so3::distance(&so3::from_matrix(&so3::to_matrix(&q)), &q) < 1e-15);
    }
}
