//! A serial chain of five movable joints, as loaded from a URDF ([`crate::robot::urdf`]):
//! forward kinematics, the geometric Jacobian and the missing rotational DoF κ of any such
//! arm, so that IOM (eq 28–29) can drive robots other than the built-in Teleop-Man.
//!
//! A chain is a list of joints, each placed in the frame of the one before it by a fixed
//! transform (URDF's `<origin>`, with the fixed joints between two movable ones folded
//! in), moving about (revolute) or along (prismatic) its own axis; a last fixed transform
//! places the controlled frame (the tip link) on the fifth joint's frame:
//!
//! ```text
//! base_from_tip(q) = ∏ᵢ [ parent_from_jointᵢ · motionᵢ(qᵢ) ] · joint5_from_tip
//! ```
//!
//! The Jacobian is the geometric one in the base frame (linear velocity of the tip origin,
//! then angular velocity): for a revolute joint with world axis aᵢ through oᵢ the column
//! is (aᵢ × (p − oᵢ), aᵢ); for a prismatic one (aᵢ, 0). κ is the rotation the chain
//! cannot make with the tip position held, in the tip frame
//! ([`crate::robot::kappa_from_jacobian`]'s definition, computed by [`kappa_by_minors`]);
//! where it is not defined (J_p rank-deficient, or the wrist's two rotations degenerate)
//! the chain says so with [`KinematicsError::Singular`], never a NaN.
//!
//! The session evaluates this every control step, so [`SerialChain::new`] compiles the
//! product once: each fixed transform as a 3×3 matrix and a translation (no product at
//! all for an identity rotation), each joint's motion specialised to its axis (about ±x,
//! ±y or ±z of its frame only two columns of the accumulated rotation change and the
//! world axis is a column; a general axis by Rodrigues), and one quaternion taken from the
//! tip's matrix, with w ≥ 0.

use nalgebra::{Isometry3, Matrix3, Rotation3, UnitQuaternion, Vector3};

use super::{Jacobian, JointFrame, Joints, Kinematics, N_JOINTS, Pose, kappa_from_jacobian};
use crate::geometry::{Axis, Rot};

/// How a joint moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Rotation about the axis, within limits.
    Revolute,
    /// Rotation about the axis, unlimited.
    Continuous,
    /// Translation along the axis, within limits (metres).
    Prismatic,
}

impl JointKind {
    /// The URDF name.
    pub fn name(self) -> &'static str {
        match self {
            JointKind::Revolute => "revolute",
            JointKind::Continuous => "continuous",
            JointKind::Prismatic => "prismatic",
        }
    }
}

/// One movable joint of a [`SerialChain`].
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// The URDF joint name.
    pub name: String,
    /// How it moves.
    pub kind: JointKind,
    /// The joint frame at q = 0 in the previous joint's frame (the base frame for the
    /// first), fixed joints in between folded in.
    pub parent_from_joint: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position limits (lower, upper): radians or metres; infinite for a continuous joint.
    pub limits: (f64, f64),
    /// Speed limit (rad/s or m/s); `None` where the URDF gives none (or 0).
    pub velocity_limit: Option<f64>,
}

/// Why a chain's kinematics are not defined at a configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// A joint value is NaN or infinite.
    #[error("joint {index} ({name}) is not a finite number: {value}")]
    NonFinite {
        /// 1-based joint index.
        index: usize,
        /// Joint name.
        name: String,
        /// The value.
        value: f64,
    },
    /// The joint values or the chain's transforms are so large that the pose overflows.
    #[error("the tip pose is not finite (joint values or link transforms too large)")]
    Overflow,
    /// κ is not defined here: the position Jacobian loses rank (the tip cannot move in
    /// every direction) or the two rotations left with the tip held are not independent.
    #[error("singular configuration: {0}")]
    Singular(&'static str),
}

/// A serial chain of five movable joints from a base link to a tip link.
///
/// Built by [`SerialChain::new`], which compiles the joints into the form the kinematics
/// evaluate (see [`SerialChain::kinematics`]). The public fields describe the chain as
/// loaded and are what it was compiled from: a chain built from changed fields is a new
/// chain, made by [`SerialChain::new`] again.
#[derive(Debug, Clone, PartialEq)]
pub struct SerialChain {
    /// The robot's name (URDF `<robot name>`).
    pub name: String,
    /// The base link (the frame poses are given in).
    pub base_link: String,
    /// The tip link (the controlled frame).
    pub tip_link: String,
    /// The five movable joints, base to tip.
    pub joints: Vec<ChainJoint>,
    /// The tip frame in the fifth joint's frame (the fixed joints after it).
    pub joint5_from_tip: Isometry3<f64>,
    compiled: Compiled,
}

/// A fixed transform as a rotation matrix and a translation, the rotation `None` where it
/// is the identity (URDF origins without `rpy` cost no product then).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Fixed {
    rot: Option<Cols>,
    trans: Vector3<f64>,
}

/// A 3×3 matrix as its columns: the products below are written out on them (nalgebra's
/// general matrix product measured slower for these 3×3 ones).
type Cols = [Vector3<f64>; 3];

/// M v for M given by its columns.
#[inline(always)]
fn mul_vec(m: &Cols, v: &Vector3<f64>) -> Vector3<f64> {
    m[0] * v.x + m[1] * v.y + m[2] * v.z
}

/// A B for matrices given by their columns.
#[inline(always)]
fn mul_cols(a: &Cols, b: &Cols) -> Cols {
    [mul_vec(a, &b[0]), mul_vec(a, &b[1]), mul_vec(a, &b[2])]
}

fn cols(m: &Matrix3<f64>) -> Cols {
    [m.column(0).into(), m.column(1).into(), m.column(2).into()]
}

const IDENTITY: Cols = [
    Vector3::new(1.0, 0.0, 0.0),
    Vector3::new(0.0, 1.0, 0.0),
    Vector3::new(0.0, 0.0, 1.0),
];

impl Fixed {
    fn new(t: &Isometry3<f64>) -> Self {
        let m = t.rotation.to_rotation_matrix().into_inner();
        Self {
            rot: (m != Matrix3::identity()).then(|| cols(&m)),
            trans: t.translation.vector,
        }
    }

    /// (R, p) ← (R, p) · self.
    #[inline(always)]
    fn apply(&self, r: &mut Cols, p: &mut Vector3<f64>) {
        *p += mul_vec(r, &self.trans);
        if let Some(f) = &self.rot {
            *r = mul_cols(r, f);
        }
    }
}

/// A joint's motion, specialised by its axis in the joint frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    /// Rotation about ±x, ±y or ±z of the joint frame (`axis` 0, 1, 2): only two columns
    /// of the frame change, and the world axis is ±a column.
    AlignedRevolute { axis: usize, sign: f64 },
    /// Rotation about a general unit axis a, by Rodrigues: I + sin q [a]× + (1 − cos q) [a]×².
    Revolute {
        axis: Vector3<f64>,
        k: Cols,
        k2: Cols,
    },
    /// Translation along the unit axis.
    Prismatic { axis: Vector3<f64> },
}

impl Motion {
    fn new(j: &ChainJoint) -> Self {
        let a = j.axis;
        match j.kind {
            JointKind::Prismatic => Motion::Prismatic { axis: a },
            JointKind::Revolute | JointKind::Continuous => {
                let aligned =
                    (0..3).find(|&i| a[i].abs() == 1.0 && (0..3).all(|k| k == i || a[k] == 0.0));
                match aligned {
                    Some(axis) => Motion::AlignedRevolute {
                        axis,
                        sign: a[axis],
                    },
                    None => {
                        let k = a.cross_matrix();
                        Motion::Revolute {
                            axis: a,
                            k: cols(&k),
                            k2: cols(&(k * k)),
                        }
                    }
                }
            }
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct CompiledJoint {
    fixed: Fixed,
    motion: Motion,
}

/// The chain as the kinematics evaluate it: 3×3 matrices instead of isometries.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Compiled {
    joints: [CompiledJoint; N_JOINTS],
    tip: Fixed,
}

/// R ← R · rot_k(θ) for the rotation about frame axis k, with (a, b) the next two axes in
/// cyclic order: e_a ↦ c e_a + s e_b, e_b ↦ −s e_a + c e_b.
#[inline(always)]
fn turn_columns<const A: usize, const B: usize>(r: &mut Cols, s: f64, c: f64) {
    let (ra, rb) = (r[A], r[B]);
    r[A] = ra * c + rb * s;
    r[B] = rb * c - ra * s;
}

/// The message of [`KinematicsError::Singular`] for κ.
const KAPPA_SINGULAR: &str = "the tip cannot move in every direction, or its remaining rotations are not \
                              independent";

impl SerialChain {
    /// A chain of five movable joints (unit axes, as [`ChainJoint::axis`] says) and the
    /// tip's transform after the fifth.
    pub fn new(
        name: impl Into<String>,
        base_link: impl Into<String>,
        tip_link: impl Into<String>,
        joints: [ChainJoint; N_JOINTS],
        joint5_from_tip: Isometry3<f64>,
    ) -> Self {
        let compiled = Compiled {
            joints: std::array::from_fn(|i| CompiledJoint {
                fixed: Fixed::new(&joints[i].parent_from_joint),
                motion: Motion::new(&joints[i]),
            }),
            tip: Fixed::new(&joint5_from_tip),
        };
        Self {
            name: name.into(),
            base_link: base_link.into(),
            tip_link: tip_link.into(),
            joints: joints.into(),
            joint5_from_tip,
            compiled,
        }
    }

    fn check(&self, q: &Joints) -> Result<(), KinematicsError> {
        match q.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(KinematicsError::NonFinite {
                index: i + 1,
                name: self.joints[i].name.clone(),
                value: q[i],
            }),
            None => Ok(()),
        }
    }

    /// Walk the chain base to tip: `visit(i, R, o, a)` gets joint i's frame after its
    /// motion (rotation R, origin o, base frame) and its world axis a; returns the tip's
    /// rotation matrix and position. A joint's motion leaves its axis fixed, so the axis
    /// is the same before and after it.
    #[inline(always)]
    fn walk(
        &self,
        q: &Joints,
        mut visit: impl FnMut(usize, &Cols, &Vector3<f64>, &Vector3<f64>),
    ) -> (Matrix3<f64>, Vector3<f64>) {
        // The first joint's fixed transform is its frame: no product with the identity.
        let first = &self.compiled.joints[0].fixed;
        let mut r = first.rot.unwrap_or(IDENTITY);
        let mut p = first.trans;
        for (i, j) in self.compiled.joints.iter().enumerate() {
            if i > 0 {
                j.fixed.apply(&mut r, &mut p);
            }
            let a = match j.motion {
                Motion::AlignedRevolute { axis, sign } => {
                    let (s, c) = (sign * q[i]).sin_cos();
                    match axis {
                        0 => turn_columns::<1, 2>(&mut r, s, c),
                        1 => turn_columns::<2, 0>(&mut r, s, c),
                        _ => turn_columns::<0, 1>(&mut r, s, c),
                    }
                    r[axis] * sign
                }
                Motion::Revolute { axis, k, k2 } => {
                    let (s, c) = q[i].sin_cos();
                    let a = mul_vec(&r, &axis);
                    let m: Cols =
                        std::array::from_fn(|n| IDENTITY[n] + k[n] * s + k2[n] * (1.0 - c));
                    r = mul_cols(&r, &m);
                    a
                }
                Motion::Prismatic { axis } => {
                    let a = mul_vec(&r, &axis);
                    p += a * q[i];
                    a
                }
            };
            visit(i, &r, &p, &a);
        }
        self.compiled.tip.apply(&mut r, &mut p);
        (Matrix3::from_columns(&r), p)
    }

    /// The tip pose in the base frame (non-finite joint values are refused).
    pub fn fk(&self, q: &Joints) -> Result<Pose, KinematicsError> {
        self.check(q)?;
        let (r, p) = self.walk(q, |_, _, _, _| {});
        finite(pose_of(&r, &p))
    }

    /// The tip pose and the geometric Jacobian (base frame), in one pass.
    pub fn kinematics(&self, q: &Joints) -> Result<Kinematics, KinematicsError> {
        self.check(q)?;
        let mut axes = [Vector3::zeros(); N_JOINTS];
        let mut origins = [Vector3::zeros(); N_JOINTS];
        let (r, p) = self.walk(q, |i, _, o, a| {
            axes[i] = *a;
            origins[i] = *o;
        });
        let mut jacobian = Jacobian::zeros();
        for (i, j) in self.compiled.joints.iter().enumerate() {
            let a = axes[i];
            let (v, w) = match j.motion {
                Motion::Prismatic { .. } => (a, Vector3::zeros()),
                _ => (a.cross(&(p - origins[i])), a),
            };
            jacobian.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            jacobian.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        if !jacobian.iter().all(|x| x.is_finite()) {
            return Err(KinematicsError::Overflow);
        }
        Ok(Kinematics {
            pose: finite(pose_of(&r, &p))?,
            jacobian,
        })
    }

    /// κ at `q`, in the tip frame (the missing DoF of eq 27 for this chain).
    pub fn kappa(&self, q: &Joints) -> Result<Axis, KinematicsError> {
        kappa_at(&self.kinematics(q)?)
    }

    /// Every joint's frame and world axis (for drawing the arm).
    pub fn joint_frames(&self, q: &Joints) -> Result<[JointFrame; N_JOINTS], KinematicsError> {
        self.check(q)?;
        let mut frames = [JointFrame {
            world_from_joint: Pose {
                p: Vector3::zeros(),
                r: Rot::identity(),
            },
            axis_world: Vector3::zeros(),
        }; N_JOINTS];
        let (r, p) = self.walk(q, |i, r, o, a| {
            frames[i] = JointFrame {
                world_from_joint: pose_of(&Matrix3::from_columns(r), o),
                axis_world: *a,
            };
        });
        finite(pose_of(&r, &p))?;
        Ok(frames)
    }

    /// Lower position limits.
    pub fn q_min(&self) -> Joints {
        Joints::from_fn(|i, _| self.joints[i].limits.0)
    }

    /// Upper position limits.
    pub fn q_max(&self) -> Joints {
        Joints::from_fn(|i, _| self.joints[i].limits.1)
    }

    /// Clamp a joint vector into the position limits.
    pub fn clamp(&self, q: &Joints) -> Joints {
        Joints::from_fn(|i, _| {
            let (lo, hi) = self.joints[i].limits;
            q[i].clamp(lo, hi)
        })
    }
}

/// κ from a chain's pose and Jacobian ([`SerialChain::kinematics`]), for a caller that has
/// them already: [`kappa_by_minors`], with an undefined κ as [`KinematicsError::Singular`].
pub fn kappa_at(kin: &Kinematics) -> Result<Axis, KinematicsError> {
    kappa_by_minors(&kin.jacobian, &kin.pose.r).ok_or(KinematicsError::Singular(KAPPA_SINGULAR))
}

/// The three-column subsets of J_p's five columns, as bit masks.
const TRIPLES: [usize; 10] = [
    0b00111, 0b01011, 0b10011, 0b01101, 0b10101, 0b11001, 0b01110, 0b10110, 0b11010, 0b11100,
];

/// [`kappa_from_jacobian`]'s κ (the same definition, frame and sign convention), from J_p's
/// 3×3 minors instead of the projector I − J_p⁺J_p.
///
/// The ten minors d_T = det(J_p[:, T]) give det(J_pJ_pᵀ) = Σ d_T² (Cauchy–Binet), the
/// rank test, and the null space: the minor of largest magnitude picks three columns T
/// to solve for, and for each of the two other columns l the vector with entries
/// ±d_{S∖x}/d_T on S = T ∪ {l} (alternating signs, the Laplace expansion of a 4×4
/// determinant with a repeated row) is in the null space, 1 at l and at most 1 in
/// magnitude elsewhere. Their angular velocities ω₁ = J_ω n₁, ω₂ = J_ω n₂ span the
/// rotations the tip can make while held, the column space of J_ω N, and κ is their
/// normal ω₁ × ω₂, turned into the tip frame by R_sᵀ.
///
/// The decision whether κ is defined stays [`kappa_from_jacobian`]'s: this path answers only
/// where both of that function's tests pass with room (a factor 4 over what its thresholds
/// need, so that rounding cannot flip them), and hands every other Jacobian to it, which
/// then answers, `None` at the singular ones. With G the Gram matrix of (n₁, n₂) and
/// H that of (ω₁, ω₂), the singular values of J_ω N satisfy σ₁²σ₂² = ‖ω₁ × ω₂‖²/det G and
/// σ₁² + σ₂² = tr(H G⁻¹), and the best pair of its columns has a cross product of at least
/// σ₁σ₂/√10 (the 2×2 minors of an orthonormal 5×2 basis have squares summing to 1), which
/// bounds that function's plane test; ‖J_p‖²_F ≥ ‖J_pJ_pᵀ‖_F bounds its rank test.
pub fn kappa_by_minors(j: &Jacobian, r_s: &Rot) -> Option<Axis> {
    fast_kappa(j, r_s).or_else(|| kappa_from_jacobian(j, r_s))
}

/// The regular case of [`kappa_by_minors`]; `None` where it is not clearly regular.
#[inline(always)]
fn fast_kappa(j: &Jacobian, r_s: &Rot) -> Option<Axis> {
    let c: [Vector3<f64>; N_JOINTS] =
        std::array::from_fn(|i| j.fixed_view::<3, 1>(0, i).into_owned());
    let mut d = [0.0f64; 32];
    for i in 0..3 {
        for k in i + 1..4 {
            let x = c[i].cross(&c[k]);
            for l in k + 1..N_JOINTS {
                d[(1 << i) | (1 << k) | (1 << l)] = x.dot(&c[l]);
            }
        }
    }
    let mut det_jjt = 0.0;
    let mut pivot = TRIPLES[0];
    for &t in &TRIPLES {
        det_jjt += d[t] * d[t];
        if d[t].abs() > d[pivot].abs() {
            pivot = t;
        }
    }
    let fro2: f64 = c.iter().map(|x| x.norm_squared()).sum();
    // kappa_from_jacobian's rank test: det(J_pJ_pᵀ) ≥ 1e-12 ‖J_pJ_pᵀ‖³_F.
    if !(det_jjt >= 4e-12 * fro2 * fro2 * fro2 && det_jjt > 0.0) {
        return None;
    }
    let inv = 1.0 / d[pivot];
    let rest = 0b11111 ^ pivot;
    let (l1, l2) = (
        rest.trailing_zeros(),
        usize::BITS - 1 - rest.leading_zeros(),
    );
    let null = |s: usize| -> [f64; N_JOINTS] {
        let mut n = [0.0; N_JOINTS];
        let mut sign = inv;
        for (x, nx) in n.iter_mut().enumerate() {
            if s & (1 << x) != 0 {
                *nx = sign * d[s ^ (1 << x)];
                sign = -sign;
            }
        }
        n
    };
    let (n1, n2) = (null(pivot | 1 << l1), null(pivot | 1 << l2));
    let (mut w1, mut w2) = (Vector3::zeros(), Vector3::zeros());
    let (mut g11, mut g12, mut g22) = (0.0, 0.0, 0.0);
    for x in 0..N_JOINTS {
        let jw: Vector3<f64> = j.fixed_view::<3, 1>(3, x).into_owned();
        w1 += jw * n1[x];
        w2 += jw * n2[x];
        g11 += n1[x] * n1[x];
        g12 += n1[x] * n2[x];
        g22 += n2[x] * n2[x];
    }
    let normal = w1.cross(&w2);
    let area2 = normal.norm_squared();
    let det_g = g11 * g22 - g12 * g12;
    let f_det_g = w1.norm_squared() * g22 - 2.0 * w1.dot(&w2) * g12 + w2.norm_squared() * g11;
    // kappa_from_jacobian's plane test, best pair² > 1e-10 f², from σ₁²σ₂² ≥ 1e-9 f²:
    // area2/det G ≥ 4e-9 (f_det_g/det G)².
    let (lhs, rhs) = (area2 * det_g, 4e-9 * f_det_g * f_det_g);
    if !(lhs.is_finite() && rhs.is_finite() && lhs >= rhs && area2 > 0.0) {
        return None;
    }
    let mut k = r_s.inverse_transform_vector(&(normal / area2.sqrt()));
    if k[k.iamax()] < 0.0 {
        k = -k;
    }
    Some(Axis::new_normalize(k))
}

/// A pose whose every number is finite, or [`KinematicsError::Overflow`].
fn finite(p: Pose) -> Result<Pose, KinematicsError> {
    if p.p.iter().chain(p.r.coords.iter()).all(|x| x.is_finite()) {
        Ok(p)
    } else {
        Err(KinematicsError::Overflow)
    }
}

/// The pose of a frame given as a rotation matrix (orthonormal to rounding) and an origin;
/// the quaternion with w ≥ 0.
fn pose_of(r: &Matrix3<f64>, p: &Vector3<f64>) -> Pose {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    let q = if q.w < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        q
    };
    Pose { p: *p, r: q }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use nalgebra::{DMatrix, Quaternion, SMatrix, Translation3};
    use proptest::prelude::*;

    use super::*;
    use crate::robot::urdf::{ChainSpec, chain_from_urdf};

    const SO100: &str = include_str!("../../assets/robots/so100/so100.urdf");

    fn so100() -> SerialChain {
        chain_from_urdf(SO100, &ChainSpec::default()).expect("the SO-100 loads")
    }

    // --- the oracle: the chain as a product of isometries, unit quaternions throughout ---

    fn motion(j: &ChainJoint, q: f64) -> Isometry3<f64> {
        match j.kind {
            JointKind::Revolute | JointKind::Continuous => {
                let (s, c) = (0.5 * q).sin_cos();
                let a = j.axis * s;
                Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::new_unchecked(Quaternion::new(c, a.x, a.y, a.z)),
                )
            }
            JointKind::Prismatic => {
                Isometry3::from_parts(Translation3::from(j.axis * q), UnitQuaternion::identity())
            }
        }
    }

    /// Pose, Jacobian and joint frames from the public fields alone.
    fn oracle(c: &SerialChain, q: &Joints) -> (Kinematics, [JointFrame; N_JOINTS]) {
        let mut t = Isometry3::identity();
        let mut frames = [Isometry3::identity(); N_JOINTS];
        for (i, j) in c.joints.iter().enumerate() {
            t = t * j.parent_from_joint * motion(j, q[i]);
            frames[i] = t;
        }
        let tip = t * c.joint5_from_tip;
        let p = tip.translation.vector;
        let mut jacobian = Jacobian::zeros();
        for (i, (j, f)) in c.joints.iter().zip(&frames).enumerate() {
            let a = f.rotation * j.axis;
            let (v, w) = match j.kind {
                JointKind::Prismatic => (a, Vector3::zeros()),
                _ => (a.cross(&(p - f.translation.vector)), a),
            };
            jacobian.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            jacobian.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        let pose = |t: &Isometry3<f64>| Pose {
            p: t.translation.vector,
            r: t.rotation,
        };
        (
            Kinematics {
                pose: pose(&tip),
                jacobian,
            },
            std::array::from_fn(|i| JointFrame {
                world_from_joint: pose(&frames[i]),
                axis_world: frames[i].rotation * c.joints[i].axis,
            }),
        )
    }

    fn assert_pose_eq(a: &Pose, b: &Pose, what: &str) {
        assert!(
            (a.p - b.p).norm() < 1e-12,
            "{what}: p {:?} vs {:?}",
            a.p,
            b.p
        );
        let (ra, rb) = (a.r.to_rotation_matrix(), b.r.to_rotation_matrix());
        assert!(
            (ra.matrix() - rb.matrix()).norm() < 1e-12,
            "{what}: R {ra:?} vs {rb:?}"
        );
        assert!(
            (a.r.norm() - 1.0).abs() < 1e-12,
            "{what}: |q| = {}",
            a.r.norm()
        );
        assert!(a.r.w >= 0.0, "{what}: w < 0");
    }

    /// The fast path's pose, Jacobian and joint frames against the oracle (1e-12).
    fn check_kinematics(c: &SerialChain, q: &Joints) -> Kinematics {
        let (want, want_frames) = oracle(c, q);
        let got = c.kinematics(q).expect("finite");
        assert_pose_eq(&got.pose, &want.pose, "tip");
        assert_pose_eq(&c.fk(q).unwrap(), &want.pose, "fk");
        let dj = (got.jacobian - want.jacobian).abs().max();
        assert!(dj < 1e-12, "Jacobian off by {dj:e} at {q:?}");
        for (i, (f, w)) in c
            .joint_frames(q)
            .unwrap()
            .iter()
            .zip(&want_frames)
            .enumerate()
        {
            assert_pose_eq(
                &f.world_from_joint,
                &w.world_from_joint,
                &format!("joint {i}"),
            );
            assert!((f.axis_world - w.axis_world).norm() < 1e-12, "axis {i}");
        }
        got
    }

    /// An SVD with an iteration bound (nalgebra's default has none).
    fn svd(m: DMatrix<f64>) -> nalgebra::SVD<f64, nalgebra::Dyn, nalgebra::Dyn> {
        nalgebra::SVD::try_new(m.clone(), true, true, f64::EPSILON, 10_000)
            .unwrap_or_else(|| panic!("no SVD of {m}"))
    }

    /// κ from SVDs (independent of both functions under test): the null space of J_p as
    /// the last two right singular vectors, the normal of the plane their angular
    /// velocities span, in the tip frame with the sign convention; with the problem's
    /// condition, cond(J_p)·σ₁/σ₂ of J_ω on that null space (how much rounding in the
    /// Jacobian can turn κ). `None` where J_p or that image has rank < 2 numerically.
    fn svd_kappa(j: &Jacobian, r: &Rot) -> Option<(Vector3<f64>, f64)> {
        let mut jp = DMatrix::<f64>::zeros(5, 5);
        for (row, col) in (0..3).flat_map(|r| (0..5).map(move |c| (r, c))) {
            jp[(row, col)] = j[(row, col)];
        }
        let s = svd(jp);
        let mut order: Vec<usize> = (0..5).collect();
        order.sort_by(|&a, &b| s.singular_values[b].total_cmp(&s.singular_values[a]));
        let sv = |i: usize| s.singular_values[order[i]];
        if sv(2) <= 0.0 {
            return None;
        }
        let v_t = s.v_t.as_ref().unwrap();
        let null = |i: usize| -> SMatrix<f64, 5, 1> { SMatrix::from_fn(|x, _| v_t[(order[i], x)]) };
        let jw: SMatrix<f64, 3, 5> = j.fixed_rows::<3>(3).into_owned();
        let (w1, w2) = (jw * null(3), jw * null(4));
        let normal = w1.cross(&w2);
        let w = SMatrix::<f64, 3, 2>::from_columns(&[w1, w2]);
        let ws = svd(DMatrix::from_column_slice(3, 2, w.as_slice())).singular_values;
        let (s1, s2) = (ws.max(), ws.min());
        if s2 <= 0.0 {
            return None;
        }
        let mut k = r.inverse_transform_vector(&normal.normalize());
        if k[k.iamax()] < 0.0 {
            k = -k;
        }
        Some((k, sv(0) / sv(2) * s1 / s2))
    }

    /// cond(J_p)·σ₁/σ₂, cond(J_p) and σ₂/σ₁ of the held rotations (as [`svd_kappa`]).
    fn conditions(j: &Jacobian) -> (f64, f64, f64) {
        let s = svd(DMatrix::from_fn(3, 5, |r, c| j[(r, c)])).singular_values;
        let rank_cond = s.max() / s.min();
        let (_, cond) = svd_kappa(j, &Rot::identity()).unwrap_or((Vector3::zeros(), f64::INFINITY));
        (cond, rank_cond, rank_cond / cond)
    }

    /// κ by minors against `kappa_from_jacobian` and the SVD. Where the minors answer:
    /// the reference defines κ too, the SVD's axis within 10³·ε·condition (1e-9 at
    /// least), and the reference's axis within 1e-9 where its normal equations are that
    /// accurate (condition < 10³); they must answer where J_p and the held rotations are
    /// well conditioned (cond(J_p) < 100, σ₂/σ₁ > 0.01). Elsewhere the answer is the
    /// reference's, `None` at its singular set.
    fn check_kappa(j: &Jacobian, r: &Rot) -> Option<Axis> {
        let (got, reference) = (kappa_by_minors(j, r), kappa_from_jacobian(j, r));
        let svd = svd_kappa(j, r);
        let Some(fast) = fast_kappa(j, r) else {
            assert_eq!(got, reference);
            if let Some((_, cond)) = svd {
                let (_, rank_cond, plane) = conditions(j);
                assert!(
                    rank_cond >= 100.0 || plane <= 0.01,
                    "the minors left a regular Jacobian to the reference (cond {cond:e})"
                );
            }
            return got;
        };
        assert_eq!(got, Some(fast));
        let (k, cond) = svd.expect("the SVD sees a regular Jacobian too");
        let err_svd = (fast.into_inner() - k).norm();
        let tol = 1e-9f64.max(1e3 * f64::EPSILON * cond);
        assert!(
            err_svd < tol,
            "κ {fast:?} vs SVD {k:?} ({err_svd:e}; cond {cond:e})"
        );
        let b = reference.expect("the reference defines κ where the minors do");
        let err = (fast.into_inner() - b.into_inner()).norm();
        if cond < 1e3 {
            assert!(err < 1e-9, "κ {fast:?} vs {b:?} ({err:e}; cond {cond:e})");
        }
        got
    }

    // --- generated chains: general and axis-aligned axes, prismatic joints, fixed rotations ---

    fn iso(xyz: [f64; 3], rpy: Option<[f64; 3]>) -> Isometry3<f64> {
        let r = rpy.map_or(UnitQuaternion::identity(), |r| {
            UnitQuaternion::from_euler_angles(r[0], r[1], r[2])
        });
        Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), r)
    }

    fn arb_xyz() -> impl Strategy<Value = [f64; 3]> {
        [-0.3..0.3f64, -0.3..0.3f64, -0.3..0.3f64]
    }

    fn arb_rpy() -> impl Strategy<Value = Option<[f64; 3]>> {
        prop_oneof![Just(None), [-PI..PI, -PI..PI, -PI..PI].prop_map(Some)]
    }

    fn arb_axis() -> impl Strategy<Value = Vector3<f64>> {
        prop_oneof![
            (0..3usize, prop::bool::ANY).prop_map(|(i, neg)| {
                let mut a = Vector3::zeros();
                a[i] = if neg { -1.0 } else { 1.0 };
                a
            }),
            [-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64]
                .prop_filter("a direction", |a| Vector3::from(*a).norm() > 0.1)
                .prop_map(|a| Vector3::from(a).normalize()),
        ]
    }

    fn arb_joint(i: usize) -> impl Strategy<Value = ChainJoint> {
        let kind = prop_oneof![
            4 => Just(JointKind::Revolute),
            1 => Just(JointKind::Continuous),
            1 => Just(JointKind::Prismatic),
        ];
        (kind, arb_xyz(), arb_rpy(), arb_axis()).prop_map(move |(kind, xyz, rpy, axis)| {
            ChainJoint {
                name: format!("j{i}"),
                kind,
                parent_from_joint: iso(xyz, rpy),
                axis,
                limits: (-PI, PI),
                velocity_limit: None,
            }
        })
    }

    fn arb_chain() -> impl Strategy<Value = SerialChain> {
        (
            [
                arb_joint(0),
                arb_joint(1),
                arb_joint(2),
                arb_joint(3),
                arb_joint(4),
            ],
            prop_oneof![Just(None), (arb_xyz(), arb_rpy()).prop_map(Some)],
        )
            .prop_map(|(joints, tip)| {
                let tip = tip.map_or(Isometry3::identity(), |(xyz, rpy)| iso(xyz, rpy));
                SerialChain::new("generated", "base", "tip", joints, tip)
            })
    }

    fn arb_q() -> impl Strategy<Value = Joints> {
        [-PI..PI, -PI..PI, -PI..PI, -PI..PI, -PI..PI].prop_map(Joints::from)
    }

    proptest! {
        #[test]
        fn generated_chains_match_the_isometry_product(c in arb_chain(), q in arb_q()) {
            let k = check_kinematics(&c, &q);
            let kappa = check_kappa(&k.jacobian, &k.pose.r);
            prop_assert_eq!(c.kappa(&q).ok(), kappa);
        }

        #[test]
        fn so100_matches_the_isometry_product(u in [0.0..1.0f64, 0.0..1.0, 0.0..1.0, 0.0..1.0, 0.0..1.0]) {
            let c = so100();
            let q = Joints::from_fn(|i, _| {
                let (lo, hi) = c.joints[i].limits;
                lo + u[i] * (hi - lo)
            });
            let k = check_kinematics(&c, &q);
            check_kappa(&k.jacobian, &k.pose.r);
        }

        /// Jacobians built with chosen regularity: J_p = U diag(1, s₂, ε) Vᵀ and J_ω whose
        /// image of J_p's null space has singular values (1, μ), ε and μ down to 10⁻¹⁰
        /// and exactly 0, across both tests' thresholds.
        #[test]
        fn near_singular_jacobians_agree_with_the_reference(
            basis in prop::array::uniform25(-1.0..1.0f64),
            u in prop::array::uniform9(-1.0..1.0f64),
            w in prop::array::uniform9(-1.0..1.0f64),
            s2 in 0.05..1.0f64,
            eps_exp in 0.0..10.5f64,
            mu_exp in 0.0..10.5f64,
            scale in -3.0..3.0f64,
            rpy in [-PI..PI, -PI..PI, -PI..PI],
        ) {
            let v = SMatrix::<f64, 5, 5>::from_row_slice(&basis).qr().q();
            let u = SMatrix::<f64, 3, 3>::from_row_slice(&u).qr().q();
            let zero = |e: f64| if e > 10.0 { 0.0 } else { 10f64.powf(-e) };
            let (eps, mu) = (zero(eps_exp), zero(mu_exp));
            let jp = u * Matrix3::from_diagonal(&Vector3::new(1.0, s2, eps))
                * v.fixed_columns::<3>(0).transpose();
            let image = SMatrix::<f64, 3, 2>::from_columns(&[
                Vector3::new(w[0], w[1], w[2]).normalize(),
                Vector3::new(w[3], w[4], w[5]).normalize() * mu,
            ]);
            let w_row = Matrix3::from_row_slice(&w);
            let jw = w_row * v.fixed_columns::<3>(0).transpose()
                + image * v.fixed_columns::<2>(3).transpose();
            let mut j = Jacobian::zeros();
            j.fixed_rows_mut::<3>(0).copy_from(&(jp * 10f64.powf(scale)));
            j.fixed_rows_mut::<3>(3).copy_from(&jw);
            let r = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
            check_kappa(&j, &r);
        }
    }

    /// The SO-100 near its singular set: for a random arm, the elbow angle where J_p comes
    /// closest to losing rank (golden-section search on det J_pJ_pᵀ), then steps away
    /// from it of 10⁻¹⁰ … 10⁻¹ rad.
    #[test]
    fn so100_near_its_singularities() {
        let c = so100();
        let det = |q: &Joints| {
            let k = c.kinematics(q).unwrap();
            let jp: SMatrix<f64, 3, N_JOINTS> = k.jacobian.fixed_rows::<3>(0).into_owned();
            (jp * jp.transpose()).determinant()
        };
        let mut s: u64 = 0x5EED;
        let mut unit = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut defined, mut singular) = (0, 0);
        for _ in 0..40 {
            let mut q = Joints::from_fn(|i, _| {
                let (lo, hi) = c.joints[i].limits;
                lo + unit() * (hi - lo)
            });
            let (mut a, mut b) = (-PI, PI);
            let g = 0.5 * (5f64.sqrt() - 1.0);
            for _ in 0..200 {
                let (x1, x2) = (b - g * (b - a), a + g * (b - a));
                let (mut q1, mut q2) = (q, q);
                q1[2] = x1;
                q2[2] = x2;
                if det(&q1) < det(&q2) {
                    b = x2;
                } else {
                    a = x1;
                }
            }
            let q3 = 0.5 * (a + b);
            for e in 1..=10 {
                for sign in [-1.0, 1.0] {
                    q[2] = q3 + sign * 10f64.powi(-e);
                    let k = check_kinematics(&c, &q);
                    match check_kappa(&k.jacobian, &k.pose.r) {
                        Some(_) => defined += 1,
                        None => {
                            singular += 1;
                            assert!(matches!(c.kappa(&q), Err(KinematicsError::Singular(_))));
                        }
                    }
                }
            }
        }
        // Both sides of the threshold were reached.
        assert!(
            defined > 100 && singular > 100,
            "{defined} defined, {singular} singular"
        );
    }

    #[test]
    fn so100_axes_are_specialised() {
        for j in &so100().compiled.joints {
            assert!(matches!(j.motion, Motion::AlignedRevolute { .. }), "{j:?}");
        }
        let mut j = so100().joints[0].clone();
        j.axis = -Vector3::z();
        assert_eq!(
            Motion::new(&j),
            Motion::AlignedRevolute {
                axis: 2,
                sign: -1.0
            }
        );
        j.axis = Vector3::new(0.6, 0.0, 0.8);
        assert!(matches!(Motion::new(&j), Motion::Revolute { .. }));
    }

    /// A fixed Jacobian, regular in both parts.
    fn scrambled() -> Jacobian {
        Jacobian::from_row_slice(&[
            0.3, -0.7, 0.2, 0.9, -0.1, //
            -0.5, 0.4, 0.8, -0.2, 0.6, //
            0.7, 0.1, -0.6, 0.3, 0.5, //
            0.2, 0.9, -0.4, -0.8, 0.1, //
            -0.6, 0.3, 0.5, 0.2, -0.9, //
            0.4, -0.2, 0.7, 0.6, 0.3,
        ])
    }

    #[test]
    fn singular_jacobians_are_refused() {
        let r = Rot::identity();
        // J_p of rank 2: every column in the xy plane.
        let mut j = scrambled();
        j.row_mut(2).fill(0.0);
        assert_eq!(kappa_by_minors(&j, &r), None);
        // J_ω N of rank 1: J_ω's rows all multiples of one row.
        let mut j = scrambled();
        for k in 4..6 {
            let row = j.row(3) * (k as f64);
            j.row_mut(k).copy_from(&row);
        }
        assert_eq!(kappa_by_minors(&j, &r), None);
        assert_eq!(kappa_from_jacobian(&j, &r), None);
        // Zero, NaN and infinite Jacobians.
        assert_eq!(kappa_by_minors(&Jacobian::zeros(), &r), None);
        for bad in [f64::NAN, f64::INFINITY] {
            let mut j = scrambled();
            j[(1, 3)] = bad;
            assert_eq!(kappa_by_minors(&j, &r), None, "{bad}");
        }
        // A regular one is defined, and κ ⊥ the rotations reachable with the tip held.
        let j = scrambled();
        let k = kappa_by_minors(&j, &r).expect("regular");
        let (want, _) = svd_kappa(&j, &r).unwrap();
        assert!((k.into_inner() - want).norm() < 1e-12, "{k:?} vs {want:?}");
    }
}
