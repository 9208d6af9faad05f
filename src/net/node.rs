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

/// A client as the node sees it: the server's id for it and its peer address (only for
/// messages and stats).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClientRef {
    /// Server-assigned id, unique for the server's lifetime.
    pub id: u64,
    /// Peer address, e.g. `127.0.0.1:54012`.
    pub addr: String,
}

impl std::fmt::Display for ClientRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "client {} ({})", self.id, self.addr)
    }
}

/// The client whose master samples the node maps.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MasterOwner {
    /// The owner.
    pub client: ClientRef,
    /// When it became the owner (the caller's clock, ns).
    pub since_ns: u64,
    /// Its last accepted sample (or the takeover), ns: ownership lapses one stale timeout
    /// after it.
    pub last_ns: u64,
}

/// Why a master sample was not mapped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MasterError {
    /// Another client owns the master input.
    #[error(
        "master owned by {} since {:.3} s (node clock); samples from other clients are \
         refused until it disconnects, sends none for {:.3} s, or an authenticated client \
         publishes on the take-over topic",
        owner.client,
        owner.since_ns as f64 * 1e-9,
        *stale_timeout_ns as f64 * 1e-9
    )]
    NotOwner {
        /// The owner.
        owner: MasterOwner,
        /// The stale timeout after which ownership lapses, ns.
        stale_timeout_ns: u64,
    },
    /// The engine refused the sample.
    #[error("the engine refused the sample: {0}")]
    Engine(#[from] EngineError),
}

/// Why a takeover was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TakeoverError {
    /// The server checks no token, or the client is not authenticated: anyone could take
    /// the master, which is what the rule is there to prevent.
    #[error(
        "taking the master over needs a server run with a token (--token) and an \
         authenticated client"
    )]
    NotAuthenticated,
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
    owner: Option<MasterOwner>,
    contention: u64,
    handovers: u64,
    /// Some client owned the master input once: the next new owner is a handover.
    ever_owned: bool,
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
            owner: None,
            contention: 0,
            handovers: 0,
            ever_owned: false,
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
                master_owner: self.owner.as_ref().map(|o| o.client.id),
                master_contention: self.contention,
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
        self.owner.as_ref()
    }

    /// Master samples refused because another client owned the master input.
    pub fn master_contention(&self) -> u64 {
        self.contention
    }

    /// How many times the master input got a new owner after the first (after a
    /// disconnect, a stale lapse or a takeover).
    pub fn master_handovers(&self) -> u64 {
        self.handovers
    }

    /// Whether `from` may publish master samples now: the owner, anyone while there is no
    /// owner or the owner's last sample is older than the stale timeout (the same rule as
    /// [`InputState::Stale`]: at exactly the timeout the owner still holds it), anyone
    /// with multiple masters allowed. A refusal is counted.
    fn admit(&mut self, from: &ClientRef, now_ns: u64) -> Result<(), MasterError> {
        if self.cfg.allow_multiple_masters {
            return Ok(());
        }
        match &self.owner {
            Some(o)
                if o.client.id != from.id
                    && now_ns.saturating_sub(o.last_ns) <= self.cfg.stale_timeout_ns =>
            {
                self.contention += 1;
                Err(MasterError::NotOwner {
                    owner: o.clone(),
                    stale_timeout_ns: self.cfg.stale_timeout_ns,
                })
            }
            _ => Ok(()),
        }
    }

    /// Record an accepted sample of `from`: it owns the master input from now on.
    fn claim(&mut self, from: &ClientRef, now_ns: u64) {
        match &mut self.owner {
            Some(o) if o.client.id == from.id => o.last_ns = now_ns,
            _ => self.set_owner(from, now_ns),
        }
    }

    fn set_owner(&mut self, from: &ClientRef, now_ns: u64) {
        if self.ever_owned {
            self.handovers += 1;
        }
        self.ever_owned = true;
        self.owner = Some(MasterOwner {
            client: from.clone(),
            since_ns: now_ns,
            last_ns: now_ns,
        });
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
        let before = (self.owner.clone(), self.handovers, self.ever_owned);
        self.claim(from, now_ns);
        let out = self.on_master(sample, now_ns);
        if out.is_err() {
            (self.owner, self.handovers, self.ever_owned) = before;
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
        self.claim(from, now_ns);
        self.store_master(sample, now_ns);
        Ok(())
    }

    /// A client disconnected: if it owned the master input, the next publisher takes it.
    pub fn client_gone(&mut self, id: u64) {
        if self.owner.as_ref().is_some_and(|o| o.client.id == id) {
            self.owner = None;
        }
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
            .owner
            .as_ref()
            .filter(|o| o.client.id != from.id)
            .map(|o| o.client.clone());
        // The taker's ownership lapses one stale timeout from now unless it publishes.
        self.claim(from, now_ns);
        Ok(previous)
    }

    fn held(&mut self) -> Option<OutputSet> {
        let mut held = self.last.clone()?;
        self.seq += 1;
        held.mapping.seq = self.seq;
        held.mapping.stale = true;
        held.mapping.master_owner = self.owner.as_ref().map(|o| o.client.id);
        held.mapping.master_contention = self.contention;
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

    fn client(id: u64) -> ClientRef {
        ClientRef {
            id,
            addr: format!("127.0.0.1:{}", 50_000 + id),
        }
    }

    /// R_sd of an output: what a refused sample must not change.
    fn r_sd(n: &Node) -> Rot {
        n.last().expect("an output").r_sd
    }

    #[test]
    fn first_publisher_owns_and_others_are_refused() {
        let mut n = node();
        let (a, b) = (client(1), client(2));
        assert!(n.master_owner().is_none());
        let first = n.on_master_from(&a, &sample(1), 0).unwrap();
        assert_eq!(first.mapping.master_owner, Some(1));
        assert_eq!(first.mapping.master_contention, 0);
        let owner = n.master_owner().unwrap().clone();
        assert_eq!((owner.client.id, owner.since_ns), (1, 0));

        // B's sample (a different pose) is refused: R_sd and the output sequence stay.
        let before = r_sd(&n);
        let err = n.on_master_from(&b, &sample(7), 5 * MS).unwrap_err();
        let MasterError::NotOwner { owner: o, .. } = &err else {
            panic!("{err}");
        };
        assert_eq!(o.client, a);
        let text = err.to_string();
        assert!(
            text.contains("master owned by client 1 (127.0.0.1:50001) since 0.000 s"),
            "{text}"
        );
        assert_eq!(r_sd(&n), before);
        assert_eq!(n.master_contention(), 1);
        assert!(n.store_master_from(&b, sample(8), 6 * MS).is_err());
        assert_eq!(n.master_contention(), 2);

        // The owner goes on; its outputs report the contention.
        let next = n.on_master_from(&a, &sample(2), 10 * MS).unwrap();
        assert_eq!(next.mapping.seq, 2);
        assert_eq!(next.mapping.master_contention, 2);
        assert_eq!(n.master_owner().unwrap().since_ns, 0);
        assert_eq!(n.master_handovers(), 0);
    }

    #[test]
    fn disconnect_hands_over_to_the_next_publisher() {
        let mut n = node();
        let (a, b) = (client(1), client(2));
        n.on_master_from(&a, &sample(1), 0).unwrap();
        n.client_gone(2); // not the owner: nothing changes
        assert_eq!(n.master_owner().unwrap().client, a);
        n.client_gone(1);
        assert!(n.master_owner().is_none());
        let out = n.on_master_from(&b, &sample(2), MS).unwrap();
        assert_eq!(out.mapping.master_owner, Some(2));
        assert!(n.on_master_from(&a, &sample(3), 2 * MS).is_err());
        assert_eq!(n.master_handovers(), 1);
    }

    #[test]
    fn stale_owner_hands_over_just_past_the_timeout() {
        let mut n = node();
        let (a, b) = (client(1), client(2));
        let timeout = n.config().stale_timeout_ns;
        n.on_master_from(&a, &sample(1), 3 * MS).unwrap();
        // Exactly the timeout after the owner's last sample: the owner still holds it,
        // as the input is still live then (the stale rule's boundary).
        assert!(n.on_master_from(&b, &sample(2), 3 * MS + timeout).is_err());
        assert_eq!(n.check_stale(3 * MS + timeout), None);
        let out = n
            .on_master_from(&b, &sample(2), 3 * MS + timeout + 1)
            .unwrap();
        assert_eq!(out.mapping.master_owner, Some(2));
        assert_eq!(n.master_owner().unwrap().since_ns, 3 * MS + timeout + 1);
        assert!(
            n.on_master_from(&a, &sample(3), 3 * MS + timeout + 2)
                .is_err()
        );
        assert_eq!(n.master_contention(), 2);
        assert_eq!(n.master_handovers(), 1);
    }

    #[test]
    fn takeover_needs_authentication() {
        let mut n = node();
        let (a, b) = (client(1), client(2));
        n.on_master_from(&a, &sample(1), 0).unwrap();
        assert_eq!(
            n.take_master(&b, false, MS),
            Err(TakeoverError::NotAuthenticated)
        );
        assert_eq!(n.master_owner().unwrap().client, a);
        assert_eq!(n.take_master(&b, true, 2 * MS), Ok(Some(a.clone())));
        let o = n.master_owner().unwrap();
        assert_eq!((o.client.id, o.since_ns), (2, 2 * MS));
        // Now A is the one refused, and B maps.
        assert!(n.on_master_from(&a, &sample(2), 3 * MS).is_err());
        assert!(n.on_master_from(&b, &sample(3), 4 * MS).is_ok());
        // Taking what one owns already is no handover.
        assert_eq!(n.take_master(&b, true, 5 * MS), Ok(None));
        assert_eq!(n.master_handovers(), 1);
        // Before any sample, a takeover makes the owner.
        let mut fresh = node();
        assert_eq!(fresh.take_master(&a, true, 0), Ok(None));
        assert!(fresh.on_master_from(&b, &sample(1), MS).is_err());
    }

    #[test]
    fn allow_multiple_maps_every_client_interleaved() {
        let mut n = Node::new(
            Box::new(SimEngine::new(SimEngineConfig {
                bias_compensation: false,
                ..Default::default()
            })),
            NodeConfig {
                allow_multiple_masters: true,
                ..Default::default()
            },
        );
        // The same samples through the one-owner-free node and through an anonymous node
        // give the same R_sd: nothing is refused, the order is the arrival order.
        let mut reference = node();
        for k in 0..6 {
            let from = client(1 + u64::from(k % 2));
            let out = n
                .on_master_from(&from, &sample(k), u64::from(k) * MS)
                .unwrap();
            let exp = reference.on_master(&sample(k), u64::from(k) * MS).unwrap();
            assert_eq!(out.r_sd, exp.r_sd, "sample {k}");
            assert_eq!(out.mapping.master_owner, Some(from.id));
        }
        assert_eq!(n.master_contention(), 0);
    }
}
