//! The state every task of a server shares: the node, the topic → subscribers hub, the
//! clients and the counters; fan-out of frames to subscribers.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use tokio::sync::watch;

use super::config::ServerConfig;
use super::queue::{Client, LazyFrames, lock};
use crate::net::node::{InputState, Node, OutputSet};
use crate::net::protocol::{Flavour, Stamp};
use crate::net::stats::{ClientSnapshot, MasterOwnerSnapshot, StatsSnapshot};

/// Server-wide counters of the stats API.
#[derive(Default)]
pub(super) struct Counters {
    pub(super) clients_total: AtomicU64,
    pub(super) rejected: AtomicU64,
    pub(super) msgs_in: AtomicU64,
    pub(super) msgs_out: AtomicU64,
    pub(super) dropped: AtomicU64,
    pub(super) errors: AtomicU64,
    pub(super) master_samples: AtomicU64,
    pub(super) outputs: AtomicU64,
}

/// What every task of a server shares.
pub(super) struct Shared {
    pub(super) cfg: ServerConfig,
    pub(super) local_addr: SocketAddr,
    pub(super) node: Mutex<Node>,
    /// topic → subscribed clients.
    pub(super) hub: RwLock<HashMap<String, Vec<Arc<Client>>>>,
    pub(super) clients: Mutex<HashMap<u64, Arc<Client>>>,
    pub(super) next_id: AtomicU64,
    pub(super) counters: Counters,
    pub(super) running: AtomicBool,
    pub(super) shutdown: watch::Sender<bool>,
    pub(super) start: Instant,
}

impl Shared {
    pub(super) fn now_ns(&self) -> u64 {
        u64::try_from(self.start.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }

    pub(super) fn has_subscribers(&self, topic: &str) -> bool {
        self.hub
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .get(topic)
            .is_some_and(|v| !v.is_empty())
    }

    pub(super) fn fan_out(&self, topic: &str, make: &dyn Fn(Flavour) -> String) {
        let hub = self.hub.read().unwrap_or_else(|e| e.into_inner());
        let Some(subs) = hub.get(topic) else {
            return;
        };
        let frames = LazyFrames::new(make);
        let now = Instant::now();
        for c in subs {
            c.deliver(topic, &frames, now, &self.counters.dropped);
        }
    }

    pub(super) fn publish_outputs(&self, out: &OutputSet) {
        self.counters.outputs.fetch_add(1, Relaxed);
        let topics = &self.cfg.node.topics;
        for topic in [
            &topics.slave_pose_desired,
            &topics.slave_pose,
            &topics.mapping,
        ] {
            self.fan_out(topic, &|fl| {
                out.frame(topics, topic, fl).unwrap_or_default()
            });
        }
    }

    pub(super) fn stats(&self) -> StatsSnapshot {
        let now_ns = self.now_ns();
        let (engine, input, stale_events, owner, contention, handovers) = {
            let n = lock(&self.node);
            let input = match n.input_state() {
                InputState::Waiting => "waiting",
                InputState::Live => "live",
                InputState::Stale => "stale",
            };
            let owner = n.master_owner().map(|o| MasterOwnerSnapshot {
                id: o.client.id,
                addr: o.client.addr.clone(),
                since_secs: o.since_ns as f64 * 1e-9,
                idle_secs: now_ns.saturating_sub(o.last_ns) as f64 * 1e-9,
            });
            (
                n.describe(),
                input,
                n.stale_events(),
                owner,
                n.master_contention(),
                n.master_handovers(),
            )
        };
        let mut per_client: Vec<ClientSnapshot> =
            lock(&self.clients).values().map(|c| c.snapshot()).collect();
        per_client.sort_by_key(|c| c.id);
        let c = &self.counters;
        StatsSnapshot {
            running: self.running.load(Relaxed),
            local_addr: self.local_addr.to_string(),
            uptime_secs: self.start.elapsed().as_secs_f64(),
            engine,
            clients: per_client.len(),
            clients_total: c.clients_total.load(Relaxed),
            rejected: c.rejected.load(Relaxed),
            msgs_in: c.msgs_in.load(Relaxed),
            msgs_out: c.msgs_out.load(Relaxed),
            dropped: c.dropped.load(Relaxed),
            errors: c.errors.load(Relaxed),
            master_samples: c.master_samples.load(Relaxed),
            master_owner: owner,
            master_contention: contention,
            master_handovers: handovers,
            allow_multiple_masters: self.cfg.node.allow_multiple_masters,
            outputs: c.outputs.load(Relaxed),
            input,
            stale_events,
            per_client,
        }
    }
}

/// The wall-clock time, filling a missing header as rosbridge does.
pub(super) fn wall_stamp() -> Stamp {
    Stamp::from_nanos(
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0),
    )
}
