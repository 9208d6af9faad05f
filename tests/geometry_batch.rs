//! The batch mapping (`geometry::batch`) against the scalar path it replaces, and its
//! arctangent (`geometry::fastmath`) against the platform's.
//!
//! Tolerances: batch vs scalar ≤ 1e-13 in θ_min, the distance and the margin (measured:
//! ≤ 4.5e-16), R_sd equal bit for bit, the same status (also from `iom_batch`, which
//! decides it without the margin: the hand-built cases sit 2e-12 and 1e-11 on either side
//! of the thresholds, just outside the 1e-12 guard); vs the brute force 1e-9 rad at
//! margins ≥ 0.05; the arctangent within 1 ulp of the platform's `atan`, and its quotient
//! form within 1 ulp of `atan2` (measured: 1 ulp at most, over 7 million points).

#[path = "geometry_support/mod.rs"]
mod geometry_support;

use std::f64::consts::{FRAC_PI_2, PI};

use geometry_support::rot;
use iom_viz::geometry::{
    Axis, Degeneracy, Fop, FopOptions, MapInput, MapOutput, Method, Rot,
    batch::{BatchLengthError, IomCommand, fop_twist_batch, iom_batch, map_batch},
    brute::fop_brute,
    fastmath,
    fop::{fop_twist, on_curve},
    mapping::map,
    so3::{self, wrap_angle},
};
use nalgebra::{Quaternion, Unit, Vector3};
use proptest::prelude::*;

const TOL: f64 = 1e-13;

fn input(r_m: Rot, r_s: Rot, kappa: Axis) -> MapInput {
    MapInput {
        r_m,
        r_s,
        kappa,
        p_m: Vector3::new(0.1, -0.2, 0.3),
    }
}

/// Every entry of `out` against `map(Iom, ..)` with the same previous θ; returns the
/// largest difference seen in θ_min, distance and margin.
fn check_against_scalar(
    inputs: &[MapInput],
    opts: &FopOptions,
    prev: Option<&[f64]>,
    out: &[MapOutput],
) -> f64 {
    assert_eq!(inputs.len(), out.len());
    let mut worst = 0.0f64;
    for (i, (c, b)) in inputs.iter().zip(out).enumerate() {
        let s = map(Method::Iom, c, opts, prev.map(|p| p[i]));
        let ctx = || format!("case {i}: {c:?}\nbatch {b:?}\nscalar {s:?}");
        assert_eq!(b.status, s.status, "{}", ctx());
        assert_eq!(b.p_sd, s.p_sd, "{}", ctx());
        assert_eq!(b.r_sd.coords, s.r_sd.coords, "R_sd bit for bit: {}", ctx());
        let (tb, ts) = (b.theta_min.unwrap(), s.theta_min.unwrap());
        let (mb, ms) = (b.degenerate_margin.unwrap(), s.degenerate_margin.unwrap());
        assert!(tb > -PI && tb <= PI, "θ ∉ (−π, π]: {}", ctx());
        let e = (tb - ts)
            .abs()
            .max((b.distance - s.distance).abs())
            .max((mb - ms).abs());
        assert!(e <= TOL, "difference {e:e}: {}", ctx());
        worst = worst.max(e);
    }
    worst
}

/// `iom_batch` against `map(Iom, ..)`: the command bit for bit, θ_min within [`TOL`], and
/// the status, which `iom_batch` decides without the margin the scalar path classifies.
fn check_commands_against_scalar(
    inputs: &[MapInput],
    opts: &FopOptions,
    prev: Option<&[f64]>,
) -> f64 {
    let mut out = vec![blank_command(); inputs.len()];
    iom_batch(inputs, opts, prev, &mut out).unwrap();
    let mut worst = 0.0f64;
    for (i, (c, b)) in inputs.iter().zip(&out).enumerate() {
        let s = map(Method::Iom, c, opts, prev.map(|p| p[i]));
        let ctx = || format!("case {i}: {c:?}\ncommand {b:?}\nscalar {s:?}");
        assert_eq!(b.status, s.status, "{}", ctx());
        assert_eq!(b.p_sd, s.p_sd, "{}", ctx());
        assert_eq!(b.r_sd.coords, s.r_sd.coords, "R_sd bit for bit: {}", ctx());
        let e = (b.theta_min - s.theta_min.unwrap()).abs();
        assert!(e <= TOL, "difference {e:e}: {}", ctx());
        worst = worst.max(e);
    }
    worst
}

/// `map_batch(Iom, ..)` and `iom_batch` checked against the scalar path, with and without
/// previous θ.
fn batch_equals_scalar(inputs: &[MapInput], opts: &FopOptions) -> f64 {
    let mut out = vec![blank(); inputs.len()];
    map_batch(Method::Iom, inputs, opts, None, &mut out).unwrap();
    let mut worst = check_against_scalar(inputs, opts, None, &out);
    let prev: Vec<f64> = (0..inputs.len())
        .map(|i| {
            if i % 3 == 2 {
                f64::NAN
            } else {
                0.37 * i as f64 - 1.0
            }
        })
        .collect();
    map_batch(Method::Iom, inputs, opts, Some(&prev), &mut out).unwrap();
    worst = worst.max(check_against_scalar(inputs, opts, Some(&prev), &out));
    worst = worst.max(check_commands_against_scalar(inputs, opts, None));
    worst = worst.max(check_commands_against_scalar(inputs, opts, Some(&prev)));
    // The FOP form gives the same as fop_twist.
    let r_m: Vec<Rot> = inputs.iter().map(|c| c.r_m).collect();
    let r_s: Vec<Rot> = inputs.iter().map(|c| c.r_s).collect();
    let k: Vec<Axis> = inputs.iter().map(|c| c.kappa).collect();
    let mut fops = vec![blank_fop(); inputs.len()];
    fop_twist_batch(&r_m, &r_s, &k, opts, Some(&prev), &mut fops).unwrap();
    for (i, f) in fops.iter().enumerate() {
        let s = fop_twist(&r_m[i], &r_s[i], &k[i], opts, Some(prev[i]));
        assert_eq!(f.status, s.status, "case {i}");
        assert_eq!(f.r_perp.coords, s.r_perp.coords, "case {i}");
        assert!(
            (f.theta_min - s.theta_min).abs() <= TOL,
            "case {i}: {f:?} {s:?}"
        );
        assert!((f.distance - s.distance).abs() <= TOL, "case {i}");
        assert!(
            (f.degenerate_margin - s.degenerate_margin).abs() <= TOL,
            "case {i}"
        );
    }
    worst
}

fn blank() -> MapOutput {
    MapOutput {
        r_sd: Rot::identity(),
        p_sd: Vector3::zeros(),
        theta_min: None,
        distance: f64::NAN,
        degenerate_margin: None,
        status: Degeneracy::Regular,
    }
}

fn blank_command() -> IomCommand {
    IomCommand {
        r_sd: Rot::identity(),
        p_sd: Vector3::zeros(),
        theta_min: f64::NAN,
        status: Degeneracy::Regular,
    }
}

fn blank_fop() -> Fop {
    Fop {
        theta_min: f64::NAN,
        r_perp: Rot::identity(),
        distance: f64::NAN,
        degenerate_margin: f64::NAN,
        status: Degeneracy::Regular,
    }
}

/// The 1024 cases of benches/geometry.rs (the same xorshift generator).
fn bench_cases() -> Vec<MapInput> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..1024)
        .map(|_| {
            let a = Rot::from_quaternion(Quaternion::new(next(), next(), next(), next()));
            let b = Rot::from_quaternion(Quaternion::new(next(), next(), next(), next()));
            let k = Unit::new_normalize(Vector3::new(next(), next(), next()));
            MapInput {
                r_m: a,
                r_s: b,
                kappa: k,
                p_m: Vector3::zeros(),
            }
        })
        .collect()
}

fn axis(x: f64, y: f64, z: f64) -> Axis {
    Unit::new_normalize(Vector3::new(x, y, z))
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

/// R_s = R_m exp(θ0κ) exp(φu), u ⊥ κ: θ_min = θ0, d = |φ|, margin π − |φ|.
fn at_margin(r_m: Rot, k: Axis, theta0: f64, margin: f64) -> MapInput {
    let u = perp(&k);
    let r_s = on_curve(&r_m, &k, theta0) * so3::exp(&(u * (PI - margin)));
    input(r_m, r_s, k)
}

/// Hand-built hard cases: near-degenerate and degenerate margins (also right at the
/// thresholds), on the curve, w = 0, κ with zero components, θ_min at ±π.
fn constructed() -> Vec<MapInput> {
    let r_ms = [
        Rot::identity(),
        so3::exp(&Vector3::new(0.2, -0.7, 0.4)),
        so3::exp(&Vector3::new(0.0, 0.0, 3.0)),
    ];
    let ks = [
        axis(0.0, 0.0, 1.0),
        axis(1.0, 0.0, 0.0),
        axis(0.0, 1.0, 1.0),
        axis(0.3, 0.1, -0.9),
        axis(-1.0, 0.0, 0.0),
    ];
    let d = FopOptions::default();
    let margins = [
        0.0,
        1e-300,
        1e-16,
        4.4e-16,
        1e-15,
        1e-12,
        1e-9,
        0.5 * d.degenerate_below,
        d.degenerate_below * (1.0 - 1e-12),
        d.degenerate_below,
        d.degenerate_below * (1.0 + 1e-12),
        d.degenerate_below * (1.0 + 1e-9),
        d.degenerate_below + 2e-12,
        d.degenerate_below + 1e-11,
        2.0 * d.degenerate_below,
        1e-4,
        1e-3,
        d.warn_below - 1e-11,
        d.warn_below - 2e-12,
        d.warn_below - 1e-13,
        d.warn_below,
        d.warn_below + 1e-13,
        d.warn_below + 2e-12,
        d.warn_below + 1e-11,
        0.5,
        PI / 2.0,
        3.0,
        PI,
    ];
    let mut v = Vec::new();
    for r_m in r_ms {
        for k in ks {
            for (j, m) in margins.iter().enumerate() {
                v.push(at_margin(r_m, k, 0.9 * j as f64 - 9.0, *m));
            }
            // On the curve, also at θ = ±π and 0.
            for th in [-PI, -3.0, -1.0, 0.0, 1e-9, 0.5, 3.1, PI] {
                v.push(input(r_m, on_curve(&r_m, &k, th), k));
            }
            // w = 0: R_mᵀR_s a π rotation about an axis neither ⊥ nor ∥ κ (θ_min = ±π).
            let u = perp(&k);
            for (a, b) in [(1.0, 1.0), (1.0, -1.0), (0.2, 1.0), (1.0, 1e-8)] {
                let ax = (k.into_inner() * a + u * b).normalize();
                let q = Rot::new_unchecked(Quaternion::new(0.0, ax.x, ax.y, ax.z));
                v.push(input(r_m, r_m * q, k));
                // And −q, which the sign flip must bring back.
                v.push(input(r_m, r_m * Rot::new_unchecked(-q.into_inner()), k));
            }
            // Exactly degenerate in the quaternion: (0, u), built without rounding where
            // R_m is the identity.
            let q = Rot::new_unchecked(Quaternion::new(0.0, u.x, u.y, u.z));
            v.push(input(r_m, r_m * q, k));
            v.push(input(r_m, r_m, k));
        }
    }
    // Axis-aligned exact cases (every product exact): π about x with κ = z, and −0 in w.
    let z = axis(0.0, 0.0, 1.0);
    v.push(input(
        Rot::identity(),
        Rot::new_unchecked(Quaternion::new(0.0, 1.0, 0.0, 0.0)),
        z,
    ));
    v.push(input(
        Rot::identity(),
        Rot::new_unchecked(Quaternion::new(-0.0, 0.0, 0.0, 1.0)),
        z,
    ));
    v.push(input(
        Rot::identity(),
        Rot::new_unchecked(Quaternion::new(-0.0, 0.0, 0.0, -1.0)),
        z,
    ));
    v
}

#[test]
fn the_bench_cases() {
    let cs = bench_cases();
    let worst = batch_equals_scalar(&cs, &FopOptions::default());
    eprintln!("bench cases: largest batch − scalar difference {worst:e}");
}

#[test]
fn constructed_hard_cases() {
    let cs = constructed();
    let mut worst = batch_equals_scalar(&cs, &FopOptions::default());
    // Thresholds moved onto the constructed margins, at 0, and at NaN (every lane then
    // takes the scalar path, whose comparisons with NaN decide as they always do).
    for (db, wb) in [
        (0.0, 0.0),
        (1e-3, 1e-3),
        (0.5, 3.0),
        (PI, PI),
        (f64::NAN, 0.05),
        (1e-6, f64::NAN),
        (-1.0, f64::INFINITY),
    ] {
        let o = FopOptions {
            degenerate_below: db,
            warn_below: wb,
        };
        worst = worst.max(batch_equals_scalar(&cs, &o));
    }
    eprintln!("constructed cases: largest batch − scalar difference {worst:e}");
    // The constructed set reaches every status and the fallback.
    let mut out = vec![blank(); cs.len()];
    map_batch(Method::Iom, &cs, &FopOptions::default(), None, &mut out).unwrap();
    for st in [
        Degeneracy::Regular,
        Degeneracy::NearDegenerate,
        Degeneracy::Degenerate,
    ] {
        assert!(out.iter().any(|o| o.status == st), "{st:?} not reached");
    }
    assert!(
        out.iter()
            .any(|o| o.theta_min == Some(0.0) && o.degenerate())
    );
    assert!(
        out.iter()
            .any(|o| o.theta_min == Some(PI) && !o.degenerate())
    );
}

#[test]
fn remainders_and_empty() {
    let cs = bench_cases();
    let hard = constructed();
    for len in 0..=9 {
        batch_equals_scalar(&cs[..len], &FopOptions::default());
        batch_equals_scalar(&hard[hard.len() - len..], &FopOptions::default());
    }
    // A case's result does not depend on its position (the last block is padded).
    let mut all = vec![blank(); 9];
    map_batch(
        Method::Iom,
        &cs[..9],
        &FopOptions::default(),
        None,
        &mut all,
    )
    .unwrap();
    for len in 1..=9 {
        let mut part = vec![blank(); len];
        map_batch(
            Method::Iom,
            &cs[9 - len..9],
            &FopOptions::default(),
            None,
            &mut part,
        )
        .unwrap();
        assert_eq!(&part[..], &all[9 - len..]);
    }
}

#[test]
fn other_methods_go_through_map() {
    let cs = bench_cases();
    let cs = &cs[..37];
    let prev: Vec<f64> = (0..cs.len()).map(|i| 0.1 * i as f64).collect();
    for m in Method::ALL {
        for p in [None, Some(&prev[..])] {
            let mut out = vec![blank(); cs.len()];
            map_batch(m, cs, &FopOptions::default(), p, &mut out).unwrap();
            for (i, (c, o)) in cs.iter().zip(&out).enumerate() {
                let s = map(m, c, &FopOptions::default(), p.map(|p| p[i]));
                if m == Method::Iom {
                    assert_eq!(o.r_sd.coords, s.r_sd.coords);
                    assert!((o.theta_min.unwrap() - s.theta_min.unwrap()).abs() <= TOL);
                } else {
                    assert_eq!(*o, s, "{m} case {i}");
                }
            }
        }
    }
}

#[test]
fn wrong_lengths_are_typed_errors_and_write_nothing() {
    let cs = bench_cases();
    let cs = &cs[..5];
    let mut out = vec![blank(); 4];
    let e = map_batch(Method::Iom, cs, &FopOptions::default(), None, &mut out).unwrap_err();
    assert_eq!(
        e,
        BatchLengthError {
            what: "out",
            expected: 5,
            got: 4
        }
    );
    assert!(e.to_string().contains("out has 4 entries"), "{e}");
    assert!(out.iter().all(|o| o.theta_min.is_none()));
    let mut out = vec![blank(); 5];
    let e = map_batch(
        Method::Dmm,
        cs,
        &FopOptions::default(),
        Some(&[0.0; 6]),
        &mut out,
    )
    .unwrap_err();
    assert_eq!(e.what, "previous_theta");
    assert!(out.iter().all(|o| o.theta_min.is_none()));
    let r: Vec<Rot> = cs.iter().map(|c| c.r_m).collect();
    let k: Vec<Axis> = cs.iter().map(|c| c.kappa).collect();
    let mut f = vec![blank_fop(); 5];
    let e = fop_twist_batch(&r, &r[..4], &k, &FopOptions::default(), None, &mut f).unwrap_err();
    assert_eq!(e.what, "r_s");
    let e = fop_twist_batch(&r, &r, &k[..3], &FopOptions::default(), None, &mut f).unwrap_err();
    assert_eq!(e.what, "kappa");
    let e = fop_twist_batch(&r, &r, &k, &FopOptions::default(), None, &mut f[..2]).unwrap_err();
    assert_eq!(e.what, "out");
    assert!(f.iter().all(|f| f.theta_min.is_nan()));
    let mut commands = vec![blank_command(); 6];
    let e = iom_batch(cs, &FopOptions::default(), None, &mut commands).unwrap_err();
    assert_eq!((e.what, e.expected, e.got), ("out", 5, 6));
    let e = iom_batch(
        cs,
        &FopOptions::default(),
        Some(&[0.0; 4]),
        &mut commands[..5],
    )
    .unwrap_err();
    assert_eq!(e.what, "previous_theta");
    assert!(commands.iter().all(|c| c.theta_min.is_nan()));
}

/// κ of any direction, a third of them with zero components (an axis or a plane).
fn kappa() -> impl Strategy<Value = Axis> {
    (-1.0f64..1.0, 0.03f64..1.0, -1.0f64..1.0, 0u8..6).prop_map(|(x, y, z, zero)| match zero {
        0 => axis(x.signum(), 0.0, 0.0),
        1 => axis(0.0, y, z),
        _ => axis(x, y, z),
    })
}

/// A case, random or put at a chosen small margin from the degenerate set.
fn case() -> impl Strategy<Value = MapInput> {
    (rot(), rot(), kappa(), -PI..PI, -12.0f64..0.0, any::<bool>()).prop_map(
        |(r_m, r_s, k, th, log_m, random)| {
            if random {
                input(r_m, r_s, k)
            } else {
                at_margin(r_m, k, th, 10f64.powf(log_m))
            }
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn batch_equals_scalar_on_random_cases(cs in prop::collection::vec(case(), 0..24)) {
        batch_equals_scalar(&cs, &FopOptions::default());
    }

    #[test]
    fn batch_agrees_with_the_brute_force(cs in prop::collection::vec((rot(), rot(), kappa()), 1..9)) {
        let inputs: Vec<MapInput> = cs.iter().map(|&(a, b, k)| input(a, b, k)).collect();
        let mut out = vec![blank(); inputs.len()];
        map_batch(Method::Iom, &inputs, &FopOptions::default(), None, &mut out).unwrap();
        for (c, o) in inputs.iter().zip(&out) {
            prop_assume!(o.degenerate_margin.unwrap() > 0.05);
            let b = fop_brute(&c.r_m, &c.r_s, &c.kappa, 720);
            prop_assert!(wrap_angle(o.theta_min.unwrap() - b.theta_min).abs() < 1e-9, "{o:?} {b:?}");
            prop_assert!((o.distance - b.distance).abs() < 1e-9);
            prop_assert!((o.distance - so3::distance(&c.r_s, &o.r_sd)).abs() < 1e-9);
        }
    }
}

/// Distance in ulps of two doubles of the same sign (or both zero).
fn ulps(a: f64, b: f64) -> u64 {
    if a == b {
        return 0;
    }
    assert_eq!(a.is_sign_negative(), b.is_sign_negative(), "{a:e} {b:e}");
    (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
}

/// Deterministic uniform bits (splitmix64).
fn splitmix(s: &mut u64) -> u64 {
    *s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *s;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[test]
fn atan_within_one_ulp_of_the_platform() {
    let mut s = 1u64;
    let mut worst = (0u64, 0.0f64);
    let mut check = |x: f64| {
        let (a, r) = (fastmath::atan(x), x.atan());
        let u = ulps(a, r);
        if u > worst.0 {
            worst = (u, x);
        }
    };
    // Random bit patterns: every exponent (subnormals to huge) and both signs.
    for _ in 0..2_000_000 {
        let x = f64::from_bits(splitmix(&mut s));
        if x.is_finite() {
            check(x);
        }
    }
    // Uniform over [−4, 4], where the reduction intervals lie.
    for _ in 0..2_000_000 {
        check((splitmix(&mut s) >> 11) as f64 / (1u64 << 53) as f64 * 8.0 - 4.0);
    }
    let tiny = f64::from_bits(1);
    for x in [
        0.0,
        -0.0,
        tiny,
        -tiny,
        f64::MIN_POSITIVE,
        1e-300,
        2f64.powi(-27),
        1.0,
        -1.0,
        0.4375,
        0.6875,
        1.1875,
        2.4375,
        1.0 + std::f64::consts::SQRT_2,
        (3.0 * PI / 8.0).tan(),
        (PI / 8.0).tan(),
        2f64.powi(66),
        1e300,
        f64::MAX,
        -f64::MAX,
    ] {
        check(x);
    }
    assert_eq!(fastmath::atan(f64::INFINITY), FRAC_PI_2);
    assert_eq!(fastmath::atan(f64::NEG_INFINITY), -FRAC_PI_2);
    assert!(fastmath::atan(f64::NAN).is_nan());
    eprintln!("fastmath::atan: max {} ulp (at {:e})", worst.0, worst.1);
    assert!(worst.0 <= 1, "{worst:?}");
}

#[test]
fn atan_unit_ratio_within_one_ulp_of_atan2() {
    // The half-angle quotients of the batch path: |y| ≤ x, from 0 to 1 and just over.
    let mut s = 11u64;
    let mut worst = (0u64, 0.0f64, 0.0f64);
    let mut check = |y: f64, x: f64| {
        let (a, r) = (fastmath::atan_unit_ratio(y, x), y.atan2(x));
        let u = ulps(a, r);
        if u > worst.0 {
            worst = (u, y, x);
        }
    };
    for _ in 0..2_000_000 {
        let x = (splitmix(&mut s) >> 11) as f64 / (1u64 << 53) as f64 + 1e-3;
        let t = (splitmix(&mut s) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
        check(t * x, x);
    }
    for t in [
        0.0,
        -0.0,
        1e-300,
        0.4375,
        0.6875,
        1.0,
        -1.0,
        1.0 + 4.0 * f64::EPSILON,
    ] {
        check(t, 1.0);
        check(t * 0.3, 0.3);
    }
    eprintln!(
        "fastmath::atan_unit_ratio: max {} ulp of atan2 (at y = {:e}, x = {:e})",
        worst.0, worst.1, worst.2
    );
    assert!(worst.0 <= 1, "{worst:?}");
}

#[test]
fn atan_ratio_within_one_ulp_of_atan2() {
    let mut s = 7u64;
    let mut worst = (0u64, 0.0f64, 0.0f64);
    let mut check = |y: f64, x: f64| {
        let (a, r) = (fastmath::atan_ratio(y, x), y.atan2(x));
        let u = ulps(a, r);
        if u > worst.0 {
            worst = (u, y, x);
        }
    };
    // The FOP's quotients: components of unit quaternions, w ≥ 0 (y any sign).
    for _ in 0..2_000_000 {
        let y = (splitmix(&mut s) >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
        let x = (splitmix(&mut s) >> 11) as f64 / (1u64 << 53) as f64;
        check(y, x);
    }
    // Wide ranges of both: exponents −60..60 each, so every interval and quotients from
    // tiny to huge.
    for _ in 0..1_000_000 {
        let m = |s: &mut u64| (splitmix(s) >> 11) as f64 / (1u64 << 53) as f64 + 0.5;
        let ey = (splitmix(&mut s) % 121) as i32 - 60;
        let ex = (splitmix(&mut s) % 121) as i32 - 60;
        let sign = if splitmix(&mut s) & 1 == 0 { 1.0 } else { -1.0 };
        check(sign * m(&mut s) * 2f64.powi(ey), m(&mut s) * 2f64.powi(ex));
    }
    for (y, x) in [
        (0.0, 1.0),
        (-0.0, 1.0),
        (1.0, 0.0),
        (-1.0, 0.0),
        (1e-310, 1.0),
        (1.0, 1e-310),
    ] {
        check(y, x);
    }
    eprintln!(
        "fastmath::atan_ratio: max {} ulp of atan2 (at y = {:e}, x = {:e})",
        worst.0, worst.1, worst.2
    );
    assert!(worst.0 <= 1, "{worst:?}");
}
