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

use std::cell::OnceCell;
use std::collections::{HashMap, VecDeque};
use std::future::Future;
use std::net::SocketAddr;
use std::pin::pin;
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex, MutexGuard, RwLock};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use futures_util::{SinkExt, StreamExt};
use serde_json::Value;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Notify, watch};
use tokio::task::JoinSet;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{StatusCode, Uri};
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::tungstenite::protocol::{CloseFrame, WebSocketConfig};
use tokio_tungstenite::tungstenite::{self, Message, Utf8Bytes};

use super::engine::{MasterSample, NodeEngine};
use super::node::{InputState, Node, NodeConfig, OutputSet, TopicRole};
use super::protocol::{
    self, AuthCredential, ErrorKind, Flavour, Level, MsgKind, ProtocolError, Request as RbRequest,
    Stamp, parse_request, parse_type, status_frame,
};
use super::stats::{ClientSnapshot, StatsSnapshot};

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
            bind: SocketAddr::from(([127, 0, 0, 1], 9090)),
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

// ------------------------------------------------------------------ per-client queue

#[derive(Debug, Clone, PartialEq)]
struct SubRequest {
    id: Option<String>,
    throttle: Duration,
    queue_length: usize,
}

#[derive(Debug)]
struct SubState {
    flavour: Flavour,
    requests: Vec<SubRequest>,
    /// Effective options: rosbridge merges several subscriptions of one topic with the
    /// smallest throttle and the largest queue.
    throttle: Duration,
    queue_length: usize,
    last_sent: Option<Instant>,
    pending: VecDeque<Utf8Bytes>,
}

impl SubState {
    fn recompute(&mut self) {
        self.throttle = self
            .requests
            .iter()
            .map(|r| r.throttle)
            .min()
            .unwrap_or_default();
        self.queue_length = self
            .requests
            .iter()
            .map(|r| r.queue_length)
            .max()
            .unwrap_or(0);
        while self.pending.len() > self.queue_length {
            self.pending.pop_front();
        }
    }
}

#[derive(Debug)]
struct OutQueue {
    frames: VecDeque<Utf8Bytes>,
    cap: usize,
    subs: HashMap<String, SubState>,
    unreported_drops: u64,
    last_drop_report: Option<Instant>,
    close: Option<CloseFrame>,
}

struct Client {
    id: u64,
    addr: SocketAddr,
    q: Mutex<OutQueue>,
    notify: Notify,
    level: AtomicU8,
    msgs_in: AtomicU64,
    msgs_out: AtomicU64,
    dropped: AtomicU64,
    errors: AtomicU64,
}

fn level_to_u8(l: Level) -> u8 {
    match l {
        Level::None => 0,
        Level::Error => 1,
        Level::Warning => 2,
        Level::Info => 3,
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding a lock would be a bug; keep serving rather than cascade.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Client {
    fn new(id: u64, addr: SocketAddr, cap: usize) -> Self {
        Self {
            id,
            addr,
            q: Mutex::new(OutQueue {
                frames: VecDeque::with_capacity(cap.min(1024)),
                cap,
                subs: HashMap::new(),
                unreported_drops: 0,
                last_drop_report: None,
                close: None,
            }),
            notify: Notify::new(),
            // rosbridge's default status level is "error"; drop reports are warnings, so
            // this node starts at "warning" to make them visible without a set_level.
            level: AtomicU8::new(level_to_u8(Level::Warning)),
            msgs_in: AtomicU64::new(0),
            msgs_out: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            errors: AtomicU64::new(0),
        }
    }

    fn push_locked(&self, q: &mut OutQueue, f: Utf8Bytes, total_drops: &AtomicU64) {
        if q.frames.len() >= q.cap {
            q.frames.pop_front();
            q.unreported_drops += 1;
            self.dropped.fetch_add(1, Relaxed);
            total_drops.fetch_add(1, Relaxed);
        }
        q.frames.push_back(f);
    }

    /// Queue a frame for this client (status replies, relays without a subscription state).
    fn push(&self, f: Utf8Bytes, total_drops: &AtomicU64) {
        {
            let mut q = lock(&self.q);
            if q.close.is_some() {
                return;
            }
            self.push_locked(&mut q, f, total_drops);
        }
        self.notify.notify_one();
    }

    fn status(&self, level: Level, msg: &str, id: Option<&str>, total_drops: &AtomicU64) {
        if level_to_u8(level) <= self.level.load(Relaxed) {
            self.push(status_frame(level, msg, id).into(), total_drops);
        }
    }

    /// Deliver a topic frame, honouring this client's throttle for the topic.
    fn deliver(&self, topic: &str, frames: &LazyFrames<'_>, now: Instant, total_drops: &AtomicU64) {
        let mut q = lock(&self.q);
        if q.close.is_some() {
            return;
        }
        let Some(sub) = q.subs.get_mut(topic) else {
            return;
        };
        let f = frames.get(sub.flavour);
        let mut direct = None;
        if sub.throttle.is_zero() {
            direct = Some(f);
        } else {
            let due = sub
                .last_sent
                .is_none_or(|t| now.duration_since(t) >= sub.throttle);
            if due && sub.pending.is_empty() {
                sub.last_sent = Some(now);
                direct = Some(f);
            } else if sub.queue_length > 0 {
                if sub.pending.len() >= sub.queue_length {
                    sub.pending.pop_front();
                    self.dropped.fetch_add(1, Relaxed);
                    total_drops.fetch_add(1, Relaxed);
                }
                sub.pending.push_back(f);
            }
            // queue_length 0: a message inside the throttle interval is skipped, as in
            // rosbridge; skipping by request is not counted as a drop.
        }
        let wake = direct.is_some() || !sub.pending.is_empty();
        if let Some(f) = direct {
            self.push_locked(&mut q, f, total_drops);
        }
        drop(q);
        if wake {
            self.notify.notify_one();
        }
    }

    /// Move what is ready into `out`; the next time a throttled frame becomes due.
    fn take(&self, out: &mut Vec<Utf8Bytes>, now: Instant, report_every: Duration) -> Take {
        let mut q = lock(&self.q);
        if q.unreported_drops > 0
            && q.last_drop_report
                .is_none_or(|t| now.duration_since(t) >= report_every)
            && level_to_u8(Level::Warning) <= self.level.load(Relaxed)
        {
            let n = q.unreported_drops;
            q.unreported_drops = 0;
            q.last_drop_report = Some(now);
            out.push(
                status_frame(
                    Level::Warning,
                    &format!("slow client: dropped the {n} oldest outgoing messages"),
                    None,
                )
                .into(),
            );
        }
        out.extend(q.frames.drain(..));
        let mut next_due: Option<Instant> = None;
        for sub in q.subs.values_mut() {
            if sub.pending.is_empty() {
                continue;
            }
            let due_at = sub.last_sent.map_or(now, |t| t + sub.throttle);
            if due_at <= now
                && let Some(f) = sub.pending.pop_front()
            {
                out.push(f);
                sub.last_sent = Some(now);
            }
            if !sub.pending.is_empty() {
                let t = sub.last_sent.map_or(now, |t| t + sub.throttle);
                next_due = Some(next_due.map_or(t, |n| n.min(t)));
            }
        }
        Take {
            next_due,
            close: if out.is_empty() {
                q.close.clone()
            } else {
                None
            },
        }
    }

    fn request_close(&self, frame: CloseFrame) {
        {
            let mut q = lock(&self.q);
            if q.close.is_none() {
                q.close = Some(frame);
            }
        }
        self.notify.notify_one();
    }

    fn snapshot(&self) -> ClientSnapshot {
        let q = lock(&self.q);
        let mut subscriptions: Vec<String> = q.subs.keys().cloned().collect();
        subscriptions.sort();
        ClientSnapshot {
            id: self.id,
            addr: self.addr.to_string(),
            subscriptions,
            queued: q.frames.len() + q.subs.values().map(|s| s.pending.len()).sum::<usize>(),
            msgs_in: self.msgs_in.load(Relaxed),
            msgs_out: self.msgs_out.load(Relaxed),
            dropped: self.dropped.load(Relaxed),
            errors: self.errors.load(Relaxed),
        }
    }
}

struct Take {
    next_due: Option<Instant>,
    close: Option<CloseFrame>,
}

/// A frame serialised at most once per flavour, on first need.
struct LazyFrames<'a> {
    make: &'a dyn Fn(Flavour) -> String,
    ros1: OnceCell<Utf8Bytes>,
    ros2: OnceCell<Utf8Bytes>,
}

impl<'a> LazyFrames<'a> {
    fn new(make: &'a dyn Fn(Flavour) -> String) -> Self {
        Self {
            make,
            ros1: OnceCell::new(),
            ros2: OnceCell::new(),
        }
    }

    fn get(&self, f: Flavour) -> Utf8Bytes {
        let cell = match f {
            Flavour::Ros1 => &self.ros1,
            Flavour::Ros2 => &self.ros2,
        };
        cell.get_or_init(|| (self.make)(f).into()).clone()
    }
}

// ------------------------------------------------------------------ shared state

#[derive(Default)]
struct Counters {
    clients_total: AtomicU64,
    rejected: AtomicU64,
    msgs_in: AtomicU64,
    msgs_out: AtomicU64,
    dropped: AtomicU64,
    errors: AtomicU64,
    master_samples: AtomicU64,
    outputs: AtomicU64,
}

struct Shared {
    cfg: ServerConfig,
    local_addr: SocketAddr,
    node: Mutex<Node>,
    /// topic → subscribed clients.
    hub: RwLock<HashMap<String, Vec<Arc<Client>>>>,
    clients: Mutex<HashMap<u64, Arc<Client>>>,
    next_id: AtomicU64,
    counters: Counters,
    running: AtomicBool,
    shutdown: watch::Sender<bool>,
    start: Instant,
}

impl Shared {
    fn now_ns(&self) -> u64 {
        u64::try_from(self.start.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }

    fn has_subscribers(&self, topic: &str) -> bool {
        self.hub
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .get(topic)
            .is_some_and(|v| !v.is_empty())
    }

    fn fan_out(&self, topic: &str, make: &dyn Fn(Flavour) -> String) {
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

    fn publish_outputs(&self, out: &OutputSet) {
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

    fn stats(&self) -> StatsSnapshot {
        let (engine, input, stale_events) = {
            let n = lock(&self.node);
            let input = match n.input_state() {
                InputState::Waiting => "waiting",
                InputState::Live => "live",
                InputState::Stale => "stale",
            };
            (n.describe(), input, n.stale_events())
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
            outputs: c.outputs.load(Relaxed),
            input,
            stale_events,
            per_client,
        }
    }
}

fn wall_stamp() -> Stamp {
    Stamp::from_nanos(
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0),
    )
}

/// Compare two secrets in time independent of where they differ.
fn ct_eq(a: &str, b: &str) -> bool {
    super::auth::constant_time_eq(a.as_bytes(), b.as_bytes())
}

fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'%' if i + 2 < b.len() => {
                let hex = std::str::from_utf8(&b[i + 1..i + 3]).ok();
                match hex.and_then(|h| u8::from_str_radix(h, 16).ok()) {
                    Some(v) => {
                        out.push(v);
                        i += 3;
                        continue;
                    }
                    None => out.push(b'%'),
                }
            }
            b'+' => out.push(b' '),
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The `token` query parameter of a request URI.
fn query_token(uri: &Uri) -> Option<String> {
    uri.query()?.split('&').find_map(|kv| {
        let (k, v) = kv.split_once('=')?;
        (k == "token").then(|| percent_decode(v))
    })
}

/// Whether a browser `Origin` may connect.
pub fn origin_allowed(origin: &str, allowed: &[String]) -> bool {
    let o = origin.trim().to_ascii_lowercase();
    if allowed
        .iter()
        .any(|a| a == "*" || a.to_ascii_lowercase() == o)
    {
        return true;
    }
    let Some(rest) = o
        .strip_prefix("http://")
        .or_else(|| o.strip_prefix("https://"))
    else {
        return false;
    };
    let host = if let Some(v6) = rest.strip_prefix('[') {
        match v6.split_once(']') {
            Some((h, tail)) if tail.is_empty() || tail.starts_with(':') => h,
            _ => return false,
        }
    } else {
        rest.split(':').next().unwrap_or("")
    };
    if rest.contains('/') {
        return false;
    }
    host == "localhost"
        || host == "::1"
        || host
            .parse::<std::net::Ipv4Addr>()
            .is_ok_and(|ip| ip.is_loopback())
}

fn http_error(code: StatusCode, msg: &str) -> ErrorResponse {
    let mut r = ErrorResponse::new(Some(msg.to_string()));
    *r.status_mut() = code;
    r
}

// ------------------------------------------------------------------ server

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

/// How the server's tokio runtime waits for work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RuntimeMode {
    /// A multi-threaded runtime with this many workers that sleep in `epoll_wait` when
    /// idle. Costs no CPU at rest, but every sample that arrives after a pause pays the
    /// kernel's wake-up of a sleeping thread (tens to hundreds of µs on a VM), once for
    /// the reader and once for the subscriber's writer.
    Threads(usize),
    /// One thread that never sleeps: a task that only yields keeps the scheduler polling
    /// the sockets with a zero timeout, so a sample is read within microseconds of its
    /// arrival and the subscriber's writer runs on the same thread right after the
    /// mapping (no cross-thread hand-off). Costs one CPU core, always; meant for the real
    /// loop on a machine with a core to spare.
    BusyPoll {
        /// Pin the thread to this CPU (Linux; see [`pin_current_thread`]), so that it
        /// keeps its core instead of being time-sliced with other threads.
        cpu: Option<usize>,
    },
}

impl RuntimeMode {
    /// Build the runtime.
    pub fn build(self) -> std::io::Result<tokio::runtime::Runtime> {
        match self {
            RuntimeMode::Threads(n) => tokio::runtime::Builder::new_multi_thread()
                .worker_threads(n.max(1))
                .thread_name("iom-net")
                .enable_all()
                .build(),
            RuntimeMode::BusyPoll { .. } => tokio::runtime::Builder::new_current_thread()
                .enable_all()
                // Check the I/O driver on every scheduler tick, not every 61st.
                .event_interval(1)
                .build(),
        }
    }

    /// Start what the mode needs inside the runtime (call from within it, before
    /// serving): the spinning task of [`RuntimeMode::BusyPoll`], nothing otherwise.
    /// A pinning failure (no such CPU, not Linux) is returned; the server still runs.
    pub fn start(self) -> std::io::Result<()> {
        if let RuntimeMode::BusyPoll { cpu } = self {
            tokio::spawn(spin());
            if let Some(c) = cpu {
                return pin_current_thread(c);
            }
        }
        Ok(())
    }
}

/// Restrict the calling thread to one CPU (`sched_setaffinity`). Linux only; elsewhere
/// an `Unsupported` error.
pub fn pin_current_thread(cpu: usize) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        if cpu >= libc::CPU_SETSIZE as usize {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("CPU {cpu} out of range"),
            ));
        }
        // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET writes within it (the
        // index is checked above); sched_setaffinity reads `size_of::<cpu_set_t>()` bytes
        // of it.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = cpu;
        Err(std::io::Error::new(
            std::io::ErrorKind::Unsupported,
            "CPU pinning is only implemented on Linux",
        ))
    }
}

/// Yield forever. `yield_now` defers the task, and a current-thread scheduler with
/// deferred tasks parks with a zero timeout, i.e. polls epoll and the timers without
/// sleeping: the busy-poll of [`RuntimeMode::BusyPoll`].
async fn spin() {
    loop {
        tokio::task::yield_now().await;
    }
}

/// A server on its own runtime thread, for callers that are not async (the app, benches).
pub struct RunningServer {
    handle: ServerHandle,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RunningServer {
    /// Bind and start on a new thread with a multi-threaded runtime of `worker_threads`.
    pub fn spawn(
        cfg: ServerConfig,
        engine: Box<dyn NodeEngine>,
        worker_threads: usize,
    ) -> Result<RunningServer, ServerError> {
        Self::spawn_with(cfg, engine, RuntimeMode::Threads(worker_threads))
    }

    /// Bind and start on a new thread with a runtime of the given mode.
    pub fn spawn_with(
        cfg: ServerConfig,
        engine: Box<dyn NodeEngine>,
        mode: RuntimeMode,
    ) -> Result<RunningServer, ServerError> {
        let rt = mode.build().map_err(ServerError::Runtime)?;
        let server = rt.block_on(Server::bind(cfg, engine))?;
        let handle = server.handle();
        let thread = std::thread::Builder::new()
            .name("iom-net-main".into())
            .spawn(move || {
                rt.block_on(async move {
                    // A failed pin leaves an unpinned busy-poll server: still correct.
                    let _ = mode.start();
                    server.run(std::future::pending()).await
                })
            })
            .map_err(ServerError::Runtime)?;
        Ok(RunningServer {
            handle,
            thread: Some(thread),
        })
    }

    /// The handle.
    pub fn handle(&self) -> &ServerHandle {
        &self.handle
    }

    /// Shut down and wait for the thread.
    pub fn stop(mut self) {
        self.stop_inner();
    }

    fn stop_inner(&mut self) {
        self.handle.shutdown();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for RunningServer {
    fn drop(&mut self) {
        self.stop_inner();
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

async fn connection(shared: Arc<Shared>, stream: TcpStream, addr: SocketAddr) {
    // Latency: never let Nagle hold a 300-byte pose back.
    let _ = stream.set_nodelay(true);
    let cfg = &shared.cfg;
    let full = lock(&shared.clients).len() >= cfg.max_clients;
    let mut token_ok = cfg.token.is_none();
    let ws_cfg = WebSocketConfig::default()
        .max_message_size(Some(cfg.max_frame_bytes))
        .max_frame_size(Some(cfg.max_frame_bytes));
    let callback = |req: &Request, resp: Response| -> Result<Response, ErrorResponse> {
        if full {
            return Err(http_error(
                StatusCode::SERVICE_UNAVAILABLE,
                "too many clients",
            ));
        }
        if let Some(origin) = req.headers().get("origin") {
            let o = origin.to_str().unwrap_or("");
            if !origin_allowed(o, &cfg.allowed_origins) {
                return Err(http_error(StatusCode::FORBIDDEN, "origin not allowed"));
            }
        }
        if let Some(expected) = &cfg.token
            && let Some(given) = query_token(req.uri())
        {
            if ct_eq(&given, expected) {
                token_ok = true;
            } else {
                return Err(http_error(StatusCode::UNAUTHORIZED, "wrong token"));
            }
        }
        Ok(resp)
    };
    let hs = tokio_tungstenite::accept_hdr_async_with_config(stream, callback, Some(ws_cfg));
    let ws = match tokio::time::timeout(cfg.handshake_timeout, hs).await {
        Ok(Ok(ws)) => ws,
        _ => {
            shared.counters.rejected.fetch_add(1, Relaxed);
            return;
        }
    };
    let id = shared.next_id.fetch_add(1, Relaxed);
    let client = Arc::new(Client::new(id, addr, cfg.client_queue));
    lock(&shared.clients).insert(id, client.clone());
    shared.counters.clients_total.fetch_add(1, Relaxed);

    let (sink, stream) = ws.split();
    let mut writer = pin!(writer_loop(shared.clone(), client.clone(), sink));
    let mut reader = pin!(reader_loop(
        shared.clone(),
        client.clone(),
        stream,
        token_ok
    ));
    tokio::select! {
        _ = &mut reader => {
            client.request_close(CloseFrame { code: CloseCode::Normal, reason: "".into() });
            let _ = tokio::time::timeout(Duration::from_secs(1), &mut writer).await;
        }
        _ = &mut writer => {}
    }
    // Vanished or closed: forget it everywhere.
    lock(&shared.clients).remove(&id);
    let mut hub = shared.hub.write().unwrap_or_else(|e| e.into_inner());
    for subs in hub.values_mut() {
        subs.retain(|c| c.id != id);
    }
    hub.retain(|_, v| !v.is_empty());
}

type WsSink =
    futures_util::stream::SplitSink<tokio_tungstenite::WebSocketStream<TcpStream>, Message>;
type WsStream = futures_util::stream::SplitStream<tokio_tungstenite::WebSocketStream<TcpStream>>;

async fn writer_loop(shared: Arc<Shared>, client: Arc<Client>, mut sink: WsSink) {
    let mut shutdown = shared.shutdown.subscribe();
    let mut batch: Vec<Utf8Bytes> = Vec::new();
    loop {
        let t = client.take(&mut batch, Instant::now(), shared.cfg.drop_report_interval);
        if !batch.is_empty() {
            let n = batch.len() as u64;
            for f in batch.drain(..) {
                if sink.feed(Message::Text(f)).await.is_err() {
                    return;
                }
            }
            if sink.flush().await.is_err() {
                return;
            }
            client.msgs_out.fetch_add(n, Relaxed);
            shared.counters.msgs_out.fetch_add(n, Relaxed);
            continue;
        }
        if let Some(frame) = t.close {
            let _ = sink.send(Message::Close(Some(frame))).await;
            return;
        }
        let due = async {
            match t.next_due {
                Some(at) => tokio::time::sleep_until(at.into()).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            _ = client.notify.notified() => {}
            _ = due => {}
            _ = async { let _ = shutdown.wait_for(|s| *s).await; } => {
                let _ = sink
                    .send(Message::Close(Some(CloseFrame {
                        code: CloseCode::Away,
                        reason: "server shutting down".into(),
                    })))
                    .await;
                return;
            }
        }
    }
}

/// Per-connection protocol state.
struct Conn {
    authed: bool,
    /// A wrong token was sent: the connection is closed (1008) after the error.
    failed_auth: bool,
    /// topic → advertised type.
    advertised: HashMap<String, String>,
}

async fn reader_loop(shared: Arc<Shared>, client: Arc<Client>, mut stream: WsStream, authed: bool) {
    let mut conn = Conn {
        authed,
        failed_auth: false,
        advertised: HashMap::new(),
    };
    let auth_deadline = tokio::time::Instant::now() + shared.cfg.auth_timeout;
    loop {
        let next = if conn.authed {
            stream.next().await
        } else {
            match tokio::time::timeout_at(auth_deadline, stream.next()).await {
                Ok(next) => next,
                Err(_) => {
                    let why = format!(
                        "not authenticated within {:.1} s: closing",
                        shared.cfg.auth_timeout.as_secs_f64()
                    );
                    refuse_and_close(&shared, &client, why, CloseCode::Policy, "auth timeout");
                    return;
                }
            }
        };
        let Some(msg) = next else { return };
        match msg {
            Ok(Message::Text(t)) => {
                client.msgs_in.fetch_add(1, Relaxed);
                shared.counters.msgs_in.fetch_add(1, Relaxed);
                if let Err(e) = handle_text(&shared, &client, &mut conn, t.as_str()) {
                    reply_error(&shared, &client, &e);
                    if conn.failed_auth {
                        client.request_close(CloseFrame {
                            code: CloseCode::Policy,
                            reason: "wrong token".into(),
                        });
                        return;
                    }
                }
            }
            Ok(Message::Binary(_)) => {
                client.msgs_in.fetch_add(1, Relaxed);
                shared.counters.msgs_in.fetch_add(1, Relaxed);
                reply_error(
                    &shared,
                    &client,
                    &ProtocolError::new(
                        ErrorKind::Refused,
                        "binary frames (CBOR/BSON) are not supported; send JSON text",
                    ),
                );
            }
            Ok(Message::Close(_)) => return,
            Ok(_) => {} // ping/pong: tungstenite answers pings itself
            Err(tungstenite::Error::Capacity(e)) => {
                // The rest of the oversized frame is still on the wire: the stream cannot
                // be resynchronised, so report and close with 1009 (message too big).
                let why = format!(
                    "frame refused: {e} (limit {} bytes)",
                    shared.cfg.max_frame_bytes
                );
                refuse_and_close(&shared, &client, why, CloseCode::Size, "frame too large");
                return;
            }
            Err(_) => return,
        }
    }
}

/// A `status` error to the client, then a close frame with `code`.
fn refuse_and_close(
    shared: &Shared,
    client: &Client,
    why: String,
    code: CloseCode,
    reason: &'static str,
) {
    reply_error(shared, client, &ProtocolError::new(ErrorKind::Refused, why));
    client.request_close(CloseFrame {
        code,
        reason: reason.into(),
    });
}

fn reply_error(shared: &Shared, client: &Client, e: &ProtocolError) {
    client.errors.fetch_add(1, Relaxed);
    shared.counters.errors.fetch_add(1, Relaxed);
    client.status(
        Level::Error,
        &e.to_string(),
        e.id.as_deref(),
        &shared.counters.dropped,
    );
}

fn refused(msg: impl Into<String>) -> ProtocolError {
    ProtocolError::new(ErrorKind::Refused, msg)
}

fn handle_text(
    shared: &Shared,
    client: &Client,
    conn: &mut Conn,
    text: &str,
) -> Result<(), ProtocolError> {
    let req = parse_request(text)?;
    let (op, id) = (req.op(), req.id().map(str::to_string));
    let ctx = |e: ProtocolError| e.with_request(Some(op), id.as_deref());
    if !conn.authed {
        return match req {
            RbRequest::Auth { credential, .. } => {
                let expected = shared.cfg.token.as_deref().unwrap_or("");
                let verdict = match &credential {
                    AuthCredential::Token(token) => {
                        if ct_eq(token, expected) {
                            Ok(())
                        } else {
                            Err("wrong token".to_string())
                        }
                    }
                    AuthCredential::Mac(m) => {
                        let now = SystemTime::now()
                            .duration_since(UNIX_EPOCH)
                            .map(|d| d.as_secs_f64())
                            .unwrap_or(0.0);
                        super::auth::check_mac(expected, m, now).map_err(|e| e.to_string())
                    }
                };
                if let Err(why) = verdict {
                    conn.failed_auth = true;
                    Err(ctx(refused(why)))
                } else {
                    conn.authed = true;
                    client.status(
                        Level::Info,
                        "authenticated",
                        id.as_deref(),
                        &shared.counters.dropped,
                    );
                    Ok(())
                }
            }
            _ => Err(ctx(refused(
                "not authenticated: send {\"op\":\"auth\",\"token\":...} first, or connect with ?token=...",
            ))),
        };
    }
    handle_request(shared, client, conn, req).map_err(ctx)
}

/// Most topics one client may advertise, and most it may subscribe to: bounds the memory
/// one (authenticated) client can make the node hold.
pub const MAX_TOPICS_PER_CLIENT: usize = 256;

fn too_many(what: &str) -> ProtocolError {
    refused(format!(
        "too many {what} topics for one client (limit {MAX_TOPICS_PER_CLIENT})"
    ))
}

fn valid_topic(topic: &str) -> Result<(), ProtocolError> {
    if topic.is_empty()
        || topic.len() > 256
        || topic.chars().any(|c| c.is_whitespace() || c.is_control())
    {
        return Err(refused(format!("invalid topic name {topic:?}")));
    }
    Ok(())
}

fn handle_request(
    shared: &Shared,
    client: &Client,
    conn: &mut Conn,
    req: RbRequest,
) -> Result<(), ProtocolError> {
    let topics = &shared.cfg.node.topics;
    match req {
        RbRequest::Auth { id, .. } => {
            client.status(
                Level::Info,
                "already authenticated",
                id.as_deref(),
                &shared.counters.dropped,
            );
            Ok(())
        }
        RbRequest::SetLevel { level, .. } => {
            client.level.store(level_to_u8(level), Relaxed);
            Ok(())
        }
        RbRequest::Advertise {
            topic, msg_type, ..
        } => {
            valid_topic(&topic)?;
            match topics.role(&topic) {
                Some(TopicRole::Output(_)) => Err(refused(format!(
                    "{topic} is published by this node; clients may only subscribe"
                ))),
                Some(TopicRole::Input(kind)) => match parse_type(&msg_type) {
                    Some((k, _)) if k == kind => {
                        conn.advertised.insert(topic, msg_type);
                        Ok(())
                    }
                    _ => Err(refused(format!(
                        "{topic} has type {} (or {}), not {msg_type:?}",
                        kind.type_name(Flavour::Ros1),
                        kind.type_name(Flavour::Ros2)
                    ))),
                },
                None => {
                    if msg_type.is_empty() {
                        return Err(refused("advertise needs a type"));
                    }
                    if conn.advertised.len() >= MAX_TOPICS_PER_CLIENT
                        && !conn.advertised.contains_key(&topic)
                    {
                        return Err(too_many("advertised"));
                    }
                    conn.advertised.insert(topic, msg_type);
                    Ok(())
                }
            }
        }
        RbRequest::Unadvertise { topic, .. } => match conn.advertised.remove(&topic) {
            Some(_) => Ok(()),
            None => Err(refused(format!(
                "{topic} was not advertised by this client"
            ))),
        },
        RbRequest::Publish { topic, msg, .. } => publish(shared, client, conn, &topic, msg),
        RbRequest::Subscribe {
            id,
            topic,
            msg_type,
            throttle_rate_ms,
            queue_length,
        } => {
            valid_topic(&topic)?;
            let flavour = match (topics.role(&topic), msg_type.as_deref()) {
                (Some(TopicRole::Input(kind) | TopicRole::Output(kind)), Some(t)) => {
                    match parse_type(t) {
                        Some((k, fl)) if k == kind => fl,
                        _ => {
                            return Err(refused(format!(
                                "{topic} has type {} (or {}), not {t:?}",
                                kind.type_name(Flavour::Ros1),
                                kind.type_name(Flavour::Ros2)
                            )));
                        }
                    }
                }
                (_, Some(t)) => parse_type(t).map_or(shared.cfg.default_flavour, |(_, f)| f),
                (_, None) => shared.cfg.default_flavour,
            };
            let sub = SubRequest {
                id,
                throttle: Duration::from_millis(u64::from(throttle_rate_ms)),
                queue_length: (queue_length as usize).min(shared.cfg.client_queue),
            };
            let new_topic = {
                let mut q = lock(&client.q);
                if q.subs.len() >= MAX_TOPICS_PER_CLIENT && !q.subs.contains_key(&topic) {
                    return Err(too_many("subscribed"));
                }
                let st = q.subs.entry(topic.clone()).or_insert_with(|| SubState {
                    flavour,
                    requests: Vec::new(),
                    throttle: Duration::ZERO,
                    queue_length: 0,
                    last_sent: None,
                    pending: VecDeque::new(),
                });
                let new_topic = st.requests.is_empty();
                st.flavour = flavour;
                st.requests.retain(|r| r.id != sub.id);
                st.requests.push(sub);
                st.recompute();
                new_topic
            };
            if new_topic {
                let me = lock(&shared.clients).get(&client.id).cloned();
                if let Some(me) = me {
                    let mut hub = shared.hub.write().unwrap_or_else(|e| e.into_inner());
                    let v = hub.entry(topic).or_default();
                    if !v.iter().any(|c| c.id == me.id) {
                        v.push(me);
                    }
                }
            }
            Ok(())
        }
        RbRequest::Unsubscribe { id, topic } => {
            let gone = {
                let mut q = lock(&client.q);
                let Some(st) = q.subs.get_mut(&topic) else {
                    return Err(refused(format!("not subscribed to {topic}")));
                };
                match &id {
                    // rosbridge: an unknown id unsubscribes nothing.
                    Some(_) if st.requests.iter().any(|r| r.id == id) => {
                        st.requests.retain(|r| r.id != id)
                    }
                    Some(_) => {
                        return Err(refused(format!(
                            "no subscription of {topic} with id {:?}",
                            id.as_deref().unwrap_or("")
                        )));
                    }
                    None => st.requests.clear(),
                }
                st.recompute();
                let gone = st.requests.is_empty();
                if gone {
                    q.subs.remove(&topic);
                }
                gone
            };
            if gone {
                let mut hub = shared.hub.write().unwrap_or_else(|e| e.into_inner());
                if let Some(v) = hub.get_mut(&topic) {
                    v.retain(|c| c.id != client.id);
                    if v.is_empty() {
                        hub.remove(&topic);
                    }
                }
            }
            Ok(())
        }
    }
}

fn relay(shared: &Shared, topic: &str, msg: &Value) {
    shared.fan_out(topic, &|_| {
        serde_json::json!({"op": "publish", "topic": topic, "msg": msg}).to_string()
    });
}

fn publish(
    shared: &Shared,
    client: &Client,
    conn: &mut Conn,
    topic: &str,
    msg: Value,
) -> Result<(), ProtocolError> {
    let topics = &shared.cfg.node.topics;
    match topics.role(topic) {
        Some(TopicRole::Output(_)) => Err(refused(format!(
            "{topic} is published by this node; clients may only subscribe"
        ))),
        Some(TopicRole::Input(MsgKind::PoseStamped)) => {
            let relay_copy = shared.has_subscribers(topic).then(|| msg.clone());
            let pose = protocol::decode_pose_stamped(msg, wall_stamp())?;
            shared.counters.master_samples.fetch_add(1, Relaxed);
            // Watchers see the input before the outputs computed from it.
            if let Some(m) = relay_copy {
                relay(shared, topic, &m);
            }
            let sample = MasterSample {
                header: pose.header,
                p_m: pose.position,
                r_m: pose.orientation,
            };
            {
                let now = shared.now_ns();
                let mut node = lock(&shared.node);
                if shared.cfg.rate_hz.is_some() {
                    node.store_master(sample, now);
                } else {
                    let out = node
                        .on_master(&sample, now)
                        .map_err(|e| refused(format!("the engine refused the sample: {e}")))?;
                    // Inside the lock: outputs leave in mapping order.
                    shared.publish_outputs(&out);
                }
            }
            Ok(())
        }
        Some(TopicRole::Input(MsgKind::JointState)) => {
            let relay_copy = shared.has_subscribers(topic).then(|| msg.clone());
            let js = protocol::decode_joint_state(msg, wall_stamp())?;
            let r = lock(&shared.node).joint_states(&js);
            if let Some(m) = relay_copy {
                relay(shared, topic, &m);
            }
            r.map(|_| ())
                .map_err(|e| refused(format!("joint state not used: {e}")))
        }
        Some(TopicRole::Input(_)) => {
            protocol::decode_empty(&msg)?;
            lock(&shared.node).reclutch();
            client.status(
                Level::Info,
                "re-clutch: bias offsets (eq 30) are captured at the next master sample",
                None,
                &shared.counters.dropped,
            );
            relay(shared, topic, &msg);
            Ok(())
        }
        None => {
            if !conn.advertised.contains_key(topic) {
                return Err(refused(format!(
                    "{topic} is not a node topic and was not advertised by this client"
                )));
            }
            relay(shared, topic, &msg);
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origins() {
        let none: Vec<String> = vec![];
        for ok in [
            "http://localhost:8080",
            "http://localhost",
            "https://127.0.0.1:3000",
            "http://127.8.0.1",
            "http://[::1]:9000",
        ] {
            assert!(origin_allowed(ok, &none), "{ok}");
        }
        for bad in [
            "http://evil.com",
            "http://localhost.evil.com",
            "null",
            "file://",
            "http://127.0.0.1.evil.com",
            "http://[::1].evil.com",
            "ws://localhost",
            "http://localhost/x",
        ] {
            assert!(!origin_allowed(bad, &none), "{bad}");
        }
        assert!(origin_allowed(
            "https://app.example.org",
            &["https://app.example.org".into()]
        ));
        assert!(origin_allowed("http://anything", &["*".into()]));
    }

    #[test]
    fn tokens() {
        assert!(ct_eq("abc", "abc"));
        assert!(!ct_eq("abc", "abd"));
        assert!(!ct_eq("abc", "abcd"));
        let uri: Uri = "/?a=1&token=s%20e%2Bcret".parse().unwrap();
        assert_eq!(query_token(&uri).as_deref(), Some("s e+cret"));
        let uri: Uri = "/x".parse().unwrap();
        assert_eq!(query_token(&uri), None);
        assert_eq!(percent_decode("%zz%4"), "%zz%4");
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn pinning() {
        // On a thread of its own: the test harness's thread keeps its affinity.
        std::thread::spawn(|| {
            pin_current_thread(0).expect("CPU 0 exists");
            assert!(pin_current_thread(1 << 20).is_err());
        })
        .join()
        .unwrap();
    }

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
}
