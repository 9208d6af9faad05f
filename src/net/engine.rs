//! The narrow seam between the network node and "what maps a master sample".
//!
//! The server only sees [`NodeEngine`]: a master sample goes in, the desired slave pose, the
//! slave's pose and the mapping report come out; joint states and re-clutch requests are
//! forwarded. [`SimEngine`] is this module's own minimal engine (a [`Mapper`], eq 30 bias
//! compensation and an ideal simulated slave); [`SessionEngine`] runs one lane of a
//! [`Session`] behind the same trait.
//!
//! Pure: no clocks, no I/O, builds for wasm32.

use nalgebra::Vector3;

use super::protocol::{Header, JointState};
use crate::geometry::mapping::kappa_from_q5;
use crate::geometry::so3;
use crate::geometry::{Axis, BiasCompensation, MapInput, MapOutput, Mapper, Method, Rot};
use crate::robot::Joints;
use crate::session::clock::{StampClock, StepTiming};
use crate::session::{
    KappaMode, MasterSample, Session, SessionConfig, SessionError, SlaveMode, StepRecord,
};

/// One raw master reading as it arrived on the wire: the pose with its message header
/// (the session layer's [`MasterSample`] has a time in seconds instead).
#[derive(Debug, Clone, PartialEq)]
pub struct StampedMasterSample {
    /// The sample's header; every output computed from it carries its stamp.
    pub header: Header,
    /// Raw master position p_m(t).
    pub p_m: Vector3<f64>,
    /// Raw master orientation R_m(t).
    pub r_m: Rot,
}

/// What one engine step produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineOutput {
    /// The mapping result (R_sd, p_sd, θ_min, distance, degeneracy).
    pub map: MapOutput,
    /// The missing DoF κ that was used.
    pub kappa: Axis,
    /// κ was not defined at the slave's configuration (a URDF arm at a singularity): the
    /// last defined one was used.
    pub kappa_singular: bool,
    /// The master position after eq 30 (the raw one when bias compensation is off).
    pub p_m: Vector3<f64>,
    /// The master orientation after eq 30.
    pub r_m: Rot,
    /// The slave's position after the step (simulated, or reported by a real slave).
    pub p_s: Vector3<f64>,
    /// The slave's orientation after the step.
    pub r_s: Rot,
}

/// Why an engine refused a master sample or a joint state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EngineError {
    /// The session refused the step or the joints.
    #[error("{0}")]
    Session(#[from] SessionError),
    /// A session step reported no record for the lane.
    #[error("the session produced no record")]
    NoRecord,
    /// κ is fixed, so joint states have nothing to set.
    #[error("κ is fixed (--kappa); joint states are ignored")]
    KappaFixed,
    /// The joint state lacks the joint κ is taken from (eq 27).
    #[error("joint state has no joint named {joint:?} (names: {names:?})")]
    NoSuchJoint {
        /// The joint κ is taken from.
        joint: String,
        /// The names the joint state has.
        names: Vec<String>,
    },
    /// The joint state does not name all of the slave's joints.
    #[error("the slave's joint state must name all of {expected:?}; missing {missing:?}")]
    MissingJoints {
        /// The slave's joint names.
        expected: Vec<String>,
        /// The ones the joint state lacks.
        missing: Vec<String>,
    },
}

/// Maps master samples for the node. Implementations are pure and deterministic: the same
/// sequence of calls gives the same outputs, so tests can replay a stream offline.
pub trait NodeEngine: Send {
    /// The mapping method in use.
    fn method(&self) -> Method;
    /// Map one master sample and advance the slave; an error leaves the engine as it was.
    fn step(&mut self, sample: &StampedMasterSample) -> Result<EngineOutput, EngineError>;
    /// A joint state from a real slave. Returns what was used, or why it was refused.
    fn joint_states(&mut self, js: &JointState) -> Result<String, EngineError>;
    /// Re-capture the bias offsets of eq 30 at the next master sample.
    fn reclutch(&mut self);
    /// One line describing the engine (for logs and the stats API).
    fn describe(&self) -> String;
    /// The full session record of the last step, for engines that run a [`Session`].
    fn last_record(&self) -> Option<&StepRecord> {
        None
    }
}

/// Where [`SimEngine`] takes κ from.
#[derive(Debug, Clone, PartialEq)]
pub enum SimKappaSource {
    /// A fixed κ (in the frame of R_m, as [`MapInput::kappa`]).
    Fixed(Axis),
    /// eq 27 from the slave's 5th joint: κ = [cos q5, 0, −sin q5]. `q5` is the simulated
    /// value until a joint state with a joint named `joint` arrives.
    FromQ5 {
        /// The joint's name in `sensor_msgs/JointState`.
        joint: String,
        /// Current q5 (rad).
        q5: f64,
    },
}

/// Configuration of [`SimEngine`].
#[derive(Debug, Clone, PartialEq)]
pub struct SimEngineConfig {
    /// Mapping method.
    pub method: Method,
    /// Source of κ.
    pub kappa: SimKappaSource,
    /// Apply eq 30 (captured at the first sample and at each re-clutch).
    pub bias_compensation: bool,
    /// ᵒR_m of eq 30: the master base relative to the operator's base.
    pub o_r_m: Rot,
    /// The simulated slave's initial position p_s0.
    pub p_s0: Vector3<f64>,
    /// The simulated slave's initial orientation R_s0.
    pub r_s0: Rot,
}

impl Default for SimEngineConfig {
    fn default() -> Self {
        Self {
            method: Method::Iom,
            // The paper's Section VI-B setup: q5 held at 0, so κ = x.
            kappa: SimKappaSource::FromQ5 {
                joint: "q5".into(),
                q5: 0.0,
            },
            bias_compensation: true,
            o_r_m: Rot::identity(),
            p_s0: Vector3::zeros(),
            r_s0: Rot::identity(),
        }
    }
}

/// The node's own minimal engine: a stateful [`Mapper`], eq 30 bias compensation and an
/// ideal slave that reaches R_sd and p_sd within one step (so R_s(k) = R_sd(k−1)).
#[derive(Debug, Clone)]
pub struct SimEngine {
    cfg: SimEngineConfig,
    mapper: Mapper,
    p_s: Vector3<f64>,
    r_s: Rot,
    bias: Option<BiasCompensation>,
}

impl SimEngine {
    /// A new engine at the slave's initial pose.
    pub fn new(cfg: SimEngineConfig) -> Self {
        Self {
            mapper: Mapper::new(cfg.method),
            p_s: cfg.p_s0,
            r_s: cfg.r_s0,
            bias: None,
            cfg,
        }
    }

    /// κ in use now.
    pub fn kappa(&self) -> Axis {
        match &self.cfg.kappa {
            SimKappaSource::Fixed(k) => *k,
            SimKappaSource::FromQ5 { q5, .. } => kappa_from_q5(*q5),
        }
    }
}

impl NodeEngine for SimEngine {
    fn method(&self) -> Method {
        self.cfg.method
    }

    fn step(&mut self, sample: &StampedMasterSample) -> Result<EngineOutput, EngineError> {
        let (p_m, r_m) = if self.cfg.bias_compensation {
            let (p_s, r_s, o) = (self.p_s, self.r_s, self.cfg.o_r_m);
            let b = self.bias.get_or_insert_with(|| {
                BiasCompensation::capture(o, sample.p_m, sample.r_m, p_s, r_s)
            });
            b.apply(&sample.p_m, &sample.r_m)
        } else {
            (sample.p_m, sample.r_m)
        };
        let kappa = self.kappa();
        let map = self.mapper.map(&MapInput {
            r_m,
            r_s: self.r_s,
            kappa,
            p_m,
        });
        self.r_s = map.r_sd;
        self.p_s = map.p_sd;
        Ok(EngineOutput {
            map,
            kappa,
            kappa_singular: false,
            p_m,
            r_m,
            p_s: self.p_s,
            r_s: self.r_s,
        })
    }

    fn joint_states(&mut self, js: &JointState) -> Result<String, EngineError> {
        match &mut self.cfg.kappa {
            SimKappaSource::FromQ5 { joint, q5 } => match js.position_of(joint) {
                Some(v) => {
                    *q5 = v;
                    Ok(format!("κ from {joint} = {v} (eq 27)"))
                }
                None => Err(EngineError::NoSuchJoint {
                    joint: joint.clone(),
                    names: js.name.clone(),
                }),
            },
            SimKappaSource::Fixed(_) => Err(EngineError::KappaFixed),
        }
    }

    fn reclutch(&mut self) {
        self.bias = None;
        self.mapper.reset();
    }

    fn describe(&self) -> String {
        let k = match &self.cfg.kappa {
            SimKappaSource::Fixed(k) => format!("fixed κ {:?}", k.into_inner().as_slice()),
            SimKappaSource::FromQ5 { joint, q5 } => format!("κ from {joint} (eq 27), q5 = {q5}"),
        };
        format!(
            "simulated ideal slave, method {}, {k}, bias compensation {}",
            self.cfg.method,
            if self.cfg.bias_compensation {
                "on"
            } else {
                "off"
            }
        )
    }
}

/// The session engine behind the node's seam: one lane of a
/// [`Session`] — eq 30, the mapping, the Teleop-Man two-layer controller and FK. A joint
/// state naming all five joints switches the lane to measured mode: the real slave's
/// joints then replace the simulated ones.
///
/// Each sample integrates the real Δt since the previous one, from the header stamps
/// ([`StampClock`]; capped), so that replaying a recording of the node's input through
/// a `SessionEngine` built the same way gives bit-identical outputs.
#[derive(Debug, Clone)]
pub struct SessionEngine {
    session: Session,
    joint_names: [String; 5],
    measured: bool,
    clock: StampClock,
}

impl SessionEngine {
    /// A one-lane session for `method`, the slave starting at `q0`.
    pub fn new(
        cfg: SessionConfig,
        method: Method,
        q0: Joints,
        joint_names: [String; 5],
    ) -> Result<Self, SessionError> {
        let nominal = cfg.controller.dt;
        let timing = StepTiming {
            nominal_dt_s: nominal,
            dt_max_s: StepTiming::default().dt_max_s.max(nominal),
            ..StepTiming::default()
        };
        Ok(Self {
            session: Session::new(cfg, &[method], q0)?,
            joint_names,
            measured: false,
            clock: StampClock::new(timing),
        })
    }

    /// The same engine with another stamp-to-Δt rule (the node passes its stale timeout).
    pub fn with_timing(mut self, timing: StepTiming) -> Self {
        self.clock = StampClock::new(timing);
        self
    }

    /// The stamp-to-Δt rule in use.
    pub fn timing(&self) -> &StepTiming {
        self.clock.timing()
    }

    /// The default joint names `q1` … `q5`.
    pub fn default_joint_names() -> [String; 5] {
        ["q1", "q2", "q3", "q4", "q5"].map(String::from)
    }

    /// The session (read-only), e.g. to replay a stream offline in a test.
    pub fn session(&self) -> &Session {
        &self.session
    }
}

impl NodeEngine for SessionEngine {
    fn method(&self) -> Method {
        self.session
            .lanes()
            .first()
            .map_or(Method::Iom, |l| l.method())
    }

    fn step(&mut self, master: &StampedMasterSample) -> Result<EngineOutput, EngineError> {
        let before = self.session.slave_pose(0)?;
        let t = master.header.stamp.sec as f64 + f64::from(master.header.stamp.nanosec) * 1e-9;
        let sample = MasterSample {
            t,
            p: master.p_m,
            r: master.r_m,
        };
        let tick = self.clock.tick(master.header.stamp.as_signed_nanos());
        let mut rec: Option<StepRecord> = None;
        self.session
            .step_dt_with(&sample, tick.dt_s, &mut |_lane: usize, r: &StepRecord| {
                rec = Some(*r)
            })?;
        let rec = rec.ok_or(EngineError::NoRecord)?;
        // d∠(R_s, R_sd) with the R_s the mapping saw (before the controller moved).
        let distance = so3::distance(&before.r, &rec.r_sd);
        let iom = matches!(self.method(), Method::Iom | Method::IomPaper);
        Ok(EngineOutput {
            map: MapOutput {
                r_sd: rec.r_sd,
                p_sd: rec.p_sd,
                theta_min: rec.theta_min,
                distance,
                degenerate_margin: iom.then_some(std::f64::consts::PI - distance),
                status: rec.status,
            },
            kappa: rec.kappa,
            kappa_singular: rec.kappa_singular,
            p_m: rec.p_m,
            r_m: rec.r_m,
            p_s: rec.p_s,
            r_s: rec.r_s,
        })
    }

    fn joint_states(&mut self, js: &JointState) -> Result<String, EngineError> {
        let mut q = Joints::zeros();
        let mut missing = Vec::new();
        for (i, n) in self.joint_names.iter().enumerate() {
            match js.position_of(n) {
                Some(v) => q[i] = v,
                None => missing.push(n.clone()),
            }
        }
        if !missing.is_empty() {
            return Err(EngineError::MissingJoints {
                expected: self.joint_names.to_vec(),
                missing,
            });
        }
        self.session.set_joints(0, q)?;
        if !self.measured {
            self.session.set_mode(0, SlaveMode::Measured)?;
            self.measured = true;
        }
        Ok("measured joints replace the simulated slave".into())
    }

    fn reclutch(&mut self) {
        self.session.reclutch();
    }

    fn last_record(&self) -> Option<&StepRecord> {
        self.session.lanes().first().and_then(|l| l.last())
    }

    fn describe(&self) -> String {
        let k = match self.session.config().kappa {
            KappaMode::FromJoints => "κ from q5 (eq 27)".to_string(),
            KappaMode::Fixed(k) => format!("fixed κ {:?}", k.into_inner().as_slice()),
        };
        format!(
            "session engine (Teleop-Man, two-layer controller), method {}, {k}, slave {}",
            self.method(),
            if self.measured {
                "measured"
            } else {
                "simulated"
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mapping::map;
    use crate::geometry::{FopOptions, MapInput};
    use crate::robot::TeleopMan;

    fn sample(rotation_vector: [f64; 3], position: [f64; 3]) -> StampedMasterSample {
        StampedMasterSample {
            header: Header::default(),
            p_m: Vector3::from(position),
            r_m: so3::exp(&Vector3::from(rotation_vector)),
        }
    }

    #[test]
    fn first_sample_maps_to_initial_slave_pose() {
        let r_s0 = so3::exp(&Vector3::new(0.1, 0.2, 0.3));
        let mut e = SimEngine::new(SimEngineConfig {
            r_s0,
            p_s0: Vector3::new(1.0, 0.0, 0.0),
            ..Default::default()
        });
        let out = e.step(&sample([0.5, -0.4, 1.0], [3.0, 2.0, 1.0])).unwrap();
        assert!(so3::distance(&out.map.r_sd, &r_s0) < 1e-12);
        assert!((out.map.p_sd - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn without_bias_matches_core_map_and_slave_follows() {
        let mut e = SimEngine::new(SimEngineConfig {
            bias_compensation: false,
            ..Default::default()
        });
        let mut r_s = Rot::identity();
        let mut prev = None;
        for k in 0..50 {
            let t = k as f64 * 0.05;
            let s = sample([t.sin(), 0.5 * t.cos(), 0.2 * t], [t, 0.0, 0.0]);
            let out = e.step(&s).unwrap();
            let kappa = kappa_from_q5(0.0);
            let exp = map(
                Method::Iom,
                &MapInput {
                    r_m: s.r_m,
                    r_s,
                    kappa,
                    p_m: s.p_m,
                },
                &FopOptions::default(),
                prev,
            );
            prev = exp.theta_min;
            assert!(so3::distance(&out.map.r_sd, &exp.r_sd) < 1e-12, "step {k}");
            r_s = exp.r_sd;
            assert_eq!(out.r_s, r_s);
        }
    }

    #[test]
    fn joint_states_set_kappa_and_reclutch_recaptures() {
        let mut e = SimEngine::new(SimEngineConfig::default());
        let js = JointState {
            name: vec!["q4".into(), "q5".into()],
            position: vec![0.0, std::f64::consts::FRAC_PI_2],
            ..Default::default()
        };
        assert!(e.joint_states(&js).is_ok());
        assert!((e.kappa().into_inner() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
        let other = JointState {
            name: vec!["a".into()],
            position: vec![1.0],
            ..Default::default()
        };
        assert!(e.joint_states(&other).is_err());

        let first = e.step(&sample([0.3, 0.0, 0.0], [0.0; 3])).unwrap();
        let moved = e.step(&sample([0.3, 0.9, 0.0], [0.5, 0.0, 0.0])).unwrap();
        assert!(so3::distance(&moved.r_s, &first.r_s) > 0.1);
        // After a re-clutch the next sample maps to where the slave is now.
        e.reclutch();
        let r_now = moved.r_s;
        let again = e.step(&sample([-1.0, 0.2, 0.4], [9.0, 9.0, 9.0])).unwrap();
        assert!(so3::distance(&again.map.r_sd, &r_now) < 1e-12);
        assert!((again.map.p_sd - moved.p_s).norm() < 1e-12);
    }

    #[test]
    fn session_engine_matches_an_offline_session() {
        let names = SessionEngine::default_joint_names();
        let mut e = SessionEngine::new(
            SessionConfig::default(),
            Method::Iom,
            TeleopMan::HOME,
            names,
        )
        .unwrap();
        let mut offline =
            Session::new(SessionConfig::default(), &[Method::Iom], TeleopMan::HOME).unwrap();
        let script = crate::session::script::free_motion();
        for k in 0..200 {
            let t = k as f64 * 1e-3;
            let m = script.sample(t);
            let s = StampedMasterSample {
                header: Header {
                    seq: Some(k),
                    stamp: crate::net::protocol::Stamp::from_nanos(k as u128 * 1_000_000),
                    frame_id: String::new(),
                },
                p_m: m.p,
                r_m: m.r,
            };
            let out = e.step(&s).unwrap();
            let mut rec = None;
            offline
                .step_with(&m, &mut |_: usize, r: &StepRecord| rec = Some(*r))
                .unwrap();
            let rec = rec.unwrap();
            assert!(so3::distance(&out.map.r_sd, &rec.r_sd) < 1e-12);
            assert!((out.map.p_sd - rec.p_sd).norm() < 1e-12);
            assert!(so3::distance(&out.r_s, &rec.r_s) < 1e-12);
        }
        // Measured joints switch the lane to the real slave.
        let js = JointState {
            name: SessionEngine::default_joint_names().to_vec(),
            position: TeleopMan::HOME.iter().copied().collect(),
            ..Default::default()
        };
        assert!(e.joint_states(&js).is_ok());
        assert!(e.describe().contains("measured"));
        let partial = JointState {
            name: vec!["q5".into()],
            position: vec![0.1],
            ..Default::default()
        };
        let err = e.joint_states(&partial).unwrap_err();
        assert!(matches!(err, EngineError::MissingJoints { .. }));
        assert!(err.to_string().contains("missing"));
    }

    #[test]
    fn a_measured_arm_at_a_singularity_is_reported_in_the_mapping() {
        // An elbow arm with a yaw–pitch wrist: stretched (elbow 0) J_p loses rank.
        let urdf = r#"<robot name="elbow"><link name="b"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/><link name="t"/>
<joint name="a" type="revolute"><parent link="b"/><child link="l1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2"/></joint>
<joint name="s" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" velocity="2"/></joint>
<joint name="e" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="0.5" velocity="2"/></joint>
<joint name="y" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="3"/></joint>
<joint name="p" type="revolute"><parent link="l4"/><child link="t"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="3"/></joint></robot>"#;
        let chain = crate::robot::urdf::chain_from_urdf(urdf, &Default::default()).unwrap();
        let model: crate::robot::RobotModel = crate::robot::UrdfArm::new(chain, "elbow").into();
        let names = model.joint_names();
        let cfg = SessionConfig {
            model: model.clone(),
            ..SessionConfig::default()
        };
        let mut e = SessionEngine::new(cfg, Method::Iom, model.home(), names.clone()).unwrap();
        let pose = model.fk(&model.home()).unwrap();
        let sample = |k: u64| StampedMasterSample {
            header: Header {
                seq: Some(k as u32),
                stamp: crate::net::protocol::Stamp::from_nanos(k as u128 * 1_000_000),
                frame_id: String::new(),
            },
            p_m: pose.p,
            r_m: pose.r,
        };
        assert!(!e.step(&sample(1)).unwrap().kappa_singular);
        let mut q = model.home();
        q[2] = 0.0;
        e.joint_states(&JointState {
            name: names.to_vec(),
            position: q.iter().copied().collect(),
            ..Default::default()
        })
        .unwrap();
        let out = e.step(&sample(2)).unwrap();
        assert!(out.kappa_singular);
        assert!(out.map.r_sd.coords.iter().all(|x| x.is_finite()));
    }
}
