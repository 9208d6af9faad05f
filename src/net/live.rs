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

/// What a failed or lost connection to `url` means, in words, from the transport's error
/// text (`None`: the server closed it), with that text kept at the end for the details.
/// Native errors name the cause; a browser gives no reason at all, and says only that.
pub fn explain_failure(url: &str, error: Option<&str>) -> String {
    let Some(e) = error else {
        return format!("{url}: closed by the server");
    };
    let l = e.to_ascii_lowercase();
    let why = if l.contains("refused") {
        "connection refused: nothing is listening at that address and port"
    } else if l.contains("timed out") || l.contains("timedout") {
        "no answer: the host is unreachable or a firewall drops the connection"
    } else if l.contains("lookup") || l.contains("resolve") || l.contains("not known") {
        "host not found"
    } else if l.contains("unreachable") {
        "network unreachable"
    } else if l.contains("unable to connect") {
        // tungstenite's word when every address of the host refused or did not answer.
        "nothing accepted the connection at that address and port (refused or unreachable)"
    } else if l.contains("http") || l.contains("handshake") {
        "the server there did not accept a websocket (is it a rosbridge server?)"
    } else if l.contains("url") || l.contains("scheme") {
        "not a websocket URL (ws://host:port)"
    } else if l.contains("unknown error") {
        "the browser gives no reason: refused, unreachable or not a websocket server"
    } else if l.contains("reset") || l.contains("broken pipe") || l.contains("eof") {
        "the connection was dropped"
    } else {
        "connection failed"
    };
    format!("{url}: {why} ({e})")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_are_explained_with_their_details() {
        let u = "ws://127.0.0.1:1";
        let refused = explain_failure(u, Some("IO error: Connection refused (os error 111)"));
        assert!(
            refused.starts_with("ws://127.0.0.1:1: connection refused"),
            "{refused}"
        );
        assert!(refused.ends_with("(IO error: Connection refused (os error 111))"));
        assert!(explain_failure(u, Some("Unknown error")).contains("the browser gives no reason"));
        assert!(
            explain_failure(
                u,
                Some("Connect: URL error: Unable to connect to ws://127.0.0.1:1/")
            )
            .contains("nothing accepted the connection")
        );
        assert!(
            explain_failure(
                u,
                Some("failed to lookup address information: Name or service not known")
            )
            .contains("host not found")
        );
        assert!(
            explain_failure(u, Some("HTTP error: 404 Not Found"))
                .contains("did not accept a websocket")
        );
        assert_eq!(
            explain_failure(u, None),
            "ws://127.0.0.1:1: closed by the server"
        );
        assert!(
            explain_failure(u, Some("something new")).contains("connection failed (something new)")
        );
    }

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
