//! `iom-viz master-sim`: publishes an operator motion as master poses to a rosbridge server.

use std::io::ErrorKind;
use std::net::TcpStream;
use std::process::ExitCode;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use tokio_tungstenite::tungstenite::stream::MaybeTlsStream;
use tokio_tungstenite::tungstenite::{self, Message, WebSocket};

use crate::net::names::{DEFAULT_WS_URL, topics};
use crate::net::pace::Pacer;
use crate::net::protocol::{
    Flavour, Header, MsgKind, ServerFrame, Stamp, advertise_frame, auth_token_frame,
    parse_server_frame, pose_stamped_frame,
};
use crate::session::script::motion::Motion;

/// Arguments of `iom-viz master-sim`.
#[derive(Debug, clap::Args)]
pub struct MasterSimArgs {
    /// rosbridge URL (a ?token=T query parameter is allowed).
    #[arg(long, default_value = DEFAULT_WS_URL)]
    pub url: String,
    /// Samples per second.
    #[arg(long, default_value_t = 1000.0)]
    pub rate: f64,
    /// Motion: fig6, fig7, fig9 (= fig9-1), fig9-2, fig9-3 (the session engine's
    /// experiment scripts), or built-in smooth, kappa-spin, perp-spin, still.
    #[arg(long, default_value = "smooth")]
    pub script: Motion,
    /// Seconds to run (0: until killed). Default: the script's length, 10 s for built-ins.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Stop after this many samples.
    #[arg(long)]
    pub count: Option<u64>,
    /// Topic to publish on.
    #[arg(long, default_value = topics::MASTER_POSE)]
    pub topic: String,
    /// Publish ROS 2 shapes (geometry_msgs/msg/PoseStamped, sec/nanosec).
    #[arg(long)]
    pub ros2: bool,
    /// Send {"op":"auth","token":T} first (also read from IOM_VIZ_TOKEN).
    #[arg(long)]
    pub token: Option<String>,
    /// Spin this many µs before each send for precise timing (costs CPU; 0: sleep only,
    /// sends jitter by up to ~100 µs but the mean rate holds).
    #[arg(long, default_value_t = 0)]
    pub spin_us: u64,
    /// frame_id of the poses.
    #[arg(long, default_value = "master_base")]
    pub frame_id: String,
    /// When the server goes away (a restart), keep trying to connect again (0.1 s, doubling
    /// to 2 s between tries) and go on with the motion where its clock is, instead of
    /// exiting with an error.
    #[arg(long)]
    pub reconnect: bool,
}

type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

/// Print what the server said (status errors) without blocking.
fn drain(ws: &mut Ws, quiet_after: &mut u32) -> anyhow::Result<()> {
    let set_nb = |ws: &mut Ws, nb: bool| {
        if let MaybeTlsStream::Plain(s) = ws.get_mut() {
            let _ = s.set_nonblocking(nb);
        }
    };
    set_nb(ws, true);
    let r = loop {
        match ws.read() {
            Ok(Message::Text(t)) => {
                if *quiet_after > 0 {
                    *quiet_after -= 1;
                    if let Ok(ServerFrame::Status { level, msg, .. }) = parse_server_frame(&t) {
                        eprintln!("iom-viz master-sim: server {}: {msg}", level.as_str());
                    }
                }
            }
            Ok(Message::Close(c)) => break Err(anyhow::anyhow!("server closed: {c:?}")),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e)) if e.kind() == ErrorKind::WouldBlock => break Ok(()),
            Err(e) => break Err(anyhow::anyhow!("read: {e}")),
        }
    };
    set_nb(ws, false);
    r
}

/// Connect, authenticate if there is a token, and advertise the topic.
fn open(args: &MasterSimArgs, token: Option<&str>, flavour: Flavour) -> anyhow::Result<Ws> {
    let (mut ws, _) = tungstenite::connect(args.url.as_str())
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.url))?;
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_nodelay(true)?;
    }
    if let Some(t) = token {
        ws.send(Message::text(auth_token_frame(t)))?;
    }
    ws.send(Message::text(advertise_frame(
        &args.topic,
        MsgKind::PoseStamped.type_name(flavour),
    )))?;
    Ok(ws)
}

/// Try to connect again until it works or the run's time is up (`None`); the delay
/// between tries doubles from 0.1 s to 2 s, so a server that is down costs no busy loop.
fn reopen(
    args: &MasterSimArgs,
    token: Option<&str>,
    flavour: Flavour,
    start: Instant,
    duration: f64,
) -> Option<Ws> {
    let mut delay = Duration::from_millis(100);
    loop {
        if duration > 0.0 && start.elapsed().as_secs_f64() >= duration {
            return None;
        }
        std::thread::sleep(delay);
        match open(args, token, flavour) {
            Ok(ws) => return Some(ws),
            Err(e) => {
                delay = (delay * 2).min(Duration::from_secs(2));
                eprintln!("iom-viz master-sim: {e}; trying again in {delay:?}");
            }
        }
    }
}

/// Run `iom-viz master-sim`.
pub fn run_master_sim(args: &MasterSimArgs) -> anyhow::Result<ExitCode> {
    if !(args.rate.is_finite() && args.rate > 0.0 && args.rate <= 100_000.0) {
        anyhow::bail!("--rate must be in (0, 100000]");
    }
    let flavour = if args.ros2 {
        Flavour::Ros2
    } else {
        Flavour::Ros1
    };
    let token = args.token.clone().or_else(|| {
        std::env::var("IOM_VIZ_TOKEN")
            .ok()
            .filter(|t| !t.is_empty())
    });
    let mut ws = open(args, token.as_deref(), flavour)?;
    let mut reconnects = 0u64;
    eprintln!(
        "iom-viz master-sim: {} at {} Hz on {} ({})",
        args.script, args.rate, args.topic, args.url
    );
    let duration = args
        .duration
        .unwrap_or_else(|| args.script.duration().unwrap_or(10.0));
    let mut pacer = Pacer::new(args.rate, Duration::from_micros(args.spin_us));
    let start = Instant::now();
    let mut last_drain = start;
    let mut quiet_after = 20u32;
    let mut late = 0u64;
    let mut sent = 0u64;
    loop {
        if args.count.is_some_and(|n| sent >= n)
            || (duration > 0.0 && start.elapsed().as_secs_f64() >= duration)
        {
            break;
        }
        let (k, deadline) = pacer.wait();
        if deadline.elapsed() > pacer.period() {
            late += 1;
        }
        let t = k as f64 / args.rate;
        let (p, r) = args.script.pose_at(t);
        let stamp = Stamp::from_nanos(
            SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map(|d| d.as_nanos())
                .unwrap_or(0),
        );
        let header = Header {
            seq: Some(k as u32),
            stamp,
            frame_id: args.frame_id.clone(),
        };
        let frame = Message::text(pose_stamped_frame(&args.topic, &header, &p, &r, flavour));
        let mut result = ws.send(frame).map_err(anyhow::Error::from);
        if result.is_ok() && last_drain.elapsed() > Duration::from_millis(100) {
            last_drain = Instant::now();
            result = drain(&mut ws, &mut quiet_after);
        }
        match result {
            Ok(()) => sent += 1,
            Err(e) if args.reconnect => {
                eprintln!("iom-viz master-sim: connection lost ({e}); reconnecting");
                match reopen(args, token.as_deref(), flavour, start, duration) {
                    Some(n) => {
                        ws = n;
                        reconnects += 1;
                        quiet_after = 20;
                        eprintln!("iom-viz master-sim: reconnected to {}", args.url);
                    }
                    None => break,
                }
            }
            Err(e) => return Err(e),
        }
    }
    let secs = start.elapsed().as_secs_f64();
    let _ = drain(&mut ws, &mut quiet_after);
    let _ = ws.close(None);
    let _ = ws.flush();
    eprintln!(
        "iom-viz master-sim: sent {sent} samples in {secs:.3} s ({:.1} Hz), {late} more than one period late{}",
        sent as f64 / secs.max(1e-9),
        if args.reconnect {
            format!(", {reconnects} reconnects")
        } else {
            String::new()
        }
    );
    Ok(ExitCode::SUCCESS)
}
