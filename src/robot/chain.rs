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
//! ([`crate::robot::kappa_from_jacobian`]); where it is not defined (J_p rank-deficient,
//! or the wrist's two rotations degenerate) the chain says so with
//! [`KinematicsError::Singular`], never a NaN.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use super::{Jacobian, JointFrame, Joints, Kinematics, N_JOINTS, Pose, kappa_from_jacobian};
use crate::geometry::Axis;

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

impl ChainJoint {
    /// The joint's own motion at `q`.
    fn motion(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Revolute | JointKind::Continuous => {
                // The axis is unit: the quaternion straight from the half angle.
                let (s, c) = (0.5 * q).sin_cos();
                let a = self.axis * s;
                Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::new_unchecked(Quaternion::new(c, a.x, a.y, a.z)),
                )
            }
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis * q),
                UnitQuaternion::identity(),
            ),
        }
    }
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
}

impl SerialChain {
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

    /// Every joint's frame (after its own motion) in the base frame, and the tip's.
    fn frames(&self, q: &Joints) -> ([Isometry3<f64>; N_JOINTS], Isometry3<f64>) {
        let mut t = Isometry3::identity();
        let mut frames = [Isometry3::identity(); N_JOINTS];
        for (i, j) in self.joints.iter().enumerate() {
            t = t * j.parent_from_joint * j.motion(q[i]);
            frames[i] = t;
        }
        (frames, t * self.joint5_from_tip)
    }

    /// The tip pose in the base frame (non-finite joint values are refused).
    pub fn fk(&self, q: &Joints) -> Result<Pose, KinematicsError> {
        self.check(q)?;
        let (_, tip) = self.frames(q);
        finite(pose_of(&tip))
    }

    /// The tip pose and the geometric Jacobian (base frame), in one pass.
    pub fn kinematics(&self, q: &Joints) -> Result<Kinematics, KinematicsError> {
        self.check(q)?;
        let (frames, tip) = self.frames(q);
        let p = tip.translation.vector;
        let mut jacobian = Jacobian::zeros();
        for (i, (j, f)) in self.joints.iter().zip(&frames).enumerate() {
            // The motion turns about / slides along the axis, which it leaves fixed, so the
            // frame after the motion carries the same world axis as before it.
            let a = f.rotation * j.axis;
            let (v, w) = match j.kind {
                JointKind::Revolute | JointKind::Continuous => {
                    (a.cross(&(p - f.translation.vector)), a)
                }
                JointKind::Prismatic => (a, Vector3::zeros()),
            };
            jacobian.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            jacobian.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        if !jacobian.iter().all(|x| x.is_finite()) {
            return Err(KinematicsError::Overflow);
        }
        Ok(Kinematics {
            pose: finite(pose_of(&tip))?,
            jacobian,
        })
    }

    /// κ at `q`, in the tip frame (the missing DoF of eq 27 for this chain).
    pub fn kappa(&self, q: &Joints) -> Result<Axis, KinematicsError> {
        let k = self.kinematics(q)?;
        kappa_from_jacobian(&k.jacobian, &k.pose.r).ok_or(KinematicsError::Singular(
            "the tip cannot move in every direction, or its remaining rotations are not \
             independent",
        ))
    }

    /// Every joint's frame and world axis (for drawing the arm).
    pub fn joint_frames(&self, q: &Joints) -> Result<[JointFrame; N_JOINTS], KinematicsError> {
        self.check(q)?;
        let (frames, tip) = self.frames(q);
        finite(pose_of(&tip))?;
        Ok(std::array::from_fn(|i| JointFrame {
            world_from_joint: pose_of(&frames[i]),
            axis_world: frames[i].rotation * self.joints[i].axis,
        }))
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

/// A pose whose every number is finite, or [`KinematicsError::Overflow`].
fn finite(p: Pose) -> Result<Pose, KinematicsError> {
    if p.p.iter().chain(p.r.coords.iter()).all(|x| x.is_finite()) {
        Ok(p)
    } else {
        Err(KinematicsError::Overflow)
    }
}

fn pose_of(t: &Isometry3<f64>) -> Pose {
    Pose {
        p: t.translation.vector,
        r: t.rotation,
    }
}
