//! Robot mode: the simulated slave (the Teleop-Man or a loaded URDF arm, [`urdf_load`])
//! driven from the app.
//!
//! Each frame [`RobotMode::frame`] advances the [`Sim`] by the frame's wall time (× speed,
//! in 1 ms control steps); the app then copies the selected lane's last record into the
//! geometry mode's inputs, so that the ball, frames and readouts show the live R_m, R_s,
//! R_sd and κ. The robot view's gizmo moves the master (translation and rotation of the
//! eq 30 image drawn next to the slave); C or the panel's button re-clutches (eq 30). The
//! side panel is [`panel`], the 3D scene [`view`].

pub mod panel;
pub mod settings;
pub mod urdf_load;
pub mod urdf_view;
pub mod view;

use eframe::egui;
use transform_gizmo_egui::prelude::*;

use crate::app::render::camera::OrbitCamera;
use crate::app::render::palette::Emphasis;
use crate::app::render::{self, gizmo};
use crate::geometry::Method;
use crate::session::driver::{Drive, ScriptChoice, Sim};
use crate::session::history::History;
use crate::session::{SessionConfig, StepRecord, StepSink};

/// Gizmo size in points (smaller than the frames view's: the wrist sits under it). Its
/// view ring, the rotation handle, has radius `GIZMO_SIZE + 9` (stroke 4 + 5).
pub const GIZMO_SIZE: f32 = 42.0;

/// Height of the robot view's header (title, camera reset, time), points.
const HEADER_H: f32 = 24.0;

/// The robot camera at its default place.
pub fn default_camera() -> OrbitCamera {
    let mut c = OrbitCamera::new(view::CAM_DISTANCE);
    c.target = view::CAM_TARGET;
    c.yaw = -0.75;
    c.pitch = 0.42;
    c
}

/// The state of robot mode.
pub struct RobotMode {
    /// The simulation.
    pub sim: Sim,
    /// The robot view's camera.
    pub cam: OrbitCamera,
    /// The method of the single-lane mode.
    pub method: Method,
    /// IOM, DMM and EPDM-x side by side instead of [`RobotMode::method`] alone.
    pub side_by_side: bool,
    /// Set by the UI when the master was moved by the gizmo this frame (tests).
    pub gizmo_moves: u64,
    /// A loaded URDF arm, drawn in the robot view instead of the Teleop-Man.
    pub urdf: Option<urdf_view::UrdfScene>,
    /// The URDF loader's fields and state.
    pub urdf_loader: urdf_load::UrdfLoader,
    urdf_request: Option<String>,
    /// A model for the simulation (a URDF arm loaded, or back to the Teleop-Man), taken by
    /// the app, which also retunes for it.
    model_change: Option<crate::robot::RobotModel>,
    /// Lines for the app's banner (URDF errors and warnings), taken by the app each frame.
    messages: Vec<String>,
    gizmo: Gizmo,
}

impl Default for RobotMode {
    fn default() -> Self {
        let method = Method::Iom;
        Self {
            // One lane with the default configuration: always valid.
            sim: Sim::new(SessionConfig::default(), &[method])
                .expect("the default session configuration is valid"),
            cam: default_camera(),
            method,
            side_by_side: false,
            gizmo_moves: 0,
            urdf: None,
            urdf_loader: urdf_load::UrdfLoader::default(),
            urdf_request: None,
            model_change: None,
            messages: Vec::new(),
            gizmo: Gizmo::default(),
        }
    }
}

/// What the robot-mode URL parameters asked for beyond the robot state itself.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RobotParams {
    /// `robot=` named a valid master source: switch to robot mode.
    pub enter: bool,
    /// The bad values, each reported and skipped.
    pub errors: Vec<String>,
}

impl RobotMode {
    /// One frame of robot mode before drawing: re-clutch key, advance the simulation by
    /// the frame's time into `history` (kept in step with the simulation first) and `tap`
    /// (the Rerun menu natively).
    pub fn frame(&mut self, ui: &egui::Ui, history: &mut History, tap: &mut impl StepSink) {
        let (dt_s, clutch) = ui.input(|i| (i.stable_dt as f64, i.key_pressed(egui::Key::C)));
        if clutch && !ui.ctx().egui_wants_keyboard_input() {
            self.sim.reclutch();
        }
        let running = !self.sim.paused;
        self.sync_history(history);
        self.sim.advance(dt_s, &mut |lane: usize, r: &StepRecord| {
            history.record(lane, r);
            tap.record(lane, r);
        });
        if running {
            ui.ctx().request_repaint();
        }
    }

    /// The model the simulation should switch to, once (see [`RobotMode::urdf`]).
    pub fn take_model_change(&mut self) -> Option<crate::robot::RobotModel> {
        self.model_change.take()
    }

    /// The robot camera at its default place for the arm shown.
    pub fn home_camera(&self) -> OrbitCamera {
        self.driven_urdf()
            .map_or_else(default_camera, |u| u.camera())
    }

    /// The loaded URDF arm, if it is the arm the simulation drives.
    pub fn driven_urdf(&self) -> Option<&urdf_view::UrdfScene> {
        let model = self.sim.config().model.urdf()?;
        self.urdf.as_ref().filter(|u| u.arm.chain == model.chain)
    }

    /// The banner lines queued since the last call.
    pub fn take_messages(&mut self) -> Vec<String> {
        std::mem::take(&mut self.messages)
    }

    /// Keep the plots' history in step with the simulation: the same lanes, and nothing
    /// from a timeline the simulation has left (a reset, a seek back, a new script).
    pub fn sync_history(&self, history: &mut History) {
        if !history.methods().eq(self.sim.methods().iter().copied()) {
            history.set_methods(self.sim.methods());
        }
        if history.t_end().is_some_and(|t| t > self.sim.time() + 1e-9) {
            history.clear();
        }
    }

    /// Where the robot view's 3D area is inside `rect` (below the header).
    pub fn view_area(rect: egui::Rect) -> egui::Rect {
        egui::Rect::from_min_max(rect.min + egui::vec2(0.0, HEADER_H), rect.max)
    }

    /// The robot view with its header in `rect`, stressed as `e` says; the gizmo moves a
    /// manual master.
    pub fn view_in(
        &mut self,
        ui: &mut egui::Ui,
        rect: egui::Rect,
        e: &Emphasis,
        has_renderer: bool,
    ) {
        let header = egui::Rect::from_min_size(rect.min, egui::vec2(rect.width(), HEADER_H));
        let view = Self::view_area(rect);
        let mut reset = false;
        ui.scope_builder(egui::UiBuilder::new().max_rect(header), |ui| {
            let title = match self.driven_urdf() {
                Some(u) => format!("{} (URDF)", u.arm.chain.name),
                None => self.sim.config().model.name().to_string(),
            };
            let s = &self.sim;
            let t = format!(
                "t = {:.3} s{}",
                s.time(),
                if s.paused { "  (paused)" } else { "" }
            );
            reset = crate::app::render::view_header(ui, header, &title, Some(&t));
        });
        if reset {
            self.cam = self.home_camera();
        }
        let resp = ui.interact(view, ui.id().with("robot"), egui::Sense::click_and_drag());
        if !self.gizmo.is_focused() {
            self.cam.handle(ui, &resp);
        }
        if resp.double_clicked() {
            self.cam = self.home_camera();
        }
        if !has_renderer {
            render::no_renderer_notice(ui, view);
            return;
        }
        let scene = match self.driven_urdf() {
            Some(u) => urdf_view::build(&self.sim, u, e),
            None => view::build(&self.sim, e),
        };
        let cam = self.cam;
        render::show(
            ui,
            view,
            egui::Id::new(("iom_view", "robot")),
            &cam,
            scene,
            e.background,
        );
        if self.sim.script().is_none() {
            self.gizmo_ui(ui, view, &cam);
        }
    }

    fn gizmo_ui(&mut self, ui: &mut egui::Ui, view: egui::Rect, cam: &OrbitCamera) {
        let visuals = GizmoVisuals {
            gizmo_size: GIZMO_SIZE,
            inactive_alpha: 0.55,
            ..Default::default()
        };
        let modes = GizmoMode::all_rotate() | GizmoMode::all_translate();
        let (p, r) = self.sim.master_world();
        if let Some((p, r)) = gizmo::drag(&mut self.gizmo, ui, view, cam, modes, visuals, (&p, &r))
        {
            self.sim.set_master_world(p, r);
            self.gizmo_moves += 1;
        }
    }

    /// Apply the robot-mode URL parameters (values decoded, see
    /// [`crate::app::shell::query`]): `robot=manual`, or a script
    /// `robot=fig6|fig7|fig9-1|fig9-2|fig9-3` (robot mode on; a script starts playing),
    /// `side=1` (IOM, DMM, EPDM-x side by side; the caller applies it to the lanes),
    /// `speed=X` (simulated seconds per second). A bad value is reported and skipped, the
    /// rest still applies.
    pub fn apply_params(&mut self, params: &[(&str, String)]) -> RobotParams {
        let mut out = RobotParams::default();
        for (key, v) in params {
            match *key {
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
                            out.enter = true;
                            self.sim.set_drive(d);
                            if d != Drive::Manual {
                                self.sim.paused = false;
                            }
                        }
                        None => out.errors.push(format!(
                            "robot={v:?}: expected manual, fig6, fig7, fig9-1, fig9-2 or fig9-3"
                        )),
                    }
                }
                "side" => match v.as_str() {
                    "1" | "true" => self.side_by_side = true,
                    "0" | "false" => self.side_by_side = false,
                    _ => out.errors.push(format!("side={v:?}: expected 1 or 0")),
                },
                "speed" => match v.parse::<f64>() {
                    Ok(s) if s.is_finite() && s > 0.0 => self.sim.set_speed(s),
                    _ => out
                        .errors
                        .push(format!("speed={v:?}: expected a number > 0")),
                },
                _ => out.errors.push(format!("unknown robot parameter {key:?}")),
            }
        }
        out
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

#[cfg(test)]
mod query_tests {
    use super::*;
    use crate::app::shell::query;

    #[test]
    fn robot_parameters_are_taken_off_and_applied() {
        let mut st = RobotMode::default();
        let parts = query::split("?method=dmm&robot=fig9-2&side=1&speed=2");
        let out = st.apply_params(&parts.robot);
        assert!(out.errors.is_empty(), "{:?}", out.errors);
        assert_eq!(parts.geometry, [("method".to_string(), "dmm".to_string())]);
        assert!(out.enter && st.side_by_side && !st.sim.paused);
        assert_eq!(
            st.sim.drive(),
            Drive::Script(ScriptChoice::Rotations(crate::robot::Configuration::Two))
        );
        assert_eq!(st.sim.speed(), 2.0);
        let mut st = RobotMode::default();
        let parts = query::split("robot=fig10&speed=-1&side=maybe&q5=1");
        let out = st.apply_params(&parts.robot);
        assert_eq!(out.errors.len(), 3, "{:?}", out.errors);
        assert_eq!(parts.geometry, [("q5".to_string(), "1".to_string())]);
        assert!(!out.enter, "a bad script name changes nothing");
        for d in std::iter::once(Drive::Manual).chain(ScriptChoice::ALL.map(Drive::Script)) {
            let mut st = RobotMode::default();
            let q = format!("robot={}", drive_query_name(d));
            let parts = query::split(&q);
            let out = st.apply_params(&parts.robot);
            assert!(out.errors.is_empty());
            assert_eq!(st.sim.drive(), d);
        }
    }
}
