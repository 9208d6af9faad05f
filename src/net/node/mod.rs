//! The node's logic without sockets: which topics exist, how a master sample becomes an
//! output set (R_sd, the slave pose, the mapping report), the stale-input rule and the
//! one-master rule.
//!
//! Pure: time comes in as nanoseconds from the caller's monotonic clock and clients as
//! plain values ([`ClientRef`]), so the stale and ownership rules are unit-tested without
//! sleeping or sockets, and the module builds for wasm32.
//!
//! One master at a time: teleoperation needs a single source of master poses, so the node
//! maps the samples of one client, the *owner*: the first to publish. Ownership passes
//! when the owner disconnects ([`Node::client_gone`]), when its last sample is older than
//! the stale timeout (the next publisher takes it), or by an explicit takeover
//! ([`Node::take_master`]) that only an authenticated client of a server with a token may
//! make. Other clients' samples are refused and counted ([`Node::master_contention`]).
//! [`NodeConfig::allow_multiple_masters`] turns the rule off (every sample is mapped, in
//! arrival order).

use nalgebra::Vector3;

use super::engine::{EngineError, EngineOutput, NodeEngine, StampedMasterSample};
use super::names::topics;
use super::protocol::{
    Flavour, Header, JointState, Mapping, MsgKind, mapping_frame, pose_stamped_frame,
};
use crate::geometry::{Axis, Method, Rot};
use crate::session::StepRecord;

mod owner;

use owner::Ownership;
pub use owner::{ClientRef, MasterError, MasterOwner, TakeoverError};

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
    /// In: take the master over (Empty; authenticated clients of a server with a token).
    pub take_master: String,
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
            take_master: topics::TAKE_MASTER.into(),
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
        } else if topic == self.reclutch || topic == self.take_master {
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
    /// Map every client's master samples, interleaved in arrival order, instead of only
    /// the owner's (see the module docs).
    pub allow_multiple_masters: bool,
}

impl Default for NodeConfig {
    fn default() -> Self {
        Self {
            topics: Topics::default(),
            stale_timeout_ns: 100_000_000,
            frame_id: "iom_slave_base".into(),
            allow_multiple_masters: false,
        }
    }
}

/// One set of outputs, all computed from one master sample.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputSet {
    /// The master sample's header with the node's `frame_id`: same stamp and `seq`.
    pub header: Header,
    /// The master position after eq 30 (what the mapping saw).
    pub p_m: Vector3<f64>,
    /// The master orientation after eq 30.
    pub r_m: Rot,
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

/// Sees everything the node's engine sees and everything it outputs, in order: the seam
/// a recorder hangs on (`serve --record`). Implementations must not block: they are called
/// on the sample path with the node locked.
pub trait NodeTap: Send {
    /// A master sample about to be mapped (every engine step: in fixed-rate mode the latest
    /// sample again at each tick).
    fn input(&mut self, sample: &StampedMasterSample);
    /// A joint state handed to the engine.
    fn joints(&mut self, js: &JointState);
    /// A re-clutch request handed to the engine.
    fn reclutch(&mut self);
    /// An output set (held ones flagged stale).
    fn output(&mut self, out: &OutputSet);
    /// The engine's full record of the step that produced `out` (engines that run a
    /// session; see [`NodeEngine::last_record`]), right after [`NodeTap::output`].
    fn record(&mut self, out: &OutputSet, rec: &StepRecord) {
        let _ = (out, rec);
    }
    /// Records lost so far, by what they were for, reported in `/iom/mapping`.
    fn drops(&self) -> TapDrops {
        TapDrops::default()
    }
}

/// What a tap has lost so far (full queues), by destination: `None` where the tap feeds no
/// such destination, so `/iom/mapping` names only what is running.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TapDrops {
    /// Records a recorder lost (`recording_dropped`).
    pub recording: Option<u64>,
    /// Records a Rerun stream lost (`rerun_dropped`).
    pub rerun: Option<u64>,
}

impl TapDrops {
    /// Both taps' losses: a destination fed by either counts the sum of what was lost.
    pub fn merge(self, other: TapDrops) -> TapDrops {
        let add = |a: Option<u64>, b: Option<u64>| match (a, b) {
            (None, None) => None,
            (a, b) => Some(a.unwrap_or(0) + b.unwrap_or(0)),
        };
        TapDrops {
            recording: add(self.recording, other.recording),
            rerun: add(self.rerun, other.rerun),
        }
    }
}

/// Several taps on one node (`serve --record` and `--rerun` at once): every call goes to
/// each, in order, and the losses are merged.
#[derive(Default)]
pub struct FanOut(Vec<Box<dyn NodeTap>>);

impl FanOut {
    /// One tap as it is, several behind a fan-out, none as `None`.
    pub fn of(mut taps: Vec<Box<dyn NodeTap>>) -> Option<Box<dyn NodeTap>> {
        match taps.len() {
            0 => None,
            1 => taps.pop(),
            _ => Some(Box::new(FanOut(taps))),
        }
    }
}

impl NodeTap for FanOut {
    fn input(&mut self, sample: &StampedMasterSample) {
        for t in &mut self.0 {
            t.input(sample);
        }
    }

    fn joints(&mut self, js: &JointState) {
        for t in &mut self.0 {
            t.joints(js);
        }
    }

    fn reclutch(&mut self) {
        for t in &mut self.0 {
            t.reclutch();
        }
    }

    fn output(&mut self, out: &OutputSet) {
        for t in &mut self.0 {
            t.output(out);
        }
    }

    fn record(&mut self, out: &OutputSet, rec: &StepRecord) {
        for t in &mut self.0 {
            t.record(out, rec);
        }
    }

    fn drops(&self) -> TapDrops {
        self.0
            .iter()
            .fold(TapDrops::default(), |d, t| d.merge(t.drops()))
    }
}

/// The node: an engine, the output sequence, the stale rule and the master owner.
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
    ownership: Ownership,
    tap: Option<Box<dyn NodeTap>>,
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
            tap: None,
            ownership: Ownership::default(),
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

    /// Hang a tap on the node (replacing any previous one).
    pub fn set_tap(&mut self, tap: Box<dyn NodeTap>) {
        self.tap = Some(tap);
    }

    /// Take the tap off (to finish a recording).
    pub fn take_tap(&mut self) -> Option<Box<dyn NodeTap>> {
        self.tap.take()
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
        let drops = self.tap.as_ref().map(|t| t.drops()).unwrap_or_default();
        let header = Header {
            seq: sample_header.seq,
            stamp: sample_header.stamp,
            frame_id: self.cfg.frame_id.clone(),
        };
        OutputSet {
            p_m: engine_out.p_m,
            r_m: engine_out.r_m,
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
                kappa_singular: engine_out.kappa_singular,
                distance: engine_out.map.distance,
                degenerate_margin: engine_out.map.degenerate_margin,
                status: engine_out.map.status,
                stale,
                master_owner: self.ownership.owner_id(),
                master_contention: self.ownership.contention,
                recording_dropped: drops.recording,
                rerun_dropped: drops.rerun,
            },
            header,
        }
    }

    fn map_now(&mut self, sample: &StampedMasterSample) -> Result<OutputSet, EngineError> {
        if let Some(t) = &mut self.tap {
            t.input(sample);
        }
        let engine_out = self.engine.step(sample)?;
        let out = self.output(&sample.header, &engine_out, false);
        if let Some(t) = &mut self.tap {
            t.output(&out);
            if let Some(rec) = self.engine.last_record() {
                t.record(&out, rec);
            }
        }
        self.last = Some(out.clone());
        Ok(out)
    }

    fn mark_fresh(&mut self, now_ns: u64) {
        self.last_sample_ns = Some(now_ns);
        self.state = InputState::Live;
    }

    /// Arrival mode: map a master sample now, from a single source (no one-master rule:
    /// the server uses [`Node::on_master_from`]). A sample the engine refuses does not
    /// count as fresh input.
    pub fn on_master(
        &mut self,
        sample: &StampedMasterSample,
        now_ns: u64,
    ) -> Result<OutputSet, EngineError> {
        let out = self.map_now(sample)?;
        self.mark_fresh(now_ns);
        Ok(out)
    }

    /// Fixed-rate mode: keep the latest sample for the next [`Node::tick`], from a single
    /// source (no one-master rule: the server uses [`Node::store_master_from`]).
    pub fn store_master(&mut self, sample: StampedMasterSample, now_ns: u64) {
        self.mark_fresh(now_ns);
        self.latest = Some(sample);
    }

    /// The current master owner, if any (with [`NodeConfig::allow_multiple_masters`]: the
    /// last client that published).
    pub fn master_owner(&self) -> Option<&MasterOwner> {
        self.ownership.owner.as_ref()
    }

    /// Master samples refused because another client owned the master input.
    pub fn master_contention(&self) -> u64 {
        self.ownership.contention
    }

    /// How many times the master input got a new owner after the first (after a
    /// disconnect, a stale lapse or a takeover).
    pub fn master_handovers(&self) -> u64 {
        self.ownership.handovers
    }

    /// See [`Ownership::admit`]; with multiple masters allowed everyone may publish.
    fn admit(&mut self, from: &ClientRef, now_ns: u64) -> Result<(), MasterError> {
        if self.cfg.allow_multiple_masters {
            return Ok(());
        }
        self.ownership
            .admit(from, now_ns, self.cfg.stale_timeout_ns)
    }

    /// Arrival mode with the one-master rule: map a sample of `from` if it may publish
    /// (see the module docs). A refused sample changes nothing but the contention count;
    /// a sample the engine refuses neither counts as fresh input nor claims ownership.
    pub fn on_master_from(
        &mut self,
        from: &ClientRef,
        sample: &StampedMasterSample,
        now_ns: u64,
    ) -> Result<OutputSet, MasterError> {
        self.admit(from, now_ns)?;
        // Claim first, so the outputs computed from this sample name their owner; undo
        // the claim if the engine refuses the sample.
        let before = self.ownership.clone();
        self.ownership.claim(from, now_ns);
        let out = self.on_master(sample, now_ns);
        if out.is_err() {
            self.ownership = before;
        }
        Ok(out?)
    }

    /// Fixed-rate mode with the one-master rule: keep the sample of `from` for the next
    /// [`Node::tick`] if it may publish.
    pub fn store_master_from(
        &mut self,
        from: &ClientRef,
        sample: StampedMasterSample,
        now_ns: u64,
    ) -> Result<(), MasterError> {
        self.admit(from, now_ns)?;
        self.ownership.claim(from, now_ns);
        self.store_master(sample, now_ns);
        Ok(())
    }

    /// A client disconnected: if it owned the master input, the next publisher takes it.
    pub fn client_gone(&mut self, id: u64) {
        self.ownership.release(id);
    }

    /// An explicit takeover: `from` owns the master input from now on, whoever owned it.
    /// `authenticated` is the server's word that it checks a token and `from` passed it;
    /// without that the takeover is refused. Returns the previous owner, if another.
    pub fn take_master(
        &mut self,
        from: &ClientRef,
        authenticated: bool,
        now_ns: u64,
    ) -> Result<Option<ClientRef>, TakeoverError> {
        if !authenticated {
            return Err(TakeoverError::NotAuthenticated);
        }
        let previous = self
            .ownership
            .owner
            .as_ref()
            .filter(|o| o.client.id != from.id)
            .map(|o| o.client.clone());
        // The taker's ownership lapses one stale timeout from now unless it publishes.
        self.ownership.claim(from, now_ns);
        Ok(previous)
    }

    fn held(&mut self) -> Option<OutputSet> {
        let mut held = self.last.clone()?;
        self.seq += 1;
        held.mapping.seq = self.seq;
        held.mapping.stale = true;
        held.mapping.master_owner = self.ownership.owner_id();
        held.mapping.master_contention = self.ownership.contention;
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
            let held = self.held();
            if let (Some(t), Some(h)) = (&mut self.tap, &held) {
                t.output(h);
            }
            held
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
        if let Some(t) = &mut self.tap {
            t.joints(js);
        }
        self.engine.joint_states(js)
    }

    /// Re-capture eq 30's offsets at the next sample.
    pub fn reclutch(&mut self) {
        if let Some(t) = &mut self.tap {
            t.reclutch();
        }
        self.engine.reclutch();
    }

    /// κ of the last output, if any.
    pub fn last_kappa(&self) -> Option<Axis> {
        self.last.as_ref().map(|o| o.mapping.kappa)
    }
}

#[cfg(test)]
mod tests;
