//! The network node: a documented subset of rosbridge v2 over websockets (issue 6).
//!
//! - [`protocol`]: the message shapes and parsing (pure; also for the web client).
//! - [`engine`]: the seam between the node and what maps a master sample.
//! - [`node`]: topics, output sets and the stale-input rule (pure).
//! - [`stats`]: counter snapshots for the stats API.
//! - `auth` (feature `net`, native only): token and rosauth-MAC checks of the `auth` op.
//! - `server` (feature `net`, native only): the tokio + tokio-tungstenite server.
//! - `client` (feature `ws-client`): a poll-based rosbridge client (ewebsock), native and web.
//! - `pace` (feature `net`): a precise sample clock for `master-sim` and the latency bench.
//!
//! The subset is documented in `docs/rosbridge.md`.

#[cfg(all(feature = "net", not(target_arch = "wasm32")))]
pub mod auth;
#[cfg(feature = "ws-client")]
pub mod client;
pub mod engine;
pub mod motion;
pub mod node;
#[cfg(all(feature = "net", not(target_arch = "wasm32")))]
pub mod pace;
pub mod protocol;
#[cfg(all(feature = "net", not(target_arch = "wasm32")))]
pub mod server;
pub mod stats;
