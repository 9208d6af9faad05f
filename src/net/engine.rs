//! The narrow seam between the network node and "what maps a master sample".
//!
//! The server only sees [`NodeEngine`]: a master sample goes in, the desired slave pose, the
//! slave's pose and the mapping report come out; joint states and re-clutch requests are
//! forwarded. [`SimEngine`] is this module's own minimal engine (a [`Mapper`], eq 30 bias
//! compensation and an ideal simulated slave); the session engine plugs in behind the same
//! trait.
//!
//! Pure: no clocks, no I/O, builds for wasm32.

use nalgebra::Vector3;

use super::protocol::{Header, JointState};
use crate::geometry::mapping::kappa_from_q5;
use crate::geometry::{Axis, BiasCompensation, MapInput, MapOutput, Mapper, Method, Rot};

/// One raw master reading, as it arrived.
#[derive(Debug, Clone, PartialEq)]
pub struct MasterSample {
    /// The sample's header; every output computed from it carries its stamp.
    pub header: Header,
    /// Raw master position p_m(t).
    pub p_m: Vector3<f64>,
    /// Raw master orientation R_m(t).
    pub r_m: Rot,
}

/// What one engine step produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineOutput {
    /// The mapping result (R_sd, p_sd, θ_min, distance, degeneracy).
    pub map: MapOutput,
    /// The missing DoF κ that was used.
    pub kappa: Axis,
    /// The slave's position after the step (simulated, or reported by a real slave).
    pub p_s: Vector3<f64>,
    /// The slave's orientation after the step.
    pub r_s: Rot,
}

/// Maps master samples for the node. Implementations are pure and deterministic: the same
/// sequence of calls gives the same outputs, so tests can replay a stream offline.
pub trait NodeEngine: Send {
    /// The mapping method in use.
    fn method(&self) -> Method;
    /// Map one master sample and advance the slave.
    fn step(&mut self, sample: &MasterSample) -> EngineOutput;
    /// A joint state from a real slave. Returns what was used, or why it was refused.
    fn joint_states(&mut self, js: &JointState) -> Result<String, String>;
    /// Re-capture the bias offsets of eq 30 at the next master sample.
    fn reclutch(&mut self);
    /// One line describing the engine (for logs and the stats API).
    fn describe(&self) -> String;
}

/// Where [`SimEngine`] takes κ from.
#[derive(Debug, Clone, PartialEq)]
pub enum KappaSource {
    /// A fixed κ (in the frame of R_m, as [`MapInput::kappa`]).
    Fixed(Axis),
    /// eq 27 from the slave's 5th joint: κ = [cos q5, 0, −sin q5]. `q5` is the simulated
    /// value until a joint state with a joint named `joint` arrives.
    FromQ5 {
        /// The joint's name in `sensor_msgs/JointState`.
        joint: String,
        /// Current q5 (rad).
        q5: f64,
    },
}

/// Configuration of [`SimEngine`].
#[derive(Debug, Clone, PartialEq)]
pub struct SimEngineConfig {
    /// Mapping method.
    pub method: Method,
    /// Source of κ.
    pub kappa: KappaSource,
    /// Apply eq 30 (captured at the first sample and at each re-clutch).
    pub bias_compensation: bool,
    /// ᵒR_m of eq 30: the master base relative to the operator's base.
    pub o_r_m: Rot,
    /// The simulated slave's initial position p_s0.
    pub p_s0: Vector3<f64>,
    /// The simulated slave's initial orientation R_s0.
    pub r_s0: Rot,
}

impl Default for SimEngineConfig {
    fn default() -> Self {
        Self {
            method: Method::Iom,
            // The paper's Section VI-B setup: q5 held at 0, so κ = x.
            kappa: KappaSource::FromQ5 {
                joint: "q5".into(),
                q5: 0.0,
            },
            bias_compensation: true,
            o_r_m: Rot::identity(),
            p_s0: Vector3::zeros(),
            r_s0: Rot::identity(),
        }
    }
}

/// The node's own minimal engine: a stateful [`Mapper`], eq 30 bias compensation and an
/// ideal slave that reaches R_sd and p_sd within one step (so R_s(k) = R_sd(k−1)).
#[derive(Debug, Clone)]
pub struct SimEngine {
    cfg: SimEngineConfig,
    mapper: Mapper,
    p_s: Vector3<f64>,
    r_s: Rot,
    bias: Option<BiasCompensation>,
}

impl SimEngine {
    /// A new engine at the slave's initial pose.
    pub fn new(cfg: SimEngineConfig) -> Self {
        Self {
            mapper: Mapper::new(cfg.method),
            p_s: cfg.p_s0,
            r_s: cfg.r_s0,
            bias: None,
            cfg,
        }
    }

    /// κ in use now.
    pub fn kappa(&self) -> Axis {
        match &self.cfg.kappa {
            KappaSource::Fixed(k) => *k,
            KappaSource::FromQ5 { q5, .. } => kappa_from_q5(*q5),
        }
    }
}

impl NodeEngine for SimEngine {
    fn method(&self) -> Method {
        self.cfg.method
    }

    fn step(&mut self, s: &MasterSample) -> EngineOutput {
        let (p_m, r_m) = if self.cfg.bias_compensation {
            let (p_s, r_s, o) = (self.p_s, self.r_s, self.cfg.o_r_m);
            let b = self
                .bias
                .get_or_insert_with(|| BiasCompensation::capture(o, s.p_m, s.r_m, p_s, r_s));
            b.apply(&s.p_m, &s.r_m)
        } else {
            (s.p_m, s.r_m)
        };
        let kappa = self.kappa();
        let map = self.mapper.map(&MapInput {
            r_m,
            r_s: self.r_s,
            kappa,
            p_m,
        });
        self.r_s = map.r_sd;
        self.p_s = map.p_sd;
        EngineOutput {
            map,
            kappa,
            p_s: self.p_s,
            r_s: self.r_s,
        }
    }

    fn joint_states(&mut self, js: &JointState) -> Result<String, String> {
        match &mut self.cfg.kappa {
            KappaSource::FromQ5 { joint, q5 } => match js.position_of(joint) {
                Some(v) => {
                    *q5 = v;
                    Ok(format!("κ from {joint} = {v} (eq 27)"))
                }
                None => Err(format!(
                    "joint state has no joint named {joint:?} (names: {:?})",
                    js.name
                )),
            },
            KappaSource::Fixed(_) => Err("κ is fixed (--kappa); joint states are ignored".into()),
        }
    }

    fn reclutch(&mut self) {
        self.bias = None;
        self.mapper.reset();
    }

    fn describe(&self) -> String {
        let k = match &self.cfg.kappa {
            KappaSource::Fixed(k) => format!("fixed κ {:?}", k.into_inner().as_slice()),
            KappaSource::FromQ5 { joint, q5 } => format!("κ from {joint} (eq 27), q5 = {q5}"),
        };
        format!(
            "simulated ideal slave, method {}, {k}, bias compensation {}",
            self.cfg.method,
            if self.cfg.bias_compensation {
                "on"
            } else {
                "off"
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::mapping::map;
    use crate::geometry::so3;
    use crate::geometry::{FopOptions, MapInput};

    fn sample(w: [f64; 3], p: [f64; 3]) -> MasterSample {
        MasterSample {
            header: Header::default(),
            p_m: Vector3::from(p),
            r_m: so3::exp(&Vector3::from(w)),
        }
    }

    #[test]
    fn first_sample_maps_to_initial_slave_pose() {
        let r_s0 = so3::exp(&Vector3::new(0.1, 0.2, 0.3));
        let mut e = SimEngine::new(SimEngineConfig {
            r_s0,
            p_s0: Vector3::new(1.0, 0.0, 0.0),
            ..Default::default()
        });
        let out = e.step(&sample([0.5, -0.4, 1.0], [3.0, 2.0, 1.0]));
        assert!(so3::distance(&out.map.r_sd, &r_s0) < 1e-12);
        assert!((out.map.p_sd - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn without_bias_matches_core_map_and_slave_follows() {
        let mut e = SimEngine::new(SimEngineConfig {
            bias_compensation: false,
            ..Default::default()
        });
        let mut r_s = Rot::identity();
        let mut prev = None;
        for k in 0..50 {
            let t = k as f64 * 0.05;
            let s = sample([t.sin(), 0.5 * t.cos(), 0.2 * t], [t, 0.0, 0.0]);
            let out = e.step(&s);
            let kappa = kappa_from_q5(0.0);
            let exp = map(
                Method::Iom,
                &MapInput {
                    r_m: s.r_m,
                    r_s,
                    kappa,
                    p_m: s.p_m,
                },
                &FopOptions::default(),
                prev,
            );
            prev = exp.theta_min;
            assert!(so3::distance(&out.map.r_sd, &exp.r_sd) < 1e-12, "step {k}");
            r_s = exp.r_sd;
            assert_eq!(out.r_s, r_s);
        }
    }

    #[test]
    fn joint_states_set_kappa_and_reclutch_recaptures() {
        let mut e = SimEngine::new(SimEngineConfig::default());
        let js = JointState {
            name: vec!["q4".into(), "q5".into()],
            position: vec![0.0, std::f64::consts::FRAC_PI_2],
            ..Default::default()
        };
        assert!(e.joint_states(&js).is_ok());
        assert!((e.kappa().into_inner() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
        let other = JointState {
            name: vec!["a".into()],
            position: vec![1.0],
            ..Default::default()
        };
        assert!(e.joint_states(&other).is_err());

        let first = e.step(&sample([0.3, 0.0, 0.0], [0.0; 3]));
        let moved = e.step(&sample([0.3, 0.9, 0.0], [0.5, 0.0, 0.0]));
        assert!(so3::distance(&moved.r_s, &first.r_s) > 0.1);
        // After a re-clutch the next sample maps to where the slave is now.
        e.reclutch();
        let r_now = moved.r_s;
        let again = e.step(&sample([-1.0, 0.2, 0.4], [9.0, 9.0, 9.0]));
        assert!(so3::distance(&again.map.r_sd, &r_now) < 1e-12);
        assert!((again.map.p_sd - moved.p_s).norm() < 1e-12);
    }
}
