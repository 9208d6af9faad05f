//! A sample clock with absolute deadlines: sleeps until shortly before each deadline and
//! spins the rest, so 1 kHz and 10 kHz streams keep their rate without drift (a late
//! sample is sent at once and the next deadline is not moved).

use std::time::{Duration, Instant};

/// How long before a deadline sleeping stops and spinning starts: Linux wakes a sleeping
/// thread some 50–100 µs late.
const SPIN_BEFORE: Duration = Duration::from_micros(200);

/// Deadlines k·period from a start instant.
#[derive(Debug, Clone)]
pub struct Pacer {
    start: Instant,
    period: Duration,
    k: u64,
}

impl Pacer {
    /// A clock at `rate_hz` (> 0, finite) starting now.
    pub fn new(rate_hz: f64) -> Self {
        Self {
            start: Instant::now(),
            period: Duration::from_secs_f64(1.0 / rate_hz),
            k: 0,
        }
    }

    /// The period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// Wait for the next deadline; returns its index and the deadline.
    pub fn wait(&mut self) -> (u64, Instant) {
        let k = self.k;
        self.k += 1;
        let deadline = self.start + self.period.mul_f64(k as f64);
        loop {
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            let left = deadline - now;
            if left > SPIN_BEFORE {
                std::thread::sleep(left - SPIN_BEFORE);
            } else {
                std::hint::spin_loop();
            }
        }
        (k, deadline)
    }
}
