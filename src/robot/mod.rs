//! The simulated 5-DoF slave, "Teleop-Man" (paper Section V, Fig. 3), and its
//! controller (Section VI-A).
//!
//! # Kinematic structure (our choice; the paper gives only eq 27)
//! A palletiser-style arm, all lengths in metres, angles in radians, base frame z up:
//!
//! | joint | type | axis | what it does |
//! |---|---|---|---|
//! | q1 | revolute | base z | base yaw |
//! | q2 | revolute | horizontal, ⊥ arm plane | shoulder pitch, 0 = upper arm horizontal, + up |
//! | q3 | revolute | parallel to q2 | elbow, relative to the upper arm, + up |
//! | q4 | revolute | wrist z (vertical) | wrist yaw |
//! | q5 | revolute | wrist **−y** (after q4) | wrist pitch |
//!
//! The shoulder and elbow drive the wrist through a parallelogram linkage (as palletising
//! robots do), so they move the wrist but do not tilt it: the wrist position depends on
//! q1..q3 only (eq 28 needs a purely rotational missing DoF) and
//!
//! ```text
//! p(q) = (ρ cos q1, ρ sin q1, h + L2 sin q2 + L3 sin(q2+q3)),  ρ = L2 cos q2 + L3 cos(q2+q3)
//! R(q) = Rz(q1 + q4) · Ry(−q5)
//! ```
//!
//! The controlled frame is the wrist (as in the paper). Its body angular velocity is
//! ω_b = (sin q5, 0, cos q5)(q̇1 + q̇4) + (0, −1, 0) q̇5, so with the position held
//! (q̇1 = q̇2 = q̇3 = 0) the wrist can turn about span{(sin q5, 0, cos q5), y} and the one
//! direction it cannot turn about is their normal, κ = [cos q5, 0, −sin q5] — exactly
//! eq 27, which the tests check against [`kappa_from_jacobian`]. Joint 5 turns about −y
//! (rather than +y) precisely to get eq 27's sign of the z component.
//!
//! At q1 = q4 = q5 = 0 the wrist frame is the base frame, so at Fig. 8's configuration 1
//! κ = x in both frames.
//!
//! # Which frame κ turns in (why the configurations also turn q4)
//! κ is normal to the axes of joints 4 and 5, and both axes are fixed in link 4, so the
//! *base-frame* missing direction R_s κ = Rz(q1 + q4) x depends on q1 + q4 only, never on
//! q5 — in any chain of this kind, not only ours. The *wrist-frame* κ of eq 27 depends on
//! q5 only. EPDM (eq 32) drops a component of base-frame rotation vectors, so the paper's
//! premise for its failure at configuration 3 — "κ is perpendicular to the predefined
//! DoF" — has to hold in the base frame. With q5 alone (q5 = π/2, q4 = 0) the base-frame
//! κ stays x and EPDM-x keeps working (`tests/paper_findings.rs` measures it: tracking error
//! ~1.2× IOM's).
//! So [`Configuration`] turns the wrist yaw with the pitch, (q4, q5) = (0, 0), (π/4, π/4),
//! (π/2, π/2): at configuration 3 κ ⊥ x in both frames (wrist −z, base y).
//!
//! Like eq 27, κ is a wrist-frame (body-frame) axis: the curve of the missing DoF is
//! γ(θ) = R_m exp(θκ), κ right-multiplied.

pub mod chain;
pub mod controller;
pub mod model;
pub mod qp;
pub mod urdf;
pub mod visual;

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use crate::geometry::mapping::kappa_from_q5;
use crate::geometry::{Axis, Rot};

pub use controller::{Controller, ControllerConfig, ControllerKind, ControllerStatus, Feedforward};
pub use model::{RobotModel, UrdfArm};

/// Number of joints.
pub const N_JOINTS: usize = 5;

/// A joint vector q = (q1, ..., q5), radians.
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
    /// The frame of the link the joint turns, its origin on the joint's axis: base yaw
    /// at the base origin, shoulder and elbow at their pivots, wrist yaw and pitch at the
    /// wrist centre. Link 2 (3) has its x axis along the upper arm (forearm); the wrist
    /// yaw link stays level (the parallelogram); joint 5's frame is the wrist frame.
    pub world_from_joint: Pose,
    /// The joint's axis, base frame, unit: a positive q turns about it by the right-hand
    /// rule (z for joints 1 and 4, the link's −y for joints 2, 3 and 5).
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

/// The Teleop-Man model: link lengths and joint limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeleopMan {
    /// Height of the shoulder axis above the base, m.
    pub shoulder_height: f64,
    /// Upper arm length L2, m.
    pub upper_arm: f64,
    /// Forearm length L3 (elbow to wrist centre), m.
    pub forearm: f64,
    /// Lower joint position limits, rad.
    pub q_min: Joints,
    /// Upper joint position limits, rad.
    pub q_max: Joints,
    /// Joint speed limits (symmetric), rad/s.
    pub qd_max: Joints,
}

impl Default for TeleopMan {
    /// h = 0.30 m, L2 = L3 = 0.35 m; limits
    /// q1 ∈ [−2.9, 2.9], q2 ∈ [−0.8, 1.6], q3 ∈ [−2.8, 0.0], q4 ∈ [−2.9, 2.9],
    /// q5 ∈ [−2.0, 2.0] (room for ±0.4 rad of pitch around configuration 3, q5 = π/2);
    /// speeds 2 rad/s for q1..q3 and 3 rad/s for the wrist.
    fn default() -> Self {
        Self {
            shoulder_height: 0.30,
            upper_arm: 0.35,
            forearm: 0.35,
            q_min: Joints::from([-2.9, -0.8, -2.8, -2.9, -2.0]),
            q_max: Joints::from([2.9, 1.6, 0.0, 2.9, 2.0]),
            qd_max: Joints::from([2.0, 2.0, 2.0, 3.0, 3.0]),
        }
    }
}

/// Fig. 8's three test configurations: the home arm with (q4, q5) = (0, 0), (π/4, π/4)
/// and (π/2, π/2) (see the module docs for why q4 turns too).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Configuration {
    /// κ = x in the wrist and the base frame (the wrist frame is the base frame).
    One,
    /// Wrist κ = (1, 0, −1)/√2, base κ = (1, 1, 0)/√2.
    Two,
    /// Wrist κ = −z, base κ = y: ⊥ x in both.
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

    /// The joint vector: the home arm pose with q4 = q5 = 0, π/4 or π/2.
    pub fn joints(self) -> Joints {
        let mut q = TeleopMan::HOME;
        let a = match self {
            Configuration::One => 0.0,
            Configuration::Two => std::f64::consts::FRAC_PI_4,
            Configuration::Three => std::f64::consts::FRAC_PI_2,
        };
        q[3] = a;
        q[4] = a;
        q
    }
}

impl TeleopMan {
    /// Home configuration (Fig. 8 configuration 1): wrist at (2·0.35·cos 0.6, 0, 0.30) ≈
    /// (0.578, 0, 0.30) m, elbow bent by 1.2 rad (well away from the stretched-arm
    /// singularity q3 = 0 and the base-axis singularity ρ = 0), wrist frame = base frame.
    pub const HOME: Joints = Joints::new(0.0, 0.6, -1.2, 0.0, 0.0);

    /// Forward kinematics: the wrist pose.
    pub fn fk(&self, q: &Joints) -> Pose {
        let (rho, z) = self.arm_plane(q);
        let (s1, c1) = q[0].sin_cos();
        Pose {
            p: Vector3::new(rho * c1, rho * s1, z),
            r: wrist_rotation(q),
        }
    }

    /// Every joint's frame at `q`, joint 1 first (see [`JointFrame`]): the chain of the
    /// module docs link by link. The last frame is the wrist, [`TeleopMan::fk`]; the
    /// axes and origins give the Jacobian's columns (the tests check both).
    pub fn joint_frames(&self, q: &Joints) -> [JointFrame; N_JOINTS] {
        let (s1, c1) = q[0].sin_cos();
        let radial = Vector3::new(c1, s1, 0.0);
        let up = Vector3::z();
        let shoulder = Vector3::new(0.0, 0.0, self.shoulder_height);
        let elbow = shoulder + self.upper_arm * (q[1].cos() * radial + q[1].sin() * up);
        let forearm_angle = q[1] + q[2];
        let wrist =
            elbow + self.forearm * (forearm_angle.cos() * radial + forearm_angle.sin() * up);
        let yaw = |angle: f64| Rot::from_axis_angle(&Vector3::z_axis(), angle);
        let pitch = |angle: f64| Rot::from_axis_angle(&Vector3::y_axis(), -angle);
        // −y turned by the yaw: the pitch axes of the shoulder/elbow (yaw q1) and of the
        // wrist (yaw q1 + q4).
        let pitch_axis = |yaw_angle: f64| {
            let (s, c) = yaw_angle.sin_cos();
            Vector3::new(s, -c, 0.0)
        };
        let frame = |p: Vector3<f64>, r: Rot, axis_world: Vector3<f64>| JointFrame {
            world_from_joint: Pose { p, r },
            axis_world,
        };
        [
            frame(Vector3::zeros(), yaw(q[0]), up),
            frame(shoulder, yaw(q[0]) * pitch(q[1]), pitch_axis(q[0])),
            frame(elbow, yaw(q[0]) * pitch(forearm_angle), pitch_axis(q[0])),
            frame(wrist, yaw(q[0] + q[3]), up),
            frame(wrist, wrist_rotation(q), pitch_axis(q[0] + q[3])),
        ]
    }

    /// Radial distance ρ from the base axis and height z of the wrist centre.
    fn arm_plane(&self, q: &Joints) -> (f64, f64) {
        let (s2, c2) = q[1].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        (
            self.upper_arm * c2 + self.forearm * c23,
            self.shoulder_height + self.upper_arm * s2 + self.forearm * s23,
        )
    }

    /// The geometric Jacobian (base frame): ṗ = J[0..3] q̇, ω = J[3..6] q̇.
    pub fn jacobian(&self, q: &Joints) -> Jacobian {
        // One formula for the Jacobian: the combined pass below (hot path) owns it.
        self.kinematics(q).jacobian
    }

    /// [`TeleopMan::fk`] and [`TeleopMan::jacobian`] in one pass (what the controller
    /// needs every step): 6 `sin_cos` instead of 10, and the rotation built directly as
    /// the quaternion of Rz(q1+q4)·Ry(−q5) = (c_z c_y, s_z s_y, −c_z s_y, s_z c_y) with
    /// c/s of half angles and y-angle −q5 folded into the signs.
    pub fn kinematics(&self, q: &Joints) -> Kinematics {
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let (s23, c23) = (q[1] + q[2]).sin_cos();
        let phi = q[0] + q[3];
        let (sp, cp) = phi.sin_cos();
        let (shz, chz) = (0.5 * phi).sin_cos();
        let (shy, chy) = (0.5 * q[4]).sin_cos();
        let (l2, l3) = (self.upper_arm, self.forearm);
        let rho = l2 * c2 + l3 * c23;
        let z = self.shoulder_height + l2 * s2 + l3 * s23;
        // Rz(φ)·Ry(−q5): qz = (c_z, 0, 0, s_z), qy = (c_y, 0, −s_y, 0).
        let r = Rot::new_unchecked(nalgebra::Quaternion::new(
            chz * chy,
            shz * shy,
            -chz * shy,
            shz * chy,
        ));
        let drho2 = -l2 * s2 - l3 * s23;
        let dz2 = l2 * c2 + l3 * c23;
        let drho3 = -l3 * s23;
        let dz3 = l3 * c23;
        let mut j = Jacobian::zeros();
        // Linear part: q4, q5 do not move the wrist centre.
        j[(0, 0)] = -rho * s1;
        j[(1, 0)] = rho * c1;
        j[(0, 1)] = drho2 * c1;
        j[(1, 1)] = drho2 * s1;
        j[(2, 1)] = dz2;
        j[(0, 2)] = drho3 * c1;
        j[(1, 2)] = drho3 * s1;
        j[(2, 2)] = dz3;
        // Angular part: the parallelogram keeps q2, q3 from tilting the wrist.
        j[(5, 0)] = 1.0;
        j[(5, 3)] = 1.0;
        // Joint 5 axis −y after Rz(q1 + q4).
        j[(3, 4)] = sp;
        j[(4, 4)] = -cp;
        Kinematics {
            pose: Pose {
                p: Vector3::new(rho * c1, rho * s1, z),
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

/// R(q) = Rz(q1 + q4) · Ry(−q5).
fn wrist_rotation(q: &Joints) -> Rot {
    let z = Rot::from_axis_angle(&Vector3::z_axis(), q[0] + q[3]);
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
            // Keep away from the elbow singularity, where J_p loses rank.
            if q[2] > -0.2 {
                q[2] = -0.2 - q[2];
            }
            q
        })
    }

    #[test]
    fn kappa_from_the_jacobian_is_eq_27() {
        let m = TeleopMan::default();
        let mut n = 0;
        for q in configs() {
            let pose = m.fk(&q);
            let Some(k) = kappa_from_jacobian(&m.jacobian(&q), &pose.r) else {
                continue;
            };
            let k27 = m.kappa(&q).into_inner();
            let err = (k.into_inner() - k27)
                .norm()
                .min((k.into_inner() + k27).norm());
            assert!(
                err < 1e-12,
                "q = {q:?}: κ(J) = {k:?}, eq 27 = {k27:?}, err {err:e}"
            );
            n += 1;
        }
        assert!(n > 450, "only {n} configurations were regular");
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

    #[test]
    fn home_is_aligned_and_configurations_give_their_kappa() {
        let m = TeleopMan::default();
        let home = m.fk(&TeleopMan::HOME);
        assert!(so3::angle(&home.r) < 1e-15);
        assert!((home.p - Vector3::new(0.7 * 0.6f64.cos(), 0.0, 0.30)).norm() < 1e-15);
        let k3 = m.kappa(&Configuration::Three.joints());
        assert!(k3.x.abs() < 1e-15 && (k3.z + 1.0).abs() < 1e-15);
        let k1 = m.kappa(&Configuration::One.joints());
        assert_eq!(k1.into_inner(), Vector3::x());
        // Base-frame κ: x, (1, 1, 0)/√2, y.
        for (c, want) in [
            (Configuration::One, Vector3::x()),
            (Configuration::Two, Vector3::new(1.0, 1.0, 0.0).normalize()),
            (Configuration::Three, Vector3::y()),
        ] {
            let q = c.joints();
            let kb = m.fk(&q).r * m.kappa(&q).into_inner();
            assert!((kb - want).norm() < 1e-15, "{c:?}: {kb:?}");
        }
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
        let y_neg = -Vector3::y();
        let local_axes = [Vector3::z(), y_neg, y_neg, Vector3::z(), y_neg];
        for q in configs().take(100) {
            let frames = m.joint_frames(&q);
            let fk = m.fk(&q);
            let wrist = frames[N_JOINTS - 1].world_from_joint;
            assert!((wrist.p - fk.p).norm() < 1e-12, "{q:?}");
            assert!(so3::distance(&wrist.r, &fk.r) < 1e-12, "{q:?}");
            let j = m.jacobian(&q);
            for (i, f) in frames.iter().enumerate() {
                let axis = f.axis_world;
                assert!((axis.norm() - 1.0).abs() < 1e-15);
                // The axis is fixed in its link.
                assert!((f.world_from_joint.r * local_axes[i] - axis).norm() < 1e-12);
                // Revolute joint: the wrist moves by axis × (wrist − joint origin).
                let v = axis.cross(&(wrist.p - f.world_from_joint.p));
                let col_v: Vector3<f64> = j.fixed_view::<3, 1>(0, i).into_owned();
                assert!((col_v - v).norm() < 1e-12, "{q:?} joint {}", i + 1);
                // The parallelogram keeps joints 2 and 3 from turning the wrist.
                let w = if i == 1 || i == 2 {
                    Vector3::zeros()
                } else {
                    axis
                };
                let col_w: Vector3<f64> = j.fixed_view::<3, 1>(3, i).into_owned();
                assert!((col_w - w).norm() < 1e-12, "{q:?} joint {}", i + 1);
            }
            // Links 2 and 3 point along their frame's x.
            let (shoulder, elbow) = (frames[1].world_from_joint, frames[2].world_from_joint);
            let upper = shoulder.r * Vector3::x() * m.upper_arm;
            assert!((elbow.p - shoulder.p - upper).norm() < 1e-12);
            let fore = elbow.r * Vector3::x() * m.forearm;
            assert!((wrist.p - elbow.p - fore).norm() < 1e-12);
        }
    }

    #[test]
    fn non_finite_jacobian_gives_none() {
        let m = TeleopMan::default();
        let q = Joints::new(0.3, 0.2, -0.5, 0.1, 0.4);
        for bad in [f64::NAN, f64::INFINITY] {
            let mut j = m.jacobian(&q);
            j[(4, 2)] = bad;
            assert!(kappa_from_jacobian(&j, &m.fk(&q).r).is_none(), "{bad}");
        }
    }

    #[test]
    fn singular_position_jacobian_gives_none() {
        let m = TeleopMan::default();
        // Stretched arm: q3 = 0.
        let q = Joints::new(0.3, 0.2, 0.0, 0.1, 0.4);
        assert!(kappa_from_jacobian(&m.jacobian(&q), &m.fk(&q).r).is_none());
    }
}
