//! One client's outgoing side: a bounded queue that drops its oldest frames, per-topic
//! subscriptions with rosbridge's throttle and queue length, and frames serialised once
//! per flavour for all subscribers.

use std::cell::OnceCell;
use std::collections::{HashMap, VecDeque};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering::Relaxed};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::sync::Notify;
use tokio_tungstenite::tungstenite::Utf8Bytes;
use tokio_tungstenite::tungstenite::protocol::CloseFrame;

use crate::net::protocol::{Flavour, Level, status_frame};
use crate::net::stats::ClientSnapshot;

/// One `subscribe` request of a topic.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct SubRequest {
    /// The subscription's id (several per topic are allowed).
    pub(super) id: Option<String>,
    /// Minimum time between two messages.
    pub(super) throttle: Duration,
    /// Messages kept while throttled.
    pub(super) queue_length: usize,
}

/// A client's subscription of one topic: its requests merged.
#[derive(Debug)]
pub(super) struct SubState {
    flavour: Flavour,
    pub(super) requests: Vec<SubRequest>,
    /// Effective options: rosbridge merges several subscriptions of one topic with the
    /// smallest throttle and the largest queue.
    throttle: Duration,
    queue_length: usize,
    last_sent: Option<Instant>,
    pending: VecDeque<Utf8Bytes>,
}

impl SubState {
    /// No request yet.
    pub(super) fn new(flavour: Flavour) -> Self {
        Self {
            flavour,
            requests: Vec::new(),
            throttle: Duration::ZERO,
            queue_length: 0,
            last_sent: None,
            pending: VecDeque::new(),
        }
    }

    /// Add or replace (same id) a request and re-merge.
    pub(super) fn add(&mut self, flavour: Flavour, sub: SubRequest) {
        self.flavour = flavour;
        self.requests.retain(|r| r.id != sub.id);
        self.requests.push(sub);
        self.recompute();
    }

    /// Re-merge the options after the requests changed.
    pub(super) fn recompute(&mut self) {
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

/// What waits to be written to one client.
#[derive(Debug)]
pub(super) struct OutQueue {
    frames: VecDeque<Utf8Bytes>,
    cap: usize,
    /// topic → subscription.
    pub(super) subs: HashMap<String, SubState>,
    unreported_drops: u64,
    last_drop_report: Option<Instant>,
    close: Option<CloseFrame>,
}

/// One connected client: its outgoing queue, status level and counters.
pub(super) struct Client {
    pub(super) id: u64,
    pub(super) addr: SocketAddr,
    pub(super) q: Mutex<OutQueue>,
    /// Wakes the client's writer.
    pub(super) notify: Notify,
    /// The least severe status level it wants, as [`level_to_u8`].
    pub(super) level: AtomicU8,
    pub(super) msgs_in: AtomicU64,
    pub(super) msgs_out: AtomicU64,
    dropped: AtomicU64,
    pub(super) errors: AtomicU64,
}

/// A status level as stored in [`Client::level`].
pub(super) fn level_to_u8(level: Level) -> u8 {
    match level {
        Level::None => 0,
        Level::Error => 1,
        Level::Warning => 2,
        Level::Info => 3,
    }
}

/// Lock a mutex, also when a panic poisoned it.
pub(super) fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    // A panic while holding a lock would be a bug; keep serving rather than cascade.
    mutex.lock().unwrap_or_else(|e| e.into_inner())
}

impl Client {
    pub(super) fn new(id: u64, addr: SocketAddr, cap: usize) -> Self {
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

    fn push_locked(&self, queue: &mut OutQueue, frame: Utf8Bytes, total_drops: &AtomicU64) {
        if queue.frames.len() >= queue.cap {
            queue.frames.pop_front();
            queue.unreported_drops += 1;
            self.dropped.fetch_add(1, Relaxed);
            total_drops.fetch_add(1, Relaxed);
        }
        queue.frames.push_back(frame);
    }

    /// Queue a frame for this client outside any subscription (status replies).
    fn push(&self, frame: Utf8Bytes, total_drops: &AtomicU64) {
        {
            let mut queue = lock(&self.q);
            if queue.close.is_some() {
                return;
            }
            self.push_locked(&mut queue, frame, total_drops);
        }
        self.notify.notify_one();
    }

    pub(super) fn status(
        &self,
        level: Level,
        msg: &str,
        id: Option<&str>,
        total_drops: &AtomicU64,
    ) {
        if level_to_u8(level) <= self.level.load(Relaxed) {
            self.push(status_frame(level, msg, id).into(), total_drops);
        }
    }

    /// Deliver a topic frame, honouring this client's throttle for the topic.
    pub(super) fn deliver(
        &self,
        topic: &str,
        frames: &LazyFrames<'_>,
        now: Instant,
        total_drops: &AtomicU64,
    ) {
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
    pub(super) fn take(
        &self,
        out: &mut Vec<Utf8Bytes>,
        now: Instant,
        report_every: Duration,
    ) -> Take {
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

    pub(super) fn request_close(&self, frame: CloseFrame) {
        {
            let mut q = lock(&self.q);
            if q.close.is_none() {
                q.close = Some(frame);
            }
        }
        self.notify.notify_one();
    }

    pub(super) fn snapshot(&self) -> ClientSnapshot {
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

/// What [`Client::take`] found besides frames.
pub(super) struct Take {
    /// When the next throttled frame becomes due.
    pub(super) next_due: Option<Instant>,
    /// Close the connection with this frame (nothing is left to send).
    pub(super) close: Option<CloseFrame>,
}

/// A frame serialised at most once per flavour, on first need.
pub(super) struct LazyFrames<'a> {
    make: &'a dyn Fn(Flavour) -> String,
    ros1: OnceCell<Utf8Bytes>,
    ros2: OnceCell<Utf8Bytes>,
}

impl<'a> LazyFrames<'a> {
    pub(super) fn new(make: &'a dyn Fn(Flavour) -> String) -> Self {
        Self {
            make,
            ros1: OnceCell::new(),
            ros2: OnceCell::new(),
        }
    }

    pub(super) fn get(&self, flavour: Flavour) -> Utf8Bytes {
        let cell = match flavour {
            Flavour::Ros1 => &self.ros1,
            Flavour::Ros2 => &self.ros2,
        };
        cell.get_or_init(|| (self.make)(flavour).into()).clone()
    }
}
