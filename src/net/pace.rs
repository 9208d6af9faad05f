//! A sample clock with absolute deadlines, so 1 kHz and 10 kHz streams keep their mean
//! rate without drift: a late sample is sent at once and the next deadline is not moved.
//! It sleeps until `spin` before each deadline and spins the rest. Linux wakes a sleeping
//! thread some 50–100 µs late (timer slack), so a spin of ~200 µs gives µs-precise sends
//! at the price of CPU (a whole core at 10 kHz); a spin of 0 costs almost no CPU and
//! jitters each send by up to ~100 µs, which is what `master-sim` and the latency bench
//! use on a shared machine (the bench timestamps the actual send, so jitter does not
//! enter the latency).

use std::time::{Duration, Instant};

/// Deadlines k·period from a start instant.
#[derive(Debug, Clone)]
pub struct Pacer {
    start: Instant,
    period: Duration,
    spin: Duration,
    k: u64,
}

impl Pacer {
    /// A clock at `rate_hz` (> 0, finite) starting now, spinning `spin` before each deadline.
    pub fn new(rate_hz: f64, spin: Duration) -> Self {
        Self {
            start: Instant::now(),
            period: Duration::from_secs_f64(1.0 / rate_hz),
            spin,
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
            if left > self.spin {
                std::thread::sleep(left - self.spin);
            } else {
                std::hint::spin_loop();
            }
        }
        (k, deadline)
    }
}
