//! The foot of perpendicular within 1e-6 rad of the degenerate set (the `Degenerate`
//! band, `FopOptions::degenerate_below`): a caller without a previous θ gets the closed
//! form's own θ_min, a caller with one keeps it, and only a margin of 0 (to its resolution, one ulp of π) gives θ = 0.
//!
//! # The construction
//! R_s = R_m exp(θ0 κ) exp((π − m) u) with u ⊥ κ, θ0 ∈ (−π, π] and m ∈ [0, π). With
//! (c0, s0) = (cos θ0/2, sin θ0/2) and (cφ, sφ) = (cos (π−m)/2, sin (π−m)/2) =
//! (sin m/2, cos m/2), the quaternion of R_mᵀR_s is
//!   q = (c0 cφ, c0 sφ u + s0 cφ κ + s0 sφ κ×u),
//! so w = c0 cφ ≥ 0, b = q_v·κ = s0 cφ (u and κ×u are ⊥ κ) and ‖q_v × κ‖ = sφ. Hence
//! s = √(w² + b²) = sin(m/2), θ_min = 2·atan2(b, w) = θ0, d_min = 2·atan2(sφ, s) = π − m
//! and the margin π − d_min = m. At any θ, cos(d(θ)/2) = sin(m/2)·|cos((θ − θ0)/2)|, so
//! the old stateless answer θ = 0 was m·(1 − |cos(θ0/2)|) rad farther than d_min.
//!
//! # Tolerances
//! - Distance: the brute force by the distance (`fop_brute_distance`, 3×3 matrices,
//!   accurate to a few 1e-16 at any margin) to 1e-9 as the contract, and to [`ROUND`]
//!   (1e-14, ~20 ulp of π) as what holds; the latter is what makes the check bite for the
//!   small margins, where every θ is within m of d_min. The analytic π − m to [`ROUND`].
//! - θ: w and b are ≈ (m/2)(c0, s0) and carry absolute rounding errors δ of a few ε from
//!   building R_s and R_mᵀR_s, which move θ = 2·atan2(b, w) by up to ~6δ/m; we allow
//!   [`THETA_NUM`]/m = 1e-14/m (δ up to ~8ε): 1e-7 rad at m = 1e-7, 1e-2 rad at 1e-12.

#[path = "geometry_support/mod.rs"]
mod geometry_support;

use std::f64::consts::PI;

use geometry_support::{axis, rot};
use iom_viz::geometry::{
    Axis, Degeneracy, FopMethod, FopOptions, MapInput, Mapper, Method, Rot,
    brute::fop_brute_distance,
    fop::{fop, on_curve},
    mapping::map,
    so3::{self, perpendicular_basis, wrap_angle},
};
use nalgebra::{Quaternion, Unit, Vector3};
use proptest::prelude::*;

/// Rounding-level tolerance on distances and margins (rad).
const ROUND: f64 = 1e-14;
/// θ is determined to `THETA_NUM / margin` (rad) in the band; see the module docs.
const THETA_NUM: f64 = 1e-14;
/// One ulp of π: the resolution of a computed margin π − d, at or below which the
/// mapping treats the margin as 0.
const ULP_PI: f64 = 2.0 * f64::EPSILON;
/// Samples of the brute force: d(θ) is unimodal up to its evenness about θ_min, so a
/// coarse grid brackets the minimum as well as a fine one.
const BRUTE_SAMPLES: usize = 180;
/// The margins of the fixed cases, all below the 1e-6 threshold.
const MARGINS: [f64; 5] = [1e-7, 1e-8, 1e-9, 1e-10, 1e-12];

fn ax(x: f64, y: f64, z: f64) -> Axis {
    Unit::new_normalize(Vector3::new(x, y, z))
}

/// R_m exp(θ0 κ) exp((π − m) u), u ⊥ κ (see the module docs).
fn construct(r_m: &Rot, k: &Axis, theta0: f64, u: &Vector3<f64>, m: f64) -> Rot {
    r_m * so3::exp(&(theta0 * k.into_inner())) * so3::exp(&((PI - m) * u))
}

fn input(r_m: Rot, r_s: Rot, kappa: Axis) -> MapInput {
    MapInput {
        r_m,
        r_s,
        kappa,
        p_m: Vector3::zeros(),
    }
}

/// Distance from R_s to R_m exp(θκ) for the construction, by the formula of the module
/// docs: cos(d/2) = sin(m/2)·|cos((θ − θ0)/2)|.
fn constructed_distance(theta: f64, theta0: f64, m: f64) -> f64 {
    2.0 * ((0.5 * m).sin() * (0.5 * (theta - theta0)).cos().abs()).acos()
}

fn fixed_cases() -> Vec<(Rot, Axis, f64, Vector3<f64>)> {
    let rms = [
        Vector3::zeros(),
        Vector3::new(0.5, 0.5, -0.2),
        Vector3::new(-2.0, 0.3, 1.1),
        Vector3::new(0.0, 0.0, 3.0),
    ];
    let ks = [ax(0.0, 0.0, 1.0), ax(0.7, -0.1, 0.7), ax(1.0, 2.0, 3.0)];
    let mut out = Vec::new();
    for rm in rms {
        for k in ks {
            let (e1, e2) = perpendicular_basis(&k);
            for phi in [0.0f64, 1.0, 4.0] {
                let u = phi.cos() * e1 + phi.sin() * e2;
                // θ0 away from 0, so that θ = 0 would be measurably wrong; π itself too.
                for theta0 in [-3.0, -1.2, 0.7, 2.9, PI] {
                    out.push((so3::exp(&rm), k, theta0, u));
                }
            }
        }
    }
    out
}

/// What a stateless answer in the band must satisfy, for both closed forms, through
/// `fop`, `mapping::map` and a fresh `Mapper`.
fn check_stateless(r_m: &Rot, k: &Axis, theta0: f64, u: &Vector3<f64>, m: f64) {
    let r_s = construct(r_m, k, theta0, u, m);
    let o = FopOptions::default();
    let brute = fop_brute_distance(r_m, &r_s, k, BRUTE_SAMPLES);
    let ctx = format!("θ0 {theta0} m {m:e} κ {:?}", k.into_inner());
    for (fm, method) in [
        (FopMethod::Twist, Method::Iom),
        (FopMethod::Paper, Method::IomPaper),
    ] {
        let f = fop(fm, r_m, &r_s, k, &o, None);
        assert_eq!(f.status, Degeneracy::Degenerate, "{fm:?} {ctx}");
        assert!(
            (f.degenerate_margin - m).abs() <= ROUND,
            "{fm:?} {ctx}: {f:?}"
        );
        // The contract, then what holds.
        assert!((f.distance - brute.distance).abs() <= 1e-9, "{fm:?} {ctx}");
        assert!(
            (f.distance - brute.distance).abs() <= ROUND,
            "{fm:?} {ctx}: d {} brute {} (diff {:e})",
            f.distance,
            brute.distance,
            f.distance - brute.distance
        );
        assert!((f.distance - (PI - m)).abs() <= ROUND, "{fm:?} {ctx}");
        let dtheta = wrap_angle(f.theta_min - theta0).abs();
        assert!(
            dtheta <= THETA_NUM / m,
            "{fm:?} {ctx}: θ {} (off by {dtheta:e}, allowed {:e})",
            f.theta_min,
            THETA_NUM / m
        );
        assert!(f.theta_min > -PI && f.theta_min <= PI, "{fm:?} {ctx}");
        // R⊥ is R_m exp(θκ) at the reported θ, and at the reported distance.
        assert!(so3::distance(&f.r_perp, &on_curve(r_m, k, f.theta_min)) <= ROUND);
        assert!((so3::distance(&r_s, &f.r_perp) - f.distance).abs() <= ROUND);

        let inp = input(*r_m, r_s, *k);
        let out = map(method, &inp, &o, None);
        assert_eq!(out.theta_min, Some(f.theta_min), "{method} {ctx}");
        assert_eq!(out.r_sd, f.r_perp);
        assert_eq!(out.distance, f.distance);
        assert!(out.degenerate());
        let mut mapper = Mapper::new(method);
        assert_eq!(mapper.map(&inp), out, "a fresh Mapper has no history");
    }
}

#[test]
fn without_history_the_computed_theta_is_taken() {
    for (r_m, k, theta0, u) in fixed_cases() {
        for m in MARGINS {
            check_stateless(&r_m, &k, theta0, &u, m);
        }
    }
}

#[test]
fn with_history_the_previous_theta_is_held() {
    let o = FopOptions::default();
    for (r_m, k, theta0, u) in fixed_cases() {
        for m in MARGINS {
            let r_s = construct(&r_m, &k, theta0, &u, m);
            for (fm, method) in [
                (FopMethod::Twist, Method::Iom),
                (FopMethod::Paper, Method::IomPaper),
            ] {
                // 4.0 is outside (−π, π] and is held wrapped.
                for prev in [-2.0, 0.0, 1.5, 4.0] {
                    let held = wrap_angle(prev);
                    let f = fop(fm, &r_m, &r_s, &k, &o, Some(prev));
                    assert_eq!(f.status, Degeneracy::Degenerate);
                    assert_eq!(f.theta_min, held, "{fm:?} θ0 {theta0} m {m:e}");
                    assert!(so3::distance(&f.r_perp, &on_curve(&r_m, &k, held)) <= ROUND);
                    // The distance is that of the held point, not d_min.
                    let want = constructed_distance(held, theta0, m);
                    assert!(
                        (f.distance - want).abs() <= ROUND,
                        "{fm:?} θ0 {theta0} m {m:e}: d {} want {want}",
                        f.distance
                    );
                    assert!((f.degenerate_margin - m).abs() <= ROUND);
                }
                // A Mapper's history: a regular case on the curve at θ = 1.5, then the
                // band case holds 1.5; after a reset it is stateless again.
                let mut mapper = Mapper::new(method);
                let on = mapper.map(&input(r_m, on_curve(&r_m, &k, 1.5), k));
                assert!((on.theta_min.unwrap() - 1.5).abs() < 1e-12);
                let held = on.theta_min.unwrap();
                let band = input(r_m, r_s, k);
                let out = mapper.map(&band);
                assert_eq!(out.theta_min, Some(held));
                assert!(out.degenerate());
                // The held θ is carried on, also into the next band case.
                assert_eq!(mapper.map(&band).theta_min, Some(held));
                mapper.reset();
                assert_eq!(mapper.map(&band), map(method, &band, &o, None));
            }
        }
    }
}

/// R_mᵀR_s exactly a half-turn about u ⊥ κ, built so that the products are exact
/// (R_m = I, quaternion (0, u) with u·κ = 0 exactly): s = 0, the margin is exactly 0 and
/// every θ is at distance π. θ = 0 without history, the held θ with it.
#[test]
fn exactly_degenerate_gives_zero_without_history() {
    let cases = [
        (ax(0.0, 0.0, 1.0), [1.0, 0.0, 0.0]),
        (ax(0.0, 0.0, 1.0), [0.6, 0.8, 0.0]),
        (ax(1.0, 0.0, 0.0), [0.0, 0.0, 1.0]),
        (ax(0.0, 1.0, 0.0), [0.8, 0.0, -0.6]),
    ];
    let o = FopOptions::default();
    for (k, u) in cases {
        let r_m = Rot::identity();
        let r_s = Rot::new_normalize(Quaternion::new(0.0, u[0], u[1], u[2]));
        for (fm, method) in [
            (FopMethod::Twist, Method::Iom),
            (FopMethod::Paper, Method::IomPaper),
        ] {
            let f = fop(fm, &r_m, &r_s, &k, &o, None);
            assert_eq!(f.status, Degeneracy::Degenerate, "{fm:?} {u:?}");
            assert_eq!(f.degenerate_margin, 0.0, "{fm:?} {u:?}");
            assert_eq!(f.theta_min, 0.0, "{fm:?} {u:?}");
            assert_eq!(f.r_perp, r_m);
            assert!((f.distance - PI).abs() <= ROUND);
            let out = map(method, &input(r_m, r_s, k), &o, None);
            assert_eq!(out.theta_min, Some(0.0));
            assert!(out.degenerate());
            let g = fop(fm, &r_m, &r_s, &k, &o, Some(-0.4));
            assert_eq!(g.theta_min, -0.4);
            assert!((g.distance - PI).abs() <= ROUND);
        }
    }
}

/// On the degenerate set up to rounding (generic R_m, m = 0 in the construction) the
/// margin comes out as 0 or a few ulp of π: the answer is finite and reported, θ = 0
/// wherever the reported margin is 0 to one ulp of π, and the distance is π to rounding whichever θ.
fn check_at_zero_margin(r_m: &Rot, k: &Axis, theta0: f64, u: &Vector3<f64>) {
    let r_s = construct(r_m, k, theta0, u, 0.0);
    let o = FopOptions::default();
    for fm in [FopMethod::Twist, FopMethod::Paper] {
        let f = fop(fm, r_m, &r_s, k, &o, None);
        assert_eq!(f.status, Degeneracy::Degenerate, "{fm:?}");
        assert!(f.theta_min > -PI && f.theta_min <= PI, "{fm:?}: {f:?}");
        assert!(
            f.r_perp.coords.iter().all(|x| x.is_finite()),
            "{fm:?}: {f:?}"
        );
        assert!(
            (0.0..=ROUND).contains(&f.degenerate_margin),
            "{fm:?}: {f:?}"
        );
        assert!((f.distance - PI).abs() <= ROUND, "{fm:?}: {f:?}");
        if f.degenerate_margin <= ULP_PI {
            assert_eq!(f.theta_min, 0.0, "{fm:?}: {f:?}");
        }
    }
}

#[test]
fn zero_margin_to_rounding_is_finite() {
    for (r_m, k, theta0, u) in fixed_cases() {
        check_at_zero_margin(&r_m, &k, theta0, &u);
    }
}

/// `iom-viz map` (no previous θ: each line is its own case) on a band case reports the
/// computed θ_min, flagged degenerate.
#[test]
fn iom_viz_map_reports_the_computed_theta() {
    use std::io::Write;
    use std::process::{Command, Stdio};

    let r_m = so3::exp(&Vector3::new(0.5, 0.5, -0.2));
    let k = ax(0.7, -0.1, 0.7);
    let (u, _) = perpendicular_basis(&k);
    let (theta0, m) = (2.0, 1e-9);
    let r_s = construct(&r_m, &k, theta0, &u, m);
    let wxyz = |r: &Rot| [r.w, r.i, r.j, r.k];
    let line = serde_json::json!({
        "r_m": wxyz(&r_m),
        "r_s": wxyz(&r_s),
        "kappa": [k.x, k.y, k.z],
    })
    .to_string();
    for method in [Method::Iom, Method::IomPaper] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_iom-viz"))
            .args(["map", "--method", method.name()])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn iom-viz");
        child
            .stdin
            .take()
            .unwrap()
            .write_all(format!("{line}\n").as_bytes())
            .unwrap();
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{method}: {out:?}");
        let v: serde_json::Value =
            serde_json::from_str(String::from_utf8(out.stdout).unwrap().trim()).unwrap();
        assert_eq!(
            v["degenerate"],
            serde_json::Value::Bool(true),
            "{method}: {v}"
        );
        let theta = v["theta_min"].as_f64().unwrap();
        assert!(
            wrap_angle(theta - theta0).abs() <= THETA_NUM / m,
            "{method}: θ {theta}, constructed {theta0}"
        );
        let d = v["distance"].as_f64().unwrap();
        assert!((d - (PI - m)).abs() <= ROUND, "{method}: d {d}");
        // The same as the library without history, on the numbers as parsed from the
        // line: serde_json's default float parsing may be 1 ulp off the printed value,
        // which in the band moves θ by ~ε/m (here ~1e-7 rad).
        let case: serde_json::Value = serde_json::from_str(&line).unwrap();
        let nums = |key: &str| -> Vec<f64> {
            case[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        let parsed = input(
            so3::rot_from_wxyz("r_m", nums("r_m").try_into().unwrap()).unwrap(),
            so3::rot_from_wxyz("r_s", nums("r_s").try_into().unwrap()).unwrap(),
            so3::axis_from("kappa", nums("kappa").try_into().unwrap()).unwrap(),
        );
        let want = map(method, &parsed, &FopOptions::default(), None);
        assert_eq!(Some(theta), want.theta_min, "{method}");
        assert_eq!(d, want.distance, "{method}");
    }
}

/// Margins over the whole band [0, 1e-6): exactly 0, uniform (mostly ~1e-7), and
/// log-uniform down to 1e-16 so that every decade is visited.
fn margin() -> impl Strategy<Value = f64> {
    prop_oneof![
        1 => Just(0.0),
        2 => 0.0f64..9.9e-7,
        4 => (-16.0f64..-6.01).prop_map(|e| 10f64.powf(e)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 500, ..ProptestConfig::default() })]

    /// Random R_m, κ, u ⊥ κ, θ0 and a margin in the band: without history the distance is
    /// the brute force's and π − m, θ is θ0 to the conditioning, with history the previous
    /// θ is held, and nothing is NaN.
    #[test]
    fn band(r_m in rot(), k in axis(), w in axis(), theta0 in -PI..PI, m in margin(), prev in -PI..PI) {
        let u = k.cross(&w);
        prop_assume!(u.norm() > 1e-3);
        let u = u.normalize();
        let r_s = construct(&r_m, &k, theta0, &u, m);
        let o = FopOptions::default();
        let brute = fop_brute_distance(&r_m, &r_s, &k, BRUTE_SAMPLES);
        for fm in [FopMethod::Twist, FopMethod::Paper] {
            let f = fop(fm, &r_m, &r_s, &k, &o, None);
            prop_assert_eq!(f.status, Degeneracy::Degenerate);
            prop_assert!(f.theta_min > -PI && f.theta_min <= PI, "{:?}", f);
            prop_assert!(f.r_perp.coords.iter().all(|x| x.is_finite()));
            prop_assert!((f.degenerate_margin - m).abs() <= ROUND, "{:?}", f);
            prop_assert!((f.distance - brute.distance).abs() <= ROUND, "{:?} {:?}", f, brute);
            prop_assert!((f.distance - (PI - m)).abs() <= ROUND, "{:?}", f);
            if f.degenerate_margin <= ULP_PI {
                prop_assert_eq!(f.theta_min, 0.0);
            }
            if THETA_NUM / m < 1.0 {
                prop_assert!(wrap_angle(f.theta_min - theta0).abs() <= THETA_NUM / m,
                    "{:?}: θ {} θ0 {}", fm, f.theta_min, theta0);
            }
            let g = fop(fm, &r_m, &r_s, &k, &o, Some(prev));
            prop_assert_eq!(g.theta_min, prev);
            prop_assert!((g.distance - constructed_distance(prev, theta0, m)).abs() <= ROUND);
        }
    }
}
