//! Per-lane statistics of the driver's run, kept as the records go by.

use crate::session::{StepRecord, StepSink};

/// Per-lane statistics since the last reset/seek/reconfiguration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LaneSummary {
    /// Steps counted.
    pub steps: u64,
    /// ‖log(R_sᵀR_sd)‖ of the last step, rad.
    pub tracking_now: f64,
    /// Σ ‖log(R_sᵀR_sd)‖² (for the RMS), rad².
    pub tracking_sq: f64,
    /// max ‖log(R_sᵀR_sd)‖, rad.
    pub tracking_max: f64,
    /// [`StepRecord::kappa_misalignment`] of the last step, rad (`None`: nothing
    /// discarded).
    pub kappa_now: Option<f64>,
    /// The largest such angle over the steps where it is defined, rad.
    pub kappa_max: f64,
    /// Steps where it was defined (DMM never discards anything: 0).
    pub kappa_steps: u64,
}

impl LaneSummary {
    pub(super) fn add(&mut self, record: &StepRecord) {
        let e = record.tracking_error();
        self.steps += 1;
        self.tracking_now = e;
        self.tracking_sq += e * e;
        self.tracking_max = self.tracking_max.max(e);
        self.kappa_now = record.kappa_misalignment();
        if let Some(a) = self.kappa_now {
            self.kappa_max = self.kappa_max.max(a);
            self.kappa_steps += 1;
        }
    }

    /// RMS of ‖log(R_sᵀR_sd)‖ over the steps counted, rad (0 with none).
    pub fn tracking_rms(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            (self.tracking_sq / self.steps as f64).sqrt()
        }
    }
}

/// Forwards every record to the caller's sink and to the lane summaries.
pub(super) struct Tee<'a, S> {
    pub(super) summaries: &'a mut [LaneSummary],
    pub(super) inner: &'a mut S,
}

impl<S: StepSink> StepSink for Tee<'_, S> {
    fn record(&mut self, lane: usize, record: &StepRecord) {
        if let Some(summary) = self.summaries.get_mut(lane) {
            summary.add(record);
        }
        self.inner.record(lane, record);
    }
}
