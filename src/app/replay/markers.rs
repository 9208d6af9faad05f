//! The marker list of replay mode: clutch events, stale gaps, degenerate and
//! near-degenerate samples, and the worst tracking error of each lane, from one pass of
//! the core replay ([`crate::recording::replay::Replay`]) over the recording with the
//! settings in force.

use crate::geometry::Method;
use crate::recording::replay::{
    Marker, MarkerKind, Replay, ReplaySettings, ReplaySink, ReplayStep,
};

use super::model::Recording;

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

struct Collect {
    markers: Vec<Marker>,
}

impl ReplaySink for Collect {
    fn step(&mut self, _step: &ReplayStep<'_>) {}

    fn marker(&mut self, m: &Marker) {
        let wanted = matches!(
            m.kind,
            MarkerKind::Clutch
                | MarkerKind::StaleGap { .. }
                | MarkerKind::Degenerate { .. }
                | MarkerKind::NearDegenerate { .. }
        );
        if wanted && self.markers.len() < MAX_MARKERS {
            self.markers.push(m.clone());
        }
    }
}

/// The markers of `rec` replayed with `settings` (its methods name the lanes), in sample
/// order, the worst tracking errors last.
pub fn compute(rec: &Recording, settings: ReplaySettings) -> Result<Vec<Entry>, String> {
    let methods: Vec<Method> = settings.methods.clone();
    let mut replay = Replay::new(settings).map_err(|e| format!("markers: {e}"))?;
    let mut c = Collect {
        markers: Vec::new(),
    };
    for item in &rec.items {
        replay.feed(item, &mut c);
    }
    let lane = |i: usize| methods.get(i).map_or("?", |m| m.name());
    let mut out: Vec<Entry> = c
        .markers
        .iter()
        .map(|m| {
            let (kind, text) = match &m.kind {
                MarkerKind::Clutch => (EntryKind::Clutch, "clutch".to_string()),
                MarkerKind::StaleGap { gap_s } => {
                    (EntryKind::Stale, format!("stale gap of {gap_s:.3} s"))
                }
                MarkerKind::Degenerate { lane: l, .. } => {
                    (EntryKind::Degenerate, format!("{}: degenerate", lane(*l)))
                }
                MarkerKind::NearDegenerate {
                    lane: l,
                    margin_rad,
                } => (
                    EntryKind::NearDegenerate,
                    format!("{}: near-degenerate (margin {margin_rad:.3} rad)", lane(*l)),
                ),
                // Filtered out by `Collect`.
                _ => (EntryKind::Clutch, String::new()),
            };
            Entry {
                sample: m.sample,
                kind,
                text,
            }
        })
        .collect();
    for (i, w) in replay.summary().worst_tracking.iter().enumerate() {
        if let Some((err, at)) = w {
            out.push(Entry {
                sample: *at,
                kind: EntryKind::WorstTracking,
                text: format!("{}: worst tracking error {err:.3e} rad", lane(i)),
            });
        }
    }
    Ok(out)
}
