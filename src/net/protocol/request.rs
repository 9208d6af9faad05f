//! Client requests: the ops of the subset as [`ClientOp`], and [`parse_request`] with one
//! parser per op. Every failure is a [`ProtocolError`] naming the op, the request id and
//! the JSON path.

use serde::Deserialize;
use serde_json::Value;

use super::error::{ErrorKind, ProtocolError, from_value};
use super::messages::Level;

/// One parsed client request: an op of the subset with its fields. (Not named `Request`:
/// that is tungstenite's HTTP handshake request, which the server also uses.)
#[derive(Debug, Clone, PartialEq)]
pub enum ClientOp {
    /// `advertise{topic, type}`: the client will publish on `topic`.
    Advertise {
        /// ClientOp id.
        id: Option<String>,
        /// Topic.
        topic: String,
        /// Type name.
        msg_type: String,
    },
    /// `unadvertise{topic}`.
    Unadvertise {
        /// ClientOp id.
        id: Option<String>,
        /// Topic.
        topic: String,
    },
    /// `publish{topic, msg}`: `msg` is decoded by the topic's type afterwards.
    Publish {
        /// ClientOp id.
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
        /// ClientOped type name; chooses the output flavour of the node's topics.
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
        /// ClientOp id.
        id: Option<String>,
        /// The threshold.
        level: Level,
    },
    /// `auth`: a plain shared token, or rosauth's MAC as rosbridge_server takes it.
    Auth {
        /// ClientOp id.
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

impl ClientOp {
    /// The op name.
    pub fn op(&self) -> &'static str {
        match self {
            ClientOp::Advertise { .. } => "advertise",
            ClientOp::Unadvertise { .. } => "unadvertise",
            ClientOp::Publish { .. } => "publish",
            ClientOp::Subscribe { .. } => "subscribe",
            ClientOp::Unsubscribe { .. } => "unsubscribe",
            ClientOp::SetLevel { .. } => "set_level",
            ClientOp::Auth { .. } => "auth",
        }
    }

    /// The request id.
    pub fn id(&self) -> Option<&str> {
        match self {
            ClientOp::Advertise { id, .. }
            | ClientOp::Unadvertise { id, .. }
            | ClientOp::Publish { id, .. }
            | ClientOp::Subscribe { id, .. }
            | ClientOp::Unsubscribe { id, .. }
            | ClientOp::SetLevel { id, .. }
            | ClientOp::Auth { id, .. } => id.as_deref(),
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

/// A rosbridge `id` as text: strings as they are, numbers and other JSON as JSON text.
pub(super) fn id_to_string(id: &Value) -> Option<String> {
    match id {
        Value::Null => None,
        Value::String(s) => Some(s.clone()),
        other => Some(other.to_string()),
    }
}

fn request_id(id: &Option<Value>) -> Option<String> {
    id.as_ref().and_then(id_to_string)
}

/// Parse a text frame into a client op.
///
/// Unknown fields are ignored (clients such as roslibpy send `latch`, `queue_size`,
/// `fragment_size`, ...). `compression` other than `"none"` is refused.
pub fn parse_request(text: &str) -> Result<ClientOp, ProtocolError> {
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

/// The fields of an op (the frame without `op`) by the op's name.
fn parse_op(op: &str, fields: Value) -> Result<ClientOp, ProtocolError> {
    match op {
        "advertise" => parse_advertise(fields),
        "unadvertise" => parse_unadvertise(fields),
        "publish" => parse_publish(fields),
        "subscribe" => parse_subscribe(fields),
        "unsubscribe" => parse_unsubscribe(fields),
        // `status_level` is the older spelling of `set_level`.
        "set_level" | "status_level" => parse_set_level(op, fields),
        "auth" => parse_auth(fields),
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

/// The fields of `unadvertise` and `unsubscribe`.
#[derive(Deserialize)]
struct TopicFields {
    #[serde(default)]
    id: Option<Value>,
    topic: String,
}

fn parse_advertise(fields: Value) -> Result<ClientOp, ProtocolError> {
    #[derive(Deserialize)]
    struct Advertise {
        #[serde(default)]
        id: Option<Value>,
        topic: String,
        #[serde(rename = "type")]
        msg_type: String,
    }
    let a: Advertise = from_value(fields, "advertise")?;
    Ok(ClientOp::Advertise {
        id: request_id(&a.id),
        topic: a.topic,
        msg_type: a.msg_type,
    })
}

fn parse_unadvertise(fields: Value) -> Result<ClientOp, ProtocolError> {
    let t: TopicFields = from_value(fields, "unadvertise")?;
    Ok(ClientOp::Unadvertise {
        id: request_id(&t.id),
        topic: t.topic,
    })
}

fn parse_publish(fields: Value) -> Result<ClientOp, ProtocolError> {
    #[derive(Deserialize)]
    struct Publish {
        #[serde(default)]
        id: Option<Value>,
        topic: String,
        msg: Value,
    }
    let p: Publish = from_value(fields, "publish")?;
    if !p.msg.is_object() {
        return Err(ProtocolError::new(
            ErrorKind::BadField,
            "publish.msg: must be a JSON object",
        ));
    }
    Ok(ClientOp::Publish {
        id: request_id(&p.id),
        topic: p.topic,
        msg: p.msg,
    })
}

fn parse_subscribe(fields: Value) -> Result<ClientOp, ProtocolError> {
    #[derive(Deserialize)]
    struct Subscribe {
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
    let s: Subscribe = from_value(fields, "subscribe")?;
    if let Some(c) = &s.compression
        && c != "none"
    {
        return Err(ProtocolError::new(
            ErrorKind::Refused,
            format!("compression {c:?} is not supported; use \"none\""),
        ));
    }
    Ok(ClientOp::Subscribe {
        id: request_id(&s.id),
        topic: s.topic,
        msg_type: s.msg_type,
        throttle_rate_ms: s.throttle_rate.unwrap_or(0),
        queue_length: s.queue_length.unwrap_or(0),
    })
}

fn parse_unsubscribe(fields: Value) -> Result<ClientOp, ProtocolError> {
    let t: TopicFields = from_value(fields, "unsubscribe")?;
    Ok(ClientOp::Unsubscribe {
        id: request_id(&t.id),
        topic: t.topic,
    })
}

/// `op` is the spelling the client used, so errors name it.
fn parse_set_level(op: &str, fields: Value) -> Result<ClientOp, ProtocolError> {
    #[derive(Deserialize)]
    struct SetLevel {
        #[serde(default)]
        id: Option<Value>,
        level: Level,
    }
    let l: SetLevel = from_value(fields, op)?;
    Ok(ClientOp::SetLevel {
        id: request_id(&l.id),
        level: l.level,
    })
}

fn parse_auth(fields: Value) -> Result<ClientOp, ProtocolError> {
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
    let a: Auth = from_value(fields, "auth")?;
    let credential = match (a.token, a.mac) {
        (Some(token), _) => AuthCredential::Token(token),
        (None, Some(mac)) => {
            let missing = |field: &str| {
                ProtocolError::new(
                    ErrorKind::BadField,
                    format!(
                        "auth.{field}: missing (rosauth's MAC needs mac, client, dest, \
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
    Ok(ClientOp::Auth {
        id: request_id(&a.id),
        credential,
    })
}

/// Whole seconds of a rosbridge time value: a number, or `{secs, nsecs}` / `{sec, nanosec}`.
fn time_secs(value: &Value, what: &str) -> Result<i64, ProtocolError> {
    let bad = || {
        ProtocolError::new(
            ErrorKind::BadField,
            format!("auth.{what}: expected seconds (a number or {{secs, nsecs}})"),
        )
    };
    let secs = match value {
        Value::Number(number) => number.as_f64().ok_or_else(bad)?,
        Value::Object(o) => o
            .get("secs")
            .or_else(|| o.get("sec"))
            .and_then(Value::as_f64)
            .ok_or_else(bad)?,
        _ => return Err(bad()),
    };
    if !secs.is_finite() || secs.abs() > 1e15 {
        return Err(bad());
    }
    Ok(secs.trunc() as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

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
            ClientOp::Subscribe {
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
}
