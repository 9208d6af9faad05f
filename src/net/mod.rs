//! The network node: a documented subset of rosbridge v2 over websockets.
//!
//! - [`names`]: the default port, address and topic names (pure).
//! - [`protocol`]: the message shapes and parsing (pure; also for the web client).
//! - [`engine`]: the seam between the node and what maps a master sample.
//! - [`node`]: topics, output sets and the stale-input rule (pure).
//! - [`stats`]: counter snapshots for the stats API.
//! - [`live`]: what a client sees of a stream of master poses: count, rate, connection
//!   state (pure; the app's network panel shows it).
//! - `auth` (feature `net`, native only): token and rosauth-MAC checks of the `auth` op.
//! - `server` (feature `net`, native only): the tokio + tokio-tungstenite server.
//! - `client` (feature `ws-client`): a poll-based rosbridge client (ewebsock), native and web.
//! - [`reconnect`]: the back-off schedule of the clients that reconnect (pure).
//! - `bridge` (feature `net`, native only): the node as a client of another rosbridge
//!   server (a robot's `rosbridge_server`), for `iom-viz bridge`.
//! - `pace` (feature `net`, native only): a precise sample clock for `master-sim` and the
//!   latency bench.
//!
//! The operator motions `master-sim` plays are in the session layer
//! ([`crate::session::script::motion`]). The subset is documented in `docs/rosbridge.md`.

#[cfg(native_net)]
pub mod auth;
#[cfg(native_net)]
pub mod bridge;
#[cfg(feature = "ws-client")]
pub mod client;
pub mod engine;
pub mod live;
pub mod names;
pub mod node;
#[cfg(native_net)]
pub mod pace;
pub mod protocol;
pub mod reconnect;
#[cfg(native_net)]
pub mod server;
pub mod stats;
