//! A documented subset of the rosbridge v2 protocol (see `docs/rosbridge.md`) and the
//! message types the IOM node speaks: `geometry_msgs/PoseStamped`, `sensor_msgs/JointState`,
//! `std_msgs/Empty` and the node's own `iom_viz/Mapping`.
//!
//! Pure: no sockets, no clocks, no tokio. The server, the clients and the tests all use it,
//! and it builds for `wasm32-unknown-unknown` so that the web app can reuse it.
//!
//! Incoming text is parsed in two steps so that every failure is typed and says where it
//! is: [`parse_request`] turns a frame into a [`Request`] (or a [`ProtocolError`] naming the
//! op, the request id and the JSON path), then the `msg` of a `publish` is decoded by the
//! topic's type with [`decode_pose_stamped`], [`decode_joint_state`] or [`decode_empty`].

use std::fmt;

use nalgebra::Vector3;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::geometry::so3::{rot_from_wxyz, rot_to_wxyz, vec_from};
use crate::geometry::{Axis, Degeneracy, Rot};

/// rosbridge type names of the messages the node knows, with their ROS 1 and ROS 2 spellings.
pub mod types {
    /// `geometry_msgs/PoseStamped` (ROS 1).
    pub const POSE_STAMPED_ROS1: &str = "geometry_msgs/PoseStamped";
    /// `geometry_msgs/msg/PoseStamped` (ROS 2).
    pub const POSE_STAMPED_ROS2: &str = "geometry_msgs/msg/PoseStamped";
    /// `sensor_msgs/JointState` (ROS 1).
    pub const JOINT_STATE_ROS1: &str = "sensor_msgs/JointState";
    /// `sensor_msgs/msg/JointState` (ROS 2).
    pub const JOINT_STATE_ROS2: &str = "sensor_msgs/msg/JointState";
    /// `std_msgs/Empty` (ROS 1).
    pub const EMPTY_ROS1: &str = "std_msgs/Empty";
    /// `std_msgs/msg/Empty` (ROS 2).
    pub const EMPTY_ROS2: &str = "std_msgs/msg/Empty";
    /// The node's mapping report (ROS 1 style name).
    pub const MAPPING_ROS1: &str = "iom_viz/Mapping";
    /// The node's mapping report (ROS 2 style name).
    pub const MAPPING_ROS2: &str = "iom_viz/msg/Mapping";
}

/// Largest accepted `nsecs` / `nanosec` + 1.
const NANOS_PER_SEC: u32 = 1_000_000_000;

/// Which ROS generation's JSON shapes a message uses. It only changes the header: ROS 1
/// has `seq` and `stamp{secs,nsecs}`, ROS 2 has no `seq` and `stamp{sec,nanosec}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Flavour {
    /// ROS 1 (`geometry_msgs/PoseStamped`, `secs/nsecs`, `seq`).
    #[default]
    Ros1,
    /// ROS 2 (`geometry_msgs/msg/PoseStamped`, `sec/nanosec`).
    Ros2,
}

/// The message kinds the node decodes or produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MsgKind {
    /// `geometry_msgs/PoseStamped`.
    PoseStamped,
    /// `sensor_msgs/JointState`.
    JointState,
    /// `std_msgs/Empty`.
    Empty,
    /// `iom_viz/Mapping`.
    Mapping,
}

impl MsgKind {
    /// The type name of this kind in a flavour.
    pub fn type_name(self, flavour: Flavour) -> &'static str {
        use types::*;
        match (self, flavour) {
            (MsgKind::PoseStamped, Flavour::Ros1) => POSE_STAMPED_ROS1,
            (MsgKind::PoseStamped, Flavour::Ros2) => POSE_STAMPED_ROS2,
            (MsgKind::JointState, Flavour::Ros1) => JOINT_STATE_ROS1,
            (MsgKind::JointState, Flavour::Ros2) => JOINT_STATE_ROS2,
            (MsgKind::Empty, Flavour::Ros1) => EMPTY_ROS1,
            (MsgKind::Empty, Flavour::Ros2) => EMPTY_ROS2,
            (MsgKind::Mapping, Flavour::Ros1) => MAPPING_ROS1,
            (MsgKind::Mapping, Flavour::Ros2) => MAPPING_ROS2,
        }
    }
}

/// The kind and flavour of a type name, `None` for a type the node does not know.
pub fn parse_type(name: &str) -> Option<(MsgKind, Flavour)> {
    use types::*;
    Some(match name {
        POSE_STAMPED_ROS1 => (MsgKind::PoseStamped, Flavour::Ros1),
        POSE_STAMPED_ROS2 => (MsgKind::PoseStamped, Flavour::Ros2),
        JOINT_STATE_ROS1 => (MsgKind::JointState, Flavour::Ros1),
        JOINT_STATE_ROS2 => (MsgKind::JointState, Flavour::Ros2),
        EMPTY_ROS1 => (MsgKind::Empty, Flavour::Ros1),
        EMPTY_ROS2 => (MsgKind::Empty, Flavour::Ros2),
        MAPPING_ROS1 => (MsgKind::Mapping, Flavour::Ros1),
        MAPPING_ROS2 => (MsgKind::Mapping, Flavour::Ros2),
        _ => return None,
    })
}

/// A ROS time stamp, validated: `nanosec < 10⁹`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Stamp {
    /// Whole seconds (ROS 1 `secs`, ROS 2 `sec`).
    pub sec: i64,
    /// Nanoseconds in `[0, 10⁹)` (ROS 1 `nsecs`, ROS 2 `nanosec`).
    pub nanosec: u32,
}

impl Stamp {
    /// A stamp from nanoseconds since an epoch.
    pub fn from_nanos(ns: u128) -> Self {
        Stamp {
            sec: (ns / NANOS_PER_SEC as u128) as i64,
            nanosec: (ns % NANOS_PER_SEC as u128) as u32,
        }
    }

    /// Nanoseconds since the epoch (negative stamps saturate to 0).
    pub fn as_nanos(&self) -> u128 {
        if self.sec < 0 {
            0
        } else {
            self.sec as u128 * NANOS_PER_SEC as u128 + self.nanosec as u128
        }
    }
}

/// A `std_msgs/Header`: `seq` exists only in ROS 1.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header {
    /// ROS 1 sequence number; `None` for ROS 2 messages.
    pub seq: Option<u32>,
    /// Time stamp.
    pub stamp: Stamp,
    /// Frame id.
    pub frame_id: String,
}

/// A validated `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseStamped {
    /// Header. When the sender left it out, it is filled as rosbridge does: the receive
    /// time, `seq` 0 and an empty `frame_id`.
    pub header: Header,
    /// Position.
    pub position: Vector3<f64>,
    /// Orientation (validated: finite, non-zero, unit within the core's tolerance).
    pub orientation: Rot,
}

/// A validated `sensor_msgs/JointState`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointState {
    /// Header (filled like [`PoseStamped::header`] when missing).
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Joint positions (rad or m), as many as names.
    pub position: Vec<f64>,
    /// Joint velocities: empty or as many as names.
    pub velocity: Vec<f64>,
    /// Joint efforts: empty or as many as names.
    pub effort: Vec<f64>,
}

impl JointState {
    /// The position of a named joint.
    pub fn position_of(&self, name: &str) -> Option<f64> {
        self.name
            .iter()
            .position(|n| n == name)
            .and_then(|i| self.position.get(i).copied())
    }
}

/// A status reply's level, ordered from the most to the least severe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Nothing is reported (as a `set_level` threshold only).
    None,
    /// A request was refused.
    Error,
    /// Something the client should know (e.g. dropped messages).
    Warning,
    /// Informational.
    Info,
}

impl Level {
    /// The rosbridge spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Level::None => "none",
            Level::Error => "error",
            Level::Warning => "warning",
            Level::Info => "info",
        }
    }
}

/// What kind of bad input a [`ProtocolError`] is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// Not JSON, or not a JSON object.
    MalformedJson,
    /// JSON with `NaN` / `Infinity` or a number out of f64 range.
    NonFinite,
    /// No `op`, or `op` is not a string.
    MissingOp,
    /// An op this node does not implement.
    UnknownOp,
    /// A field had the wrong JSON type, or a required field was missing.
    BadField,
    /// Numbers that are not a valid rotation, stamp, or joint state.
    BadValue,
    /// An op that is valid but not allowed (unknown topic, wrong type, node output topic,
    /// not authenticated, ...).
    Refused,
}

/// Why an incoming frame or message was refused. `Display` gives the text of the
/// `status` reply.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProtocolError {
    /// The class of error.
    pub kind: ErrorKind,
    /// The request's `id`, echoed in the status reply.
    pub id: Option<String>,
    /// The request's `op`, when known.
    pub op: Option<String>,
    /// Human-readable description (includes the JSON path when there is one).
    pub msg: String,
}

impl ProtocolError {
    /// A new error.
    pub fn new(kind: ErrorKind, msg: impl Into<String>) -> Self {
        Self {
            kind,
            id: None,
            op: None,
            msg: msg.into(),
        }
    }

    /// The same error with the request's op and id attached.
    pub fn with_request(mut self, op: Option<&str>, id: Option<&str>) -> Self {
        if self.op.is_none() {
            self.op = op.map(str::to_string);
        }
        if self.id.is_none() {
            self.id = id.map(str::to_string);
        }
        self
    }
}

impl fmt::Display for ProtocolError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.op {
            Some(op) => write!(f, "{op}: {}", self.msg),
            None => f.write_str(&self.msg),
        }
    }
}

impl std::error::Error for ProtocolError {}

/// One parsed client request (the ops of the subset).
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// `advertise{topic, type}`: the client will publish on `topic`.
    Advertise {
        /// Request id.
        id: Option<String>,
        /// Topic.
        topic: String,
        /// Type name.
        msg_type: String,
    },
    /// `unadvertise{topic}`.
    Unadvertise {
        /// Request id.
        id: Option<String>,
        /// Topic.
        topic: String,
    },
    /// `publish{topic, msg}`: `msg` is decoded by the topic's type afterwards.
    Publish {
        /// Request id.
        id: Option<String>,
        /// Topic.
        topic: String,
        /// The message, a JSON object.
        msg: Value,
    },
    /// `subscribe{topic, type?, throttle_rate?, queue_length?, compression?}`.
    Subscribe {
        /// Subscription id (several per topic are allowed, as in rosbridge).
        id: Option<String>,
        /// Topic.
        topic: String,
        /// Requested type name; chooses the output flavour of the node's topics.
        msg_type: Option<String>,
        /// Minimum time between two messages to this client, in ms (0: no throttling).
        throttle_rate_ms: u32,
        /// Messages kept while throttled (0: drop what arrives inside the interval).
        queue_length: u32,
    },
    /// `unsubscribe{topic, id?}`: without an id, all of the client's subscriptions of the topic.
    Unsubscribe {
        /// Subscription id.
        id: Option<String>,
        /// Topic.
        topic: String,
    },
    /// `set_level{level}`: the least severe status level this client wants to receive.
    SetLevel {
        /// Request id.
        id: Option<String>,
        /// The threshold.
        level: Level,
    },
    /// `auth`: a plain shared token, or rosauth's MAC as rosbridge_server takes it.
    Auth {
        /// Request id.
        id: Option<String>,
        /// What the client proves itself with.
        credential: AuthCredential,
    },
}

/// The credentials of an `auth` request.
#[derive(Debug, Clone, PartialEq)]
pub enum AuthCredential {
    /// `{"op":"auth","token":T}`: this node's plain shared token.
    Token(String),
    /// rosauth's scheme (`{"op":"auth","mac":…,"client":…,"dest":…,"rand":…,"t":…,
    /// "level":…,"end":…}`), what roslibpy's and roslibjs's `authenticate()` send.
    Mac(MacAuth),
}

/// The fields of a rosauth MAC request. `t` and `end` are whole seconds (rosauth hashes
/// `t.sec` and `end.sec`); a fractional number or a `{secs, nsecs}` / `{sec, nanosec}`
/// time is truncated to its seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct MacAuth {
    /// sha512 hex digest claimed by the client.
    pub mac: String,
    /// Client identity (usually its IP).
    pub client: String,
    /// Destination identity (usually the server's IP).
    pub dest: String,
    /// Random string.
    pub rand: String,
    /// Time of the request, s since the Unix epoch.
    pub t: i64,
    /// User level (e.g. "admin").
    pub level: String,
    /// End of the session, s since the Unix epoch.
    pub end: i64,
}

/// Whole seconds of a rosbridge time value: a number, or `{secs, nsecs}` / `{sec, nanosec}`.
fn time_secs(v: &Value, what: &str) -> Result<i64, ProtocolError> {
    let bad = || {
        ProtocolError::new(
            ErrorKind::BadField,
            format!("auth.{what}: expected seconds (a number or {{secs, nsecs}})"),
        )
    };
    let n = match v {
        Value::Number(n) => n.as_f64().ok_or_else(bad)?,
        Value::Object(o) => o
            .get("secs")
            .or_else(|| o.get("sec"))
            .and_then(Value::as_f64)
            .ok_or_else(bad)?,
        _ => return Err(bad()),
    };
    if !n.is_finite() || n.abs() > 1e15 {
        return Err(bad());
    }
    Ok(n.trunc() as i64)
}

impl Request {
    /// The op name.
    pub fn op(&self) -> &'static str {
        match self {
            Request::Advertise { .. } => "advertise",
            Request::Unadvertise { .. } => "unadvertise",
            Request::Publish { .. } => "publish",
            Request::Subscribe { .. } => "subscribe",
            Request::Unsubscribe { .. } => "unsubscribe",
            Request::SetLevel { .. } => "set_level",
            Request::Auth { .. } => "auth",
        }
    }

    /// The request id.
    pub fn id(&self) -> Option<&str> {
        match self {
            Request::Advertise { id, .. }
            | Request::Unadvertise { id, .. }
            | Request::Publish { id, .. }
            | Request::Subscribe { id, .. }
            | Request::Unsubscribe { id, .. }
            | Request::SetLevel { id, .. }
            | Request::Auth { id, .. } => id.as_deref(),
        }
    }
}

/// The ops of rosbridge v2 that this node deliberately does not implement; they get a
/// clear "unsupported" error rather than "unknown op".
const UNSUPPORTED_OPS: [&str; 6] = [
    "call_service",
    "service_response",
    "advertise_service",
    "unadvertise_service",
    "fragment",
    "png",
];

/// Deserialize `T` from a JSON value, with the JSON path of the first problem in the error.
fn from_value<T: DeserializeOwned>(v: Value, what: &str) -> Result<T, ProtocolError> {
    serde_path_to_error::deserialize::<_, T>(v).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let path = if path == "." || path.is_empty() {
            what.to_string()
        } else {
            format!("{what}.{path}")
        };
        ProtocolError::new(ErrorKind::BadField, format!("{path}: {inner}"))
    })
}

fn id_to_string(v: &Value) -> Option<String> {
    match v {
        Value::Null => None,
        Value::String(s) => Some(s.clone()),
        other => Some(other.to_string()),
    }
}

/// Parse a text frame into a request.
///
/// Unknown fields are ignored (clients such as roslibpy send `latch`, `queue_size`,
/// `fragment_size`, ...). `compression` other than `"none"` is refused.
pub fn parse_request(text: &str) -> Result<Request, ProtocolError> {
    let value: Value = serde_json::from_str(text).map_err(|e| {
        if looks_non_finite(text) || e.to_string().contains("number out of range") {
            ProtocolError::new(
                ErrorKind::NonFinite,
                format!("non-finite numbers (NaN, Infinity, out of f64 range) are refused: {e}"),
            )
        } else {
            ProtocolError::new(ErrorKind::MalformedJson, format!("malformed JSON: {e}"))
        }
    })?;
    let Value::Object(mut obj) = value else {
        return Err(ProtocolError::new(
            ErrorKind::MalformedJson,
            "a rosbridge message must be a JSON object",
        ));
    };
    let id = obj.get("id").and_then(id_to_string);
    let op = match obj.remove("op") {
        Some(Value::String(op)) => op,
        Some(other) => {
            return Err(ProtocolError::new(
                ErrorKind::MissingOp,
                format!("\"op\" must be a string, got {other}"),
            )
            .with_request(None, id.as_deref()));
        }
        None => {
            return Err(ProtocolError::new(ErrorKind::MissingOp, "missing \"op\"")
                .with_request(None, id.as_deref()));
        }
    };
    let obj = Value::Object(obj);
    parse_op(&op, obj).map_err(|e| e.with_request(Some(&op), id.as_deref()))
}

fn looks_non_finite(text: &str) -> bool {
    text.contains("NaN") || text.contains("Infinity")
}

fn parse_op(op: &str, obj: Value) -> Result<Request, ProtocolError> {
    #[derive(Deserialize)]
    struct Topic {
        #[serde(default)]
        id: Option<Value>,
        topic: String,
    }
    #[derive(Deserialize)]
    struct Adv {
        #[serde(default)]
        id: Option<Value>,
        topic: String,
        #[serde(rename = "type")]
        msg_type: String,
    }
    #[derive(Deserialize)]
    struct Pubr {
        #[serde(default)]
        id: Option<Value>,
        topic: String,
        msg: Value,
    }
    #[derive(Deserialize)]
    struct Sub {
        #[serde(default)]
        id: Option<Value>,
        topic: String,
        #[serde(default, rename = "type")]
        msg_type: Option<String>,
        #[serde(default)]
        throttle_rate: Option<u32>,
        #[serde(default)]
        queue_length: Option<u32>,
        #[serde(default)]
        compression: Option<String>,
    }
    #[derive(Deserialize)]
    struct SetLvl {
        #[serde(default)]
        id: Option<Value>,
        level: Level,
    }
    #[derive(Deserialize)]
    struct Auth {
        #[serde(default)]
        id: Option<Value>,
        #[serde(default)]
        token: Option<String>,
        #[serde(default)]
        mac: Option<String>,
        #[serde(default)]
        client: Option<String>,
        #[serde(default)]
        dest: Option<String>,
        #[serde(default)]
        rand: Option<String>,
        #[serde(default)]
        t: Option<Value>,
        #[serde(default)]
        level: Option<String>,
        #[serde(default)]
        end: Option<Value>,
    }
    let id = |v: &Option<Value>| v.as_ref().and_then(id_to_string);
    match op {
        "advertise" => {
            let a: Adv = from_value(obj, "advertise")?;
            Ok(Request::Advertise {
                id: id(&a.id),
                topic: a.topic,
                msg_type: a.msg_type,
            })
        }
        "unadvertise" => {
            let t: Topic = from_value(obj, "unadvertise")?;
            Ok(Request::Unadvertise {
                id: id(&t.id),
                topic: t.topic,
            })
        }
        "publish" => {
            let p: Pubr = from_value(obj, "publish")?;
            if !p.msg.is_object() {
                return Err(ProtocolError::new(
                    ErrorKind::BadField,
                    "publish.msg: must be a JSON object",
                ));
            }
            Ok(Request::Publish {
                id: id(&p.id),
                topic: p.topic,
                msg: p.msg,
            })
        }
        "subscribe" => {
            let s: Sub = from_value(obj, "subscribe")?;
            if let Some(c) = &s.compression
                && c != "none"
            {
                return Err(ProtocolError::new(
                    ErrorKind::Refused,
                    format!("compression {c:?} is not supported; use \"none\""),
                ));
            }
            Ok(Request::Subscribe {
                id: id(&s.id),
                topic: s.topic,
                msg_type: s.msg_type,
                throttle_rate_ms: s.throttle_rate.unwrap_or(0),
                queue_length: s.queue_length.unwrap_or(0),
            })
        }
        "unsubscribe" => {
            let t: Topic = from_value(obj, "unsubscribe")?;
            Ok(Request::Unsubscribe {
                id: id(&t.id),
                topic: t.topic,
            })
        }
        "set_level" | "status_level" => {
            let l: SetLvl = from_value(obj, op)?;
            Ok(Request::SetLevel {
                id: id(&l.id),
                level: l.level,
            })
        }
        "auth" => {
            let a: Auth = from_value(obj, "auth")?;
            let credential = match (a.token, a.mac) {
                (Some(t), _) => AuthCredential::Token(t),
                (None, Some(mac)) => {
                    let missing = |f: &str| {
                        ProtocolError::new(
                            ErrorKind::BadField,
                            format!(
                                "auth.{f}: missing (rosauth's MAC needs mac, client, dest, \
                                 rand, t, level, end)"
                            ),
                        )
                    };
                    let client = a.client.ok_or_else(|| missing("client"))?;
                    let dest = a.dest.ok_or_else(|| missing("dest"))?;
                    let rand = a.rand.ok_or_else(|| missing("rand"))?;
                    let level = a.level.ok_or_else(|| missing("level"))?;
                    let t = time_secs(&a.t.ok_or_else(|| missing("t"))?, "t")?;
                    let end = time_secs(&a.end.ok_or_else(|| missing("end"))?, "end")?;
                    AuthCredential::Mac(MacAuth {
                        mac,
                        client,
                        dest,
                        rand,
                        t,
                        level,
                        end,
                    })
                }
                (None, None) => {
                    return Err(ProtocolError::new(
                        ErrorKind::BadField,
                        "auth: needs \"token\" or rosauth's \"mac\" fields",
                    ));
                }
            };
            Ok(Request::Auth {
                id: id(&a.id),
                credential,
            })
        }
        other if UNSUPPORTED_OPS.contains(&other) => Err(ProtocolError::new(
            ErrorKind::UnknownOp,
            format!("op {other:?} is not supported by this node (see docs/rosbridge.md)"),
        )),
        other => Err(ProtocolError::new(
            ErrorKind::UnknownOp,
            format!("unknown op {other:?}"),
        )),
    }
}

// ---------------------------------------------------------------- message decoding

#[derive(Deserialize)]
struct StampJson {
    #[serde(default)]
    secs: Option<i64>,
    #[serde(default)]
    nsecs: Option<i64>,
    #[serde(default)]
    sec: Option<i64>,
    #[serde(default)]
    nanosec: Option<i64>,
}

#[derive(Deserialize)]
struct HeaderJson {
    #[serde(default)]
    seq: Option<u32>,
    stamp: StampJson,
    #[serde(default)]
    frame_id: Option<String>,
}

#[derive(Deserialize)]
struct PointJson {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Deserialize)]
struct QuatJson {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Deserialize)]
struct PoseJson {
    position: PointJson,
    orientation: QuatJson,
}

#[derive(Deserialize)]
struct PoseStampedJson {
    #[serde(default)]
    header: Option<HeaderJson>,
    pose: PoseJson,
}

#[derive(Deserialize)]
struct JointStateJson {
    #[serde(default)]
    header: Option<HeaderJson>,
    name: Vec<String>,
    position: Vec<f64>,
    #[serde(default)]
    velocity: Vec<f64>,
    #[serde(default)]
    effort: Vec<f64>,
}

fn bad_value(msg: impl Into<String>) -> ProtocolError {
    ProtocolError::new(ErrorKind::BadValue, msg)
}

fn decode_stamp(s: &StampJson) -> Result<Stamp, ProtocolError> {
    let (sec, ns) = match (s.secs, s.nsecs, s.sec, s.nanosec) {
        (Some(a), Some(b), None, None) | (None, None, Some(a), Some(b)) => (a, b),
        (Some(a), None, None, None) | (None, None, Some(a), None) => (a, 0),
        _ => {
            return Err(ProtocolError::new(
                ErrorKind::BadField,
                "header.stamp: use {secs, nsecs} (ROS 1) or {sec, nanosec} (ROS 2), not a mix",
            ));
        }
    };
    if !(0..i64::from(NANOS_PER_SEC)).contains(&ns) {
        return Err(bad_value(format!(
            "header.stamp: nanoseconds must be in [0, 1e9), got {ns}"
        )));
    }
    Ok(Stamp {
        sec,
        nanosec: ns as u32,
    })
}

fn decode_header(h: Option<HeaderJson>, now: Stamp) -> Result<Header, ProtocolError> {
    match h {
        None => Ok(Header {
            seq: Some(0),
            stamp: now,
            frame_id: String::new(),
        }),
        Some(h) => Ok(Header {
            seq: h.seq,
            stamp: decode_stamp(&h.stamp)?,
            frame_id: h.frame_id.unwrap_or_default(),
        }),
    }
}

/// Decode and validate a `geometry_msgs/PoseStamped` of either flavour. `now` fills a
/// missing header (as rosbridge does); every other field is required.
pub fn decode_pose_stamped(msg: Value, now: Stamp) -> Result<PoseStamped, ProtocolError> {
    let p: PoseStampedJson = from_value(msg, "msg")?;
    let header = decode_header(p.header, now)?;
    let pos = &p.pose.position;
    let position = vec_from("pose.position", [pos.x, pos.y, pos.z])
        .map_err(|e| bad_value(format!("msg.{e}")))?;
    let o = &p.pose.orientation;
    // ROS orders x, y, z, w; the core takes Hamilton [w, x, y, z].
    let orientation = rot_from_wxyz("pose.orientation", [o.w, o.x, o.y, o.z])
        .map_err(|e| bad_value(format!("msg.{e}")))?;
    Ok(PoseStamped {
        header,
        position,
        orientation,
    })
}

/// Decode and validate a `sensor_msgs/JointState`: finite values, `position` as long as
/// `name`, `velocity` and `effort` empty or as long as `name`, names unique.
pub fn decode_joint_state(msg: Value, now: Stamp) -> Result<JointState, ProtocolError> {
    let j: JointStateJson = from_value(msg, "msg")?;
    let header = decode_header(j.header, now)?;
    let n = j.name.len();
    if j.position.len() != n {
        return Err(bad_value(format!(
            "msg.position: {} values for {n} names",
            j.position.len()
        )));
    }
    for (field, v) in [("velocity", &j.velocity), ("effort", &j.effort)] {
        if !v.is_empty() && v.len() != n {
            return Err(bad_value(format!(
                "msg.{field}: {} values for {n} names (must be 0 or {n})",
                v.len()
            )));
        }
    }
    for (field, v) in [
        ("position", &j.position),
        ("velocity", &j.velocity),
        ("effort", &j.effort),
    ] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad_value(format!("msg.{field}[{i}] is not finite")));
        }
    }
    for (i, a) in j.name.iter().enumerate() {
        if j.name[..i].contains(a) {
            return Err(bad_value(format!("msg.name: joint {a:?} appears twice")));
        }
    }
    Ok(JointState {
        header,
        name: j.name,
        position: j.position,
        velocity: j.velocity,
        effort: j.effort,
    })
}

/// Decode a `std_msgs/Empty`: any JSON object (rosbridge ignores extra fields).
pub fn decode_empty(msg: &Value) -> Result<(), ProtocolError> {
    if msg.is_object() {
        Ok(())
    } else {
        Err(ProtocolError::new(
            ErrorKind::BadField,
            "msg: std_msgs/Empty must be a JSON object",
        ))
    }
}

// ---------------------------------------------------------------- encoding

#[derive(Serialize)]
struct StampOut1 {
    secs: i64,
    nsecs: u32,
}

#[derive(Serialize)]
struct StampOut2 {
    sec: i64,
    nanosec: u32,
}

#[derive(Serialize)]
#[serde(untagged)]
enum HeaderOut<'a> {
    Ros1 {
        seq: u32,
        stamp: StampOut1,
        frame_id: &'a str,
    },
    Ros2 {
        stamp: StampOut2,
        frame_id: &'a str,
    },
}

impl<'a> HeaderOut<'a> {
    fn new(h: &'a Header, flavour: Flavour) -> Self {
        match flavour {
            Flavour::Ros1 => HeaderOut::Ros1 {
                seq: h.seq.unwrap_or(0),
                stamp: StampOut1 {
                    secs: h.stamp.sec,
                    nsecs: h.stamp.nanosec,
                },
                frame_id: &h.frame_id,
            },
            Flavour::Ros2 => HeaderOut::Ros2 {
                stamp: StampOut2 {
                    sec: h.stamp.sec,
                    nanosec: h.stamp.nanosec,
                },
                frame_id: &h.frame_id,
            },
        }
    }
}

#[derive(Serialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

impl From<&Vector3<f64>> for Xyz {
    fn from(v: &Vector3<f64>) -> Self {
        Xyz {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

#[derive(Serialize)]
struct Xyzw {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl From<&Rot> for Xyzw {
    fn from(q: &Rot) -> Self {
        let [w, x, y, z] = rot_to_wxyz(q);
        Xyzw { x, y, z, w }
    }
}

#[derive(Serialize)]
struct PoseOut {
    position: Xyz,
    orientation: Xyzw,
}

#[derive(Serialize)]
struct PoseStampedOut<'a> {
    header: HeaderOut<'a>,
    pose: PoseOut,
}

#[derive(Serialize)]
struct PublishFrame<'a, M: Serialize> {
    op: &'static str,
    topic: &'a str,
    msg: M,
}

/// The JSON of a `geometry_msgs/PoseStamped` message in a flavour (quaternion with w ≥ 0).
pub fn pose_stamped_json(
    header: &Header,
    position: &Vector3<f64>,
    orientation: &Rot,
    flavour: Flavour,
) -> Value {
    // Serializing plain structs cannot fail.
    serde_json::to_value(pose_out(header, position, orientation, flavour)).unwrap_or(Value::Null)
}

fn pose_out<'a>(
    header: &'a Header,
    position: &Vector3<f64>,
    orientation: &Rot,
    flavour: Flavour,
) -> PoseStampedOut<'a> {
    PoseStampedOut {
        header: HeaderOut::new(header, flavour),
        pose: PoseOut {
            position: position.into(),
            orientation: orientation.into(),
        },
    }
}

fn frame<M: Serialize>(topic: &str, msg: M) -> String {
    // Serializing plain structs of finite-or-null numbers into a String cannot fail.
    serde_json::to_string(&PublishFrame {
        op: "publish",
        topic,
        msg,
    })
    .unwrap_or_default()
}

/// A complete `publish` frame carrying a PoseStamped.
pub fn pose_stamped_frame(
    topic: &str,
    header: &Header,
    position: &Vector3<f64>,
    orientation: &Rot,
    flavour: Flavour,
) -> String {
    frame(topic, pose_out(header, position, orientation, flavour))
}

/// A complete `publish` frame carrying a JointState.
pub fn joint_state_frame(topic: &str, js: &JointState, flavour: Flavour) -> String {
    #[derive(Serialize)]
    struct Js<'a> {
        header: HeaderOut<'a>,
        name: &'a [String],
        position: &'a [f64],
        velocity: &'a [f64],
        effort: &'a [f64],
    }
    frame(
        topic,
        Js {
            header: HeaderOut::new(&js.header, flavour),
            name: &js.name,
            position: &js.position,
            velocity: &js.velocity,
            effort: &js.effort,
        },
    )
}

/// The node's mapping report, published on `/iom/mapping` (type `iom_viz/Mapping`).
#[derive(Debug, Clone, PartialEq)]
pub struct Mapping {
    /// The master sample's header (stamp and ROS 1 `seq` of the sample it was computed from).
    pub header: Header,
    /// The node's output sequence number (counts every output set, held ones included).
    pub seq: u64,
    /// Method name (`iom`, `dmm`, ...).
    pub method: String,
    /// θ_min (rad): `None` for EPDM.
    pub theta_min: Option<f64>,
    /// The missing DoF κ used.
    pub kappa: Axis,
    /// d∠(R_s, R_sd) (rad).
    pub distance: f64,
    /// π − d∠(R_s, R⊥) for IOM; `None` otherwise.
    pub degenerate_margin: Option<f64>,
    /// Degeneracy status.
    pub status: Degeneracy,
    /// `true` when no master sample arrived within the stale timeout; R_sd is then held.
    pub stale: bool,
}

/// A complete `publish` frame carrying an `iom_viz/Mapping`.
pub fn mapping_frame(topic: &str, m: &Mapping, flavour: Flavour) -> String {
    #[derive(Serialize)]
    struct M<'a> {
        header: HeaderOut<'a>,
        seq: u64,
        method: &'a str,
        theta_min: Option<f64>,
        kappa: Xyz,
        distance: f64,
        degenerate_margin: Option<f64>,
        status: Degeneracy,
        degenerate: bool,
        stale: bool,
    }
    frame(
        topic,
        M {
            header: HeaderOut::new(&m.header, flavour),
            seq: m.seq,
            method: &m.method,
            theta_min: m.theta_min,
            kappa: (&m.kappa.into_inner()).into(),
            distance: m.distance,
            degenerate_margin: m.degenerate_margin,
            status: m.status,
            degenerate: m.status == Degeneracy::Degenerate,
            stale: m.stale,
        },
    )
}

/// A `status` frame (`{"op":"status","level":..,"msg":..,"id":..}`).
pub fn status_frame(level: Level, msg: &str, id: Option<&str>) -> String {
    #[derive(Serialize)]
    struct S<'a> {
        op: &'static str,
        level: &'static str,
        msg: &'a str,
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<&'a str>,
    }
    serde_json::to_string(&S {
        op: "status",
        level: level.as_str(),
        msg,
        id,
    })
    .unwrap_or_default()
}

/// A client-side `advertise` frame.
pub fn advertise_frame(topic: &str, msg_type: &str) -> String {
    serde_json::json!({"op": "advertise", "topic": topic, "type": msg_type}).to_string()
}

/// A client-side `subscribe` frame.
pub fn subscribe_frame(
    topic: &str,
    msg_type: Option<&str>,
    throttle_rate_ms: u32,
    queue_length: u32,
) -> String {
    let mut v = serde_json::json!({
        "op": "subscribe", "topic": topic,
        "throttle_rate": throttle_rate_ms, "queue_length": queue_length,
    });
    if let Some(t) = msg_type {
        v["type"] = Value::String(t.to_string());
    }
    v.to_string()
}

/// A frame the node sends, as seen by a client (`publish` or `status`).
#[derive(Debug, Clone, PartialEq)]
pub enum ServerFrame {
    /// A message on a topic.
    Publish {
        /// Topic.
        topic: String,
        /// The message.
        msg: Value,
    },
    /// A status report.
    Status {
        /// Level.
        level: Level,
        /// Text.
        msg: String,
        /// The id of the request it answers.
        id: Option<String>,
    },
}

/// Parse a frame received from a rosbridge server (client side).
pub fn parse_server_frame(text: &str) -> Result<ServerFrame, ProtocolError> {
    #[derive(Deserialize)]
    struct F {
        op: String,
        #[serde(default)]
        topic: Option<String>,
        #[serde(default)]
        msg: Option<Value>,
        #[serde(default)]
        level: Option<Level>,
        #[serde(default)]
        id: Option<Value>,
    }
    let v: Value = serde_json::from_str(text).map_err(|e| {
        ProtocolError::new(ErrorKind::MalformedJson, format!("malformed JSON: {e}"))
    })?;
    let f: F = from_value(v, "frame")?;
    match f.op.as_str() {
        "publish" => match (f.topic, f.msg) {
            (Some(topic), Some(msg)) => Ok(ServerFrame::Publish { topic, msg }),
            _ => Err(ProtocolError::new(
                ErrorKind::BadField,
                "publish without topic or msg",
            )),
        },
        "status" => Ok(ServerFrame::Status {
            level: f.level.unwrap_or(Level::Info),
            msg: match f.msg {
                Some(Value::String(s)) => s,
                Some(other) => other.to_string(),
                None => String::new(),
            },
            id: f.id.as_ref().and_then(id_to_string),
        }),
        other => Err(ProtocolError::new(
            ErrorKind::UnknownOp,
            format!("unexpected op {other:?} from server"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::so3;

    const NOW: Stamp = Stamp { sec: 7, nanosec: 5 };

    fn ros1_pose(q: [f64; 4]) -> String {
        format!(
            r#"{{"op":"publish","id":"p1","topic":"/iom/master_pose","msg":{{"header":{{"seq":3,"stamp":{{"secs":10,"nsecs":20}},"frame_id":"m"}},"pose":{{"position":{{"x":1,"y":2.5,"z":-3}},"orientation":{{"x":{},"y":{},"z":{},"w":{}}}}}}}}}"#,
            q[0], q[1], q[2], q[3]
        )
    }

    fn publish_msg(text: &str) -> Value {
        match parse_request(text).unwrap() {
            Request::Publish { msg, .. } => msg,
            other => panic!("not a publish: {other:?}"),
        }
    }

    #[test]
    fn ros1_pose_decodes_with_xyzw_order() {
        let s = (0.5f64).sqrt();
        let p = decode_pose_stamped(publish_msg(&ros1_pose([s, 0.0, 0.0, s])), NOW).unwrap();
        assert_eq!(p.header.seq, Some(3));
        assert_eq!(
            p.header.stamp,
            Stamp {
                sec: 10,
                nanosec: 20
            }
        );
        assert_eq!(p.header.frame_id, "m");
        assert_eq!(p.position, Vector3::new(1.0, 2.5, -3.0));
        // x = w = √½: 90° about x.
        let expect = so3::exp(&Vector3::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0));
        assert!(so3::distance(&p.orientation, &expect) < 1e-15);
    }

    #[test]
    fn ros2_pose_decodes_and_header_may_be_missing() {
        let t = r#"{"op":"publish","topic":"/a","msg":{"header":{"stamp":{"sec":4,"nanosec":999999999},"frame_id":""},"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        let p = decode_pose_stamped(publish_msg(t), NOW).unwrap();
        assert_eq!(p.header.seq, None);
        assert_eq!(p.header.stamp.nanosec, 999_999_999);
        let t = r#"{"op":"publish","topic":"/a","msg":{"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        let p = decode_pose_stamped(publish_msg(t), NOW).unwrap();
        assert_eq!(p.header.stamp, NOW);
    }

    #[test]
    fn bad_poses_are_typed_errors() {
        let zero = decode_pose_stamped(publish_msg(&ros1_pose([0.0; 4])), NOW).unwrap_err();
        assert_eq!(zero.kind, ErrorKind::BadValue);
        assert!(zero.msg.contains("zero quaternion"), "{zero}");
        let big =
            decode_pose_stamped(publish_msg(&ros1_pose([0.0, 0.0, 0.0, 2.0])), NOW).unwrap_err();
        assert!(big.msg.contains("norm"), "{big}");
        let t = r#"{"op":"publish","topic":"/a","msg":{"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"w":1}}}}"#;
        let e = decode_pose_stamped(publish_msg(t), NOW).unwrap_err();
        assert_eq!(e.kind, ErrorKind::BadField);
        assert!(
            e.msg.contains("msg.pose.orientation") && e.msg.contains("`z`"),
            "{e}"
        );
        let t = r#"{"op":"publish","topic":"/a","msg":{"pose":{"position":{"x":"1","y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        let e = decode_pose_stamped(publish_msg(t), NOW).unwrap_err();
        assert!(e.msg.contains("msg.pose.position.x"), "{e}");
        let t = r#"{"op":"publish","topic":"/a","msg":{"header":{"stamp":{"secs":1,"nsecs":1000000000}},"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        assert_eq!(
            decode_pose_stamped(publish_msg(t), NOW).unwrap_err().kind,
            ErrorKind::BadValue
        );
        let t = r#"{"op":"publish","topic":"/a","msg":{"header":{"stamp":{"secs":1,"nanosec":1}},"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        assert_eq!(
            decode_pose_stamped(publish_msg(t), NOW).unwrap_err().kind,
            ErrorKind::BadField
        );
    }

    #[test]
    fn request_errors() {
        let e = parse_request("{not json").unwrap_err();
        assert_eq!(e.kind, ErrorKind::MalformedJson);
        let e = parse_request("[1,2]").unwrap_err();
        assert_eq!(e.kind, ErrorKind::MalformedJson);
        let e = parse_request(r#"{"id":"x"}"#).unwrap_err();
        assert_eq!((e.kind, e.id.as_deref()), (ErrorKind::MissingOp, Some("x")));
        let e = parse_request(r#"{"op":"frobnicate","id":"y"}"#).unwrap_err();
        assert_eq!((e.kind, e.id.as_deref()), (ErrorKind::UnknownOp, Some("y")));
        let e = parse_request(r#"{"op":"call_service","service":"/x"}"#).unwrap_err();
        assert!(e.msg.contains("not supported"));
        let e = parse_request(r#"{"op":"subscribe","topic":5}"#).unwrap_err();
        assert_eq!(e.kind, ErrorKind::BadField);
        assert!(e.msg.contains("subscribe.topic"), "{e}");
        let e = parse_request(r#"{"op":"subscribe","topic":"/a","throttle_rate":-1}"#).unwrap_err();
        assert_eq!(e.kind, ErrorKind::BadField);
        let e =
            parse_request(r#"{"op":"subscribe","topic":"/a","compression":"png"}"#).unwrap_err();
        assert_eq!(e.kind, ErrorKind::Refused);
        let e = parse_request(r#"{"op":"publish","topic":"/a","msg":{"x":NaN}}"#).unwrap_err();
        assert_eq!(e.kind, ErrorKind::NonFinite);
        let e = parse_request(r#"{"op":"publish","topic":"/a","msg":{"x":1e999}}"#).unwrap_err();
        assert_eq!(e.kind, ErrorKind::NonFinite);
        let e = parse_request(r#"{"op":"publish","topic":"/a","msg":3}"#).unwrap_err();
        assert_eq!(e.kind, ErrorKind::BadField);
        let e = parse_request(r#"{"op":"publish","topic":"/a"}"#).unwrap_err();
        assert!(e.msg.contains("missing field `msg`"), "{e}");
    }

    #[test]
    fn requests_parse_with_extra_fields() {
        let r = parse_request(
            r#"{"op":"subscribe","id":"subscribe:/iom/mapping:1","type":"iom_viz/Mapping","topic":"/iom/mapping","compression":"none","throttle_rate":10,"queue_length":2,"fragment_size":null}"#,
        )
        .unwrap();
        assert_eq!(
            r,
            Request::Subscribe {
                id: Some("subscribe:/iom/mapping:1".into()),
                topic: "/iom/mapping".into(),
                msg_type: Some("iom_viz/Mapping".into()),
                throttle_rate_ms: 10,
                queue_length: 2,
            }
        );
        let r = parse_request(
            r#"{"op":"advertise","id":7,"topic":"/t","type":"std_msgs/Empty","latch":false,"queue_size":100}"#,
        )
        .unwrap();
        assert_eq!(r.id(), Some("7"));
        assert_eq!(r.op(), "advertise");
    }

    #[test]
    fn frames_round_trip_exactly() {
        let r = so3::exp(&Vector3::new(0.3, -1.2, 2.9));
        let h = Header {
            seq: Some(9),
            stamp: Stamp { sec: 1, nanosec: 2 },
            frame_id: "f".into(),
        };
        let p = Vector3::new(0.1, 0.2, 1e-300);
        for fl in [Flavour::Ros1, Flavour::Ros2] {
            let text = pose_stamped_frame("/t", &h, &p, &r, fl);
            let ServerFrame::Publish { topic, msg } = parse_server_frame(&text).unwrap() else {
                panic!()
            };
            assert_eq!(topic, "/t");
            let back = decode_pose_stamped(msg, NOW).unwrap();
            assert_eq!(back.position, p);
            assert_eq!(back.header.stamp, h.stamp);
            assert_eq!(
                back.header.seq,
                if fl == Flavour::Ros1 { Some(9) } else { None }
            );
            // ryu writes the shortest round-trip text, so the quaternion survives exactly
            // (up to the renormalisation in rot_from_wxyz, a few ulp).
            assert!(so3::distance(&back.orientation, &r) < 1e-15);
        }
    }

    #[test]
    fn joint_state_validation() {
        let ok = serde_json::json!({"name":["q4","q5"],"position":[0.1,0.2]});
        let js = decode_joint_state(ok, NOW).unwrap();
        assert_eq!(js.position_of("q5"), Some(0.2));
        let bad = serde_json::json!({"name":["q4","q5"],"position":[0.1]});
        assert_eq!(
            decode_joint_state(bad, NOW).unwrap_err().kind,
            ErrorKind::BadValue
        );
        let bad = serde_json::json!({"name":["q4","q4"],"position":[0.1,0.2]});
        assert!(decode_joint_state(bad, NOW).is_err());
        let bad = serde_json::json!({"name":["q4"],"position":[0.1],"velocity":[1,2]});
        assert!(decode_joint_state(bad, NOW).is_err());
        let bad = serde_json::json!({"position":[0.1]});
        assert_eq!(
            decode_joint_state(bad, NOW).unwrap_err().kind,
            ErrorKind::BadField
        );
    }

    #[test]
    fn status_frame_shape() {
        let s = status_frame(Level::Error, "bad \"x\"", Some("id1"));
        let v: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v["op"], "status");
        assert_eq!(v["level"], "error");
        assert_eq!(v["msg"], "bad \"x\"");
        assert_eq!(v["id"], "id1");
        let s = status_frame(Level::Warning, "w", None);
        assert!(!s.contains("\"id\""));
    }

    #[test]
    fn type_names() {
        for k in [
            MsgKind::PoseStamped,
            MsgKind::JointState,
            MsgKind::Empty,
            MsgKind::Mapping,
        ] {
            for f in [Flavour::Ros1, Flavour::Ros2] {
                assert_eq!(parse_type(k.type_name(f)), Some((k, f)));
            }
        }
        assert_eq!(parse_type("geometry_msgs/Pose"), None);
    }
}
