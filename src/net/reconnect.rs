//! When a client tries again after losing its rosbridge server: one back-off schedule for
//! the app's poll-based client (`client`) and the node's bridge (`bridge`).
//!
//! Pure: the schedule is a function of the attempt number; each caller keeps its own clock.

/// When to try again after a connection is lost: after `first_delay_s`, doubling per
/// failed attempt up to `max_delay_s` (so a server that is down costs a try every few
/// seconds, not a busy loop), back to `first_delay_s` once a connection opens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReconnectPolicy {
    /// Delay before the first attempt, seconds.
    pub first_delay_s: f64,
    /// Longest delay between attempts, seconds.
    pub max_delay_s: f64,
}

impl Default for ReconnectPolicy {
    fn default() -> Self {
        Self {
            first_delay_s: 0.5,
            max_delay_s: 5.0,
        }
    }
}

impl ReconnectPolicy {
    /// The delay before attempt `attempt` (1-based), seconds.
    pub fn delay_s(&self, attempt: u32) -> f64 {
        let d = self.first_delay_s * 2f64.powi(attempt.saturating_sub(1).min(30) as i32);
        d.min(self.max_delay_s).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn doubles_up_to_the_cap() {
        let p = ReconnectPolicy::default();
        let d: Vec<f64> = (1..=6).map(|a| p.delay_s(a)).collect();
        assert_eq!(d, [0.5, 1.0, 2.0, 4.0, 5.0, 5.0]);
        // Attempt 0 (none failed yet) and huge attempt numbers stay in range.
        assert_eq!(p.delay_s(0), 0.5);
        assert_eq!(p.delay_s(u32::MAX), 5.0);
    }
}
