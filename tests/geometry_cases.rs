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

/// R_s = R_m exp(θ0 κ) exp(φ u) with u ⊥ κ (unit) and |φ| < π: θ_min = θ0 (wrapped into
/// (−π, π]) and d_min = |φ|, so the margin from the degenerate set is π − |φ|.
///
/// With c0, s0 = cos, sin θ0/2 and cφ, sφ = cos, sin φ/2, q = quat(R_mᵀR_s) is
/// (c0, s0κ)(cφ, sφu) = (c0cφ, c0sφ u + s0cφ κ + s0sφ κ×u) since κ·u = 0. So
/// w = c0cφ, b = v·κ = s0cφ and v × κ = sφ(c0 u×κ + s0 u) (using (κ×u)×κ = u), whose norm
/// is |sφ| (u×κ and u are orthonormal). cφ > 0, so (w, b) ∝ ±(c0, s0): the best point of
/// the curve, ∝ (w, bκ), is exp(θ0κ), at distance 2·atan2(|sφ|, cφ) = |φ|. These are the
/// expected values; the code under test never sees θ0 or φ.
fn construct(r_m: &Rot, k: &Axis, theta0: f64, phi: f64) -> Rot {
    r_m * so3::exp(&(theta0 * k.into_inner())) * so3::exp(&(phi * perp(k)))
}

/// Tolerance of the brute force's θ and distance (absolute). It pins θ by the sign change
/// of a trace difference whose rounding is ~1e-16 (see `geometry::brute`), so its error is
/// absolute, not relative to θ: measured ≤ 9e-16 on every case here. 4e-15 is under 1% of
/// the smallest non-zero θ and distance checked (6e-13 and 8e-13 in `tiny_angles`), so a
/// brute force that flushed them to 0, or got them wrong by 1%, fails.
const BRUTE_TOL: f64 = 4e-15;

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
            wrap_angle(b.theta_min - theta).abs() <= BRUTE_TOL.max(tol),
            "brute {b:?}, expected θ {theta}"
        );
        assert!(
            (b.distance - dist).abs() <= BRUTE_TOL.max(tol),
            "brute {b:?}, expected d {dist}"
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
    // R_m = I: a general R_m would add ~1e-16 of absolute rounding to R_mᵀR_s, which is
    // all of a 1e-12 rad rotation's precision.
    for a in [1e-12f64, 1e-6] {
        // A rotation of ~a split into a twist −0.6a about κ and a swing 0.8a ⊥ κ.
        let (theta0, phi) = (-0.6 * a, 0.8 * a);
        let r_s = construct(&Rot::identity(), &k, theta0, phi);
        // With R_m = I every rounding is relative to a, so the answers are exact to a few
        // ulps of θ0 and φ (measured: 1 ulp); 4e-16·a is ~4 ulps.
        check(&Rot::identity(), &r_s, &k, theta0, phi, 4e-16 * a);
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
    let r_m = so3::exp(&Vector3::new(0.3, -0.2, 0.5));
    let k = ax(0.0, 0.0, 1.0);
    // A twist of ±(π − 2e-9) and a swing of π/2: R_mᵀR_s is a rotation by π − ~1.4e-9
    // (w = cos(θ0/2)·cos(π/4) ≈ 7e-10), next to the cut ‖ω‖ = π, and far from the
    // degenerate set (margin π/2).
    for theta0 in [PI - 2e-9, -(PI - 2e-9), PI] {
        let r_s = construct(&r_m, &k, theta0, FRAC_PI_2);
        let angle = so3::angle(&so3::between(&r_m, &r_s));
        assert!(angle > PI - 2e-9, "not near π: {angle}");
        check(&r_m, &r_s, &k, theta0, FRAC_PI_2, 1e-14);
    }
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
    }
    // Expected answers by hand, κ = (x + y)/√2:
    // - (ε, 0, 1, 0), ε = 1e-12: v = y, so v·κ = ‖v × κ‖ = 1/√2 (up to O(ε²)). θ_min =
    //   2·atan2(1/√2, ε) = π − 2√2·ε + O(ε³), d = 2·atan2(1/√2, √(ε² + 1/2)) = π/2 − O(ε²).
    // - (−1, δ, 0, 0), δ = 1e-5: the rotation by α = 2·atan(δ) = 2δ − O(δ³) about −x, whose
    //   twist about κ and swing are ∓α/√2 to first order: θ_min = −√2·δ, d = √2·δ, both
    //   with corrections O(δ³) ≈ 6e-16, under the tolerance 1e-14.
    let cases = [
        (
            q(1e-12, 0.0, 1.0, 0.0),
            PI - 2.0 * 2f64.sqrt() * 1e-12,
            FRAC_PI_2,
        ),
        (
            q(-1.0, 1e-5, 0.0, 0.0),
            -(2f64.sqrt()) * 1e-5,
            2f64.sqrt() * 1e-5,
        ),
    ];
    for (r_s, theta, dist) in cases {
        check(&Rot::identity(), &r_s, &k, theta, dist, 1e-14);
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
    // Exactly degenerate: π about u ⊥ κ. Which θ a caller without a previous θ gets is
    // the degenerate rule's choice (see geometry::fop); with one, it is kept.
    let u = perp(&k);
    let r_s = r_m * q(0.0, u.x, u.y, u.z);
    for m in [FopMethod::Twist, FopMethod::Paper] {
        let f = fop(m, &r_m, &r_s, &k, &o, Some(2.5));
        assert_eq!(f.status, Degeneracy::Degenerate);
        assert_eq!(f.theta_min, 2.5);
        assert!(f.degenerate_margin < 1e-15);
        assert!((f.distance - PI).abs() < 1e-15);
    }
}

/// A stream through the degenerate set: R_s = R_m exp(θ0κ) exp((π − m)u), u ⊥ κ, has
/// θ_min = θ0 at every margin m > 0 (see [`construct`]), and the margin m is swept from
/// 1e-3 down through the 1e-6 threshold to 0 and back up. A `Mapper` carries the previous
/// θ along, so θ must stay at θ0 throughout: computed above the threshold, held below it.
///
/// Tolerance: θ_min's sensitivity to rounding in q is ~2/m (geometry::fop), so a computed
/// θ is off by ~ε/m, and a held one by what it was when last computed, at m ≥ 1e-6. Hence
/// |θ − θ0| ≤ C·ε/max(m, 1e-6), C measured below: at most 3.6e-9 rad at and below the
/// threshold, where a θ that fell back to 0 would be off by 1.1 rad and one computed from
/// rounding noise by up to ~ε/m (0.2 rad at m = 1e-15). At m = 0 R⊥ is not unique; θ0 is
/// what a stream keeps.
#[test]
fn theta_is_continuous_through_the_degenerate_set() {
    let r_m = so3::exp(&Vector3::new(0.5, 0.5, -0.2));
    let k = ax(0.7, -0.1, 0.7);
    let theta0 = 1.1;
    let threshold = FopOptions::default().degenerate_below;
    // 1e-3 down to 1e-16 in 1/8-decade steps, then 0, then back up.
    let down: Vec<f64> = (0..=104)
        .map(|i| 1e-3 * 10f64.powf(-f64::from(i) / 8.0))
        .chain([0.0])
        .collect();
    let sweep: Vec<f64> = down
        .iter()
        .chain(down.iter().rev().skip(1))
        .copied()
        .collect();
    // Measured worst C: 2.6 (twist), 4.1 (paper); 16 leaves a margin of 4.
    for method in [Method::Iom, Method::IomPaper] {
        let mut mapper = iom_viz::geometry::Mapper::new(method);
        let (mut held, mut computed) = (0, 0);
        for &margin in &sweep {
            let r_s = construct(&r_m, &k, theta0, PI - margin);
            let out = mapper.map(&MapInput {
                r_m,
                r_s,
                kappa: k,
                p_m: Vector3::zeros(),
            });
            let t = out.theta_min.unwrap();
            let err = wrap_angle(t - theta0).abs();
            let tol = 16.0 * f64::EPSILON / margin.max(threshold);
            assert!(
                err <= tol,
                "{method}: θ {t} at margin {margin:e} (reported {:?}), off θ0 by {err:e} > {tol:e}",
                out.degenerate_margin
            );
            let reported = out.degenerate_margin.unwrap();
            // The reported margin is the constructed one, to the rounding of π − m and of
            // the distance (measured ≤ 6.7e-16 twist, 1.6e-15 paper, whose R⊥ is a few ulps
            // off the curve).
            assert!(
                (reported - margin).abs() <= 4e-15,
                "{method}: margin {reported:e}, constructed {margin:e}"
            );
            if out.degenerate() {
                held += 1;
            } else {
                computed += 1;
            }
        }
        // Both regimes were crossed, both ways: 3 decades above 1e-6 at 8 steps per decade,
        // 10 below it and 0.
        assert!(
            held >= 2 * 80 && computed >= 2 * 24,
            "{method}: {held} held, {computed} computed"
        );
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
