//! What the client sees of a stream: the master poses, their count and rate, the
//! connection state. Pure (time comes from egui as seconds, never `std::time::Instant`,
//! which does not exist on wasm32) and unit-tested.

use crate::geometry::Rot;
use crate::net::protocol::Stamp;

/// A live master pose (position and orientation in the master's base frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MasterPose {
    /// p_m, m.
    pub p: nalgebra::Vector3<f64>,
    /// R_m.
    pub r: Rot,
}

/// Counts of a stream of samples and its rate, measured over windows of [`LiveStats::WINDOW`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LiveStats {
    /// Samples received.
    pub count: u64,
    /// Samples per second over the last finished window (0 until one finished).
    pub rate_hz: f64,
    /// Stamp of the latest sample.
    pub last_stamp: Option<Stamp>,
    /// Frames that could not be used (bad pose, bad JSON).
    pub invalid: u64,
    /// The latest error or status text.
    pub last_error: Option<String>,
    window_start: Option<(f64, u64)>,
}

impl LiveStats {
    /// Length of a rate window (s).
    pub const WINDOW: f64 = 0.5;

    /// One sample arrived at `now` (s).
    pub fn sample(&mut self, now: f64, stamp: Stamp) {
        self.count += 1;
        self.last_stamp = Some(stamp);
        self.tick(now);
    }

    /// Advance time (call every frame): closes the window and updates the rate, so a stream
    /// that stops shows 0 Hz after one window instead of its last rate forever.
    pub fn tick(&mut self, now: f64) {
        match self.window_start {
            None => self.window_start = Some((now, self.count)),
            Some((t0, c0)) if now - t0 >= Self::WINDOW => {
                self.rate_hz = (self.count - c0) as f64 / (now - t0);
                self.window_start = Some((now, self.count));
            }
            Some(_) => {}
        }
    }
}

/// Connection state of the client.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClientState {
    /// No client.
    Off,
    /// Socket opening.
    Connecting,
    /// Socket open, subscribed.
    Connected,
    /// Closed by the peer or by an error.
    Closed,
    /// Lost, and trying again after a delay (the server may be restarting).
    Reconnecting,
}

impl ClientState {
    /// A short word for the UI and the web test hook.
    pub fn name(self) -> &'static str {
        match self {
            ClientState::Off => "off",
            ClientState::Connecting => "connecting",
            ClientState::Connected => "connected",
            ClientState::Closed => "closed",
            ClientState::Reconnecting => "reconnecting",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_is_measured_per_window_and_falls_to_zero() {
        let mut s = LiveStats::default();
        s.tick(0.0);
        // 100 samples over 0.5 s, then silence.
        for i in 1..=100 {
            s.sample(i as f64 * 0.005, Stamp { sec: 1, nanosec: i });
        }
        assert_eq!(s.count, 100);
        assert!((s.rate_hz - 200.0).abs() < 1e-9, "{}", s.rate_hz);
        assert_eq!(
            s.last_stamp,
            Some(Stamp {
                sec: 1,
                nanosec: 100
            })
        );
        s.tick(1.2);
        assert_eq!(s.rate_hz, 0.0);
    }
}
