//! `iom-viz bridge`: the mapping node as a client of an existing rosbridge server (the
//! robot's `rosbridge_server`), with reconnect, the stale hold and an optional recording.
//! The loop itself is [`crate::net::bridge`].

use std::process::ExitCode;
use std::time::{Duration, Instant};

use super::node_args::NodeArgs;
use crate::net::bridge::{Bridge, BridgeConfig, BridgeEvent};
use crate::net::node::NodeConfig;
use crate::net::protocol::{Flavour, Level};
use crate::net::reconnect::ReconnectPolicy;

/// Refused frames reported one by one; after these, only the count (in the summary).
const REPORTED_REFUSALS: u64 = 10;

/// Arguments of `iom-viz bridge`.
#[derive(Debug, clap::Args)]
pub struct BridgeArgs {
    /// The rosbridge server, `ws://HOST:PORT` (a `?token=T` query is passed through).
    #[arg(long)]
    pub connect: String,
    /// The master's PoseStamped topic (in).
    #[arg(long)]
    pub master_topic: String,
    /// The desired slave pose, p_sd and R_sd as PoseStamped (out).
    #[arg(long)]
    pub desired_topic: String,
    /// The slave's JointState topic (in): κ by eq 27 and, with all five joints, the
    /// measured slave (see --joint-names).
    #[arg(long)]
    pub joints: Option<String>,
    /// Also publish the mapping report (`iom_viz/Mapping`: method, θ_min, κ, stale, ...)
    /// here. A ROS rosbridge_server can only advertise it where that message type exists.
    #[arg(long)]
    pub mapping_topic: Option<String>,
    /// Also publish the (simulated or measured) slave pose here (PoseStamped).
    #[arg(long)]
    pub slave_topic: Option<String>,
    /// ROS 2 type names and header shapes (`geometry_msgs/msg/PoseStamped`, sec/nanosec).
    #[arg(long)]
    pub ros2: bool,
    /// `frame_id` of the outputs (the slave's base frame).
    #[arg(long, default_value = "iom_slave_base")]
    pub frame_id: String,
    /// The node: engine, method, slave, κ, eq 30 and the stale timeout (as `serve`).
    #[command(flatten)]
    pub node: NodeArgs,
    /// Send {"op":"auth","token":T} first on every connection (also read from IOM_VIZ_TOKEN).
    #[arg(long)]
    pub token: Option<String>,
    /// Seconds before the first reconnection attempt; doubles per failed attempt.
    #[arg(long, default_value_t = ReconnectPolicy::default().first_delay_s)]
    pub reconnect_first_s: f64,
    /// Longest wait between reconnection attempts, seconds.
    #[arg(long, default_value_t = ReconnectPolicy::default().max_delay_s)]
    pub reconnect_max_s: f64,
    /// Largest frame accepted from the server, bytes (a bigger one ends the connection,
    /// which is then tried again).
    #[arg(long, default_value_t = 1 << 20)]
    pub max_frame_bytes: usize,
    /// Stop after this many seconds (default: at Ctrl-C / SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Record the node's input and outputs to this MCAP file (written by a thread off the
    /// sample path; `iom-viz replay FILE` reproduces the outputs).
    #[cfg(feature = "recordings")]
    #[arg(long)]
    pub record: Option<std::path::PathBuf>,
    /// With --record: the output topics at this rate, Hz, or `all` for every step (as
    /// `serve --record-outputs-hz`).
    #[cfg(feature = "recordings")]
    #[arg(long, requires = "record", value_name = "HZ|all", default_value_t,
          value_parser = super::parse_outputs_rate)]
    pub record_outputs_hz: super::OutputsRate,
}

impl BridgeArgs {
    /// The bridge's configuration, validated.
    pub fn config(&self) -> anyhow::Result<BridgeConfig> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if let Some(d) = self.duration
            && !positive(d)
        {
            anyhow::bail!("--duration must be > 0");
        }
        if !positive(self.reconnect_first_s)
            || !positive(self.reconnect_max_s)
            || self.reconnect_max_s < self.reconnect_first_s
        {
            anyhow::bail!("--reconnect-first-s must be > 0 and at most --reconnect-max-s");
        }
        if self.max_frame_bytes < 1024 {
            anyhow::bail!("--max-frame-bytes must be at least 1024");
        }
        if !(self.connect.starts_with("ws://") || self.connect.starts_with("wss://")) {
            anyhow::bail!("--connect needs a ws:// URL, got {:?}", self.connect);
        }
        let mut outs = vec![&self.desired_topic];
        outs.extend(&self.mapping_topic);
        outs.extend(&self.slave_topic);
        for (i, t) in outs.iter().enumerate() {
            if t.is_empty() || **t == self.master_topic || outs[..i].contains(t) {
                anyhow::bail!("output topic {t:?} is empty, the master topic, or named twice");
            }
        }
        Ok(BridgeConfig {
            url: self.connect.clone(),
            token: self.token.clone().or_else(|| {
                std::env::var("IOM_VIZ_TOKEN")
                    .ok()
                    .filter(|t| !t.is_empty())
            }),
            master_topic: self.master_topic.clone(),
            joints_topic: self.joints.clone(),
            desired_topic: self.desired_topic.clone(),
            slave_topic: self.slave_topic.clone(),
            mapping_topic: self.mapping_topic.clone(),
            flavour: if self.ros2 {
                Flavour::Ros2
            } else {
                Flavour::Ros1
            },
            reconnect: ReconnectPolicy {
                first_delay_s: self.reconnect_first_s,
                max_delay_s: self.reconnect_max_s,
            },
            max_frame_bytes: self.max_frame_bytes,
        })
    }
}

/// What stopped the bridge, for the summary.
async fn stop(duration: Option<f64>) -> &'static str {
    match duration {
        Some(d) => tokio::select! {
            name = super::node_args::stop_signal() => name,
            _ = tokio::time::sleep(Duration::from_secs_f64(d)) => "--duration",
        },
        None => super::node_args::stop_signal().await,
    }
}

/// One stderr line per event (refusals: the first [`REPORTED_REFUSALS`]).
fn log(ev: BridgeEvent, refusals: &mut u64) {
    let line = match ev {
        BridgeEvent::Connected { url } => format!("connected to {url}"),
        BridgeEvent::ConnectFailed {
            error,
            attempt,
            retry_in_s,
        } => {
            format!("cannot connect ({error}); attempt {attempt} failed, next in {retry_in_s:.1} s")
        }
        BridgeEvent::Lost { why, retry_in_s } => {
            format!("connection lost ({why}); reconnecting in {retry_in_s:.1} s")
        }
        BridgeEvent::Refused(why) => {
            *refusals += 1;
            match *refusals {
                n if n <= REPORTED_REFUSALS => format!("refused: {why}"),
                n if n == REPORTED_REFUSALS + 1 => {
                    "refused more frames; counting them from now on".into()
                }
                _ => return,
            }
        }
        BridgeEvent::ServerStatus { level, msg } => {
            if matches!(level, Level::Info | Level::None) {
                return;
            }
            format!("server {}: {msg}", level.as_str())
        }
        BridgeEvent::Stale { published: true } => {
            "master input stale: holding the last R_sd (published once, flagged stale)".into()
        }
        BridgeEvent::Stale { published: false } => {
            "master input stale while disconnected: the held R_sd goes out on reconnect".into()
        }
    };
    eprintln!("iom-viz bridge: {line}");
}

/// Run `iom-viz bridge` until SIGINT, SIGTERM or `--duration`.
pub fn run_bridge(args: &BridgeArgs) -> anyhow::Result<ExitCode> {
    let cfg = args.config()?;
    let node = args.node.node(NodeConfig {
        topics: cfg.topics(),
        frame_id: args.frame_id.clone(),
        ..NodeConfig::default()
    })?;
    let mut bridge = Bridge::new(cfg, node);
    #[cfg(feature = "recordings")]
    let recorder = match &args.record {
        Some(path) => {
            let mut meta = args.node.meta(&args.master_topic);
            meta.extra
                .insert("recorded_from".into(), args.connect.clone());
            let (tap, rec) = crate::formats::recorder::start(
                path,
                &meta,
                args.node.method.name(),
                args.record_outputs_hz.0,
            )?;
            bridge.node_mut().set_tap(Box::new(tap));
            eprintln!("iom-viz bridge: recording to {}", path.display());
            Some(rec)
        }
        None => None,
    };
    // One connection and one sample path: a single-threaded runtime wakes the loop on
    // each frame without handing work between threads.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    eprintln!(
        "iom-viz bridge: {} → {} via {} ({})",
        args.master_topic,
        args.desired_topic,
        args.connect,
        bridge.node().describe()
    );
    let started = Instant::now();
    let mut refusals = 0;
    let mut why = "stop";
    rt.block_on(
        bridge.run(async { why = stop(args.duration).await }, &mut |ev| {
            log(ev, &mut refusals)
        }),
    );
    #[cfg(feature = "recordings")]
    if let Some(rec) = recorder {
        // Dropping the tap closes the channel: the writer drains it and writes the summary.
        drop(bridge.node_mut().take_tap());
        let t = rec.finish();
        eprintln!(
            "iom-viz bridge: recording {}: {} messages written, {} dropped, {} not written{}",
            t.path.display(),
            t.written,
            t.dropped,
            t.failed,
            t.error.map_or(String::new(), |e| format!(" ({e})"))
        );
    }
    let s = bridge.stats();
    eprintln!(
        "iom-viz bridge: stopped ({why}) after {:.1} s; {} master samples in, {} desired poses \
         out ({} mapped, {} held), {} joint states, {} refused, {} server errors, {} reconnects, \
         {} failed connection attempts",
        started.elapsed().as_secs_f64(),
        s.master_in,
        s.mapped + s.held,
        s.mapped,
        s.held,
        s.joints_in,
        s.refused,
        s.server_errors,
        s.reconnects(),
        s.failed_attempts
    );
    Ok(ExitCode::SUCCESS)
}
