//! A documented subset of the rosbridge v2 protocol (see `docs/rosbridge.md`) and the
//! message types the IOM node speaks: `geometry_msgs/PoseStamped`, `sensor_msgs/JointState`,
//! `std_msgs/Empty` and the node's own `iom_viz/Mapping`.
//!
//! Pure: no sockets, no clocks, no tokio. The server, the clients and the tests all use it,
//! and it builds for `wasm32-unknown-unknown` so that the web app can reuse it.
//!
//! Incoming text is parsed in two steps so that every failure is typed and says where it
//! is: [`parse_request`] turns a frame into a [`ClientOp`] (or a [`ProtocolError`] naming
//! the op, the request id and the JSON path), then the `msg` of a `publish` is decoded by
//! the topic's type with [`decode_pose_stamped`], [`decode_joint_state`] or
//! [`decode_empty`].
//!
//! - [`types`]: type names, [`MsgKind`] and [`Flavour`];
//! - `messages`: [`Stamp`], [`Header`], [`PoseStamped`], [`JointState`], [`Mapping`],
//!   [`Level`];
//! - `error`: [`ProtocolError`] and its [`ErrorKind`];
//! - `request`: [`ClientOp`] and [`parse_request`], one parser per op;
//! - `decode`: a `publish`'s `msg` by type;
//! - `encode`: the frames the node sends;
//! - `client_frames`: the frames a client sends, and [`parse_server_frame`].

mod client_frames;
mod decode;
mod encode;
mod error;
mod messages;
mod request;
pub mod types;

pub use client_frames::{
    ServerFrame, advertise_frame, auth_token_frame, parse_server_frame, subscribe_frame,
};
pub use decode::{decode_empty, decode_joint_state, decode_pose_stamped};
pub use encode::{
    joint_state_frame, mapping_frame, pose_stamped_frame, pose_stamped_json, publish_frame,
    status_frame,
};
pub use error::{ErrorKind, ProtocolError};
pub use messages::{Header, JointState, Level, Mapping, PoseStamped, Stamp};
pub use request::{AuthCredential, ClientOp, MacAuth, parse_request};
pub use types::{Flavour, MsgKind, parse_type};
