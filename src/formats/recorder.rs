//! Recording off the sample path: a [`NodeTap`] that hands each record to a writer thread
//! through a bounded channel, so a slow or full disk never stalls the mapping. When the
//! channel is full the record is dropped and counted; the count is reported in
//! `/iom/mapping` (`recording_dropped`) and by [`RecorderHandle::finish`]. Write errors
//! (a full disk) stop the writing, not the node: the thread keeps draining the channel
//! and counts what it could not write.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::Duration;

use super::mcap_native::{LaneOutput, McapFileError, McapRecorder};
use super::wall_clock_ns as now_ns;
use crate::net::engine::StampedMasterSample;
use crate::net::node::{NodeTap, OutputSet, TapDrops};
use crate::net::protocol::JointState;
use crate::recording::{JointSample, MasterPose, RecordingMeta};

/// Records in flight between the node and the writer thread.
pub const QUEUE: usize = 1 << 16;

/// How often the writer closes a chunk even when it is not full, so that a crash loses
/// at most this much.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// How long the writer sleeps between two drains of the channel (at 1 kHz about 40
/// records wait; [`QUEUE`] holds over a minute of them).
pub const DRAIN_EVERY: Duration = Duration::from_millis(20);

/// Run the writer below the node's threads (nice 10, Linux): where the cores are all busy
/// its encoding and compression then take a small share of a core instead of an even one.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: setpriority only reads its arguments; `who` 0 is the calling thread on Linux.
    // Lowering one's own priority needs no privilege.
    unsafe {
        let _ = libc::setpriority(libc::PRIO_PROCESS, 0, 10);
    }
}

#[derive(Debug)]
enum Msg {
    Master(u64, MasterPose),
    Joints(u64, JointSample),
    Clutch(u64),
    Output(u64, Box<LaneOutput>),
}

/// What a finished recording wrote and lost.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecorderTotals {
    /// The file.
    pub path: PathBuf,
    /// Messages written.
    pub written: u64,
    /// Records dropped because the channel was full.
    pub dropped: u64,
    /// Records not written because of a write error.
    pub failed: u64,
    /// The first write error, if any.
    pub error: Option<String>,
}

struct Shared {
    dropped: AtomicU64,
}

/// The node's side: cheap, never blocks.
pub struct RecorderTap {
    tx: SyncSender<Msg>,
    shared: Arc<Shared>,
}

/// The owner's side: joins the writer and writes the summary.
pub struct RecorderHandle {
    thread: Option<JoinHandle<RecorderTotals>>,
    shared: Arc<Shared>,
}

/// Start recording one lane (`method`) to `path`, its output topics at `outputs_hz`
/// ([`McapRecorder::outputs_hz`]; `None`: every step): the file is created now (an error
/// here is the caller's to report), then written by a thread.
pub fn start(
    path: &Path,
    meta: &RecordingMeta,
    method: &str,
    outputs_hz: Option<f64>,
) -> Result<(RecorderTap, RecorderHandle), McapFileError> {
    let mut rec = McapRecorder::create(path, meta, &[method])?;
    rec.outputs_hz(outputs_hz);
    let (tx, rx) = sync_channel(QUEUE);
    let shared = Arc::new(Shared {
        dropped: AtomicU64::new(0),
    });
    let s2 = shared.clone();
    let method = method.to_string();
    let path = path.to_path_buf();
    let thread = std::thread::Builder::new()
        .name("iom-recorder".into())
        .spawn(move || writer(rec, rx, &method, path, s2))
        .map_err(|source| McapFileError::Io {
            path: PathBuf::new(),
            source,
        })?;
    Ok((
        RecorderTap {
            tx,
            shared: shared.clone(),
        },
        RecorderHandle {
            thread: Some(thread),
            shared,
        },
    ))
}

fn writer(
    mut rec: McapRecorder<std::io::BufWriter<std::fs::File>>,
    rx: Receiver<Msg>,
    method: &str,
    path: PathBuf,
    shared: Arc<Shared>,
) -> RecorderTotals {
    let mut failed = 0u64;
    let mut error: Option<String> = None;
    let mut last_flush = std::time::Instant::now();
    lower_priority();
    loop {
        // A writer blocked in `recv` makes every send a wake-up: a futex call on the node's
        // thread, then this thread scheduled onto a core the node's threads are using. One
        // that sleeps and then drains what has come costs the sender nothing but the copy.
        std::thread::sleep(DRAIN_EVERY);
        let mut disconnected = false;
        loop {
            let msg = match rx.try_recv() {
                Ok(m) => m,
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => {
                    disconnected = true;
                    break;
                }
            };
            if error.is_some() {
                failed += 1;
                continue;
            }
            let dropped = shared.dropped.load(Ordering::Relaxed);
            let r = match msg {
                Msg::Master(t, m) => rec.master(t, &m),
                Msg::Joints(t, j) => rec.joints(t, &j),
                Msg::Clutch(t) => rec.event(t, t as i64, "clutch", "re-clutch request"),
                Msg::Output(t, o) => rec.output(t, method, &o, dropped),
            };
            if let Err(e) = r {
                failed += 1;
                error = Some(e.to_string());
            }
        }
        if error.is_none() && last_flush.elapsed() >= FLUSH_EVERY {
            last_flush = std::time::Instant::now();
            if let Err(e) = rec.flush() {
                error = Some(e.to_string());
            }
        }
        if disconnected {
            break;
        }
    }
    let written = rec.messages();
    if error.is_none()
        && let Err(e) = rec.finish()
    {
        error = Some(e.to_string());
    }
    RecorderTotals {
        path,
        written,
        dropped: shared.dropped.load(Ordering::Relaxed),
        failed,
        error,
    }
}

impl RecorderTap {
    fn send(&self, m: Msg) {
        match self.tx.try_send(m) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

impl NodeTap for RecorderTap {
    fn input(&mut self, s: &StampedMasterSample) {
        self.send(Msg::Master(
            now_ns(),
            MasterPose::new(s.header.stamp.as_signed_nanos(), &s.p_m, &s.r_m),
        ));
    }

    fn joints(&mut self, js: &JointState) {
        self.send(Msg::Joints(
            now_ns(),
            JointSample {
                stamp_ns: js.header.stamp.as_signed_nanos(),
                name: js.name.clone(),
                position: js.position.clone(),
            },
        ));
    }

    fn reclutch(&mut self) {
        self.send(Msg::Clutch(now_ns()));
    }

    fn output(&mut self, o: &OutputSet) {
        let m = &o.mapping;
        let k = m.kappa.into_inner();
        self.send(Msg::Output(
            now_ns(),
            Box::new(LaneOutput {
                stamp_ns: o.header.stamp.as_signed_nanos(),
                seq: m.seq,
                p_m: o.p_m,
                r_m: o.r_m,
                p_sd: o.p_sd,
                r_sd: o.r_sd,
                p_s: o.p_s,
                r_s: o.r_s,
                theta_min: m.theta_min,
                kappa: [k.x, k.y, k.z],
                kappa_singular: m.kappa_singular,
                distance: m.distance,
                degenerate_margin: m.degenerate_margin,
                status: m.status,
                stale: m.stale,
            }),
        ));
    }

    fn drops(&self) -> TapDrops {
        TapDrops {
            recording: Some(self.shared.dropped.load(Ordering::Relaxed)),
            ..TapDrops::default()
        }
    }
}

impl RecorderHandle {
    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Wait for the writer to drain and close the file. The tap must have been dropped
    /// (taken off the node) first, or this waits for it.
    pub fn finish(mut self) -> RecorderTotals {
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(t)) => t,
            _ => RecorderTotals {
                path: PathBuf::new(),
                written: 0,
                dropped: self.dropped(),
                failed: 0,
                error: Some("the recorder thread panicked".into()),
            },
        }
    }
}
