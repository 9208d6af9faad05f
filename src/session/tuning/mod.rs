//! Everything that configures the simulated session (controller gains and limits, the
//! mapping methods side by side and their options, where κ comes from, the
//! bias-compensation base rotation of eq 30, feed-forward) as one serde [`Tuning`],
//! validated before use, with built-in and user presets ([`presets`]).

pub mod presets;

use std::f64::consts::PI;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::geometry::{Axis, EpdmAxis, FopOptions, Method, so3};
use crate::robot::{ControllerConfig, Joints, RobotModel};
use crate::session::{KappaMode, SessionConfig};

pub use presets::{PresetError, TuningEditor, builtin_presets};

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

/// Everything a tuning panel sets. Angles in rad, times in s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Tuning {
    /// Controller gains, damping and period.
    pub controller: ControllerConfig,
    /// Joint speed limits q̇_max: m/s for a slide, rad/s for a revolute joint (the slave's
    /// other limits are the model's).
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
        let qd = s.model.qd_max();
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
    /// The field, as a tuning panel labels it.
    pub field: &'static str,
    /// What is wrong.
    pub rule: String,
}

/// Why tuning JSON was refused: it is not a tuning (syntax, types, unknown fields), or it
/// is one that [`Tuning::validate`] refuses.
#[derive(Debug, thiserror::Error)]
pub enum TuningJsonError {
    /// Not JSON of a tuning; serde's message names the line, column and field.
    #[error("tuning JSON: {0}")]
    Parse(#[from] serde_json::Error),
    /// A tuning, but an invalid one.
    #[error("tuning: {0}")]
    Invalid(#[from] TuningError),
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
                return Err(err("speed limit", format!("must be > 0 (got {v})")));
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
    /// ([`presets::TuningEditor`] only publishes those); a zero fixed κ falls back to x.
    pub fn session_config(&self) -> SessionConfig {
        self.session_config_for(&RobotModel::default())
    }

    /// [`Tuning::session_config`] for another slave: `robot` with this tuning's speed
    /// limits ([`Tuning::for_robot`] starts a tuning from a robot's own).
    pub fn session_config_for(&self, robot: &RobotModel) -> SessionConfig {
        let model = robot.with_qd_max(Joints::from(self.speed_limits));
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

    /// This tuning for `robot`, for when the slave changes: its own speed limits (a
    /// URDF's `velocity`) and the controller's damping sized for it
    /// ([`ControllerConfig::sized_for`]); gains and the rest are kept.
    pub fn for_robot(&self, robot: &RobotModel) -> Self {
        let qd = robot.qd_max();
        let sized = ControllerConfig::default().sized_for(robot);
        Self {
            speed_limits: [qd[0], qd[1], qd[2], qd[3], qd[4]],
            controller: ControllerConfig {
                manipulability_threshold: sized.manipulability_threshold,
                damping_max: sized.damping_max,
                ..self.controller
            },
            ..self.clone()
        }
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Parse and validate JSON (missing fields take their defaults; unknown fields are
    /// refused, so a typo is not silently ignored).
    pub fn from_json(json: &str) -> Result<Self, TuningJsonError> {
        let t: Tuning = serde_json::from_str(json)?;
        t.validate()?;
        Ok(t)
    }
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
                kind: crate::robot::ControllerKind::HierarchicalQp,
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
        assert_eq!(c.model.qd_max(), Joints::from(t.speed_limits));
        assert_eq!(c.model.q_min(), crate::robot::TeleopMan::default().q_min);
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
            match Tuning::from_json(&t.to_json()).expect_err(field) {
                TuningJsonError::Invalid(j) => assert_eq!(j, e),
                other => panic!("{field}: {other}"),
            }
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
}
