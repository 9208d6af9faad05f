//! Plain snapshots of the server's counters, for the stats API (`ServerHandle::stats`), the
//! headless node's log line and an app panel. Pure data: builds everywhere.

use serde::Serialize;

/// One client, as seen by the server.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ClientSnapshot {
    /// Server-assigned id.
    pub id: u64,
    /// Peer address.
    pub addr: String,
    /// Topics it subscribes to.
    pub subscriptions: Vec<String>,
    /// Frames waiting in its outgoing queue.
    pub queued: usize,
    /// Frames received from it.
    pub msgs_in: u64,
    /// Frames sent to it.
    pub msgs_out: u64,
    /// Frames dropped for it (queue full: oldest first; throttled subscriptions overflowing).
    pub dropped: u64,
    /// Bad-input status errors sent to it.
    pub errors: u64,
}

/// The client whose master samples the node maps.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MasterOwnerSnapshot {
    /// Server-assigned id of the client.
    pub id: u64,
    /// Its peer address.
    pub addr: String,
    /// When it became the owner, seconds since the server started.
    pub since_secs: f64,
    /// Seconds since its last accepted sample (or its takeover).
    pub idle_secs: f64,
}

/// The whole server.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StatsSnapshot {
    /// Listening and accepting.
    pub running: bool,
    /// The bound address.
    pub local_addr: String,
    /// Seconds since start.
    pub uptime_secs: f64,
    /// The engine's description.
    pub engine: String,
    /// Clients connected now.
    pub clients: usize,
    /// Clients accepted since start.
    pub clients_total: u64,
    /// Handshakes refused (origin, token, too many clients, bad handshake).
    pub rejected: u64,
    /// Frames received from all clients.
    pub msgs_in: u64,
    /// Frames sent to all clients.
    pub msgs_out: u64,
    /// Frames dropped by all outgoing queues.
    pub dropped: u64,
    /// Status errors sent for bad input.
    pub errors: u64,
    /// Valid master samples received (refused ones included).
    pub master_samples: u64,
    /// The master owner now (`None`: none yet, or it disconnected). With multiple masters
    /// allowed: the last client that published.
    pub master_owner: Option<MasterOwnerSnapshot>,
    /// Master samples refused because another client owned the master input.
    pub master_contention: u64,
    /// Times the master input got a new owner after the first.
    pub master_handovers: u64,
    /// Every client's master samples are mapped (`--allow-multiple-masters`).
    pub allow_multiple_masters: bool,
    /// Output sets published (held ones included).
    pub outputs: u64,
    /// `"waiting"`, `"live"` or `"stale"`.
    pub input: &'static str,
    /// How many times the input went stale.
    pub stale_events: u64,
    /// Per-client detail.
    pub per_client: Vec<ClientSnapshot>,
}

/// Rates between two snapshots (per second), for a panel or a log line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rates {
    /// Frames in per second.
    pub msgs_in_hz: f64,
    /// Frames out per second.
    pub msgs_out_hz: f64,
    /// Master samples per second.
    pub master_hz: f64,
    /// Drops per second.
    pub dropped_hz: f64,
    /// Errors per second.
    pub errors_hz: f64,
}

impl Rates {
    /// Rates from `earlier` to `later`; zero when no time passed.
    pub fn between(earlier: &StatsSnapshot, later: &StatsSnapshot) -> Rates {
        let dt = later.uptime_secs - earlier.uptime_secs;
        let r = |x: u64, y: u64| {
            if dt > 0.0 {
                y.saturating_sub(x) as f64 / dt
            } else {
                0.0
            }
        };
        Rates {
            msgs_in_hz: r(earlier.msgs_in, later.msgs_in),
            msgs_out_hz: r(earlier.msgs_out, later.msgs_out),
            master_hz: r(earlier.master_samples, later.master_samples),
            dropped_hz: r(earlier.dropped, later.dropped),
            errors_hz: r(earlier.errors, later.errors),
        }
    }
}
