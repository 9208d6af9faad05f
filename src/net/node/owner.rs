//! The one-master rule's state: who owns the master input, since when, how often others
//! were refused and how often ownership changed hands (see the node's module docs).

use crate::net::engine::EngineError;

/// A client as the node sees it: the server's id for it and its peer address (only for
/// messages and stats).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClientRef {
    /// Server-assigned id, unique for the server's lifetime.
    pub id: u64,
    /// Peer address, e.g. `127.0.0.1:54012`.
    pub addr: String,
}

impl std::fmt::Display for ClientRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "client {} ({})", self.id, self.addr)
    }
}

/// The client whose master samples the node maps.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MasterOwner {
    /// The owner.
    pub client: ClientRef,
    /// When it became the owner (the caller's clock, ns).
    pub since_ns: u64,
    /// Its last accepted sample (or the takeover), ns: ownership lapses one stale timeout
    /// after it.
    pub last_ns: u64,
}

/// Why a master sample was not mapped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MasterError {
    /// Another client owns the master input.
    #[error(
        "master owned by {} since {:.3} s (node clock); samples from other clients are \
         refused until it disconnects, sends none for {:.3} s, or an authenticated client \
         publishes on the take-over topic",
        owner.client,
        owner.since_ns as f64 * 1e-9,
        *stale_timeout_ns as f64 * 1e-9
    )]
    NotOwner {
        /// The owner.
        owner: MasterOwner,
        /// The stale timeout after which ownership lapses, ns.
        stale_timeout_ns: u64,
    },
    /// The engine refused the sample.
    #[error("the engine refused the sample: {0}")]
    Engine(#[from] EngineError),
}

/// Why a takeover was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum TakeoverError {
    /// The server checks no token, or the client is not authenticated: anyone could take
    /// the master, which is what the rule is there to prevent.
    #[error(
        "taking the master over needs a server run with a token (--token) and an \
         authenticated client"
    )]
    NotAuthenticated,
}

/// The master input's ownership (pure; time is the caller's clock in ns).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(super) struct Ownership {
    /// The owner, if any.
    pub(super) owner: Option<MasterOwner>,
    /// Samples refused because another client owned the master input.
    pub(super) contention: u64,
    /// New owners after the first.
    pub(super) handovers: u64,
    /// Some client owned the master input once: the next new owner is a handover.
    ever_owned: bool,
}

impl Ownership {
    /// The owner's client id, if any.
    pub(super) fn owner_id(&self) -> Option<u64> {
        self.owner.as_ref().map(|o| o.client.id)
    }

    /// Whether `from` may publish master samples now: the owner, or anyone while there is
    /// no owner or the owner's last sample is older than the stale timeout (the same rule
    /// as the node's stale input: at exactly the timeout the owner still holds it). A
    /// refusal is counted.
    pub(super) fn admit(
        &mut self,
        from: &ClientRef,
        now_ns: u64,
        stale_timeout_ns: u64,
    ) -> Result<(), MasterError> {
        match &self.owner {
            Some(o)
                if o.client.id != from.id
                    && now_ns.saturating_sub(o.last_ns) <= stale_timeout_ns =>
            {
                self.contention += 1;
                Err(MasterError::NotOwner {
                    owner: o.clone(),
                    stale_timeout_ns,
                })
            }
            _ => Ok(()),
        }
    }

    /// Record an accepted sample (or a takeover) of `from`: it owns the master input from
    /// now on.
    pub(super) fn claim(&mut self, from: &ClientRef, now_ns: u64) {
        match &mut self.owner {
            Some(o) if o.client.id == from.id => o.last_ns = now_ns,
            _ => {
                if self.ever_owned {
                    self.handovers += 1;
                }
                self.ever_owned = true;
                self.owner = Some(MasterOwner {
                    client: from.clone(),
                    since_ns: now_ns,
                    last_ns: now_ns,
                });
            }
        }
    }

    /// Client `id` disconnected: if it owned the master input, nobody does now.
    pub(super) fn release(&mut self, id: u64) {
        if self.owner_id() == Some(id) {
            self.owner = None;
        }
    }
}
