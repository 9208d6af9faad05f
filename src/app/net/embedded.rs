//! The embedded rosbridge server (native, feature `net`) and an engine wrapper that hands
//! the app each master pose it receives.
use std::sync::{Arc, Mutex};

use crate::geometry::Method;
use crate::net::engine::{
    EngineError, EngineOutput, NodeEngine, SessionEngine, SimEngine, SimEngineConfig,
    StampedMasterSample,
};
use crate::net::live::{LiveStats, MasterPose};
use crate::net::protocol::JointState;
use crate::net::server::{RunningServer, ServerConfig};
use crate::net::stats::{Rates, StatsSnapshot};
use crate::robot::TeleopMan;
use crate::session::SessionConfig;

/// Which engine the embedded node runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EngineKind {
    /// An ideal slave that reaches R_sd at once (`serve --engine ideal`).
    #[default]
    Ideal,
    /// The simulated Teleop-Man with its controller (`serve --engine session`).
    TeleopMan,
}

impl EngineKind {
    /// A label for the UI.
    pub fn label(self) -> &'static str {
        match self {
            EngineKind::Ideal => "ideal slave",
            EngineKind::TeleopMan => "Teleop-Man (simulated)",
        }
    }
}

/// What the panel sets before starting the server.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EmbeddedOptions {
    /// Bind address.
    pub bind: String,
    /// Shared token (empty: none; required for a non-loopback bind).
    pub token: String,
    /// Browser origins accepted besides loopback, comma separated.
    pub origins: String,
    /// The node's engine.
    pub engine: EngineKind,
    /// How long without a master sample before the node holds and the master's owner
    /// lapses, s (`None`: the node's default, 100 ms).
    pub stale_timeout_s: Option<f64>,
}

/// The node's own engine, plus a copy of the latest valid master pose.
struct TapEngine {
    inner: Box<dyn NodeEngine>,
    last: Arc<Mutex<Option<MasterPose>>>,
}

impl NodeEngine for TapEngine {
    fn method(&self) -> Method {
        self.inner.method()
    }
    fn step(&mut self, s: &StampedMasterSample) -> Result<EngineOutput, EngineError> {
        let out = self.inner.step(s)?;
        if let Ok(mut g) = self.last.lock() {
            *g = Some(MasterPose { p: s.p_m, r: s.r_m });
        }
        Ok(out)
    }
    fn joint_states(&mut self, js: &JointState) -> Result<String, EngineError> {
        self.inner.joint_states(js)
    }
    fn reclutch(&mut self) {
        self.inner.reclutch()
    }
    fn describe(&self) -> String {
        format!("app: {}", self.inner.describe())
    }
}

/// A running embedded server and its latest stats.
pub struct Embedded {
    server: RunningServer,
    last: Arc<Mutex<Option<MasterPose>>>,
    /// Latest snapshot.
    pub stats: StatsSnapshot,
    prev: StatsSnapshot,
    /// Rates between the last two snapshots.
    pub rates: Rates,
    taken_at: f64,
    seen_samples: u64,
}

impl Embedded {
    /// Bind and start (two runtime threads: the app's frame loop is the other user).
    pub fn start(opts: &EmbeddedOptions, method: Method, now: f64) -> Result<Self, String> {
        let bind = opts
            .bind
            .trim()
            .parse()
            .map_err(|e| format!("bind address {:?}: {e}", opts.bind))?;
        let token = opts.token.trim();
        let mut cfg = ServerConfig {
            bind,
            token: (!token.is_empty()).then(|| token.to_string()),
            allowed_origins: opts
                .origins
                .split(',')
                .map(str::trim)
                .filter(|o| !o.is_empty())
                .map(String::from)
                .collect(),
            ..Default::default()
        };
        if let Some(s) = opts.stale_timeout_s.filter(|s| s.is_finite() && *s > 0.0) {
            cfg.node.stale_timeout_ns = (s * 1e9) as u64;
        }
        let inner: Box<dyn NodeEngine> = match opts.engine {
            EngineKind::Ideal => Box::new(SimEngine::new(SimEngineConfig {
                method,
                ..Default::default()
            })),
            EngineKind::TeleopMan => Box::new(
                SessionEngine::new(
                    SessionConfig::default(),
                    method,
                    TeleopMan::HOME,
                    SessionEngine::default_joint_names(),
                )
                .map_err(|e| e.to_string())?,
            ),
        };
        let last = Arc::new(Mutex::new(None));
        let engine = TapEngine {
            inner,
            last: last.clone(),
        };
        let server = RunningServer::spawn(cfg, Box::new(engine), 2).map_err(|e| e.to_string())?;
        let stats = server.handle().stats();
        Ok(Self {
            server,
            last,
            prev: stats.clone(),
            rates: Rates::between(&stats, &stats),
            stats,
            taken_at: now,
            seen_samples: 0,
        })
    }

    /// Refresh stats every half second; the newest master pose if a new one arrived.
    pub fn poll(&mut self, now: f64) -> Option<MasterPose> {
        if now - self.taken_at >= LiveStats::WINDOW {
            let s = self.server.handle().stats();
            self.prev = std::mem::replace(&mut self.stats, s);
            self.rates = Rates::between(&self.prev, &self.stats);
            self.taken_at = now;
        }
        let n = self.server.handle().stats().master_samples;
        if n == self.seen_samples {
            return None;
        }
        self.seen_samples = n;
        self.last.lock().ok().and_then(|g| *g)
    }

    /// Stop and wait for the server thread.
    pub fn stop(self) {
        self.server.stop();
    }
}
