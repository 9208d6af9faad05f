//! The mapping node's own options (engine, method, slave, κ, eq 30, stale timeout,
//! controller), as a clap group that `iom-viz serve` and `iom-viz bridge` flatten, so both
//! take them with the same names, defaults and meanings; and the signals both stop on.

use super::robot::start_joints;
use crate::geometry::Method;
use crate::net::engine::{NodeEngine, SessionEngine, SimEngine, SimEngineConfig, SimKappaSource};
use crate::net::node::{Node, NodeConfig};
use crate::robot::{ControllerKind, RobotModel};
use crate::session::{KappaMode, SessionConfig};

/// What maps the samples, and the stale rule.
#[derive(Debug, Clone, clap::Args)]
pub struct NodeArgs {
    /// What maps the samples: `session` (the session engine: the slave arm with its
    /// two-layer controller) or `ideal` (a slave that reaches R_sd at once).
    #[arg(long, default_value = "session", value_parser = ["session", "ideal"])]
    pub engine: String,
    /// The slave arm (session engine): a URDF file whose chain has five movable joints
    /// (default: the built-in Teleop-Man, also named `teleop-man`).
    #[arg(long)]
    pub robot: Option<std::path::PathBuf>,
    /// The URDF chain's base link (default: the root link).
    #[arg(long, requires = "robot")]
    pub base: Option<String>,
    /// The URDF chain's tip link, the controlled frame (default: the deepest link with
    /// five movable joints above it).
    #[arg(long, requires = "robot")]
    pub tip: Option<String>,
    /// Where the simulated slave starts: home, config1, config2, config3 (Fig. 8; the
    /// configurations are the Teleop-Man's, a URDF arm starts at home).
    #[arg(long, default_value = "home", value_parser = ["home", "config1", "config2", "config3"])]
    pub start: String,
    /// Names of the slave's five joints in the joint states (session engine; default: the
    /// URDF's joint names, q1..q5 for the Teleop-Man).
    #[arg(long, value_delimiter = ',')]
    pub joint_names: Option<Vec<String>>,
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
            if self.robot.is_some() {
                anyhow::bail!("--robot is only for --engine session (the ideal slave has no arm)");
            }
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
        let model = self.model()?;
        let names = self.joint_names_for(&model)?;
        let q0 = start_joints(&self.start, &model)?;
        let mut cfg = SessionConfig {
            model,
            kappa: fixed.map_or(KappaMode::FromJoints, KappaMode::Fixed),
            ..Default::default()
        };
        cfg.controller = cfg.controller.sized_for(&cfg.model);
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

    /// The slave arm: `--robot`'s URDF chain, or the Teleop-Man.
    pub fn model(&self) -> anyhow::Result<RobotModel> {
        super::robot::load_model(
            self.robot.as_deref(),
            self.base.as_deref(),
            self.tip.as_deref(),
        )
    }

    /// `--joint-names`, else the arm's own joint names.
    fn joint_names_for(&self, model: &RobotModel) -> anyhow::Result<[String; 5]> {
        match &self.joint_names {
            None => Ok(model.joint_names()),
            Some(v) => v.clone().try_into().map_err(|v: Vec<String>| {
                anyhow::anyhow!("--joint-names needs five names, got {}", v.len())
            }),
        }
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
            robot: self.robot.as_ref().map(|p| p.display().to_string()),
            base: self.base.clone(),
            tip: self.tip.clone(),
            start: Some(self.start.clone()),
            joint_names: self.joint_names.clone(),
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
