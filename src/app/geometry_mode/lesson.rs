//! Lesson mode: a guided sequence through the geometry of IOM. Each step is a few
//! sentences with the paper's equation numbers, a one-line "try this", its layers
//! highlighted and the rest dimmed, and a scene of its own (R_m, R_s, κ, the method and
//! the ball view's camera) with the extras that make its point: the θ sweep, the right
//! angle at R_perp, the Euclidean inset of Fig. 4, the guided drag to the degenerate set, or
//! robot mode.
//!
//! The steps live in `assets/lesson.toml` (compiled in; natively `iom-viz --lesson FILE`
//! replaces it), so that a teacher can edit or translate them without touching Rust. A file
//! that cannot be used is a [`LessonError`] naming the step and the field.

use std::f64::consts::PI;
use std::sync::OnceLock;

use eframe::egui;
use serde::Deserialize;

use super::model::{Inputs, KappaSource};
use crate::app::render::camera::OrbitCamera;
use crate::app::render::palette::Layer;
use crate::geometry::Method;
use crate::geometry::curve;
use crate::geometry::fop;
use crate::geometry::so3::{self, Axis, Rot};

/// The lesson compiled into the app.
pub const BUILTIN: &str = include_str!("../../../assets/lesson.toml");

/// What a step shows besides its layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Extra {
    /// A marker walking along γ(θ) from θ = −π to θ_min, with the d(θ) plot's marker.
    Sweep,
    /// The tangent space at R_perp: κ, log(R_perpᵀR_s), the right-angle mark and the
    /// readout log(R_sᵀR_perp)·κ.
    RightAngle,
    /// Fig. 4's Euclidean picture (point, line, foot of the perpendicular) beside the ball.
    Inset,
    /// A slider that moves R_s toward the degenerate set.
    DegenerateGuide,
    /// Robot mode, with the step's script playing.
    Robot,
}

impl Extra {
    /// Every extra, with its name in the lesson file.
    pub const ALL: [(Extra, &'static str); 5] = [
        (Extra::Sweep, "sweep"),
        (Extra::RightAngle, "right_angle"),
        (Extra::Inset, "inset"),
        (Extra::DegenerateGuide, "degenerate_guide"),
        (Extra::Robot, "robot"),
    ];

    /// The name of the extra in the lesson file.
    pub fn name(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(e, _)| *e == self)
            .map_or("?", |(_, n)| n)
    }
}

/// The names of the layers in the lesson file, in legend order.
pub const LAYER_NAMES: [(Layer, &str); 13] = [
    (Layer::Ball, "ball"),
    (Layer::Excluded, "excluded"),
    (Layer::Master, "master"),
    (Layer::Slave, "slave"),
    (Layer::Desired, "desired"),
    (Layer::Curve, "curve"),
    (Layer::Fop, "fop"),
    (Layer::Perpendicular, "perpendicular"),
    (Layer::Kept, "kept"),
    (Layer::Discarded, "discarded"),
    (Layer::Lemma, "lemma"),
    (Layer::Degenerate, "degenerate"),
    (Layer::Boundary, "boundary"),
];

/// What a robot step may drive the master with: `manual` (the master held at the home pose
/// turned by the step's R_m, the slaves starting at home) or a script (the `robot=` names
/// of the URL).
pub const SCRIPTS: [&str; 6] = ["manual", "fig6", "fig7", "fig9-1", "fig9-2", "fig9-3"];

/// Where the ball view's camera stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    /// Azimuth about +z, radians.
    pub yaw: f32,
    /// Elevation above the xy plane, radians.
    pub pitch: f32,
    /// Distance from the origin.
    pub distance: f32,
}

impl CameraPose {
    /// Place `cam` here (its field of view and target kept).
    pub fn apply(&self, cam: &mut OrbitCamera) {
        cam.yaw = self.yaw;
        cam.pitch = self.pitch;
        cam.distance = self.distance;
    }
}

/// One lesson step.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Title.
    pub title: String,
    /// What to look at, with the paper's equation numbers.
    pub text: String,
    /// One thing for the reader to do with the gizmo or a slider.
    pub try_this: String,
    /// Highlighted layers.
    pub layers: Vec<Layer>,
    /// Whether the ball view shows Lemma 1's ball of R_mᵀR_s.
    pub lemma: bool,
    /// The inputs the step starts from.
    pub inputs: Inputs,
    /// The ball view's camera.
    pub camera: CameraPose,
    /// What the step shows besides its layers.
    pub extras: Vec<Extra>,
    /// The script robot mode plays ([`Extra::Robot`]).
    pub robot: Option<String>,
}

impl Step {
    /// Whether the step shows `x`.
    pub fn shows(&self, x: Extra) -> bool {
        self.extras.contains(&x)
    }
}

/// Why a lesson file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LessonError {
    /// Not TOML, a missing or misspelt field, a value of the wrong type.
    #[error("lesson file: {0}")]
    Syntax(String),
    /// No `[[step]]` at all.
    #[error("lesson file: no [[step]]")]
    Empty,
    /// A layer name that is not one of [`LAYER_NAMES`].
    #[error("lesson step {step}: unknown layer {name:?} (expected one of {expected})")]
    UnknownLayer {
        /// 1-based step.
        step: usize,
        /// The name as written.
        name: String,
        /// The known names.
        expected: String,
    },
    /// An extra that is not one of [`Extra::ALL`].
    #[error("lesson step {step}: unknown extra {name:?} (expected one of {expected})")]
    UnknownExtra {
        /// 1-based step.
        step: usize,
        /// The name as written.
        name: String,
        /// The known names.
        expected: String,
    },
    /// A rotation, κ or camera value that is not usable.
    #[error("lesson step {step}: {field}: {why}")]
    BadValue {
        /// 1-based step.
        step: usize,
        /// The field.
        field: &'static str,
        /// What is wrong.
        why: String,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLesson {
    step: Vec<RawStep>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStep {
    title: String,
    text: String,
    #[serde(rename = "try")]
    try_this: String,
    layers: Vec<String>,
    #[serde(default)]
    lemma: bool,
    #[serde(default)]
    extras: Vec<String>,
    robot: Option<String>,
    scene: RawScene,
    camera: RawCamera,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    r_m: Vec<f64>,
    r_s: Vec<f64>,
    q5: Option<f64>,
    kappa: Option<Vec<f64>>,
    #[serde(default = "default_method")]
    method: String,
}

fn default_method() -> String {
    Method::Iom.name().into()
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    azimuth: f64,
    elevation: f64,
    distance: f64,
}

/// A rotation written as a rotation vector `[x, y, z]` (radians, |ω| ≤ π) or a
/// quaternion `[w, x, y, z]` (normalised; not zero).
fn rotation(step: usize, field: &'static str, v: &[f64]) -> Result<Rot, LessonError> {
    let bad = |why: String| LessonError::BadValue { step, field, why };
    if let Some(x) = v.iter().find(|x| !x.is_finite()) {
        return Err(bad(format!("{x} is not finite")));
    }
    match *v {
        [x, y, z] => {
            let w = nalgebra::Vector3::new(x, y, z);
            if w.norm() > PI + 1e-9 {
                return Err(bad(format!(
                    "rotation vector [{x}, {y}, {z}] is longer than π (eq 1)"
                )));
            }
            Ok(so3::exp(&w))
        }
        [w, x, y, z] => so3::rot_from_wxyz(field, [w, x, y, z]).map_err(|e| bad(e.to_string())),
        _ => Err(bad(format!(
            "expected a rotation vector [x, y, z] or a quaternion [w, x, y, z], got {} numbers",
            v.len()
        ))),
    }
}

fn names<T: Copy>(list: &[(T, &str)]) -> String {
    list.iter().map(|(_, n)| *n).collect::<Vec<_>>().join(", ")
}

fn step_from(step: usize, raw: RawStep) -> Result<Step, LessonError> {
    let bad = |field: &'static str, why: String| LessonError::BadValue { step, field, why };
    let layers = raw
        .layers
        .iter()
        .map(|n| {
            LAYER_NAMES
                .iter()
                .find(|(_, m)| m == n)
                .map(|(l, _)| *l)
                .ok_or_else(|| LessonError::UnknownLayer {
                    step,
                    name: n.clone(),
                    expected: names(&LAYER_NAMES),
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let extras = raw
        .extras
        .iter()
        .map(|n| {
            Extra::ALL
                .iter()
                .find(|(_, m)| m == n)
                .map(|(x, _)| *x)
                .ok_or_else(|| LessonError::UnknownExtra {
                    step,
                    name: n.clone(),
                    expected: names(&Extra::ALL),
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let s = &raw.scene;
    let r_m = rotation(step, "scene.r_m", &s.r_m)?;
    let r_s = rotation(step, "scene.r_s", &s.r_s)?;
    let kappa = match (s.q5, &s.kappa) {
        (Some(q5), None) if q5.is_finite() => KappaSource::Q5(q5),
        (Some(q5), None) => return Err(bad("scene.q5", format!("{q5} is not finite"))),
        (None, Some(k)) => {
            let [x, y, z] = k[..] else {
                return Err(bad(
                    "scene.kappa",
                    format!("expected [x, y, z], got {} numbers", k.len()),
                ));
            };
            so3::axis_from("kappa", [x, y, z]).map_err(|e| bad("scene.kappa", e.to_string()))?;
            KappaSource::Free([x, y, z])
        }
        _ => {
            return Err(bad(
                "scene",
                "give κ as exactly one of q5 = ANGLE (eq 27) or kappa = [x, y, z]".into(),
            ));
        }
    };
    let method = s
        .method
        .parse::<Method>()
        .map_err(|e| bad("scene.method", e.to_string()))?;
    let c = &raw.camera;
    if ![c.azimuth, c.elevation, c.distance]
        .iter()
        .all(|x| x.is_finite())
        || c.distance <= 0.0
        || c.elevation.abs() > 89.0
    {
        return Err(bad(
            "camera",
            format!(
                "azimuth {}, elevation {} (degrees, |elevation| ≤ 89), distance {} (> 0)",
                c.azimuth, c.elevation, c.distance
            ),
        ));
    }
    let robot = match (&raw.robot, extras.contains(&Extra::Robot)) {
        (Some(r), true) if SCRIPTS.contains(&r.as_str()) => Some(r.clone()),
        (Some(r), true) => {
            return Err(bad(
                "robot",
                format!("{r:?}: expected one of {}", SCRIPTS.join(", ")),
            ));
        }
        (None, true) => return Err(bad("robot", "the robot extra needs robot = SCRIPT".into())),
        (Some(_), false) => {
            return Err(bad(
                "robot",
                "a script without the robot extra would never play".into(),
            ));
        }
        (None, false) => None,
    };
    Ok(Step {
        title: raw.title,
        text: raw.text.split_whitespace().collect::<Vec<_>>().join(" "),
        try_this: raw.try_this,
        layers,
        lemma: raw.lemma,
        inputs: Inputs {
            r_m,
            r_s,
            kappa,
            method,
        },
        camera: CameraPose {
            yaw: (c.azimuth as f32).to_radians(),
            pitch: (c.elevation as f32).to_radians(),
            distance: c.distance as f32,
        },
        extras,
        robot,
    })
}

/// Parse a lesson file (the format of `assets/lesson.toml`).
pub fn parse(text: &str) -> Result<Vec<Step>, LessonError> {
    let raw: RawLesson = toml::from_str(text).map_err(|e| LessonError::Syntax(e.to_string()))?;
    if raw.step.is_empty() {
        return Err(LessonError::Empty);
    }
    raw.step
        .into_iter()
        .enumerate()
        .map(|(i, s)| step_from(i + 1, s))
        .collect()
}

static STEPS: OnceLock<Vec<Step>> = OnceLock::new();

/// Use `steps` instead of the compiled-in lesson; `false` if the lesson was already in
/// use (call it before the app starts).
pub fn install(steps: Vec<Step>) -> bool {
    STEPS.set(steps).is_ok()
}

/// The lesson's steps (parsed once). The compiled-in file is checked by a unit test; were
/// it broken, the lesson would be one step saying why rather than a panic.
pub fn steps() -> &'static [Step] {
    STEPS.get_or_init(|| {
        parse(BUILTIN).unwrap_or_else(|e| {
            vec![Step {
                title: "The lesson file cannot be read".into(),
                text: e.to_string(),
                try_this: String::new(),
                layers: Vec::new(),
                lemma: false,
                inputs: Inputs::default(),
                camera: CameraPose {
                    yaw: -0.45,
                    pitch: 0.38,
                    distance: super::BALL_CAM_DISTANCE,
                },
                extras: Vec::new(),
                robot: None,
            }]
        })
    })
}

/// The step `i`, clamped to the last.
pub fn step(i: usize) -> &'static Step {
    let s = steps();
    &s[i.min(s.len() - 1)]
}

/// Simulated seconds per second in a manual robot step, slow enough to watch the closed
/// loop converge.
pub const ROBOT_SPEED: f64 = 0.1;

/// How long the θ sweep takes from θ = −π to θ_min at the slowest, seconds.
pub const SWEEP_SECONDS: f64 = 4.0;

/// The θ sweep's clock: started on the first frame that shows it, so that its time comes
/// from the app's clock (egui's input time; a fixed step under kittest).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sweep {
    /// The app time the sweep started at; `None` until the next frame.
    pub start: Option<f64>,
    /// The θ the marker is at now (set every frame while the step shows the sweep).
    pub theta: Option<f64>,
}

impl Sweep {
    /// Start again on the next frame.
    pub fn replay(&mut self) {
        *self = Self::default();
    }

    /// Advance to app time `now` toward `theta_min`; `true` while still moving. The marker
    /// moves at a constant speed of 2π per [`SWEEP_SECONDS`] from −π, so that it meets
    /// θ_min where the plot's curve has its minimum.
    pub fn advance(&mut self, now: f64, theta_min: f64) -> bool {
        let start = *self.start.get_or_insert(now);
        let speed = 2.0 * PI / SWEEP_SECONDS;
        let theta = -PI + speed * (now - start).max(0.0);
        let moving = theta < theta_min;
        self.theta = Some(theta.min(theta_min));
        moving
    }
}

/// What the lesson keeps besides the step: the sweep, the guided drag, whether the lesson
/// put the app in robot mode.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Tour {
    /// The θ sweep.
    pub sweep: Sweep,
    /// The guided drag toward the degenerate set: 0 at the step's R_s, 1 on the set.
    pub guide: f64,
    /// The step's scene as entered (the guided drag starts from its R_s).
    pub scene: Option<Inputs>,
    /// Robot mode was switched on by a step (and goes off when the lesson leaves it).
    pub robot_on: bool,
    /// A manual robot step waits for the simulation's first step (the clutch) to turn the
    /// master.
    pub turn_pending: bool,
    /// The simulation's speed before a manual robot step slowed it to [`ROBOT_SPEED`]
    /// (given back when the lesson leaves the step).
    pub speed_before: Option<f64>,
    /// The extras the views drew in the last frame (what the reader sees; tests check it).
    pub drawn: Drawn,
}

/// The extras drawn in a frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Drawn {
    /// The sweep's marker in the ball view.
    pub sweep: bool,
    /// The tangent-space inset with the right angle.
    pub right_angle: bool,
    /// The Euclidean inset.
    pub inset: bool,
}

/// The point of the degenerate set {R_m exp(πu) : u ⊥ κ} that the guided drag heads for:
/// u is the part of log(R_mᵀR_s) perpendicular to κ (eq 14), so that the drag turns R_s
/// straight away from the curve.
pub fn degenerate_target(r_m: &Rot, r_s: &Rot, kappa: &Axis) -> Rot {
    let k = kappa.into_inner();
    let w1 = so3::log(&(r_m.inverse() * r_s));
    let perp = w1 - k * k.dot(&w1);
    let u = if perp.norm() > 1e-9 {
        perp.normalize()
    } else {
        so3::perpendicular_basis(kappa).0
    };
    r_m * so3::exp(&(PI * u))
}

/// R_s of the guided drag at `t` ∈ [0, 1]: along the geodesic (eq 7) from the scene's R_s
/// to [`degenerate_target`].
pub fn guided_slave(scene: &Inputs, t: f64) -> Rot {
    let kappa = scene.kappa.axis();
    let target = degenerate_target(&scene.r_m, &scene.r_s, &kappa);
    curve::geodesic(&scene.r_s, &target, t.clamp(0.0, 1.0))
}

/// γ(θ) = R_m exp(θκ) (eq 8), where the sweep's marker is.
pub fn sweep_point(inp: &Inputs, kappa: &Axis, theta: f64) -> Rot {
    fop::on_curve(&inp.r_m, kappa, theta)
}

/// What the lesson panel asks of the app.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LessonEvent {
    /// Enter step `i` (set its scene).
    Enter(usize),
    /// Leave the lesson.
    End,
    /// The guided drag moved: set R_s from [`Tour::guide`].
    Guide,
}

/// The lesson panel: the current step's text, "try this", previous / next, and the
/// step's controls (replay the sweep, the guided drag).
pub struct LessonPanel<'a> {
    /// The current step.
    pub step: usize,
    /// The sweep and the guided drag.
    pub tour: &'a mut Tour,
}

impl LessonPanel<'_> {
    /// Draw the panel; what the reader asked for, if anything.
    pub fn ui(&mut self, ui: &mut egui::Ui) -> Option<LessonEvent> {
        let n = steps().len();
        let i = self.step.min(n - 1);
        let mut event = None;
        // Arrow keys and Page Up/Down move between steps, as in slides (not while text is
        // being typed).
        let (next, prev) = ui.input(|inp| {
            (
                inp.key_pressed(egui::Key::ArrowRight) || inp.key_pressed(egui::Key::PageDown),
                inp.key_pressed(egui::Key::ArrowLeft) || inp.key_pressed(egui::Key::PageUp),
            )
        });
        if !ui.ctx().egui_wants_keyboard_input() {
            if next && i + 1 < n {
                event = Some(LessonEvent::Enter(i + 1));
            } else if prev && i > 0 {
                event = Some(LessonEvent::Enter(i - 1));
            }
        }
        let s = step(i);
        ui.add_space(4.0);
        ui.horizontal(|ui| {
            if ui
                .add_enabled(i > 0, egui::Button::new("◀ Previous"))
                .clicked()
            {
                event = Some(LessonEvent::Enter(i - 1));
            }
            if ui
                .add_enabled(i + 1 < n, egui::Button::new("Next ▶"))
                .clicked()
            {
                event = Some(LessonEvent::Enter(i + 1));
            }
            ui.label(format!("step {} of {n}", i + 1));
            ui.strong(&s.title);
            if ui
                .button("Reset step")
                .on_hover_text("back to this step's scene")
                .clicked()
            {
                event = Some(LessonEvent::Enter(i));
            }
            if ui.button("End lesson").clicked() {
                event = Some(LessonEvent::End);
            }
        });
        ui.label(&s.text);
        ui.horizontal(|ui| {
            if !s.try_this.is_empty() {
                ui.strong("Try this:");
                ui.label(&s.try_this);
            }
            if s.shows(Extra::Sweep) && ui.button("▶ Replay sweep").clicked() {
                self.tour.sweep.replay();
            }
            if s.shows(Extra::DegenerateGuide)
                && ui
                    .add(
                        egui::Slider::new(&mut self.tour.guide, 0.0..=1.0)
                            .text("toward the degenerate set"),
                    )
                    .changed()
            {
                event = event.or(Some(LessonEvent::Guide));
            }
        });
        ui.add_space(4.0);
        event
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(replace: &str, by: &str) -> String {
        assert!(BUILTIN.contains(replace), "{replace}");
        BUILTIN.replacen(replace, by, 1)
    }

    #[test]
    fn builtin_lesson_parses_and_step_4_is_the_right_angle() {
        let s = parse(BUILTIN).unwrap();
        assert!(s.len() >= 7);
        assert!(s[3].shows(Extra::RightAngle), "{}", s[3].title);
        for x in [
            Extra::Sweep,
            Extra::Inset,
            Extra::DegenerateGuide,
            Extra::Robot,
        ] {
            assert!(s.iter().any(|s| s.shows(x)), "no step shows {x:?}");
        }
        for st in &s {
            assert!(!st.try_this.is_empty(), "{}: no try", st.title);
            assert!(!st.layers.is_empty(), "{}: no layers", st.title);
        }
    }

    #[test]
    fn unknown_layer_is_named() {
        let e = parse(&with("\"slave\"", "\"salve\"")).unwrap_err();
        assert!(
            matches!(&e, LessonError::UnknownLayer { name, .. } if name == "salve"),
            "{e}"
        );
        assert!(e.to_string().contains("perpendicular"), "{e}");
    }

    #[test]
    fn unknown_extra_is_named() {
        let e = parse(&with("\"sweep\"", "\"swoop\"")).unwrap_err();
        assert!(
            matches!(&e, LessonError::UnknownExtra { name, .. } if name == "swoop"),
            "{e}"
        );
    }

    #[test]
    fn missing_field_is_named() {
        let first_try = BUILTIN.find("\ntry = ").unwrap();
        let end = first_try + 1 + BUILTIN[first_try + 1..].find('\n').unwrap();
        let text = format!("{}{}", &BUILTIN[..first_try], &BUILTIN[end..]);
        let e = parse(&text).unwrap_err();
        assert!(matches!(e, LessonError::Syntax(_)), "{e}");
        assert!(e.to_string().contains("missing field `try`"), "{e}");
        let e = parse(&with("title = ", "titel = ")).unwrap_err();
        assert!(e.to_string().contains("titel"), "{e}");
    }

    #[test]
    fn bad_vectors_are_named() {
        let first = BUILTIN.find("r_s = [").unwrap();
        let end = first + BUILTIN[first..].find(']').unwrap() + 1;
        for (bad, what) in [
            ("r_s = [1.0, 2.0]", "2 numbers"),
            ("r_s = [4.0, 0.0, 0.0]", "longer than π"),
            ("r_s = [0.0, 0.0, 0.0, 0.0]", "scene.r_s"),
            ("r_s = [nan, 0.0, 0.0]", "not finite"),
        ] {
            let text = format!("{}{bad}{}", &BUILTIN[..first], &BUILTIN[end..]);
            let e = parse(&text).unwrap_err();
            assert!(
                matches!(
                    &e,
                    LessonError::BadValue {
                        step: 1,
                        field: "scene.r_s",
                        ..
                    }
                ),
                "{bad}: {e}"
            );
            assert!(e.to_string().contains(what), "{bad}: {e}");
        }
        let e = parse(&with("distance = ", "distance = -")).unwrap_err();
        assert!(
            matches!(
                &e,
                LessonError::BadValue {
                    field: "camera",
                    ..
                }
            ),
            "{e}"
        );
        assert!(matches!(parse("step = []"), Err(LessonError::Empty)));
        assert!(matches!(parse("[[step]"), Err(LessonError::Syntax(_))));
    }

    #[test]
    fn sweep_stops_at_theta_min() {
        let mut s = Sweep::default();
        assert!(s.advance(10.0, 0.5));
        assert_eq!(s.theta, Some(-PI));
        assert!(s.advance(11.0, 0.5));
        assert!((s.theta.unwrap() - (-PI + 2.0 * PI / SWEEP_SECONDS)).abs() < 1e-12);
        assert!(!s.advance(10.0 + SWEEP_SECONDS, 0.5));
        assert_eq!(s.theta, Some(0.5));
        s.replay();
        assert_eq!(s.theta, None);
    }

    #[test]
    fn guided_drag_ends_on_the_degenerate_set() {
        let inp = step(0).inputs;
        let end = guided_slave(&inp, 1.0);
        let kappa = inp.kappa.axis();
        // Every point of the curve is at distance π from an R_s on the degenerate set.
        for i in 0..16 {
            let t = -PI + 2.0 * PI * i as f64 / 16.0;
            let d = so3::distance(&end, &fop::on_curve(&inp.r_m, &kappa, t));
            assert!((d - PI).abs() < 1e-6, "θ = {t}: d = {d}");
        }
        assert!(so3::distance(&guided_slave(&inp, 0.0), &inp.r_s) < 1e-12);
    }
}
