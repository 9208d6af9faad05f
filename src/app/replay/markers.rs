//! The marker list of replay mode: clutch events, stale gaps, degenerate and
//! near-degenerate samples, and the worst tracking error of each lane, from one pass of
//! the core replay ([`crate::recording::replay::Replay`]) over the recording with the
//! settings in force ([`Scan`]: a long recording over several frames).

use crate::geometry::Method;
use crate::recording::Item;
use crate::recording::replay::{
    Marker, MarkerKind, Replay, ReplaySettings, ReplaySink, ReplayStep,
};

/// The most markers listed (a pathological file cannot grow the list without limit).
pub const MAX_MARKERS: usize = 10_000;

/// What an entry marks (for its colour on the timeline).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EntryKind {
    /// A clutch or re-clutch.
    Clutch,
    /// A stale gap.
    Stale,
    /// Entering the degenerate set.
    Degenerate,
    /// Entering the band near it.
    NearDegenerate,
    /// A lane's worst tracking error.
    WorstTracking,
}

/// One line of the list: where it is (master sample index) and what it says.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The master sample (0-based); a click seeks to the state after it.
    pub sample: u64,
    /// What it marks.
    pub kind: EntryKind,
    /// The text shown.
    pub text: String,
}

/// The listed markers as the replay reports them.
struct Collect {
    methods: Vec<Method>,
    entries: Vec<Entry>,
}

impl Collect {
    fn lane(&self, i: usize) -> &'static str {
        self.methods.get(i).map_or("?", |m| m.name())
    }
}

impl ReplaySink for Collect {
    fn step(&mut self, _step: &ReplayStep<'_>) {}

    fn marker(&mut self, m: &Marker) {
        if self.entries.len() >= MAX_MARKERS {
            return;
        }
        let (kind, text) = match &m.kind {
            MarkerKind::Clutch => (EntryKind::Clutch, "clutch".to_string()),
            MarkerKind::StaleGap { gap_s } => {
                (EntryKind::Stale, format!("stale gap of {gap_s:.3} s"))
            }
            MarkerKind::Degenerate { lane, .. } => (
                EntryKind::Degenerate,
                format!("{}: degenerate", self.lane(*lane)),
            ),
            MarkerKind::NearDegenerate { lane, margin_rad } => (
                EntryKind::NearDegenerate,
                format!(
                    "{}: near-degenerate (margin {margin_rad:.3} rad)",
                    self.lane(*lane)
                ),
            ),
            _ => return,
        };
        self.entries.push(Entry {
            sample: m.sample,
            kind,
            text,
        });
    }
}

/// A pass of the core replay over a recording for its markers, run a budget at a time
/// (a long recording is scanned over several frames, and while it is still being read).
pub struct Scan {
    replay: Replay,
    collect: Collect,
    fed: usize,
}

impl std::fmt::Debug for Scan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scan").field("fed", &self.fed).finish()
    }
}

impl Scan {
    /// A scan with `settings` (its methods name the lanes).
    pub fn new(settings: ReplaySettings) -> Result<Self, String> {
        let methods = settings.methods.clone();
        Ok(Self {
            replay: Replay::new(settings).map_err(|e| format!("markers: {e}"))?,
            collect: Collect {
                methods,
                entries: Vec::new(),
            },
            fed: 0,
        })
    }

    /// Feed the items of `items` not fed yet, for at most `budget` (all of them for
    /// `None`); whether every one of `items` has been fed.
    pub fn advance(&mut self, items: &[Item], budget: Option<std::time::Duration>) -> bool {
        let start = budget.map(|_| web_time::Instant::now());
        while let Some(item) = items.get(self.fed) {
            self.replay.feed(item, &mut self.collect);
            self.fed += 1;
            if let (Some(b), Some(t)) = (budget, start)
                && self.fed.is_multiple_of(64)
                && t.elapsed() >= b
            {
                break;
            }
        }
        self.fed == items.len()
    }

    /// Items fed so far.
    pub fn fed(&self) -> usize {
        self.fed
    }

    /// The markers found so far, in sample order, then each lane's worst tracking error so
    /// far.
    pub fn entries(&self) -> Vec<Entry> {
        let mut out = Vec::new();
        self.update(&mut out);
        out
    }

    /// Bring `shown` (this scan's [`Scan::entries`] of an earlier call, or empty) up to
    /// date, copying only the markers found since: a long recording's list grows every
    /// frame while it is scanned, and copying all of it each time costs more the longer it
    /// gets.
    pub fn update(&self, shown: &mut Vec<Entry>) {
        // The markers come first, then the worst tracking errors, which change as the scan
        // goes on: keep the markers already copied, and write the rest again.
        let kept = shown
            .iter()
            .take_while(|e| e.kind != EntryKind::WorstTracking)
            .count()
            .min(self.collect.entries.len());
        shown.truncate(kept);
        shown.extend_from_slice(&self.collect.entries[kept..]);
        self.push_worst(shown);
    }

    fn push_worst(&self, out: &mut Vec<Entry>) {
        for (i, w) in self.replay.summary().worst_tracking.iter().enumerate() {
            if let Some((err, at)) = w {
                out.push(Entry {
                    sample: *at,
                    kind: EntryKind::WorstTracking,
                    text: format!(
                        "{}: worst tracking error {err:.3e} rad",
                        self.collect.lane(i)
                    ),
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::so3;
    use crate::recording::{Event, MasterPose};
    use nalgebra::Vector3;

    /// 3 s at 1 kHz with a clutch every 0.7 s and a 0.4 s gap every 0.5 s.
    fn items() -> Vec<Item> {
        let mut out = Vec::new();
        let mut t: i64 = 1_000_000_000;
        for i in 0..3_000 {
            t += if i % 500 == 499 {
                400_000_000
            } else {
                1_000_000
            };
            if i % 700 == 0 {
                out.push(Item {
                    log_time_ns: t as u64,
                    event: Event::Clutch { stamp_ns: t },
                });
            }
            let s = i as f64 * 1e-3;
            let r = so3::exp(&Vector3::new(0.4 * s.sin(), 0.2, 0.3 * (2.0 * s).cos()));
            out.push(Item {
                log_time_ns: t as u64,
                event: Event::Master(MasterPose::new(t, &Vector3::new(0.3, 0.0, 0.5), &r)),
            });
        }
        out
    }

    #[test]
    fn the_list_kept_up_to_date_equals_the_list_made_anew() {
        let items = items();
        let mut scan = Scan::new(ReplaySettings::default()).unwrap();
        let mut shown = Vec::new();
        // The recording arrives 97 items at a time and is scanned as it comes.
        for upto in (97..items.len() + 97).step_by(97) {
            scan.advance(&items[..upto.min(items.len())], None);
            scan.update(&mut shown);
            assert_eq!(shown, scan.entries(), "after {upto} items");
        }
        for kind in [
            EntryKind::Clutch,
            EntryKind::Stale,
            EntryKind::WorstTracking,
        ] {
            assert!(
                shown.iter().any(|e| e.kind == kind),
                "{kind:?} in {shown:?}"
            );
        }
    }
}
