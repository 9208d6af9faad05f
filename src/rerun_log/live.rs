//! Live Rerun from the node (`iom-viz serve --rerun`): a [`NodeTap`] that copies each step
//! record into a bounded ring, and a thread that owns the [`RerunSink`] (per-step mode,
//! [`SinkOptions::live`]) and logs what it takes from the ring.
//!
//! The node never waits for Rerun: when the ring is full (a slow viewer, a slow disk, the
//! SDK's own backpressure) the newest record goes in and the oldest is discarded and
//! counted, so what the viewer shows is as recent as possible. The count is reported in
//! `/iom/mapping` (`rerun_dropped`) and by [`LiveHandle::finish`]. Pushing a record is a
//! copy into a preallocated slot: no allocation, no lock, no system call.
//!
//! The app's "Stream live to viewer" uses the same ring and thread for all the lanes of its
//! simulation ([`start_lanes`], fed through a [`LiveFeed`]).
//!
//! A viewer that is not there (connection refused) or goes away does not stop the node
//! either: the thread says so once (through the caller's `notify`), stops logging while
//! nothing listens (counting the steps it skipped), and resumes if a viewer answers later.
//! The SDK's own gRPC sink would block once its queue of 100 messages is full while it
//! retries a refused connection; the sink here is wrapped (`WatchedGrpc`) so that it
//! never blocks on a connection that does not exist, which keeps the shutdown bounded.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::time::{Duration, Instant};

use crossbeam_queue::ArrayQueue;
use rerun::sink::{GrpcSink, GrpcSinkConnectionState, LogSink, SinkFlushError};
use rerun::{RecordingStream, RecordingStreamBuilder};

use super::{APP_ID, EventLevel, LaneSpec, RerunLogError, RerunSink, SinkOptions};
use crate::geometry::Method;
use crate::net::engine::StampedMasterSample;
use crate::net::node::{NodeTap, OutputSet, TapDrops};
use crate::net::protocol::JointState;
use crate::session::StepRecord;

/// Records in flight between the node and the Rerun thread: 4 s at 1 kHz, so a viewer
/// that stalls for less than that loses nothing.
pub const QUEUE: usize = 4096;

/// How often the Rerun thread looks for new records when the ring was empty. The node
/// does not wake it (that would be a system call on the sample path); a viewer does not
/// need the data sooner than a few ms.
pub const POLL: Duration = Duration::from_millis(5);

/// How long a connection may stay unanswered before the thread says so and stops logging
/// until it answers.
pub const CONNECT_GRACE: Duration = Duration::from_secs(2);

/// Messages passed to the SDK's gRPC client before it has connected: below the 100 its
/// queue holds, so that the blueprint and the static parts wait for the connection and
/// nothing blocks.
const PENDING_MAX: usize = 90;

/// Where `serve --rerun` sends the data.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LiveTarget {
    /// `spawn`: start a viewer (`rerun` on the PATH) or use the one on the default port.
    Spawn,
    /// `connect[=URL]`: stream to a viewer or receiver (default
    /// [`rerun::DEFAULT_CONNECT_URL`], `rerun+http://127.0.0.1:9876/proxy`).
    Connect(String),
    /// `save=FILE.rrd`: write an `.rrd` file.
    Save(PathBuf),
}

/// Why a `--rerun` value was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LiveTargetError {
    /// Not one of the three forms.
    #[error("unknown --rerun value {0:?}: expected spawn, connect, connect=URL or save=FILE.rrd")]
    Unknown(String),
    /// `connect=` with nothing after it.
    #[error("--rerun connect= needs a URL (or plain `connect` for {default})", default = rerun::DEFAULT_CONNECT_URL)]
    EmptyUrl,
    /// A URL that is not a Rerun proxy URL.
    #[error(
        "--rerun connect={url}: not a Rerun proxy URL like rerun+http://127.0.0.1:9876/proxy ({reason})"
    )]
    BadUrl {
        /// The URL given.
        url: String,
        /// What the SDK's parser said, or that it is not a `/proxy` endpoint.
        reason: String,
    },
    /// `save=` with nothing after it.
    #[error("--rerun save= needs a file name (save=FILE.rrd)")]
    EmptyPath,
    /// A file name that does not end in `.rrd`.
    #[error("--rerun save={0}: the file must end in .rrd")]
    NotRrd(String),
}

impl FromStr for LiveTarget {
    type Err = LiveTargetError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "spawn" {
            return Ok(LiveTarget::Spawn);
        }
        if s == "connect" {
            return Ok(LiveTarget::Connect(rerun::DEFAULT_CONNECT_URL.to_string()));
        }
        if let Some(url) = s.strip_prefix("connect=") {
            if url.is_empty() {
                return Err(LiveTargetError::EmptyUrl);
            }
            let bad = |reason: String| LiveTargetError::BadUrl {
                url: url.to_string(),
                reason,
            };
            return match url.parse::<rerun::external::re_uri::RedapUri>() {
                Ok(rerun::external::re_uri::RedapUri::Proxy(_)) => {
                    Ok(LiveTarget::Connect(url.to_string()))
                }
                Ok(_) => Err(bad("not a /proxy endpoint".into())),
                Err(e) => Err(bad(e.to_string())),
            };
        }
        if let Some(path) = s.strip_prefix("save=") {
            if path.is_empty() {
                return Err(LiveTargetError::EmptyPath);
            }
            let rrd = std::path::Path::new(path)
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("rrd"));
            if !rrd {
                return Err(LiveTargetError::NotRrd(path.to_string()));
            }
            return Ok(LiveTarget::Save(PathBuf::from(path)));
        }
        Err(LiveTargetError::Unknown(s.to_string()))
    }
}

impl fmt::Display for LiveTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LiveTarget::Spawn => write!(f, "spawn"),
            LiveTarget::Connect(url) => write!(f, "connect={url}"),
            LiveTarget::Save(p) => write!(f, "save={}", p.display()),
        }
    }
}

/// A text entry on `events` that goes through the ring: a fixed set, so that pushing one
/// copies and never allocates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LiveEvent {
    /// A re-clutch (eq 30): the offsets are captured at this sample.
    Clutch,
    /// The node's input went stale and R_sd is held.
    Stale,
    /// The node's input is live again.
    Live,
    /// The steps that follow do not continue the ones before: a reset or a seek restarted
    /// the simulation's timeline, so their `stamp` starts again at their own t.
    TimelineJump,
}

impl LiveEvent {
    /// The entry's text and level.
    pub fn text(self) -> (&'static str, EventLevel) {
        match self {
            LiveEvent::Clutch => ("clutch", EventLevel::Info),
            LiveEvent::Stale => ("input stale: R_sd held", EventLevel::Warn),
            LiveEvent::Live => ("input live again", EventLevel::Info),
            LiveEvent::TimelineJump => (
                "timeline jump (reset or seek): the steps that follow restart at their own t",
                EventLevel::Warn,
            ),
        }
    }
}

/// What goes through the ring: plain data, so a push copies and never allocates.
// Every slot is as large as a step, but the slots are allocated once with the ring;
// boxing the step would allocate on the node's thread at every push.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
enum Item {
    /// Lane, stamp, record.
    Step(usize, i64, StepRecord),
    Event(i64, LiveEvent),
}

struct Shared {
    ring: ArrayQueue<Item>,
    dropped: AtomicU64,
    closed: AtomicBool,
}

impl Shared {
    fn push(&self, item: Item) {
        if self.ring.force_push(item).is_some() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The node's side of a live stream: hung on the node with `set_tap` (alone, or with the
/// recorder through [`crate::net::node::FanOut`]).
pub struct RerunTap {
    shared: Arc<Shared>,
    /// The last output was a held (stale) one.
    stale: bool,
    /// A re-clutch came: logged at the next step's stamp (it takes effect at that sample).
    clutch: bool,
}

impl NodeTap for RerunTap {
    fn input(&mut self, _sample: &StampedMasterSample) {}

    fn joints(&mut self, _js: &JointState) {}

    fn reclutch(&mut self) {
        self.clutch = true;
    }

    fn output(&mut self, out: &OutputSet) {
        if out.mapping.stale && !self.stale {
            self.stale = true;
            self.shared.push(Item::Event(
                out.header.stamp.as_signed_nanos(),
                LiveEvent::Stale,
            ));
        }
    }

    fn record(&mut self, out: &OutputSet, rec: &StepRecord) {
        let stamp = out.header.stamp.as_signed_nanos();
        if self.stale {
            self.stale = false;
            self.shared.push(Item::Event(stamp, LiveEvent::Live));
        }
        if self.clutch {
            self.clutch = false;
            self.shared.push(Item::Event(stamp, LiveEvent::Clutch));
        }
        self.shared.push(Item::Step(0, stamp, *rec));
    }

    fn drops(&self) -> TapDrops {
        TapDrops {
            rerun: Some(self.shared.dropped.load(Ordering::Relaxed)),
            ..TapDrops::default()
        }
    }
}

/// What a finished live stream logged and lost.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveTotals {
    /// Where it went.
    pub target: LiveTarget,
    /// Steps logged.
    pub logged: u64,
    /// Records discarded because the ring was full (oldest first).
    pub dropped: u64,
    /// Steps not logged because no viewer listened.
    pub unsent: u64,
    /// Steps the sink refused (see `error`).
    pub failed: u64,
    /// The first error of the sink, or of finishing it.
    pub error: Option<String>,
}

/// The owner's side: closes the stream and waits (bounded) for the thread to finish it.
pub struct LiveHandle {
    shared: Arc<Shared>,
    thread: std::thread::Thread,
    done: Receiver<LiveTotals>,
    target: LiveTarget,
    flush_timeout: Duration,
    link: Option<Arc<Link>>,
}

/// The gRPC connection as the thread sees it.
struct Link {
    url: String,
    /// Messages handed to the SDK's client before it connected.
    pending: AtomicUsize,
    /// The client, to read its state.
    sink: Arc<GrpcSink>,
}

impl Link {
    fn state(&self) -> GrpcSinkConnectionState {
        self.sink.status()
    }
}

/// The SDK's gRPC sink, passed messages only while they cannot block forever: all of them
/// once connected (where blocking is the viewer's backpressure, which the ring absorbs),
/// up to [`PENDING_MAX`] while connecting, none once disconnected.
struct WatchedGrpc(Arc<Link>);

impl LogSink for WatchedGrpc {
    fn send(&self, msg: rerun::log::LogMsg) {
        let link = &self.0;
        match link.state() {
            GrpcSinkConnectionState::Connected => link.sink.send(msg),
            GrpcSinkConnectionState::Connecting { .. } => {
                if link.pending.fetch_add(1, Ordering::Relaxed) < PENDING_MAX {
                    link.sink.send(msg);
                }
            }
            GrpcSinkConnectionState::Disconnected(_) => {}
        }
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        match self.0.state() {
            GrpcSinkConnectionState::Connected => self.0.sink.flush_blocking(timeout),
            GrpcSinkConnectionState::Connecting { .. } => Err(SinkFlushError::failed(format!(
                "nothing answered at {}",
                self.0.url
            ))),
            GrpcSinkConnectionState::Disconnected(r) => Err(SinkFlushError::failed(format!(
                "disconnected from {}{}",
                self.0.url,
                r.err().map_or(String::new(), |e| format!(" ({e})"))
            ))),
        }
    }

    fn default_batcher_config(&self) -> rerun::log::ChunkBatcherConfig {
        self.0.sink.default_batcher_config()
    }
}

fn watched_stream(url: &str) -> Result<(RecordingStream, Arc<Link>), RerunLogError> {
    let uri = match url.parse::<rerun::external::re_uri::RedapUri>() {
        Ok(rerun::external::re_uri::RedapUri::Proxy(u)) => u,
        _ => {
            return Err(RerunLogError::Stream(
                rerun::RecordingStreamError::NotAProxyEndpoint,
            ));
        }
    };
    let link = Arc::new(Link {
        url: url.to_string(),
        pending: AtomicUsize::new(0),
        sink: Arc::new(GrpcSink::new(uri)),
    });
    let (enabled, store_info, props, batcher, hooks, _) =
        RecordingStreamBuilder::new(APP_ID).into_args();
    let rec = if enabled {
        RecordingStream::new(
            store_info,
            props,
            batcher,
            hooks,
            Box::new(WatchedGrpc(link.clone())),
        )?
    } else {
        RecordingStream::disabled()
    };
    Ok((rec, link))
}

/// Start streaming one lane (`method`): the sink is created now (a file that cannot be
/// created, a viewer that cannot be spawned, is the caller's error to report), then owned
/// by a thread. `notify` gets the one-line notices about the viewer (not reachable, gone,
/// back); `opts` are normally [`SinkOptions::live`].
pub fn start(
    target: &LiveTarget,
    method: Method,
    opts: SinkOptions,
    notify: Box<dyn Fn(&str) + Send>,
) -> Result<(RerunTap, LiveHandle), RerunLogError> {
    let (feed, handle) = start_lanes(target, vec![LaneSpec::of_method(method)], opts, notify)?;
    Ok((
        RerunTap {
            shared: feed.shared,
            stale: false,
            clutch: false,
        },
        handle,
    ))
}

/// Start streaming `lanes` (the app's simulation: one lane per method): as [`start`], but
/// the caller pushes the steps itself through the returned [`LiveFeed`].
pub fn start_lanes(
    target: &LiveTarget,
    lanes: Vec<LaneSpec>,
    opts: SinkOptions,
    notify: Box<dyn Fn(&str) + Send>,
) -> Result<(LiveFeed, LiveHandle), RerunLogError> {
    let flush_timeout = opts.flush_timeout;
    let (sink, link) = match target {
        LiveTarget::Save(p) => (RerunSink::save(p, lanes, opts)?, None),
        LiveTarget::Connect(url) => {
            let (rec, link) = watched_stream(url)?;
            (RerunSink::new(rec, lanes, opts)?, Some(link))
        }
        LiveTarget::Spawn => {
            let info = rerun::spawn(&rerun::SpawnOptions::default())
                .map_err(|e| RerunLogError::Stream(e.into()))?;
            let url = format!("rerun+http://127.0.0.1:{}/proxy", info.port);
            let (rec, link) = watched_stream(&url)?;
            (RerunSink::new(rec, lanes, opts)?, Some(link))
        }
    };
    let shared = Arc::new(Shared {
        ring: ArrayQueue::new(QUEUE),
        dropped: AtomicU64::new(0),
        closed: AtomicBool::new(false),
    });
    let (tx, done) = sync_channel(1);
    let s2 = shared.clone();
    let t2 = target.clone();
    let l2 = link.clone();
    let thread = std::thread::Builder::new()
        .name("iom-rerun".into())
        .spawn(move || run(sink, s2, l2, t2, notify, tx))
        .map_err(|e| {
            RerunLogError::Stream(rerun::RecordingStreamError::SpawnThread {
                name: "iom-rerun".into(),
                err: e,
            })
        })?;
    Ok((
        LiveFeed {
            shared: shared.clone(),
        },
        LiveHandle {
            shared,
            thread: thread.thread().clone(),
            done,
            target: target.clone(),
            flush_timeout,
            link,
        },
    ))
}

/// The producer's side of [`start_lanes`]: each push copies into a preallocated slot of
/// the ring (no allocation, no lock, no system call) and never waits; a full ring drops
/// its oldest item and counts it.
pub struct LiveFeed {
    shared: Arc<Shared>,
}

impl LiveFeed {
    /// One lane's step at `stamp_ns` (see [`super::StampKind`]). A lane the sink does not
    /// have is counted as failed by the thread, not logged.
    pub fn step(&self, lane: usize, stamp_ns: i64, rec: &StepRecord) {
        self.shared.push(Item::Step(lane, stamp_ns, *rec));
    }

    /// An entry on `events` at `stamp_ns`.
    pub fn event(&self, stamp_ns: i64, event: LiveEvent) {
        self.shared.push(Item::Event(stamp_ns, event));
    }
}

/// Whether the link takes data now, saying once (per change) what happened to it.
struct LinkWatch {
    link: Option<Arc<Link>>,
    /// The last state announced: `Some(true)` up, `Some(false)` down.
    said: Option<bool>,
    started: Instant,
}

impl LinkWatch {
    /// `grace`: a connection still being made within [`CONNECT_GRACE`] counts as up (at
    /// the end it does not, so that a stream shorter than the grace still says it).
    fn up(&mut self, notify: &dyn Fn(&str), grace: bool) -> bool {
        let Some(link) = &self.link else {
            return true;
        };
        let (up, why) = match link.state() {
            GrpcSinkConnectionState::Connected => (true, None),
            GrpcSinkConnectionState::Connecting { .. } => {
                if grace && self.started.elapsed() < CONNECT_GRACE {
                    return true;
                }
                (
                    false,
                    Some(format!(
                        "rerun: nothing answers at {} (still trying); mapping goes on, live data \
                         is not sent until a viewer listens",
                        link.url
                    )),
                )
            }
            GrpcSinkConnectionState::Disconnected(r) => (
                false,
                Some(format!(
                    "rerun: the viewer at {} went away{}; mapping goes on without it",
                    link.url,
                    r.err().map_or(String::new(), |e| format!(" ({e})"))
                )),
            ),
        };
        if self.said != Some(up) {
            match (up, why) {
                (false, Some(w)) => notify(&w),
                (true, _) if self.said.is_some() => {
                    notify(&format!("rerun: connected to {}", link.url))
                }
                _ => {}
            }
            self.said = Some(up);
        }
        up
    }
}

fn run(
    mut sink: RerunSink,
    shared: Arc<Shared>,
    link: Option<Arc<Link>>,
    target: LiveTarget,
    notify: Box<dyn Fn(&str) + Send>,
    done: SyncSender<LiveTotals>,
) {
    let mut t = LiveTotals {
        target,
        logged: 0,
        dropped: 0,
        unsent: 0,
        failed: 0,
        error: None,
    };
    let mut watch = LinkWatch {
        link,
        said: None,
        started: Instant::now(),
    };
    loop {
        // Read before draining: everything pushed before the close is logged.
        let closed = shared.closed.load(Ordering::Acquire);
        let mut up = watch.up(&*notify, true);
        let mut n = 0u32;
        while let Some(item) = shared.ring.pop() {
            // The link is looked at every 256 items, not per item: it is an atomic load,
            // but the notices should not depend on the ring's fill.
            n = n.wrapping_add(1);
            if n.is_multiple_of(256) {
                up = watch.up(&*notify, true);
            }
            let r = match item {
                Item::Step(lane, stamp, rec) => {
                    if !up {
                        t.unsent += 1;
                        continue;
                    }
                    let r = sink.log_step(lane, stamp, &rec);
                    if r.is_ok() {
                        t.logged += 1;
                    } else {
                        t.failed += 1;
                    }
                    r
                }
                Item::Event(stamp, e) if up => {
                    let (text, level) = e.text();
                    sink.log_event(stamp, text, level)
                }
                Item::Event(..) => Ok(()),
            };
            if let Err(e) = r
                && t.error.is_none()
            {
                t.error = Some(e.to_string());
            }
        }
        if closed {
            break;
        }
        std::thread::park_timeout(POLL);
    }
    watch.up(&*notify, false);
    if let Err(e) = sink.finish()
        && t.error.is_none()
    {
        t.error = Some(e.to_string());
    }
    t.dropped = shared.dropped.load(Ordering::Relaxed);
    let _ = done.send(t);
}

impl LiveHandle {
    /// Records discarded so far.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Where the stream goes.
    pub fn target(&self) -> &LiveTarget {
        &self.target
    }

    /// Whether a viewer is connected now: `None` for a file, `Some(false)` while the
    /// connection is being made or after it was lost.
    pub fn connected(&self) -> Option<bool> {
        self.link
            .as_ref()
            .map(|l| matches!(l.state(), GrpcSinkConnectionState::Connected))
    }

    /// Close the stream: the thread logs what is still in the ring, finishes the sink
    /// (an `.rrd` file is complete after this) and returns its totals. Take the tap off
    /// the node first. Waits at most the sink's flush timeout plus `drain` (the time the
    /// ring may take to empty); past that the totals say it did not finish.
    pub fn finish(self, drain: Duration) -> LiveTotals {
        self.shared.closed.store(true, Ordering::Release);
        self.thread.unpark();
        match self.done.recv_timeout(self.flush_timeout + drain) {
            Ok(t) => t,
            Err(_) => LiveTotals {
                target: self.target,
                logged: 0,
                dropped: self.shared.dropped.load(Ordering::Relaxed),
                unsent: 0,
                failed: 0,
                error: Some(format!(
                    "the Rerun thread did not finish within {:.0} s",
                    (self.flush_timeout + drain).as_secs_f64()
                )),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_three_forms() {
        assert_eq!("spawn".parse::<LiveTarget>(), Ok(LiveTarget::Spawn));
        assert_eq!(
            "connect".parse::<LiveTarget>(),
            Ok(LiveTarget::Connect(rerun::DEFAULT_CONNECT_URL.into()))
        );
        assert_eq!(
            rerun::DEFAULT_CONNECT_URL,
            "rerun+http://127.0.0.1:9876/proxy"
        );
        assert_eq!(
            "connect=rerun+http://127.0.0.1:9876/proxy".parse::<LiveTarget>(),
            Ok(LiveTarget::Connect(
                "rerun+http://127.0.0.1:9876/proxy".into()
            ))
        );
        assert_eq!(
            "connect=rerun+http://10.0.0.2:4321/proxy".parse::<LiveTarget>(),
            Ok(LiveTarget::Connect(
                "rerun+http://10.0.0.2:4321/proxy".into()
            ))
        );
        assert_eq!(
            "save=out/live.rrd".parse::<LiveTarget>(),
            Ok(LiveTarget::Save("out/live.rrd".into()))
        );
        assert_eq!(
            "save=LIVE.RRD".parse::<LiveTarget>(),
            Ok(LiveTarget::Save("LIVE.RRD".into()))
        );
        for s in [
            "spawn",
            "connect=rerun+http://127.0.0.1:9876/proxy",
            "save=a.rrd",
        ] {
            assert_eq!(s.parse::<LiveTarget>().unwrap().to_string(), s);
        }
    }

    #[test]
    fn refuses_bad_values_with_a_typed_error() {
        let e = |s: &str| s.parse::<LiveTarget>().unwrap_err();
        assert_eq!(e(""), LiveTargetError::Unknown(String::new()));
        assert_eq!(e("Spawn"), LiveTargetError::Unknown("Spawn".into()));
        assert_eq!(e("save"), LiveTargetError::Unknown("save".into()));
        assert_eq!(e("spawn=x"), LiveTargetError::Unknown("spawn=x".into()));
        assert_eq!(e("connect="), LiveTargetError::EmptyUrl);
        assert_eq!(e("save="), LiveTargetError::EmptyPath);
        assert_eq!(
            e("save=live.mcap"),
            LiveTargetError::NotRrd("live.mcap".into())
        );
        assert_eq!(e("save=live"), LiveTargetError::NotRrd("live".into()));
        assert!(matches!(
            e("connect=http://127.0.0.1:9876"),
            LiveTargetError::BadUrl { .. }
        ));
        assert!(matches!(
            e("connect=not a url"),
            LiveTargetError::BadUrl { .. }
        ));
        assert!(matches!(
            e("connect=rerun+http://127.0.0.1:9876/catalog"),
            LiveTargetError::BadUrl { .. }
        ));
    }

    fn record(t: f64) -> StepRecord {
        let mut s = crate::session::Session::new(
            crate::session::SessionConfig::default(),
            &[Method::Iom],
            crate::robot::TeleopMan::HOME,
        )
        .unwrap();
        let mut out = None;
        let sample = crate::session::MasterSample {
            t,
            p: nalgebra::Vector3::new(0.3, 0.0, 0.3),
            r: crate::geometry::Rot::identity(),
        };
        s.step_dt_with(&sample, 1e-3, &mut |_, r: &StepRecord| out = Some(*r))
            .unwrap();
        out.unwrap()
    }

    /// The ring keeps the newest QUEUE items and counts the ones it discarded, oldest
    /// first.
    #[test]
    fn a_full_ring_drops_the_oldest_and_counts() {
        let shared = Shared {
            ring: ArrayQueue::new(QUEUE),
            dropped: AtomicU64::new(0),
            closed: AtomicBool::new(false),
        };
        let r = record(0.0);
        let n = QUEUE as i64 + 100;
        for k in 0..n {
            shared.push(Item::Step(0, k, r));
        }
        assert_eq!(shared.dropped.load(Ordering::Relaxed), 100);
        let mut stamps = Vec::new();
        while let Some(Item::Step(_, s, _)) = shared.ring.pop() {
            stamps.push(s);
        }
        assert_eq!(stamps, (100..n).collect::<Vec<_>>());
    }
}
