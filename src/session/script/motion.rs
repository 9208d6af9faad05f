//! The operator motions `iom-viz master-sim --script` plays: endless built-in motions and
//! the experiment [`Script`]s, the master's raw pose as a smooth, deterministic function of
//! time. Pure (no clock: the caller passes t).

use std::f64::consts::TAU;
use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;

use super::{Script, free_motion, rotations};
use crate::geometry::{Rot, so3};
use crate::robot::Configuration;

/// A built-in endless motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuiltinMotion {
    /// Free motion in all 6 DoF (the Section VI-B "move freely" task, smooth): the rotation
    /// vector is a sum of sines on each axis with incommensurate periods (7 s, 11 s, 13 s),
    /// amplitudes 0.9, 0.6, 0.7 rad; the position a Lissajous figure of ±0.1 m.
    Smooth,
    /// A rotation about the master's x axis only (κ = x when q5 = 0): IOM discards all
    /// of it, so R_sd stays at the initial slave orientation. Period 4 s, ±1.2 rad.
    KappaSpin,
    /// A rotation about the master's y axis only (⊥ κ): IOM passes all of it through.
    PerpSpin,
    /// The identity pose, for stale-input and load tests.
    Still,
}

impl BuiltinMotion {
    /// All built-in motions.
    pub const ALL: [BuiltinMotion; 4] = [
        BuiltinMotion::Smooth,
        BuiltinMotion::KappaSpin,
        BuiltinMotion::PerpSpin,
        BuiltinMotion::Still,
    ];

    /// The `--script` name.
    pub fn name(self) -> &'static str {
        match self {
            BuiltinMotion::Smooth => "smooth",
            BuiltinMotion::KappaSpin => "kappa-spin",
            BuiltinMotion::PerpSpin => "perp-spin",
            BuiltinMotion::Still => "still",
        }
    }

    /// The master's raw pose (p_m(t), R_m(t)) at time `t_s` seconds.
    pub fn pose_at(self, t_s: f64) -> (Vector3<f64>, Rot) {
        let s = |period: f64, phase: f64| (TAU * t_s / period + phase).sin();
        match self {
            BuiltinMotion::Smooth => {
                let w = Vector3::new(0.9 * s(7.0, 0.0), 0.6 * s(11.0, 1.0), 0.7 * s(13.0, 2.0));
                let p = Vector3::new(0.1 * s(5.0, 0.0), 0.1 * s(3.0, 0.5), 0.05 * s(8.0, 0.0));
                (p, so3::exp(&w))
            }
            BuiltinMotion::KappaSpin => (
                Vector3::zeros(),
                so3::exp(&Vector3::new(1.2 * s(4.0, 0.0), 0.0, 0.0)),
            ),
            BuiltinMotion::PerpSpin => (
                Vector3::zeros(),
                so3::exp(&Vector3::new(0.0, 1.2 * s(4.0, 0.0), 0.0)),
            ),
            BuiltinMotion::Still => (Vector3::zeros(), Rot::identity()),
        }
    }
}

impl fmt::Display for BuiltinMotion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for BuiltinMotion {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        BuiltinMotion::ALL
            .into_iter()
            .find(|x| x.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = BuiltinMotion::ALL.iter().map(|x| x.name()).collect();
                format!("unknown script {s:?}; built-in: {}", names.join(", "))
            })
    }
}

/// What `master-sim --script` plays: a built-in motion or one of the session engine's
/// experiment scripts (`fig6`/`fig7`: free motion from home; `fig9-1`/`-2`/`-3`: the
/// rotation tests in Fig. 8's configurations; `fig9` is `fig9-1`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// A built-in motion (endless).
    Builtin(BuiltinMotion),
    /// An experiment script (finite; holds its last pose after the end).
    Session(Script),
}

impl Motion {
    /// Every accepted name.
    pub fn names() -> Vec<&'static str> {
        let mut v: Vec<&str> = BuiltinMotion::ALL.iter().map(|s| s.name()).collect();
        v.extend(["fig6", "fig7", "fig9", "fig9-1", "fig9-2", "fig9-3"]);
        v
    }

    /// The master's raw pose at t seconds.
    pub fn pose_at(&self, t_s: f64) -> (Vector3<f64>, Rot) {
        match self {
            Motion::Builtin(builtin) => builtin.pose_at(t_s),
            Motion::Session(script) => {
                let sample = script.sample(t_s);
                (sample.p, sample.r)
            }
        }
    }

    /// Length in seconds, `None` for an endless motion.
    pub fn duration(&self) -> Option<f64> {
        match self {
            Motion::Builtin(_) => None,
            Motion::Session(s) => Some(s.duration()),
        }
    }
}

impl fmt::Display for Motion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Motion::Builtin(s) => write!(f, "{s}"),
            Motion::Session(s) => f.write_str(s.name),
        }
    }
}

impl FromStr for Motion {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s {
            "fig6" | "fig7" | "free-motion" => Motion::Session(free_motion()),
            "fig9" | "fig9-1" => Motion::Session(rotations(Configuration::One)),
            "fig9-2" => Motion::Session(rotations(Configuration::Two)),
            "fig9-3" => Motion::Session(rotations(Configuration::Three)),
            other => Motion::Builtin(other.parse().map_err(|_| {
                format!(
                    "unknown script {other:?}; one of {}",
                    Motion::names().join(", ")
                )
            })?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motions_parse() {
        for n in Motion::names() {
            let m: Motion = n.parse().unwrap();
            let (p, r) = m.pose_at(0.5);
            assert!(p.iter().all(|x| x.is_finite()));
            assert!(r.coords.iter().all(|x| x.is_finite()));
        }
        assert!("fig9-3".parse::<Motion>().unwrap().duration().unwrap() > 1.0);
        assert!("nope".parse::<Motion>().unwrap_err().contains("fig6"));
    }

    #[test]
    fn scripts_are_smooth_and_named() {
        for sc in BuiltinMotion::ALL {
            assert_eq!(sc.name().parse::<BuiltinMotion>().unwrap(), sc);
            let mut prev = sc.pose_at(0.0);
            for k in 1..2000 {
                let cur = sc.pose_at(k as f64 * 1e-3);
                // ≤ 1 mrad and 1 mm per ms: nothing jumps.
                assert!(so3::distance(&prev.1, &cur.1) < 1e-2, "{sc} at {k}");
                assert!((prev.0 - cur.0).norm() < 1e-3);
                prev = cur;
            }
        }
        assert!("fig6".parse::<BuiltinMotion>().is_err());
    }
}
