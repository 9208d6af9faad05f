//! Latency of the node over loopback: from a master sample's send to the matching
//! `/iom/slave_pose_desired` at a subscriber, p50 / p99 / max at 1 kHz and 10 kHz, and the
//! highest sustained rate with no drops. Baseline in the same run: the same server relaying
//! the same frame on a plain topic (no decoding into a pose, no mapping), so the ratio is
//! the node's own cost.
//!
//! `cargo bench --bench latency` (`IOM_BENCH_QUICK=1` for a short run,
//! `IOM_BENCH_MODES=threads|busy` for one server mode, `IOM_BENCH_RATES=1000,...`;
//! `IOM_BENCH_SETTLE=5`: only the goal node p99 ≤ relay p99 + 20 µs, busy-poll server and
//! polling subscriber, over 5 runs; `IOM_BENCH_RECORD=5`: what `serve --record` adds, node
//! p99 with and without the recorder, over 5 runs; `IOM_BENCH_RERUN=5`: the same for
//! `serve --rerun save=FILE.rrd`, needs the `rerun` feature).
//! Publisher and subscriber are tungstenite clients on their own threads; the server runs
//! on its own runtime, either 2 sleeping worker threads (`iom-viz serve`) or one
//! busy-polling thread (`iom-viz serve --busy-poll`). The subscriber either blocks in
//! `read` (it pays a wake-up per frame, like the node) or polls a non-blocking socket (as
//! a real-time slave loop polls its inputs), which leaves the node's own latency.

use std::net::TcpStream;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::{Duration, Instant};

use iom_viz::geometry::Method;
use iom_viz::net::engine::SessionEngine;
use iom_viz::net::pace::Pacer;
use iom_viz::net::protocol::{Flavour, Header, Stamp, pose_stamped_frame};
use iom_viz::net::server::{RunningServer, RuntimeMode, ServerConfig, pin_current_thread};
use iom_viz::robot::TeleopMan;
use iom_viz::session::SessionConfig;
use iom_viz::session::script::motion::BuiltinMotion;
use serde::Deserialize;
use tokio_tungstenite::tungstenite::stream::MaybeTlsStream;
use tokio_tungstenite::tungstenite::{self, Message, WebSocket};

type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

fn connect(url: &str) -> Ws {
    let (mut ws, _) = tungstenite::connect(url).expect("connect");
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_nodelay(true).expect("nodelay");
    }
    ws
}

#[derive(Deserialize)]
struct Frame {
    topic: String,
    msg: Msg,
}
#[derive(Deserialize)]
struct Msg {
    header: Hdr,
}
#[derive(Deserialize)]
struct Hdr {
    seq: u32,
}

struct Run {
    rate: f64,
    sent: usize,
    received: usize,
    dropped: u64,
    achieved_hz: f64,
    lat_us: Vec<f64>,
}

impl Run {
    fn pct(&self, p: f64) -> f64 {
        if self.lat_us.is_empty() {
            return f64::NAN;
        }
        let i = ((self.lat_us.len() - 1) as f64 * p).round() as usize;
        self.lat_us[i]
    }
    fn clean(&self) -> bool {
        self.received == self.sent && self.dropped == 0
    }
}

fn one_run(
    url: &str,
    (topic, sub_topic): (&'static str, &'static str),
    server: &RunningServer,
    rate: f64,
    n: usize,
    spin_sub: bool,
    client_cpu: Option<usize>,
) -> Run {
    let dropped0 = server.handle().stats().dropped;
    // Subscriber.
    let mut sub = connect(url);
    sub.send(Message::text(format!(
        r#"{{"op":"subscribe","topic":"{sub_topic}"}}"#
    )))
    .expect("subscribe");
    let ready = Arc::new(AtomicBool::new(false));
    let url_s = url.to_string();
    // A publisher connection that advertises the relay topic (harmless for the node topic).
    let mut publ = connect(&url_s);
    publ.send(Message::text(format!(
        r#"{{"op":"advertise","topic":"{topic}","type":"geometry_msgs/PoseStamped"}}"#
    )))
    .expect("advertise");
    // Wait until the subscription is in place: publish probes until one comes back.
    let sub_thread = {
        let ready = ready.clone();
        thread::spawn(move || {
            if let Some(c) = client_cpu {
                pin_current_thread(c).expect("pin subscriber");
            }
            let mut recv: Vec<Option<Instant>> = vec![None; n];
            let mut got = 0usize;
            if let MaybeTlsStream::Plain(s) = sub.get_mut() {
                if spin_sub {
                    s.set_nonblocking(true).ok();
                } else {
                    s.set_read_timeout(Some(Duration::from_millis(500))).ok();
                }
            }
            let mut idle_since: Option<Instant> = None;
            loop {
                match sub.read() {
                    Ok(Message::Text(t)) => {
                        let now = Instant::now();
                        idle_since = None;
                        if let Ok(f) = serde_json::from_str::<Frame>(&t) {
                            if f.topic != sub_topic {
                                continue;
                            }
                            let k = f.msg.header.seq as usize;
                            if k == u32::MAX as usize {
                                ready.store(true, Ordering::Release);
                                continue;
                            }
                            if k < n && recv[k].is_none() {
                                recv[k] = Some(now);
                                got += 1;
                                if got == n {
                                    break;
                                }
                            }
                        }
                    }
                    Ok(_) => {}
                    Err(tungstenite::Error::Io(e))
                        if e.kind() == std::io::ErrorKind::WouldBlock
                            || e.kind() == std::io::ErrorKind::TimedOut =>
                    {
                        if spin_sub {
                            std::hint::spin_loop();
                        }
                        let t = *idle_since.get_or_insert_with(Instant::now);
                        if ready.load(Ordering::Acquire) && t.elapsed() > Duration::from_secs(2) {
                            break;
                        }
                        if t.elapsed() > Duration::from_secs(20) {
                            break;
                        }
                    }
                    Err(_) => break,
                }
            }
            let _ = sub.close(None);
            recv
        })
    };
    let (p, r) = BuiltinMotion::Smooth.pose_at(0.0);
    let probe = |ws: &mut Ws| {
        let h = Header {
            seq: Some(u32::MAX),
            stamp: Stamp::default(),
            frame_id: String::new(),
        };
        ws.send(Message::text(pose_stamped_frame(
            topic,
            &h,
            &p,
            &r,
            Flavour::Ros1,
        )))
        .expect("probe");
    };
    let t0 = Instant::now();
    while !ready.load(Ordering::Acquire) && t0.elapsed() < Duration::from_secs(5) {
        probe(&mut publ);
        thread::sleep(Duration::from_millis(20));
    }
    // Pre-build the frames: the measured path starts at the send.
    let frames: Vec<String> = (0..n)
        .map(|k| {
            let (p, r) = BuiltinMotion::Smooth.pose_at(k as f64 / rate);
            let h = Header {
                seq: Some(k as u32),
                stamp: Stamp::from_nanos(k as u128),
                frame_id: "master".into(),
            };
            pose_stamped_frame(topic, &h, &p, &r, Flavour::Ros1)
        })
        .collect();
    let mut sent_at = Vec::with_capacity(n);
    let mut pacer = Pacer::new(rate, Duration::ZERO);
    let start = Instant::now();
    for f in frames {
        pacer.wait();
        sent_at.push(Instant::now());
        publ.send(Message::text(f)).expect("send");
    }
    let achieved_hz = n as f64 / start.elapsed().as_secs_f64();
    let recv = sub_thread.join().expect("subscriber");
    let _ = publ.close(None);
    if std::env::var("IOM_BENCH_TAIL").is_ok_and(|v| v == "1") && sub_topic != topic {
        let at = ENGINE_AT.get().unwrap().lock().unwrap().clone();
        let mut eng: Vec<Option<Instant>> = vec![None; n];
        for (k, t) in at {
            if (k as usize) < n {
                eng[k as usize] = Some(t);
            }
        }
        let mut split: Vec<(f64, f64)> = (0..n)
            .filter_map(|k| {
                let (e, r) = (eng[k]?, recv[k]?);
                Some((
                    e.duration_since(sent_at[k]).as_secs_f64() * 1e6,
                    r.duration_since(e).as_secs_f64() * 1e6,
                ))
            })
            .collect();
        split.sort_by(|a, b| (b.0 + b.1).total_cmp(&(a.0 + a.1)));
        let v: Vec<String> = split
            .iter()
            .take(15)
            .map(|(a, b)| format!("{a:.0}+{b:.0}"))
            .collect();
        println!(
            "  slowest as send→engine + engine→subscriber (µs): {}",
            v.join(" ")
        );
        ENGINE_AT.get().unwrap().lock().unwrap().clear();
    }
    let mut lat_us: Vec<f64> = recv
        .iter()
        .zip(&sent_at)
        .filter_map(|(r, s)| r.map(|r| r.duration_since(*s).as_secs_f64() * 1e6))
        .collect();
    lat_us.sort_by(f64::total_cmp);
    Run {
        rate,
        sent: n,
        received: lat_us.len(),
        dropped: server.handle().stats().dropped - dropped0,
        achieved_hz,
        lat_us,
    }
}

/// The node's work per sample without sockets or scheduling: parse the frame, decode the
/// pose, one session step, serialise the R_sd frame — what the server does under its lock.
fn processing_cost() {
    use iom_viz::net::engine::{NodeEngine, StampedMasterSample};
    use iom_viz::net::protocol::{ClientOp, decode_pose_stamped, parse_request};
    let mut engine = SessionEngine::new(
        SessionConfig::default(),
        Method::Iom,
        TeleopMan::HOME,
        SessionEngine::default_joint_names(),
    )
    .expect("engine");
    let n = 20_000usize;
    let frames: Vec<String> = (0..n)
        .map(|k| {
            let (p, r) = BuiltinMotion::Smooth.pose_at(k as f64 * 1e-3);
            let h = Header {
                seq: Some(k as u32),
                stamp: Stamp::from_nanos(k as u128 * 1_000_000),
                frame_id: "master".into(),
            };
            pose_stamped_frame("/iom/master_pose", &h, &p, &r, Flavour::Ros1)
        })
        .collect();
    let mut per = Vec::with_capacity(n);
    let mut bytes = 0usize;
    for f in &frames {
        let t = Instant::now();
        let Ok(ClientOp::Publish { msg, .. }) = parse_request(f) else {
            panic!("bench frame")
        };
        let pose = decode_pose_stamped(msg, Stamp::default()).expect("pose");
        let s = StampedMasterSample {
            header: pose.header,
            p_m: pose.position,
            r_m: pose.orientation,
        };
        let out = engine.step(&s).expect("step");
        let text = pose_stamped_frame(
            "/iom/slave_pose_desired",
            &s.header,
            &out.map.p_sd,
            &out.map.r_sd,
            Flavour::Ros1,
        );
        bytes += text.len();
        per.push(t.elapsed().as_secs_f64() * 1e6);
    }
    per.sort_by(f64::total_cmp);
    println!(
        "processing per sample (parse + decode + session step + serialise, no sockets): \
         p50 {:.1} µs, p99 {:.1} µs ({} B/frame)",
        per[n / 2],
        per[n * 99 / 100],
        bytes / n
    );
}

/// Wraps the engine to note when each sample reaches it (splits the latency into
/// send → engine and engine → subscriber).
struct Probe {
    inner: SessionEngine,
    at: Arrivals,
}

impl iom_viz::net::engine::NodeEngine for Probe {
    fn method(&self) -> Method {
        self.inner.method()
    }
    fn step(
        &mut self,
        s: &iom_viz::net::engine::StampedMasterSample,
    ) -> Result<iom_viz::net::engine::EngineOutput, iom_viz::net::engine::EngineError> {
        if let Some(k) = s.header.seq {
            self.at.lock().unwrap().push((k, Instant::now()));
        }
        self.inner.step(s)
    }
    fn joint_states(
        &mut self,
        js: &iom_viz::net::protocol::JointState,
    ) -> Result<String, iom_viz::net::engine::EngineError> {
        self.inner.joint_states(js)
    }
    fn reclutch(&mut self) {
        self.inner.reclutch()
    }
    fn describe(&self) -> String {
        self.inner.describe()
    }
}

/// When each sample (by seq) reached the engine.
type Arrivals = Arc<std::sync::Mutex<Vec<(u32, Instant)>>>;

static ENGINE_AT: std::sync::OnceLock<Arrivals> = std::sync::OnceLock::new();

const RELAY: (&str, &str) = ("/bench/relay", "/bench/relay");
const NODE: (&str, &str) = ("/iom/master_pose", "/iom/slave_pose_desired");

/// The engine every run maps with: the session engine, IOM, the Teleop-Man at home.
fn bench_engine() -> SessionEngine {
    SessionEngine::new(
        SessionConfig::default(),
        Method::Iom,
        TeleopMan::HOME,
        SessionEngine::default_joint_names(),
    )
    .expect("engine")
}

/// A loopback server whose input never goes stale during a bench: runs follow each other
/// closely, and a held (stale) R_sd from the previous run must not land in the next one.
fn bench_config() -> ServerConfig {
    ServerConfig {
        bind: "127.0.0.1:0".parse().expect("addr"),
        node: iom_viz::net::node::NodeConfig {
            stale_timeout_ns: 600_000_000_000,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// One server configuration of the run.
fn bench_mode(mode: RuntimeMode, secs: f64, tail: bool, rates: &[f64], results: &mut Vec<String>) {
    let at = ENGINE_AT.get_or_init(Default::default).clone();
    let engine = Probe {
        inner: bench_engine(),
        at,
    };
    let server = RunningServer::spawn_with(bench_config(), Box::new(engine), mode).expect("server");
    let url = format!("ws://{}", server.handle().local_addr());
    // Pinned server: the publisher (this thread) and the subscriber share the other CPU,
    // so nothing of the bench time-slices the server's core.
    let client_cpu = match mode {
        RuntimeMode::BusyPoll { cpu: Some(c) } => Some(if c == 0 { 1 } else { 0 }),
        _ => None,
    };
    if let Some(c) = client_cpu {
        pin_current_thread(c).expect("pin publisher");
    }
    let server_name = match mode {
        RuntimeMode::Threads(n) => format!("{n} thread(s)"),
        RuntimeMode::BusyPoll { cpu: None } => "busy-poll".to_string(),
        RuntimeMode::BusyPoll { cpu: Some(c) } => format!("busy-poll, pinned to CPU {c}"),
    };
    let show = |name: &str, sub: &str, r: &Run| {
        if tail {
            let big: Vec<String> = r
                .lat_us
                .iter()
                .rev()
                .take(40)
                .map(|x| format!("{x:.0}"))
                .collect();
            println!("  slowest 40 (µs): {}", big.join(" "));
        }
        println!(
            "| {server_name} | {sub} | {name} | {} | {:.0} | {} | {} | {} | {:.1} | {:.1} | {:.1} |",
            r.rate,
            r.achieved_hz,
            r.sent,
            r.received,
            r.dropped,
            r.pct(0.5),
            r.pct(0.99),
            r.lat_us.last().copied().unwrap_or(f64::NAN)
        );
    };
    for (spin_sub, sub) in [(false, "blocking"), (true, "polling")] {
        for &rate in rates {
            let n = (rate * secs) as usize;
            let relay = one_run(&url, RELAY, &server, rate, n, spin_sub, client_cpu);
            show("relay", sub, &relay);
            let node = one_run(&url, NODE, &server, rate, n, spin_sub, client_cpu);
            show("node", sub, &node);
            results.push(format!(
                "{server_name}, {sub} subscriber, {rate} Hz: node/relay p50 {:.2}, p99 {:.2}",
                node.pct(0.5) / relay.pct(0.5),
                node.pct(0.99) / relay.pct(0.99)
            ));
        }
    }
    // Highest sustained rate with no drops: double until a run loses something.
    let mut best = None;
    let mut rate = 10_000.0;
    while rate <= 100_000.0 {
        let n = (rate * secs) as usize;
        let r = one_run(&url, NODE, &server, rate, n, false, client_cpu);
        show("node (sweep)", "blocking", &r);
        // "Sustained" also means the publisher really reached the rate.
        if r.clean() && r.achieved_hz >= 0.95 * rate {
            best = Some(rate);
            rate *= 2.0;
        } else {
            break;
        }
    }
    results.push(match best {
        Some(b) => format!("{server_name}: highest sustained rate with no drops: {b} Hz"),
        None => format!("{server_name}: highest sustained rate with no drops: below 10000 Hz"),
    });
    server.stop();
}

/// Node p50/p99 at 1 kHz without and with a tap, one fresh server per run (busy-poll,
/// polling subscriber), alternating which goes first. `attach(run)` gives the tap and
/// what finishes it; `finish` takes that after the run; `row` prints the run's row from
/// the two runs and what `finish` returned.
#[cfg(any(feature = "recordings", feature = "rerun"))]
fn tap_cost<H, T>(
    runs: usize,
    secs: f64,
    attach: impl Fn(usize) -> (Box<dyn iom_viz::net::node::NodeTap>, H),
    finish: impl Fn(H) -> T,
    mut row: impl FnMut(usize, &Run, &Run, &T),
) {
    for run in 1..=runs {
        let server = RunningServer::spawn_with(
            bench_config(),
            Box::new(bench_engine()),
            RuntimeMode::BusyPoll { cpu: None },
        )
        .expect("server");
        let url = format!("ws://{}", server.handle().local_addr());
        let n = (1000.0 * secs) as usize;
        let with = |server: &RunningServer| {
            let (tap, h) = attach(run);
            server.handle().set_tap(Some(tap));
            let r = one_run(&url, NODE, server, 1000.0, n, true, None);
            drop(server.handle().set_tap(None));
            (r, finish(h))
        };
        let (without, (with_run, totals)) = if run % 2 == 1 {
            let a = one_run(&url, NODE, &server, 1000.0, n, true, None);
            (a, with(&server))
        } else {
            let b = with(&server);
            (one_run(&url, NODE, &server, 1000.0, n, true, None), b)
        };
        row(run, &without, &with_run, &totals);
        server.stop();
    }
}

/// What `serve --record` costs the sample path ([`tap_cost`] with the recorder tap); the
/// goal is ≤ 5 µs added to p99.
#[cfg(feature = "recordings")]
fn record_cost(runs: usize, secs: f64) {
    println!(
        "recording cost: node at 1 kHz, busy-poll server, polling subscriber, without and with the recorder tap, {runs} runs, {secs} s per row\n"
    );
    println!(
        "| run | without p50 (µs) | without p99 (µs) | with p50 (µs) | with p99 (µs) | with − without p99 (µs) | records dropped |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|");
    let dir = std::env::temp_dir().join(format!("iom-bench-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    tap_cost(
        runs,
        secs,
        |run| {
            let (tap, rec) = iom_viz::formats::recorder::start(
                &dir.join(format!("run{run}.mcap")),
                &iom_viz::recording::RecordingMeta::default(),
                "iom",
                // As `serve --record` writes by default.
                Some(iom_viz::formats::mcap_native::OUTPUTS_HZ),
            )
            .expect("recorder");
            (Box::new(tap) as Box<dyn iom_viz::net::node::NodeTap>, rec)
        },
        |rec| rec.finish(),
        |run, without, with_run, totals| {
            println!(
                "| {run} | {:.1} | {:.1} | {:.1} | {:.1} | {:+.1} | {} |",
                without.pct(0.5),
                without.pct(0.99),
                with_run.pct(0.5),
                with_run.pct(0.99),
                with_run.pct(0.99) - without.pct(0.99),
                totals.dropped,
            );
        },
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// What `serve --rerun save=FILE.rrd` costs the sample path ([`tap_cost`] with the Rerun
/// tap).
#[cfg(feature = "rerun")]
fn rerun_cost(runs: usize, secs: f64) {
    use iom_viz::rerun_log::SinkOptions;
    use iom_viz::rerun_log::live::{self, LiveTarget};
    println!(
        "rerun cost: node at 1 kHz, busy-poll server, polling subscriber, without and with the Rerun tap (save=FILE.rrd), {runs} runs, {secs} s per row\n"
    );
    println!(
        "| run | without p50 (µs) | without p99 (µs) | with p50 (µs) | with p99 (µs) | with − without p99 (µs) | with / without p99 | steps logged | records dropped |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let dir = std::env::temp_dir().join(format!("iom-bench-rerun-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    tap_cost(
        runs,
        secs,
        |run| {
            let (tap, h) = live::start(
                &LiveTarget::Save(dir.join(format!("run{run}.rrd"))),
                Method::Iom,
                SinkOptions::live(),
                Box::new(|m: &str| eprintln!("{m}")),
            )
            .expect("rerun tap");
            (Box::new(tap) as Box<dyn iom_viz::net::node::NodeTap>, h)
        },
        |h| h.finish(Duration::from_secs(60)),
        |run, without, with_run, totals| {
            if let Some(e) = &totals.error {
                eprintln!("run {run}: {e}");
            }
            println!(
                "| {run} | {:.1} | {:.1} | {:.1} | {:.1} | {:+.1} | {:.2} | {} | {} |",
                without.pct(0.5),
                without.pct(0.99),
                with_run.pct(0.5),
                with_run.pct(0.99),
                with_run.pct(0.99) - without.pct(0.99),
                with_run.pct(0.99) / without.pct(0.99),
                totals.logged,
                totals.dropped,
            );
        },
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The latency goal settled as a difference in the same run: node p99 ≤ relay p99 + 20 µs,
/// for the busy-poll server and a polling subscriber, at each rate, over `runs` runs, each
/// on a fresh server. Within a run relay and node alternate which goes first, so a drift of
/// the machine's load during a run does not always favour the same path.
fn settle(runs: usize, secs: f64, rates: &[f64]) {
    const BUDGET_US: f64 = 20.0;
    println!(
        "settling: node p99 <= relay p99 + {BUDGET_US} µs, busy-poll server, polling subscriber, {runs} runs, {secs} s per row\n"
    );
    println!(
        "| run | rate (Hz) | relay p50 (µs) | relay p99 (µs) | node p50 (µs) | node p99 (µs) | node − relay p99 (µs) | met | drops (relay, node) |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---|---|");
    let mut met = 0usize;
    let mut total = 0usize;
    for run in 1..=runs {
        let server = RunningServer::spawn_with(
            bench_config(),
            Box::new(bench_engine()),
            RuntimeMode::BusyPoll { cpu: None },
        )
        .expect("server");
        let url = format!("ws://{}", server.handle().local_addr());
        for &rate in rates {
            let n = (rate * secs) as usize;
            let (relay, node) = if run % 2 == 1 {
                let r = one_run(&url, RELAY, &server, rate, n, true, None);
                (r, one_run(&url, NODE, &server, rate, n, true, None))
            } else {
                let nd = one_run(&url, NODE, &server, rate, n, true, None);
                (one_run(&url, RELAY, &server, rate, n, true, None), nd)
            };
            let diff = node.pct(0.99) - relay.pct(0.99);
            let ok = diff <= BUDGET_US && relay.clean() && node.clean();
            met += usize::from(ok);
            total += 1;
            println!(
                "| {run} | {rate} | {:.1} | {:.1} | {:.1} | {:.1} | {:+.1} | {} | {}, {} |",
                relay.pct(0.5),
                relay.pct(0.99),
                node.pct(0.5),
                node.pct(0.99),
                diff,
                if ok { "yes" } else { "no" },
                relay.sent - relay.received,
                node.sent - node.received,
            );
        }
        server.stop();
    }
    println!("\nmet in {met} of {total} (run, rate) pairs");
}

fn main() {
    let quick = std::env::var("IOM_BENCH_QUICK").is_ok_and(|v| v == "1");
    let secs = if quick { 0.5 } else { 3.0 };
    let rates_env: Option<Vec<f64>> = std::env::var("IOM_BENCH_RATES")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect());
    #[cfg(feature = "recordings")]
    if let Some(runs) = std::env::var("IOM_BENCH_RECORD")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        record_cost(runs, secs);
        return;
    }
    #[cfg(feature = "rerun")]
    if let Some(runs) = std::env::var("IOM_BENCH_RERUN")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        rerun_cost(runs, secs);
        return;
    }
    if let Some(runs) = std::env::var("IOM_BENCH_SETTLE")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
    {
        let rates = rates_env.unwrap_or_else(|| vec![1000.0, 10_000.0]);
        settle(runs, secs, &rates);
        return;
    }
    let threads: usize = std::env::var("IOM_BENCH_THREADS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2);
    // `threads`, `busy` or both (default).
    let modes: Vec<RuntimeMode> = match std::env::var("IOM_BENCH_MODES").as_deref() {
        Ok("threads") => vec![RuntimeMode::Threads(threads)],
        Ok("busy") => vec![RuntimeMode::BusyPoll { cpu: None }],
        Ok("pinned") => vec![RuntimeMode::BusyPoll { cpu: Some(1) }],
        _ => vec![
            RuntimeMode::Threads(threads),
            RuntimeMode::BusyPoll { cpu: None },
            RuntimeMode::BusyPoll { cpu: Some(1) },
        ],
    };
    let tail = std::env::var("IOM_BENCH_TAIL").is_ok_and(|v| v == "1");
    let rates: Vec<f64> = rates_env.unwrap_or_else(|| vec![1000.0, 10_000.0]);
    processing_cost();
    println!("latency: send of a master sample -> its frame at a subscriber, loopback");
    println!("node = /iom/master_pose -> session engine (IOM) -> /iom/slave_pose_desired");
    println!("relay = same frame published on a plain topic and relayed (baseline)");
    println!("server: `serve --threads N` (sleeps when idle) or `serve --busy-poll`");
    println!("subscriber: blocking read (sleeps) or polling (non-blocking reads, spins)\n");
    println!(
        "| server | subscriber | path | rate (Hz) | achieved (Hz) | samples | received | dropped | p50 (µs) | p99 (µs) | max (µs) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let mut results = Vec::new();
    for mode in modes {
        bench_mode(mode, secs, tail, &rates, &mut results);
    }
    println!();
    for r in &results {
        println!("{r}");
    }
}
