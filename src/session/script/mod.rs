//! Synthetic operator motion standing in for the human of Section VI: deterministic,
//! smooth, seekable (a pure function of t), allocation-free.
//!
//! A script is a list of segments that move a 6-vector offset
//! d = (dx, dy, dz, ωx, ωy, ωz) of the master handle from its rest pose (p₀, R₀):
//! p_m(t) = p₀ + d_p, R_m(t) = exp(d_ω) R₀ — rotations about the axes of the master's
//! base frame, which after eq 30 (ᵒR_m = I) are the slave's base axes. Segments:
//! - [`Segment::Hold`]: keep the offset;
//! - [`Segment::MinJerk`]: go to a new offset along the minimum-jerk profile
//!   10s³ − 15s⁴ + 6s⁵ (zero speed and acceleration at both ends);
//! - [`Segment::Sines`]: "free motion", a sum of sinusoids of incommensurate frequencies
//!   around the current offset, faded in and out by sin²(πs) so speed stays continuous.
//!
//! [`motion`] wraps these scripts and a few endless built-in motions for `master-sim`.

pub mod motion;

use std::f64::consts::PI;

use nalgebra::Vector3;

use super::MasterSample;
use crate::geometry::{Rot, so3};
use crate::robot::{Configuration, Joints, TeleopMan};

/// A 6-vector offset (dx, dy, dz in m; ωx, ωy, ωz in rad).
pub type Offset = [f64; 6];

/// One piece of a script.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// Keep the offset for `duration` s.
    Hold {
        /// s.
        duration: f64,
    },
    /// Minimum-jerk move to `to` in `duration` s.
    MinJerk {
        /// s.
        duration: f64,
        /// The offset at the end.
        to: Offset,
    },
    /// Σ amplitude·sin(2π·frequency·τ) per component, windowed by sin²(πτ/duration).
    Sines {
        /// s.
        duration: f64,
        /// Amplitudes per component.
        amplitude: Offset,
        /// Frequencies per component, Hz.
        frequency_hz: Offset,
    },
}

impl Segment {
    /// Length in s.
    pub fn duration(&self) -> f64 {
        match *self {
            Segment::Hold { duration }
            | Segment::MinJerk { duration, .. }
            | Segment::Sines { duration, .. } => duration,
        }
    }

    fn end(&self, from: &Offset) -> Offset {
        match self {
            Segment::MinJerk { to, .. } => *to,
            _ => *from,
        }
    }

    fn at(&self, from: &Offset, tau: f64) -> Offset {
        let d = self.duration();
        let s = if d > 0.0 {
            (tau / d).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let mut out = *from;
        match self {
            Segment::Hold { .. } => {}
            Segment::MinJerk { to, .. } => {
                let b = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
                for i in 0..6 {
                    out[i] = from[i] + (to[i] - from[i]) * b;
                }
            }
            Segment::Sines {
                amplitude,
                frequency_hz,
                ..
            } => {
                let w = (PI * s).sin().powi(2);
                for i in 0..6 {
                    out[i] += w * amplitude[i] * (2.0 * PI * frequency_hz[i] * tau).sin();
                }
            }
        }
        out
    }
}

/// A scripted operator: the master's rest pose, the slave's start joints and the motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Script {
    /// Name (used in file names).
    pub name: &'static str,
    /// Raw master rest position p₀ (master base frame), m.
    pub p0: [f64; 3],
    /// Raw master rest orientation R₀ as a rotation vector.
    pub r0: [f64; 3],
    /// Where the slave starts.
    pub q0: Joints,
    /// The motion.
    pub segments: &'static [Segment],
}

impl Script {
    /// Total length, s.
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(Segment::duration).sum()
    }

    /// The offset at time `t_s` seconds (clamped to [0, duration]).
    pub fn offset(&self, t_s: f64) -> Offset {
        let mut from = [0.0; 6];
        let mut start = 0.0;
        for seg in self.segments {
            let d = seg.duration();
            if t_s < start + d {
                return seg.at(&from, t_s - start);
            }
            from = seg.end(&from);
            start += d;
        }
        from
    }

    /// The raw master sample at time `t_s` seconds.
    pub fn sample(&self, t_s: f64) -> MasterSample {
        let d = self.offset(t_s);
        let r0 = so3::exp(&Vector3::from(self.r0));
        let r: Rot = so3::exp(&Vector3::new(d[3], d[4], d[5])) * r0;
        MasterSample {
            t: t_s,
            p: Vector3::from(self.p0) + Vector3::new(d[0], d[1], d[2]),
            r,
        }
    }

    /// Where the slave starts on `model`: [`Script::q0`] is a Teleop-Man configuration
    /// (Fig. 8), so another arm starts at its own home (the motion is relative to the
    /// clutch, so it plays the same there).
    pub fn q0_for(&self, model: &crate::robot::RobotModel) -> Joints {
        if model.teleop_man().is_some() {
            self.q0
        } else {
            model.home()
        }
    }

    /// Number of steps of length `dt_s` that cover the script (t = 0, dt_s, …, < duration).
    pub fn steps(&self, dt_s: f64) -> usize {
        (self.duration() / dt_s).round() as usize
    }
}

/// The master's rest pose in its own base frame: deliberately not the slave's, so that
/// the bias compensation of eq 30 has work to do.
const P0: [f64; 3] = [0.10, -0.05, 0.20];
const R0: [f64; 3] = [0.2, -0.1, 0.3];

const fn mj(duration: f64, to: Offset) -> Segment {
    Segment::MinJerk { duration, to }
}

/// Out to +`amplitude` on one offset component, over to −`amplitude`, back to rest.
const fn out_back(component: usize, amplitude: f64) -> [Segment; 3] {
    let mut plus = [0.0; 6];
    let mut minus = [0.0; 6];
    plus[component] = amplitude;
    minus[component] = -amplitude;
    [mj(0.8, plus), mj(1.2, minus), mj(0.8, [0.0; 6])]
}

const fn cat(parts: [[Segment; 3]; 6], head: Segment, tail: [Segment; 2]) -> [Segment; 21] {
    let mut out = [head; 21];
    let mut k = 1;
    let mut i = 0;
    while i < 6 {
        let mut j = 0;
        while j < 3 {
            out[k] = parts[i][j];
            k += 1;
            j += 1;
        }
        i += 1;
    }
    out[k] = tail[0];
    out[k + 1] = tail[1];
    out
}

/// Fig. 6/7 free motion (Section VI-B, κ = x): each translation ±8 cm, then rotations
/// about x (the missing DoF, ±0.5 rad), y (±0.15 rad: the operator "tried to keep q5 at
/// 0", and a y rotation is exactly q5 here) and z (±0.5 rad), then 6 s of combined free
/// motion in all six directions. 23.4 s.
pub const FREE_MOTION: [Segment; 21] = cat(
    [
        out_back(0, 0.08),
        out_back(1, 0.08),
        out_back(2, 0.08),
        out_back(3, 0.5),
        out_back(4, 0.15),
        out_back(5, 0.5),
    ],
    Segment::Hold { duration: 0.5 },
    [
        Segment::Sines {
            duration: 6.0,
            amplitude: [0.04, 0.04, 0.03, 0.4, 0.1, 0.4],
            frequency_hz: [0.23, 0.31, 0.37, 0.29, 0.41, 0.19],
        },
        Segment::Hold { duration: 0.1 },
    ],
);

/// Fig. 9 rotations (Section VI-C), run once in each configuration: about x (±0.4 rad),
/// y (±0.3 rad) and z (±0.4 rad) of the base frame, then 4 s of combined rotation.
/// 13.0 s.
pub const ROTATIONS: [Segment; 12] = {
    let x = out_back(3, 0.4);
    let y = out_back(4, 0.3);
    let z = out_back(5, 0.4);
    [
        Segment::Hold { duration: 0.5 },
        x[0],
        x[1],
        x[2],
        y[0],
        y[1],
        y[2],
        z[0],
        z[1],
        z[2],
        Segment::Sines {
            duration: 4.0,
            amplitude: [0.0, 0.0, 0.0, 0.3, 0.2, 0.3],
            frequency_hz: [0.0, 0.0, 0.0, 0.43, 0.29, 0.37],
        },
        Segment::Hold { duration: 0.1 },
    ]
};

/// The script of Figs. 6 and 7: free motion from the home configuration.
pub fn free_motion() -> Script {
    Script {
        name: "free-motion",
        p0: P0,
        r0: R0,
        q0: TeleopMan::HOME,
        segments: &FREE_MOTION,
    }
}

/// The script of Fig. 9 in one of Fig. 8's configurations.
pub fn rotations(config: Configuration) -> Script {
    Script {
        name: match config {
            Configuration::One => "rotations-config1",
            Configuration::Two => "rotations-config2",
            Configuration::Three => "rotations-config3",
        },
        p0: P0,
        r0: R0,
        q0: config.joints(),
        segments: &ROTATIONS,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_start_and_end_at_rest_and_are_continuous() {
        for s in [free_motion(), rotations(Configuration::Three)] {
            assert_eq!(s.offset(0.0), [0.0; 6]);
            let end = s.offset(s.duration());
            assert!(end.iter().all(|x| x.abs() < 1e-12), "{end:?}");
            let dt = 1e-3;
            let mut prev = s.offset(0.0);
            for k in 1..s.steps(dt) {
                let o = s.offset(k as f64 * dt);
                for i in 0..6 {
                    // ≤ 2 m/s or rad/s everywhere (the fastest move peaks at
                    // 1.875 · 1 rad / 1.2 s ≈ 1.6 rad/s): no jumps at segment boundaries.
                    assert!(
                        (o[i] - prev[i]).abs() < 2e-3,
                        "{} t={} i={i}",
                        s.name,
                        k as f64 * dt
                    );
                }
                prev = o;
            }
        }
    }

    #[test]
    fn sample_is_the_offset_applied_to_the_rest_pose() {
        let s = free_motion();
        let m = s.sample(0.0);
        assert!((m.p - Vector3::from(P0)).norm() < 1e-15);
        assert!(so3::distance(&m.r, &so3::exp(&Vector3::from(R0))) < 1e-15);
        assert!((s.duration() - 23.4).abs() < 1e-9);
        assert!((rotations(Configuration::One).duration() - 13.0).abs() < 1e-9);
    }
}
