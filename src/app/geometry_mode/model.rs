//! The app's model, free of any UI: the inputs (R_m, R_s, κ, method), everything derived
//! from them for drawing, the persisted settings and the shareable URL query.
//!
//! Kept pure so that tests, the benchmark and the robot simulation can drive it without a
//! window.

use std::f64::consts::PI;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::geometry::curve::{self, BallCurve};
use crate::geometry::fop::{self, Fop, LemmaOne};
use crate::geometry::mapping::{self, MapInput, MapOutput, Method};
use crate::geometry::so3::{self, Axis, Rot, RotVec};
use crate::geometry::{Degeneracy, FopOptions};

/// Where κ comes from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KappaSource {
    /// The Teleop-Man wrist: κ = [cos q5, 0, −sin q5] (eq 27), q5 in radians.
    Q5(f64),
    /// A free direction in the frame of R_m (normalised when used).
    Free([f64; 3]),
}

impl KappaSource {
    /// The unit κ; a free direction of zero length (impossible through the UI) falls
    /// back to x rather than failing.
    pub fn axis(&self) -> Axis {
        match *self {
            KappaSource::Q5(q5) => mapping::kappa_from_q5(q5),
            KappaSource::Free(v) => {
                so3::axis_from("kappa", v).unwrap_or_else(|_| Axis::new_unchecked(Vector3::x()))
            }
        }
    }
}

/// What the user sets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inputs {
    /// Master orientation R_m.
    pub r_m: Rot,
    /// Current slave orientation R_s.
    pub r_s: Rot,
    /// The missing DoF κ (frame of R_m).
    pub kappa: KappaSource,
    /// Mapping method.
    pub method: Method,
}

impl Default for Inputs {
    /// A case whose curve γ crosses the boundary of the ball once, so that the default
    /// picture already shows the antipodal rule.
    fn default() -> Self {
        Self {
            r_m: so3::exp(&Vector3::new(1.6, 1.1, 0.9)),
            r_s: so3::exp(&Vector3::new(0.2, 0.9, -0.5)),
            kappa: KappaSource::Q5(0.6),
            method: Method::Iom,
        }
    }
}

/// Everything the views draw, derived from [`Inputs`].
#[derive(Debug, Clone, PartialEq)]
pub struct Derived {
    /// The unit κ.
    pub kappa: Axis,
    /// The mapping of the chosen method.
    pub out: MapOutput,
    /// The foot of perpendicular of R_s on γ (always computed, also for DMM/EPDM, to
    /// show what IOM would do).
    pub fop: Fop,
    /// Lemma 1's intermediates.
    pub lemma: LemmaOne,
    /// log(R_m), log(R_s), log(R_sd), log(R⊥).
    pub log_m: RotVec,
    /// log(R_s).
    pub log_s: RotVec,
    /// log(R_sd).
    pub log_sd: RotVec,
    /// log(R⊥).
    pub log_perp: RotVec,
    /// γ_{R_m,κ}(θ), θ ∈ (−π, π] (eq 8).
    pub curve: BallCurve,
    /// The part of γ between R⊥ and R_m (what IOM discards).
    pub discarded: BallCurve,
    /// γ⊥(ζ), ζ ∈ [0, 1] (eq 12).
    pub perpendicular: BallCurve,
    /// The degenerate set {R_m exp(πu) : u ⊥ κ} (R_s there has no unique FOP).
    pub degenerate: BallCurve,
    /// d∠(R_m, R_sd).
    pub master_to_desired: f64,
    /// d∠(R_s, γ(θ)) sampled on θ ∈ [−π, π] (for the plot).
    pub distance_profile: Vec<[f64; 2]>,
    /// log(R_sᵀR⊥)·κ: the derivative of ½d∠(R_s, γ(θ))² at θ_min, zero at the foot
    /// of perpendicular (eq 11) where it is unique (the right angle at R⊥).
    pub foot_check: f64,
}

/// Samples of γ (a full turn) and of the shorter curves.
pub const CURVE_SAMPLES: usize = 241;
const SHORT_SAMPLES: usize = 61;

impl Derived {
    /// Compute everything from the inputs.
    pub fn compute(inp: &Inputs, opts: &FopOptions, previous_theta: Option<f64>) -> Self {
        let kappa = inp.kappa.axis();
        let mi = MapInput {
            r_m: inp.r_m,
            r_s: inp.r_s,
            kappa,
            p_m: Vector3::zeros(),
        };
        let out = mapping::map(inp.method, &mi, opts, previous_theta);
        let fop = fop::fop_twist(&inp.r_m, &inp.r_s, &kappa, opts, previous_theta);
        let lemma = fop::lemma_one(&inp.r_m, &inp.r_s, &kappa);
        let r_m = inp.r_m;
        let r_s = inp.r_s;
        let curve = BallCurve::sample(
            CURVE_SAMPLES,
            |t| curve::missing_dof_curve(&r_m, &kappa, t),
            -PI,
            PI,
        );
        let theta = fop.theta_min;
        let discarded = BallCurve::sample(
            SHORT_SAMPLES,
            |t| curve::missing_dof_curve(&r_m, &kappa, t * theta),
            0.0,
            1.0,
        );
        let r_perp = fop.r_perp;
        let perpendicular = BallCurve::sample(
            SHORT_SAMPLES,
            |z| curve::perpendicular_curve(&r_s, &r_perp, z),
            0.0,
            1.0,
        );
        let (e1, e2) = so3::perpendicular_basis(&kappa);
        let degenerate = BallCurve::sample(
            CURVE_SAMPLES,
            |phi| {
                let u = e1 * phi.cos() + e2 * phi.sin();
                r_m * so3::exp(&(PI * u))
            },
            0.0,
            PI,
        );
        let distance_profile = (0..=180)
            .map(|i| {
                let t = -PI + 2.0 * PI * i as f64 / 180.0;
                [t, so3::distance(&r_s, &fop::on_curve(&r_m, &kappa, t))]
            })
            .collect();
        Self {
            kappa,
            out,
            fop,
            lemma,
            log_m: so3::log(&r_m),
            log_s: so3::log(&r_s),
            log_sd: so3::log(&out.r_sd),
            log_perp: so3::log(&fop.r_perp),
            curve,
            discarded,
            perpendicular,
            degenerate,
            master_to_desired: so3::distance(&r_m, &out.r_sd),
            distance_profile,
            foot_check: foot_check(&r_s, &fop.r_perp, &kappa),
        }
    }

    /// `true` when the case is near or at the degenerate set (the UI warns).
    pub fn warn(&self) -> bool {
        self.fop.status != Degeneracy::Regular
    }
}

/// log(R_sᵀR⊥)·κ. With ω(θ) = log(γ(θ)ᵀR_s), d∠(R_s, γ(θ)) = |ω| (eq 4) and
/// d(½|ω|²)/dθ = −ω·κ, since the inverse Jacobian of log leaves ω itself unchanged; and
/// log(R_sᵀR⊥) = −ω(θ_min). So the value is that derivative at R⊥, zero where θ_min
/// minimises d (eq 11) and the tangent κ of γ is at a right angle to log(R⊥ᵀR_s).
pub fn foot_check(r_s: &Rot, r_perp: &Rot, kappa: &Axis) -> f64 {
    so3::log(&(r_s.inverse() * r_perp)).dot(&kappa.into_inner())
}

/// The settings that persist between runs (eframe storage) and travel in URLs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// R_m as Hamilton [w, x, y, z].
    pub r_m: [f64; 4],
    /// R_s as Hamilton [w, x, y, z].
    pub r_s: [f64; 4],
    /// κ.
    pub kappa: KappaSource,
    /// Method name.
    pub method: Method,
    /// Lemma 1 construction shown in the ball view.
    #[serde(default)]
    pub lemma: bool,
    /// Lesson step, if lesson mode is on.
    #[serde(default)]
    pub lesson: Option<usize>,
}

impl Settings {
    /// Settings of some inputs.
    pub fn from_inputs(inp: &Inputs, lemma: bool, lesson: Option<usize>) -> Self {
        Self {
            r_m: so3::rot_to_wxyz(&inp.r_m),
            r_s: so3::rot_to_wxyz(&inp.r_s),
            kappa: inp.kappa,
            method: inp.method,
            lemma,
            lesson,
        }
    }

    /// Parse stored JSON, validating every rotation; a clear message on any error.
    pub fn from_json(s: &str) -> Result<(Inputs, bool, Option<usize>), String> {
        let st: Settings =
            serde_json::from_str(s).map_err(|e| format!("stored settings unreadable: {e}"))?;
        let r_m = so3::rot_from_wxyz("r_m", st.r_m).map_err(|e| format!("stored settings: {e}"))?;
        let r_s = so3::rot_from_wxyz("r_s", st.r_s).map_err(|e| format!("stored settings: {e}"))?;
        check_kappa(&st.kappa).map_err(|e| format!("stored settings: {e}"))?;
        Ok((
            Inputs {
                r_m,
                r_s,
                kappa: st.kappa,
                method: st.method,
            },
            st.lemma,
            st.lesson,
        ))
    }

    /// JSON for storage.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}

fn check_kappa(k: &KappaSource) -> Result<(), String> {
    match k {
        KappaSource::Q5(q) if !q.is_finite() => Err(format!("q5 = {q} is not finite")),
        KappaSource::Free(v) => so3::axis_from("kappa", *v)
            .map(|_| ())
            .map_err(|e| e.to_string()),
        _ => Ok(()),
    }
}

fn parse_floats<const N: usize>(key: &str, v: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = v.split(',').collect();
    if parts.len() != N {
        return Err(format!(
            "{key}={v:?}: expected {N} comma-separated numbers, got {}",
            parts.len()
        ));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p
            .trim()
            .parse::<f64>()
            .map_err(|_| format!("{key}={v:?}: {p:?} is not a number"))?;
        if !o.is_finite() {
            return Err(format!("{key}={v:?}: {p:?} is not finite"));
        }
    }
    Ok(out)
}

/// Apply the geometry's URL parameters (`rm=w,x,y,z&rs=w,x,y,z&q5=0.6` or
/// `kappa=x,y,z`, `method=iom`; keys and values decoded, see [`crate::app::shell::query`])
/// to `inp`. Every malformed or unknown parameter is skipped and reported; the valid ones
/// are applied.
pub fn apply_params(inp: &mut Inputs, params: &[(String, String)]) -> Vec<String> {
    let mut errors = Vec::new();
    for (k, v) in params {
        let r: Result<(), String> = match k.as_str() {
            "rm" | "rs" => parse_floats::<4>(k, v).and_then(|c| {
                let what = if k == "rm" { "rm" } else { "rs" };
                let r = so3::rot_from_wxyz(what, c).map_err(|e| format!("{k}={v:?}: {e}"))?;
                if k == "rm" {
                    inp.r_m = r;
                } else {
                    inp.r_s = r;
                }
                Ok(())
            }),
            "q5" => parse_floats::<1>(k, v).map(|[q]| inp.kappa = KappaSource::Q5(q)),
            "kappa" => parse_floats::<3>(k, v).and_then(|c| {
                so3::axis_from("kappa", c).map_err(|e| format!("{k}={v:?}: {e}"))?;
                inp.kappa = KappaSource::Free(c);
                Ok(())
            }),
            "method" => v
                .parse::<Method>()
                .map(|m| inp.method = m)
                .map_err(|e| format!("method={v:?}: {e}")),
            _ => Err(format!("unknown URL parameter {k:?} (ignored)")),
        };
        if let Err(e) = r {
            errors.push(e);
        }
    }
    errors
}

/// The URL query that [`apply_params`] turns back into `inp` (shortest round-trip floats).
pub fn to_query(inp: &Inputs) -> String {
    let q = |r: &Rot| {
        let c = so3::rot_to_wxyz(r);
        format!("{},{},{},{}", c[0], c[1], c[2], c[3])
    };
    let k = match inp.kappa {
        KappaSource::Q5(q5) => format!("q5={q5}"),
        KappaSource::Free(v) => format!("kappa={},{},{}", v[0], v[1], v[2]),
    };
    format!(
        "rm={}&rs={}&{k}&method={}",
        q(&inp.r_m),
        q(&inp.r_s),
        inp.method.name()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::shell::query;

    fn apply_query(inp: &mut Inputs, q: &str) -> Vec<String> {
        apply_params(inp, &query::split(q).geometry)
    }

    #[test]
    fn query_round_trip() {
        let inp = Inputs {
            kappa: KappaSource::Free([0.3, -0.2, 0.9]),
            method: Method::IomPaper,
            ..Inputs::default()
        };
        let mut back = Inputs {
            method: Method::Dmm,
            ..Inputs::default()
        };
        let errs = apply_query(&mut back, &format!("?{}", to_query(&inp)));
        assert!(errs.is_empty(), "{errs:?}");
        assert_eq!(back.kappa, inp.kappa);
        assert_eq!(back.method, Method::IomPaper);
        assert!(so3::distance(&back.r_m, &inp.r_m) < 1e-12);
        assert!(so3::distance(&back.r_s, &inp.r_s) < 1e-12);
    }

    #[test]
    fn malformed_query_is_reported_and_ignored() {
        let mut inp = Inputs::default();
        let before = inp;
        let errs = apply_query(
            &mut inp,
            "rm=1,2&rs=0,0,0,0&q5=abc&method=foo&zzz=1&kappa=0,0,0&rs=nan,0,0,0%",
        );
        assert_eq!(errs.len(), 7, "{errs:?}");
        assert_eq!(inp, before);
        let errs = apply_query(&mut inp, "q5=0.25&method=epdm-y");
        assert!(errs.is_empty());
        assert_eq!(inp.kappa, KappaSource::Q5(0.25));
        assert_eq!(inp.method.name(), "epdm-y");
    }

    #[test]
    fn settings_round_trip_and_bad_json() {
        let inp = Inputs::default();
        let s = Settings::from_inputs(&inp, true, Some(2)).to_json();
        let (back, lemma, lesson) = Settings::from_json(&s).unwrap();
        assert!(so3::distance(&back.r_m, &inp.r_m) < 1e-15);
        assert!(lemma && lesson == Some(2));
        assert!(Settings::from_json("{").is_err());
        let bad = s.replace("\"r_m\":[", "\"r_m\":[5,");
        assert!(Settings::from_json(&bad).is_err());
    }

    #[test]
    fn default_curve_crosses_boundary_at_antipodes() {
        let d = Derived::compute(&Inputs::default(), &FopOptions::default(), None);
        assert_eq!(d.curve.pieces.len(), d.curve.crossings.len() + 1);
        assert!(!d.curve.crossings.is_empty());
        for c in &d.curve.crossings {
            assert!((c.exit.norm() - PI).abs() < 1e-12);
            assert!((c.exit + c.entry).norm() < 1e-12);
        }
        // The FOP is on the curve and is where the distance profile is smallest.
        let min = d
            .distance_profile
            .iter()
            .map(|p| p[1])
            .fold(f64::INFINITY, f64::min);
        assert!(d.fop.distance <= min + 1e-12);
    }
}
