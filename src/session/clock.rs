//! The Δt of live and recorded input, from the master samples' stamps.
//!
//! A real master's samples are not evenly spaced: a rosbridge stream jitters, a bag
//! recorded at 30 Hz has 33 ms steps, a network hiccup leaves a gap. The controller
//! integrates the real Δt between two stamps, capped at [`StepTiming::dt_max_s`] so that a
//! long gap cannot throw the slave (the controller's gain K must keep K·Δt < 2; the default
//! cap of 20 ms gives K·Δt = 1 with the default K = 50 s⁻¹). A gap longer than the stale
//! timeout is reported, as the live node reports a stale input. The node and the replay
//! both step through this one rule, which is what makes a replay bit-identical to the live
//! run it was recorded from.

/// How stamps become Δt.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepTiming {
    /// Δt of the first sample, and of a sample whose stamp does not advance, s.
    pub nominal_dt_s: f64,
    /// The largest Δt one step integrates, s.
    pub dt_max_s: f64,
    /// A gap between two stamps longer than this is a stale gap, s (the node's stale
    /// timeout).
    pub stale_timeout_s: f64,
}

impl Default for StepTiming {
    fn default() -> Self {
        Self {
            nominal_dt_s: 1e-3,
            dt_max_s: 20e-3,
            stale_timeout_s: 0.1,
        }
    }
}

impl StepTiming {
    /// Whether the three times are finite, > 0 and nominal ≤ cap.
    pub fn is_valid(&self) -> bool {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        ok(self.nominal_dt_s)
            && ok(self.dt_max_s)
            && ok(self.stale_timeout_s)
            && self.nominal_dt_s <= self.dt_max_s
    }
}

/// What the clock made of one stamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    /// The Δt to integrate, s (finite, > 0).
    pub dt_s: f64,
    /// The gap since the previous stamp when it was longer than the stale timeout, s.
    pub stale_gap_s: Option<f64>,
    /// The stamp did not advance (equal to or before the previous one): `dt_s` is the
    /// nominal period.
    pub non_increasing: bool,
    /// The real gap was longer than the cap, so `dt_s` is the cap.
    pub capped: bool,
}

/// Turns a sequence of stamps (ns) into [`Tick`]s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StampClock {
    timing: StepTiming,
    last_ns: Option<i64>,
}

impl StampClock {
    /// A clock that has seen no stamp. Invalid timings fall back to the defaults.
    pub fn new(timing: StepTiming) -> Self {
        Self {
            timing: if timing.is_valid() {
                timing
            } else {
                StepTiming::default()
            },
            last_ns: None,
        }
    }

    /// The timing in use.
    pub fn timing(&self) -> &StepTiming {
        &self.timing
    }

    /// Forget the previous stamp (the next one is a first sample again).
    pub fn reset(&mut self) {
        self.last_ns = None;
    }

    /// The tick of the next stamp. A stamp that does not advance is not remembered, so the
    /// gap after it is measured from the latest stamp seen.
    pub fn tick(&mut self, stamp_ns: i64) -> Tick {
        let t = self.timing;
        let Some(last) = self.last_ns else {
            self.last_ns = Some(stamp_ns);
            return Tick {
                dt_s: t.nominal_dt_s,
                stale_gap_s: None,
                non_increasing: false,
                capped: false,
            };
        };
        if stamp_ns <= last {
            return Tick {
                dt_s: t.nominal_dt_s,
                stale_gap_s: None,
                non_increasing: true,
                capped: false,
            };
        }
        self.last_ns = Some(stamp_ns);
        // i128: two i64 stamps can be further apart than i64 holds.
        let gap_s = (i128::from(stamp_ns) - i128::from(last)) as f64 * 1e-9;
        Tick {
            dt_s: gap_s.min(t.dt_max_s),
            stale_gap_s: (gap_s > t.stale_timeout_s).then_some(gap_s),
            non_increasing: false,
            capped: gap_s > t.dt_max_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn real_gaps_are_integrated_capped_and_reported() {
        let mut c = StampClock::new(StepTiming::default());
        assert_eq!(c.tick(5 * MS).dt_s, 1e-3);
        let a = c.tick(5 * MS + 1_300_000);
        assert!((a.dt_s - 1.3e-3).abs() < 1e-15 && !a.capped && a.stale_gap_s.is_none());
        let b = c.tick(5 * MS + 1_300_000 + 50 * MS);
        assert_eq!(b.dt_s, 20e-3);
        assert!(b.capped && b.stale_gap_s.is_none());
        let s = c.tick(5 * MS + 1_300_000 + 50 * MS + 250 * MS);
        assert_eq!(s.dt_s, 20e-3);
        assert!((s.stale_gap_s.unwrap() - 0.25).abs() < 1e-12);
    }

    #[test]
    fn stamps_that_do_not_advance_use_the_nominal_period_and_are_flagged() {
        let mut c = StampClock::new(StepTiming::default());
        c.tick(10 * MS);
        let same = c.tick(10 * MS);
        assert!(same.non_increasing && same.dt_s == 1e-3);
        let back = c.tick(3 * MS);
        assert!(back.non_increasing && back.dt_s == 1e-3);
        // measured from the latest stamp that advanced, not from the one that went back
        assert!((c.tick(12 * MS).dt_s - 2e-3).abs() < 1e-15);
    }

    #[test]
    fn extreme_stamps_neither_overflow_nor_give_nan() {
        let mut c = StampClock::new(StepTiming::default());
        c.tick(i64::MIN);
        let t = c.tick(i64::MAX);
        assert_eq!(t.dt_s, 20e-3);
        assert!(t.stale_gap_s.unwrap().is_finite());
    }

    #[test]
    fn invalid_timing_falls_back_to_the_default() {
        let bad = StepTiming {
            nominal_dt_s: f64::NAN,
            ..StepTiming::default()
        };
        assert_eq!(*StampClock::new(bad).timing(), StepTiming::default());
        let inverted = StepTiming {
            nominal_dt_s: 0.1,
            dt_max_s: 0.01,
            stale_timeout_s: 1.0,
        };
        assert!(!inverted.is_valid());
    }
}
