//! The native app's "Rerun" menu: save what robot mode has run to an `.rrd` file, or stream
//! every step live to a viewer (docs/rerun.md, "The app's Rerun menu").
//!
//! - **Save** (a thread per file, progress in the top bar, the result in the banner): a
//!   scripted drive is re-run from t = 0 to now on a clone of the simulation (the driver
//!   is deterministic, so the records are bit-identical to the ones the app showed; the
//!   thread checks the last ones and says so if they differ: a re-clutch, a joint slider or
//!   a tuning change during the script); a manual drive writes the steps the app has taken,
//!   kept in a bounded ring of the last [`RING_RECORDS`] step records (all lanes together).
//! - **Stream**: every step the simulation takes goes through the drop-oldest ring of
//!   [`crate::rerun_log::live`] to a thread that owns the sink; the app never waits for the
//!   viewer. A refused or absent viewer is said once in the banner and its steps are
//!   counted; toggling off closes the stream on a thread (flushed, bounded) and says what
//!   it logged and lost.
//!
//! Both use the entity paths, timelines and blueprint of `iom-viz experiment --rrd`, one
//! lane per method named after it, `stamp` = `sim_time` = the session's t.
//!
//! The steps reach the menu as a [`StepSink`] next to the plots' history while the
//! simulation advances; a step taken elsewhere (the panel's "Step") is picked up at the
//! next frame from the lanes' last records, and a reset or seek is seen as a jump of the
//! step count (the ring restarts; a live stream gets an entry on `events`).

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::time::Duration;

use eframe::egui;
use egui::containers::menu::{MenuButton, MenuConfig};

use crate::geometry::Method;
use crate::rerun_log::experiment::stamp_ns;
use crate::rerun_log::live::{self, LiveEvent, LiveFeed, LiveHandle, LiveTarget, LiveTargetError};
use crate::rerun_log::{EventLevel, LaneSpec, RerunSink, SinkOptions, StampKind};
use crate::session::driver::{Drive, Sim};
use crate::session::{StepRecord, StepSink};

/// Most records a replay's save re-runs into memory (~210 MB of step records; three lanes
/// for 166 s at 1 kHz): a longer replay is logged by `iom-viz replay --rrd`, which streams.
pub const MAX_REPLAY_RECORDS: usize = 500_000;

/// The file name the save field starts with (in the working directory).
pub const DEFAULT_PATH: &str = "iom-viz-session.rrd";

/// The most step records (all lanes together) a manual drive keeps for "Save": 65 536
/// records of 424 bytes, 28 MB; 65 s of one lane at 1 kHz, 21 s of three. Older steps are
/// dropped, whole steps first.
pub const RING_RECORDS: usize = 65_536;

/// How long closing a stream may take to log what is still in the ring (on top of the
/// sink's flush timeout); it runs on a thread.
const CLOSE_DRAIN: Duration = Duration::from_secs(5);

/// How often the UI looks at the running jobs.
const POLL: Duration = Duration::from_millis(100);

/// The steps robot mode has taken since its timeline last restarted, bounded.
#[derive(Debug, Default)]
struct Capture {
    /// The lanes the records belong to.
    methods: Vec<Method>,
    /// Whole steps, lanes interleaved (`methods.len()` records per step).
    ring: VecDeque<StepRecord>,
    /// The lanes of the step being recorded.
    partial: Vec<StepRecord>,
    /// The simulation's step count after the last recorded step; `None` before the first
    /// look at it.
    next: Option<u64>,
    /// Whole steps dropped from the front since the timeline restarted.
    dropped: u64,
}

impl Capture {
    fn steps_max(&self) -> usize {
        (RING_RECORDS / self.methods.len().max(1)).max(1)
    }

    /// Forget the records: a new timeline starting at step `next`.
    fn restart(&mut self, methods: &[Method], next: u64) {
        self.methods = methods.to_vec();
        self.ring.clear();
        self.partial.clear();
        self.next = Some(next);
        self.dropped = 0;
    }

    fn record(&mut self, lane: usize, r: &StepRecord) {
        let n = self.methods.len();
        if lane != self.partial.len() || lane >= n {
            // Records out of lane order belong to no step of these lanes.
            self.partial.clear();
            return;
        }
        self.partial.push(*r);
        if self.partial.len() < n {
            return;
        }
        // Room first, so that the ring never holds more than its bound (nor allocates
        // past it).
        if self.ring.len() + n > self.steps_max() * n {
            self.ring.drain(..n);
            self.dropped += 1;
        }
        self.ring.extend(self.partial.drain(..));
        self.next = self.next.map(|k| k + 1);
    }

    fn steps(&self) -> usize {
        self.ring.len() / self.methods.len().max(1)
    }
}

/// An open live stream.
struct Live {
    feed: LiveFeed,
    handle: LiveHandle,
    url: String,
}

/// A save running on its thread.
struct SaveJob {
    path: PathBuf,
    done: Arc<AtomicU64>,
    total: u64,
    result: Receiver<String>,
}

/// What the menu asked for this frame; done by [`RerunMenu::frame`], which has the
/// simulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Request {
    Save,
    Stream(bool),
}

/// The menu's state: the two fields, the ring of a manual drive, the stream, the jobs.
pub struct RerunMenu {
    /// The `.rrd` file "Save session" writes.
    pub path: String,
    /// The viewer's gRPC proxy URL.
    pub url: String,
    capture: Capture,
    live: Option<Live>,
    saves: Vec<SaveJob>,
    closing: Vec<Receiver<String>>,
    request: Option<Request>,
    /// The viewer notices and job results, from the threads to the banner.
    tx: Sender<String>,
    rx: Receiver<String>,
}

impl std::fmt::Debug for RerunMenu {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RerunMenu")
            .field("path", &self.path)
            .field("url", &self.url)
            .field("captured_steps", &self.capture.steps())
            .field("streaming", &self.live.is_some())
            .field("saves", &self.saves.len())
            .finish_non_exhaustive()
    }
}

impl Default for RerunMenu {
    fn default() -> Self {
        let (tx, rx) = channel();
        Self {
            path: DEFAULT_PATH.to_string(),
            url: rerun::DEFAULT_CONNECT_URL.to_string(),
            capture: Capture::default(),
            live: None,
            saves: Vec::new(),
            closing: Vec::new(),
            request: None,
            tx,
            rx,
        }
    }
}

/// Every step the simulation takes while the app advances it: into the ring, and to the
/// viewer while streaming (a copy into the live ring; never waits).
impl StepSink for RerunMenu {
    fn record(&mut self, lane: usize, r: &StepRecord) {
        self.capture.record(lane, r);
        if let Some(l) = &self.live {
            l.feed.step(lane, stamp_ns(r.t), r);
        }
    }
}

/// The file to write, or why not.
fn check_path(path: &str) -> Result<PathBuf, String> {
    let path = path.trim();
    if path.is_empty() {
        return Err("Rerun: give the file to save to (FILE.rrd)".into());
    }
    let p = PathBuf::from(path);
    if !p.extension().is_some_and(|e| e.eq_ignore_ascii_case("rrd")) {
        return Err(format!("Rerun: {path:?}: the file must end in .rrd"));
    }
    Ok(p)
}

/// The viewer URL, or why not (the parser of `serve --rerun connect=URL`).
fn check_url(url: &str) -> Result<String, String> {
    let url = url.trim();
    match format!("connect={url}").parse::<LiveTarget>() {
        Ok(LiveTarget::Connect(u)) => Ok(u),
        Err(LiveTargetError::EmptyUrl) => Err(format!(
            "Rerun: give the viewer's URL (the default is {})",
            rerun::DEFAULT_CONNECT_URL
        )),
        Err(LiveTargetError::BadUrl { reason, .. }) => Err(format!(
            "Rerun: {url:?} is not a Rerun proxy URL like {} ({reason})",
            rerun::DEFAULT_CONNECT_URL
        )),
        Ok(other) => Err(format!("Rerun: {url:?} is not a viewer URL ({other})")),
        Err(e) => Err(format!("Rerun: {e}")),
    }
}

/// `opts` drawing the simulation's robot.
fn with_model(opts: SinkOptions, sim: &Sim) -> SinkOptions {
    SinkOptions {
        model: sim.config().model.clone(),
        ..opts
    }
}

fn spawn_named(name: &str, f: impl FnOnce() + Send + 'static) -> Result<(), String> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn(f)
        .map(|_| ())
        .map_err(|e| format!("Rerun: cannot start a thread: {e}"))
}

/// What a save writes.
enum Source {
    /// A scripted drive: re-run the clone from t = 0 to its t.
    Script { sim: Box<Sim>, label: &'static str },
    /// A manual drive: the ring's whole steps.
    Steps {
        records: Vec<StepRecord>,
        dropped: u64,
    },
}

fn span(first: Option<&StepRecord>, last: Option<&StepRecord>) -> String {
    match (first, last) {
        (Some(a), Some(b)) => format!("t = {:.3} … {:.3} s", a.t, b.t),
        _ => String::new(),
    }
}

/// The save thread: log, finish, say how it went.
fn write(
    mut sink: RerunSink,
    source: Source,
    lanes: usize,
    path: &Path,
    done: &AtomicU64,
) -> String {
    let shown = path.display();
    let mut first_err = None;
    let note = match source {
        Source::Script { sim, label } => {
            let t = sim.time();
            let mut replay = sim.clone();
            let mut first = None;
            let mut last = None;
            let r = sink.log_event(
                0,
                &format!("{label}: clutch, the offsets of eq 30 captured"),
                EventLevel::Info,
            );
            first_err = r.err();
            replay.seek(t, &mut |lane: usize, r: &StepRecord| {
                if first_err.is_none()
                    && let Err(e) = sink.log_step(lane, stamp_ns(r.t), r)
                {
                    first_err = Some(e);
                }
                first.get_or_insert(*r);
                last = Some(*r);
                if lane + 1 == lanes {
                    done.fetch_add(1, Ordering::Relaxed);
                }
            });
            let same = replay
                .session()
                .lanes()
                .iter()
                .zip(sim.session().lanes())
                .all(|(a, b)| a.last() == b.last());
            let range = span(first.as_ref(), last.as_ref());
            if same {
                format!("{label} re-run from t = 0, {range}; bit-identical to the session")
            } else {
                format!(
                    "{label} re-run from t = 0 with the current settings, {range}; it differs \
                     from what the app ran (re-clutched, joints set or tuning changed during \
                     the script)"
                )
            }
        }
        Source::Steps { records, dropped } => {
            let range = span(records.first(), records.last());
            if let Some(r0) = records.first() {
                let r = sink.log_event(
                    stamp_ns(r0.t),
                    "manual drive: the steps the app took",
                    EventLevel::Info,
                );
                first_err = r.err();
            }
            for (k, r) in records.iter().enumerate() {
                let lane = k % lanes;
                if first_err.is_none()
                    && let Err(e) = sink.log_step(lane, stamp_ns(r.t), r)
                {
                    first_err = Some(e);
                }
                if lane + 1 == lanes {
                    done.fetch_add(1, Ordering::Relaxed);
                }
            }
            if dropped > 0 {
                format!(
                    "the steps taken, {range}; the {dropped} oldest steps were dropped (the app \
                     keeps {RING_RECORDS} records)"
                )
            } else {
                format!("the steps taken, {range}")
            }
        }
    };
    let finished = sink.finish();
    match first_err.map(Err).unwrap_or(finished) {
        Ok(()) => format!(
            "Rerun: saved {} steps × {lanes} lanes to {shown} ({note})",
            done.load(Ordering::Relaxed)
        ),
        Err(e) => format!("Rerun: saving to {shown} failed: {e}"),
    }
}

impl RerunMenu {
    /// The "Rerun" menu button and its popup, and a progress note while files are being
    /// written. What is asked for is done at the next [`RerunMenu::frame`].
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        MenuButton::new("Rerun")
            .config(MenuConfig::new().close_behavior(egui::PopupCloseBehavior::CloseOnClickOutside))
            .ui(ui, |ui| self.menu(ui));
        let (done, total) = self.saves.iter().fold((0, 0), |(d, t), j| {
            (d + j.done.load(Ordering::Relaxed), t + j.total)
        });
        if total > 0 {
            ui.small(format!("saving .rrd: {done} / {total} steps"));
        }
    }

    fn menu(&mut self, ui: &mut egui::Ui) {
        ui.set_min_width(340.0);
        ui.strong("Save to a file");
        ui.horizontal(|ui| {
            ui.label("file");
            ui.add(
                egui::TextEdit::singleline(&mut self.path)
                    .desired_width(260.0)
                    .hint_text("session.rrd"),
            );
        });
        if ui
            .button("Save session to .rrd…")
            .on_hover_text(
                "a script: re-run from t = 0 to now; manual: the steps taken (the last \
                 65 536 records); all lanes, written on a thread",
            )
            .clicked()
        {
            self.request = Some(Request::Save);
        }
        ui.separator();
        ui.strong("Live");
        ui.horizontal(|ui| {
            ui.label("viewer");
            ui.add(
                egui::TextEdit::singleline(&mut self.url)
                    .desired_width(260.0)
                    .hint_text(rerun::DEFAULT_CONNECT_URL),
            );
        });
        let mut on = self.live.is_some();
        if ui
            .toggle_value(&mut on, "Stream live to viewer")
            .on_hover_text(
                "every step to a Rerun viewer (`rerun` starts one on the default URL); never \
                 waits for it: a full queue drops the oldest steps",
            )
            .clicked()
        {
            self.request = Some(Request::Stream(on));
        }
        if let Some(l) = &self.live {
            let state = match l.handle.connected() {
                Some(true) => "connected",
                Some(false) => "not connected",
                None => "writing",
            };
            ui.small(format!(
                "{}: {state}, {} dropped (queue full)",
                l.url,
                l.handle.dropped()
            ));
        }
    }

    /// Once per frame, before the simulation advances: follow its timeline, do what the
    /// menu asked for, and move finished jobs' results and viewer notices to `messages`.
    ///
    /// `replayed`, while replay mode is on, gives the replay's records so far (the
    /// recording re-run from its start to the scrub position): "Save" writes those.
    pub fn frame(
        &mut self,
        sim: &Sim,
        replayed: Option<&dyn Fn() -> Result<Vec<StepRecord>, String>>,
        messages: &mut Vec<String>,
        ctx: &egui::Context,
    ) {
        if self.observe(sim) && self.live.is_some() {
            // A sink's lanes are fixed: the new ones go to a new recording.
            self.stop_stream();
            if let Err(e) = self.start_stream(sim, ctx) {
                messages.push(e);
            } else {
                messages
                    .push("Rerun: the lanes changed; streaming goes on as a new recording".into());
            }
        }
        match self.request.take() {
            Some(Request::Save) => {
                if let Err(e) = self.start_save(sim, replayed, ctx) {
                    messages.push(e);
                }
            }
            Some(Request::Stream(true)) if self.live.is_none() => {
                if let Err(e) = self.start_stream(sim, ctx) {
                    messages.push(e);
                }
            }
            Some(Request::Stream(false)) => self.stop_stream(),
            _ => {}
        }
        self.poll(messages);
        if self.busy() || self.live.is_some() {
            ctx.request_repaint_after(POLL);
        }
    }

    /// Follow the simulation's step count: a step taken outside the sink (one step from
    /// the panel) is taken from the lanes' last records; any other change restarts the
    /// ring. Returns whether the lanes changed.
    fn observe(&mut self, sim: &Sim) -> bool {
        let steps = sim.steps();
        if self.capture.methods != sim.methods() {
            self.capture.restart(sim.methods(), steps);
            return true;
        }
        match self.capture.next {
            Some(k) if k == steps => {}
            Some(k) if steps == k + 1 => {
                let t = k as f64 * sim.dt_s();
                let last: Vec<StepRecord> = sim
                    .session()
                    .lanes()
                    .iter()
                    .filter_map(|l| l.last().copied())
                    .filter(|r| r.t == t)
                    .collect();
                if last.len() == sim.methods().len() {
                    for (lane, r) in last.iter().enumerate() {
                        self.record(lane, r);
                    }
                } else {
                    self.jump(sim);
                }
            }
            _ => self.jump(sim),
        }
        false
    }

    fn jump(&mut self, sim: &Sim) {
        self.capture.restart(sim.methods(), sim.steps());
        if let Some(l) = &self.live {
            l.feed.event(stamp_ns(sim.time()), LiveEvent::TimelineJump);
        }
    }

    /// Whether something asked for is not done yet: a request for the next frame, a save
    /// or the closing of a stream still running.
    pub fn busy(&self) -> bool {
        self.request.is_some() || !self.saves.is_empty() || !self.closing.is_empty()
    }

    /// Whether a live stream is open.
    pub fn streaming(&self) -> bool {
        self.live.is_some()
    }

    /// Whether the stream's viewer is connected (`None` while not streaming).
    pub fn connected(&self) -> Option<bool> {
        self.live.as_ref().and_then(|l| l.handle.connected())
    }

    /// Ask for a save at the next frame (the menu's button).
    pub fn request_save(&mut self) {
        self.request = Some(Request::Save);
    }

    /// Ask for the stream on or off at the next frame (the menu's toggle).
    pub fn request_stream(&mut self, on: bool) {
        self.request = Some(Request::Stream(on));
    }

    fn poll(&mut self, messages: &mut Vec<String>) {
        while let Ok(m) = self.rx.try_recv() {
            messages.push(m);
        }
        self.saves.retain(|j| match j.result.try_recv() {
            Ok(m) => {
                messages.push(m);
                false
            }
            Err(TryRecvError::Empty) => true,
            Err(TryRecvError::Disconnected) => {
                messages.push(format!(
                    "Rerun: saving to {} stopped without a result",
                    j.path.display()
                ));
                false
            }
        });
        self.closing.retain(|r| match r.try_recv() {
            Ok(m) => {
                messages.push(m);
                false
            }
            Err(TryRecvError::Empty) => true,
            Err(TryRecvError::Disconnected) => false,
        });
    }

    fn start_save(
        &mut self,
        sim: &Sim,
        replayed: Option<&dyn Fn() -> Result<Vec<StepRecord>, String>>,
        ctx: &egui::Context,
    ) -> Result<(), String> {
        let path = check_path(&self.path)?;
        if self.saves.iter().any(|j| j.path == path) {
            return Err(format!(
                "Rerun: {} is still being written; wait for it or pick another file",
                path.display()
            ));
        }
        let lanes = sim.methods().len();
        let (source, total) = match (replayed, sim.drive()) {
            (Some(records), _) => {
                let records = records()?;
                let steps = (records.len() / lanes.max(1)) as u64;
                (
                    Source::Steps {
                        records,
                        dropped: 0,
                    },
                    steps,
                )
            }
            (None, drive) => match drive {
                Drive::Script(choice) => (
                    Source::Script {
                        sim: Box::new(sim.clone()),
                        label: choice.label(),
                    },
                    sim.steps(),
                ),
                Drive::Manual => (
                    Source::Steps {
                        records: self.capture.ring.iter().copied().collect(),
                        dropped: self.capture.dropped,
                    },
                    self.capture.steps() as u64,
                ),
            },
        };
        if total == 0 {
            return Err("Rerun: nothing to save yet: the session has taken no steps".into());
        }
        let opts = with_model(SinkOptions::buffered(), sim);
        let sink = RerunSink::save(&path, LaneSpec::of_methods(sim.methods()), opts)
            .map_err(|e| format!("Rerun: cannot write {}: {e}", path.display()))?;
        let done = Arc::new(AtomicU64::new(0));
        let (tx, result) = channel();
        let (d2, p2, ctx) = (done.clone(), path.clone(), ctx.clone());
        spawn_named("iom-rrd-save", move || {
            let m = write(sink, source, lanes, &p2, &d2);
            let _ = tx.send(m);
            ctx.request_repaint();
        })?;
        self.saves.push(SaveJob {
            path,
            done,
            total,
            result,
        });
        Ok(())
    }

    fn start_stream(&mut self, sim: &Sim, ctx: &egui::Context) -> Result<(), String> {
        let url = check_url(&self.url)?;
        let opts = with_model(
            SinkOptions {
                stamp: StampKind::Duration,
                ..SinkOptions::live()
            },
            sim,
        );
        let (tx, ctx) = (self.tx.clone(), ctx.clone());
        let notify = Box::new(move |m: &str| {
            let _ = tx.send(m.to_string());
            ctx.request_repaint();
        });
        let (feed, handle) = live::start_lanes(
            &LiveTarget::Connect(url.clone()),
            LaneSpec::of_methods(sim.methods()),
            opts,
            notify,
        )
        .map_err(|e| format!("Rerun: cannot stream to {url}: {e}"))?;
        self.live = Some(Live { feed, handle, url });
        Ok(())
    }

    /// Close the stream on a thread: what is in the ring is logged, the sink flushed (both
    /// bounded), and the totals go to the banner.
    fn stop_stream(&mut self) {
        let Some(l) = self.live.take() else {
            return;
        };
        let (tx, rx) = channel();
        let url = l.url;
        let handle = l.handle;
        let closed = spawn_named("iom-rerun-close", move || {
            let t = handle.finish(CLOSE_DRAIN);
            let mut m = format!(
                "Rerun: stream to {url} closed: {} steps logged, {} dropped (queue full), {} not \
                 sent (no viewer), {} refused",
                t.logged, t.dropped, t.unsent, t.failed
            );
            if let Some(e) = t.error {
                m.push_str(&format!("; {e}"));
            }
            let _ = tx.send(m);
        });
        match closed {
            Ok(()) => self.closing.push(rx),
            Err(e) => {
                let _ = self.tx.send(e);
            }
        }
    }

    fn record(&mut self, lane: usize, r: &StepRecord) {
        StepSink::record(self, lane, r);
    }
}

impl Drop for RerunMenu {
    /// An open stream is closed (bounded) so that the viewer gets what is in the ring.
    fn drop(&mut self) {
        if let Some(l) = self.live.take() {
            let _ = l.handle.finish(Duration::from_secs(1));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::SessionConfig;

    fn sim(methods: &[Method]) -> Sim {
        Sim::new(SessionConfig::default(), methods).unwrap()
    }

    /// The ring keeps whole steps in lane order, at most RING_RECORDS records, and drops
    /// the oldest steps first.
    #[test]
    fn the_ring_is_bounded_and_keeps_the_newest_whole_steps() {
        let methods = [
            Method::Iom,
            Method::Dmm,
            Method::Epdm(crate::geometry::EpdmAxis::X),
        ];
        let mut s = sim(&methods);
        let mut m = RerunMenu::default();
        assert!(!m.observe(&s) || m.capture.steps() == 0);
        let cap = RING_RECORDS / 3;
        let extra = 50;
        let mut n = 0;
        while n < cap + extra {
            n += s.advance(0.25, &mut m);
        }
        assert_eq!(m.capture.steps(), cap);
        assert_eq!(m.capture.ring.len(), cap * 3);
        assert!(
            m.capture.ring.capacity() <= RING_RECORDS,
            "no growth past the bound"
        );
        assert_eq!(m.capture.dropped, (n - cap) as u64);
        let dt = s.dt_s();
        for (k, r) in m.capture.ring.iter().enumerate() {
            let step = (n - cap + k / 3) as f64;
            assert_eq!(r.t, step * dt, "record {k}");
        }
        let last = m.capture.ring.range(m.capture.ring.len() - 3..);
        for (lane, r) in last.enumerate() {
            assert_eq!(Some(r), s.session().lanes()[lane].last());
        }
        assert_eq!(m.capture.next, Some(s.steps()));
    }

    /// A step taken outside the sink is picked up from the lanes' last records; a reset
    /// restarts the ring; other lanes restart it too and are reported.
    #[test]
    fn single_steps_resets_and_new_lanes_are_followed() {
        let mut s = sim(&[Method::Iom, Method::Dmm]);
        let mut m = RerunMenu::default();
        m.observe(&s);
        s.advance(0.01, &mut m);
        assert_eq!(m.capture.steps(), 10);
        s.single_step(&mut ());
        assert!(!m.observe(&s));
        assert_eq!(m.capture.steps(), 11);
        assert_eq!(
            m.capture.ring.back(),
            s.session().lanes()[1].last(),
            "the last lane's record"
        );
        s.advance(0.005, &mut m);
        assert_eq!(m.capture.steps(), 16);
        s.reset();
        m.observe(&s);
        assert_eq!(m.capture.steps(), 0);
        assert_eq!(m.capture.next, Some(0));
        s.advance(0.003, &mut m);
        assert_eq!(m.capture.ring.front().unwrap().t, 0.0);
        s.set_config(SessionConfig::default(), &[Method::Iom])
            .unwrap();
        assert!(m.observe(&s), "new lanes");
        assert_eq!(m.capture.steps(), 0);
    }

    #[test]
    fn bad_paths_and_urls_are_refused_with_the_reason() {
        assert!(check_path("").unwrap_err().contains("give the file"));
        assert!(
            check_path("out.mcap")
                .unwrap_err()
                .contains("must end in .rrd")
        );
        assert_eq!(check_path(" a/b.RRD ").unwrap(), PathBuf::from("a/b.RRD"));
        assert_eq!(
            check_url(rerun::DEFAULT_CONNECT_URL).unwrap(),
            rerun::DEFAULT_CONNECT_URL
        );
        assert!(check_url("").unwrap_err().contains("give the viewer's URL"));
        for bad in [
            "http://127.0.0.1:9876",
            "not a url",
            "rerun+http://127.0.0.1:9876/catalog",
        ] {
            let e = check_url(bad).unwrap_err();
            assert!(e.contains("not a Rerun proxy URL"), "{bad}: {e}");
        }
    }

    /// About 0.4 KB a record, as RING_RECORDS's memory bound says.
    #[test]
    fn a_record_is_about_half_a_kilobyte() {
        let size = std::mem::size_of::<StepRecord>();
        assert!((256..=640).contains(&size), "{size} bytes");
        eprintln!("StepRecord: {size} bytes");
    }
}
