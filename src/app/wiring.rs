//! The only place where the parts of the app talk to each other:
//!
//! - a live master pose (network client or embedded server) drives the robot simulation's
//!   master, or geometry mode's R_m, whose R_sd goes back to the network panel;
//! - the robot simulation's selected lane drives geometry mode's inputs (the ball, frames
//!   and readouts follow the robot);
//! - the robot panel's method and side-by-side choice edit the tuning's lanes;
//! - the applied tuning configures the simulation, the history's lanes and the margin
//!   plot's threshold;
//! - the URL query, split once ([`shell::query`]), reaches every part that takes a key;
//! - a recording replayed takes the simulation's place and follows the tuning (`replay`);
//! - natively, the simulation's steps and timeline go to the "Rerun" menu
//!   (`shell::rerun`), whose results go to the banner.

use super::geometry_mode::lesson;
use super::geometry_mode::model::{self, Inputs, KappaSource};
use super::net::MasterPose;
use super::shell::query::PanelParam;
use super::{IomApp, Mode, geometry_mode, history, shell};
use crate::geometry::Method;
use crate::session::driver::Drive;
use crate::session::{self, KappaMode};

impl IomApp {
    /// The "Rerun" menu's frame, before the simulation advances: it follows the
    /// simulation's timeline, saves or streams what was asked for, and says the results.
    #[cfg(all(feature = "rerun", not(target_arch = "wasm32")))]
    pub(super) fn rerun_frame(&mut self, ctx: &eframe::egui::Context) {
        let shell = &mut self.shell;
        let lanes = self.robot.sim.methods().len();
        let replayed = self.replay.player.as_ref().map(|p| {
            move || -> Result<Vec<crate::session::StepRecord>, String> {
                let n = p.position() * lanes;
                if n > shell::rerun::MAX_REPLAY_RECORDS {
                    return Err(format!(
                        "Rerun: the replay so far is {n} step records, more than the app \
                         saves ({}); `iom-viz replay FILE --rrd OUT.rrd` logs it whole",
                        shell::rerun::MAX_REPLAY_RECORDS
                    ));
                }
                Ok(p.records_upto(p.position()))
            }
        });
        let replayed = replayed
            .as_ref()
            .map(|f| f as &dyn Fn() -> Result<Vec<crate::session::StepRecord>, String>);
        shell
            .rerun
            .frame(&self.robot.sim, replayed, &mut shell.messages, ctx);
    }

    /// Apply a URL query; errors are reported in the UI (the shell's banner of messages).
    pub fn apply_query(&mut self, q: &str) {
        let parts = shell::query::split(q);
        if let Some(url) = parts.ws {
            self.net.url = url;
            self.net.open = true;
            self.net.connect();
        }
        let side = self.robot.side_by_side;
        let robot = self.robot.apply_params(&parts.robot);
        if robot.enter {
            self.mode = Mode::Robot;
        }
        if self.robot.side_by_side != side {
            self.set_robot_lanes(self.robot.method, self.robot.side_by_side);
        }
        let messages = &mut self.shell.messages;
        messages.extend(robot.errors.into_iter().map(|e| format!("URL: {e}")));
        for panel in parts.panels {
            self.apply_panel_param(panel);
        }
        let errs = model::apply_params(&mut self.geometry.inputs, &parts.geometry);
        self.shell
            .messages
            .extend(errs.into_iter().map(|e| format!("URL: {e}")));
        self.geometry.recompute();
    }

    /// `plots=1` (open the plots), `plots=demo` (open them with the demo run), `tuning=1`,
    /// `lesson=N`, `urdf=URL` (robot mode with that arm, loaded on the next frame),
    /// `rec=URL` (that recording in replay mode, fetched from the next frame); other
    /// values are reported.
    fn apply_panel_param(&mut self, panel: PanelParam<'_>) {
        match panel {
            PanelParam::Plots("1") => self.plots.open = true,
            PanelParam::Plots("demo") => {
                self.plots.open = true;
                self.demo_history_or_report();
            }
            PanelParam::Plots(value) => self
                .shell
                .messages
                .push(format!("URL: plots={value}: expected 1 or demo")),
            PanelParam::Tuning("1") => self.tuning.open = true,
            PanelParam::Tuning(value) => self
                .shell
                .messages
                .push(format!("URL: tuning={value}: expected 1")),
            PanelParam::Urdf(value) => {
                self.mode = Mode::Robot;
                self.robot
                    .request_urdf(&crate::url_query::percent_decode(value));
            }
            PanelParam::Rec(value) => {
                self.mode = Mode::Robot;
                self.replay.url_request = Some(crate::url_query::percent_decode(value));
            }
            PanelParam::Theme(value) => match super::shell::theme::Theme::from_name(value) {
                Some(t) => self.shell.theme = t,
                None => self.shell.messages.push(format!(
                    "URL: theme={value}: expected dark, light or system"
                )),
            },
            PanelParam::Lesson(value) => {
                let steps = geometry_mode::lesson::steps().len();
                match value.parse::<usize>() {
                    Ok(n) if (1..=steps).contains(&n) => self.geometry.enter_lesson_step(n - 1),
                    _ => self
                        .shell
                        .messages
                        .push(format!("URL: lesson={value}: expected a step 1 to {steps}")),
                }
            }
        }
    }

    /// What the lesson panel asked for: a step's scene, the end of the lesson, the guided
    /// drag's R_s.
    pub(super) fn lesson_event(&mut self, event: Option<geometry_mode::lesson::LessonEvent>) {
        use geometry_mode::lesson::LessonEvent;
        match event {
            Some(LessonEvent::Enter(i)) => {
                // Entering the robot step again starts its run again.
                let again = self.geometry.lesson == Some(i);
                self.geometry.enter_lesson_step(i);
                if again && self.mode == Mode::Robot {
                    self.geometry.tour.robot_on = false;
                }
            }
            Some(LessonEvent::End) => self.geometry.lesson = None,
            Some(LessonEvent::Guide) => self.geometry.follow_guide(),
            None => {}
        }
    }

    /// Robot mode follows the lesson: a step with the robot extra switches it on with the
    /// step's script playing; leaving that step (or the lesson) goes back to geometry mode.
    pub(super) fn follow_lesson_robot(&mut self) {
        let script = self.geometry.lesson_step().and_then(|s| s.robot.as_deref());
        match (script, self.geometry.tour.robot_on) {
            (Some(script), false) => {
                let p = self.robot.apply_params(&[("robot", script.to_string())]);
                self.shell
                    .messages
                    .extend(p.errors.into_iter().map(|e| format!("lesson: {e}")));
                if script == "manual" {
                    // The slaves start at home; the master is turned away from them once
                    // the first step has clutched (below).
                    self.robot.sim.reset();
                    self.robot.sim.paused = false;
                    self.geometry.tour.turn_pending = true;
                    // Slowed down: the loop converges in well under a second at speed 1.
                    if self.geometry.tour.speed_before.is_none() {
                        self.geometry.tour.speed_before = Some(self.robot.sim.speed());
                    }
                    self.robot.sim.set_speed(lesson::ROBOT_SPEED);
                }
                self.mode = Mode::Robot;
                self.geometry.tour.robot_on = true;
            }
            (None, true) => {
                self.mode = Mode::Geometry;
                self.geometry.tour.robot_on = false;
                if let Some(s) = self.geometry.tour.speed_before.take() {
                    self.robot.sim.set_speed(s);
                }
            }
            _ => {}
        }
        // The master turned by the step's R_m from the clutched home pose, so that the
        // closed loop has somewhere to converge to.
        if self.geometry.tour.turn_pending && self.robot.sim.steps() > 0 {
            self.geometry.tour.turn_pending = false;
            if let Some(st) = self.geometry.lesson_step() {
                let sim = &mut self.robot.sim;
                let (p, r) = sim.master_world();
                sim.set_master_world(p, r * st.inputs.r_m);
            }
        }
    }

    /// Follow the applied tuning: the simulation's configuration and lanes (one source of
    /// truth; the robot panel's method and side-by-side controls edit them through
    /// [`IomApp::set_robot_lanes`]), the history's lanes, the margin plot's threshold.
    pub fn apply_tuning(&mut self) {
        let t = self.tuning.editor.applied.clone();
        let methods = t.methods();
        if let Some(&first) = methods.first() {
            if !methods.contains(&self.robot.method) {
                self.robot.method = first;
            }
            self.robot.side_by_side = methods.len() > 1;
            if self.replay.active() {
                self.retune_replay();
                self.plots.warn_below = t.fop.warn_below;
                return;
            }
            let config = t.session_config_for(&self.robot.sim.config().model);
            if let Err(e) = self.robot.sim.set_config(config, &methods) {
                self.shell.messages.push(format!("Tuning: {e}"));
            }
            if let Some(i) = methods.iter().position(|m| *m == self.robot.method) {
                self.robot.sim.select(i);
            }
        }
        self.history.set_methods(self.robot.sim.methods());
        self.plots.warn_below = t.fop.warn_below;
    }

    /// The command line's start options: package paths into the URDF panel, and the arm
    /// loaded into robot mode on the first frame.
    #[cfg(not(target_arch = "wasm32"))]
    pub fn apply_start(&mut self, start: &super::NativeStart) {
        if !start.package_paths.is_empty() {
            self.robot.urdf_loader.package_paths = start.package_paths.join(":");
        }
        if let Some(urdf) = &start.urdf {
            self.mode = super::Mode::Robot;
            self.robot.request_urdf(urdf);
        }
    }

    /// Keep the context on the chosen theme (a stored or `theme=` choice arrives before
    /// the first frame has a context).
    pub(super) fn follow_theme(&mut self, ctx: &eframe::egui::Context) {
        if ctx.options(|o| o.theme_preference) != self.shell.theme.preference() {
            self.shell.theme.apply(ctx);
        }
    }

    /// Make `model` the robot mode's slave: the tuning takes the arm's own speed limits
    /// and every lane starts over at the arm's home ([`crate::session::driver::Sim::set_config`]).
    pub fn set_robot_model(&mut self, model: crate::robot::RobotModel) {
        let t = self.tuning.editor.applied.for_robot(&model);
        let methods = t.methods();
        if let Err(e) = self
            .robot
            .sim
            .set_config(t.session_config_for(&model), &methods)
        {
            self.shell
                .messages
                .push(format!("Robot {}: {e}", model.name()));
            return;
        }
        self.tuning.editor.set_tuning(t);
        self.follow_tuning_changes();
    }

    /// Robot mode's method picker: `method` alone, or with `side_by_side` IOM, DMM and
    /// EPDM (plus `method` if it is none of them) — written into the tuning's lanes, which
    /// configure the simulation.
    pub fn set_robot_lanes(&mut self, method: Method, side_by_side: bool) {
        let mut t = self.tuning.editor.applied.clone();
        let mut lanes = crate::session::tuning::Lanes {
            dmm: side_by_side,
            epdm: side_by_side,
            iom: side_by_side,
            iom_paper: false,
        };
        match method {
            Method::Dmm => lanes.dmm = true,
            Method::Epdm(a) => {
                lanes.epdm = true;
                t.epdm_axis = a;
            }
            Method::Iom => lanes.iom = true,
            Method::IomPaper => lanes.iom_paper = true,
        }
        t.lanes = lanes;
        self.robot.method = method;
        self.tuning.editor.set_tuning(t);
        self.follow_tuning_changes();
    }

    /// The tuning panel changed the applied tuning (edit, preset, import, restore):
    /// reconfigure what follows it.
    pub(super) fn follow_tuning_changes(&mut self) {
        if self.tuning.editor.take_changed() {
            self.apply_tuning();
        }
    }

    /// Fill the history from the free-motion script (Figs. 6/7) run with the applied
    /// tuning: data for the plots until a live simulation feeds them.
    pub fn demo_history(&mut self) -> Result<usize, session::SessionError> {
        let t = &self.tuning.editor.applied;
        let script = session::script::free_motion();
        let n = history::fill_from_script(
            &mut self.history,
            &script,
            t.session_config(),
            &t.methods(),
            script.duration(),
        )?;
        self.plots.frozen = None;
        Ok(n)
    }

    /// [`IomApp::demo_history`], its error reported in the UI.
    pub(super) fn demo_history_or_report(&mut self) {
        if let Err(e) = self.demo_history() {
            self.shell.messages.push(format!("Demo run: {e}"));
        }
    }

    /// A live master pose arrived. In robot mode it becomes the simulation's raw master
    /// reading (eq 30 applies) while the master is manual; a playing script keeps its own.
    /// In geometry mode it is R_m, and the R_sd mapped from it goes back out.
    pub(super) fn take_live_master(&mut self, pose: MasterPose) {
        match self.mode {
            Mode::Robot => {
                if self.robot.sim.drive() == Drive::Manual {
                    self.robot.sim.set_master_raw(pose.p, pose.r);
                }
            }
            Mode::Geometry => {
                self.geometry.inputs.r_m = pose.r;
                self.geometry.recompute();
                let out = &self.geometry.derived.out;
                let (r_sd, p_sd) = (out.r_sd, out.p_sd);
                self.net.publish_sd(&r_sd, &p_sd);
            }
        }
    }

    /// Robot mode after a live master pose: send back the R_sd the simulation just
    /// computed from it.
    pub(super) fn publish_robot_sd(&mut self) {
        if let Some(r) = self.robot.sim.last() {
            let (r_sd, p_sd) = (r.r_sd, r.p_sd);
            self.net.publish_sd(&r_sd, &p_sd);
        }
    }

    /// Set geometry mode's inputs from the selected lane's last step: R_m and R_s, κ in the
    /// wrist frame (from q5 when the session takes κ from the joints), the method.
    pub fn sync_geometry_from_sim(&mut self) {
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
        if inputs != self.geometry.inputs {
            self.geometry.set_inputs(inputs);
        }
    }
}
