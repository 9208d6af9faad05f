//! The mappings from the master pose to the slave's desired pose behind one interface:
//! IOM (eq 28–29), DMM (Section VI-B) and EPDM (eq 32); κ of the Teleop-Man wrist (eq 27),
//! initial bias compensation (eq 30) and the scaled κ̄ of eq 31.

use std::fmt;
use std::str::FromStr;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::fop::{self, Degeneracy, FopMethod, FopOptions};
use super::so3::{self, Axis, Rot};

/// A predefined axis for EPDM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EpdmAxis {
    /// x component dropped.
    X,
    /// y component dropped.
    Y,
    /// z component dropped.
    Z,
}

impl EpdmAxis {
    /// Index of the component (0, 1, 2).
    pub fn index(self) -> usize {
        match self {
            EpdmAxis::X => 0,
            EpdmAxis::Y => 1,
            EpdmAxis::Z => 2,
        }
    }
}

/// A mapping method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum Method {
    /// Incomplete Orientation Mapping via the swing–twist closed form.
    Iom,
    /// Incomplete Orientation Mapping via Lemma 1, literally.
    IomPaper,
    /// Direct mapping: R_sd = R_m.
    Dmm,
    /// Excluding Predefined DoF Method (eq 32) with the given axis.
    Epdm(EpdmAxis),
}

impl Method {
    /// All methods, in the order the UI lists them.
    pub const ALL: [Method; 6] = [
        Method::Iom,
        Method::IomPaper,
        Method::Dmm,
        Method::Epdm(EpdmAxis::X),
        Method::Epdm(EpdmAxis::Y),
        Method::Epdm(EpdmAxis::Z),
    ];

    /// The CLI / protocol name (`iom`, `iom-paper`, `dmm`, `epdm-x`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Method::Iom => "iom",
            Method::IomPaper => "iom-paper",
            Method::Dmm => "dmm",
            Method::Epdm(EpdmAxis::X) => "epdm-x",
            Method::Epdm(EpdmAxis::Y) => "epdm-y",
            Method::Epdm(EpdmAxis::Z) => "epdm-z",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// An unknown method name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown method {0:?}; expected one of iom, iom-paper, dmm, epdm-x, epdm-y, epdm-z")]
pub struct UnknownMethod(pub String);

impl FromStr for Method {
    type Err = UnknownMethod;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| UnknownMethod(s.to_string()))
    }
}

impl From<Method> for String {
    fn from(m: Method) -> String {
        m.name().to_string()
    }
}

impl TryFrom<String> for Method {
    type Error = UnknownMethod;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

/// One mapping case (Definition 1): the master pose, the slave's current orientation and κ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapInput {
    /// Master orientation R_m.
    pub r_m: Rot,
    /// Current slave orientation R_s.
    pub r_s: Rot,
    /// Missing DoF κ, in the frame of R_m (γ(θ) = R_m exp(θκ)).
    pub kappa: Axis,
    /// Master position p_m.
    pub p_m: Vector3<f64>,
}

/// The result of a mapping.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MapOutput {
    /// Desired slave orientation R_sd.
    pub r_sd: Rot,
    /// Desired slave position p_sd (= p_m, eq 28).
    pub p_sd: Vector3<f64>,
    /// θ_min for IOM, 0 for DMM, `None` for EPDM.
    pub theta_min: Option<f64>,
    /// d∠(R_s, R_sd).
    pub distance: f64,
    /// π − d∠(R_s, R⊥) for IOM; `None` for the others.
    pub degenerate_margin: Option<f64>,
    /// Degeneracy status (always [`Degeneracy::Regular`] for DMM and EPDM).
    pub status: Degeneracy,
}

impl MapOutput {
    /// `true` if the FOP was degenerate.
    pub fn degenerate(&self) -> bool {
        self.status == Degeneracy::Degenerate
    }
}

/// Map one case with a method. `previous_theta` keeps IOM continuous across the
/// degenerate set: within [`FopOptions::degenerate_below`] of it IOM holds that θ; with
/// `None` it takes the closed form's θ_min there (0 only at a margin of 0, to one ulp of π), still
/// flagged degenerate (see [`crate::geometry::fop`]).
pub fn map(
    method: Method,
    input: &MapInput,
    opts: &FopOptions,
    previous_theta: Option<f64>,
) -> MapOutput {
    let p_sd = input.p_m; // eq 28: the missing DoF is purely rotational.
    match method {
        Method::Iom | Method::IomPaper => {
            let m = if method == Method::Iom {
                FopMethod::Twist
            } else {
                FopMethod::Paper
            };
            // eq 29: R_sd = R⊥.
            let f = fop::fop(
                m,
                &input.r_m,
                &input.r_s,
                &input.kappa,
                opts,
                previous_theta,
            );
            MapOutput {
                r_sd: f.r_perp,
                p_sd,
                theta_min: Some(f.theta_min),
                distance: f.distance,
                degenerate_margin: Some(f.degenerate_margin),
                status: f.status,
            }
        }
        Method::Dmm => MapOutput {
            r_sd: input.r_m,
            p_sd,
            theta_min: Some(0.0),
            distance: so3::distance(&input.r_s, &input.r_m),
            degenerate_margin: None,
            status: Degeneracy::Regular,
        },
        Method::Epdm(axis) => {
            let r_sd = epdm(&input.r_m, &input.r_s, axis);
            MapOutput {
                r_sd,
                p_sd,
                theta_min: None,
                distance: so3::distance(&input.r_s, &r_sd),
                degenerate_margin: None,
                status: Degeneracy::Regular,
            }
        }
    }
}

/// EPDM orientation (eq 32): take log(R_m), replace the predefined component with that of
/// log(R_s), and exponentiate. Both logs are base-frame rotation vectors in B_π \ S².
pub fn epdm(r_m: &Rot, r_s: &Rot, axis: EpdmAxis) -> Rot {
    let mut w = so3::log(r_m);
    let ws = so3::log(r_s);
    let i = axis.index();
    w[i] = ws[i];
    so3::exp(&w)
}

/// A stateful mapper for a stream: remembers the last θ_min so that IOM stays continuous
/// through the degenerate set. Until its first IOM result (and after [`Mapper::reset`]) it
/// has no history and maps like [`map`] with `previous_theta = None`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mapper {
    /// The method.
    pub method: Method,
    /// FOP options (degenerate thresholds).
    pub opts: FopOptions,
    last_theta: Option<f64>,
}

impl Mapper {
    /// A mapper with default options.
    pub fn new(method: Method) -> Self {
        Self {
            method,
            opts: FopOptions::default(),
            last_theta: None,
        }
    }

    /// Map the next case of the stream.
    pub fn map(&mut self, input: &MapInput) -> MapOutput {
        let out = map(self.method, input, &self.opts, self.last_theta);
        if let Some(t) = out.theta_min {
            self.last_theta = Some(t);
        }
        out
    }

    /// Forget the previous θ (e.g. after a re-clutch).
    pub fn reset(&mut self) {
        self.last_theta = None;
    }
}

/// κ of the Teleop-Man wrist from the 5th joint (eq 27): [cos q5, 0, −sin q5], wrist frame.
pub fn kappa_from_q5(q5: f64) -> Axis {
    let (s, c) = q5.sin_cos();
    Axis::new_unchecked(Vector3::new(c, 0.0, -s))
}

/// The scaled κ̄ of eq 31: sign·‖log(R_mᵀR_sd)‖·κ, sign = +1 when log(R_mᵀR_sd) points
/// along κ and −1 when against it. For IOM log(R_mᵀR_sd) = θ_min κ, so κ̄ lies on it.
pub fn scaled_kappa(r_m: &Rot, r_sd: &Rot, kappa: &Axis) -> Vector3<f64> {
    let e = so3::log(&so3::between(r_m, r_sd));
    let sign = if e.dot(kappa) < 0.0 { -1.0 } else { 1.0 };
    sign * e.norm() * kappa.into_inner()
}

/// Initial bias compensation (eq 30): maps the master's raw readings into the slave's
/// frame so that the slave's initial pose corresponds to the master's initial pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BiasCompensation {
    /// ᵒR_m, the master base frame relative to the operator's base frame.
    pub o_r_m: Rot,
    /// p_{m0}, the master position captured at clutch time.
    pub p_m0: Vector3<f64>,
    /// R_{m0}, the master orientation captured at clutch time.
    pub r_m0: Rot,
    /// p_{s0}, the slave position captured at clutch time.
    pub p_s0: Vector3<f64>,
    /// R_{s0}, the slave orientation captured at clutch time.
    pub r_s0: Rot,
}

impl Default for BiasCompensation {
    fn default() -> Self {
        Self {
            o_r_m: Rot::identity(),
            p_m0: Vector3::zeros(),
            r_m0: Rot::identity(),
            p_s0: Vector3::zeros(),
            r_s0: Rot::identity(),
        }
    }
}

impl BiasCompensation {
    /// Capture the offsets now (the re-clutch operation).
    pub fn capture(
        o_r_m: Rot,
        p_m0: Vector3<f64>,
        r_m0: Rot,
        p_s0: Vector3<f64>,
        r_s0: Rot,
    ) -> Self {
        Self {
            o_r_m,
            p_m0,
            r_m0,
            p_s0,
            r_s0,
        }
    }

    /// Apply eq 30 to a raw master reading (p_m(t), R_m(t)).
    pub fn apply(&self, p_mt: &Vector3<f64>, r_mt: &Rot) -> (Vector3<f64>, Rot) {
        let p = self.o_r_m * p_mt + (self.p_s0 - self.o_r_m * self.p_m0);
        let r = (self.o_r_m * r_mt) * ((self.o_r_m * self.r_m0).inverse() * self.r_s0);
        (p, r)
    }

    /// The inverse of [`BiasCompensation::apply`]: the raw master reading (p_m(t), R_m(t))
    /// whose eq 30 image is (`p_compensated`, `r_compensated`). Lets a user move the
    /// compensated master (drawn next to the slave) while every lane still receives the
    /// same raw reading.
    pub fn raw_from_compensated(
        &self,
        p_compensated: &Vector3<f64>,
        r_compensated: &Rot,
    ) -> (Vector3<f64>, Rot) {
        let o_inv = self.o_r_m.inverse();
        let p_raw = o_inv * (p_compensated - (self.p_s0 - self.o_r_m * self.p_m0));
        let offset = (self.o_r_m * self.r_m0).inverse() * self.r_s0;
        let r_raw = o_inv * (r_compensated * offset.inverse());
        (p_raw, r_raw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_names_round_trip() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>().unwrap(), m);
        }
        assert!("foo".parse::<Method>().is_err());
    }

    #[test]
    fn bias_compensation_maps_initial_to_initial() {
        let o = so3::exp(&Vector3::new(0.0, 0.0, 0.5));
        let r_m0 = so3::exp(&Vector3::new(0.3, 0.1, 0.0));
        let r_s0 = so3::exp(&Vector3::new(-0.2, 0.4, 1.0));
        let b = BiasCompensation::capture(
            o,
            Vector3::new(1.0, 2.0, 3.0),
            r_m0,
            Vector3::new(0.1, 0.2, 0.3),
            r_s0,
        );
        let (p, r) = b.apply(&Vector3::new(1.0, 2.0, 3.0), &r_m0);
        assert!((p - Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-15);
        assert!(so3::distance(&r, &r_s0) < 1e-15);
    }

    #[test]
    fn raw_from_compensated_inverts_eq_30() {
        let b = BiasCompensation::capture(
            so3::exp(&Vector3::new(0.2, -0.7, 0.4)),
            Vector3::new(0.5, -1.0, 0.25),
            so3::exp(&Vector3::new(-0.6, 0.2, 0.9)),
            Vector3::new(0.6, 0.1, 0.3),
            so3::exp(&Vector3::new(0.1, 1.2, -0.3)),
        );
        let p_raw = Vector3::new(-0.3, 0.8, 1.7);
        let r_raw = so3::exp(&Vector3::new(1.1, -0.4, 2.0));
        let (p, r) = b.apply(&p_raw, &r_raw);
        let (p_back, r_back) = b.raw_from_compensated(&p, &r);
        assert!((p_back - p_raw).norm() < 1e-14);
        assert!(so3::distance(&r_back, &r_raw) < 1e-14);
        // And the other way round: compensating the recovered raw reading gives (p, r).
        let (p2, r2) = b.apply(&p_back, &r_back);
        assert!((p2 - p).norm() < 1e-14);
        assert!(so3::distance(&r2, &r) < 1e-14);
    }

    #[test]
    fn kappa_q5() {
        let k = kappa_from_q5(std::f64::consts::FRAC_PI_2);
        assert!((k.into_inner() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
    }
}
