//! A poll-based rosbridge v2 client (ewebsock), native and wasm32: connect to a rosbridge
//! URL (this node, or a real `rosbridge_server`), take a configurable PoseStamped topic as
//! the master, and optionally publish R_sd back. Meant for a UI loop: call
//! [`RosbridgeClient::poll`] once per frame; nothing blocks.
//!
//! Natively ewebsock runs the socket on its own thread and polls with a 10 ms read timeout,
//! so this client is for display, not for the 1 kHz loop (use `iom-viz serve` there).

use nalgebra::Vector3;
use serde_json::Value;

use super::names::{DEFAULT_WS_URL, topics};
use super::protocol::{
    self, Flavour, Header, Level, MsgKind, PoseStamped, ServerFrame, Stamp, advertise_frame,
    auth_token_frame, parse_server_frame, pose_stamped_frame, subscribe_frame,
};
use crate::geometry::Rot;

pub use super::reconnect::ReconnectPolicy;

/// What to connect to and subscribe.
#[derive(Debug, Clone, PartialEq)]
pub struct ClientConfig {
    /// `ws://host:port` (a `?token=` query parameter is passed through).
    pub url: String,
    /// The PoseStamped topic taken as the master.
    pub master_topic: String,
    /// The type name to subscribe with (`None`: let the server infer it).
    pub master_type: Option<String>,
    /// Further topics to subscribe to (e.g. `/iom/slave_pose_desired`, `/iom/mapping`).
    pub extra_topics: Vec<String>,
    /// rosbridge `throttle_rate` (ms) of every subscription.
    pub throttle_ms: u32,
    /// Sent as `{"op":"auth","token":..}` right after connecting.
    pub token: Option<String>,
    /// Reconnect after the connection closes or fails (a rosbridge server that restarts),
    /// driven by [`RosbridgeClient::poll_at`]; `None`: stay closed.
    pub reconnect: Option<ReconnectPolicy>,
}

impl Default for ClientConfig {
    fn default() -> Self {
        Self {
            url: DEFAULT_WS_URL.into(),
            master_topic: topics::MASTER_POSE.into(),
            master_type: Some(protocol::types::POSE_STAMPED_ROS1.into()),
            extra_topics: Vec::new(),
            throttle_ms: 0,
            token: None,
            reconnect: None,
        }
    }
}

/// Something that happened since the last poll.
#[derive(Debug, Clone, PartialEq)]
pub enum ClientEvent {
    /// The socket opened (subscriptions were sent).
    Connected,
    /// A valid master pose.
    Master(PoseStamped),
    /// A valid PoseStamped on another subscribed topic.
    Pose {
        /// Topic.
        topic: String,
        /// The pose.
        pose: PoseStamped,
    },
    /// Any other message on a subscribed topic (e.g. `/iom/mapping`), as JSON.
    Message {
        /// Topic.
        topic: String,
        /// The message.
        msg: Value,
    },
    /// A `status` frame from the server.
    Status {
        /// Level.
        level: Level,
        /// Text.
        msg: String,
    },
    /// A frame that could not be used (bad JSON, invalid pose, ...); the stream goes on.
    Invalid(String),
    /// A transport error.
    Error(String),
    /// The connection closed.
    Closed,
    /// The connection is lost and will be tried again (see [`ClientConfig::reconnect`]).
    Reconnecting {
        /// 1-based attempt number.
        attempt: u32,
        /// Seconds until the attempt.
        in_s: f64,
    },
}

/// The client. Dropping it closes the connection.
pub struct RosbridgeClient {
    cfg: ClientConfig,
    sender: ewebsock::WsSender,
    receiver: ewebsock::WsReceiver,
    open: bool,
    closed: bool,
    /// Frames waiting for the socket to open (a browser socket refuses early sends).
    pending: Vec<String>,
    advertised: Vec<String>,
    /// Attempts since the last open connection.
    attempt: u32,
    /// When (the caller's clock, seconds) the next attempt is due.
    retry_at_s: Option<f64>,
}

impl RosbridgeClient {
    /// Start connecting (returns at once; see [`ClientEvent::Connected`]).
    pub fn connect(cfg: ClientConfig) -> Result<Self, String> {
        let (sender, receiver) = ewebsock::connect(cfg.url.clone(), ewebsock::Options::default())
            .map_err(|e| format!("cannot connect to {}: {e}", cfg.url))?;
        let pending = Self::greeting(&cfg);
        Ok(Self {
            cfg,
            sender,
            receiver,
            open: false,
            closed: false,
            pending,
            advertised: Vec::new(),
            attempt: 0,
            retry_at_s: None,
        })
    }

    /// What a new connection sends first: auth, then the subscriptions.
    fn greeting(cfg: &ClientConfig) -> Vec<String> {
        let mut pending = Vec::new();
        if let Some(t) = &cfg.token {
            pending.push(auth_token_frame(t));
        }
        pending.push(subscribe_frame(
            &cfg.master_topic,
            cfg.master_type.as_deref(),
            cfg.throttle_ms,
            0,
        ));
        for t in &cfg.extra_topics {
            pending.push(subscribe_frame(t, None, cfg.throttle_ms, 0));
        }
        pending
    }

    /// The URL this client connects to.
    pub fn url(&self) -> &str {
        &self.cfg.url
    }

    /// Whether the socket is open.
    pub fn is_connected(&self) -> bool {
        self.open && !self.closed
    }

    fn send(&mut self, text: String) {
        if self.open {
            self.sender.send(ewebsock::WsMessage::Text(text));
        } else {
            self.pending.push(text);
        }
    }

    /// Publish a pose (e.g. R_sd computed by the app) on `topic`, advertising it first.
    pub fn publish_pose(
        &mut self,
        topic: &str,
        header: &Header,
        position: &Vector3<f64>,
        orientation: &Rot,
        flavour: Flavour,
    ) {
        if !self.advertised.iter().any(|t| t == topic) {
            self.advertised.push(topic.to_string());
            self.send(advertise_frame(
                topic,
                MsgKind::PoseStamped.type_name(flavour),
            ));
        }
        self.send(pose_stamped_frame(
            topic,
            header,
            position,
            orientation,
            flavour,
        ));
    }

    /// Everything that happened since the last call (never blocks). Never reconnects: use
    /// [`RosbridgeClient::poll_at`] for that.
    pub fn poll(&mut self) -> Vec<ClientEvent> {
        let mut out = Vec::new();
        self.drain(&mut out);
        out
    }

    /// [`RosbridgeClient::poll`], and with a [`ClientConfig::reconnect`] policy, reconnect
    /// once the connection is lost: `now_s` is the caller's monotonic clock in seconds
    /// (the app's frame time; the client keeps none, as the browser has no `Instant`).
    /// A lost connection gives [`ClientEvent::Reconnecting`] with the delay; at the
    /// attempt the subscriptions and the token are sent again, and the topics published
    /// before are advertised again before their next publish.
    pub fn poll_at(&mut self, now_s: f64) -> Vec<ClientEvent> {
        let mut out = Vec::new();
        self.drain(&mut out);
        let Some(policy) = self.cfg.reconnect else {
            return out;
        };
        if !self.closed {
            return out;
        }
        match self.retry_at_s {
            None => {
                self.attempt = self.attempt.saturating_add(1);
                let in_s = policy.delay_s(self.attempt);
                self.retry_at_s = Some(now_s + in_s);
                out.push(ClientEvent::Reconnecting {
                    attempt: self.attempt,
                    in_s,
                });
            }
            Some(at) if now_s >= at => {
                self.retry_at_s = None;
                match ewebsock::connect(self.cfg.url.clone(), ewebsock::Options::default()) {
                    Ok((sender, receiver)) => {
                        self.sender = sender;
                        self.receiver = receiver;
                        self.open = false;
                        self.closed = false;
                        self.pending = Self::greeting(&self.cfg);
                        self.advertised.clear();
                    }
                    // Could not even start: counts as a failed attempt (next poll
                    // schedules the one after).
                    Err(e) => out.push(ClientEvent::Error(format!(
                        "cannot connect to {}: {e}",
                        self.cfg.url
                    ))),
                }
            }
            Some(_) => {}
        }
        out
    }

    fn drain(&mut self, out: &mut Vec<ClientEvent>) {
        while let Some(ev) = self.receiver.try_recv() {
            match ev {
                ewebsock::WsEvent::Opened => {
                    self.open = true;
                    self.attempt = 0;
                    for f in std::mem::take(&mut self.pending) {
                        self.sender.send(ewebsock::WsMessage::Text(f));
                    }
                    out.push(ClientEvent::Connected);
                }
                ewebsock::WsEvent::Message(ewebsock::WsMessage::Text(t)) => {
                    out.push(self.on_text(&t));
                }
                ewebsock::WsEvent::Message(_) => {}
                // ewebsock ends a failed or broken connection with an error and no
                // Closed event, so an error also marks it closed.
                ewebsock::WsEvent::Error(e) => {
                    self.closed = true;
                    out.push(ClientEvent::Error(e));
                }
                ewebsock::WsEvent::Closed => {
                    self.closed = true;
                    out.push(ClientEvent::Closed);
                }
            }
        }
    }

    fn on_text(&self, text: &str) -> ClientEvent {
        match parse_server_frame(text) {
            Ok(ServerFrame::Status { level, msg, .. }) => ClientEvent::Status { level, msg },
            Ok(ServerFrame::Publish { topic, msg }) => {
                let is_pose = msg.get("pose").is_some();
                if topic == self.cfg.master_topic || is_pose {
                    // A missing header would be filled with "now"; a client has no clock
                    // it can trust on the web, so it gets the zero stamp.
                    match protocol::decode_pose_stamped(msg, Stamp::default()) {
                        Ok(pose) if topic == self.cfg.master_topic => ClientEvent::Master(pose),
                        Ok(pose) => ClientEvent::Pose { topic, pose },
                        Err(e) => ClientEvent::Invalid(format!("{topic}: {e}")),
                    }
                } else {
                    ClientEvent::Message { topic, msg }
                }
            }
            Err(e) => ClientEvent::Invalid(e.to_string()),
        }
    }
}
