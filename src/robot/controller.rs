//! The slave controller: the paper's "two-layer optimisation" (Section VI-A) as a
//! task-priority resolved-rate controller at a fixed step.
//!
//! Each step, with v = v_ff + K_p (p_sd − p) and ω = ω_ff + K_o log(R_sd R_sᵀ) (base
//! frame; v_ff, ω_ff the optional feed-forward velocity of the target, see
//! [`Feedforward`]):
//!
//! ```text
//! layer 1 (position, primary):   q̇₁ = J_p^#  v
//! layer 2 (orientation, in the remaining freedom, least squares):
//!                                q̇ = q̇₁ + (J_ω N)^# (ω − J_ω q̇₁),   N = I − J_p^# J_p
//! ```
//!
//! where `^#` is the damped pseudo-inverse Aᵀ(AAᵀ + λ²I)⁻¹. Layer 2 minimises
//! ‖J_ω q̇ − ω‖ over the motions that leave layer 1 untouched. For a 5-DoF arm J_ω N has
//! rank 2: its left null vector is the missing DoF κ, and the damped inverse gives
//! exactly zero response to the part of ω along κ — an unreachable orientation (DMM)
//! leaves a bounded residual error instead of a blow-up. λ for layer 1 grows smoothly as
//! the manipulability √det(J_p J_pᵀ) falls below a threshold (Nakamura & Hanafusa's
//! scheme); layer 2 always carries a small constant damping because it is rank-deficient
//! by construction.
//!
//! Limits: the joint speed vector is scaled down uniformly (keeping its direction) so no
//! joint exceeds its speed limit, then integrated (explicit Euler) and clamped into the
//! position limits. All matrices are fixed-size: a step does not allocate.
//!
//! That keeps the fast default simple but gives up the position task when a wrist joint
//! saturates (the common scale slows every joint, the clamp moves the wrist off its
//! solution). [`ControllerKind::HierarchicalQp`] selects the bounded controller of
//! [`super::qp`] instead: the same two layers with the limits as inequalities.

use nalgebra::{Matrix3, SMatrix, Vector3};

use super::{Jacobian, Joints, Kinematics, N_JOINTS, RobotModel};
use crate::geometry::{Rot, so3};

/// Controller parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ControllerConfig {
    /// Control period, s (1 kHz by default, as the paper's loops).
    pub dt: f64,
    /// Position gain K_p, 1/s.
    pub k_position: f64,
    /// Orientation gain K_o, 1/s.
    pub k_orientation: f64,
    /// Manipulability √det(J_p J_pᵀ) (m³) below which layer 1 is damped.
    pub manipulability_threshold: f64,
    /// Largest damping λ of layer 1 (reached at zero manipulability), m.
    pub damping_max: f64,
    /// Constant damping λ of layer 2 (dimensionless: its columns are unit axes).
    pub damping_orientation: f64,
    /// Which controller runs the two layers (left out of the JSON when it is the default,
    /// so saved tunings read the same).
    #[serde(default, skip_serializing_if = "ControllerKind::is_default")]
    pub kind: ControllerKind,
}

/// The slave controller's algorithm.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Task-priority damped pseudo-inverses, uniform speed scaling, position clamp: fixed
    /// size, allocation-free, the default.
    #[default]
    PseudoInverse,
    /// The two layers as a hierarchy of QPs with the joint bounds as inequalities
    /// ([`super::qp`]): priorities kept at the limits, tens of µs per step.
    HierarchicalQp,
}

impl ControllerKind {
    /// Both kinds, default first.
    pub const ALL: [ControllerKind; 2] = [
        ControllerKind::PseudoInverse,
        ControllerKind::HierarchicalQp,
    ];

    /// Its name in JSON and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::PseudoInverse => "pseudo_inverse",
            ControllerKind::HierarchicalQp => "hierarchical_qp",
        }
    }

    /// The kind of a [`ControllerKind::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Its name in the app.
    pub fn label(self) -> &'static str {
        match self {
            ControllerKind::PseudoInverse => "pseudo-inverse (fast)",
            ControllerKind::HierarchicalQp => "hierarchical QP (bounded)",
        }
    }

    fn is_default(&self) -> bool {
        *self == ControllerKind::default()
    }
}

impl Default for ControllerConfig {
    /// dt = 1 ms; K_p = K_o = 50 s⁻¹ (20 ms time constant, well inside the stability
    /// bound K·dt < 2); damping from manipulability 0.01 m³, up to λ = 0.05 m; layer-2
    /// damping 1e-3 (attenuates reachable rotations by ~1e-6 relative).
    fn default() -> Self {
        Self {
            dt: 1e-3,
            k_position: 50.0,
            k_orientation: 50.0,
            manipulability_threshold: 0.01,
            damping_max: 0.05,
            damping_orientation: 1e-3,
            kind: ControllerKind::PseudoInverse,
        }
    }
}

impl ControllerConfig {
    /// These parameters with the lengths in them sized for `model`: the manipulability
    /// threshold (m³) by s³ and layer 1's largest damping (m) by s, s = the arm's reach
    /// over [`super::model::REFERENCE_REACH`] ([`RobotModel::reach`]; s = 1 exactly for the
    /// Teleop-Man, whose slides are never singular); an arm half that size would otherwise
    /// be damped everywhere
    /// (the SO-100's √det(J_pJ_pᵀ) is ~0.006 m³ at home, under the 0.01 m³ threshold), and
    /// the damping costs it position accuracy.
    pub fn sized_for(&self, model: &RobotModel) -> Self {
        let s = model.reach() / super::model::REFERENCE_REACH;
        Self {
            manipulability_threshold: self.manipulability_threshold * s * s * s,
            damping_max: self.damping_max * s,
            ..*self
        }
    }
}

/// The target's own velocity (base frame), added to the feedback so that a moving target
/// is tracked without the lag v/K of pure feedback. The session estimates it from two
/// consecutive targets.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Feedforward {
    /// Linear velocity, m/s.
    pub v: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub w: Vector3<f64>,
}

impl Feedforward {
    /// The velocity that takes (p0, R0) to (p1, R1) in `dt`: ((p1 − p0)/dt, log(R1R0ᵀ)/dt).
    pub fn between(p0: &Vector3<f64>, r0: &Rot, p1: &Vector3<f64>, r1: &Rot, dt: f64) -> Self {
        Self {
            v: (p1 - p0) / dt,
            w: so3::log(&(r1 * r0.inverse())) / dt,
        }
    }
}

/// What a controller step did, for display and logging.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct ControllerStatus {
    /// Damping λ used by layer 1 this step (0 away from singularities).
    pub damping: f64,
    /// Manipulability √det(J_p J_pᵀ), m³.
    pub manipulability: f64,
    /// Factor (≤ 1) the joint speeds were scaled by to respect the speed limits.
    pub speed_scale: f64,
    /// Bit i set: joint i was clamped at a position limit this step (the bounded
    /// controller: it ends the step on its position limit).
    pub at_limit: u8,
    /// The bounded controller's solver failed this step and the pseudo-inverse step ran
    /// instead (never set by the default controller).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub qp_fallback: bool,
}

/// The controller (stateless apart from its configuration; the state is the joint
/// vector the caller owns).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Controller {
    /// Parameters.
    pub config: ControllerConfig,
}

type Mat35 = SMatrix<f64, 3, N_JOINTS>;
type Mat53 = SMatrix<f64, N_JOINTS, 3>;
type Mat55 = SMatrix<f64, N_JOINTS, N_JOINTS>;

/// Damped pseudo-inverse Aᵀ(AAᵀ + λ²I)⁻¹ of a 3×5 matrix. Falls back to zero (no motion)
/// if the 3×3 system is not invertible, which can only happen with λ = 0 at an exact
/// singularity.
fn damped_pinv(a: &Mat35, lambda: f64) -> Mat53 {
    damped_pinv_with(a, &(a * a.transpose()), lambda)
}

/// [`damped_pinv`] with AAᵀ already computed.
fn damped_pinv_with(a: &Mat35, aat: &Matrix3<f64>, lambda: f64) -> Mat53 {
    let m: Matrix3<f64> = aat + Matrix3::identity() * (lambda * lambda);
    match m.try_inverse() {
        Some(inv) => a.transpose() * inv,
        None => Mat53::zeros(),
    }
}

/// The projector onto the null space of J_p, I − V_r V_rᵀ over the singular directions
/// above rounding. Used where layer 1 is damped: I − J_p⁺_λ J_p is then not a projector,
/// and its leftover on the directions the wrist cannot turn about (κ) is a small singular
/// value of J_ω N that the second layer's pseudo-inverse would invert into joint speeds
/// without bound (an arm whose position joints also turn the tip, such as the SO-100,
/// runs away at its speed limits).
fn null_space_projector(jp: &Mat35) -> Mat55 {
    let svd = jp.transpose().svd(true, false);
    let mut n = Mat55::identity();
    let (Some(u), s) = (svd.u, svd.singular_values) else {
        return n;
    };
    let tol = 1e-12 * s.max().max(f64::MIN_POSITIVE);
    for k in 0..3 {
        if s[k] > tol {
            let col = u.column(k);
            n -= col * col.transpose();
        }
    }
    n
}

/// What both controllers aim at in one period: the task velocities and layer 1's damping.
pub(super) struct Task {
    /// Linear velocity v = v_ff + K_p (p_sd − p), m/s.
    pub v: Vector3<f64>,
    /// Angular velocity ω = ω_ff + K_o log(R_sd R_sᵀ), rad/s.
    pub w: Vector3<f64>,
    /// J_p J_pᵀ.
    pub jjt: Matrix3<f64>,
    /// Layer 1's damping λ₁.
    pub lambda: f64,
    /// √det(J_p J_pᵀ), m³.
    pub manipulability: f64,
}

impl Task {
    pub(super) fn new(
        c: &ControllerConfig,
        kin: &Kinematics,
        p_sd: &Vector3<f64>,
        r_sd: &Rot,
        ff: &Feedforward,
    ) -> Self {
        let pose = &kin.pose;
        let jp: Mat35 = kin.jacobian.fixed_rows::<3>(0).into_owned();
        let v = ff.v + (p_sd - pose.p) * c.k_position;
        // Base-frame orientation error: R_sd = exp(e) R_s.
        let e = so3::log(&(r_sd * pose.r.inverse()));
        let w = ff.w + e * c.k_orientation;
        let jjt: Matrix3<f64> = jp * jp.transpose();
        let det = jjt.determinant().max(0.0);
        let manipulability = det.sqrt();
        let lambda = if manipulability < c.manipulability_threshold {
            let r = manipulability / c.manipulability_threshold;
            c.damping_max * (1.0 - r * r).sqrt()
        } else {
            0.0
        };
        Self {
            v,
            w,
            jjt,
            lambda,
            manipulability,
        }
    }
}

impl Controller {
    /// A controller with the given parameters.
    pub fn new(config: ControllerConfig) -> Self {
        Self { config }
    }

    /// Joint speeds towards (p_sd, R_sd), before limits, from `kin = model.kinematics(q)`
    /// (passed in because the caller usually has it already).
    pub fn joint_velocity(
        &self,
        kin: &Kinematics,
        p_sd: &Vector3<f64>,
        r_sd: &Rot,
        ff: &Feedforward,
    ) -> (Joints, ControllerStatus) {
        let c = &self.config;
        let j: &Jacobian = &kin.jacobian;
        let jp: Mat35 = j.fixed_rows::<3>(0).into_owned();
        let jw: Mat35 = j.fixed_rows::<3>(3).into_owned();
        let Task {
            v,
            w,
            jjt,
            lambda,
            manipulability: manip,
        } = Task::new(c, kin, p_sd, r_sd, ff);
        let jp_pinv = damped_pinv_with(&jp, &jjt, lambda);
        let qd1: Joints = jp_pinv * v;
        let n: Mat55 = if lambda == 0.0 {
            Mat55::identity() - jp_pinv * jp
        } else {
            null_space_projector(&jp)
        };
        let a: Mat35 = jw * n;
        let qd: Joints = qd1 + damped_pinv(&a, c.damping_orientation) * (w - jw * qd1);
        (
            qd,
            ControllerStatus {
                damping: lambda,
                manipulability: manip,
                speed_scale: 1.0,
                at_limit: 0,
                qp_fallback: false,
            },
        )
    }

    /// One control period: move `q` towards (p_sd, R_sd) under the speed and position
    /// limits. Non-finite targets leave `q` unchanged (speed scale 0), so a bad sample
    /// can never poison the state.
    pub fn step(
        &self,
        model: &RobotModel,
        q: &mut Joints,
        p_sd: &Vector3<f64>,
        r_sd: &Rot,
    ) -> ControllerStatus {
        let Ok(kin) = model.kinematics(q) else {
            // Non-finite joints: nothing to move towards.
            return ControllerStatus::default();
        };
        self.step_ff(model, q, &kin, p_sd, r_sd, &Feedforward::default())
    }

    /// [`Controller::step`] with a feed-forward velocity of the target, from a known
    /// `kin = model.kinematics(q)`.
    pub fn step_ff(
        &self,
        model: &RobotModel,
        q: &mut Joints,
        kin: &Kinematics,
        p_sd: &Vector3<f64>,
        r_sd: &Rot,
        ff: &Feedforward,
    ) -> ControllerStatus {
        if self.config.kind == ControllerKind::HierarchicalQp {
            return self.step_qp(model, q, kin, p_sd, r_sd, ff);
        }
        self.step_pinv(model, q, kin, p_sd, r_sd, ff)
    }

    fn step_pinv(
        &self,
        model: &RobotModel,
        q: &mut Joints,
        kin: &Kinematics,
        p_sd: &Vector3<f64>,
        r_sd: &Rot,
        ff: &Feedforward,
    ) -> ControllerStatus {
        let (mut qd, mut status) = self.joint_velocity(kin, p_sd, r_sd, ff);
        if !qd.iter().all(|x| x.is_finite()) {
            status.speed_scale = 0.0;
            return status;
        }
        let (q_min, q_max, qd_max) = (model.q_min(), model.q_max(), model.qd_max());
        let mut ratio: f64 = 1.0;
        for i in 0..N_JOINTS {
            let r = qd[i].abs() / qd_max[i];
            if r > ratio {
                ratio = r;
            }
        }
        if ratio > 1.0 {
            qd /= ratio;
        }
        status.speed_scale = 1.0 / ratio;
        let mut next = *q + qd * self.config.dt;
        for i in 0..N_JOINTS {
            if next[i] < q_min[i] {
                next[i] = q_min[i];
                status.at_limit |= 1 << i;
            } else if next[i] > q_max[i] {
                next[i] = q_max[i];
                status.at_limit |= 1 << i;
            }
        }
        *q = next;
        status
    }

    /// The bounded step ([`super::qp`]): the box keeps q inside its limits, so the clamp
    /// only absorbs rounding. A solver failure runs the pseudo-inverse step instead, so
    /// the arm never stops for it; non-finite input leaves q as it is, as there.
    fn step_qp(
        &self,
        model: &RobotModel,
        q: &mut Joints,
        kin: &Kinematics,
        p_sd: &Vector3<f64>,
        r_sd: &Rot,
        ff: &Feedforward,
    ) -> ControllerStatus {
        let c = &self.config;
        let t = Task::new(c, kin, p_sd, r_sd, ff);
        let (lb, ub) = super::qp::speed_box(model, q, c.dt);
        let mut status = ControllerStatus {
            damping: t.lambda,
            manipulability: t.manipulability,
            speed_scale: 1.0,
            ..ControllerStatus::default()
        };
        let qd = match super::qp::joint_velocity(
            &kin.jacobian,
            &t.v,
            &t.w,
            t.lambda,
            c.damping_orientation,
            &lb,
            &ub,
        ) {
            Ok((qd, _)) => qd,
            Err(super::qp::QpError::NonFinite) => {
                status.speed_scale = 0.0;
                return status;
            }
            Err(_) => {
                let mut s = self.step_pinv(model, q, kin, p_sd, r_sd, ff);
                s.qp_fallback = true;
                return s;
            }
        };
        let mut next = *q + qd * c.dt;
        let (q_min, q_max) = (model.q_min(), model.q_max());
        for i in 0..N_JOINTS {
            // Rounding room at a finite limit; a continuous joint (±∞) never reaches one.
            let tol = |limit: f64| 1e-12 * (1.0 + limit.abs());
            if q_min[i].is_finite() && next[i] <= q_min[i] + tol(q_min[i]) {
                next[i] = next[i].max(q_min[i]);
                status.at_limit |= 1 << i;
            } else if q_max[i].is_finite() && next[i] >= q_max[i] - tol(q_max[i]) {
                next[i] = next[i].min(q_max[i]);
                status.at_limit |= 1 << i;
            }
        }
        *q = next;
        status
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::so3;
    use crate::robot::Configuration;
    use crate::robot::TeleopMan;

    fn run(q0: Joints, p_sd: Vector3<f64>, r_sd: Rot, steps: usize) -> Joints {
        let m = TeleopMan::default();
        let c = Controller::default();
        let mut q = q0;
        for _ in 0..steps {
            c.step(&m.into(), &mut q, &p_sd, &r_sd);
        }
        q
    }

    #[test]
    fn reaches_a_reachable_pose() {
        let m = TeleopMan::default();
        let target_q = Joints::new(0.4, 0.3, 0.2, -0.2, 0.5);
        let t = m.fk(&target_q);
        let q = run(TeleopMan::HOME, t.p, t.r, 2000);
        let s = m.fk(&q);
        assert!((s.p - t.p).norm() < 1e-9, "{}", (s.p - t.p).norm());
        assert!(so3::distance(&s.r, &t.r) < 1e-9);
    }

    #[test]
    fn unreachable_orientation_gives_bounded_error_and_keeps_position() {
        let m = TeleopMan::default();
        // Rotation about the missing DoF κ = x at configuration 1: unreachable.
        let home = m.fk(&TeleopMan::HOME);
        let r_sd = home.r * so3::exp(&Vector3::new(0.6, 0.0, 0.0));
        let q = run(TeleopMan::HOME, home.p, r_sd, 2000);
        assert!(q.iter().all(|x| x.is_finite()));
        let s = m.fk(&q);
        assert!((s.p - home.p).norm() < 1e-9);
        let err = so3::distance(&s.r, &r_sd);
        assert!((err - 0.6).abs() < 1e-6, "{err}");
        // Rotation by π about κ: the log of the error flips sign at the cut, so the
        // commanded ω can reverse from one step to the next. The limits still bound every
        // step: each joint moves at most qd_max·dt per period (uniform speed scaling) and
        // stays inside [q_min, q_max], and the position task (primary) is not disturbed.
        let r_sd = home.r * so3::exp(&Vector3::new(std::f64::consts::PI, 0.0, 0.0));
        let c = Controller::default();
        let q0 = Configuration::Three.joints();
        // Configuration 3 only turns q4 and q5, so its wrist position is home's.
        let p0 = home.p;
        let mut q = q0;
        let mut worst_speed: f64 = 0.0;
        let mut worst_p: f64 = 0.0;
        for _ in 0..500 {
            let before = q;
            c.step(&m.into(), &mut q, &p0, &r_sd);
            assert!(q.iter().all(|x| x.is_finite()));
            for i in 0..N_JOINTS {
                // Relative slack 1e-12 for the rounding of q + qd·dt.
                assert!((q[i] - before[i]).abs() <= m.qd_max[i] * c.config.dt * (1.0 + 1e-12));
                assert!(q[i] >= m.q_min[i] && q[i] <= m.q_max[i]);
                worst_speed =
                    worst_speed.max((q[i] - before[i]).abs() / (m.qd_max[i] * c.config.dt));
            }
            worst_p = worst_p.max((m.fk(&q).p - p0).norm());
        }
        // The flip drives the wrist joints at their speed limit (measured: 1 − 4e-14 of
        // it), so the bound above is what holds them; the wrist position stays put to
        // rounding (measured 3.5e-17 m).
        assert!(
            worst_speed > 0.999,
            "speed limit not reached: {worst_speed}"
        );
        assert!(worst_p < 1e-12, "position moved by {worst_p} m");
    }

    #[test]
    fn out_of_reach_target_is_finite_and_respects_limits() {
        let m = TeleopMan::default();
        // Target far out of reach along x: the portal runs into its limit.
        let q = run(
            TeleopMan::HOME,
            Vector3::new(2.0, 0.0, 0.3),
            Rot::identity(),
            3000,
        );
        assert!(q.iter().all(|x| x.is_finite()));
        for i in 0..N_JOINTS {
            assert!(q[i] >= m.q_min[i] && q[i] <= m.q_max[i]);
        }
        let s = m.fk(&q);
        assert_eq!(s.p.x, m.q_max[0], "{:?}", s.p);
    }

    #[test]
    fn speed_limits_hold() {
        let m = TeleopMan::default();
        let c = Controller::default();
        let mut q = TeleopMan::HOME;
        let r_sd = so3::exp(&Vector3::new(0.0, 2.0, 2.0));
        for _ in 0..100 {
            let q0 = q;
            let st = c.step(&m.into(), &mut q, &Vector3::new(0.3, 0.3, 0.5), &r_sd);
            let qd = (q - q0) / c.config.dt;
            for i in 0..N_JOINTS {
                assert!(qd[i].abs() <= m.qd_max[i] * (1.0 + 1e-12));
            }
            assert!(st.speed_scale <= 1.0);
        }
    }
}
