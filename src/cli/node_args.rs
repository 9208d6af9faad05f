//! The mapping node's own options (engine, method, slave, κ, eq 30, stale timeout,
//! controller), as a clap group that `iom-viz serve` and `iom-viz bridge` flatten, so both
//! take them with the same names, defaults and meanings; and the signals both stop on.

use crate::geometry::Method;
use crate::net::engine::{NodeEngine, SessionEngine, SimEngine, SimEngineConfig, SimKappaSource};
use crate::net::node::{Node, NodeConfig};
use crate::robot::{Configuration, ControllerKind, TeleopMan};
use crate::session::{KappaMode, SessionConfig};

/// What maps the samples, and the stale rule.
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// What maps the samples: `session` (the session engine: Teleop-Man with its two-layer
    /// controller) or `ideal` (a slave that reaches R_sd at once).
    #[arg(long, default_value = "session", value_parser = ["session", "ideal"])]
    pub engine: String,
    /// Where the simulated slave starts: home, config1, config2, config3 (Fig. 8).
    #[arg(long, default_value = "home", value_parser = ["home", "config1", "config2", "config3"])]
    pub start: String,
    /// Names of the slave's five joints in the joint states (session engine).
    #[arg(long, value_delimiter = ',', default_value = "q1,q2,q3,q4,q5")]
    pub joint_names: Vec<String>,
    /// Mapping method: iom, iom-paper, dmm, epdm-x, epdm-y, epdm-z.
    #[arg(long, value_parser = super::parse_method, default_value = "iom")]
    pub method: Method,
    /// A fixed missing DoF κ "x,y,z" (default: eq 27 from the slave's q5, 0 until a joint
    /// state arrives, i.e. κ = x).
    #[arg(long)]
    pub kappa: Option<String>,
    /// Name of the 5th joint in the joint states (κ of eq 27; ideal engine).
    #[arg(long, default_value = "q5")]
    pub q5_joint: String,
    /// Do not apply the initial bias compensation of eq 30 (ideal engine only).
    #[arg(long)]
    pub no_bias: bool,
    /// No master sample for this long (ms): hold the last R_sd and report stale.
    #[arg(long, default_value_t = 100.0)]
    pub stale_ms: f64,
    /// The slave controller (session engine): `pseudo_inverse` (fast, the default) or
    /// `hierarchical_qp` (joint limits as bounds, position kept first at the limits).
    #[arg(long, default_value = "pseudo_inverse", value_parser = ["pseudo_inverse", "hierarchical_qp"])]
    pub controller: String,
}

impl NodeArgs {
    /// The engine these options describe.
    pub fn engine(&self) -> anyhow::Result<Box<dyn NodeEngine>> {
        self.check()?;
        let fixed = self.kappa.as_deref().map(super::parse_kappa).transpose()?;
        if self.engine == "ideal" {
            if self.controller != ControllerKind::default().name() {
                anyhow::bail!(
                    "--controller is only for --engine session (the ideal slave has none)"
                );
            }
            return Ok(Box::new(SimEngine::new(SimEngineConfig {
                method: self.method,
                kappa: match fixed {
                    Some(k) => SimKappaSource::Fixed(k),
                    None => SimKappaSource::FromQ5 {
                        joint: self.q5_joint.clone(),
                        q5: 0.0,
                    },
                },
                bias_compensation: !self.no_bias,
                ..Default::default()
            })));
        }
        if self.no_bias {
            anyhow::bail!("--no-bias is only for --engine ideal (the session applies eq 30)");
        }
        let names: [String; 5] =
            self.joint_names
                .clone()
                .try_into()
                .map_err(|v: Vec<String>| {
                    anyhow::anyhow!("--joint-names needs five names, got {}", v.len())
                })?;
        let q0 = match self.start.as_str() {
            "config1" => Configuration::One.joints(),
            "config2" => Configuration::Two.joints(),
            "config3" => Configuration::Three.joints(),
            _ => TeleopMan::HOME,
        };
        let mut cfg = SessionConfig {
            kappa: fixed.map_or(KappaMode::FromJoints, KappaMode::Fixed),
            ..Default::default()
        };
        cfg.controller.kind = super::parse_controller(&self.controller)?;
        let timing = crate::session::clock::StepTiming {
            nominal_dt_s: cfg.controller.dt,
            stale_timeout_s: self.stale_ms * 1e-3,
            ..Default::default()
        };
        Ok(Box::new(
            SessionEngine::new(cfg, self.method, q0, names)?.with_timing(timing),
        ))
    }

    fn check(&self) -> anyhow::Result<()> {
        if !(self.stale_ms.is_finite() && self.stale_ms > 0.0) {
            anyhow::bail!("--stale-ms must be > 0");
        }
        Ok(())
    }

    /// The stale timeout in nanoseconds.
    pub fn stale_timeout_ns(&self) -> u64 {
        (self.stale_ms * 1e6) as u64
    }

    /// A node with these options' engine and stale timeout (topic names: the caller's).
    pub fn node(&self, cfg: NodeConfig) -> anyhow::Result<Node> {
        Ok(Node::new(
            self.engine()?,
            NodeConfig {
                stale_timeout_ns: self.stale_timeout_ns(),
                ..cfg
            },
        ))
    }

    /// What a recording of this node says about it, so that a replay runs the same engine.
    #[cfg(feature = "recordings")]
    pub fn meta(&self, master_topic: &str) -> crate::recording::RecordingMeta {
        let mut m = super::replay::EngineArgs {
            engine: Some(self.engine.clone()),
            methods: vec![self.method],
            start: Some(self.start.clone()),
            joint_names: Some(self.joint_names.clone()),
            kappa: self.kappa.clone(),
            q5_joint: Some(self.q5_joint.clone()),
            no_bias: self.no_bias,
            stale_ms: Some(self.stale_ms),
            controller: Some(self.controller.clone()),
        }
        .meta();
        m.master_topic = master_topic.to_string();
        m
    }
}

/// The first of SIGINT (Ctrl-C) and SIGTERM (what `kill`, systemd and container runtimes
/// send), by name. `serve` and `bridge` stop the same way on either.
pub async fn stop_signal() -> &'static str {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => tokio::select! {
                _ = tokio::signal::ctrl_c() => "SIGINT",
                _ = term.recv() => "SIGTERM",
            },
            // No SIGTERM handler could be installed: Ctrl-C still stops the node.
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
                "SIGINT"
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
        "Ctrl-C"
    }
}
