//! The network panel's UI: the client's URL, topics and counts, the embedded server's
//! settings and stats.

use eframe::egui;

#[cfg(native_net)]
use super::embedded;
use super::{ClientState, NetPanel};
use crate::app::render::palette;
use crate::geometry::Method;
use crate::net::protocol::Stamp;

impl NetPanel {
    /// The panel's UI. `method` is the app's method (used when starting the embedded server).
    pub fn ui(&mut self, ui: &mut egui::Ui, method: Method, now: f64) {
        let _ = method;
        ui.horizontal_wrapped(|ui| {
            ui.strong("Client");
            ui.label("URL");
            ui.add(egui::TextEdit::singleline(&mut self.url).desired_width(170.0));
            ui.label("master topic");
            ui.add(egui::TextEdit::singleline(&mut self.topic).desired_width(140.0));
            // The button says what it does in this state.
            let action = match (self.client.is_some(), self.state) {
                (false, _) => "Connect",
                (true, ClientState::Connecting) => "Cancel",
                (true, ClientState::Reconnecting) => "Stop retrying",
                (true, _) => "Disconnect",
            };
            if ui.button(action).clicked() {
                if self.client.is_some() {
                    self.disconnect();
                } else {
                    self.connect();
                }
            }
            ui.checkbox(&mut self.publish_sd, "publish R_sd on");
            ui.add(egui::TextEdit::singleline(&mut self.sd_topic).desired_width(170.0));
        });
        ui.horizontal_wrapped(|ui| {
            let colour = match self.state {
                ClientState::Connected => palette::STATUS_ON,
                ClientState::Connecting | ClientState::Reconnecting => palette::STATUS_PENDING,
                ClientState::Closed => palette::STATUS_CLOSED,
                ClientState::Off => ui.visuals().weak_text_color(),
            };
            ui.colored_label(colour, format!("[{}]", self.state.name()));
            if let (ClientState::Reconnecting, Some((attempt, at))) = (self.state, self.retry) {
                ui.label(format!("attempt {attempt} in {:.1} s", (at - now).max(0.0)));
            }
            ui.label(format!(
                "poses {}  {:.0} Hz  last stamp {}  invalid {}  published {}",
                self.live.count,
                self.live.rate_hz,
                stamp_text(&self.live.last_stamp),
                self.live.invalid,
                self.published
            ));
            if let Some(e) = &self.live.last_error {
                ui.colored_label(ui.visuals().warn_fg_color, e);
            }
        });
        #[cfg(native_net)]
        self.server_ui(ui, method, now);
    }

    #[cfg(native_net)]
    fn server_ui(&mut self, ui: &mut egui::Ui, method: Method, now: f64) {
        ui.separator();
        ui.horizontal_wrapped(|ui| {
            ui.strong("Embedded server");
            let running = self.server_running();
            let o = &mut self.server_opts;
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
                    self.stop_server();
                }
            } else if ui
                .button("Start")
                .on_hover_text("rosbridge v2 server (docs/rosbridge.md); master poses drive R_m")
                .clicked()
            {
                self.start_server(method, now);
            }
            if let Some(e) = &self.server_error {
                ui.colored_label(ui.visuals().warn_fg_color, e);
            }
        });
        if let Some(s) = self.server.as_ref() {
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
                ui.label(master_owner_text(st));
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
}

/// Who drives R_m through the embedded server, and how many samples of others it refused.
#[cfg(native_net)]
pub(crate) fn master_owner_text(st: &crate::net::stats::StatsSnapshot) -> String {
    let owner = match &st.master_owner {
        Some(o) => format!("#{} {} (idle {:.1} s)", o.id, o.addr, o.idle_secs),
        None => "none".into(),
    };
    if st.allow_multiple_masters {
        format!("master: every client (last: {owner})")
    } else {
        format!(
            "master owner {owner}  refused samples {}  handovers {}",
            st.master_contention, st.master_handovers
        )
    }
}

fn stamp_text(s: &Option<Stamp>) -> String {
    match s {
        Some(s) => format!("{}.{:09}", s.sec, s.nanosec),
        None => "-".into(),
    }
}
