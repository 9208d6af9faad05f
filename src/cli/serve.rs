//! `iom-viz serve`: the headless rosbridge-v2 mapping node.

use std::net::SocketAddr;
use std::process::ExitCode;
use std::time::Duration;

use crate::net::engine::NodeEngine;
use crate::net::names::{DEFAULT_BIND, topics};
use crate::net::node::{NodeConfig, Topics};
use crate::net::protocol::Flavour;
use crate::net::server::{RuntimeMode, Server, ServerConfig};
use crate::net::stats::Rates;

/// Arguments of `iom-viz serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Address to listen on. Anything but loopback needs --token or --insecure.
    #[arg(long, default_value = DEFAULT_BIND)]
    pub bind: SocketAddr,
    /// The mapping node: engine, method, slave, κ, eq 30, stale timeout, controller.
    #[command(flatten)]
    pub node: super::node_args::NodeArgs,
    /// Map the latest master sample at this fixed rate (Hz) instead of on arrival.
    #[arg(long)]
    pub rate: Option<f64>,
    /// Shared token (also read from IOM_VIZ_TOKEN). Clients send {"op":"auth","token":T}
    /// or connect with ws://HOST:PORT/?token=T.
    #[arg(long)]
    pub token: Option<String>,
    /// With --token: seconds a client may stay unauthenticated before it is closed.
    #[arg(long, default_value_t = 10.0)]
    pub auth_timeout_s: f64,
    /// Allow a non-loopback --bind without a token.
    #[arg(long)]
    pub insecure: bool,
    /// A browser Origin to accept besides loopback ones (repeatable; "*" for any).
    #[arg(long = "allow-origin")]
    pub allow_origin: Vec<String>,
    /// Largest accepted incoming frame, bytes.
    #[arg(long, default_value_t = 1 << 20)]
    pub max_frame_bytes: usize,
    /// Outgoing queue per client, frames (a slow client loses its oldest).
    #[arg(long, default_value_t = 256)]
    pub client_queue: usize,
    /// Most clients at once.
    #[arg(long, default_value_t = 256)]
    pub max_clients: usize,
    /// Answer subscriptions that name no type in ROS 2 shapes (sec/nanosec).
    #[arg(long)]
    pub ros2: bool,
    /// Print a stats line every this many seconds (0: never).
    #[arg(long, default_value_t = 5.0)]
    pub stats_every: f64,
    /// Runtime worker threads.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Serve from one thread that never sleeps (polls the sockets continuously): lowest
    /// latency, at the price of one CPU core at 100 % (ignores --threads).
    #[arg(long)]
    pub busy_poll: bool,
    /// With --busy-poll: pin the serving thread to this CPU (Linux), ideally one kept
    /// free of other work (isolcpus / cset), so it is never time-sliced.
    #[arg(long, requires = "busy_poll")]
    pub pin_cpu: Option<usize>,
    /// Topic of the master pose (in).
    #[arg(long, default_value = topics::MASTER_POSE)]
    pub master_topic: String,
    /// Topic of the slave's joint states (in).
    #[arg(long, default_value = topics::SLAVE_JOINT_STATES)]
    pub joint_states_topic: String,
    /// Topic of the re-clutch request (in).
    #[arg(long, default_value = topics::RECLUTCH)]
    pub reclutch_topic: String,
    /// Topic of the master takeover request (in; needs --token and an authenticated client).
    #[arg(long, default_value = topics::TAKE_MASTER)]
    pub take_master_topic: String,
    /// Map master samples from every client, interleaved in arrival order (by default
    /// only the owner's, the first client to publish, are mapped; others are refused).
    #[arg(long)]
    pub allow_multiple_masters: bool,
    /// Topic of the desired slave pose (out).
    #[arg(long, default_value = topics::SLAVE_POSE_DESIRED)]
    pub desired_topic: String,
    /// Topic of the slave's pose (out).
    #[arg(long, default_value = topics::SLAVE_POSE)]
    pub slave_topic: String,
    /// Topic of the mapping report (out).
    #[arg(long, default_value = topics::MAPPING)]
    pub mapping_topic: String,
    /// Record the node's input and outputs to this MCAP file while it maps (written by a
    /// thread off the sample path; `iom-viz replay FILE` reproduces the outputs).
    #[cfg(feature = "recordings")]
    #[arg(long)]
    pub record: Option<std::path::PathBuf>,
    /// With --record: write the output topics (/iom/slave_pose_desired, /iom/slave_pose,
    /// /iom/mapping) at this rate, Hz (and at every change of status or stale hold), or
    /// `all` for every step; the inputs are always recorded whole, so a replay still
    /// reproduces every step. Fig. 6's run: 105 B per master sample at 100 Hz against
    /// 263 B with `all`.
    #[cfg(feature = "recordings")]
    #[arg(long, requires = "record", value_name = "HZ|all", default_value_t,
          value_parser = super::parse_outputs_rate)]
    pub record_outputs_hz: super::OutputsRate,
    /// Stream the node's steps to Rerun while it maps: `spawn` (start a viewer), `connect`
    /// (rerun+http://127.0.0.1:9876/proxy), `connect=URL` or `save=FILE.rrd`. Off the sample
    /// path: when the queue is full its oldest record is dropped (`rerun_dropped` in
    /// /iom/mapping); a viewer that is not there does not stop the node. Session engine.
    #[cfg(feature = "rerun")]
    #[arg(long, value_name = "spawn|connect[=URL]|save=FILE")]
    pub rerun: Option<crate::rerun_log::live::LiveTarget>,
}

impl ServeArgs {
    /// What a recording of this node says about it (so that a replay runs the same engine).
    #[cfg(feature = "recordings")]
    pub fn meta(&self) -> crate::recording::RecordingMeta {
        self.node.meta(&self.master_topic)
    }

    /// The server configuration and engine these arguments describe.
    pub fn config(&self) -> anyhow::Result<(ServerConfig, Box<dyn NodeEngine>)> {
        if !(self.auth_timeout_s.is_finite() && self.auth_timeout_s > 0.0) {
            anyhow::bail!("--auth-timeout-s must be > 0");
        }
        let token = self.token.clone().or_else(|| {
            std::env::var("IOM_VIZ_TOKEN")
                .ok()
                .filter(|t| !t.is_empty())
        });
        #[cfg(feature = "rerun")]
        if self.rerun.is_some() && self.node.engine == "ideal" {
            anyhow::bail!(
                "--rerun logs the session engine's step records; it needs --engine session"
            );
        }
        let engine = self.node.engine()?;
        let cfg = ServerConfig {
            bind: self.bind,
            token,
            insecure: self.insecure,
            allowed_origins: self.allow_origin.clone(),
            max_frame_bytes: self.max_frame_bytes,
            client_queue: self.client_queue,
            max_clients: self.max_clients,
            rate_hz: self.rate,
            default_flavour: if self.ros2 {
                Flavour::Ros2
            } else {
                Flavour::Ros1
            },
            node: NodeConfig {
                topics: Topics {
                    master_pose: self.master_topic.clone(),
                    slave_joint_states: self.joint_states_topic.clone(),
                    reclutch: self.reclutch_topic.clone(),
                    slave_pose_desired: self.desired_topic.clone(),
                    slave_pose: self.slave_topic.clone(),
                    mapping: self.mapping_topic.clone(),
                    take_master: self.take_master_topic.clone(),
                },
                stale_timeout_ns: self.node.stale_timeout_ns(),
                allow_multiple_masters: self.allow_multiple_masters,
                ..Default::default()
            },
            auth_timeout: Duration::from_secs_f64(self.auth_timeout_s),
            ..Default::default()
        };
        Ok((cfg, engine))
    }
}

/// Run `iom-viz serve` until SIGINT (Ctrl-C) or SIGTERM.
pub fn run_serve(args: &ServeArgs) -> anyhow::Result<ExitCode> {
    let (cfg, engine) = args.config()?;
    let mode = if args.busy_poll {
        RuntimeMode::BusyPoll { cpu: args.pin_cpu }
    } else {
        RuntimeMode::Threads(args.threads)
    };
    let rt = mode.build()?;
    let stats_every = args.stats_every;
    rt.block_on(async move {
        if let Err(e) = mode.start() {
            eprintln!("iom-viz serve: --pin-cpu: {e} (serving unpinned)");
        }
        let server = Server::bind(cfg, engine).await?;
        let handle = server.handle();
        // The recorder and the Rerun stream each hang a tap; both at once share the node
        // through a fan-out.
        #[cfg_attr(not(any(feature = "recordings", feature = "rerun")), allow(unused_mut))]
        let mut taps: Vec<Box<dyn crate::net::node::NodeTap>> = Vec::new();
        #[cfg(feature = "recordings")]
        let recorder = match &args.record {
            Some(path) => {
                let (tap, rec) = crate::formats::recorder::start(
                    path,
                    &args.meta(),
                    args.node.method.name(),
                    args.record_outputs_hz.0,
                )?;
                taps.push(Box::new(tap));
                eprintln!("iom-viz serve: recording to {}", path.display());
                Some(rec)
            }
            None => None,
        };
        #[cfg(feature = "rerun")]
        let live = match &args.rerun {
            Some(target) => {
                let (tap, live) = crate::rerun_log::live::start(
                    target,
                    args.node.method,
                    crate::rerun_log::SinkOptions {
                        model: args.node.model()?,
                        ..crate::rerun_log::SinkOptions::live()
                    },
                    Box::new(|m: &str| eprintln!("iom-viz serve: {m}")),
                )
                .map_err(|e| anyhow::anyhow!("--rerun {target}: {e}"))?;
                taps.push(Box::new(tap));
                eprintln!("iom-viz serve: streaming to Rerun ({target})");
                Some(live)
            }
            None => None,
        };
        handle.set_tap(crate::net::node::FanOut::of(taps));
        // The address line goes to stdout (flushed) so scripts and tests can read the port.
        println!("iom-viz serve: listening on ws://{}", server.local_addr());
        use std::io::Write;
        std::io::stdout().flush().ok();
        eprintln!("iom-viz serve: {}", handle.stats().engine);
        if stats_every > 0.0 {
            let h = handle.clone();
            tokio::spawn(async move {
                let mut iv = tokio::time::interval(Duration::from_secs_f64(stats_every));
                iv.tick().await;
                let mut prev = h.stats();
                loop {
                    iv.tick().await;
                    let s = h.stats();
                    let r = Rates::between(&prev, &s);
                    eprintln!(
                        "iom-viz serve: {} clients, master {:.0} Hz, in {:.0}/s, out {:.0}/s, \
                         dropped {} ({:.0}/s), errors {}, input {}, master owner {}, \
                         refused master samples {}",
                        s.clients,
                        r.master_hz,
                        r.msgs_in_hz,
                        r.msgs_out_hz,
                        s.dropped,
                        r.dropped_hz,
                        s.errors,
                        s.input,
                        s.master_owner
                            .as_ref()
                            .map_or("none".to_string(), |o| format!("client {} ({})", o.id, o.addr)),
                        s.master_contention
                    );
                    prev = s;
                }
            });
        }
        server
            .run(async {
                let name = super::node_args::stop_signal().await;
                eprintln!("iom-viz serve: {name}, closing every client");
            })
            .await;
        // Dropping the taps closes the recorder's channel (its writer drains it and writes
        // the summary) and leaves the Rerun ring with nothing more to come.
        drop(handle.set_tap(None));
        #[cfg(feature = "recordings")]
        if let Some(rec) = recorder {
            let t = rec.finish();
            eprintln!(
                "iom-viz serve: recording {}: {} messages written, {} dropped, {} not written{}",
                t.path.display(),
                t.written,
                t.dropped,
                t.failed,
                t.error.map_or(String::new(), |e| format!(" ({e})"))
            );
        }
        #[cfg(feature = "rerun")]
        if let Some(live) = live {
            // The ring holds at most a few seconds of steps; a debug build's SDK is slow.
            let t = live.finish(Duration::from_secs(30));
            eprintln!(
                "iom-viz serve: rerun {}: {} steps logged, {} dropped (queue full), {} not sent (no viewer), {} refused{}",
                t.target,
                t.logged,
                t.dropped,
                t.unsent,
                t.failed,
                t.error.map_or(String::new(), |e| format!(" ({e})"))
            );
        }
        let s = handle.stats();
        eprintln!(
            "iom-viz serve: stopped; {} clients served, {} master samples, {} outputs, {} dropped, {} errors",
            s.clients_total, s.master_samples, s.outputs, s.dropped, s.errors
        );
        anyhow::Ok(())
    })?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        serve: ServeArgs,
    }

    fn node_config(args: &[&str]) -> NodeConfig {
        let cli = Cli::try_parse_from(std::iter::once("serve").chain(args.iter().copied()))
            .expect("arguments parse");
        cli.serve.config().expect("a configuration").0.node
    }

    #[test]
    fn one_master_unless_multiple_are_allowed() {
        let one = node_config(&["--engine", "ideal"]);
        assert!(!one.allow_multiple_masters);
        assert_eq!(one.topics.take_master, topics::TAKE_MASTER);
        let many = node_config(&[
            "--engine",
            "ideal",
            "--allow-multiple-masters",
            "--take-master-topic",
            "/x/take",
        ]);
        assert!(many.allow_multiple_masters);
        assert_eq!(many.topics.take_master, "/x/take");
    }

    #[cfg(feature = "rerun")]
    #[test]
    fn rerun_takes_the_three_forms_and_needs_the_session_engine() {
        use crate::rerun_log::live::LiveTarget;
        let parse = |args: &[&str]| {
            Cli::try_parse_from(std::iter::once("serve").chain(args.iter().copied()))
                .map(|c| c.serve)
        };
        assert_eq!(parse(&[]).unwrap().rerun, None);
        assert_eq!(
            parse(&["--rerun", "spawn"]).unwrap().rerun,
            Some(LiveTarget::Spawn)
        );
        assert_eq!(
            parse(&["--rerun", "connect"]).unwrap().rerun,
            Some(LiveTarget::Connect(
                "rerun+http://127.0.0.1:9876/proxy".into()
            ))
        );
        assert_eq!(
            parse(&["--rerun=save=a/b.rrd"]).unwrap().rerun,
            Some(LiveTarget::Save("a/b.rrd".into()))
        );
        let e = parse(&["--rerun", "save=b.mcap"])
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("must end in .rrd"), "{e}");
        let e = parse(&["--rerun", "viewer"]).err().unwrap().to_string();
        assert!(e.contains("expected spawn, connect"), "{e}");
        let ideal = parse(&["--engine", "ideal", "--rerun", "save=x.rrd"]).unwrap();
        let e = ideal.config().err().unwrap().to_string();
        assert!(e.contains("--engine session"), "{e}");
        assert!(parse(&["--rerun", "save=x.rrd"]).unwrap().config().is_ok());
    }
}
