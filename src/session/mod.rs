//! The real-time session engine: master sample → bias compensation (eq 30) → mapping
//! (eq 28–29 / DMM / EPDM eq 32) → slave controller → new q, R_s, κ — for several
//! mapping methods side by side on identical master input, each with its own slave.
//!
//! Pure and deterministic: no I/O, no clock (time comes in with the samples), no
//! allocation per step (lanes are allocated once in [`Session::new`]; records go to a
//! caller-provided [`StepSink`]). The same input gives bit-identical output.
//!
//! # Driving it
//! - A simulation or the GUI: build samples from a [`script::Script`] (seekable, a pure
//!   function of t) or from the user, call [`Session::step`] once per control period
//!   (1 kHz by default), as many times per frame as the simulated time needs
//!   ([`driver::Sim`] does this in simulated time). Pausing is simply not stepping.
//!   Joint sliders: [`Session::set_joints`] then [`Session::reclutch`] so the master's
//!   current pose maps to the new slave pose.
//! - A network node: feed live samples one at a time; with a real robot, put the lane in
//!   [`SlaveMode::Measured`] and call [`Session::set_joints`] with each measurement: the
//!   controller's output is then only reported as [`StepRecord::q_cmd`], not integrated.
//!
//! Time: [`Session::step`] is one control period of `controller.dt`, whatever the samples'
//! timestamps say (`MasterSample::t` is only recorded): the simulator and the scripted runs
//! step at the control rate. Live and recorded input comes at its own, uneven rate:
//! [`clock::StampClock`] turns the samples' stamps into the Δt that
//! [`Session::step_dt_with`] integrates (capped, with gaps reported), so that a live node
//! and a replay of its recording step identically.
//!
//! # Step order (one lane)
//! 1. On the first sample, and after [`Session::reclutch`], capture the offsets of eq 30
//!    from the raw master reading and the lane's current slave pose.
//! 2. (p_m, R_m) = eq 30 applied to the raw reading (p_m(t), R_m(t)).
//! 3. κ: the wrist-frame κ of the slave's current configuration (eq 27 for the
//!    Teleop-Man, the Jacobian's missing direction for a URDF arm; where that is not
//!    defined, the lane's last κ, flagged in [`StepRecord::kappa_singular`]), or a fixed κ
//!    ([`KappaMode::Fixed`], Section VI-B sets κ = x).
//! 4. (p_sd, R_sd) from the lane's [`Mapper`] with R_s = the slave's current orientation.
//!    κ is right-multiplied (γ(θ) = R_m exp(θκ)), so it is passed in the wrist frame.
//! 5. One controller period towards (p_sd, R_sd) → new q, then R_s = FK(q).

pub mod clock;
pub mod driver;
pub mod history;
pub mod script;
pub mod tuning;

use nalgebra::Vector3;

use crate::geometry::mapping::scaled_kappa;
use crate::geometry::so3::{self, RotVec};
use crate::geometry::{
    Axis, BiasCompensation, Degeneracy, FopOptions, MapInput, Mapper, Method, Rot,
};
use crate::robot::chain::KinematicsError;
use crate::robot::{
    Controller, ControllerConfig, ControllerStatus, Feedforward, Joints, Kinematics, Pose,
    RobotModel,
};

/// Errors of the session API (bad input never panics).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SessionError {
    /// A master sample had a NaN or infinite component.
    #[error("master sample at t = {t} has a non-finite component")]
    NonFiniteSample {
        /// The sample's time (may itself be the non-finite value).
        t: f64,
    },
    /// A joint vector had a NaN or infinite component.
    #[error("joint vector has a non-finite component: {0:?}")]
    NonFiniteJoints([f64; 5]),
    /// No lane with this index.
    #[error("no lane {index} (the session has {lanes})")]
    NoSuchLane {
        /// Requested index.
        index: usize,
        /// Number of lanes.
        lanes: usize,
    },
    /// A session needs at least one method.
    #[error("a session needs at least one mapping method")]
    NoLanes,
    /// A configuration value was out of range.
    #[error("invalid configuration: {0}")]
    InvalidConfig(&'static str),
    /// The robot model's kinematics are not defined at the given joints (a URDF arm
    /// whose pose overflows).
    #[error("robot kinematics: {0}")]
    Kinematics(#[from] KinematicsError),
}

/// A raw master reading (p_m(t), R_m(t)) in the master's base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterSample {
    /// Time, s.
    pub t: f64,
    /// Position p_m(t), m.
    pub p: Vector3<f64>,
    /// Orientation R_m(t).
    pub r: Rot,
}

impl MasterSample {
    /// A sample from plain numbers: position and a Hamilton quaternion [w, x, y, z]
    /// (validated as in [`so3::rot_from_wxyz`]).
    pub fn from_parts(t: f64, p: [f64; 3], wxyz: [f64; 4]) -> Result<Self, SessionError> {
        let bad = || SessionError::NonFiniteSample { t };
        if !t.is_finite() || !p.iter().all(|x| x.is_finite()) {
            return Err(bad());
        }
        let r = so3::rot_from_wxyz("master orientation", wxyz).map_err(|_| bad())?;
        Ok(Self {
            t,
            p: Vector3::from(p),
            r,
        })
    }

    fn is_finite(&self) -> bool {
        self.t.is_finite()
            && self.p.iter().all(|x| x.is_finite())
            && self.r.coords.iter().all(|x| x.is_finite())
    }
}

/// Where the mapping's κ comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum KappaMode {
    /// κ of the slave's current configuration (eq 27, from q5).
    FromJoints,
    /// A fixed wrist-frame κ, as in Section VI-B where κ "is set to be the x-axis" while
    /// the operator tries to keep q5 at 0. The slave keeps all 5 joints (the physics is
    /// not changed): if q5 moves off 0, R_sd is slightly unreachable and the tracking
    /// error shows it.
    Fixed(Axis),
}

/// Whether a lane's joints are simulated or measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SlaveMode {
    /// q integrates the controller's output every step.
    #[default]
    Simulated,
    /// q is set from outside ([`Session::set_joints`]); the controller's output is only
    /// reported as [`StepRecord::q_cmd`].
    Measured,
}

/// Session parameters (shared by all lanes).
#[derive(Debug, Clone, PartialEq)]
pub struct SessionConfig {
    /// The slave model.
    pub model: RobotModel,
    /// The slave controller (its `dt` is the session's step).
    pub controller: ControllerConfig,
    /// Degeneracy thresholds of the IOM mapping.
    pub fop: FopOptions,
    /// Where κ comes from.
    pub kappa: KappaMode,
    /// ᵒR_m of eq 30: the master's base frame relative to the operator's.
    pub o_r_m: Rot,
    /// Feed the target's velocity (estimated from the previous step's target) forward to
    /// the controller, so tracking is not dominated by the feedback lag. The estimate is
    /// dropped (zero) on the step after a clutch, [`Session::set_joints`] or a method
    /// change, where the target jumps.
    pub feedforward: bool,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            model: RobotModel::default(),
            controller: ControllerConfig::default(),
            fop: FopOptions::default(),
            kappa: KappaMode::FromJoints,
            o_r_m: Rot::identity(),
            feedforward: true,
        }
    }
}

/// Everything one lane did in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    /// Sample time, s.
    pub t: f64,
    /// Master position after eq 30.
    pub p_m: Vector3<f64>,
    /// Master orientation after eq 30.
    pub r_m: Rot,
    /// Desired slave position (eq 28).
    pub p_sd: Vector3<f64>,
    /// Desired slave orientation (the mapping's output).
    pub r_sd: Rot,
    /// Slave position after the controller step.
    pub p_s: Vector3<f64>,
    /// Slave orientation after the controller step.
    pub r_s: Rot,
    /// Joints after the step (the measured ones in [`SlaveMode::Measured`]).
    pub q: Joints,
    /// The controller's commanded joints (= `q` when simulated).
    pub q_cmd: Joints,
    /// The wrist-frame κ the mapping used this step.
    pub kappa: Axis,
    /// κ was not defined at the slave's configuration (a URDF arm at a singularity), so
    /// the lane's last κ was used.
    pub kappa_singular: bool,
    /// θ_min (IOM), 0 (DMM), `None` (EPDM).
    pub theta_min: Option<f64>,
    /// Degeneracy of the IOM foot of perpendicular (Regular for the other methods).
    pub status: Degeneracy,
    /// π − d∠(R_s, R⊥): the angle from R_mᵀR_s to IOM's degenerate set (see
    /// [`crate::geometry::fop`]), with the R_s the mapping saw; `None` for DMM and EPDM.
    pub degenerate_margin: Option<f64>,
    /// Tracking error log(R_sᵀR_sd), wrist frame.
    pub e_track: RotVec,
    /// What the mapping discarded, log(R_mᵀR_sd), wrist frame.
    pub e_bias: RotVec,
    /// κ̄ of eq 31.
    pub kappa_bar: Vector3<f64>,
    /// What the controller did.
    pub controller: ControllerStatus,
}

impl StepRecord {
    /// ‖log(R_sᵀR_sd)‖.
    pub fn tracking_error(&self) -> f64 {
        self.e_track.norm()
    }

    /// The orientation error between master and slave, log(R_mᵀR_s) (wrist frame; the
    /// quantity of Fig. 6).
    pub fn e_master_slave(&self) -> RotVec {
        so3::log(&so3::between(&self.r_m, &self.r_s))
    }

    /// Angle between log(R_mᵀR_sd) and the line ±κ, or `None` when ‖log(R_mᵀR_sd)‖ ≤ 1e-6
    /// (nothing discarded: no direction to compare).
    pub fn kappa_misalignment(&self) -> Option<f64> {
        let n = self.e_bias.norm();
        if n <= 1e-6 {
            return None;
        }
        let c = self.e_bias.cross(&self.kappa).norm();
        let d = self.e_bias.dot(&self.kappa).abs();
        Some(c.atan2(d))
    }
}

/// Where records go. Called once per lane per step, in lane order.
pub trait StepSink {
    /// Take one record.
    fn record(&mut self, lane: usize, record: &StepRecord);
}

/// Discards records.
impl StepSink for () {
    fn record(&mut self, _lane: usize, _record: &StepRecord) {}
}

impl<F: FnMut(usize, &StepRecord)> StepSink for F {
    fn record(&mut self, lane: usize, record: &StepRecord) {
        self(lane, record)
    }
}

/// A preallocated recording: one buffer per lane with a fixed capacity. Once a buffer is
/// full further records are counted in [`RecordBuffer::dropped`] and not stored, so recording
/// never allocates after construction.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordBuffer {
    lanes: Vec<Vec<StepRecord>>,
    capacity: usize,
    /// Records that did not fit.
    pub dropped: usize,
}

impl RecordBuffer {
    /// Room for `capacity` steps of each of `lanes` lanes.
    pub fn new(lanes: usize, capacity: usize) -> Self {
        Self {
            lanes: (0..lanes).map(|_| Vec::with_capacity(capacity)).collect(),
            capacity,
            dropped: 0,
        }
    }

    /// The records of one lane.
    pub fn lane(&self, lane: usize) -> &[StepRecord] {
        self.lanes.get(lane).map(|v| v.as_slice()).unwrap_or(&[])
    }

    /// Number of lanes.
    pub fn lanes(&self) -> usize {
        self.lanes.len()
    }

    /// Forget all records (keeps the memory).
    pub fn clear(&mut self) {
        for l in &mut self.lanes {
            l.clear();
        }
        self.dropped = 0;
    }
}

impl StepSink for RecordBuffer {
    fn record(&mut self, lane: usize, record: &StepRecord) {
        match self.lanes.get_mut(lane) {
            Some(v) if v.len() < self.capacity => v.push(*record),
            _ => self.dropped += 1,
        }
    }
}

/// One mapping method with its own simulated slave.
#[derive(Debug, Clone, PartialEq)]
pub struct Lane {
    mapper: Mapper,
    q: Joints,
    /// Pose and Jacobian of `q`, kept in step with it (one kinematics pass per step).
    kin: Kinematics,
    /// The last κ that was defined at this lane's configuration (held through
    /// singularities).
    kappa: Axis,
    mode: SlaveMode,
    bias: BiasCompensation,
    last: Option<StepRecord>,
    /// The previous step's target, for the feed-forward estimate.
    prev_target: Option<(Vector3<f64>, Rot)>,
}

impl Lane {
    /// The mapping method.
    pub fn method(&self) -> Method {
        self.mapper.method
    }

    /// The slave's current joints.
    pub fn joints(&self) -> Joints {
        self.q
    }

    /// The slave's current wrist pose (FK of [`Lane::joints`]).
    pub fn pose(&self) -> Pose {
        self.kin.pose
    }

    /// Simulated or measured joints.
    pub fn mode(&self) -> SlaveMode {
        self.mode
    }

    /// The offsets of eq 30 in use.
    pub fn bias(&self) -> &BiasCompensation {
        &self.bias
    }

    /// The record of the last step, if any since construction or the last reset.
    pub fn last(&self) -> Option<&StepRecord> {
        self.last.as_ref()
    }
}

/// The session: the lanes, the clutch, the configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Session {
    config: SessionConfig,
    controller: Controller,
    lanes: Vec<Lane>,
    clutch_pending: bool,
    steps: u64,
}

/// κ at a lane's starting joints, or x where it is not defined there (a URDF arm
/// started at a singularity; the steps say so until κ is defined).
fn initial_kappa(model: &RobotModel, q: &Joints, kin: &Kinematics) -> Axis {
    model
        .kappa_at(q, kin)
        .unwrap_or_else(|_| Axis::new_unchecked(Vector3::x()))
}

fn check_joints(q: &Joints) -> Result<(), SessionError> {
    if q.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(SessionError::NonFiniteJoints([
            q[0], q[1], q[2], q[3], q[4],
        ]))
    }
}

impl Session {
    /// A session with one lane per method, every slave starting at `q0` (clamped into the
    /// joint limits). The first sample clutches.
    pub fn new(
        config: SessionConfig,
        methods: &[Method],
        q0: Joints,
    ) -> Result<Self, SessionError> {
        if methods.is_empty() {
            return Err(SessionError::NoLanes);
        }
        let dt = config.controller.dt;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(SessionError::InvalidConfig("controller dt must be > 0"));
        }
        check_joints(&q0)?;
        let q0 = config.model.clamp(&q0);
        let kin0 = config.model.kinematics(&q0)?;
        let kappa0 = initial_kappa(&config.model, &q0, &kin0);
        let lanes = methods
            .iter()
            .map(|&m| {
                let mut mapper = Mapper::new(m);
                mapper.opts = config.fop;
                Lane {
                    mapper,
                    q: q0,
                    kin: kin0,
                    kappa: kappa0,
                    mode: SlaveMode::Simulated,
                    bias: BiasCompensation::default(),
                    last: None,
                    prev_target: None,
                }
            })
            .collect();
        Ok(Self {
            controller: Controller::new(config.controller),
            config,
            lanes,
            clutch_pending: true,
            steps: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SessionConfig {
        &self.config
    }

    /// The lanes, in the order of the methods given to [`Session::new`].
    pub fn lanes(&self) -> &[Lane] {
        &self.lanes
    }

    /// Steps taken since construction or [`Session::reset`].
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The slave pose of a lane (FK of its current joints).
    pub fn slave_pose(&self, lane: usize) -> Result<Pose, SessionError> {
        Ok(self.lane(lane)?.kin.pose)
    }

    fn lane(&self, index: usize) -> Result<&Lane, SessionError> {
        self.lanes.get(index).ok_or(SessionError::NoSuchLane {
            index,
            lanes: self.lanes.len(),
        })
    }

    fn lane_mut(&mut self, index: usize) -> Result<&mut Lane, SessionError> {
        let lanes = self.lanes.len();
        self.lanes
            .get_mut(index)
            .ok_or(SessionError::NoSuchLane { index, lanes })
    }

    /// Re-capture the offsets of eq 30 on the next sample (for every lane, each with its
    /// own slave pose). Also forgets IOM's previous θ, which belongs to the old offsets.
    pub fn reclutch(&mut self) {
        self.clutch_pending = true;
    }

    /// Place a lane's slave (joint sliders, or a measurement in [`SlaveMode::Measured`]).
    /// Clamped into the joint limits.
    pub fn set_joints(&mut self, lane: usize, q: Joints) -> Result<(), SessionError> {
        check_joints(&q)?;
        let q = self.config.model.clamp(&q);
        let kin = self.config.model.kinematics(&q)?;
        let kappa = self.config.model.kappa_at(&q, &kin).ok();
        let l = self.lane_mut(lane)?;
        if l.mode == SlaveMode::Simulated {
            // Placing a simulated slave is a jump: no velocity to feed forward across it.
            l.prev_target = None;
        }
        l.q = q;
        l.kin = kin;
        if let Some(k) = kappa {
            l.kappa = k;
        }
        Ok(())
    }

    /// Simulated or measured joints for a lane.
    pub fn set_mode(&mut self, lane: usize, mode: SlaveMode) -> Result<(), SessionError> {
        self.lane_mut(lane)?.mode = mode;
        Ok(())
    }

    /// Change a lane's mapping method (takes effect on the next step).
    pub fn set_method(&mut self, lane: usize, method: Method) -> Result<(), SessionError> {
        let opts = self.config.fop;
        let l = self.lane_mut(lane)?;
        l.mapper = Mapper::new(method);
        l.mapper.opts = opts;
        l.prev_target = None;
        Ok(())
    }

    /// Change the controller's parameters (gains, damping, dt; takes effect on the next
    /// step).
    pub fn set_controller(&mut self, config: ControllerConfig) -> Result<(), SessionError> {
        if !(config.dt.is_finite() && config.dt > 0.0) {
            return Err(SessionError::InvalidConfig("controller dt must be > 0"));
        }
        self.config.controller = config;
        self.controller = Controller::new(config);
        Ok(())
    }

    /// Change where κ comes from (takes effect on the next step).
    pub fn set_kappa_mode(&mut self, kappa: KappaMode) {
        self.config.kappa = kappa;
    }

    /// Put every slave at `q0`, forget the records and clutch on the next sample: the
    /// state right after [`Session::new`] (for seeking a script: reset, then step to t).
    pub fn reset(&mut self, q0: Joints) -> Result<(), SessionError> {
        check_joints(&q0)?;
        let q0 = self.config.model.clamp(&q0);
        let kin0 = self.config.model.kinematics(&q0)?;
        let kappa0 = initial_kappa(&self.config.model, &q0, &kin0);
        for l in &mut self.lanes {
            l.q = q0;
            l.kin = kin0;
            l.kappa = kappa0;
            l.mapper.reset();
            l.bias = BiasCompensation::default();
            l.last = None;
            l.prev_target = None;
        }
        self.clutch_pending = true;
        self.steps = 0;
        Ok(())
    }

    /// One step, records discarded (read them with [`Lane::last`]).
    pub fn step(&mut self, sample: &MasterSample) -> Result<(), SessionError> {
        self.step_with(sample, &mut ())
    }

    /// One step of every lane on the same master sample; each lane's record goes to `sink`.
    /// A non-finite sample is refused and changes nothing.
    pub fn step_with<S: StepSink>(
        &mut self,
        sample: &MasterSample,
        sink: &mut S,
    ) -> Result<(), SessionError> {
        let dt_s = self.controller.config.dt;
        self.step_dt_with(sample, dt_s, sink)
    }

    /// One step of every lane that integrates `dt_s` instead of the controller's period
    /// (the feed-forward velocity is estimated over it too): live and recorded input, whose
    /// Δt comes from the stamps ([`clock::StampClock`]). `dt_s` must be finite and > 0.
    pub fn step_dt_with<S: StepSink>(
        &mut self,
        sample: &MasterSample,
        dt_s: f64,
        sink: &mut S,
    ) -> Result<(), SessionError> {
        if !sample.is_finite() {
            return Err(SessionError::NonFiniteSample { t: sample.t });
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(SessionError::InvalidConfig(
                "step dt must be finite and > 0",
            ));
        }
        let mut controller = self.controller;
        controller.config.dt = dt_s;
        let clutch = self.clutch_pending;
        self.clutch_pending = false;
        let model = &self.config.model;
        for (i, lane) in self.lanes.iter_mut().enumerate() {
            let kin = lane.kin;
            let pose = kin.pose;
            if clutch {
                lane.bias = BiasCompensation::capture(
                    self.config.o_r_m,
                    sample.p,
                    sample.r,
                    pose.p,
                    pose.r,
                );
                lane.mapper.reset();
                lane.prev_target = None;
            }
            let (p_m, r_m) = lane.bias.apply(&sample.p, &sample.r);
            let (kappa, kappa_singular) = match self.config.kappa {
                KappaMode::FromJoints => match model.kappa_at(&lane.q, &kin) {
                    Ok(k) => {
                        lane.kappa = k;
                        (k, false)
                    }
                    Err(_) => (lane.kappa, true),
                },
                KappaMode::Fixed(k) => (k, false),
            };
            let out = lane.mapper.map(&MapInput {
                r_m,
                r_s: pose.r,
                kappa,
                p_m,
            });
            let ff = match lane.prev_target {
                Some((p0, r0)) if self.config.feedforward => {
                    Feedforward::between(&p0, &r0, &out.p_sd, &out.r_sd, dt_s)
                }
                _ => Feedforward::default(),
            };
            lane.prev_target = Some((out.p_sd, out.r_sd));
            let mut q_cmd = lane.q;
            let mut cs = controller.step_ff(model, &mut q_cmd, &kin, &out.p_sd, &out.r_sd, &ff);
            if lane.mode == SlaveMode::Simulated {
                match model.kinematics(&q_cmd) {
                    Ok(k) => {
                        lane.q = q_cmd;
                        lane.kin = k;
                    }
                    Err(_) => {
                        // A pose that overflows is not a place to move to: hold.
                        q_cmd = lane.q;
                        cs.speed_scale = 0.0;
                    }
                }
            }
            let after = lane.kin.pose;
            let rec = StepRecord {
                t: sample.t,
                p_m,
                r_m,
                p_sd: out.p_sd,
                r_sd: out.r_sd,
                p_s: after.p,
                r_s: after.r,
                q: lane.q,
                q_cmd,
                kappa,
                kappa_singular,
                theta_min: out.theta_min,
                status: out.status,
                degenerate_margin: out.degenerate_margin,
                e_track: so3::log(&so3::between(&after.r, &out.r_sd)),
                e_bias: so3::log(&so3::between(&r_m, &out.r_sd)),
                kappa_bar: scaled_kappa(&r_m, &out.r_sd, &kappa),
                controller: cs,
            };
            lane.last = Some(rec);
            sink.record(i, &rec);
        }
        self.steps += 1;
        Ok(())
    }
}
