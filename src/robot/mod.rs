//! The simulated 5-DoF slave, "Teleop-Man" (paper Section V, Fig. 3), and its
//! controller (Section VI-A).
//!
//! # What the paper fixes
//! Fig. 3's caption: "the position is only determined by the first three joints and the
//! orientation is only determined by the last two joints"; Section V: the missing
//! direction κ is "perpendicular to the axes of the 4-th and 5-th joints" and, in the
//! wrist frame, κ = [cos q5, 0, −sin q5] (eq 27). The controlled frame is the wrist.
//!
//! # Kinematic structure (our mechanism for it: a gantry)
//! In a serial chain every revolute joint turns everything after it, so the wrist
//! orientation is the product of the rotations of all the revolute joints: it can be
//! independent of q1..q3 at every configuration only if joints 1–3 are prismatic. (A
//! parallelogram keeps a palletiser's wrist level, but it is a closed loop, which a URDF
//! chain cannot express, and it still lets the base yaw turn the wrist.) So the
//! Teleop-Man here is a Cartesian gantry with a two-axis wrist, lengths in metres, angles
//! in radians, base frame z up:
//!
//! | joint | type | axis | what it does |
//! |---|---|---|---|
//! | q1 | prismatic | base x | the portal along its floor rails |
//! | q2 | prismatic | base y | the carriage along the portal's beam |
//! | q3 | prismatic | base z | the vertical ram; its lower end is the wrist centre |
//! | q4 | revolute | base z | wrist yaw |
//! | q5 | revolute | wrist **−y** (after q4) | wrist pitch |
//!
//! The three slides are orthogonal and along the base axes, so q1..q3 are the wrist
//! centre's coordinates, and
//!
//! ```text
//! p(q) = (q1, q2, q3)
//! R(q) = Rz(q4) · Ry(−q5)
//! ```
//!
//! exactly Fig. 3's decoupling: ∂p/∂q4 = ∂p/∂q5 = 0 and ∂R/∂q1..3 = 0. The same chain is
//! shipped as a URDF, `assets/robots/teleop_man.urdf`, and the tests check this closed
//! form against what [`chain::SerialChain`] makes of that file (pose, Jacobian, joint
//! frames and κ, to 1e-12, over random configurations within the limits).
//!
//! The wrist's body angular velocity is ω_b = (sin q5, 0, cos q5) q̇4 + (0, −1, 0) q̇5, so
//! with the position held (q̇1 = q̇2 = q̇3 = 0) the wrist can turn about
//! span{(sin q5, 0, cos q5), y} and the one direction it cannot turn about is their
//! normal, κ = [cos q5, 0, −sin q5] — eq 27, which the tests check against
//! [`kappa_from_jacobian`]. Joint 5 turns about −y (rather than +y) precisely to get
//! eq 27's sign of the z component. At q4 = q5 = 0 the wrist frame is the base frame.
//!
//! Like eq 27, κ is a wrist-frame (body-frame) axis: the curve of the missing DoF is
//! γ(θ) = R_m exp(θκ), κ right-multiplied.
//!
//! # Fig. 8's configurations, from eq 27
//! Fig. 8 varies "the missing DoF direction κ expressed in the wrist frame", and by eq 27
//! that κ depends on q5 alone: κ = x at q5 = 0 (configuration 1, "coincidentally aligned"
//! with EPDM's predefined x), (1, 0, −1)/√2 at q5 = π/4 (configuration 2) and −z at
//! q5 = π/2 (configuration 3, "perpendicular to the predefined DoF"). The paper names no
//! other joint, so [`Configuration::joints`] is the home position with q4 = 0 and
//! q5 = 0, π/4, π/2.
//!
//! The base-frame missing direction is R κ = Rz(q4) x: it depends on q4 alone and stays
//! x in all three. EPDM (eq 32) holds the x component of the slave's rotation vector and
//! takes the others from the master; with κ's base direction x it keeps working at
//! configuration 3 (measured: `tests/paper_findings.rs`), so the paper's EPDM failure
//! there does not follow from eq 27 alone. It does with the wrist yaw turned too,
//! [`Configuration::joints_with_wrist_yaw`]: (q4, q5) = (0, 0), (π/4, π/4), (π/2, π/2),
//! where κ is also ⊥ x in the base frame (base κ = y at configuration 3) and EPDM-x
//! fails. The paper's text supports the first set (it defines the configurations by the
//! wrist-frame κ and says nothing of q4); only the second reproduces its Fig. 9(f).
//!
//! # The coupled arm
//! `assets/robots/teleop_man_coupled.urdf` is a palletiser-style arm with revolute q1..q3
//! as a plain serial chain (base yaw, shoulder, elbow; a wrist mounted on the forearm):
//! eq 27 still holds in its wrist frame, but all five joints turn the wrist. Its header
//! gives its closed form, which the tests check against the file.

pub mod chain;
pub mod controller;
pub mod model;
pub mod qp;
pub mod urdf;
pub mod visual;

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::geometry::mapping::kappa_from_q5;
use crate::geometry::{Axis, Rot};

pub use chain::JointKind;
pub use controller::{Controller, ControllerConfig, ControllerKind, ControllerStatus, Feedforward};
pub use model::{RobotModel, UrdfArm};

/// Number of joints.
pub const N_JOINTS: usize = 5;

/// A joint vector q = (q1, ..., q5): radians for a revolute joint, metres for a
/// prismatic one.
pub type Joints = SVector<f64, N_JOINTS>;

/// The geometric Jacobian, 6×5: rows 0..3 the wrist's linear velocity, rows 3..6 its
/// angular velocity, both in the base frame.
pub type Jacobian = SMatrix<f64, 6, N_JOINTS>;

/// A pose in the base frame: the wrist's ([`TeleopMan::fk`]) unless said otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position, metres.
    pub p: Vector3<f64>,
    /// Orientation (the posed frame relative to the base frame).
    pub r: Rot,
}

/// One joint of the chain at a joint vector ([`TeleopMan::joint_frames`]), in the base
/// frame (the world of the robot view).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointFrame {
    /// The frame of the link the joint moves, after its motion, as a URDF chain places
    /// it. For the Teleop-Man: the portal's frame at the middle of its beam, the
    /// carriage's at the same point moved along the beam, the ram's at its lower end (the
    /// wrist centre), and the wrist yaw and pitch frames at the wrist centre; joint 5's
    /// frame is the wrist frame.
    pub world_from_joint: Pose,
    /// The joint's axis, base frame, unit: a positive q turns about it by the right-hand
    /// rule (a revolute joint) or slides along it (a prismatic one). For the Teleop-Man
    /// x, y, z, z and the yawed −y.
    pub axis_world: Vector3<f64>,
}

/// The pose and the Jacobian at one joint vector, computed together
/// ([`TeleopMan::kinematics`]) so that they share their trigonometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Wrist pose.
    pub pose: Pose,
    /// Geometric Jacobian.
    pub jacobian: Jacobian,
}

/// The Teleop-Man model: the gantry's size and the joint limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopMan {
    /// Height of the portal's beam above the floor, m (where the carriage runs; the
    /// kinematics do not depend on it).
    pub beam_height: f64,
    /// Half the distance between the portal's legs (and its floor rails), m.
    pub half_span: f64,
    /// Lower joint position limits, m for q1..q3, rad for q4, q5.
    pub q_min: Joints,
    /// Upper joint position limits, m for q1..q3, rad for q4, q5.
    pub q_max: Joints,
    /// Joint speed limits (symmetric), m/s for q1..q3, rad/s for q4, q5.
    pub qd_max: Joints,
}

impl Default for TeleopMan {
    /// Beam 0.85 m high, legs 1.1 m apart (as `assets/robots/teleop_man.urdf`); limits
    /// q1 ∈ [0.15, 0.95] m, q2 ∈ [−0.4, 0.4] m, q3 ∈ [0.05, 0.55] m, q4 ∈ [−2.9, 2.9],
    /// q5 ∈ [−2.0, 2.0] (room for ±0.4 rad of pitch around configuration 3, q5 = π/2);
    /// speeds 0.5 m/s for the slides and 3 rad/s for the wrist.
    fn default() -> Self {
        Self {
            beam_height: 0.85,
            half_span: 0.55,
            q_min: Joints::from([0.15, -0.4, 0.05, -2.9, -2.0]),
            q_max: Joints::from([0.95, 0.4, 0.55, 2.9, 2.0]),
            qd_max: Joints::from([0.5, 0.5, 0.5, 3.0, 3.0]),
        }
    }
}

/// Fig. 8's three test configurations: the home position with q4 = 0 and q5 = 0, π/4,
/// π/2 (from eq 27; see the module docs, also for the variant with the wrist yaw).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Configuration {
    /// Wrist κ = x (the wrist frame is the base frame).
    One,
    /// Wrist κ = (1, 0, −1)/√2.
    Two,
    /// Wrist κ = −z: ⊥ x.
    Three,
}

impl Configuration {
    /// All three, in order.
    pub const ALL: [Configuration; 3] =
        [Configuration::One, Configuration::Two, Configuration::Three];

    /// 1, 2 or 3.
    pub fn number(self) -> u8 {
        match self {
            Configuration::One => 1,
            Configuration::Two => 2,
            Configuration::Three => 3,
        }
    }

    /// The wrist pitch q5 that gives this configuration's κ by eq 27: 0, π/4 or π/2.
    fn pitch(self) -> f64 {
        match self {
            Configuration::One => 0.0,
            Configuration::Two => std::f64::consts::FRAC_PI_4,
            Configuration::Three => std::f64::consts::FRAC_PI_2,
        }
    }

    /// The joint vector: [`TeleopMan::HOME`] with q5 = 0, π/4 or π/2 (q4 = 0). The
    /// base-frame κ is x in all three.
    pub fn joints(self) -> Joints {
        let mut q = TeleopMan::HOME;
        q[4] = self.pitch();
        q
    }

    /// The same configuration with the wrist yaw turned as far as the pitch,
    /// (q4, q5) = (0, 0), (π/4, π/4), (π/2, π/2): the wrist-frame κ is the same, the
    /// base-frame κ = Rz(q4) x turns from x to (1, 1, 0)/√2 and y (⊥ x at 3).
    pub fn joints_with_wrist_yaw(self) -> Joints {
        let mut q = self.joints();
        q[3] = self.pitch();
        q
    }
}

impl TeleopMan {
    /// Home configuration (Fig. 8 configuration 1): the wrist centre at (0.55, 0, 0.30) m,
    /// the middle of every joint's range, wrist frame = base frame.
    pub const HOME: Joints = Joints::new(0.55, 0.0, 0.30, 0.0, 0.0);

    /// How each joint moves: three slides, then the two wrist joints.
    pub const JOINT_KINDS: [JointKind; N_JOINTS] = [
        JointKind::Prismatic,
        JointKind::Prismatic,
        JointKind::Prismatic,
        JointKind::Revolute,
        JointKind::Revolute,
    ];

    /// Forward kinematics: the wrist pose.
    pub fn fk(&self, q: &Joints) -> Pose {
        Pose {
            p: Vector3::new(q[0], q[1], q[2]),
            r: wrist_rotation(q),
        }
    }

    /// Every joint's frame at `q`, joint 1 first (see [`JointFrame`]): the chain of the
    /// module docs link by link, as `assets/robots/teleop_man.urdf` places it. The last
    /// frame is the wrist, [`TeleopMan::fk`]; the axes and origins give the Jacobian's
    /// columns (the tests check both, and the frames against the URDF's).
    pub fn joint_frames(&self, q: &Joints) -> [JointFrame; N_JOINTS] {
        let beam = Vector3::new(q[0], 0.0, self.beam_height);
        let carriage = Vector3::new(q[0], q[1], self.beam_height);
        let wrist = Vector3::new(q[0], q[1], q[2]);
        let yaw = Rot::from_axis_angle(&Vector3::z_axis(), q[3]);
        let (s4, c4) = q[3].sin_cos();
        let frame = |p: Vector3<f64>, r: Rot, axis_world: Vector3<f64>| JointFrame {
            world_from_joint: Pose { p, r },
            axis_world,
        };
        [
            frame(beam, Rot::identity(), Vector3::x()),
            frame(carriage, Rot::identity(), Vector3::y()),
            frame(wrist, Rot::identity(), Vector3::z()),
            frame(wrist, yaw, Vector3::z()),
            // −y turned by the yaw.
            frame(wrist, wrist_rotation(q), Vector3::new(s4, -c4, 0.0)),
        ]
    }

    /// The geometric Jacobian (base frame): ṗ = J[0..3] q̇, ω = J[3..6] q̇.
    pub fn jacobian(&self, q: &Joints) -> Jacobian {
        // One formula for the Jacobian: the combined pass below (hot path) owns it.
        self.kinematics(q).jacobian
    }

    /// [`TeleopMan::fk`] and [`TeleopMan::jacobian`] in one pass (what the controller
    /// needs every step): 3 `sin_cos`, and the rotation built directly as the quaternion
    /// of Rz(q4)·Ry(−q5) = (c_z c_y, s_z s_y, −c_z s_y, s_z c_y) with c/s of half angles
    /// and y-angle −q5 folded into the signs.
    pub fn kinematics(&self, q: &Joints) -> Kinematics {
        let (s4, c4) = q[3].sin_cos();
        let (shz, chz) = (0.5 * q[3]).sin_cos();
        let (shy, chy) = (0.5 * q[4]).sin_cos();
        // Rz(q4)·Ry(−q5): qz = (c_z, 0, 0, s_z), qy = (c_y, 0, −s_y, 0).
        let r = Rot::new_unchecked(nalgebra::Quaternion::new(
            chz * chy,
            shz * shy,
            -chz * shy,
            shz * chy,
        ));
        let mut j = Jacobian::zeros();
        // Linear part: the slides move the wrist centre along x, y, z; the wrist joints'
        // axes pass through it.
        j[(0, 0)] = 1.0;
        j[(1, 1)] = 1.0;
        j[(2, 2)] = 1.0;
        // Angular part: only the wrist turns it, about z, then the yawed −y.
        j[(5, 3)] = 1.0;
        j[(3, 4)] = s4;
        j[(4, 4)] = -c4;
        Kinematics {
            pose: Pose {
                p: Vector3::new(q[0], q[1], q[2]),
                r,
            },
            jacobian: j,
        }
    }

    /// κ from eq 27 (the closed form for this chain; the tests check it against
    /// [`kappa_from_jacobian`]).
    pub fn kappa(&self, q: &Joints) -> Axis {
        kappa_from_q5(q[4])
    }

    /// Clamp a joint vector into the position limits.
    pub fn clamp(&self, q: &Joints) -> Joints {
        q.zip_zip_map(&self.q_min, &self.q_max, |x, lo, hi| x.clamp(lo, hi))
    }
}

/// R(q) = Rz(q4) · Ry(−q5).
fn wrist_rotation(q: &Joints) -> Rot {
    let z = Rot::from_axis_angle(&Vector3::z_axis(), q[3]);
    let y = Rot::from_axis_angle(&Vector3::y_axis(), -q[4]);
    z * y
}

/// The missing rotational DoF of a 5-DoF chain, in the wrist (body) frame, computed from
/// its geometric Jacobian alone — so that any 5-DoF chain gets its κ the same way.
///
/// The motions that keep the wrist position fixed are the null space of the linear rows
/// J_p, with projector N = I − J_p⁺J_p. The angular velocities they can produce are the
/// column space of J_ω N (rank 2 for a 5-DoF chain away from singularities); the
/// direction they cannot produce is the normal of that plane: the cross product of the two
/// columns of J_ω N that span it best. It is a base-frame direction, turned
/// into the wrist frame by R_sᵀ (κ is right-multiplied: γ(θ) = R_m exp(θκ)).
///
/// The sign of an axis is arbitrary; it is chosen so that the largest-magnitude component
/// is positive. Returns `None` if J_p has not full row rank (a position singularity: the
/// null space is not 2-D) or if the angular part loses rank too (no unique missing
/// direction).
pub fn kappa_from_jacobian(j: &Jacobian, r_s: &Rot) -> Option<Axis> {
    let jp: SMatrix<f64, 3, N_JOINTS> = j.fixed_rows::<3>(0).into_owned();
    let jw: SMatrix<f64, 3, N_JOINTS> = j.fixed_rows::<3>(3).into_owned();
    let jjt: Matrix3<f64> = jp * jp.transpose();
    let scale = jjt.norm();
    if scale == 0.0 || jjt.determinant().abs() < 1e-12 * scale * scale * scale {
        return None;
    }
    let inv = jjt.try_inverse()?;
    let n = SMatrix::<f64, N_JOINTS, N_JOINTS>::identity() - jp.transpose() * inv * jp;
    let a = jw * n;
    // The column space of A = J_ω N is a plane; its normal is the cross product of the two
    // columns that span it best (a rank-2 3×5 matrix has some pair of columns spanning its
    // column space well). Ten cross products instead of an eigendecomposition.
    let f = a.norm_squared();
    let mut best = Vector3::zeros();
    let mut best_sq = 0.0;
    for i in 0..N_JOINTS {
        for k in i + 1..N_JOINTS {
            let c = a.column(i).cross(&a.column(k));
            let c_sq = c.norm_squared();
            if c_sq > best_sq {
                best = c;
                best_sq = c_sq;
            }
        }
    }
    // A unique missing direction needs a plane (σ2 well away from 0: the best pair's
    // cross product is ~σ1σ2, against ‖A‖² ~ σ1²) and no third direction (every column
    // in the plane, to 1e-3 of ‖A‖). A NaN or infinite Jacobian fails the first test.
    if !f.is_finite() || best_sq <= 1e-10 * f * f {
        return None;
    }
    let k_base = best / best_sq.sqrt();
    let off_plane = (0..N_JOINTS)
        .map(|i| a.column(i).dot(&k_base).abs())
        .fold(0.0, f64::max);
    if off_plane > 1e-3 * f.sqrt() {
        return None;
    }
    let mut k = r_s.inverse() * k_base;
    if k[k.iamax()] < 0.0 {
        k = -k;
    }
    Some(Axis::new_normalize(k))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::so3;
    use crate::robot::chain::SerialChain;
    use crate::robot::urdf::{ChainSpec, chain_from_urdf};
    use proptest::prelude::*;

    const URDF: &str = include_str!("../../assets/robots/teleop_man.urdf");
    const COUPLED_URDF: &str = include_str!("../../assets/robots/teleop_man_coupled.urdf");

    fn urdf_chain(text: &str) -> SerialChain {
        chain_from_urdf(text, &ChainSpec::default()).expect("the shipped URDF loads")
    }

    fn configs() -> impl Iterator<Item = Joints> {
        // A deterministic spread of configurations inside the limits (a tiny LCG).
        let m = TeleopMan::default();
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        (0..500).map(move |_| {
            let mut q = Joints::zeros();
            for i in 0..N_JOINTS {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let u = (s >> 11) as f64 / (1u64 << 53) as f64;
                q[i] = m.q_min[i] + u * (m.q_max[i] - m.q_min[i]);
            }
            q
        })
    }

    /// A joint vector within the default limits, from five numbers in [0, 1].
    fn within_limits(u: [f64; N_JOINTS]) -> Joints {
        let m = TeleopMan::default();
        Joints::from_fn(|i, _| m.q_min[i] + u[i] * (m.q_max[i] - m.q_min[i]))
    }

    fn axis_err(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
        (a - b).norm().min((a + b).norm())
    }

    /// Rz(a)·Ry(b), written out as a matrix (independent of `Rot`'s constructors).
    fn rz_ry(a: f64, b: f64) -> Matrix3<f64> {
        let (sa, ca) = a.sin_cos();
        let (sb, cb) = b.sin_cos();
        let rz = Matrix3::new(ca, -sa, 0.0, sa, ca, 0.0, 0.0, 0.0, 1.0);
        let ry = Matrix3::new(cb, 0.0, sb, 0.0, 1.0, 0.0, -sb, 0.0, cb);
        rz * ry
    }

    #[test]
    fn kappa_from_the_jacobian_is_eq_27() {
        // No position singularity: the slides always move the wrist in every direction.
        let m = TeleopMan::default();
        for q in configs() {
            let pose = m.fk(&q);
            let k = kappa_from_jacobian(&m.jacobian(&q), &pose.r).expect("regular everywhere");
            let k27 = m.kappa(&q).into_inner();
            let err = axis_err(&k.into_inner(), &k27);
            assert!(
                err < 1e-12,
                "q = {q:?}: κ(J) = {k:?}, eq 27 = {k27:?}, err {err:e}"
            );
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let m = TeleopMan::default();
        let h = 1e-6;
        for q in configs().take(50) {
            let j = m.jacobian(&q);
            for i in 0..N_JOINTS {
                let mut qp = q;
                let mut qm = q;
                qp[i] += h;
                qm[i] -= h;
                let (a, b) = (m.fk(&qp), m.fk(&qm));
                let v = (a.p - b.p) / (2.0 * h);
                // Base-frame angular velocity: log(R(q+h) R(q−h)ᵀ)/2h.
                let w = so3::log(&(a.r * b.r.inverse())) / (2.0 * h);
                for r in 0..3 {
                    assert!((j[(r, i)] - v[r]).abs() < 1e-8, "{q:?} col {i}");
                    assert!((j[(r + 3, i)] - w[r]).abs() < 1e-8, "{q:?} col {i}");
                }
            }
        }
    }

    /// Fig. 3's caption: the position from joints 1–3 only, the orientation from joints
    /// 4–5 only — checked on the forward kinematics by moving one group at a time.
    #[test]
    fn position_and_orientation_are_decoupled() {
        let m = TeleopMan::default();
        let qs: Vec<Joints> = configs().take(60).collect();
        for (a, b) in qs.iter().zip(qs.iter().skip(1)) {
            let mut arm_of_a = *b;
            arm_of_a
                .fixed_rows_mut::<3>(0)
                .copy_from(&a.fixed_rows::<3>(0));
            // Same q1..q3, other wrist: same position.
            assert_eq!(m.fk(&arm_of_a).p, m.fk(a).p);
            // Same q4, q5, other slides: same orientation.
            assert!(so3::distance(&m.fk(&arm_of_a).r, &m.fk(b).r) < 1e-15);
            let r = m.fk(a).r.to_rotation_matrix().into_inner();
            assert!((r - rz_ry(a[3], -a[4])).norm() < 1e-15, "{a:?}");
        }
    }

    #[test]
    fn home_is_aligned_and_configurations_give_their_kappa() {
        let m = TeleopMan::default();
        let home = m.fk(&TeleopMan::HOME);
        assert!(so3::angle(&home.r) < 1e-15);
        assert_eq!(home.p, Vector3::new(0.55, 0.0, 0.30));
        // HOME is the middle of every range (what a URDF arm starts at).
        assert!(((m.q_min + m.q_max) * 0.5 - TeleopMan::HOME).norm() < 1e-15);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        // Wrist κ x, (1, 0, −1)/√2, −z; base κ x in all three, and with the wrist yaw
        // x, (1, 1, 0)/√2, y.
        for (c, wrist, yawed_base) in [
            (Configuration::One, Vector3::x(), Vector3::x()),
            (
                Configuration::Two,
                Vector3::new(s, 0.0, -s),
                Vector3::new(s, s, 0.0),
            ),
            (Configuration::Three, -Vector3::z(), Vector3::y()),
        ] {
            for (q, base) in [
                (c.joints(), Vector3::x()),
                (c.joints_with_wrist_yaw(), yawed_base),
            ] {
                // Only the wrist moves: the position is home's.
                assert_eq!(m.fk(&q).p, home.p);
                let k = m.kappa(&q).into_inner();
                assert!((k - wrist).norm() < 1e-15, "{c:?}: {k:?}");
                let kb = m.fk(&q).r * k;
                assert!((kb - base).norm() < 1e-15, "{c:?}: {kb:?}");
            }
        }
        assert_eq!(Configuration::One.joints(), TeleopMan::HOME);
        assert_eq!(Configuration::One.joints_with_wrist_yaw(), TeleopMan::HOME);
    }

    #[test]
    fn kinematics_is_fk_and_jacobian() {
        let m = TeleopMan::default();
        for q in configs().take(100) {
            let k = m.kinematics(&q);
            let (pose, j) = (m.fk(&q), m.jacobian(&q));
            assert!((k.pose.p - pose.p).norm() < 1e-15);
            assert!(so3::distance(&k.pose.r, &pose.r) < 1e-15);
            assert!((k.pose.r.norm() - 1.0).abs() < 1e-15);
            assert!((k.jacobian - j).norm() < 1e-15);
        }
    }

    #[test]
    fn joint_frames_end_at_fk_and_give_the_jacobian() {
        let m = TeleopMan::default();
        let local_axes = [
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            Vector3::z(),
            -Vector3::y(),
        ];
        for q in configs().take(100) {
            let frames = m.joint_frames(&q);
            let fk = m.fk(&q);
            let wrist = frames[N_JOINTS - 1].world_from_joint;
            assert!((wrist.p - fk.p).norm() < 1e-15, "{q:?}");
            assert!(so3::distance(&wrist.r, &fk.r) < 1e-15, "{q:?}");
            let j = m.jacobian(&q);
            for (i, f) in frames.iter().enumerate() {
                let axis = f.axis_world;
                assert!((axis.norm() - 1.0).abs() < 1e-15);
                // The axis is fixed in its link.
                assert!((f.world_from_joint.r * local_axes[i] - axis).norm() < 1e-15);
                // A slide moves the wrist along its axis and does not turn it; a revolute
                // joint moves it by axis × (wrist − joint origin) and turns it about axis.
                let (v, w) = match TeleopMan::JOINT_KINDS[i] {
                    JointKind::Prismatic => (axis, Vector3::zeros()),
                    _ => (axis.cross(&(wrist.p - f.world_from_joint.p)), axis),
                };
                let col_v: Vector3<f64> = j.fixed_view::<3, 1>(0, i).into_owned();
                let col_w: Vector3<f64> = j.fixed_view::<3, 1>(3, i).into_owned();
                assert!((col_v - v).norm() < 1e-15, "{q:?} joint {}", i + 1);
                assert!((col_w - w).norm() < 1e-15, "{q:?} joint {}", i + 1);
            }
            // The portal and the carriage run at the beam's height, the ram hangs from
            // the carriage down to the wrist.
            let (beam, carriage) = (frames[0].world_from_joint.p, frames[1].world_from_joint.p);
            assert_eq!(beam, Vector3::new(q[0], 0.0, m.beam_height));
            assert_eq!(carriage, Vector3::new(q[0], q[1], m.beam_height));
            assert_eq!(frames[2].world_from_joint.p, fk.p);
        }
    }

    #[test]
    fn the_urdf_is_the_model() {
        let m = TeleopMan::default();
        let chain = urdf_chain(URDF);
        assert_eq!(chain.name, "teleop_man");
        assert_eq!(
            (chain.base_link.as_str(), chain.tip_link.as_str()),
            ("base_link", "wrist")
        );
        assert_eq!(chain.q_min(), m.q_min);
        assert_eq!(chain.q_max(), m.q_max);
        for (i, j) in chain.joints.iter().enumerate() {
            assert_eq!(j.name, format!("q{}", i + 1));
            assert_eq!(j.kind, TeleopMan::JOINT_KINDS[i]);
            assert_eq!(j.velocity_limit, Some(m.qd_max[i]));
        }
        // The URDF arm starts where the closed form does.
        let home = UrdfArm::new(chain, "teleop_man.urdf").home;
        assert!((home - TeleopMan::HOME).norm() < 1e-15, "{home:?}");
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// The closed form and the URDF chain agree: pose, Jacobian, joint frames, and κ
        /// (eq 27, the chain's, and `kappa_from_jacobian` of the closed form's Jacobian).
        #[test]
        fn closed_form_and_urdf_agree(u in proptest::array::uniform5(0.0f64..=1.0)) {
            let m = TeleopMan::default();
            let chain = urdf_chain(URDF);
            let q = within_limits(u);
            let k = m.kinematics(&q);
            let c = chain.kinematics(&q).unwrap();
            prop_assert!((k.pose.p - c.pose.p).norm() < 1e-12, "{:?} {:?}", k.pose, c.pose);
            prop_assert!(so3::distance(&k.pose.r, &c.pose.r) < 1e-12);
            prop_assert!((k.jacobian - c.jacobian).norm() < 1e-12, "{} {}", k.jacobian, c.jacobian);
            for (a, b) in m.joint_frames(&q).iter().zip(chain.joint_frames(&q).unwrap().iter()) {
                prop_assert!((a.world_from_joint.p - b.world_from_joint.p).norm() < 1e-12);
                prop_assert!(so3::distance(&a.world_from_joint.r, &b.world_from_joint.r) < 1e-12);
                prop_assert!((a.axis_world - b.axis_world).norm() < 1e-12);
            }
            let k27 = m.kappa(&q).into_inner();
            let kc = chain.kappa(&q).unwrap().into_inner();
            let kj = kappa_from_jacobian(&k.jacobian, &k.pose.r).unwrap().into_inner();
            let explicit = Vector3::new(q[4].cos(), 0.0, -q[4].sin());
            prop_assert!((k27 - explicit).norm() < 1e-15);
            prop_assert!(axis_err(&kc, &k27) < 1e-12, "{kc:?} {k27:?}");
            prop_assert!(axis_err(&kj, &k27) < 1e-12, "{kj:?} {k27:?}");
        }

        /// The coupled arm's URDF is its header's closed form: the palletiser's wrist
        /// position, the coupled orientation Rz(q1)·Ry(−(q2+q3+0.6))·Rz(q4)·Ry(−q5), and
        /// eq 27 in the wrist frame; it equals the parallelogram arm's
        /// Rz(q1+q4)·Ry(−q5) where q2 + q3 = −0.6 only.
        #[test]
        fn coupled_urdf_is_its_closed_form(
            u in proptest::array::uniform5(0.0f64..=1.0),
        ) {
            let chain = urdf_chain(COUPLED_URDF);
            let (lo, hi) = (chain.q_min(), chain.q_max());
            let mut q = Joints::from_fn(|i, _| lo[i] + u[i] * (hi[i] - lo[i]));
            // Away from the stretched elbow (q3 = 0), where κ is not defined.
            q[2] = q[2].min(-0.2);
            let (h, l2, l3) = (0.30, 0.35, 0.35);
            let rho = l2 * q[1].cos() + l3 * (q[1] + q[2]).cos();
            let p = Vector3::new(
                rho * q[0].cos(),
                rho * q[0].sin(),
                h + l2 * q[1].sin() + l3 * (q[1] + q[2]).sin(),
            );
            let r = rz_ry(q[0], -(q[1] + q[2] + 0.6)) * rz_ry(q[3], -q[4]);
            let pose = chain.fk(&q).unwrap();
            prop_assert!((pose.p - p).norm() < 1e-12, "{:?} {p:?}", pose.p);
            let rc = pose.r.to_rotation_matrix().into_inner();
            prop_assert!((rc - r).norm() < 1e-12, "{rc} {r}");
            let kc = chain.kappa(&q).unwrap().into_inner();
            let k27 = kappa_from_q5(q[4]).into_inner();
            prop_assert!(axis_err(&kc, &k27) < 1e-12, "{kc:?} {k27:?}");
            let mut level = q;
            level[2] = -0.6 - level[1];
            if (lo[2]..=hi[2]).contains(&level[2]) {
                let rl = chain.fk(&level).unwrap().r.to_rotation_matrix().into_inner();
                prop_assert!((rl - rz_ry(q[0] + q[3], -q[4])).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn non_finite_jacobian_gives_none() {
        let m = TeleopMan::default();
        let q = Joints::new(0.3, 0.2, 0.4, 0.1, 0.4);
        for bad in [f64::NAN, f64::INFINITY] {
            let mut j = m.jacobian(&q);
            j[(4, 2)] = bad;
            assert!(kappa_from_jacobian(&j, &m.fk(&q).r).is_none(), "{bad}");
        }
    }

    #[test]
    fn singular_position_jacobian_gives_none() {
        let m = TeleopMan::default();
        let q = Joints::new(0.3, 0.2, 0.4, 0.1, 0.4);
        // A gantry is never position-singular; one slide lost is.
        let mut j = m.jacobian(&q);
        j[(2, 2)] = 0.0;
        assert!(kappa_from_jacobian(&j, &m.fk(&q).r).is_none());
        // So is the coupled arm with its elbow stretched (q3 = 0).
        let chain = urdf_chain(COUPLED_URDF);
        let k = chain
            .kinematics(&Joints::new(0.3, 0.2, 0.0, 0.1, 0.4))
            .unwrap();
        assert!(kappa_from_jacobian(&k.jacobian, &k.pose.r).is_none());
    }
}
