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
        let mut out = self.collect.entries.clone();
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
        out
    }
}
