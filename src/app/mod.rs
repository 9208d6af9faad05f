//! The visualiser (feature `app`): eframe with the wgpu renderer, one code base for native
//! and wasm32.
//!
//! Layout follows eframe_template: the app state ([`IomApp`]) lives here, one file per view
//! or panel next to it, the pure model in [`model`], the reusable 3D renderer in
//! [`render3d`] and the orbit camera in [`camera`]. A later robot view reuses
//! `render3d` + `camera`; a session engine would own an [`model::Inputs`] stream and call
//! [`IomApp::set_inputs`]; plots and a network panel would be more side panels.

pub mod ball_view;
pub mod controls;
pub mod frames_view;
// --- plots/tuning (issue 5, PLOTS) ---
pub mod history;
pub mod plots;
pub mod tuning;
// --- end plots/tuning ---
pub mod lesson;
pub mod model;
#[cfg(feature = "ws-client")]
pub mod net;
pub mod readouts;
pub mod render;
// --- robot (issue 5, helper ROBOT) ---
pub mod robot_panel;
pub mod robot_view;
pub mod sim;
// --- end robot ---
#[cfg(target_arch = "wasm32")]
pub mod web;

use eframe::egui;
use transform_gizmo_egui::prelude::*;

use crate::geometry::{FopOptions, Method};
use crate::session;
use model::{Derived, Inputs, Settings};
use render::camera::OrbitCamera;
use render::gizmo;
use render::palette::{self, Emphasis};
// `robot_view` imports these by their paths before the render folder.
use render::scene as render3d;

/// Storage key of the persisted [`Settings`].
pub const STORAGE_KEY: &str = "iom-viz/settings";

/// Which frame the gizmo rotates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GizmoTarget {
    /// R_m.
    Master,
    /// R_s.
    Slave,
}

/// The app.
pub struct IomApp {
    /// What the user set.
    pub inputs: Inputs,
    /// Degenerate-margin thresholds.
    pub opts: FopOptions,
    /// Everything derived from `inputs` (recomputed every frame; it is cheap).
    pub derived: Derived,
    /// Show Lemma 1's construction in the ball view.
    pub lemma: bool,
    /// Lesson mode: the current step.
    pub lesson: Option<usize>,
    /// Camera of the ball view.
    pub ball_cam: OrbitCamera,
    /// Camera of the frames view.
    pub frames_cam: OrbitCamera,
    /// Frame the gizmo edits.
    pub gizmo_target: GizmoTarget,
    /// Problems found in URL parameters or stored settings, shown in the UI.
    pub messages: Vec<String>,
    /// `false` when no wgpu render state exists (3D views then say so instead of drawing).
    pub has_renderer: bool,
    /// Frames drawn so far.
    pub frames: u64,
    /// The network panel (rosbridge client; embedded server natively).
    #[cfg(feature = "ws-client")]
    pub net: net::NetPanel,
    // --- plots/tuning (issue 5, PLOTS) ---
    /// Recent step records of every lane (the simulation's sink).
    pub history: history::History,
    /// The live plots panel.
    pub plots: plots::PlotsPanel,
    /// The tuning panel (its `applied` tuning configures the session).
    pub tuning: tuning::TuningPanel,
    // --- end plots/tuning ---
    gizmo: Gizmo,
    last_theta: Option<f64>,
    // --- robot (issue 5) ---
    /// Robot mode: the simulated Teleop-Man, its view and panel.
    pub robot: robot_panel::RobotState,
    // --- end robot ---
}

impl Default for IomApp {
    fn default() -> Self {
        Self::with_inputs(Inputs::default())
    }
}

/// Default camera distance for the ball (radius π).
pub const BALL_CAM_DISTANCE: f32 = 13.5;
/// Default camera distance for the frames view.
pub const FRAMES_CAM_DISTANCE: f32 = 4.6;

impl IomApp {
    /// An app with the given inputs, no renderer installed yet.
    pub fn with_inputs(inputs: Inputs) -> Self {
        let opts = FopOptions::default();
        Self {
            derived: Derived::compute(&inputs, &opts, None),
            inputs,
            opts,
            lemma: false,
            lesson: None,
            ball_cam: OrbitCamera::new(BALL_CAM_DISTANCE),
            frames_cam: OrbitCamera::new(FRAMES_CAM_DISTANCE),
            gizmo_target: GizmoTarget::Master,
            messages: Vec::new(),
            has_renderer: false,
            frames: 0,
            #[cfg(feature = "ws-client")]
            net: net::NetPanel::default(),
            history: history::History::default(),
            plots: plots::PlotsPanel::default(),
            tuning: tuning::TuningPanel::default(),
            gizmo: Gizmo::default(),
            last_theta: None,
            // --- robot (issue 5) ---
            robot: robot_panel::RobotState::default(),
            // --- end robot ---
        }
    }

    /// Create from eframe: install the 3D renderer, restore stored settings, then apply
    /// URL parameters (web). Problems are kept in [`IomApp::messages`].
    pub fn new(cc: &eframe::CreationContext<'_>) -> Self {
        let mut app = Self::default();
        // The palette is chosen for a dark background (white Lemma 1 / boundary markers):
        // use the dark theme everywhere, also where the browser prefers light.
        cc.egui_ctx.set_theme(egui::Theme::Dark);
        if let Some(rs) = cc.wgpu_render_state.as_ref() {
            render::install(rs);
            app.has_renderer = true;
        }
        if let Some(json) = cc.storage.and_then(|s| s.get_string(STORAGE_KEY)) {
            match Settings::from_json(&json) {
                Ok((inp, lemma, lesson)) => {
                    app.inputs = inp;
                    app.lemma = lemma;
                    app.lesson = lesson.filter(|&s| s < lesson::STEPS.len());
                }
                Err(e) => app.messages.push(format!("{e} - using defaults")),
            }
        }
        // --- plots/tuning (issue 5, PLOTS) ---
        if let Some(json) = cc.storage.and_then(|s| s.get_string(tuning::STORAGE_KEY)) {
            app.tuning.restore(&json);
            app.messages
                .extend(app.tuning.messages.iter().map(|m| format!("Tuning: {m}")));
        }
        app.apply_tuning();
        // --- end plots/tuning ---
        #[cfg(target_arch = "wasm32")]
        if let Some(q) = web::query() {
            app.apply_query(&q);
        }
        app.recompute();
        app
    }

    /// Apply a URL query; errors are reported in the UI.
    pub fn apply_query(&mut self, q: &str) {
        // `ws=URL`: connect the rosbridge client at start (the web's live-pose entry).
        #[cfg(feature = "ws-client")]
        let q = &{
            let (ws, rest) = net::split_ws_param(q);
            if let Some(url) = ws {
                self.net.url = url;
                self.net.open = true;
                self.net.connect();
            }
            rest
        };
        // `robot=…`, `side=`, `speed=`: robot mode and a scripted run.
        let side = self.robot.side_by_side;
        let (q, robot_errs) = robot_panel::apply_robot_query(&mut self.robot, q);
        if self.robot.side_by_side != side {
            self.set_robot_lanes(self.robot.method, self.robot.side_by_side);
        }
        self.messages
            .extend(robot_errs.into_iter().map(|e| format!("URL: {e}")));
        // --- plots/tuning (issue 5, PLOTS) ---
        let q = &self.apply_panel_params(&q);
        // --- end plots/tuning ---
        let errs = model::apply_query(&mut self.inputs, q);
        self.messages
            .extend(errs.into_iter().map(|e| format!("URL: {e}")));
        self.recompute();
    }

    /// Replace the inputs (e.g. from a session engine) and recompute.
    pub fn set_inputs(&mut self, inputs: Inputs) {
        self.inputs = inputs;
        self.recompute();
    }

    /// Recompute everything derived from the inputs.
    pub fn recompute(&mut self) {
        self.derived = Derived::compute(&self.inputs, &self.opts, self.last_theta);
        self.last_theta = self.derived.out.theta_min;
    }

    /// The method.
    pub fn method(&self) -> Method {
        self.inputs.method
    }

    /// The persisted settings.
    pub fn settings(&self) -> Settings {
        Settings::from_inputs(&self.inputs, self.lemma, self.lesson)
    }

    fn emphasis(&self, ui: &egui::Ui) -> Emphasis {
        let bg = palette::view_background(ui);
        match self.lesson {
            Some(i) => Emphasis {
                highlight: Some(
                    lesson::STEPS[i.min(lesson::STEPS.len() - 1)]
                        .layers
                        .to_vec(),
                ),
                background: bg,
            },
            None => Emphasis::normal(bg),
        }
    }

    /// The whole UI.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        #[cfg(feature = "ws-client")]
        let live = self.net_frame(ui);
        // --- robot (issue 5) ---
        if self.robot.on {
            self.robot_frame(ui);
            // A live master pose arrived: send back the R_sd the simulation just computed
            // from it.
            #[cfg(feature = "ws-client")]
            if live && let Some(r) = self.robot.sim.last() {
                let (r_sd, p_sd) = (r.r_sd, r.p_sd);
                self.net.publish_sd(&r_sd, &p_sd);
            }
        }
        // --- end robot ---
        egui::Panel::top("iom_top").show_inside(ui, |ui| self.top_bar(ui));
        if self.lesson.is_some() {
            egui::Panel::bottom("iom_lesson").show_inside(ui, |ui| lesson::ui(self, ui));
        }
        self.plots_and_tuning(ui);
        egui::Panel::left("iom_inputs")
            .resizable(true)
            .default_size(250.0)
            .show_inside(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    // --- robot (issue 5) ---
                    if self.robot.on {
                        robot_panel::ui(self, ui);
                        return;
                    }
                    // --- end robot ---
                    controls::ui(self, ui)
                });
            });
        egui::Panel::right("iom_readouts")
            .resizable(true)
            .default_size(290.0)
            .show_inside(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| readouts::ui(self, ui));
            });
        egui::CentralPanel::default().show_inside(ui, |ui| {
            // --- robot (issue 5) ---
            if self.robot.on {
                self.robot_views(ui);
                return;
            }
            // --- end robot ---
            self.views(ui)
        });
        self.frames += 1;
    }

    /// Live master poses (client or embedded server) drive R_m; R_sd goes back out; the
    /// network panel sits at the bottom when open.
    #[cfg(feature = "ws-client")]
    /// Returns whether a master pose arrived. In robot mode it becomes the simulation's
    /// raw master reading (eq 30 applies) while the master is manual; a playing script
    /// keeps its own.
    fn net_frame(&mut self, ui: &mut egui::Ui) -> bool {
        let now = ui.input(|i| i.time);
        let got = self.net.poll(now);
        if let Some(m) = got {
            if self.robot.on {
                if self.robot.sim.drive() == sim::Drive::Manual {
                    self.robot.sim.set_master_raw(m.p, m.r);
                }
            } else {
                self.inputs.r_m = m.r;
                self.recompute();
                let (r_sd, p_sd) = (self.derived.out.r_sd, self.derived.out.p_sd);
                self.net.publish_sd(&r_sd, &p_sd);
            }
        }
        if self.net.active() {
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_millis(16));
        }
        if self.net.open {
            let method = self.inputs.method;
            egui::Panel::bottom("iom_net").show_inside(ui, |ui| self.net.ui(ui, method, now));
        }
        got.is_some()
    }

    // --- plots/tuning (issue 5, PLOTS) ---
    /// Take `plots=1` (open the plots), `plots=demo` (open them with the demo run) and
    /// `tuning=1` out of a URL query; returns the rest. Other values are reported.
    pub fn apply_panel_params(&mut self, query: &str) -> String {
        let query = query.strip_prefix('?').unwrap_or(query);
        let mut rest = Vec::new();
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            match pair.split_once('=') {
                Some(("plots", v)) => match v {
                    "1" => self.plots.open = true,
                    "demo" => {
                        self.plots.open = true;
                        if let Err(e) = self.demo_history() {
                            self.messages.push(format!("Demo run: {e}"));
                        }
                    }
                    _ => self
                        .messages
                        .push(format!("URL: plots={v}: expected 1 or demo")),
                },
                Some(("tuning", "1")) => self.tuning.open = true,
                Some(("tuning", v)) => self.messages.push(format!("URL: tuning={v}: expected 1")),
                _ => rest.push(pair),
            }
        }
        rest.join("&")
    }

    /// The plots bottom panel and the tuning window, when open.
    fn plots_and_tuning(&mut self, ui: &mut egui::Ui) {
        if self.tuning.open {
            let mut open = true;
            egui::Window::new("Tuning")
                .open(&mut open)
                .default_width(360.0)
                .vscroll(true)
                .show(ui.ctx(), |ui| self.tuning.ui(ui));
            self.tuning.open = open;
        }
        // The applied tuning changed (edit, preset, import, restore): the simulation's owner
        // reconfigures here too (`set_config(t.session_config(), &t.methods())`).
        if self.tuning.take_changed() {
            self.apply_tuning();
        }
        if self.plots.open {
            let mut action = plots::PlotsAction::default();
            egui::Panel::bottom("iom_plots")
                .resizable(true)
                .default_size(340.0)
                .min_size(160.0)
                .show_inside(ui, |ui| action = self.plots.ui(ui, &self.history));
            if action.demo
                && let Err(e) = self.demo_history()
            {
                self.messages.push(format!("Demo run: {e}"));
            }
        }
    }

    /// Follow the applied tuning where this half of the app uses it (the history's lanes,
    /// the margin plot's threshold). The simulation is reconfigured by its owner from
    /// `self.tuning.applied.session_config()` and `.methods()`.
    pub fn apply_tuning(&mut self) {
        let t = self.tuning.applied.clone();
        let methods = t.methods();
        // The tuning's lanes are the simulation's lanes (one source of truth); the robot
        // panel's method and side-by-side controls edit them through `set_robot_lanes`.
        if let Some(&first) = methods.first() {
            if !methods.contains(&self.robot.method) {
                self.robot.method = first;
            }
            self.robot.side_by_side = methods.len() > 1;
            if let Err(e) = self.robot.sim.set_config(t.session_config(), &methods) {
                self.messages.push(format!("Tuning: {e}"));
            }
            if let Some(i) = methods.iter().position(|m| *m == self.robot.method) {
                self.robot.sim.select(i);
            }
        }
        self.history.set_methods(self.robot.sim.methods());
        self.plots.warn_below = t.fop.warn_below;
    }

    /// Robot mode's method picker: `method` alone, or with `side_by_side` IOM, DMM and
    /// EPDM (plus `method` if it is none of them) — written into the tuning's lanes, which
    /// configure the simulation.
    pub fn set_robot_lanes(&mut self, method: Method, side_by_side: bool) {
        let mut t = self.tuning.applied.clone();
        let mut lanes = tuning::Lanes {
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
        self.tuning.set_tuning(t);
        if self.tuning.take_changed() {
            self.apply_tuning();
        }
    }

    /// Fill the history from the free-motion script (Figs. 6/7) run with the applied
    /// tuning: data for the plots until a live simulation feeds them.
    pub fn demo_history(&mut self) -> Result<usize, session::SessionError> {
        let t = &self.tuning.applied;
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
    // --- end plots/tuning ---

    fn top_bar(&mut self, ui: &mut egui::Ui) {
        ui.horizontal_wrapped(|ui| {
            ui.heading("iom-viz");
            ui.label("Incomplete Orientation Mapping, Li et al. RA-L 2020");
            ui.separator();
            // --- robot (issue 5) ---
            ui.selectable_value(&mut self.robot.on, false, "Geometry")
                .on_hover_text("the first version: R_m, R_s and κ set by hand");
            ui.selectable_value(&mut self.robot.on, true, "Robot")
                .on_hover_text("drive the simulated Teleop-Man; the geometry views follow it");
            ui.separator();
            // --- end robot ---
            let mut on = self.lesson.is_some();
            if ui.toggle_value(&mut on, "Lesson mode").changed() {
                self.lesson = on.then_some(0);
                if on {
                    lesson::apply_step(self);
                }
            }
            ui.checkbox(&mut self.lemma, "Lemma 1 construction");
            // --- plots/tuning (issue 5, PLOTS) ---
            ui.toggle_value(&mut self.plots.open, "Plots")
                .on_hover_text("live error, κ and θ_min plots (Figs. 6, 7, 9); CSV export");
            ui.toggle_value(&mut self.tuning.open, "Tuning")
                .on_hover_text("controller, mapping, κ source, bias compensation; presets");
            // --- end plots/tuning ---
            #[cfg(feature = "ws-client")]
            ui.toggle_value(&mut self.net.open, "Network")
                .on_hover_text(
                    "live master poses over rosbridge (client; embedded server natively)",
                );
            if ui
                .button("Share link")
                .on_hover_text("copy a URL that restores R_m, R_s, κ and the method")
                .clicked()
            {
                let q = model::to_query(&self.inputs);
                #[cfg(target_arch = "wasm32")]
                let url = web::share_url(&q);
                #[cfg(not(target_arch = "wasm32"))]
                let url = format!("?{q}");
                ui.ctx().copy_text(url);
            }
            if ui.button("Reset inputs").clicked() {
                self.last_theta = None;
                self.set_inputs(Inputs::default());
            }
        });
        if !self.messages.is_empty() {
            let mut clear = false;
            egui::Frame::new()
                .fill(palette::MESSAGE_FILL)
                .inner_margin(6.0)
                .corner_radius(4.0)
                .show(ui, |ui| {
                    for m in &self.messages {
                        ui.colored_label(palette::MESSAGE_TEXT, format!("⚠ {m}"));
                    }
                    clear = ui.small_button("Dismiss").clicked();
                });
            if clear {
                self.messages.clear();
            }
        }
    }

    fn views(&mut self, ui: &mut egui::Ui) {
        let avail = ui.available_rect_before_wrap();
        let side_by_side = avail.width() >= avail.height() * 0.9;
        let (a, b) = if side_by_side {
            let mid = avail.center().x;
            (
                egui::Rect::from_min_max(avail.min, egui::pos2(mid - 3.0, avail.max.y)),
                egui::Rect::from_min_max(egui::pos2(mid + 3.0, avail.min.y), avail.max),
            )
        } else {
            let mid = avail.center().y;
            (
                egui::Rect::from_min_max(avail.min, egui::pos2(avail.max.x, mid - 3.0)),
                egui::Rect::from_min_max(egui::pos2(avail.min.x, mid + 3.0), avail.max),
            )
        };
        self.ball_view_in(ui, a);
        self.frames_view_in(ui, b);
        ui.advance_cursor_after_rect(avail);
    }

    /// The ball view alone, filling the available space (tests, embedding).
    pub fn ball_view_ui(&mut self, ui: &mut egui::Ui) {
        let r = ui.available_rect_before_wrap();
        self.ball_view_in(ui, r);
        ui.advance_cursor_after_rect(r);
    }

    /// The frames view alone, filling the available space.
    pub fn frames_view_ui(&mut self, ui: &mut egui::Ui) {
        let r = ui.available_rect_before_wrap();
        self.frames_view_in(ui, r);
        ui.advance_cursor_after_rect(r);
    }

    fn ball_view_in(&mut self, ui: &mut egui::Ui, rect: egui::Rect) {
        let e = self.emphasis(ui);
        let title = if self.lemma {
            "Angle-axis ball of R_m^TR_s (Lemma 1)"
        } else {
            "Angle-axis ball B_π"
        };
        let ball = ball_view::build(&self.derived, self.lemma, &e);
        self.view_panel(ui, rect, "ball", title, ball, true, &e);
    }

    fn frames_view_in(&mut self, ui: &mut egui::Ui, rect: egui::Rect) {
        let e = self.emphasis(ui);
        let frames = frames_view::build(&self.inputs, &self.derived, &e);
        self.view_panel(ui, rect, "frames", "Frames", frames, false, &e);
    }

    #[allow(clippy::too_many_arguments)]
    fn view_panel(
        &mut self,
        ui: &mut egui::Ui,
        rect: egui::Rect,
        id: &str,
        title: &str,
        scene: render::Scene3d,
        is_ball: bool,
        e: &Emphasis,
    ) {
        let header_h = 24.0;
        let header = egui::Rect::from_min_size(rect.min, egui::vec2(rect.width(), header_h));
        let view = egui::Rect::from_min_max(rect.min + egui::vec2(0.0, header_h), rect.max);
        let mut reset = false;
        ui.scope_builder(egui::UiBuilder::new().max_rect(header), |ui| {
            ui.horizontal(|ui| {
                ui.strong(title);
                reset = ui.small_button("Reset camera").clicked();
            });
        });
        let cam = if is_ball {
            &mut self.ball_cam
        } else {
            &mut self.frames_cam
        };
        if reset {
            *cam = OrbitCamera::new(if is_ball {
                BALL_CAM_DISTANCE
            } else {
                FRAMES_CAM_DISTANCE
            });
        }
        let resp = ui.interact(view, ui.id().with(id), egui::Sense::click_and_drag());
        let gizmo_active = !is_ball && self.gizmo.is_focused();
        if !gizmo_active {
            cam.handle(ui, &resp);
        }
        if resp.double_clicked() {
            *cam = OrbitCamera::new(if is_ball {
                BALL_CAM_DISTANCE
            } else {
                FRAMES_CAM_DISTANCE
            });
        }
        let cam = *cam;
        if !self.has_renderer {
            render::no_renderer_notice(ui, view);
            return;
        }
        render::show(
            ui,
            view,
            egui::Id::new(("iom_view", id)),
            &cam,
            scene,
            e.background,
        );
        // In robot mode R_m comes from the simulation: the frames view only shows it.
        if !is_ball && !self.robot.on {
            self.gizmo_ui(ui, view, &cam);
        }
    }

    fn gizmo_ui(&mut self, ui: &mut egui::Ui, view: egui::Rect, cam: &OrbitCamera) {
        let aspect = view.width() / view.height().max(1.0);
        self.gizmo.update_config(GizmoConfig {
            view_matrix: gizmo::to_mint(cam.view_from_world()),
            projection_matrix: gizmo::to_mint(cam.clip_from_view(aspect)),
            viewport: view,
            modes: GizmoMode::all_rotate(),
            orientation: GizmoOrientation::Global,
            ..Default::default()
        });
        let r = match self.gizmo_target {
            GizmoTarget::Master => self.inputs.r_m,
            GizmoTarget::Slave => self.inputs.r_s,
        };
        let t = gizmo::transform(&nalgebra::Vector3::zeros(), &r);
        let sub = ui.new_child(egui::UiBuilder::new().max_rect(view));
        if let Some((_, out)) = self.gizmo.interact(&sub, &[t])
            && let Some((_, nr)) = out.first().and_then(gizmo::pose)
        {
            match self.gizmo_target {
                GizmoTarget::Master => self.inputs.r_m = nr,
                GizmoTarget::Slave => self.inputs.r_s = nr,
            }
            self.recompute();
        }
    }
}

impl eframe::App for IomApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        IomApp::ui(self, ui);
        #[cfg(target_arch = "wasm32")]
        if self.frames == 2 {
            web::signal_ready(self.inputs.method.name());
        }
        #[cfg(target_arch = "wasm32")]
        if self.robot.on && self.frames.is_multiple_of(10) {
            let sim = &self.robot.sim;
            web::signal_sim(
                robot_panel::drive_query_name(sim.drive()),
                sim.time(),
                sim.script().map_or(0.0, |s| s.duration()),
                sim.steps(),
                sim.methods().len(),
                self.frames,
            );
        }
        // Every 10th frame is plenty for a test hook and keeps DOM writes off the hot path.
        #[cfg(all(target_arch = "wasm32", feature = "ws-client"))]
        if self.net.state != net::ClientState::Off && self.frames.is_multiple_of(10) {
            web::signal_live(
                self.net.state.name(),
                self.net.live.count,
                crate::geometry::so3::rot_to_wxyz(&self.inputs.r_m),
            );
        }
    }

    fn save(&mut self, storage: &mut dyn eframe::Storage) {
        storage.set_string(STORAGE_KEY, self.settings().to_json());
        storage.set_string(tuning::STORAGE_KEY, self.tuning.to_storage_json());
    }
}

/// Open the app natively (`cargo run --release` with no subcommand).
#[cfg(not(target_arch = "wasm32"))]
pub fn run_native() -> Result<(), String> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_inner_size([1280.0, 800.0])
            .with_min_inner_size([800.0, 500.0])
            .with_title("iom-viz"),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    eframe::run_native(
        "iom-viz",
        options,
        Box::new(|cc| Ok(Box::new(IomApp::new(cc)))),
    )
    .map_err(|e| e.to_string())
}
