//! The client's side of the protocol: the frames a client sends (`auth`, `advertise`,
//! `subscribe`) and the parsing of what a server sends back.

use serde::Deserialize;
use serde_json::Value;

use super::error::{ErrorKind, ProtocolError, from_value};
use super::messages::Level;
use super::request::id_to_string;

/// A client-side `auth` frame with this node's plain shared token.
pub fn auth_token_frame(token: &str) -> String {
    serde_json::json!({"op": "auth", "token": token}).to_string()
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
    // serde reads a struct from an array too ([op, topic, msg, ...] by field order);
    // a rosbridge frame is an object.
    if !v.is_object() {
        return Err(ProtocolError::new(
            ErrorKind::BadField,
            "a frame must be a JSON object",
        ));
    }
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
