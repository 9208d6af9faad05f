//! Robot mode: the simulated Teleop-Man driven from the app.
//!
//! Each frame [`IomApp::robot_frame`] advances the [`Sim`] by the frame's wall time
//! (× speed, in 1 ms control steps), then copies the selected lane's last record into the
//! app's [`Inputs`] so that the geometry views of the first version (ball, frames,
//! readouts) show the live R_m, R_s, R_sd and κ. The robot view's gizmo moves the master
//! (translation and rotation of the eq 30 image drawn next to the slave); C or the button
//! re-clutches (eq 30). The panel holds the drive (manual or one of the paper's scripts
//! with play/pause/seek), pause/step/speed, joint sliders, reset, the methods (one or
//! IOM, DMM, EPDM-x side by side) and the per-method summary.

use eframe::egui;
use transform_gizmo_egui::prelude::*;

use super::model::{Inputs, KappaSource};
use super::render::camera::OrbitCamera;
use super::render::{self, gizmo, palette};
use super::sim::{Drive, SPEED_RANGE, ScriptChoice, Sim};
use super::{IomApp, robot_view};
use crate::geometry::{EpdmAxis, Method};
use crate::robot::Joints;
use crate::session::{KappaMode, SessionConfig};

/// The app's robot-mode state.
pub struct RobotState {
    /// Robot mode on (off: the geometry-only first version).
    pub on: bool,
    /// The simulation.
    pub sim: Sim,
    /// The robot view's camera.
    pub cam: OrbitCamera,
    /// The method of the single-lane mode.
    pub method: Method,
    /// IOM, DMM and EPDM-x side by side instead of [`RobotState::method`] alone.
    pub side_by_side: bool,
    /// Set by the UI when the master was moved by the gizmo this frame (tests).
    pub gizmo_moves: u64,
    gizmo: Gizmo,
}

/// Gizmo size in points (smaller than the frames view's: the wrist sits under it). Its
/// view ring, the rotation handle, has radius `GIZMO_SIZE + 9` (stroke 4 + 5).
pub const GIZMO_SIZE: f32 = 42.0;

/// The robot camera at its default place.
pub fn default_camera() -> OrbitCamera {
    let mut c = OrbitCamera::new(robot_view::CAM_DISTANCE);
    c.target = robot_view::CAM_TARGET;
    c.yaw = -0.75;
    c.pitch = 0.42;
    c
}

impl Default for RobotState {
    fn default() -> Self {
        let method = Method::Iom;
        Self {
            on: false,
            // One lane with the default configuration: always valid.
            sim: Sim::new(SessionConfig::default(), &[method])
                .expect("the default session configuration is valid"),
            cam: default_camera(),
            method,
            side_by_side: false,
            gizmo_moves: 0,
            gizmo: Gizmo::default(),
        }
    }
}

fn method_label(m: Method) -> &'static str {
    match m {
        Method::Iom => "IOM",
        Method::IomPaper => "IOM-paper",
        Method::Dmm => "DMM",
        Method::Epdm(EpdmAxis::X) => "EPDM-x",
        Method::Epdm(EpdmAxis::Y) => "EPDM-y",
        Method::Epdm(EpdmAxis::Z) => "EPDM-z",
    }
}

fn drive_label(d: Drive) -> &'static str {
    match d {
        Drive::Manual => "manual (gizmo)",
        Drive::Script(c) => c.label(),
    }
}

impl IomApp {
    /// One frame of robot mode before drawing: re-clutch key, advance the simulation by
    /// the frame's time, link the geometry views to the selected lane.
    pub fn robot_frame(&mut self, ui: &egui::Ui) {
        let (dt, clutch) = ui.input(|i| (i.stable_dt as f64, i.key_pressed(egui::Key::C)));
        if clutch && !ui.ctx().egui_wants_keyboard_input() {
            self.robot.sim.reclutch();
        }
        let running = !self.robot.sim.paused;
        self.sync_history();
        self.robot.sim.advance(dt, &mut self.history);
        self.sync_inputs_from_sim();
        if running {
            ui.ctx().request_repaint();
        }
    }

    /// Keep the plots' history in step with the simulation: the same lanes, and nothing
    /// from a timeline the simulation has left (a reset, a seek back, a new script).
    pub fn sync_history(&mut self) {
        let sim = &self.robot.sim;
        if !self.history.methods().eq(sim.methods().iter().copied()) {
            self.history.set_methods(sim.methods());
        }
        if self.history.t_end().is_some_and(|t| t > sim.time() + 1e-9) {
            self.history.clear();
        }
    }

    /// Set [`IomApp::inputs`] from the selected lane's last step: R_m and R_s, κ in the
    /// wrist frame (from q5 when the session takes κ from the joints), the method.
    pub fn sync_inputs_from_sim(&mut self) {
        let sim = &self.robot.sim;
        let Some(r) = sim.last() else {
            return;
        };
        let kappa = match sim.session().config().kappa {
            KappaMode::FromJoints => KappaSource::Q5(r.q[4]),
            KappaMode::Fixed(k) => KappaSource::Free([k.x, k.y, k.z]),
        };
        let inputs = Inputs {
            r_m: r.r_m,
            r_s: r.r_s,
            kappa,
            method: sim.methods()[sim.selected()],
        };
        if inputs != self.inputs {
            self.set_inputs(inputs);
        }
    }

    /// The robot view alone, filling the available space (tests, embedding); runs the
    /// frame's simulation step first.
    pub fn robot_view_ui(&mut self, ui: &mut egui::Ui) {
        self.robot_frame(ui);
        let r = ui.available_rect_before_wrap();
        self.robot_view_in(ui, r);
        ui.advance_cursor_after_rect(r);
    }

    /// Where the robot view's 3D area is inside `rect` (below the header).
    pub fn robot_view_area(rect: egui::Rect) -> egui::Rect {
        egui::Rect::from_min_max(rect.min + egui::vec2(0.0, 24.0), rect.max)
    }

    /// The robot view with its header in `rect`.
    pub fn robot_view_in(&mut self, ui: &mut egui::Ui, rect: egui::Rect) {
        let header = egui::Rect::from_min_size(rect.min, egui::vec2(rect.width(), 24.0));
        let view = Self::robot_view_area(rect);
        let mut reset = false;
        ui.scope_builder(egui::UiBuilder::new().max_rect(header), |ui| {
            ui.horizontal(|ui| {
                ui.strong("Teleop-Man");
                reset = ui.small_button("Reset camera").clicked();
                let s = &self.robot.sim;
                ui.small(format!(
                    "t = {:.3} s{}",
                    s.time(),
                    if s.paused { "  (paused)" } else { "" }
                ));
            });
        });
        if reset {
            self.robot.cam = default_camera();
        }
        let resp = ui.interact(view, ui.id().with("robot"), egui::Sense::click_and_drag());
        if !self.robot.gizmo.is_focused() {
            self.robot.cam.handle(ui, &resp);
        }
        if resp.double_clicked() {
            self.robot.cam = default_camera();
        }
        if !self.has_renderer {
            render::no_renderer_notice(ui, view);
            return;
        }
        let e = self.emphasis(ui);
        let scene = robot_view::build(&self.robot.sim, &e);
        let cam = self.robot.cam;
        render::show(
            ui,
            view,
            egui::Id::new(("iom_view", "robot")),
            &cam,
            scene,
            e.background,
        );
        if self.robot.sim.script().is_none() {
            self.robot_gizmo(ui, view, &cam);
        }
    }

    fn robot_gizmo(&mut self, ui: &mut egui::Ui, view: egui::Rect, cam: &OrbitCamera) {
        let aspect = view.width() / view.height().max(1.0);
        self.robot.gizmo.update_config(GizmoConfig {
            view_matrix: gizmo::to_mint(cam.view_from_world()),
            projection_matrix: gizmo::to_mint(cam.clip_from_view(aspect)),
            viewport: view,
            modes: GizmoMode::all_rotate() | GizmoMode::all_translate(),
            orientation: GizmoOrientation::Global,
            visuals: GizmoVisuals {
                gizmo_size: GIZMO_SIZE,
                inactive_alpha: 0.55,
                ..Default::default()
            },
            ..Default::default()
        });
        let (p, r) = self.robot.sim.master_world();
        let t = gizmo::transform(&p, &r);
        let sub = ui.new_child(egui::UiBuilder::new().max_rect(view));
        if let Some((_, out)) = self.robot.gizmo.interact(&sub, &[t])
            && let Some((np, nr)) = out.first().and_then(gizmo::pose)
        {
            self.robot.sim.set_master_world(np, nr);
            self.robot.gizmo_moves += 1;
        }
    }

    /// The robot-mode central area: the robot view on top, the geometry views of the
    /// selected lane side by side below it.
    pub fn robot_views(&mut self, ui: &mut egui::Ui) {
        let avail = ui.available_rect_before_wrap();
        let ysplit = avail.min.y + avail.height() * 0.6;
        let top = egui::Rect::from_min_max(avail.min, egui::pos2(avail.max.x, ysplit - 3.0));
        let xmid = avail.center().x;
        let left = egui::Rect::from_min_max(
            egui::pos2(avail.min.x, ysplit + 3.0),
            egui::pos2(xmid - 3.0, avail.max.y),
        );
        let right = egui::Rect::from_min_max(egui::pos2(xmid + 3.0, ysplit + 3.0), avail.max);
        self.robot_view_in(ui, top);
        self.ball_view_in(ui, left);
        self.frames_view_in(ui, right);
        ui.advance_cursor_after_rect(avail);
    }
}

/// The robot-mode side panel.
pub fn ui(app: &mut IomApp, ui: &mut egui::Ui) {
    app.sync_history();
    let (st, hist) = (&mut app.robot, &mut app.history);
    ui.heading("Robot");
    // --- master source and timeline ---
    let mut drive = st.sim.drive();
    egui::ComboBox::from_label("Master")
        .selected_text(drive_label(drive))
        .width(200.0)
        .show_ui(ui, |ui| {
            ui.selectable_value(&mut drive, Drive::Manual, drive_label(Drive::Manual));
            for c in ScriptChoice::ALL {
                ui.selectable_value(&mut drive, Drive::Script(c), c.label());
            }
        });
    if drive != st.sim.drive() {
        st.sim.set_drive(drive);
    }
    ui.horizontal(|ui| {
        let label = if st.sim.paused {
            "▶ Play"
        } else {
            "⏸ Pause"
        };
        if ui.button(label).clicked() {
            if st.sim.paused && st.sim.finished() {
                hist.clear();
                st.sim.seek(0.0, hist);
            }
            st.sim.paused = !st.sim.paused;
        }
        if ui
            .button("Step")
            .on_hover_text("one 1 ms control step")
            .clicked()
        {
            st.sim.paused = true;
            st.sim.single_step(hist);
        }
        if ui
            .button("Reset")
            .on_hover_text("t = 0, slaves back at the start joints")
            .clicked()
        {
            st.sim.reset();
        }
        if ui
            .button("Re-clutch (C)")
            .on_hover_text("eq 30: the master's current pose maps to the slave's current pose")
            .clicked()
        {
            st.sim.reclutch();
        }
    });
    let mut speed = st.sim.speed();
    if ui
        .add(
            egui::Slider::new(&mut speed, SPEED_RANGE.0..=SPEED_RANGE.1)
                .logarithmic(true)
                .text("speed ×"),
        )
        .changed()
    {
        st.sim.set_speed(speed);
    }
    if let Some(s) = st.sim.script() {
        let mut t = st.sim.time();
        let d = s.duration();
        // No max_decimals: the slider would round the value every frame and seek.
        let resp = ui.add(egui::Slider::new(&mut t, 0.0..=d).text("seek, s"));
        if resp.changed() {
            // The replay refills the plots from 0 to t.
            hist.clear();
            st.sim.seek(t, hist);
        }
        ui.monospace(format!("t = {:7.3} s / {:.1} s", st.sim.time(), d));
    } else {
        ui.monospace(format!("t = {:.3} s (manual)", st.sim.time()));
    }
    if st.sim.dropped() > 0.0 {
        ui.small(format!(
            "{:.2} s of simulated time dropped (slow frames)",
            st.sim.dropped()
        ));
    }
    ui.separator();
    // --- methods ---
    let mut changed = false;
    egui::ComboBox::from_label("Mapping")
        .selected_text(method_label(st.method))
        .show_ui(ui, |ui| {
            for m in Method::ALL {
                changed |= ui
                    .selectable_value(&mut st.method, m, method_label(m))
                    .changed();
            }
        });
    changed |= ui
        .checkbox(&mut st.side_by_side, "IOM, DMM, EPDM-x side by side")
        .on_hover_text(
            "each with its own slave on the same master input (ghost arms); the lanes \
             are the tuning panel's, which can pick any set",
        )
        .changed();
    if changed {
        let (m, side) = (st.method, st.side_by_side);
        app.set_robot_lanes(m, side);
    }
    let st = &mut app.robot;
    summary_table(st, ui);
    ui.separator();
    // --- joints ---
    ui.label("Slave joints (all lanes; re-clutches)");
    let sel = st.sim.selected();
    let model = st.sim.config().model;
    if let Some(lane) = st.sim.session().lanes().get(sel) {
        let mut q: Joints = lane.joints();
        let margins = st.sim.limit_margins(sel).unwrap_or(Joints::repeat(1.0));
        let mut moved = false;
        for j in 0..5 {
            let near = margins[j] <= robot_view::LIMIT_WARN;
            let text = format!("q{}", j + 1);
            let resp = ui.add(
                egui::Slider::new(&mut q[j], model.q_min[j]..=model.q_max[j]).text(if near {
                    egui::RichText::new(format!("{text} (near limit)")).color(palette::WARN)
                } else {
                    egui::RichText::new(text)
                }),
            );
            moved |= resp.changed();
        }
        if moved {
            let _ = st.sim.set_joints(q);
        }
    }
    ui.small(
        "Drag the gizmo at the master (orange ring) to move it; drag elsewhere to orbit, \
         scroll to zoom.",
    );
}

fn summary_table(st: &mut RobotState, ui: &mut egui::Ui) {
    let methods = st.sim.methods().to_vec();
    let sums = st.sim.summaries().to_vec();
    let mut sel = st.sim.selected();
    ui.label("Summary since reset (degrees)").on_hover_text(
        "|e|: tracking error |log(R_s^T R_sd)| now, RMS and max over the run; \
         κ: largest angle between log(R_m^T R_sd) and the line ±κ (IOM: R_sd on γ)",
    );
    egui::Grid::new("robot_summary")
        .striped(true)
        .num_columns(5)
        .spacing(egui::vec2(8.0, 2.0))
        .show(ui, |ui| {
            ui.label("method");
            ui.label("|e| now");
            ui.label("RMS");
            ui.label("max");
            ui.label("κ max");
            ui.end_row();
            for (i, (m, s)) in methods.iter().zip(&sums).enumerate() {
                ui.radio_value(
                    &mut sel,
                    i,
                    egui::RichText::new(method_label(*m)).color(robot_view::method_color(*m)),
                )
                .on_hover_text("show this lane in the geometry views and move its master");
                ui.monospace(format!("{:.2}", s.tracking_now.to_degrees()));
                ui.monospace(format!("{:.2}", s.tracking_rms().to_degrees()));
                ui.monospace(format!("{:.2}", s.tracking_max.to_degrees()));
                // DMM discards nothing: no direction to compare with κ.
                ui.monospace(if s.kappa_steps == 0 {
                    "-".to_string()
                } else {
                    format!("{:.0e}", s.kappa_max.to_degrees())
                });
                ui.end_row();
            }
        });
    if sel != st.sim.selected() {
        st.sim.select(sel);
        st.method = methods[st.sim.selected()];
    }
}

/// The URL name of a master source (`robot=` parameter; the names of `master-sim`).
pub fn drive_query_name(d: Drive) -> &'static str {
    use crate::robot::Configuration;
    match d {
        Drive::Manual => "manual",
        Drive::Script(ScriptChoice::FreeMotion) => "fig6",
        Drive::Script(ScriptChoice::Rotations(Configuration::One)) => "fig9-1",
        Drive::Script(ScriptChoice::Rotations(Configuration::Two)) => "fig9-2",
        Drive::Script(ScriptChoice::Rotations(Configuration::Three)) => "fig9-3",
    }
}

/// Take the robot-mode URL parameters off a query and apply them: `robot=manual`, or a
/// script `robot=fig6|fig7|fig9-1|fig9-2|fig9-3` (robot mode on; a script starts
/// playing), `side=1` (IOM, DMM, EPDM-x side by side), `speed=X` (simulated seconds per
/// second). Returns the rest of the query (for the geometry parameters) and the errors;
/// a bad value is reported and skipped, the rest still applies.
pub fn apply_robot_query(st: &mut RobotState, query: &str) -> (String, Vec<String>) {
    let query = query.strip_prefix('?').unwrap_or(query);
    let mut rest = Vec::new();
    let mut errors = Vec::new();
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        let v = super::model::percent_decode(v);
        match k {
            "robot" => {
                let drive = if v == "fig7" {
                    Some(Drive::Script(ScriptChoice::FreeMotion))
                } else {
                    std::iter::once(Drive::Manual)
                        .chain(ScriptChoice::ALL.map(Drive::Script))
                        .find(|d| drive_query_name(*d) == v)
                };
                match drive {
                    Some(d) => {
                        st.on = true;
                        st.sim.set_drive(d);
                        if d != Drive::Manual {
                            st.sim.paused = false;
                        }
                    }
                    None => errors.push(format!(
                        "robot={v:?}: expected manual, fig6, fig7, fig9-1, fig9-2 or fig9-3"
                    )),
                }
            }
            // Applied to the lanes by the caller ([`IomApp::set_robot_lanes`]).
            "side" => match v.as_str() {
                "1" | "true" => st.side_by_side = true,
                "0" | "false" => st.side_by_side = false,
                _ => errors.push(format!("side={v:?}: expected 1 or 0")),
            },
            "speed" => match v.parse::<f64>() {
                Ok(s) if s.is_finite() && s > 0.0 => st.sim.set_speed(s),
                _ => errors.push(format!("speed={v:?}: expected a number > 0")),
            },
            _ => rest.push(pair),
        }
    }
    (rest.join("&"), errors)
}

#[cfg(test)]
mod query_tests {
    use super::*;

    #[test]
    fn robot_parameters_are_taken_off_and_applied() {
        let mut st = RobotState::default();
        let (rest, errs) = apply_robot_query(&mut st, "?method=dmm&robot=fig9-2&side=1&speed=2");
        assert!(errs.is_empty(), "{errs:?}");
        assert_eq!(rest, "method=dmm");
        assert!(st.on && st.side_by_side && !st.sim.paused);
        assert_eq!(
            st.sim.drive(),
            Drive::Script(ScriptChoice::Rotations(crate::robot::Configuration::Two))
        );
        assert_eq!(st.sim.speed(), 2.0);
        let mut st = RobotState::default();
        let (rest, errs) = apply_robot_query(&mut st, "robot=fig10&speed=-1&side=maybe&q5=1");
        assert_eq!(errs.len(), 3, "{errs:?}");
        assert_eq!(rest, "q5=1");
        assert!(!st.on, "a bad script name changes nothing");
        for d in std::iter::once(Drive::Manual).chain(ScriptChoice::ALL.map(Drive::Script)) {
            let mut st = RobotState::default();
            let (_, errs) = apply_robot_query(&mut st, &format!("robot={}", drive_query_name(d)));
            assert!(errs.is_empty());
            assert_eq!(st.sim.drive(), d);
        }
    }
}
