//! The recent past of every lane, for the live plots: per-lane ring buffers of compact
//! samples with a fixed capacity (built once; recording never allocates), window queries
//! and min/max decimation for drawing, and CSV export.
//!
//! A [`History`] is a [`StepSink`]: the driver hands it every lane's [`StepRecord`] each
//! step. Only what the plots and the CSV export need is kept ([`Sample`], 80 bytes, the
//! vectors as `f32`: 60 s at 1 kHz of three lanes is ~14 MB).

mod csv;
mod ring;
mod sample;
mod window;

pub use csv::CSV_HEADER;
pub use sample::{Sample, Series};
pub use window::Window;

use ring::Ring;

use crate::geometry::Method;
use crate::session::script::Script;
use crate::session::{Session, SessionConfig, SessionError, StepRecord, StepSink};

/// Default capacity: 60 s at 1 kHz per lane.
pub const DEFAULT_CAPACITY: usize = 60_000;

/// Default number of points per line drawn (more gains nothing on a screen and costs
/// frame time).
pub const DEFAULT_MAX_POINTS: usize = 2_000;

/// One lane's method and samples.
#[derive(Debug, Clone, PartialEq)]
struct LaneHistory {
    method: Method,
    ring: Ring,
}

/// Per-lane ring buffers of [`Sample`]s (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    lanes: Vec<LaneHistory>,
    capacity: usize,
    /// Records refused: for a lane that does not exist, or with a non-finite time.
    pub dropped: usize,
}

impl Default for History {
    /// One IOM lane, [`DEFAULT_CAPACITY`].
    fn default() -> Self {
        Self::new(&[Method::Iom], DEFAULT_CAPACITY)
    }
}

impl History {
    /// One ring of `capacity` samples per method (lane i records lane i's steps).
    pub fn new(methods: &[Method], capacity: usize) -> Self {
        Self {
            lanes: methods
                .iter()
                .map(|&method| LaneHistory {
                    method,
                    ring: Ring::new(capacity),
                })
                .collect(),
            capacity,
            dropped: 0,
        }
    }

    /// Samples kept per lane.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Follow a change of the session's lanes: keeps everything when the methods are the
    /// same, otherwise rebuilds (empty) rings. Allocates only on a change.
    pub fn set_methods(&mut self, methods: &[Method]) {
        if self.methods().eq(methods.iter().copied()) {
            return;
        }
        *self = Self::new(methods, self.capacity);
    }

    /// Forget every sample (keeps the memory).
    pub fn clear(&mut self) {
        for l in &mut self.lanes {
            l.ring.clear();
        }
        self.dropped = 0;
    }

    /// Number of lanes.
    pub fn lanes(&self) -> usize {
        self.lanes.len()
    }

    /// The lanes' methods, in lane order.
    pub fn methods(&self) -> impl Iterator<Item = Method> + '_ {
        self.lanes.iter().map(|l| l.method)
    }

    /// The method of a lane.
    pub fn method(&self, lane: usize) -> Option<Method> {
        self.lanes.get(lane).map(|l| l.method)
    }

    /// The display name of a lane (its method's name, `iom`, `dmm`, ...).
    pub fn lane_name(&self, lane: usize) -> &'static str {
        self.method(lane).map(Method::name).unwrap_or("?")
    }

    /// Samples kept for a lane.
    pub fn len(&self, lane: usize) -> usize {
        self.lanes.get(lane).map_or(0, |l| l.ring.len())
    }

    /// `true` when no lane has a sample.
    pub fn is_empty(&self) -> bool {
        self.lanes.iter().all(|l| l.ring.len() == 0)
    }

    /// The newest sample time over all lanes.
    pub fn t_end(&self) -> Option<f64> {
        self.lanes
            .iter()
            .filter_map(|l| l.ring.last().map(|s| s.t))
            .reduce(f64::max)
    }

    /// The oldest sample time still kept over all lanes.
    pub fn t_start(&self) -> Option<f64> {
        self.lanes
            .iter()
            .filter(|l| l.ring.len() > 0)
            .map(|l| l.ring.get(0).t)
            .reduce(f64::min)
    }

    /// Where a lane's samples stand: (the epoch of its run of samples, unique in the
    /// process and new at every clear or restart, and the samples pushed in that run).
    /// A reader that saw (e, n) before and sees (e, m ≥ n) now knows the lane only grew
    /// (its oldest samples may have left the ring); any other change means start over.
    /// `None` for an unknown lane.
    pub fn progress(&self, lane: usize) -> Option<(u64, usize)> {
        self.lanes
            .get(lane)
            .map(|l| (l.ring.epoch.0, l.ring.pushed))
    }

    /// The newest sample of a lane.
    pub fn last(&self, lane: usize) -> Option<&Sample> {
        self.lanes.get(lane).and_then(|l| l.ring.last())
    }

    /// The samples of a lane with t ∈ [t0, t1] (empty for an unknown lane or an empty
    /// interval).
    pub fn window(&self, lane: usize, t0: f64, t1: f64) -> Window<'_> {
        static EMPTY: Ring = Ring::EMPTY;
        let Some(l) = self.lanes.get(lane) else {
            return Window {
                ring: &EMPTY,
                start: 0,
                end: 0,
            };
        };
        let start = l.ring.lower_bound(t0);
        let end = l.ring.upper_bound(t1).max(start);
        Window {
            ring: &l.ring,
            start,
            end,
        }
    }

    /// The samples of a lane with t ∈ [t_end − window, t_end], t_end the newest time of
    /// any lane.
    pub fn recent(&self, lane: usize, window: f64) -> Window<'_> {
        let t1 = self.t_end().unwrap_or(0.0);
        self.window(lane, t1 - window, t1)
    }
}

impl StepSink for History {
    /// Keep the record's [`Sample`]. A time earlier than the lane's newest sample means the
    /// session was reset or seeked without [`History::clear`]: the lane starts over, so
    /// every ring stays in time order.
    fn record(&mut self, lane: usize, record: &StepRecord) {
        if !record.t.is_finite() {
            self.dropped += 1;
            return;
        }
        let Some(l) = self.lanes.get_mut(lane) else {
            self.dropped += 1;
            return;
        };
        if l.ring.last().is_some_and(|s| record.t < s.t) {
            l.ring.clear();
        }
        l.ring.push(Sample::from_record(record));
    }
}

/// Fill `history` from a script without a driver (the plots' demo data, tests, benches):
/// run `script` for `seconds` (at most its duration) through a fresh [`Session`] with
/// `methods`, into `history` (set to those methods and cleared first). Returns the steps
/// taken.
pub fn fill_from_script(
    history: &mut History,
    script: &Script,
    config: SessionConfig,
    methods: &[Method],
    seconds: f64,
) -> Result<usize, SessionError> {
    let dt = config.controller.dt;
    let q0 = script.q0_for(&config.model);
    let mut session = Session::new(config, methods, q0)?;
    history.set_methods(methods);
    history.clear();
    let n = script
        .steps(dt)
        .min((seconds.max(0.0) / dt).round() as usize);
    for k in 0..n {
        session.step_with(&script.sample(k as f64 * dt), history)?;
    }
    Ok(n)
}

#[cfg(test)]
mod tests;
