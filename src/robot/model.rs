//! The slave as the session, the controller and the node see it: either the built-in
//! Teleop-Man (closed-form kinematics, eq 27 for κ) or any five-joint chain loaded from a
//! URDF ([`SerialChain`], κ from its Jacobian).
//!
//! One enum rather than a trait object: the session is `Clone` and compared in tests, the
//! Teleop-Man keeps its closed form on the hot path (no dynamic dispatch, no `Result` it
//! cannot produce), and a URDF arm is shared behind an [`Arc`] so that cloning a session
//! configuration never copies a chain.

use std::sync::Arc;

use super::chain::{JointKind, KinematicsError, SerialChain};
use super::{JointFrame, Joints, Kinematics, N_JOINTS, Pose, TeleopMan};
use crate::geometry::Axis;

/// Speed limit (rad/s or m/s) of a URDF joint that declares none: the Teleop-Man's wrist
/// speed, so that an arm without limits is driven at a pace a real servo reaches.
pub const DEFAULT_URDF_SPEED: f64 = 3.0;

/// The reach the controller's length defaults (manipulability threshold 0.01 m³, damping
/// up to 0.05 m) were chosen for, m: an elbow arm with two 0.35 m links.
pub const REFERENCE_REACH: f64 = 0.7;

/// A five-joint arm loaded from a URDF, with the limits the controller uses.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfArm {
    /// The chain base → tip.
    pub chain: SerialChain,
    /// Joint speed limits (symmetric), rad/s or m/s: the URDF's `velocity`, else
    /// [`DEFAULT_URDF_SPEED`].
    pub qd_max: Joints,
    /// Where a session starts: the middle of each joint's range (0 for a continuous
    /// joint), or q = 0 clamped into the limits where κ is not defined at the middle.
    pub home: Joints,
    /// Where the URDF came from (a path or a URL), for messages and recordings.
    pub source: String,
}

impl UrdfArm {
    /// The arm of `chain`, its speed limits and home from the chain (see the fields).
    pub fn new(chain: SerialChain, source: impl Into<String>) -> Self {
        let qd_max =
            Joints::from_fn(|i, _| chain.joints[i].velocity_limit.unwrap_or(DEFAULT_URDF_SPEED));
        let middle = Joints::from_fn(|i, _| {
            let (lo, hi) = chain.joints[i].limits;
            if lo.is_finite() && hi.is_finite() {
                0.5 * (lo + hi)
            } else {
                0.0f64.clamp(lo, hi)
            }
        });
        let home = if chain.kappa(&middle).is_ok() {
            middle
        } else {
            chain.clamp(&Joints::zeros())
        };
        Self {
            chain,
            qd_max,
            home,
            source: source.into(),
        }
    }
}

/// The slave model: the built-in Teleop-Man or a URDF arm.
#[derive(Debug, Clone, PartialEq)]
pub enum RobotModel {
    /// The built-in arm of the paper's experiments (closed form).
    TeleopMan(TeleopMan),
    /// A URDF arm.
    Urdf(Arc<UrdfArm>),
}

impl Default for RobotModel {
    fn default() -> Self {
        RobotModel::TeleopMan(TeleopMan::default())
    }
}

impl From<TeleopMan> for RobotModel {
    fn from(m: TeleopMan) -> Self {
        RobotModel::TeleopMan(m)
    }
}

impl From<UrdfArm> for RobotModel {
    fn from(a: UrdfArm) -> Self {
        RobotModel::Urdf(Arc::new(a))
    }
}

impl RobotModel {
    /// The model's name: "Teleop-Man", or the URDF's `<robot name>`.
    pub fn name(&self) -> &str {
        match self {
            RobotModel::TeleopMan(_) => "Teleop-Man",
            RobotModel::Urdf(a) => &a.chain.name,
        }
    }

    /// The URDF arm, if this is one.
    pub fn urdf(&self) -> Option<&UrdfArm> {
        match self {
            RobotModel::TeleopMan(_) => None,
            RobotModel::Urdf(a) => Some(a),
        }
    }

    /// The built-in Teleop-Man, if this is it.
    pub fn teleop_man(&self) -> Option<&TeleopMan> {
        match self {
            RobotModel::TeleopMan(m) => Some(m),
            RobotModel::Urdf(_) => None,
        }
    }

    /// Where a session starts ([`TeleopMan::HOME`], [`UrdfArm::home`]).
    pub fn home(&self) -> Joints {
        match self {
            RobotModel::TeleopMan(_) => TeleopMan::HOME,
            RobotModel::Urdf(a) => a.home,
        }
    }

    /// Names of the joints, base to tip.
    pub fn joint_names(&self) -> [String; N_JOINTS] {
        match self {
            RobotModel::TeleopMan(_) => std::array::from_fn(|i| format!("q{}", i + 1)),
            RobotModel::Urdf(a) => std::array::from_fn(|i| a.chain.joints[i].name.clone()),
        }
    }

    /// How each joint moves, base to tip (a prismatic joint's q is in metres).
    pub fn joint_kinds(&self) -> [JointKind; N_JOINTS] {
        match self {
            RobotModel::TeleopMan(_) => TeleopMan::JOINT_KINDS,
            RobotModel::Urdf(a) => std::array::from_fn(|i| a.chain.joints[i].kind),
        }
    }

    /// Lower position limits (−∞ for a continuous joint).
    pub fn q_min(&self) -> Joints {
        match self {
            RobotModel::TeleopMan(m) => m.q_min,
            RobotModel::Urdf(a) => a.chain.q_min(),
        }
    }

    /// Upper position limits (+∞ for a continuous joint).
    pub fn q_max(&self) -> Joints {
        match self {
            RobotModel::TeleopMan(m) => m.q_max,
            RobotModel::Urdf(a) => a.chain.q_max(),
        }
    }

    /// Joint speed limits (symmetric).
    pub fn qd_max(&self) -> Joints {
        match self {
            RobotModel::TeleopMan(m) => m.qd_max,
            RobotModel::Urdf(a) => a.qd_max,
        }
    }

    /// The same model with other speed limits (a tuning's).
    pub fn with_qd_max(&self, qd_max: Joints) -> Self {
        match self {
            RobotModel::TeleopMan(m) => RobotModel::TeleopMan(TeleopMan { qd_max, ..*m }),
            RobotModel::Urdf(a) => {
                let mut a = a.clone();
                Arc::make_mut(&mut a).qd_max = qd_max;
                RobotModel::Urdf(a)
            }
        }
    }

    /// Whether `other` is the same arm (the same kinematics and position limits; speed
    /// limits may differ), so that joint vectors of one mean the same on the other.
    pub fn same_arm(&self, other: &RobotModel) -> bool {
        match (self, other) {
            (RobotModel::TeleopMan(a), RobotModel::TeleopMan(b)) => {
                TeleopMan {
                    qd_max: b.qd_max,
                    ..*a
                } == *b
            }
            (RobotModel::Urdf(a), RobotModel::Urdf(b)) => Arc::ptr_eq(a, b) || a.chain == b.chain,
            _ => false,
        }
    }

    /// A length that sizes the arm, m: for a chain, the sum of the distances from each
    /// joint to the next after the first (and from the fifth to the tip), the reach of the
    /// links that move the tip; for the Teleop-Man, [`REFERENCE_REACH`] (its slides are
    /// never singular, so the controller's length defaults stay as they are for it).
    pub fn reach(&self) -> f64 {
        match self {
            RobotModel::TeleopMan(_) => REFERENCE_REACH,
            RobotModel::Urdf(a) => {
                let c = &a.chain;
                c.joints[1..]
                    .iter()
                    .map(|j| j.parent_from_joint.translation.vector.norm())
                    .sum::<f64>()
                    + c.joint5_from_tip.translation.vector.norm()
            }
        }
    }

    /// Clamp a joint vector into the position limits.
    pub fn clamp(&self, q: &Joints) -> Joints {
        match self {
            RobotModel::TeleopMan(m) => m.clamp(q),
            RobotModel::Urdf(a) => a.chain.clamp(q),
        }
    }

    /// The controlled frame's pose and the geometric Jacobian, base frame. The
    /// Teleop-Man's never fails; a chain's fails only for non-finite joints or a pose
    /// that overflows.
    pub fn kinematics(&self, q: &Joints) -> Result<Kinematics, KinematicsError> {
        match self {
            RobotModel::TeleopMan(m) => Ok(m.kinematics(q)),
            RobotModel::Urdf(a) => a.chain.kinematics(q),
        }
    }

    /// The controlled frame's pose, base frame.
    pub fn fk(&self, q: &Joints) -> Result<Pose, KinematicsError> {
        match self {
            RobotModel::TeleopMan(m) => Ok(m.fk(q)),
            RobotModel::Urdf(a) => a.chain.fk(q),
        }
    }

    /// κ in the controlled (tip) frame: eq 27 for the Teleop-Man, the Jacobian's
    /// missing direction for a chain ([`super::chain::kappa_by_minors`]), which is
    /// [`KinematicsError::Singular`] where it is not defined.
    pub fn kappa(&self, q: &Joints) -> Result<Axis, KinematicsError> {
        match self {
            RobotModel::TeleopMan(m) => Ok(m.kappa(q)),
            RobotModel::Urdf(a) => a.chain.kappa(q),
        }
    }

    /// κ from kinematics already computed at the same joints (saves a second pass on
    /// the session's hot path).
    pub fn kappa_at(&self, q: &Joints, kin: &Kinematics) -> Result<Axis, KinematicsError> {
        match self {
            RobotModel::TeleopMan(m) => Ok(m.kappa(q)),
            RobotModel::Urdf(_) => super::chain::kappa_at(kin),
        }
    }

    /// Every joint's frame and world axis, base frame (for drawing the arm).
    pub fn joint_frames(&self, q: &Joints) -> Result<[JointFrame; N_JOINTS], KinematicsError> {
        match self {
            RobotModel::TeleopMan(m) => Ok(m.joint_frames(q)),
            RobotModel::Urdf(a) => a.chain.joint_frames(q),
        }
    }

    /// Distance of each joint to its nearer position limit (∞ for a continuous joint).
    pub fn limit_margin(&self, q: &Joints) -> Joints {
        q.zip_zip_map(&self.q_min(), &self.q_max(), |x, lo, hi| {
            (x - lo).min(hi - x)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::urdf::{ChainSpec, chain_from_urdf};

    const SO100: &str = include_str!("../../assets/robots/so100/so100.urdf");

    fn so100() -> RobotModel {
        let chain = chain_from_urdf(SO100, &ChainSpec::default()).unwrap();
        UrdfArm::new(chain, "so100.urdf").into()
    }

    #[test]
    fn teleop_man_is_its_closed_form() {
        let m = TeleopMan::default();
        let r = RobotModel::from(m);
        let q = TeleopMan::HOME + Joints::from([0.1, -0.2, 0.3, 0.4, -0.5]);
        assert_eq!(r.kinematics(&q).unwrap(), m.kinematics(&q));
        assert_eq!(r.kappa(&q).unwrap(), m.kappa(&q));
        assert_eq!(r.home(), TeleopMan::HOME);
        assert_eq!(r.q_min(), m.q_min);
        let faster = r.with_qd_max(Joints::repeat(9.0));
        assert_eq!(faster.qd_max(), Joints::repeat(9.0));
        assert_eq!(faster.q_max(), m.q_max);
    }

    #[test]
    fn urdf_arm_limits_home_and_kappa() {
        let r = so100();
        let a = r.urdf().unwrap();
        // The SO-100 declares velocity 1 for every joint.
        assert_eq!(r.qd_max(), Joints::repeat(1.0));
        for i in 0..N_JOINTS {
            let (lo, hi) = a.chain.joints[i].limits;
            assert!((r.home()[i] - 0.5 * (lo + hi)).abs() < 1e-15);
        }
        let k = r.kinematics(&r.home()).unwrap();
        assert_eq!(
            r.kappa_at(&r.home(), &k).unwrap(),
            r.kappa(&r.home()).unwrap()
        );
        // Speed limits are per model; the chain is shared, not copied.
        let other = r.with_qd_max(Joints::repeat(2.0));
        assert_eq!(other.qd_max(), Joints::repeat(2.0));
        assert_eq!(r.qd_max(), Joints::repeat(1.0));
        assert_eq!(other.name(), "so_arm100");
        let m = r.limit_margin(&r.home());
        assert!(m.iter().all(|x| *x > 0.0));
    }
}
