//! SO(3) in the angle-axis ball B_π (paper Section III, eq 1–7).
//!
//! Rotations are stored as nalgebra [`UnitQuaternion<f64>`] (Hamilton, scalar first in
//! our I/O). Everything that goes between a rotation and its rotation vector is done
//! here, with our own `exp` and `log`, because nalgebra's `UnitQuaternion::ln` returns
//! the full angle although documented as half (nalgebra#1363) and `Rotation3::axis`
//! returns `None` at exactly π (nalgebra#1382): both are wrong exactly where IOM needs
//! them to be right.

use nalgebra::{Matrix3, Quaternion, Unit, UnitQuaternion, Vector3};

use super::error::GeometryError;

/// A rotation. Unit quaternion; `q` and `−q` are the same rotation.
pub type Rot = UnitQuaternion<f64>;
/// A rotation vector ω ∈ B_π (direction = axis, norm = angle in radians).
pub type RotVec = Vector3<f64>;
/// A unit axis, e.g. the missing DoF κ.
pub type Axis = Unit<Vector3<f64>>;

/// Accepted deviation of an input quaternion's norm from 1.
///
/// Quaternions that arrive as text are often printed with 4–6 significant digits, which
/// puts their norm off 1 by up to ~1e-4; an error bigger than 1e-3 is almost always a
/// bug (wrong field, un-normalised sum, a position sent as orientation), so it is refused
/// rather than silently normalised.
pub const QUAT_NORM_TOLERANCE: f64 = 1e-3;

/// Below this angle `exp` uses the Taylor series of sin(θ/2)/θ.
///
/// At 1e-8 the dropped term θ⁴/3840 is ~1e-35, far under one ulp, and it keeps θ = 0
/// (and θ² underflow for tiny vectors) away from the division.
const EXP_TAYLOR_BELOW: f64 = 1e-8;

/// The skew-symmetric matrix ω̂ with ω̂ v = ω × v (the "hat" of the paper's Appendix).
pub fn hat(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// Exponential map exp: R³ → SO(3), ω ↦ rotation by ‖ω‖ about ω/‖ω‖ (eq 1, Rodrigues).
///
/// Any finite ω is accepted, also one longer than π (it wraps). Accurate to one ulp in
/// every component, including at ω = 0 and for subnormal ω.
pub fn exp(w: &RotVec) -> Rot {
    // Scale first so that ‖ω‖² cannot underflow or overflow.
    let m = w.amax();
    if m == 0.0 {
        return Rot::identity();
    }
    if m > 1e150 {
        // ‖ω‖ itself may overflow (up to √3·f64::MAX), its half cannot: build the
        // quaternion from the half angle and the scaled axis.
        let u = w / m;
        let nu = u.norm();
        let (s, c) = ((0.5 * m) * nu).sin_cos();
        let a = u / nu;
        return Rot::new_unchecked(Quaternion::new(c, s * a.x, s * a.y, s * a.z));
    }
    let theta = if m < 1e-150 {
        m * (w / m).norm()
    } else {
        w.norm()
    };
    let half = 0.5 * theta;
    let (s, c) = half.sin_cos();
    let k = if theta < EXP_TAYLOR_BELOW {
        0.5 - theta * theta / 48.0
    } else {
        s / theta
    };
    Rot::new_unchecked(Quaternion::new(c, k * w.x, k * w.y, k * w.z))
}

/// `true` if ω lies on the excluded half sphere S² of eq 2–3.
///
/// Only vectors of norm exactly π (as produced by [`log`] for a quaternion with w = 0)
/// are ever tested, so the conditions q1–q3 are applied to the signs of the components.
pub fn on_excluded_half_sphere(w: &RotVec) -> bool {
    w.x < 0.0 || (w.x == 0.0 && (w.y < 0.0 || (w.y == 0.0 && w.z < 0.0)))
}

/// Logarithm map log: SO(3) → B_π \ S² (eq 1–3).
///
/// θ = 2·atan2(‖v‖, |w|) after choosing the sign of q so that w ≥ 0; this is accurate to
/// ~1 ulp at every angle (no `acos` of a trace). A rotation by exactly π (w = 0) has two
/// rotation vectors ±π·v/‖v‖; the paper's half-sphere rule keeps the one not on S².
pub fn log(q: &Rot) -> RotVec {
    let q = q.quaternion();
    let (w, v) = if q.w < 0.0 || (q.w == 0.0 && q.w.is_sign_negative()) {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let n = v.norm();
    if n == 0.0 {
        return RotVec::zeros();
    }
    // 2·atan2(n, w)/n is accurate for every n > 0, also subnormal, so no Taylor branch.
    let theta = 2.0 * n.atan2(w);
    let mut out = v * (theta / n);
    if w == 0.0 {
        // Exactly π: apply the half-sphere rule (eq 2–3).
        let mut unit = v / n;
        if on_excluded_half_sphere(&unit) {
            unit = -unit;
        }
        out = unit * std::f64::consts::PI;
    }
    out
}

/// Rotation angle ‖log(R)‖ ∈ [0, π], computed as 2·atan2(‖v‖, |w|) (robust at 0 and π).
pub fn angle(q: &Rot) -> f64 {
    let q = q.quaternion();
    2.0 * q.imag().norm().atan2(q.w.abs())
}

/// Geodesic distance d∠(R1, R2) = ‖log(R1ᵀR2)‖ (eq 4); equal to eq 6 but accurate at 0 and π.
pub fn distance(r1: &Rot, r2: &Rot) -> f64 {
    // |⟨q1, q2⟩| = cos(d/2), ‖q1* q2‖ imaginary part = sin(d/2): use both for atan2.
    angle(&(r1.inverse() * r2))
}

/// Composition R1 R2 (apply R2 in the frame of R1).
pub fn compose(r1: &Rot, r2: &Rot) -> Rot {
    r1 * r2
}

/// The rotation R1ᵀR2 from R1 to R2, expressed in R1's frame.
pub fn between(r1: &Rot, r2: &Rot) -> Rot {
    r1.inverse() * r2
}

/// A rotation matrix from a rotation.
pub fn to_matrix(q: &Rot) -> Matrix3<f64> {
    q.to_rotation_matrix().into_inner()
}

/// A rotation from a (numerically) orthonormal matrix with determinant +1.
///
/// Uses Shepperd's method (largest of the four diagonal combinations), so it is accurate
/// near π where the trace formula loses its axis.
pub fn from_matrix(m: &Matrix3<f64>) -> Rot {
    let t = m.trace();
    let d = [t, m[(0, 0)], m[(1, 1)], m[(2, 2)]];
    let mut best = 0;
    for i in 1..4 {
        if d[i] > d[best] {
            best = i;
        }
    }
    let q = match best {
        0 => {
            let r = (1.0 + t).sqrt();
            let s = 0.5 / r;
            Quaternion::new(
                0.5 * r,
                (m[(2, 1)] - m[(1, 2)]) * s,
                (m[(0, 2)] - m[(2, 0)]) * s,
                (m[(1, 0)] - m[(0, 1)]) * s,
            )
        }
        1 => {
            let r = (1.0 + m[(0, 0)] - m[(1, 1)] - m[(2, 2)]).sqrt();
            let s = 0.5 / r;
            Quaternion::new(
                (m[(2, 1)] - m[(1, 2)]) * s,
                0.5 * r,
                (m[(0, 1)] + m[(1, 0)]) * s,
                (m[(0, 2)] + m[(2, 0)]) * s,
            )
        }
        2 => {
            let r = (1.0 - m[(0, 0)] + m[(1, 1)] - m[(2, 2)]).sqrt();
            let s = 0.5 / r;
            Quaternion::new(
                (m[(0, 2)] - m[(2, 0)]) * s,
                (m[(0, 1)] + m[(1, 0)]) * s,
                0.5 * r,
                (m[(1, 2)] + m[(2, 1)]) * s,
            )
        }
        _ => {
            let r = (1.0 - m[(0, 0)] - m[(1, 1)] + m[(2, 2)]).sqrt();
            let s = 0.5 / r;
            Quaternion::new(
                (m[(1, 0)] - m[(0, 1)]) * s,
                (m[(0, 2)] + m[(2, 0)]) * s,
                (m[(1, 2)] + m[(2, 1)]) * s,
                0.5 * r,
            )
        }
    };
    UnitQuaternion::from_quaternion(q)
}

/// A rotation from Hamilton components `[w, x, y, z]`, validated.
///
/// Rejects non-finite components, the zero quaternion and a norm off 1 by more than
/// [`QUAT_NORM_TOLERANCE`]; within the tolerance the quaternion is normalised (one already unit to
/// within 4 ε is kept as it is, so that normalising twice changes nothing).
pub fn rot_from_wxyz(what: &'static str, c: [f64; 4]) -> Result<Rot, GeometryError> {
    if c.iter().any(|x| !x.is_finite()) {
        return Err(GeometryError::NonFinite {
            what,
            values: c.to_vec(),
        });
    }
    let q = Quaternion::new(c[0], c[1], c[2], c[3]);
    let norm = q.norm();
    if norm == 0.0 {
        return Err(GeometryError::ZeroQuaternion { what });
    }
    if (norm - 1.0).abs() > QUAT_NORM_TOLERANCE {
        return Err(GeometryError::NotUnit {
            what,
            norm,
            tolerance: QUAT_NORM_TOLERANCE,
        });
    }
    // Unit to within rounding: taken as given, so that normalising is idempotent (a
    // rotation written out and read back, as recordings do, is the same rotation to the
    // bit, and a replay steps exactly as the live run did).
    if (norm - 1.0).abs() <= 4.0 * f64::EPSILON {
        return Ok(Rot::new_unchecked(q));
    }
    Ok(Rot::new_unchecked(q / norm))
}

/// Hamilton components `[w, x, y, z]` of a rotation, with the sign chosen so that w ≥ 0.
///
/// At w = 0 (a rotation by π) the sign is chosen by the half-sphere rule of eq 2–3 on the
/// vector part, so that equal rotations always print equal components.
pub fn rot_to_wxyz(q: &Rot) -> [f64; 4] {
    let q = q.quaternion();
    let flip = q.w < 0.0 || (q.w == 0.0 && on_excluded_half_sphere(&q.imag()));
    let s = if flip { -1.0 } else { 1.0 };
    // `+ 0.0` turns a −0 into +0 so the output is canonical to the bit.
    [s * q.w + 0.0, s * q.i + 0.0, s * q.j + 0.0, s * q.k + 0.0]
}

/// A unit axis from any finite non-zero vector (eq 19: κ is a unit vector).
///
/// The vector is scaled by its largest component before normalising, so a direction of
/// any length — also a subnormal one — is normalised exactly; only zero is refused.
pub fn axis_from(what: &'static str, v: [f64; 3]) -> Result<Axis, GeometryError> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(GeometryError::NonFinite {
            what,
            values: v.to_vec(),
        });
    }
    let v = Vector3::from(v);
    let m = v.amax();
    if m == 0.0 {
        return Err(GeometryError::ZeroAxis { what });
    }
    Ok(Unit::new_normalize(v / m))
}

/// A validated finite vector (positions).
pub fn vec_from(what: &'static str, v: [f64; 3]) -> Result<Vector3<f64>, GeometryError> {
    if v.iter().any(|x| !x.is_finite()) {
        return Err(GeometryError::NonFinite {
            what,
            values: v.to_vec(),
        });
    }
    Ok(Vector3::from(v))
}

/// Two unit vectors `(e1, e2)` completing `axis` to a right-handed orthonormal basis:
/// `e1 × e2 = axis`. `e1` is `axis × x̂` normalised, or `axis × ŷ` when `axis` is within
/// about 25° of ±x̂ (|axis.x| ≥ 0.9), so the cross product never nears zero. A circle
/// about `axis` is `cos t e1 + sin t e2`.
pub fn perpendicular_basis(axis: &Axis) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if axis.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let e1 = axis.cross(&helper).normalize();
    let e2 = axis.cross(&e1);
    (e1, e2)
}

/// Wrap an angle into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > -PI && a <= PI {
        return a;
    }
    let r = a.rem_euclid(TAU); // [0, 2π)
    if r > PI { r - TAU } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Found by the tuning fuzzer (ᵒR_m = (−f64::MAX, 8.5, −f64::MAX)): ‖ω‖ overflowed to
    /// ∞ and exp gave NaN. Any finite ω is a rotation: exp is unit and finite for all of
    /// them, about ω's direction.
    #[test]
    fn exp_of_huge_rotation_vectors_is_a_rotation() {
        for w in [
            Vector3::new(-f64::MAX, 8.5, -f64::MAX),
            Vector3::new(f64::MAX, f64::MAX, f64::MAX),
            Vector3::new(0.0, 0.0, -f64::MAX),
            Vector3::new(1e151, -3e150, 2e150),
        ] {
            let q = exp(&w);
            assert!(q.coords.iter().all(|x| x.is_finite()), "{w:?}");
            assert!((q.coords.norm() - 1.0).abs() < 1e-15, "{w:?}");
            // The axis is ω's direction (the angle is beyond any precision).
            let v = q.imag();
            if v.norm() > 1e-3 {
                assert!(v.normalize().cross(&w.normalize()).norm() < 1e-12, "{w:?}");
            }
        }
    }

    #[test]
    fn exp_log_round_trip_small_and_pi() {
        for w in [
            Vector3::new(1e-12, 0.0, 0.0),
            Vector3::new(1e-6, -2e-6, 3e-7),
            Vector3::new(0.3, -1.2, 0.5),
            Vector3::new(PI - 1e-9, 0.0, 0.0),
            Vector3::new(0.0, PI, 0.0),
        ] {
            let back = log(&exp(&w));
            assert!(
                (back - w).norm() <= 4e-16 * w.norm().max(1.0),
                "{w:?} -> {back:?}"
            );
        }
    }

    #[test]
    fn half_sphere_rule_at_pi() {
        // Both representatives of a π rotation about x map to +πx.
        for s in [1.0, -1.0] {
            let q = Rot::new_unchecked(Quaternion::new(0.0, s, 0.0, 0.0));
            assert_eq!(log(&q), Vector3::new(PI, 0.0, 0.0));
        }
        let q = Rot::new_unchecked(Quaternion::new(0.0, 0.0, -1.0, 0.0));
        assert_eq!(log(&q), Vector3::new(0.0, PI, 0.0));
        let q = Rot::new_unchecked(Quaternion::new(-0.0, 0.0, 0.0, -1.0));
        assert_eq!(log(&q), Vector3::new(0.0, 0.0, PI));
        assert!(on_excluded_half_sphere(&Vector3::new(-PI, 0.0, 0.0)));
        assert!(!on_excluded_half_sphere(&Vector3::new(0.0, 0.0, PI)));
    }

    #[test]
    fn perpendicular_basis_is_orthonormal_and_right_handed() {
        let mut axes = vec![
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::y(),
            Vector3::z(),
            -Vector3::z(),
            // Either side of the switch at |x| = 0.9, and near each unit axis.
            Vector3::new(0.9, 0.3, 0.1),
            Vector3::new(0.89, 0.4, 0.2),
            Vector3::new(1.0, 1e-9, -1e-9),
            Vector3::new(1e-9, 1.0, 1e-9),
            Vector3::new(-1e-9, 1e-9, -1.0),
        ];
        // Pseudo-random directions (a fixed linear congruential sequence).
        let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..200 {
            axes.push(Vector3::new(next(), next(), next()));
        }
        for v in axes {
            let axis = Axis::new_normalize(v);
            let (e1, e2) = perpendicular_basis(&axis);
            let residuals = [
                ("|e1| − 1", e1.norm() - 1.0),
                ("|e2| − 1", e2.norm() - 1.0),
                ("e1·axis", e1.dot(&axis)),
                ("e2·axis", e2.dot(&axis)),
                ("e1·e2", e1.dot(&e2)),
                (
                    "|e1 × e2 − axis|",
                    (e1.cross(&e2) - axis.into_inner()).norm(),
                ),
            ];
            for (name, residual) in residuals {
                assert!(residual.abs() < 1e-15, "{name} = {residual} for {axis:?}");
            }
        }
    }

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
        assert_eq!(wrap_angle(0.25), 0.25);
    }

    #[test]
    fn validation_errors() {
        assert!(matches!(
            rot_from_wxyz("q", [0.0; 4]),
            Err(GeometryError::ZeroQuaternion { .. })
        ));
        assert!(matches!(
            rot_from_wxyz("q", [f64::NAN, 0.0, 0.0, 1.0]),
            Err(GeometryError::NonFinite { .. })
        ));
        assert!(matches!(
            rot_from_wxyz("q", [2.0, 0.0, 0.0, 0.0]),
            Err(GeometryError::NotUnit { .. })
        ));
        // A sloppy unit quaternion (norm off 1 by ~3e-5) is accepted and normalised.
        assert!(rot_from_wxyz("q", [0.6, 0.80004, 0.0, 0.0]).is_ok());
        assert!(matches!(
            axis_from("k", [0.0; 3]),
            Err(GeometryError::ZeroAxis { .. })
        ));
        let a = axis_from("k", [1e-310, 0.0, 1e-310]).unwrap();
        assert!((a.norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn shepperd_matches_near_pi() {
        let w = Vector3::new(0.3, -0.4, 0.5).normalize() * (PI - 1e-10);
        let q = exp(&w);
        let q2 = from_matrix(&to_matrix(&q));
        assert!(distance(&q, &q2) < 1e-14);
    }
}
