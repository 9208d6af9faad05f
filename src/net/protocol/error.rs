//! Typed protocol errors: what kind of bad input, and where (op, request id, JSON path).

use std::fmt;

use serde::de::DeserializeOwned;
use serde_json::Value;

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

/// Deserialize `T` from a JSON value, with the JSON path of the first problem in the error.
pub(super) fn from_value<T: DeserializeOwned>(
    value: Value,
    what: &str,
) -> Result<T, ProtocolError> {
    serde_path_to_error::deserialize::<_, T>(value).map_err(|e| {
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
