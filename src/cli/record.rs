//! `iom-viz record`: records master poses (and optionally joint states) from any rosbridge
//! v2 server, ours or a ROS system's `rosbridge_server`, to our MCAP, ready for `replay`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::formats::mcap_native::McapRecorder;
use crate::formats::wall_clock_ns as now_ns;
use crate::net::client::{ClientConfig, ClientEvent, ReconnectPolicy, RosbridgeClient};
use crate::net::protocol::{Stamp, decode_joint_state};
use crate::recording::{JointSample, MasterPose, RecordingMeta, TOOL};

/// Arguments of `iom-viz record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The rosbridge server, `ws://HOST:PORT` (a `?token=T` query is passed through).
    #[arg(long)]
    pub connect: String,
    /// The master's PoseStamped topic.
    #[arg(long, default_value = crate::net::names::topics::MASTER_POSE)]
    pub topic: String,
    /// The slave's JointState topic, if any.
    #[arg(long)]
    pub joints: Option<String>,
    /// Subscribe with ROS 2 type names (`geometry_msgs/msg/PoseStamped`).
    #[arg(long)]
    pub ros2: bool,
    /// The MCAP file to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Stop after this many seconds (default: at Ctrl-C / SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Send {"op":"auth","token":T} first (also read from IOM_VIZ_TOKEN).
    #[arg(long)]
    pub token: Option<String>,
}

static STOP: AtomicBool = AtomicBool::new(false);

#[cfg(all(unix, native_net))]
fn catch_signals() {
    extern "C" fn on_signal(_: libc::c_int) {
        STOP.store(true, Ordering::Relaxed);
    }
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

#[cfg(not(all(unix, native_net)))]
fn catch_signals() {}

/// Run `iom-viz record`.
pub fn run_record(args: &RecordArgs) -> anyhow::Result<ExitCode> {
    if let Some(d) = args.duration
        && !(d.is_finite() && d > 0.0)
    {
        anyhow::bail!("--duration must be > 0");
    }
    let meta = RecordingMeta {
        tool: TOOL.into(),
        master_topic: args.topic.clone(),
        extra: [("recorded_from".to_string(), args.connect.clone())].into(),
        ..RecordingMeta::default()
    };
    let mut rec = McapRecorder::create(&args.out, &meta, &[])?;
    let token = args.token.clone().or_else(|| {
        std::env::var("IOM_VIZ_TOKEN")
            .ok()
            .filter(|t| !t.is_empty())
    });
    let mut client = RosbridgeClient::connect(ClientConfig {
        url: args.connect.clone(),
        master_topic: args.topic.clone(),
        master_type: Some(if args.ros2 {
            crate::net::protocol::types::POSE_STAMPED_ROS2.into()
        } else {
            crate::net::protocol::types::POSE_STAMPED_ROS1.into()
        }),
        extra_topics: args.joints.iter().cloned().collect(),
        throttle_ms: 0,
        token,
        reconnect: Some(ReconnectPolicy::default()),
    })
    .map_err(|e| anyhow::anyhow!(e))?;
    catch_signals();
    let start = Instant::now();
    let mut last_flush = Instant::now();
    let (mut masters, mut joints, mut invalid) = (0u64, 0u64, 0u64);
    eprintln!(
        "iom-viz record: {} from {} to {}",
        args.topic,
        args.connect,
        args.out.display()
    );
    loop {
        if STOP.load(Ordering::Relaxed)
            || args
                .duration
                .is_some_and(|d| start.elapsed().as_secs_f64() >= d)
        {
            break;
        }
        let events = client.poll_at(start.elapsed().as_secs_f64());
        if events.is_empty() {
            std::thread::sleep(Duration::from_micros(500));
        }
        for ev in events {
            let t = now_ns();
            match ev {
                ClientEvent::Master(p) => {
                    rec.master(
                        t,
                        &MasterPose::new(
                            p.header.stamp.as_signed_nanos(),
                            &p.position,
                            &p.orientation,
                        ),
                    )?;
                    masters += 1;
                }
                ClientEvent::Message { topic, msg } if Some(&topic) == args.joints.as_ref() => {
                    match decode_joint_state(msg, Stamp::from_nanos(u128::from(t))) {
                        Ok(js) => {
                            rec.joints(
                                t,
                                &JointSample {
                                    stamp_ns: js.header.stamp.as_signed_nanos(),
                                    name: js.name,
                                    position: js.position,
                                },
                            )?;
                            joints += 1;
                        }
                        Err(e) => {
                            invalid += 1;
                            eprintln!("iom-viz record: {topic}: {e}");
                        }
                    }
                }
                ClientEvent::Connected => eprintln!("iom-viz record: connected"),
                ClientEvent::Reconnecting { attempt, in_s } => {
                    eprintln!("iom-viz record: connection lost; attempt {attempt} in {in_s:.1} s")
                }
                ClientEvent::Invalid(e) => {
                    invalid += 1;
                    if invalid <= 10 {
                        eprintln!("iom-viz record: refused: {e}");
                    }
                }
                ClientEvent::Error(e) => eprintln!("iom-viz record: {e}"),
                ClientEvent::Status { msg, .. } => eprintln!("iom-viz record: server: {msg}"),
                _ => {}
            }
        }
        if last_flush.elapsed() >= Duration::from_secs(1) {
            // Close the chunk: a crash keeps everything up to here.
            rec.flush()?;
            last_flush = Instant::now();
        }
    }
    rec.finish()?;
    eprintln!(
        "iom-viz record: {masters} master samples, {joints} joint states, {invalid} refused, in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
