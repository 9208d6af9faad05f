//! The network panel (issue 6): live master poses for the app.
//!
//! - Client mode (native and web, feature `ws-client`, which `app` enables): connect to a
//!   rosbridge URL (`iom-viz serve`, or a real `rosbridge_server`), take a PoseStamped topic
//!   as the master (R_m follows it) and optionally publish the app's R_sd back. On the web
//!   a `ws=ws://host:port` URL parameter connects at start (a browser cannot host a server).
//! - Embedded server (native only, feature `net`): start/stop the rosbridge server of
//!   `src/net/server.rs` inside the app; master poses it receives drive R_m too.
//!
//! The counting logic ([`LiveStats`], [`split_ws_param`]) is pure and unit-tested; the
//! sockets only feed it. Time comes from egui (`input.time`, seconds), never
//! `std::time::Instant`, which does not exist on wasm32.

use eframe::egui;

use super::render::palette;

use crate::geometry::Rot;
use crate::net::client::{ClientConfig, ClientEvent, RosbridgeClient};
use crate::net::protocol::{Flavour, Header, Stamp};

/// Default topic the client publishes R_sd on.
pub const DEFAULT_SD_TOPIC: &str = "/iom/app/slave_pose_desired";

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
}

impl ClientState {
    /// A short word for the UI and the web test hook.
    pub fn name(self) -> &'static str {
        match self {
            ClientState::Off => "off",
            ClientState::Connecting => "connecting",
            ClientState::Connected => "connected",
            ClientState::Closed => "closed",
        }
    }
}

/// Split the `ws=` parameter off a URL query: `(url, the rest of the query)`. The last
/// `ws=` wins; an empty value is ignored. Percent-encoding (`ws%3A%2F%2F`) is decoded.
pub fn split_ws_param(query: &str) -> (Option<String>, String) {
    let query = query.strip_prefix('?').unwrap_or(query);
    let mut ws = None;
    let mut rest = Vec::new();
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        match pair.split_once('=') {
            Some(("ws", v)) => {
                let v = super::model::percent_decode(v);
                if !v.is_empty() {
                    ws = Some(v);
                }
            }
            _ => rest.push(pair),
        }
    }
    (ws, rest.join("&"))
}

#[cfg(all(feature = "net", not(target_arch = "wasm32")))]
pub mod embedded {
    //! The embedded server and an engine wrapper that hands the app each master pose.
    use std::sync::{Arc, Mutex};

    use super::MasterPose;
    use crate::geometry::Method;
    use crate::net::engine::{
        EngineOutput, MasterSample, NodeEngine, SessionEngine, SimEngine, SimEngineConfig,
    };
    use crate::net::protocol::JointState;
    use crate::net::server::{RunningServer, ServerConfig};
    use crate::net::stats::{Rates, StatsSnapshot};
    use crate::robot::TeleopMan;
    use crate::session::SessionConfig;

    /// Which engine the embedded node runs.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub enum EngineKind {
        /// An ideal slave that reaches R_sd at once (`serve --engine ideal`).
        #[default]
        Ideal,
        /// The simulated Teleop-Man with its controller (`serve --engine session`).
        TeleopMan,
    }

    impl EngineKind {
        /// A label for the UI.
        pub fn label(self) -> &'static str {
            match self {
                EngineKind::Ideal => "ideal slave",
                EngineKind::TeleopMan => "Teleop-Man (simulated)",
            }
        }
    }

    /// What the panel sets before starting the server.
    #[derive(Debug, Clone, PartialEq, Default)]
    pub struct EmbeddedOptions {
        /// Bind address.
        pub bind: String,
        /// Shared token (empty: none; required for a non-loopback bind).
        pub token: String,
        /// Browser origins accepted besides loopback, comma separated.
        pub origins: String,
        /// The node's engine.
        pub engine: EngineKind,
    }

    /// The node's own engine, plus a copy of the latest valid master pose.
    struct TapEngine {
        inner: Box<dyn NodeEngine>,
        last: Arc<Mutex<Option<MasterPose>>>,
    }

    impl NodeEngine for TapEngine {
        fn method(&self) -> Method {
            self.inner.method()
        }
        fn step(&mut self, s: &MasterSample) -> Result<EngineOutput, String> {
            let out = self.inner.step(s)?;
            if let Ok(mut g) = self.last.lock() {
                *g = Some(MasterPose { p: s.p_m, r: s.r_m });
            }
            Ok(out)
        }
        fn joint_states(&mut self, js: &JointState) -> Result<String, String> {
            self.inner.joint_states(js)
        }
        fn reclutch(&mut self) {
            self.inner.reclutch()
        }
        fn describe(&self) -> String {
            format!("app: {}", self.inner.describe())
        }
    }

    /// A running embedded server and its latest stats.
    pub struct Embedded {
        server: RunningServer,
        last: Arc<Mutex<Option<MasterPose>>>,
        /// Latest snapshot.
        pub stats: StatsSnapshot,
        prev: StatsSnapshot,
        /// Rates between the last two snapshots.
        pub rates: Rates,
        taken_at: f64,
        seen_samples: u64,
    }

    impl Embedded {
        /// Bind and start (two runtime threads: the app's frame loop is the other user).
        pub fn start(opts: &EmbeddedOptions, method: Method, now: f64) -> Result<Self, String> {
            let bind = opts
                .bind
                .trim()
                .parse()
                .map_err(|e| format!("bind address {:?}: {e}", opts.bind))?;
            let token = opts.token.trim();
            let cfg = ServerConfig {
                bind,
                token: (!token.is_empty()).then(|| token.to_string()),
                allowed_origins: opts
                    .origins
                    .split(',')
                    .map(str::trim)
                    .filter(|o| !o.is_empty())
                    .map(String::from)
                    .collect(),
                ..Default::default()
            };
            let inner: Box<dyn NodeEngine> = match opts.engine {
                EngineKind::Ideal => Box::new(SimEngine::new(SimEngineConfig {
                    method,
                    ..Default::default()
                })),
                EngineKind::TeleopMan => Box::new(
                    SessionEngine::new(
                        SessionConfig::default(),
                        method,
                        TeleopMan::HOME,
                        SessionEngine::default_joint_names(),
                    )
                    .map_err(|e| e.to_string())?,
                ),
            };
            let last = Arc::new(Mutex::new(None));
            let engine = TapEngine {
                inner,
                last: last.clone(),
            };
            let server =
                RunningServer::spawn(cfg, Box::new(engine), 2).map_err(|e| e.to_string())?;
            let stats = server.handle().stats();
            Ok(Self {
                server,
                last,
                prev: stats.clone(),
                rates: Rates::between(&stats, &stats),
                stats,
                taken_at: now,
                seen_samples: 0,
            })
        }

        /// Refresh stats every half second; the newest master pose if a new one arrived.
        pub fn poll(&mut self, now: f64) -> Option<MasterPose> {
            if now - self.taken_at >= super::LiveStats::WINDOW {
                let s = self.server.handle().stats();
                self.prev = std::mem::replace(&mut self.stats, s);
                self.rates = Rates::between(&self.prev, &self.stats);
                self.taken_at = now;
            }
            let n = self.server.handle().stats().master_samples;
            if n == self.seen_samples {
                return None;
            }
            self.seen_samples = n;
            self.last.lock().ok().and_then(|g| *g)
        }

        /// Stop and wait for the server thread.
        pub fn stop(self) {
            self.server.stop();
        }
    }
}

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
    client: Option<RosbridgeClient>,
    /// Settings of the embedded server.
    #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
    pub server_opts: embedded::EmbeddedOptions,
    /// Why the embedded server did not start.
    #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
    pub server_error: Option<String>,
    #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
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
            sd_topic: DEFAULT_SD_TOPIC.into(),
            state: ClientState::Off,
            live: LiveStats::default(),
            published: 0,
            client: None,
            #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
            server_opts: embedded::EmbeddedOptions {
                bind: "127.0.0.1:9090".into(),
                ..Default::default()
            },
            #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
            server_error: None,
            #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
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
        self.state = ClientState::Off;
    }

    /// Whether anything here needs the UI to keep repainting.
    pub fn active(&self) -> bool {
        #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
        if self.server.is_some() {
            return true;
        }
        self.client.is_some()
    }

    /// Feed a client event into the state (separate from the socket so it can be tested).
    /// Returns the master pose if the event carried one.
    pub fn on_event(&mut self, ev: ClientEvent, now: f64) -> Option<MasterPose> {
        match ev {
            ClientEvent::Connected => self.state = ClientState::Connected,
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
                self.live.last_error = Some(e);
                self.state = ClientState::Closed;
            }
            ClientEvent::Closed => self.state = ClientState::Closed,
        }
        None
    }

    /// Poll the client and the embedded server; the newest master pose, if any.
    pub fn poll(&mut self, now: f64) -> Option<MasterPose> {
        let mut latest = None;
        if let Some(c) = self.client.as_mut() {
            for ev in c.poll() {
                if let Some(r) = self.on_event(ev, now) {
                    latest = Some(r);
                }
            }
        }
        self.live.tick(now);
        #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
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
    #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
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
    #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
    pub fn stop_server(&mut self) {
        if let Some(s) = self.server.take() {
            s.stop();
        }
    }

    /// Whether the embedded server runs.
    #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
    pub fn server_running(&self) -> bool {
        self.server.is_some()
    }

    /// The embedded server's latest stats (refreshed every half second), if it runs.
    #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
    pub fn server_stats(&self) -> Option<&crate::net::stats::StatsSnapshot> {
        self.server.as_ref().map(|s| &s.stats)
    }
}

fn stamp_text(s: &Option<Stamp>) -> String {
    match s {
        Some(s) => format!("{}.{:09}", s.sec, s.nanosec),
        None => "-".into(),
    }
}

/// The panel's UI. `method` is the app's method (used when starting the embedded server).
pub fn ui(p: &mut NetPanel, ui: &mut egui::Ui, method: crate::geometry::Method, now: f64) {
    let _ = method;
    ui.horizontal_wrapped(|ui| {
        ui.strong("Client");
        ui.label("URL");
        ui.add(egui::TextEdit::singleline(&mut p.url).desired_width(170.0));
        ui.label("master topic");
        ui.add(egui::TextEdit::singleline(&mut p.topic).desired_width(140.0));
        if p.client.is_some() {
            if ui.button("Disconnect").clicked() {
                p.disconnect();
            }
        } else if ui.button("Connect").clicked() {
            p.connect();
        }
        ui.checkbox(&mut p.publish_sd, "publish R_sd on");
        ui.add(egui::TextEdit::singleline(&mut p.sd_topic).desired_width(170.0));
    });
    ui.horizontal_wrapped(|ui| {
        let colour = match p.state {
            ClientState::Connected => palette::STATUS_ON,
            ClientState::Connecting => palette::STATUS_PENDING,
            ClientState::Closed => palette::STATUS_CLOSED,
            ClientState::Off => ui.visuals().weak_text_color(),
        };
        ui.colored_label(colour, format!("[{}]", p.state.name()));
        ui.label(format!(
            "poses {}  {:.0} Hz  last stamp {}  invalid {}  published {}",
            p.live.count,
            p.live.rate_hz,
            stamp_text(&p.live.last_stamp),
            p.live.invalid,
            p.published
        ));
        if let Some(e) = &p.live.last_error {
            ui.colored_label(ui.visuals().warn_fg_color, e);
        }
    });
    #[cfg(all(feature = "net", not(target_arch = "wasm32")))]
    server_ui(p, ui, method, now);
    let _ = now;
}

#[cfg(all(feature = "net", not(target_arch = "wasm32")))]
fn server_ui(p: &mut NetPanel, ui: &mut egui::Ui, method: crate::geometry::Method, now: f64) {
    ui.separator();
    ui.horizontal_wrapped(|ui| {
        ui.strong("Embedded server");
        let running = p.server_running();
        let o = &mut p.server_opts;
        ui.add_enabled_ui(!running, |ui| {
            ui.label("bind");
            ui.add(egui::TextEdit::singleline(&mut o.bind).desired_width(130.0))
                .on_hover_text("anything but loopback needs a token");
            ui.label("token");
            ui.add(
                egui::TextEdit::singleline(&mut o.token)
                    .password(true)
                    .desired_width(90.0),
            )
            .on_hover_text(
                "shared token: clients send {\"op\":\"auth\",\"token\":T} or use ?token=T",
            );
            ui.label("origins");
            ui.add(egui::TextEdit::singleline(&mut o.origins).desired_width(110.0))
                .on_hover_text("browser origins accepted besides loopback, comma separated");
            egui::ComboBox::from_id_salt("iom_embedded_engine")
                .selected_text(o.engine.label())
                .show_ui(ui, |ui| {
                    for k in [embedded::EngineKind::Ideal, embedded::EngineKind::TeleopMan] {
                        ui.selectable_value(&mut o.engine, k, k.label());
                    }
                });
        });
        if running {
            if ui.button("Stop").clicked() {
                p.stop_server();
            }
        } else if ui
            .button("Start")
            .on_hover_text("rosbridge v2 server (docs/rosbridge.md); master poses drive R_m")
            .clicked()
        {
            p.start_server(method, now);
        }
        if let Some(e) = &p.server_error {
            ui.colored_label(ui.visuals().warn_fg_color, e);
        }
    });
    if let Some(s) = p.server.as_ref() {
        let st = &s.stats;
        let r = &s.rates;
        ui.horizontal_wrapped(|ui| {
            ui.colored_label(palette::STATUS_ON, format!("[on] {}", st.local_addr));
            ui.label(format!(
                "clients {} ({} total, {} refused)  input {}  master {:.0} Hz  in {:.0} Hz  out {:.0} Hz",
                st.clients, st.clients_total, st.rejected, st.input, r.master_hz, r.msgs_in_hz, r.msgs_out_hz
            ));
            ui.label(format!(
                "dropped {} ({:.0}/s)  errors {} ({:.0}/s)  stale {}",
                st.dropped, r.dropped_hz, st.errors, r.errors_hz, st.stale_events
            ));
        });
        for c in &st.per_client {
            ui.small(format!(
                "  #{} {}  subs {}  in {} out {} queued {} dropped {} errors {}",
                c.id,
                c.addr,
                c.subscriptions.join(","),
                c.msgs_in,
                c.msgs_out,
                c.queued,
                c.dropped,
                c.errors
            ));
        }
    } else {
        ui.label("[off]");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ws_param_is_split_off_and_decoded() {
        let (ws, rest) = split_ws_param("?method=iom&ws=ws%3A%2F%2F127.0.0.1%3A9090&q5=0.3");
        assert_eq!(ws.as_deref(), Some("ws://127.0.0.1:9090"));
        assert_eq!(rest, "method=iom&q5=0.3");
        let (ws, rest) = split_ws_param("ws=&rm=1,0,0,0");
        assert_eq!(ws, None);
        assert_eq!(rest, "rm=1,0,0,0");
        assert_eq!(split_ws_param(""), (None, String::new()));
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
