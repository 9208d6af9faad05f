//! The rosbridge-v2 websocket server of the IOM node (tokio + tokio-tungstenite).
//!
//! Design (see `docs/rosbridge.md`):
//! - A master sample is mapped in the task that read it, under the node lock, and the
//!   output frames are pushed into every subscriber's outgoing queue before the lock is
//!   released, so outputs leave in mapping order and nothing waits for a socket.
//! - Each client has one bounded outgoing queue (drop oldest, counted, reported) and one
//!   writer; a slow or vanished client only ever loses its own oldest frames.
//! - Bad input gets a `status` error to that client alone; the connection stays open.
//! - Loopback by default; any other bind address needs a token unless `insecure`; an
//!   `Origin` header (browsers) must be on the allow-list.
//!
//! Where each part lives: `config` (configuration, validation, start errors), `queue` (a
//! client's outgoing queue and subscriptions), `state` (what all tasks share, fan-out),
//! `handshake` (admission and the `auth` check), `connection` (reader and writer loops),
//! `dispatch` (what each op does), `runtime` (tokio runtime modes, a server on its own
//! thread).

mod config;
mod connection;
mod dispatch;
mod handshake;
mod queue;
mod runtime;
mod state;

use std::collections::HashMap;
use std::future::Future;
use std::net::SocketAddr;
use std::pin::pin;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex, RwLock};
use std::time::{Duration, Instant};

use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinSet;

pub use config::{ServerConfig, ServerError};
pub use dispatch::MAX_TOPICS_PER_CLIENT;
pub use handshake::origin_allowed;
pub use runtime::{RunningServer, RuntimeMode, pin_current_thread};

use super::engine::NodeEngine;
use super::node::Node;
use super::stats::StatsSnapshot;
use connection::connection;
use queue::lock;
use state::{Counters, Shared};

/// A bound, not yet running server.
pub struct Server {
    listener: TcpListener,
    shared: Arc<Shared>,
}

/// A cheap handle to a running server: stats and shutdown.
#[derive(Clone)]
pub struct ServerHandle {
    shared: Arc<Shared>,
}

impl ServerHandle {
    /// A snapshot of the counters.
    pub fn stats(&self) -> StatsSnapshot {
        self.shared.stats()
    }

    /// The address the server listens on.
    pub fn local_addr(&self) -> SocketAddr {
        self.shared.local_addr
    }

    /// Hang a tap on the node (a recorder), or take it off with `None` (returned).
    pub fn set_tap(
        &self,
        tap: Option<Box<dyn super::node::NodeTap>>,
    ) -> Option<Box<dyn super::node::NodeTap>> {
        let mut node = lock(&self.shared.node);
        match tap {
            Some(t) => {
                node.set_tap(t);
                None
            }
            None => node.take_tap(),
        }
    }

    /// Ask the server to stop (clients get a close frame 1001 "going away").
    pub fn shutdown(&self) {
        self.shared.shutdown.send_replace(true);
    }
}

impl Server {
    /// Validate the configuration and bind the listening socket.
    pub async fn bind(
        cfg: ServerConfig,
        engine: Box<dyn NodeEngine>,
    ) -> Result<Server, ServerError> {
        cfg.validate()?;
        let listener = TcpListener::bind(cfg.bind)
            .await
            .map_err(|source| ServerError::Bind {
                addr: cfg.bind,
                source,
            })?;
        let local_addr = listener.local_addr().map_err(|source| ServerError::Bind {
            addr: cfg.bind,
            source,
        })?;
        let node = Node::new(engine, cfg.node.clone());
        let (shutdown, _) = watch::channel(false);
        Ok(Server {
            listener,
            shared: Arc::new(Shared {
                cfg,
                local_addr,
                node: Mutex::new(node),
                hub: RwLock::new(HashMap::new()),
                clients: Mutex::new(HashMap::new()),
                next_id: AtomicU64::new(1),
                counters: Counters::default(),
                running: AtomicBool::new(false),
                shutdown,
                start: Instant::now(),
            }),
        })
    }

    /// The bound address (resolves port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.shared.local_addr
    }

    /// A handle for stats and shutdown.
    pub fn handle(&self) -> ServerHandle {
        ServerHandle {
            shared: self.shared.clone(),
        }
    }

    /// Serve until `stop` completes or [`ServerHandle::shutdown`] is called, then close
    /// every client (1001) and wait up to 2 s for them.
    pub async fn run(self, stop: impl Future<Output = ()>) {
        let shared = self.shared;
        shared.running.store(true, Relaxed);
        let mut conns = JoinSet::new();
        let mut shutdown = shared.shutdown.subscribe();
        let timers = tokio::spawn(timer_task(shared.clone()));
        let mut stop = pin!(stop);
        loop {
            tokio::select! {
                _ = &mut stop => break,
                _ = async { let _ = shutdown.wait_for(|s| *s).await; } => break,
                acc = self.listener.accept() => match acc {
                    Ok((stream, addr)) => {
                        conns.spawn(connection(shared.clone(), stream, addr));
                    }
                    // Out of file descriptors and the like: back off instead of spinning.
                    Err(_) => tokio::time::sleep(Duration::from_millis(10)).await,
                },
                Some(_) = conns.join_next(), if !conns.is_empty() => {}
            }
        }
        shared.running.store(false, Relaxed);
        shared.shutdown.send_replace(true);
        drop(self.listener);
        let all = async { while conns.join_next().await.is_some() {} };
        if tokio::time::timeout(Duration::from_secs(2), all)
            .await
            .is_err()
        {
            conns.abort_all();
        }
        timers.abort();
    }
}

/// The stale watchdog (arrival mode) or the fixed-rate mapper.
async fn timer_task(shared: Arc<Shared>) {
    let period = match shared.cfg.rate_hz {
        Some(hz) => Duration::from_secs_f64(1.0 / hz),
        None => Duration::from_nanos(shared.cfg.node.stale_timeout_ns / 10)
            .max(Duration::from_millis(1)),
    };
    let mut iv = tokio::time::interval(period);
    iv.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        iv.tick().await;
        let now = shared.now_ns();
        let mut node = lock(&shared.node);
        let out = if shared.cfg.rate_hz.is_some() {
            node.tick(now)
        } else {
            node.check_stale(now)
        };
        if let Some(out) = out {
            shared.publish_outputs(&out);
        }
    }
}
