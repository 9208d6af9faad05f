//! The tuning panel: everything that configures the simulated session (controller gains
//! and limits, the mapping methods side by side and their options, where κ comes from,
//! the bias-compensation base rotation of eq 30, feed-forward) as one serde [`Tuning`],
//! validated before use, with built-in and user presets kept in eframe's storage (a file
//! natively, localStorage on the web).
//!
//! The panel edits a working copy; only a copy that passes [`Tuning::validate`] becomes
//! [`TuningPanel::applied`], and [`TuningPanel::take_changed`] tells the app when to
//! rebuild the session (`sim.set_config(t.session_config(), &t.methods())`).

use std::collections::BTreeMap;
use std::f64::consts::PI;

use eframe::egui;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::geometry::{Axis, EpdmAxis, FopOptions, Method, so3};
use crate::robot::{ControllerConfig, Joints, TeleopMan};
use crate::session::{KappaMode, SessionConfig};

/// Storage key of the tuning state (current tuning and user presets).
pub const STORAGE_KEY: &str = "iom-viz/tuning";

/// Where the mapping's κ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "source")]
pub enum KappaChoice {
    /// κ of the slave's current q5 (eq 27).
    FromJoints,
    /// A fixed wrist-frame axis (normalised when used), as Section VI-B's κ = x.
    Fixed {
        /// The direction (any non-zero length).
        axis: [f64; 3],
    },
}

/// Which methods run side by side (each with its own simulated slave).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lanes {
    /// Direct mapping (Section VI-B).
    pub dmm: bool,
    /// EPDM (eq 32) with [`Tuning::epdm_axis`].
    pub epdm: bool,
    /// IOM, swing–twist closed form (eq 28–29).
    pub iom: bool,
    /// IOM through Lemma 1, literally.
    pub iom_paper: bool,
}

impl Default for Lanes {
    fn default() -> Self {
        Self {
            dmm: false,
            epdm: false,
            iom: true,
            iom_paper: false,
        }
    }
}

/// Everything the tuning panel sets. Angles in rad, times in s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tuning {
    /// Controller gains, damping and period.
    pub controller: ControllerConfig,
    /// Joint speed limits q̇_max, rad/s (the slave's other limits are the model's).
    pub speed_limits: [f64; 5],
    /// Methods run side by side.
    pub lanes: Lanes,
    /// The predefined axis of EPDM.
    pub epdm_axis: EpdmAxis,
    /// Degenerate thresholds of IOM's foot of perpendicular.
    pub fop: FopOptions,
    /// Where κ comes from.
    pub kappa: KappaChoice,
    /// ᵒR_m of eq 30 (the master's base frame in the operator's) as a rotation vector.
    pub o_r_m: [f64; 3],
    /// Feed the target's velocity forward to the controller.
    pub feedforward: bool,
}

impl Default for Tuning {
    /// The session's defaults: IOM alone, κ from the joints.
    fn default() -> Self {
        let s = SessionConfig::default();
        let qd = s.model.qd_max;
        Self {
            controller: s.controller,
            speed_limits: [qd[0], qd[1], qd[2], qd[3], qd[4]],
            lanes: Lanes::default(),
            epdm_axis: EpdmAxis::X,
            fop: s.fop,
            kappa: KappaChoice::FromJoints,
            o_r_m: [0.0; 3],
            feedforward: s.feedforward,
        }
    }
}

/// Why a [`Tuning`] was refused (the message names the field and the rule).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {rule}")]
pub struct TuningError {
    /// The field, as the panel labels it.
    pub field: &'static str,
    /// What is wrong.
    pub rule: String,
}

fn err(field: &'static str, rule: impl Into<String>) -> TuningError {
    TuningError {
        field,
        rule: rule.into(),
    }
}

fn finite(field: &'static str, v: f64) -> Result<f64, TuningError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(err(field, format!("must be a finite number (got {v})")))
    }
}

impl Tuning {
    /// The methods of the lanes, in the row order of Fig. 9 (DMM, EPDM, IOM), then IOM
    /// (Lemma 1).
    pub fn methods(&self) -> Vec<Method> {
        let l = &self.lanes;
        [
            (l.dmm, Method::Dmm),
            (l.epdm, Method::Epdm(self.epdm_axis)),
            (l.iom, Method::Iom),
            (l.iom_paper, Method::IomPaper),
        ]
        .into_iter()
        .filter_map(|(on, m)| on.then_some(m))
        .collect()
    }

    /// Check every field; the first problem found is returned.
    pub fn validate(&self) -> Result<(), TuningError> {
        let c = &self.controller;
        let dt = finite("dt", c.dt)?;
        if !(dt > 0.0 && dt <= 0.1) {
            return Err(err("dt", format!("must be in (0, 0.1] s (got {dt})")));
        }
        for (field, k) in [("K_p", c.k_position), ("K_o", c.k_orientation)] {
            let k = finite(field, k)?;
            if k < 0.0 {
                return Err(err(field, format!("must be >= 0 (got {k})")));
            }
            // Explicit Euler on e' = -K e is stable only for K dt < 2.
            if k * dt >= 2.0 {
                return Err(err(
                    field,
                    format!("K dt = {:.3} >= 2: the discrete loop is unstable", k * dt),
                ));
            }
        }
        for (field, v) in [
            ("manipulability threshold", c.manipulability_threshold),
            ("damping max", c.damping_max),
            ("damping (orientation)", c.damping_orientation),
        ] {
            if finite(field, v)? < 0.0 {
                return Err(err(field, format!("must be >= 0 (got {v})")));
            }
        }
        for v in self.speed_limits {
            if finite("speed limit", v)? <= 0.0 {
                return Err(err("speed limit", format!("must be > 0 rad/s (got {v})")));
            }
        }
        if self.methods().is_empty() {
            return Err(err("methods", "choose at least one method"));
        }
        let (d, w) = (
            finite("degenerate below", self.fop.degenerate_below)?,
            finite("warn below", self.fop.warn_below)?,
        );
        if !(0.0..PI).contains(&d) {
            return Err(err(
                "degenerate below",
                format!("must be in [0, π) (got {d})"),
            ));
        }
        if !(d..=PI).contains(&w) {
            return Err(err(
                "warn below",
                format!("must be in [degenerate below, π] (got {w})"),
            ));
        }
        if let KappaChoice::Fixed { axis } = self.kappa {
            so3::axis_from("fixed κ", axis).map_err(|e| err("fixed κ", e.to_string()))?;
        }
        for v in self.o_r_m {
            finite("oR_m", v)?;
        }
        Ok(())
    }

    /// The session configuration. Meant for a tuning that passed [`Tuning::validate`]
    /// (the panel only publishes those); a zero fixed κ falls back to x.
    pub fn session_config(&self) -> SessionConfig {
        let model = TeleopMan {
            qd_max: Joints::from(self.speed_limits),
            ..TeleopMan::default()
        };
        let kappa = match self.kappa {
            KappaChoice::FromJoints => KappaMode::FromJoints,
            KappaChoice::Fixed { axis } => KappaMode::Fixed(
                so3::axis_from("fixed κ", axis)
                    .unwrap_or_else(|_| Axis::new_unchecked(Vector3::x())),
            ),
        };
        SessionConfig {
            model,
            controller: self.controller,
            fop: self.fop,
            kappa,
            o_r_m: so3::exp(&Vector3::from(self.o_r_m)),
            feedforward: self.feedforward,
        }
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Parse and validate JSON (missing fields take their defaults; unknown fields are
    /// refused, so a typo is not silently ignored).
    pub fn from_json(json: &str) -> Result<Self, String> {
        let t: Tuning = serde_json::from_str(json).map_err(|e| format!("tuning JSON: {e}"))?;
        t.validate().map_err(|e| format!("tuning: {e}"))?;
        Ok(t)
    }
}

/// The built-in presets, by name.
pub fn builtin_presets() -> Vec<(&'static str, Tuning)> {
    let d = Tuning::default();
    let kappa_x = KappaChoice::Fixed {
        axis: [1.0, 0.0, 0.0],
    };
    vec![
        ("paper defaults", d.clone()),
        (
            "fig6/7: DMM vs IOM, κ = x",
            Tuning {
                lanes: Lanes {
                    dmm: true,
                    iom: true,
                    ..Lanes::default()
                },
                kappa: kappa_x,
                ..d.clone()
            },
        ),
        (
            "fig9: DMM, EPDM-x, IOM",
            Tuning {
                lanes: Lanes {
                    dmm: true,
                    epdm: true,
                    iom: true,
                    iom_paper: false,
                },
                ..d.clone()
            },
        ),
        (
            "soft gains (K = 10/s)",
            Tuning {
                controller: ControllerConfig {
                    k_position: 10.0,
                    k_orientation: 10.0,
                    ..d.controller
                },
                ..d
            },
        ),
    ]
}

/// What is kept in storage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Stored {
    current: serde_json::Value,
    #[serde(default)]
    user: BTreeMap<String, serde_json::Value>,
}

/// The tuning panel's state.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TuningPanel {
    /// Panel shown.
    pub open: bool,
    /// The working copy the widgets edit.
    pub tuning: Tuning,
    /// The last valid tuning (what the session should run with).
    pub applied: Tuning,
    /// User presets by name.
    pub user: BTreeMap<String, Tuning>,
    /// Name field for saving a preset.
    pub preset_name: String,
    /// Import/export JSON text.
    pub json: String,
    /// Why the working copy is not applied, if it is not.
    pub error: Option<String>,
    /// Last storage/preset message (load problems, saved, ...).
    pub messages: Vec<String>,
    changed: bool,
}

impl TuningPanel {
    /// `true` once after [`TuningPanel::applied`] changed.
    pub fn take_changed(&mut self) -> bool {
        std::mem::take(&mut self.changed)
    }

    /// Set the working copy; it is applied if valid (else the error is kept and shown).
    pub fn set_tuning(&mut self, t: Tuning) {
        self.tuning = t;
        self.sync();
    }

    /// Apply the working copy if it differs from the applied one and is valid.
    fn sync(&mut self) {
        if self.tuning == self.applied {
            self.error = None;
            return;
        }
        match self.tuning.validate() {
            Ok(()) => {
                self.applied = self.tuning.clone();
                self.error = None;
                self.changed = true;
            }
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// Save the working copy as a user preset (it must be valid and the name non-empty;
    /// the names of built-in presets are taken).
    pub fn save_preset(&mut self, name: &str) -> Result<(), String> {
        let name = name.trim();
        if name.is_empty() {
            return Err("preset name is empty".into());
        }
        if builtin_presets().iter().any(|(n, _)| *n == name) {
            return Err(format!("\"{name}\" is a built-in preset"));
        }
        self.tuning.validate().map_err(|e| e.to_string())?;
        self.user.insert(name.to_string(), self.tuning.clone());
        Ok(())
    }

    /// Load a preset (user presets first, then built-in).
    pub fn load_preset(&mut self, name: &str) -> Result<(), String> {
        let t = self
            .user
            .get(name)
            .cloned()
            .or_else(|| {
                builtin_presets()
                    .into_iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, t)| t)
            })
            .ok_or_else(|| format!("no preset \"{name}\""))?;
        self.set_tuning(t);
        Ok(())
    }

    /// Delete a user preset.
    pub fn delete_preset(&mut self, name: &str) -> bool {
        self.user.remove(name).is_some()
    }

    /// The state to keep between sessions (the applied tuning and the user presets).
    pub fn to_storage_json(&self) -> String {
        let value = |t: &Tuning| serde_json::to_value(t).unwrap_or_default();
        let s = Stored {
            current: value(&self.applied),
            user: self
                .user
                .iter()
                .map(|(k, t)| (k.clone(), value(t)))
                .collect(),
        };
        serde_json::to_string(&s).unwrap_or_default()
    }

    /// Restore from [`TuningPanel::to_storage_json`]. Never fails: a corrupt store, a
    /// corrupt or invalid current tuning (→ defaults) or user preset (→ dropped) is
    /// reported in [`TuningPanel::messages`].
    pub fn restore(&mut self, json: &str) {
        let stored: Stored = match serde_json::from_str(json) {
            Ok(s) => s,
            Err(e) => {
                self.messages.push(format!(
                    "stored tuning unreadable ({e}) - using the defaults"
                ));
                return;
            }
        };
        let parse = |v: serde_json::Value| -> Result<Tuning, String> {
            let t: Tuning = serde_json::from_value(v).map_err(|e| e.to_string())?;
            t.validate().map_err(|e| e.to_string())?;
            Ok(t)
        };
        match parse(stored.current) {
            Ok(t) => {
                self.tuning = t.clone();
                self.applied = t;
                self.changed = true;
            }
            Err(e) => self
                .messages
                .push(format!("stored tuning refused ({e}) - using the defaults")),
        }
        for (name, v) in stored.user {
            match parse(v) {
                Ok(t) => {
                    self.user.insert(name, t);
                }
                Err(e) => self
                    .messages
                    .push(format!("stored preset \"{name}\" dropped: {e}")),
            }
        }
    }

    /// The panel.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        self.presets_ui(ui);
        ui.separator();
        let mut t = self.tuning.clone();
        edit_ui(ui, &mut t);
        if t != self.tuning {
            self.set_tuning(t);
        }
        if let Some(e) = &self.error {
            ui.colored_label(ui.visuals().error_fg_color, format!("Not applied: {e}"));
        }
        ui.separator();
        self.json_ui(ui);
    }

    fn presets_ui(&mut self, ui: &mut egui::Ui) {
        ui.strong("Presets");
        let mut load = None;
        let mut delete = None;
        ui.horizontal_wrapped(|ui| {
            for (name, _) in builtin_presets() {
                if ui.button(name).on_hover_text("built-in preset").clicked() {
                    load = Some(name.to_string());
                }
            }
        });
        if !self.user.is_empty() {
            egui::Grid::new("tuning_user_presets").show(ui, |ui| {
                for name in self.user.keys() {
                    ui.label(name);
                    if ui.small_button("Load").clicked() {
                        load = Some(name.clone());
                    }
                    if ui.small_button("Delete").clicked() {
                        delete = Some(name.clone());
                    }
                    ui.end_row();
                }
            });
        }
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.preset_name)
                    .hint_text("preset name")
                    .desired_width(130.0),
            );
            if ui.button("Save preset").clicked() {
                let name = self.preset_name.clone();
                self.messages.clear();
                match self.save_preset(&name) {
                    Ok(()) => self.messages.push(format!("saved \"{}\"", name.trim())),
                    Err(e) => self.messages.push(e),
                }
            }
        });
        if let Some(name) = load
            && let Err(e) = self.load_preset(&name)
        {
            self.messages.push(e);
        }
        if let Some(name) = delete {
            self.delete_preset(&name);
        }
        if !self.messages.is_empty() {
            for m in &self.messages {
                ui.colored_label(ui.visuals().warn_fg_color, m);
            }
            if ui.small_button("Clear messages").clicked() {
                self.messages.clear();
            }
        }
    }

    fn json_ui(&mut self, ui: &mut egui::Ui) {
        ui.collapsing("JSON import / export", |ui| {
            ui.horizontal(|ui| {
                if ui.button("Export").clicked() {
                    self.json = self.tuning.to_json();
                    ui.ctx().copy_text(self.json.clone());
                }
                if ui.button("Import").clicked() {
                    match Tuning::from_json(&self.json) {
                        Ok(t) => self.set_tuning(t),
                        Err(e) => self.messages.push(e),
                    }
                }
            });
            ui.add(
                egui::TextEdit::multiline(&mut self.json)
                    .code_editor()
                    .desired_rows(6)
                    .desired_width(f32::INFINITY),
            );
        });
    }
}

fn slider<'a>(
    v: &'a mut f64,
    range: std::ops::RangeInclusive<f64>,
    text: &str,
) -> egui::Slider<'a> {
    egui::Slider::new(v, range)
        .text(text)
        // Only the user's edits are clamped: a preset outside the range stays as it is.
        .clamping(egui::SliderClamping::Edits)
}

/// The widgets of one [`Tuning`] (edits `t` in place).
pub fn edit_ui(ui: &mut egui::Ui, t: &mut Tuning) {
    ui.strong("Controller");
    let c = &mut t.controller;
    ui.add(slider(&mut c.dt, 1e-4..=1e-2, "dt [s]").logarithmic(true))
        .on_hover_text("control period (1 kHz = 0.001 s)");
    ui.add(slider(&mut c.k_position, 0.0..=500.0, "K_p [1/s]"))
        .on_hover_text("position gain; stability needs K_p dt < 2");
    ui.add(slider(&mut c.k_orientation, 0.0..=500.0, "K_o [1/s]"))
        .on_hover_text("orientation gain; stability needs K_o dt < 2");
    ui.add(
        slider(
            &mut c.manipulability_threshold,
            1e-5..=0.1,
            "manipulability threshold [m^3]",
        )
        .logarithmic(true),
    )
    .on_hover_text("layer 1 is damped below this sqrt(det(J_p J_p^T))");
    ui.add(slider(&mut c.damping_max, 0.0..=0.2, "damping max [m]"))
        .on_hover_text("largest layer-1 damping, at zero manipulability");
    ui.add(
        slider(
            &mut c.damping_orientation,
            1e-6..=0.1,
            "damping (orientation)",
        )
        .logarithmic(true),
    )
    .on_hover_text("constant damping of layer 2");
    ui.checkbox(&mut t.feedforward, "feed-forward of the target velocity");
    egui::CollapsingHeader::new("Joint speed limits [rad/s]")
        .id_salt("tuning_speed_limits")
        .show(ui, |ui| {
            for (i, v) in t.speed_limits.iter_mut().enumerate() {
                ui.add(slider(v, 0.1..=10.0, &format!("q{} speed", i + 1)));
            }
        });

    ui.separator();
    ui.strong("Mapping");
    ui.horizontal_wrapped(|ui| {
        ui.label("side by side:");
        ui.checkbox(&mut t.lanes.dmm, "DMM");
        ui.checkbox(&mut t.lanes.epdm, "EPDM");
        ui.checkbox(&mut t.lanes.iom, "IOM");
        ui.checkbox(&mut t.lanes.iom_paper, "IOM (Lemma 1)");
    });
    ui.horizontal(|ui| {
        ui.label("EPDM axis");
        for (a, n) in [(EpdmAxis::X, "x"), (EpdmAxis::Y, "y"), (EpdmAxis::Z, "z")] {
            ui.radio_value(&mut t.epdm_axis, a, n);
        }
    });
    ui.add(
        slider(
            &mut t.fop.degenerate_below,
            1e-9..=0.1,
            "degenerate below [rad]",
        )
        .logarithmic(true),
    )
    .on_hover_text("margin pi - d_min under which theta_min is undetermined");
    ui.add(slider(&mut t.fop.warn_below, 1e-4..=1.0, "warn below [rad]").logarithmic(true))
        .on_hover_text("margin under which the case is reported near-degenerate");

    ui.separator();
    ui.strong("κ source");
    let mut fixed = matches!(t.kappa, KappaChoice::Fixed { .. });
    ui.horizontal(|ui| {
        ui.radio_value(&mut fixed, false, "from q5 (eq 27)");
        ui.radio_value(&mut fixed, true, "fixed wrist axis");
    });
    match (&mut t.kappa, fixed) {
        (KappaChoice::FromJoints, true) => {
            t.kappa = KappaChoice::Fixed {
                axis: [1.0, 0.0, 0.0],
            }
        }
        (KappaChoice::Fixed { .. }, false) => t.kappa = KappaChoice::FromJoints,
        (KappaChoice::Fixed { axis }, true) => {
            ui.horizontal(|ui| {
                for (v, n) in axis.iter_mut().zip(["x", "y", "z"]) {
                    ui.label(n);
                    ui.add(egui::DragValue::new(v).speed(0.01).range(-1.0..=1.0));
                }
            });
        }
        _ => {}
    }

    ui.separator();
    ui.strong("Bias compensation (eq 30)");
    ui.horizontal(|ui| {
        ui.label("oR_m rotation vector [rad]");
    });
    ui.horizontal(|ui| {
        for (v, n) in t.o_r_m.iter_mut().zip(["x", "y", "z"]) {
            ui.label(n);
            ui.add(egui::DragValue::new(v).speed(0.01).range(-PI..=PI));
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_round_trip_and_session_config_fields() {
        for (name, t) in builtin_presets() {
            t.validate().unwrap_or_else(|e| panic!("{name}: {e}"));
            let back = Tuning::from_json(&t.to_json()).unwrap();
            assert_eq!(back, t, "{name}");
        }
        let t = Tuning {
            controller: ControllerConfig {
                dt: 2e-3,
                k_position: 30.0,
                k_orientation: 40.0,
                manipulability_threshold: 0.02,
                damping_max: 0.1,
                damping_orientation: 1e-4,
            },
            speed_limits: [1.0, 1.5, 2.0, 2.5, 3.5],
            lanes: Lanes {
                dmm: true,
                epdm: true,
                iom: true,
                iom_paper: true,
            },
            epdm_axis: EpdmAxis::Z,
            fop: FopOptions {
                degenerate_below: 1e-5,
                warn_below: 0.1,
            },
            kappa: KappaChoice::Fixed {
                axis: [0.0, 2.0, 0.0],
            },
            o_r_m: [0.1, -0.2, 0.3],
            feedforward: false,
        };
        assert_eq!(Tuning::from_json(&t.to_json()).unwrap(), t);
        let c = t.session_config();
        assert_eq!(c.controller, t.controller);
        assert_eq!(c.model.qd_max, Joints::from(t.speed_limits));
        assert_eq!(c.model.q_min, TeleopMan::default().q_min);
        assert_eq!(c.fop, t.fop);
        assert!(!c.feedforward);
        match c.kappa {
            KappaMode::Fixed(k) => assert!((k.into_inner() - Vector3::y()).norm() < 1e-15),
            k => panic!("{k:?}"),
        }
        let w = so3::log(&c.o_r_m);
        assert!((w - Vector3::new(0.1, -0.2, 0.3)).norm() < 1e-12);
        assert_eq!(
            t.methods(),
            vec![
                Method::Dmm,
                Method::Epdm(EpdmAxis::Z),
                Method::Iom,
                Method::IomPaper
            ]
        );
        // The defaults are the session's defaults.
        let d = Tuning::default().session_config();
        assert_eq!(d, SessionConfig::default());
        assert_eq!(Tuning::default().methods(), vec![Method::Iom]);
        // A sparse JSON takes the defaults for what it leaves out.
        let s = Tuning::from_json(r#"{"feedforward": false}"#).unwrap();
        assert_eq!(s.controller, ControllerConfig::default());
        assert!(!s.feedforward);
    }

    #[test]
    fn bad_values_are_refused_with_the_field_named() {
        let bad = |f: fn(&mut Tuning), field: &str| {
            let mut t = Tuning::default();
            f(&mut t);
            let e = t.validate().expect_err(field);
            assert_eq!(e.field, field, "{e}");
            let msg = Tuning::from_json(&t.to_json()).expect_err(field);
            assert!(msg.contains(field), "{msg}");
        };
        bad(|t| t.controller.dt = 0.0, "dt");
        bad(|t| t.controller.dt = -1e-3, "dt");
        bad(|t| t.controller.k_position = -1.0, "K_p");
        bad(|t| t.controller.k_orientation = 2500.0, "K_o");
        bad(|t| t.controller.damping_max = -0.1, "damping max");
        bad(|t| t.speed_limits[3] = 0.0, "speed limit");
        bad(|t| t.lanes.iom = false, "methods");
        bad(|t| t.fop.warn_below = 1e-9, "warn below");
        bad(|t| t.fop.degenerate_below = 4.0, "degenerate below");
        bad(
            |t| {
                t.kappa = KappaChoice::Fixed {
                    axis: [0.0, 0.0, 0.0],
                }
            },
            "fixed κ",
        );
        // NaN cannot be written as JSON: check it directly.
        let mut t = Tuning::default();
        t.controller.k_position = f64::NAN;
        assert_eq!(t.validate().unwrap_err().field, "K_p");
        t = Tuning::default();
        t.o_r_m[1] = f64::INFINITY;
        assert_eq!(t.validate().unwrap_err().field, "oR_m");
        // Unknown fields and wrong types are refused by the parser.
        assert!(Tuning::from_json(r#"{"k_p": 3}"#).is_err());
        assert!(Tuning::from_json(r#"{"controller": {"dt": "fast"}}"#).is_err());
        assert!(Tuning::from_json("not json").is_err());
    }

    #[test]
    fn panel_applies_only_valid_tunings() {
        let mut p = TuningPanel::default();
        let mut t = Tuning::default();
        t.controller.k_position = 20.0;
        p.set_tuning(t.clone());
        assert!(p.take_changed());
        assert!(!p.take_changed());
        assert_eq!(p.applied, t);
        let mut bad = t.clone();
        bad.controller.dt = 0.0;
        p.set_tuning(bad);
        assert!(!p.take_changed());
        assert_eq!(p.applied, t, "the last valid tuning stays applied");
        assert!(p.error.as_deref().unwrap().contains("dt"));
    }

    #[test]
    fn presets_save_load_delete_and_survive_storage() {
        let mut p = TuningPanel::default();
        p.tuning.controller.k_orientation = 12.5;
        p.save_preset("  mine ").unwrap();
        assert!(p.save_preset("").is_err());
        assert!(p.save_preset("paper defaults").is_err());
        p.load_preset("fig9: DMM, EPDM-x, IOM").unwrap();
        assert_eq!(p.applied.methods().len(), 3);
        let json = p.to_storage_json();
        let mut q = TuningPanel::default();
        q.restore(&json);
        assert!(q.messages.is_empty(), "{:?}", q.messages);
        assert_eq!(q.applied, p.applied);
        assert_eq!(q.user["mine"].controller.k_orientation, 12.5);
        q.load_preset("mine").unwrap();
        assert_eq!(q.applied.controller.k_orientation, 12.5);
        assert!(q.delete_preset("mine"));
        assert!(!q.delete_preset("mine"));
        assert!(q.load_preset("mine").is_err());
    }

    #[test]
    fn corrupt_storage_gives_messages_and_defaults() {
        for bad in ["", "{", "[1,2]", r#"{"current": 5}"#] {
            let mut p = TuningPanel::default();
            p.restore(bad);
            assert_eq!(p.applied, Tuning::default(), "{bad}");
            assert_eq!(p.messages.len(), 1, "{bad}: {:?}", p.messages);
        }
        // A valid store with one bad user preset keeps the rest.
        let mut p = TuningPanel::default();
        p.tuning.controller.k_position = 7.0;
        p.sync();
        p.save_preset("good").unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&p.to_storage_json()).unwrap();
        let mut broken = v["user"]["good"].clone();
        broken["controller"]["dt"] = serde_json::json!(-1.0);
        v["user"]["broken"] = broken;
        let mut q = TuningPanel::default();
        q.restore(&v.to_string());
        assert_eq!(q.applied.controller.k_position, 7.0);
        assert!(q.user.contains_key("good") && !q.user.contains_key("broken"));
        assert_eq!(q.messages.len(), 1);
        assert!(q.messages[0].contains("broken") && q.messages[0].contains("dt"));
    }
}
