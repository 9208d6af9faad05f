//! The node's logic without sockets: which topics exist, how a master sample becomes an
//! output set (R_sd, the slave pose, the mapping report), and the stale-input rule.
//!
//! Pure: time comes in as nanoseconds from the caller's monotonic clock, so the stale
//! rule is unit-tested without sleeping and the module builds for wasm32.

use nalgebra::Vector3;

use super::engine::{EngineError, EngineOutput, NodeEngine, StampedMasterSample};
use super::names::topics;
use super::protocol::{
    Flavour, Header, JointState, Mapping, MsgKind, mapping_frame, pose_stamped_frame,
};
use crate::geometry::{Axis, Method, Rot};

/// Topic names of the node (all configurable; the defaults are in [`topics`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// In: the master's pose (PoseStamped).
    pub master_pose: String,
    /// In: a real slave's joints (JointState).
    pub slave_joint_states: String,
    /// In: re-clutch (Empty).
    pub reclutch: String,
    /// Out: R_sd and p_sd (PoseStamped).
    pub slave_pose_desired: String,
    /// Out: the slave's pose (PoseStamped).
    pub slave_pose: String,
    /// Out: the mapping report (`iom_viz/Mapping`).
    pub mapping: String,
}

impl Default for Topics {
    fn default() -> Self {
        Self {
            master_pose: topics::MASTER_POSE.into(),
            slave_joint_states: topics::SLAVE_JOINT_STATES.into(),
            reclutch: topics::RECLUTCH.into(),
            slave_pose_desired: topics::SLAVE_POSE_DESIRED.into(),
            slave_pose: topics::SLAVE_POSE.into(),
            mapping: topics::MAPPING.into(),
        }
    }
}

/// What a node topic is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopicRole {
    /// Clients publish it, the node consumes it.
    Input(MsgKind),
    /// The node publishes it; clients may only subscribe.
    Output(MsgKind),
}

impl Topics {
    /// The role of a topic, `None` for a topic the node does not own (relayed as-is).
    pub fn role(&self, topic: &str) -> Option<TopicRole> {
        Some(if topic == self.master_pose {
            TopicRole::Input(MsgKind::PoseStamped)
        } else if topic == self.slave_joint_states {
            TopicRole::Input(MsgKind::JointState)
        } else if topic == self.reclutch {
            TopicRole::Input(MsgKind::Empty)
        } else if topic == self.slave_pose_desired || topic == self.slave_pose {
            TopicRole::Output(MsgKind::PoseStamped)
        } else if topic == self.mapping {
            TopicRole::Output(MsgKind::Mapping)
        } else {
            return None;
        })
    }
}

/// Node configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeConfig {
    /// Topic names.
    pub topics: Topics,
    /// No master sample for this long (ns) makes the input stale.
    pub stale_timeout_ns: u64,
    /// `frame_id` of the outputs (the slave's base frame).
    pub frame_id: String,
}

impl Default for NodeConfig {
    fn default() -> Self {
        Self {
            topics: Topics::default(),
            stale_timeout_ns: 100_000_000,
            frame_id: "iom_slave_base".into(),
        }
    }
}

/// One set of outputs, all computed from one master sample.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputSet {
    /// The master sample's header with the node's `frame_id`: same stamp and `seq`.
    pub header: Header,
    /// p_sd.
    pub p_sd: Vector3<f64>,
    /// R_sd.
    pub r_sd: Rot,
    /// The slave's position.
    pub p_s: Vector3<f64>,
    /// The slave's orientation.
    pub r_s: Rot,
    /// The mapping report.
    pub mapping: Mapping,
}

impl OutputSet {
    /// The `publish` frame for one of the node's output topics in a flavour; `None` for a
    /// topic that is not an output.
    pub fn frame(&self, topics: &Topics, topic: &str, flavour: Flavour) -> Option<String> {
        if topic == topics.slave_pose_desired {
            Some(pose_stamped_frame(
                topic,
                &self.header,
                &self.p_sd,
                &self.r_sd,
                flavour,
            ))
        } else if topic == topics.slave_pose {
            Some(pose_stamped_frame(
                topic,
                &self.header,
                &self.p_s,
                &self.r_s,
                flavour,
            ))
        } else if topic == topics.mapping {
            Some(mapping_frame(topic, &self.mapping, flavour))
        } else {
            None
        }
    }
}

/// Whether the input is fresh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputState {
    /// No master sample yet (nothing to hold).
    Waiting,
    /// Samples arrive within the timeout.
    Live,
    /// The last sample is older than the timeout: R_sd is held.
    Stale,
}

/// The node: an engine, the output sequence and the stale rule.
pub struct Node {
    engine: Box<dyn NodeEngine>,
    cfg: NodeConfig,
    seq: u64,
    /// The last output set computed from a valid sample: what is held when stale.
    last: Option<OutputSet>,
    last_sample_ns: Option<u64>,
    /// Latest sample (fixed-rate mode): mapped at every tick while the input is live.
    latest: Option<StampedMasterSample>,
    state: InputState,
    stale_events: u64,
}

impl Node {
    /// A node around an engine.
    pub fn new(engine: Box<dyn NodeEngine>, cfg: NodeConfig) -> Self {
        Self {
            engine,
            cfg,
            seq: 0,
            last: None,
            last_sample_ns: None,
            latest: None,
            state: InputState::Waiting,
            stale_events: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &NodeConfig {
        &self.cfg
    }

    /// The engine's method.
    pub fn method(&self) -> Method {
        self.engine.method()
    }

    /// The engine's description.
    pub fn describe(&self) -> String {
        self.engine.describe()
    }

    /// Input state now.
    pub fn input_state(&self) -> InputState {
        self.state
    }

    /// How many times the input went stale.
    pub fn stale_events(&self) -> u64 {
        self.stale_events
    }

    /// The last output set, if any.
    pub fn last(&self) -> Option<&OutputSet> {
        self.last.as_ref()
    }

    fn output(
        &mut self,
        sample_header: &Header,
        engine_out: &EngineOutput,
        stale: bool,
    ) -> OutputSet {
        self.seq += 1;
        let header = Header {
            seq: sample_header.seq,
            stamp: sample_header.stamp,
            frame_id: self.cfg.frame_id.clone(),
        };
        OutputSet {
            p_sd: engine_out.map.p_sd,
            r_sd: engine_out.map.r_sd,
            p_s: engine_out.p_s,
            r_s: engine_out.r_s,
            mapping: Mapping {
                header: header.clone(),
                seq: self.seq,
                method: self.engine.method().name().to_string(),
                theta_min: engine_out.map.theta_min,
                kappa: engine_out.kappa,
                distance: engine_out.map.distance,
                degenerate_margin: engine_out.map.degenerate_margin,
                status: engine_out.map.status,
                stale,
            },
            header,
        }
    }

    fn map_now(&mut self, sample: &StampedMasterSample) -> Result<OutputSet, EngineError> {
        let engine_out = self.engine.step(sample)?;
        let out = self.output(&sample.header, &engine_out, false);
        self.last = Some(out.clone());
        Ok(out)
    }

    fn mark_fresh(&mut self, now_ns: u64) {
        self.last_sample_ns = Some(now_ns);
        self.state = InputState::Live;
    }

    /// Arrival mode: map a master sample now. A sample the engine refuses does not count
    /// as fresh input.
    pub fn on_master(
        &mut self,
        sample: &StampedMasterSample,
        now_ns: u64,
    ) -> Result<OutputSet, EngineError> {
        let out = self.map_now(sample)?;
        self.mark_fresh(now_ns);
        Ok(out)
    }

    /// Fixed-rate mode: keep the latest sample for the next [`Node::tick`].
    pub fn store_master(&mut self, sample: StampedMasterSample, now_ns: u64) {
        self.mark_fresh(now_ns);
        self.latest = Some(sample);
    }

    fn held(&mut self) -> Option<OutputSet> {
        let mut held = self.last.clone()?;
        self.seq += 1;
        held.mapping.seq = self.seq;
        held.mapping.stale = true;
        Some(held)
    }

    fn update_stale(&mut self, now_ns: u64) -> bool {
        let Some(t) = self.last_sample_ns else {
            return false;
        };
        let old = now_ns.saturating_sub(t) > self.cfg.stale_timeout_ns;
        let became = old && self.state == InputState::Live;
        if became {
            self.state = InputState::Stale;
            self.stale_events += 1;
        }
        became
    }

    /// Arrival mode watchdog: when the input has just gone stale, the held output set
    /// (the last R_sd, flagged stale) to publish once.
    pub fn check_stale(&mut self, now_ns: u64) -> Option<OutputSet> {
        if self.update_stale(now_ns) {
            self.held()
        } else {
            None
        }
    }

    /// Fixed-rate mode: one tick. Maps the latest sample (a new one, or the previous one
    /// again, so the slave keeps being commanded); when stale, the held outputs.
    pub fn tick(&mut self, now_ns: u64) -> Option<OutputSet> {
        self.update_stale(now_ns);
        match self.state {
            InputState::Waiting => None,
            InputState::Stale => self.held(),
            // A sample the engine refuses is skipped; the stale rule then takes over.
            InputState::Live => {
                let s = self.latest.clone()?;
                self.map_now(&s).ok()
            }
        }
    }

    /// A joint state from a real slave.
    pub fn joint_states(&mut self, js: &JointState) -> Result<String, EngineError> {
        self.engine.joint_states(js)
    }

    /// Re-capture eq 30's offsets at the next sample.
    pub fn reclutch(&mut self) {
        self.engine.reclutch();
    }

    /// κ of the last output, if any.
    pub fn last_kappa(&self) -> Option<Axis> {
        self.last.as_ref().map(|o| o.mapping.kappa)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::so3;
    use crate::net::engine::{SimEngine, SimEngineConfig};
    use crate::net::protocol::Stamp;

    const MS: u64 = 1_000_000;

    fn node() -> Node {
        Node::new(
            Box::new(SimEngine::new(SimEngineConfig {
                bias_compensation: false,
                ..Default::default()
            })),
            NodeConfig::default(),
        )
    }

    fn sample(k: u32) -> StampedMasterSample {
        StampedMasterSample {
            header: Header {
                seq: Some(k),
                stamp: Stamp {
                    sec: 100 + i64::from(k),
                    nanosec: k,
                },
                frame_id: "master".into(),
            },
            p_m: Vector3::new(f64::from(k), 0.0, 0.0),
            r_m: so3::exp(&Vector3::new(0.1 * f64::from(k), 0.3, 0.0)),
        }
    }

    #[test]
    fn outputs_carry_the_master_stamp() {
        let mut n = node();
        let o = n.on_master(&sample(3), 0).unwrap();
        assert_eq!(o.header.stamp, sample(3).header.stamp);
        assert_eq!(o.header.seq, Some(3));
        assert_eq!(o.header.frame_id, "iom_slave_base");
        assert_eq!(o.mapping.header.stamp, o.header.stamp);
        assert_eq!(o.mapping.seq, 1);
        assert!(!o.mapping.stale);
        let f = o
            .frame(&n.config().topics.clone(), "/iom/mapping", Flavour::Ros2)
            .unwrap();
        assert!(
            f.contains("\"nanosec\":3") && f.contains("\"sec\":103"),
            "{f}"
        );
        assert!(
            o.frame(&Topics::default(), "/other", Flavour::Ros1)
                .is_none()
        );
    }

    #[test]
    fn stale_after_timeout_holds_last_r_sd_once() {
        let mut n = node();
        assert_eq!(n.check_stale(10 * MS), None); // nothing to hold yet
        let live = n.on_master(&sample(1), 0).unwrap();
        assert_eq!(n.check_stale(100 * MS), None); // exactly the timeout: still live
        let held = n.check_stale(101 * MS).expect("goes stale");
        assert!(held.mapping.stale);
        assert_eq!(held.r_sd, live.r_sd);
        assert_eq!(held.header.stamp, live.header.stamp);
        assert_eq!(held.mapping.seq, 2);
        assert_eq!(n.input_state(), InputState::Stale);
        assert_eq!(n.check_stale(500 * MS), None); // reported once
        let again = n.on_master(&sample(2), 600 * MS).unwrap();
        assert!(!again.mapping.stale);
        assert_eq!(n.input_state(), InputState::Live);
        assert_eq!(n.stale_events(), 1);
    }

    #[test]
    fn fixed_rate_ticks_map_latest_and_hold_when_stale() {
        let mut n = node();
        assert!(n.tick(0).is_none());
        n.store_master(sample(1), 0);
        n.store_master(sample(2), MS);
        let a = n.tick(2 * MS).unwrap();
        assert_eq!(a.header.seq, Some(2));
        let b = n.tick(3 * MS).unwrap();
        assert_eq!(b.header.seq, Some(2));
        assert!(!b.mapping.stale);
        let c = n.tick(200 * MS).unwrap();
        assert!(c.mapping.stale);
        assert_eq!(c.r_sd, b.r_sd);
    }
}
