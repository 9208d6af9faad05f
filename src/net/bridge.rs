//! The mapping node as a *client* of a rosbridge v2 server: the usual deployment, where the
//! robot runs `rosbridge_server` and the master's driver publishes its poses there.
//!
//! ```text
//! master driver ──PoseStamped──▶ robot's rosbridge_server ◀──ws── iom-viz bridge (Node)
//!                                  │        ▲                       │
//!      slave controller ◀──R_sd────┘        └──── desired pose ─────┘
//! ```
//!
//! The bridge connects, authenticates if given a token, advertises its outputs (the
//! desired pose, and the slave pose and mapping report if named), subscribes to the master
//! topic (and the slave's joints if named) and maps every master sample as it arrives with
//! the same [`Node`] `iom-viz serve` runs: the outputs carry the master sample's stamp. No
//! sleep or poll sits on the sample path: the loop wakes on each frame.
//!
//! Stale hold: the node's rule (see [`Node::check_stale`]). When no master sample has
//! come for the stale timeout, the held output set (the last R_sd, its mapping report
//! flagged `stale`) is published once, and nothing more until samples come again: the
//! slave keeps the last R_sd it was sent. A lost connection is the same to the node: its
//! samples stop. If the input goes stale while the bridge is disconnected, the held set
//! waits and is published right after the next connection's advertisements, so that the
//! subscribers of a restarted server learn the last R_sd and that it is held.
//!
//! Reconnect: a failed connection attempt or a lost connection is tried again after
//! [`ReconnectPolicy`]'s delay (doubling per failed attempt, back to the first delay once
//! a connection opens); each new connection advertises and subscribes again.
//!
//! Bad frames from the server (malformed JSON, an invalid pose or joint state, a sample the
//! engine refuses) are counted in [`BridgeStats::refused`] and reported as
//! [`BridgeEvent::Refused`]; the stream goes on.

use std::future::Future;
use std::pin::{Pin, pin};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use futures_util::{SinkExt, StreamExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

use super::engine::StampedMasterSample;
use super::node::{Node, OutputSet, Topics};
use super::protocol::{
    Flavour, Level, MsgKind, ServerFrame, Stamp, advertise_frame, auth_token_frame,
    decode_joint_state, decode_pose_stamped, parse_server_frame, subscribe_frame,
};
use super::reconnect::ReconnectPolicy;

/// Longest a connection attempt (TCP and the websocket handshake) may take before it
/// counts as failed: a host that drops packets must not stall the back-off.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// Longest the frames of one reply may take to be written: a server that stops reading
/// counts as lost (and is reconnected to) instead of stalling the sample path for good.
pub const SEND_TIMEOUT: Duration = Duration::from_secs(2);

/// Longest wait between attempts whatever the policy says (a policy with an infinite
/// delay would otherwise never retry, or overflow the timer).
const MAX_RETRY_DELAY_S: f64 = 3600.0;

/// What the bridge connects to and which topics it uses.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeConfig {
    /// The server, `ws://HOST:PORT` (a `?token=T` query is passed through).
    pub url: String,
    /// Sent as `{"op":"auth","token":T}` first on every connection.
    pub token: Option<String>,
    /// In: the master's PoseStamped topic.
    pub master_topic: String,
    /// In: the slave's JointState topic, if any (κ by eq 27, measured joints).
    pub joints_topic: Option<String>,
    /// Out: the desired slave pose (p_sd, R_sd), PoseStamped.
    pub desired_topic: String,
    /// Out: the slave's pose (PoseStamped), if wanted.
    pub slave_topic: Option<String>,
    /// Out: the mapping report (`iom_viz/Mapping`), if wanted. A ROS `rosbridge_server`
    /// can only advertise it where the message package is installed.
    pub mapping_topic: Option<String>,
    /// Type names and header shapes: ROS 1 or ROS 2.
    pub flavour: Flavour,
    /// When to try again after a failed attempt or a lost connection.
    pub reconnect: ReconnectPolicy,
    /// Largest frame (and message) accepted from the server, bytes: a bigger one ends the
    /// connection (and is tried again), as `serve` refuses one from its clients.
    pub max_frame_bytes: usize,
}

impl BridgeConfig {
    /// The node's topic names for this configuration: the outputs that are not wanted
    /// keep names that are never advertised, so nothing is published on them.
    pub fn topics(&self) -> Topics {
        let d = Topics::default();
        Topics {
            master_pose: self.master_topic.clone(),
            slave_joint_states: self.joints_topic.clone().unwrap_or(d.slave_joint_states),
            slave_pose_desired: self.desired_topic.clone(),
            slave_pose: self.slave_topic.clone().unwrap_or(d.slave_pose),
            mapping: self.mapping_topic.clone().unwrap_or(d.mapping),
            ..d
        }
    }

    /// The output topics the bridge advertises and publishes, with their kinds.
    fn outputs(&self) -> Vec<(String, MsgKind)> {
        let mut v = vec![(self.desired_topic.clone(), MsgKind::PoseStamped)];
        if let Some(t) = &self.slave_topic {
            v.push((t.clone(), MsgKind::PoseStamped));
        }
        if let Some(t) = &self.mapping_topic {
            v.push((t.clone(), MsgKind::Mapping));
        }
        v
    }
}

/// Counters of a bridge run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BridgeStats {
    /// Valid master samples received.
    pub master_in: u64,
    /// Joint states the engine used.
    pub joints_in: u64,
    /// Output sets published from a master sample (one desired pose each).
    pub mapped: u64,
    /// Held output sets published (the input went stale).
    pub held: u64,
    /// Frames from the server that could not be used (see the module docs).
    pub refused: u64,
    /// `status` frames of level warning or error from the server (e.g. a refused
    /// advertisement).
    pub server_errors: u64,
    /// Connections opened.
    pub connects: u64,
    /// Failed connection attempts.
    pub failed_attempts: u64,
}

impl BridgeStats {
    /// Connections opened after the first.
    pub fn reconnects(&self) -> u64 {
        self.connects.saturating_sub(1)
    }
}

/// Something the caller may want to log.
#[derive(Debug, Clone, PartialEq)]
pub enum BridgeEvent {
    /// A connection opened; the greeting (auth, advertisements, subscriptions) is sent.
    Connected {
        /// The server's URL.
        url: String,
    },
    /// A connection attempt failed.
    ConnectFailed {
        /// Why.
        error: String,
        /// Failed attempts in a row.
        attempt: u32,
        /// Seconds until the next attempt.
        retry_in_s: f64,
    },
    /// An open connection was lost.
    Lost {
        /// Why.
        why: String,
        /// Seconds until the next attempt.
        retry_in_s: f64,
    },
    /// A frame from the server that could not be used.
    Refused(String),
    /// A `status` frame from the server.
    ServerStatus {
        /// Its level.
        level: Level,
        /// Its text.
        msg: String,
    },
    /// The master input went stale: the held outputs were published, or wait for the
    /// next connection.
    Stale {
        /// Whether they went out now (connected).
        published: bool,
    },
}

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// How one connection ended.
enum ConnEnd {
    Stopped,
    Lost(String),
}

fn wall_stamp() -> Stamp {
    Stamp::from_nanos(
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos()),
    )
}

/// The bridge: a [`Node`], the topics it speaks on and the counters. The frame handling
/// ([`Bridge::greeting`], [`Bridge::on_text`], [`Bridge::on_tick`]) is socket-free, so it
/// is tested without a server; [`Bridge::run`] adds the connection and the clock.
pub struct Bridge {
    cfg: BridgeConfig,
    topics: Topics,
    outputs: Vec<(String, MsgKind)>,
    node: Node,
    stats: BridgeStats,
    /// A held output set that went stale while disconnected (see the module docs).
    pending_held: Option<OutputSet>,
}

impl Bridge {
    /// A bridge around a node. The node's stale timeout is the bridge's; its topic names
    /// are replaced by the configuration's.
    pub fn new(cfg: BridgeConfig, node: Node) -> Self {
        Self {
            topics: cfg.topics(),
            outputs: cfg.outputs(),
            cfg,
            node,
            stats: BridgeStats::default(),
            pending_held: None,
        }
    }

    /// The node (e.g. to hang a recorder on it).
    pub fn node_mut(&mut self) -> &mut Node {
        &mut self.node
    }

    /// The node.
    pub fn node(&self) -> &Node {
        &self.node
    }

    /// The counters so far.
    pub fn stats(&self) -> BridgeStats {
        self.stats
    }

    /// The configuration.
    pub fn config(&self) -> &BridgeConfig {
        &self.cfg
    }

    /// The frames a new connection sends first, in order: auth (with a token), the
    /// advertisements of the outputs, the subscriptions of the inputs, and a held output
    /// set that is waiting (see the module docs).
    pub fn greeting(&mut self) -> Vec<String> {
        let f = self.cfg.flavour;
        let mut v = Vec::new();
        if let Some(t) = &self.cfg.token {
            v.push(auth_token_frame(t));
        }
        for (topic, kind) in &self.outputs {
            v.push(advertise_frame(topic, kind.type_name(f)));
        }
        v.push(subscribe_frame(
            &self.cfg.master_topic,
            Some(MsgKind::PoseStamped.type_name(f)),
            0,
            0,
        ));
        if let Some(j) = &self.cfg.joints_topic {
            v.push(subscribe_frame(
                j,
                Some(MsgKind::JointState.type_name(f)),
                0,
                0,
            ));
        }
        if let Some(h) = self.pending_held.take() {
            self.stats.held += 1;
            self.frames(&h, &mut v);
        }
        v
    }

    fn frames(&self, set: &OutputSet, out: &mut Vec<String>) {
        for (topic, _) in &self.outputs {
            if let Some(f) = set.frame(&self.topics, topic, self.cfg.flavour) {
                out.push(f);
            }
        }
    }

    fn refuse(&mut self, why: String, ev: &mut dyn FnMut(BridgeEvent)) {
        self.stats.refused += 1;
        ev(BridgeEvent::Refused(why));
    }

    /// One text frame from the server, at `now_ns` (the caller's monotonic clock): the
    /// frames to send in reply (the outputs of a master sample) are appended to `out`.
    pub fn on_text(
        &mut self,
        text: &str,
        now_ns: u64,
        out: &mut Vec<String>,
        ev: &mut dyn FnMut(BridgeEvent),
    ) {
        let frame = match parse_server_frame(text) {
            Ok(f) => f,
            Err(e) => return self.refuse(e.to_string(), ev),
        };
        match frame {
            ServerFrame::Publish { topic, msg } if topic == self.cfg.master_topic => {
                // A sample without a header gets the wall clock's stamp, as the server does.
                let pose = match decode_pose_stamped(msg, wall_stamp()) {
                    Ok(p) => p,
                    Err(e) => return self.refuse(format!("{topic}: {e}"), ev),
                };
                self.stats.master_in += 1;
                let sample = StampedMasterSample {
                    header: pose.header,
                    p_m: pose.position,
                    r_m: pose.orientation,
                };
                match self.node.on_master(&sample, now_ns) {
                    Ok(set) => {
                        self.stats.mapped += 1;
                        self.frames(&set, out);
                    }
                    Err(e) => self.refuse(format!("{topic}: sample not mapped: {e}"), ev),
                }
            }
            ServerFrame::Publish { topic, msg }
                if Some(&topic) == self.cfg.joints_topic.as_ref() =>
            {
                let used = decode_joint_state(msg, wall_stamp())
                    .map_err(|e| e.to_string())
                    .and_then(|js| self.node.joint_states(&js).map_err(|e| e.to_string()));
                match used {
                    Ok(_) => self.stats.joints_in += 1,
                    Err(e) => self.refuse(format!("{topic}: joint state not used: {e}"), ev),
                }
            }
            // A topic not subscribed here: a server may relay what another client of the
            // same connection asked for; nothing to do with it.
            ServerFrame::Publish { .. } => {}
            ServerFrame::Status { level, msg, .. } => {
                if matches!(level, Level::Warning | Level::Error) {
                    self.stats.server_errors += 1;
                }
                ev(BridgeEvent::ServerStatus { level, msg });
            }
        }
    }

    /// The stale watchdog at `now_ns`: when the input has just gone stale, the held
    /// output set goes to `out` if `connected`, else it waits for the next greeting.
    pub fn on_tick(
        &mut self,
        now_ns: u64,
        connected: bool,
        out: &mut Vec<String>,
        ev: &mut dyn FnMut(BridgeEvent),
    ) {
        let Some(h) = self.node.check_stale(now_ns) else {
            return;
        };
        if connected {
            self.stats.held += 1;
            self.frames(&h, out);
        } else {
            self.pending_held = Some(h);
        }
        ev(BridgeEvent::Stale {
            published: connected,
        });
    }

    /// How often the stale watchdog looks: a tenth of the stale timeout (at least 1 ms),
    /// as the server's.
    fn watchdog_period(&self) -> Duration {
        Duration::from_nanos(self.node.config().stale_timeout_ns / 10).max(Duration::from_millis(1))
    }

    /// Connect, map and reconnect until `stop` completes; then close the connection
    /// (a close frame, at most 1 s) and return. Events go to `ev` as they happen.
    pub async fn run(&mut self, stop: impl Future<Output = ()>, ev: &mut dyn FnMut(BridgeEvent)) {
        let start = Instant::now();
        let clock = move || u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        let mut stop = pin!(stop);
        let mut watchdog = tokio::time::interval(self.watchdog_period());
        watchdog.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let url = self.cfg.url.clone();
        let mut attempt: u32 = 0;
        loop {
            // Connecting also keeps the watchdog going: a stale input is noticed whatever
            // the connection does.
            let result = {
                let mut connect = pin!(tokio::time::timeout(
                    CONNECT_TIMEOUT,
                    tokio_tungstenite::connect_async_with_config(
                        url.as_str(),
                        Some(
                            WebSocketConfig::default()
                                .max_message_size(Some(self.cfg.max_frame_bytes))
                                .max_frame_size(Some(self.cfg.max_frame_bytes)),
                        ),
                        true,
                    ),
                ));
                loop {
                    tokio::select! {
                        _ = &mut stop => return,
                        r = &mut connect => break r,
                        _ = watchdog.tick() => self.on_tick(clock(), false, &mut Vec::new(), ev),
                    }
                }
            };
            let failure = match result {
                Ok(Ok((ws, _))) => Ok(ws),
                Ok(Err(e)) => Err(e.to_string()),
                Err(_) => Err(format!("no connection within {CONNECT_TIMEOUT:?}")),
            };
            let ws = match failure {
                Ok(ws) => ws,
                Err(error) => {
                    attempt = attempt.saturating_add(1);
                    self.stats.failed_attempts += 1;
                    let retry_in_s = self.cfg.reconnect.delay_s(attempt);
                    ev(BridgeEvent::ConnectFailed {
                        error,
                        attempt,
                        retry_in_s,
                    });
                    if self
                        .wait(retry_in_s, &mut stop, &mut watchdog, &clock, ev)
                        .await
                    {
                        return;
                    }
                    continue;
                }
            };
            self.stats.connects += 1;
            ev(BridgeEvent::Connected {
                url: self.cfg.url.clone(),
            });
            match self
                .connection(ws, &mut stop, &mut watchdog, &clock, ev)
                .await
            {
                ConnEnd::Stopped => return,
                ConnEnd::Lost(why) => {
                    // A lost connection is the first failed attempt of the next round.
                    attempt = 1;
                    let retry_in_s = self.cfg.reconnect.delay_s(attempt);
                    ev(BridgeEvent::Lost { why, retry_in_s });
                    if self
                        .wait(retry_in_s, &mut stop, &mut watchdog, &clock, ev)
                        .await
                    {
                        return;
                    }
                }
            }
        }
    }

    /// Wait `delay_s` (the watchdog running); `true` if `stop` completed meanwhile.
    async fn wait(
        &mut self,
        delay_s: f64,
        stop: &mut Pin<&mut impl Future<Output = ()>>,
        watchdog: &mut tokio::time::Interval,
        clock: &impl Fn() -> u64,
        ev: &mut dyn FnMut(BridgeEvent),
    ) -> bool {
        // NaN.min(x) is x; a negative delay is none.
        let delay =
            Duration::try_from_secs_f64(delay_s.min(MAX_RETRY_DELAY_S)).unwrap_or(Duration::ZERO);
        let until = tokio::time::Instant::now() + delay;
        loop {
            tokio::select! {
                _ = stop.as_mut() => return true,
                _ = tokio::time::sleep_until(until) => return false,
                _ = watchdog.tick() => self.on_tick(clock(), false, &mut Vec::new(), ev),
            }
        }
    }

    /// One open connection: the greeting, then every frame as it comes and the watchdog.
    async fn connection(
        &mut self,
        mut ws: Ws,
        stop: &mut Pin<&mut impl Future<Output = ()>>,
        watchdog: &mut tokio::time::Interval,
        clock: &impl Fn() -> u64,
        ev: &mut dyn FnMut(BridgeEvent),
    ) -> ConnEnd {
        let mut out = self.greeting();
        if let Err(e) = send_all(&mut ws, &mut out).await {
            return ConnEnd::Lost(e);
        }
        loop {
            tokio::select! {
                _ = stop.as_mut() => {
                    let _ = tokio::time::timeout(Duration::from_secs(1), ws.close(None)).await;
                    return ConnEnd::Stopped;
                }
                m = ws.next() => match m {
                    Some(Ok(Message::Text(t))) => self.on_text(t.as_str(), clock(), &mut out, ev),
                    Some(Ok(Message::Close(f))) => {
                        return ConnEnd::Lost(match f {
                            Some(f) => format!("closed by the server ({}: {})", f.code, f.reason),
                            None => "closed by the server".into(),
                        });
                    }
                    Some(Ok(Message::Binary(_))) => {
                        self.refuse("a binary frame (not rosbridge JSON)".into(), ev);
                    }
                    // Pings are answered by tungstenite itself.
                    Some(Ok(_)) => {}
                    Some(Err(e)) => return ConnEnd::Lost(e.to_string()),
                    None => return ConnEnd::Lost("connection closed".into()),
                },
                _ = watchdog.tick() => self.on_tick(clock(), true, &mut out, ev),
            }
            if let Err(e) = send_all(&mut ws, &mut out).await {
                return ConnEnd::Lost(e);
            }
        }
    }
}

/// Send and empty `frames` (one flush for all of them), within [`SEND_TIMEOUT`].
async fn send_all(ws: &mut Ws, frames: &mut Vec<String>) -> Result<(), String> {
    if frames.is_empty() {
        return Ok(());
    }
    let send = async {
        for f in frames.drain(..) {
            ws.feed(Message::text(f)).await?;
        }
        ws.flush().await
    };
    match tokio::time::timeout(SEND_TIMEOUT, send).await {
        Ok(r) => r.map_err(|e| e.to_string()),
        Err(_) => Err(format!("the server took no frames for {SEND_TIMEOUT:?}")),
    }
}

#[cfg(test)]
mod tests;
