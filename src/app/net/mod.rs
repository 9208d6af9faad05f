//! The network panel: live master poses for the app.
//!
//! - Client mode (native and web, feature `ws-client`, which `app` enables): connect to a
//!   rosbridge URL (`iom-viz serve`, or a real `rosbridge_server`), take a PoseStamped topic
//!   as the master (R_m follows it) and optionally publish the app's R_sd back. On the web
//!   a `ws=ws://host:port` URL parameter connects at start ([`crate::app::shell::query`]);
//!   a browser cannot host a server.
//! - Embedded server (native only, feature `net`): start/stop the rosbridge server of
//!   `crate::net::server` inside the app; master poses it receives drive R_m too.
//!
//! The counting logic ([`crate::net::live`]) is pure and unit-tested; the sockets only feed it. The
//! panel's UI (`NetPanel::ui`) is in `panel.rs`, the embedded server in `embedded`.

#[cfg(native_net)]
pub mod embedded;
mod panel;

pub use crate::net::live::{ClientState, LiveStats, MasterPose};

use crate::geometry::Rot;
use crate::net::client::{ClientConfig, ClientEvent, ReconnectPolicy, RosbridgeClient};
use crate::net::live::explain_failure;
use crate::net::names;
use crate::net::protocol::{Flavour, Header};

/// State of the network panel.
pub struct NetPanel {
    /// Show the panel.
    pub open: bool,
    /// rosbridge URL for client mode.
    pub url: String,
    /// The PoseStamped topic taken as the master.
    pub topic: String,
    /// Publish the app's R_sd while connected.
    pub publish_sd: bool,
    /// Topic R_sd is published on.
    pub sd_topic: String,
    /// Client connection state.
    pub state: ClientState,
    /// Master samples received by the client.
    pub live: LiveStats,
    /// R_sd frames published.
    pub published: u64,
    /// While reconnecting: the attempt number and when (the app's clock, s) it is due.
    pub retry: Option<(u32, f64)>,
    client: Option<RosbridgeClient>,
    /// Settings of the embedded server.
    #[cfg(native_net)]
    pub server_opts: embedded::EmbeddedOptions,
    /// Why the embedded server did not start.
    #[cfg(native_net)]
    pub server_error: Option<String>,
    #[cfg(native_net)]
    server: Option<embedded::Embedded>,
}

impl Default for NetPanel {
    fn default() -> Self {
        let d = ClientConfig::default();
        Self {
            open: false,
            url: d.url,
            topic: d.master_topic,
            publish_sd: false,
            sd_topic: names::topics::APP_SLAVE_POSE_DESIRED.into(),
            state: ClientState::Off,
            live: LiveStats::default(),
            published: 0,
            retry: None,
            client: None,
            #[cfg(native_net)]
            server_opts: embedded::EmbeddedOptions {
                bind: names::DEFAULT_BIND.into(),
                ..Default::default()
            },
            #[cfg(native_net)]
            server_error: None,
            #[cfg(native_net)]
            server: None,
        }
    }
}

impl NetPanel {
    /// Connect the client to [`NetPanel::url`] (dropping any previous connection).
    pub fn connect(&mut self) {
        self.disconnect();
        self.live = LiveStats::default();
        self.published = 0;
        let cfg = ClientConfig {
            url: self.url.trim().to_string(),
            master_topic: self.topic.trim().to_string(),
            // A rosbridge server that restarts (or starts after the app) is picked up
            // again without a click.
            reconnect: Some(ReconnectPolicy::default()),
            ..Default::default()
        };
        match RosbridgeClient::connect(cfg) {
            Ok(c) => {
                self.client = Some(c);
                self.state = ClientState::Connecting;
            }
            Err(e) => {
                self.live.last_error = Some(e);
                self.state = ClientState::Closed;
            }
        }
    }

    /// Close the client.
    pub fn disconnect(&mut self) {
        self.client = None;
        self.retry = None;
        self.state = ClientState::Off;
    }

    /// Whether anything here needs the UI to keep repainting.
    pub fn active(&self) -> bool {
        #[cfg(native_net)]
        if self.server.is_some() {
            return true;
        }
        self.client.is_some()
    }

    /// Feed a client event into the state (separate from the socket so it can be tested).
    /// Returns the master pose if the event carried one.
    pub fn on_event(&mut self, ev: ClientEvent, now: f64) -> Option<MasterPose> {
        match ev {
            ClientEvent::Connected => {
                self.state = ClientState::Connected;
                self.retry = None;
                self.live.last_error = None;
            }
            ClientEvent::Master(p) => {
                self.live.sample(now, p.header.stamp);
                return Some(MasterPose {
                    p: p.position,
                    r: p.orientation,
                });
            }
            ClientEvent::Pose { .. } | ClientEvent::Message { .. } => {}
            ClientEvent::Status { level, msg } => {
                self.live.last_error = Some(format!("{level:?}: {msg}"));
            }
            ClientEvent::Invalid(e) => {
                self.live.invalid += 1;
                self.live.last_error = Some(e);
            }
            ClientEvent::Error(e) => {
                self.live.last_error = Some(explain_failure(self.url.trim(), Some(&e)));
                self.state = ClientState::Closed;
            }
            ClientEvent::Closed => {
                self.live.last_error = Some(explain_failure(self.url.trim(), None));
                self.state = ClientState::Closed;
            }
            ClientEvent::Reconnecting { attempt, in_s } => {
                self.state = ClientState::Reconnecting;
                self.retry = Some((attempt, now + in_s));
            }
        }
        None
    }

    /// Poll the client and the embedded server; the newest master pose, if any.
    pub fn poll(&mut self, now: f64) -> Option<MasterPose> {
        let mut latest = None;
        if let Some(c) = self.client.as_mut() {
            for ev in c.poll_at(now) {
                if let Some(r) = self.on_event(ev, now) {
                    latest = Some(r);
                }
            }
        }
        self.live.tick(now);
        #[cfg(native_net)]
        if let Some(s) = self.server.as_mut()
            && let Some(r) = s.poll(now)
        {
            latest = Some(r);
        }
        latest
    }

    /// Publish R_sd (with the stamp of the latest master sample) if enabled and connected.
    pub fn publish_sd(&mut self, r_sd: &Rot, p_sd: &nalgebra::Vector3<f64>) {
        if !self.publish_sd || self.state != ClientState::Connected {
            return;
        }
        let Some(c) = self.client.as_mut() else {
            return;
        };
        let header = Header {
            seq: Some(self.published as u32),
            stamp: self.live.last_stamp.unwrap_or_default(),
            frame_id: "slave_base".into(),
        };
        c.publish_pose(&self.sd_topic, &header, p_sd, r_sd, Flavour::Ros1);
        self.published += 1;
    }

    /// Start the embedded server (native).
    #[cfg(native_net)]
    pub fn start_server(&mut self, method: crate::geometry::Method, now: f64) {
        self.stop_server();
        match embedded::Embedded::start(&self.server_opts, method, now) {
            Ok(s) => {
                self.server = Some(s);
                self.server_error = None;
            }
            Err(e) => self.server_error = Some(e),
        }
    }

    /// Stop the embedded server (native).
    #[cfg(native_net)]
    pub fn stop_server(&mut self) {
        if let Some(s) = self.server.take() {
            s.stop();
        }
    }

    /// Whether the embedded server runs.
    #[cfg(native_net)]
    pub fn server_running(&self) -> bool {
        self.server.is_some()
    }

    /// The embedded server's latest stats (refreshed every half second), if it runs.
    #[cfg(native_net)]
    pub fn server_stats(&self) -> Option<&crate::net::stats::StatsSnapshot> {
        self.server.as_ref().map(|s| &s.stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::protocol::Stamp;

    #[test]
    fn events_drive_state_and_master() {
        let mut p = NetPanel::default();
        assert_eq!(p.on_event(ClientEvent::Connected, 0.0), None);
        assert_eq!(p.state, ClientState::Connected);
        let r = Rot::from_euler_angles(0.1, 0.2, 0.3);
        let pose = crate::net::protocol::PoseStamped {
            header: Header {
                seq: Some(1),
                stamp: Stamp { sec: 5, nanosec: 7 },
                frame_id: String::new(),
            },
            position: nalgebra::Vector3::zeros(),
            orientation: r,
        };
        assert_eq!(
            p.on_event(ClientEvent::Master(pose), 0.1).map(|m| m.r),
            Some(r)
        );
        assert_eq!(p.live.count, 1);
        assert_eq!(p.live.last_stamp, Some(Stamp { sec: 5, nanosec: 7 }));
        p.on_event(ClientEvent::Invalid("bad".into()), 0.2);
        assert_eq!(p.live.invalid, 1);
        assert_eq!(p.live.last_error.as_deref(), Some("bad"));
        p.on_event(ClientEvent::Closed, 0.3);
        assert_eq!(p.state, ClientState::Closed);
    }
}
