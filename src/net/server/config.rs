//! The server's configuration, its validation (the loopback-or-token rule) and the errors
//! of starting a server.

use std::net::{Ipv4Addr, SocketAddr};
use std::time::Duration;

use crate::net::names::DEFAULT_PORT;
use crate::net::node::NodeConfig;
use crate::net::protocol::Flavour;

/// Server configuration.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// Address to listen on (port 0: an ephemeral port, see [`Server::local_addr`]).
    pub bind: SocketAddr,
    /// Shared token; required (unless `insecure`) when `bind` is not a loopback address.
    pub token: Option<String>,
    /// Allow a non-loopback bind without a token.
    pub insecure: bool,
    /// Browser origins accepted besides loopback ones (`http://localhost:*`,
    /// `http://127.0.0.1:*`, `http://[::1]:*`, and https). `"*"` accepts any origin.
    /// Clients that send no `Origin` header (non-browsers) are not affected.
    pub allowed_origins: Vec<String>,
    /// Largest accepted incoming frame / message, bytes.
    pub max_frame_bytes: usize,
    /// Capacity of each client's outgoing queue, frames.
    pub client_queue: usize,
    /// Most clients at once.
    pub max_clients: usize,
    /// `None`: map each master sample as it arrives. `Some(hz)`: map the latest sample at
    /// this fixed rate (tokio timer: about 1 ms resolution).
    pub rate_hz: Option<f64>,
    /// Output flavour for subscriptions that name no type.
    pub default_flavour: Flavour,
    /// Node topics, stale timeout and output frame id.
    pub node: NodeConfig,
    /// Time allowed for the websocket handshake.
    pub handshake_timeout: Duration,
    /// With a token: time a connection may stay unauthenticated before it is closed
    /// (1008), so idle unauthenticated sockets cannot pile up.
    pub auth_timeout: Duration,
    /// Minimum time between two "dropped N frames" warnings to one client.
    pub drop_report_interval: Duration,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            bind: SocketAddr::from((Ipv4Addr::LOCALHOST, DEFAULT_PORT)),
            token: None,
            insecure: false,
            allowed_origins: Vec::new(),
            max_frame_bytes: 1 << 20,
            client_queue: 256,
            max_clients: 256,
            rate_hz: None,
            default_flavour: Flavour::Ros1,
            node: NodeConfig::default(),
            handshake_timeout: Duration::from_secs(5),
            auth_timeout: Duration::from_secs(10),
            drop_report_interval: Duration::from_secs(1),
        }
    }
}

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    /// A non-loopback bind without a token and without `insecure`.
    #[error(
        "refusing to listen on {0} (not loopback) without a token: pass --token T (clients \
         send {{\"op\":\"auth\",\"token\":T}} or connect with ?token=T) or --insecure"
    )]
    Insecure(SocketAddr),
    /// A configuration value out of range.
    #[error("bad server configuration: {0}")]
    Config(String),
    /// Binding the socket failed.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// The cause.
        source: std::io::Error,
    },
    /// The runtime could not be built.
    #[error("cannot start the server runtime: {0}")]
    Runtime(std::io::Error),
}

impl ServerConfig {
    /// Check the security rule and value ranges.
    pub fn validate(&self) -> Result<(), ServerError> {
        if !self.bind.ip().is_loopback() && self.token.is_none() && !self.insecure {
            return Err(ServerError::Insecure(self.bind));
        }
        if self.token.as_deref() == Some("") {
            return Err(ServerError::Config("the token must not be empty".into()));
        }
        if self.client_queue == 0 || self.max_clients == 0 || self.max_frame_bytes < 64 {
            return Err(ServerError::Config(
                "client queue and max clients must be ≥ 1, max frame ≥ 64 bytes".into(),
            ));
        }
        if let Some(hz) = self.rate_hz
            && !(hz.is_finite() && hz > 0.0 && hz <= 100_000.0)
        {
            return Err(ServerError::Config(format!(
                "rate must be in (0, 100000] Hz, got {hz}"
            )));
        }
        if self.node.stale_timeout_ns == 0 {
            return Err(ServerError::Config("stale timeout must be > 0".into()));
        }
        if self.auth_timeout.is_zero() {
            return Err(ServerError::Config("auth timeout must be > 0".into()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn security_rule() {
        let mut c = ServerConfig {
            bind: "0.0.0.0:9090".parse().unwrap(),
            ..Default::default()
        };
        assert!(matches!(c.validate(), Err(ServerError::Insecure(_))));
        c.token = Some("t".into());
        assert!(c.validate().is_ok());
        c.token = None;
        c.insecure = true;
        assert!(c.validate().is_ok());
        let c = ServerConfig {
            rate_hz: Some(f64::NAN),
            ..Default::default()
        };
        assert!(c.validate().is_err());
    }

    #[test]
    fn default_bind_is_the_named_default() {
        assert_eq!(
            ServerConfig::default().bind.to_string(),
            crate::net::names::DEFAULT_BIND
        );
    }
}
