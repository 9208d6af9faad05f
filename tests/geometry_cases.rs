//! Fixed hard cases in the style of Sophus' test_so3: every edge of SO(3) that the
//! mapping meets, with the expected answers derived by hand.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use iom_viz::geometry::{
    Axis, Degeneracy, FopMethod, FopOptions, MapInput, Method, Rot,
    brute::fop_brute,
    fop::{fop, lemma_one},
    mapping::{EpdmAxis, kappa_from_q5, map, scaled_kappa},
    so3::{self, rot_from_wxyz, rot_to_wxyz, wrap_angle},
};
use nalgebra::{Quaternion, Unit, Vector3};

fn ax(x: f64, y: f64, z: f64) -> Axis {
    Unit::new_normalize(Vector3::new(x, y, z))
}

fn q(w: f64, x: f64, y: f64, z: f64) -> Rot {
    Rot::from_quaternion(Quaternion::new(w, x, y, z))
}

/// A unit vector ⊥ κ.
fn perp(k: &Axis) -> Vector3<f64> {
    let a = if k.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    k.cross(&a).normalize()
}

/// Check both closed forms (and the brute force where it is well-conditioned) against
/// an expected θ and distance.
fn check(r_m: &Rot, r_s: &Rot, k: &Axis, theta: f64, dist: f64, tol: f64) {
    let o = FopOptions::default();
    for m in [FopMethod::Twist, FopMethod::Paper] {
        let f = fop(m, r_m, r_s, k, &o, None);
        // θ_min is conditioned like 2/margin near the degenerate set (see geometry::fop).
        let tol_theta = tol / (PI - dist).min(1.0);
        assert!(
            wrap_angle(f.theta_min - theta).abs() <= tol_theta,
            "{m:?}: θ {} expected {theta} (diff {:e})",
            f.theta_min,
            wrap_angle(f.theta_min - theta)
        );
        assert!(
            (f.distance - dist).abs() <= tol,
            "{m:?}: d {} expected {dist}",
            f.distance
        );
        assert!(f.theta_min > -PI && f.theta_min <= PI);
        // R⊥ is on the curve and at the reported distance.
        let e = so3::log(&so3::between(r_m, &f.r_perp));
        assert!(e.cross(k).norm() <= 1e-12, "{m:?}: R⊥ off the curve");
        assert!((so3::distance(r_s, &f.r_perp) - f.distance).abs() <= 1e-12);
    }
    if PI - dist > 0.05 {
        let b = fop_brute(r_m, r_s, k, 720);
        assert!(
            wrap_angle(b.theta_min - theta).abs() <= tol.max(1e-9),
            "brute {b:?}"
        );
    }
}

#[test]
fn identity() {
    for k in [ax(1.0, 0.0, 0.0), ax(0.3, -0.2, 0.9)] {
        check(&Rot::identity(), &Rot::identity(), &k, 0.0, 0.0, 0.0);
    }
}

#[test]
fn tiny_angles() {
    let k = ax(0.0, 0.6, 0.8);
    let u = Vector3::new(1.0, 2.0, -2.0).normalize();
    for a in [1e-12f64, 1e-6] {
        let r_s = so3::exp(&(a * u));
        // q = (cos a/2, sin a/2 u): θ = 2 atan2(sin(a/2) u·κ, cos(a/2)), d = 2 atan2(sin(a/2)|u×κ|, s)
        let (s, c) = (0.5 * a).sin_cos();
        let b = s * u.dot(&k);
        let theta = 2.0 * b.atan2(c);
        let dist = 2.0 * (s * u.cross(&k).norm()).atan2(c.hypot(b));
        check(&Rot::identity(), &r_s, &k, theta, dist, 1e-15 * a.max(1e-3));
        assert!(
            theta.abs() > 0.0 && dist > 0.0,
            "tiny angles must not be flushed to zero"
        );
    }
}

#[test]
fn along_and_across_kappa() {
    let r_m = so3::exp(&Vector3::new(0.4, -1.1, 0.3));
    let k = ax(-0.2, 0.5, 0.8);
    // κ ∥ ω1: R_s on the curve, distance 0, θ = the angle.
    for a in [1e-9, 0.7, PI - 1e-9, -2.5] {
        let r_s = r_m * so3::exp(&(a * k.into_inner()));
        check(&r_m, &r_s, &k, a, 0.0, 1e-14);
    }
    // κ ⊥ ω1: nothing to discard along κ, θ = 0, d = |ω1|.
    let u = perp(&k);
    for a in [1e-9, 0.7, PI - 1e-3] {
        let r_s = r_m * so3::exp(&(a * u));
        check(&r_m, &r_s, &k, 0.0, a, 1e-14);
    }
}

/// R_mᵀR_s = exp(θ0 κ)·exp(d u), u ⊥ κ, has θ_min = θ0 and d_min = d exactly.
fn construct(r_m: &Rot, k: &Axis, theta0: f64, d: f64) -> Rot {
    r_m * so3::exp(&(theta0 * k.into_inner())) * so3::exp(&(d * perp(k)))
}

#[test]
fn lemma_one_switches_branch_at_half_pi() {
    let r_m = so3::exp(&Vector3::new(-0.3, 0.2, 1.4));
    let k = ax(0.1, 0.9, -0.4);
    for theta0 in [-2.9, -0.4, 0.0, 1.3, PI] {
        for d in [
            FRAC_PI_2 - 1e-6,
            FRAC_PI_2 - 1e-9,
            FRAC_PI_2,
            FRAC_PI_2 + 1e-9,
            FRAC_PI_2 + 1e-6,
        ] {
            let r_s = construct(&r_m, &k, theta0, d);
            check(&r_m, &r_s, &k, theta0, d, 1e-13);
            let l = lemma_one(&r_m, &r_s, &k);
            // Shorter-arc midpoint on the curve iff d ≤ π/2 (exactly at π/2 either may be).
            if (d - FRAC_PI_2).abs() > 1e-12 {
                assert_eq!(l.first_branch, d < FRAC_PI_2, "θ0 {theta0} d {d}");
            }
        }
    }
}

#[test]
fn near_pi() {
    let k = ax(0.0, 0.0, 1.0);
    // A rotation by π − 1e-9 about an axis between κ and its perpendicular.
    let u = Vector3::new(1.0, 0.0, 1.0).normalize();
    let r_s = so3::exp(&((PI - 1e-9) * u));
    let (s, c) = (0.5 * (PI - 1e-9)).sin_cos();
    let b = s * u.dot(&k);
    check(
        &Rot::identity(),
        &r_s,
        &k,
        2.0 * b.atan2(c),
        2.0 * (s * u.cross(&k).norm()).atan2(c.hypot(b)),
        1e-14,
    );
}

#[test]
fn exact_pi_on_both_halves_of_the_boundary() {
    let k = ax(0.3, 0.4, -0.5);
    for u in [
        Vector3::x(),
        Vector3::y(),
        Vector3::z(),
        Vector3::new(1.0, 1.0, 0.0).normalize(),
        Vector3::new(0.0, -1.0, 1.0).normalize(),
        Vector3::new(0.3, 0.4, -0.5).normalize(),
    ] {
        let a = q(0.0, u.x, u.y, u.z);
        let b = q(0.0, -u.x, -u.y, -u.z);
        // The same rotation, so one rotation vector (on the kept half) and one output.
        let (la, lb) = (so3::log(&a), so3::log(&b));
        assert_eq!(la, lb);
        assert!((la.norm() - PI).abs() < 1e-15);
        assert!(!so3::on_excluded_half_sphere(&la));
        assert_eq!(rot_to_wxyz(&a), rot_to_wxyz(&b));
        for m in Method::ALL {
            let i = |r_s| MapInput {
                r_m: Rot::identity(),
                r_s,
                kappa: k,
                p_m: Vector3::zeros(),
            };
            let oa = map(m, &i(a), &FopOptions::default(), None);
            let ob = map(m, &i(b), &FopOptions::default(), None);
            assert_eq!(
                rot_to_wxyz(&oa.r_sd),
                rot_to_wxyz(&ob.r_sd),
                "{m} at π about {u:?}"
            );
            assert_eq!(oa.theta_min, ob.theta_min);
        }
        // θ_min of a π rotation on the curve itself is π (not −π).
        if u == k.into_inner() {
            check(&Rot::identity(), &a, &k, PI, 0.0, 1e-15);
        }
    }
    let on_curve = q(0.0, k.x, k.y, k.z);
    let f = fop(
        FopMethod::Twist,
        &Rot::identity(),
        &on_curve,
        &k,
        &FopOptions::default(),
        None,
    );
    assert_eq!(f.theta_min, PI);
}

#[test]
fn sophus_hard_quaternions() {
    // (w = 1e-12, 0, 1, 0): ≈ π about y; (−1, 1e-5, 0, 0): a small rotation, w < 0.
    let k = ax(1.0, 1.0, 0.0);
    for r_s in [q(1e-12, 0.0, 1.0, 0.0), q(-1.0, 1e-5, 0.0, 0.0)] {
        let w = so3::log(&r_s);
        assert!(w.norm() <= PI);
        assert!(so3::distance(&so3::exp(&w), &r_s) < 1e-15);
        let qq = r_s.quaternion();
        let (w0, v) = if qq.w < 0.0 {
            (-qq.w, -qq.imag())
        } else {
            (qq.w, qq.imag())
        };
        let b = v.dot(&k);
        check(
            &Rot::identity(),
            &r_s,
            &k,
            2.0 * b.atan2(w0),
            2.0 * v.cross(&k).norm().atan2(w0.hypot(b)),
            1e-14,
        );
    }
    // exp at and near 0, and exp(π, 0, 0).
    assert_eq!(so3::exp(&Vector3::zeros()), Rot::identity());
    let e = so3::exp(&Vector3::new(1e-5, 0.0, 0.0));
    assert!((so3::angle(&e) - 1e-5).abs() < 1e-20);
    assert_eq!(
        so3::log(&so3::exp(&Vector3::new(PI, 0.0, 0.0))),
        Vector3::new(PI, 0.0, 0.0)
    );
    // A tangent longer than π wraps: exp(1.5π x) = exp(−0.5π x).
    let long = so3::exp(&Vector3::new(1.5 * PI, 0.0, 0.0));
    assert!((so3::log(&long) - Vector3::new(-0.5 * PI, 0.0, 0.0)).norm() < 1e-15);
    // Conjugated π rotations stay π rotations with the conjugated axis.
    let c = so3::exp(&Vector3::new(0.3, -0.8, 0.2));
    let pi_x = so3::exp(&Vector3::new(PI, 0.0, 0.0));
    let conj = c * pi_x * c.inverse();
    assert!((so3::angle(&conj) - PI).abs() < 1e-15);
    let axis = c * Vector3::x();
    assert!(so3::log(&conj).normalize().cross(&axis).norm() < 1e-14);
}

#[test]
fn near_degenerate_and_degenerate() {
    let r_m = so3::exp(&Vector3::new(0.5, 0.5, -0.2));
    let k = ax(0.7, -0.1, 0.7);
    let o = FopOptions::default();
    // Margin 1e-3: unique, near-degenerate, still exact.
    let r_s = construct(&r_m, &k, 0.9, PI - 1e-3);
    check(&r_m, &r_s, &k, 0.9, PI - 1e-3, 1e-12);
    let f = fop(FopMethod::Twist, &r_m, &r_s, &k, &o, None);
    assert_eq!(f.status, Degeneracy::NearDegenerate);
    assert!((f.degenerate_margin - 1e-3).abs() < 1e-12);
    // Margin 1e-7: below the threshold, degenerate; the previous θ is kept.
    let r_s = construct(&r_m, &k, 0.9, PI - 1e-7);
    for m in [FopMethod::Twist, FopMethod::Paper] {
        let f = fop(m, &r_m, &r_s, &k, &o, None);
        assert_eq!(f.status, Degeneracy::Degenerate, "{m:?}");
        let g = fop(m, &r_m, &r_s, &k, &o, Some(-1.0));
        assert_eq!(g.theta_min, -1.0);
        assert!(g.distance >= PI - 2e-7);
    }
    // Exactly degenerate: π about u ⊥ κ.
    let u = perp(&k);
    let r_s = r_m * q(0.0, u.x, u.y, u.z);
    for m in [FopMethod::Twist, FopMethod::Paper] {
        let f = fop(m, &r_m, &r_s, &k, &o, None);
        assert_eq!(f.status, Degeneracy::Degenerate);
        assert_eq!(f.theta_min, 0.0);
        assert!(f.degenerate_margin < 1e-15);
        assert!((f.distance - PI).abs() < 1e-15);
    }
    // Continuity through the set with a stateful mapper: θ never jumps.
    let mut mapper = iom_viz::geometry::Mapper::new(Method::Iom);
    let mut last: Option<f64> = None;
    for i in -50..=50 {
        let e = i as f64 * 1e-9;
        let r_s = construct(&r_m, &k, 0.4, PI - 1e-8 + e);
        let out = mapper.map(&MapInput {
            r_m,
            r_s,
            kappa: k,
            p_m: Vector3::zeros(),
        });
        let t = out.theta_min.unwrap();
        if let Some(l) = last {
            assert!(wrap_angle(t - l).abs() < 1e-12, "jump at {i}");
        }
        last = Some(t);
    }
}

/// The three configurations of Fig. 8: κ from q5 = 0, π/4, π/2 (eq 27).
#[test]
fn fig8_configurations() {
    let r_m = so3::exp(&Vector3::new(0.2, -0.3, 0.25));
    for q5 in [0.0, FRAC_PI_4, FRAC_PI_2] {
        let k = kappa_from_q5(q5);
        assert!((k.norm() - 1.0).abs() < 1e-15);
        assert!(k.y == 0.0);
        let r_s = construct(&r_m, &k, -0.35, 0.6);
        check(&r_m, &r_s, &k, -0.35, 0.6, 1e-14);
        // eq 31: κ̄ = θ_min κ for IOM.
        let out = map(
            Method::Iom,
            &MapInput {
                r_m,
                r_s,
                kappa: k,
                p_m: Vector3::zeros(),
            },
            &FopOptions::default(),
            None,
        );
        let kb = scaled_kappa(&r_m, &out.r_sd, &k);
        assert!((kb - out.theta_min.unwrap() * k.into_inner()).norm() < 1e-14);
    }
}

/// Section VI-C: with the wrist aligned to the base (R_s = I), EPDM-x discards almost
/// exactly the κ part at configuration 1 (κ = x), but at configuration 3 (κ = −z ⊥ x) it
/// discards a part ⊥ κ and keeps the unreachable rotation about κ.
#[test]
fn epdm_breaks_at_configuration_3() {
    let r_s = Rot::identity();
    let mut worst1: f64 = 0.0;
    let mut best3 = f64::INFINITY;
    for (i, w) in [
        Vector3::new(0.2, 0.1, -0.15),
        Vector3::new(-0.1, 0.25, 0.05),
        Vector3::new(0.15, -0.2, 0.2),
    ]
    .iter()
    .enumerate()
    {
        let r_m = so3::exp(w);
        for (cfg, q5) in [(1, 0.0), (3, FRAC_PI_2)] {
            let k = kappa_from_q5(q5);
            let inp = MapInput {
                r_m,
                r_s,
                kappa: k,
                p_m: Vector3::zeros(),
            };
            let e = map(
                Method::Epdm(EpdmAxis::X),
                &inp,
                &FopOptions::default(),
                None,
            );
            let disc = so3::log(&so3::between(&r_m, &e.r_sd));
            let misalign = disc.cross(&k).norm().atan2(disc.dot(&k).abs());
            // What of R_sd the slave cannot follow: the rotation about κ it asks for.
            let iom = map(Method::Iom, &inp, &FopOptions::default(), None);
            let unreachable = so3::distance(&iom.r_sd, &e.r_sd);
            if cfg == 1 {
                worst1 = worst1.max(misalign);
                // Second order in the master rotation (~0.25 rad here): small.
                assert!(unreachable < 0.03, "case {i}: {unreachable}");
            } else {
                best3 = best3.min(misalign);
                // First order: the whole rotation about κ = −z is kept.
                assert!(unreachable > 0.1, "case {i}: EPDM-x keeps the κ rotation");
            }
        }
    }
    // The discarded rotation is near ±κ at configuration 1 (its error is relative to the
    // master rotation, second order) and nearly ⊥ κ at configuration 3.
    assert!(worst1 < 0.2, "config 1 misalignment {worst1}");
    assert!(best3 > 1.3, "config 3 misalignment {best3}");
}

#[test]
fn bad_input_is_typed() {
    use iom_viz::geometry::GeometryError as E;
    assert!(matches!(
        rot_from_wxyz("r", [0.0, 0.0, 0.0, 0.0]),
        Err(E::ZeroQuaternion { .. })
    ));
    assert!(matches!(
        rot_from_wxyz("r", [1.0, f64::INFINITY, 0.0, 0.0]),
        Err(E::NonFinite { .. })
    ));
    assert!(matches!(
        rot_from_wxyz("r", [1.01, 0.0, 0.0, 0.0]),
        Err(E::NotUnit { .. })
    ));
    let r = rot_from_wxyz("r", [1.0005, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(r.quaternion().w, 1.0);
    assert!(matches!(
        so3::axis_from("k", [0.0, -0.0, 0.0]),
        Err(E::ZeroAxis { .. })
    ));
    assert!(matches!(
        so3::axis_from("k", [f64::NAN, 1.0, 0.0]),
        Err(E::NonFinite { .. })
    ));
    let k = so3::axis_from("k", [0.0, 3.0, 4.0]).unwrap();
    assert!((k.into_inner() - Vector3::new(0.0, 0.6, 0.8)).norm() < 1e-16);
    let msg = rot_from_wxyz("r_m", [2.0, 0.0, 0.0, 0.0])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("r_m") && msg.contains("norm 2"), "{msg}");
}
