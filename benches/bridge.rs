//! Latency of the bridge deployment against the node inside the server, in the same run:
//! from a master sample's send to the arrival of the desired pose computed from it, over
//! loopback, at 1 kHz.
//!
//! - `serve` (baseline): the publisher sends `/iom/master_pose` to the server, whose own
//!   node maps it and sends `/iom/slave_pose_desired` to the subscriber.
//! - `bridge`: the same server only relays: `/haption/pose` to a [`Bridge`] (its own thread
//!   and single-threaded runtime, as `iom-viz bridge` runs), which maps it and publishes
//!   `/teleop/desired`, relayed to the subscriber. Two more websocket hops than `serve`.
//!
//! Both map with the session engine (IOM, Teleop-Man at home). The server runs 2 sleeping
//! worker threads (`iom-viz serve`'s default); subscriber and publisher are blocking
//! tungstenite clients on their own threads. The two paths alternate over
//! `IOM_BENCH_RUNS` runs (default 3) of 3 s each (`IOM_BENCH_QUICK=1`: 0.5 s), and each
//! run prints its bridge/serve ratios.

use std::net::TcpStream;
use std::thread;
use std::time::{Duration, Instant};

use iom_viz::geometry::Method;
use iom_viz::net::bridge::{Bridge, BridgeConfig};
use iom_viz::net::engine::SessionEngine;
use iom_viz::net::node::{Node, NodeConfig};
use iom_viz::net::pace::Pacer;
use iom_viz::net::protocol::{Flavour, Header, Stamp, pose_stamped_frame};
use iom_viz::net::reconnect::ReconnectPolicy;
use iom_viz::net::server::{RunningServer, ServerConfig};
use iom_viz::robot::TeleopMan;
use iom_viz::session::SessionConfig;
use iom_viz::session::script::motion::BuiltinMotion;
use serde::Deserialize;
use tokio_tungstenite::tungstenite::stream::MaybeTlsStream;
use tokio_tungstenite::tungstenite::{self, Message, WebSocket};

type Ws = WebSocket<MaybeTlsStream<TcpStream>>;

const RATE_HZ: f64 = 1000.0;
/// The seq of the readiness probes (never a measured sample's).
const PROBE: u32 = u32::MAX;

fn connect(url: &str) -> Ws {
    let (mut ws, _) = tungstenite::connect(url).expect("connect");
    if let MaybeTlsStream::Plain(s) = ws.get_mut() {
        s.set_nodelay(true).expect("nodelay");
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .expect("read timeout");
    }
    ws
}

fn engine() -> Box<SessionEngine> {
    Box::new(
        SessionEngine::new(
            SessionConfig::default(),
            Method::Iom,
            TeleopMan::HOME,
            SessionEngine::default_joint_names(),
        )
        .expect("engine"),
    )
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

/// Latencies (µs, sorted) of `n` samples sent on `topic`, received on `sub_topic`.
fn measure(url: &str, topic: &str, sub_topic: &'static str, n: usize) -> Vec<f64> {
    let mut sub = connect(url);
    sub.send(Message::text(format!(
        r#"{{"op":"subscribe","topic":"{sub_topic}"}}"#
    )))
    .expect("subscribe");
    let mut publ = connect(url);
    publ.send(Message::text(format!(
        r#"{{"op":"advertise","topic":"{topic}","type":"geometry_msgs/PoseStamped"}}"#
    )))
    .expect("advertise");
    let frame = |seq: u32, k: usize| {
        let (p, r) = BuiltinMotion::Smooth.pose_at(k as f64 / RATE_HZ);
        let h = Header {
            seq: Some(seq),
            stamp: Stamp::from_nanos(1_000_000 * k as u128),
            frame_id: "master".into(),
        };
        pose_stamped_frame(topic, &h, &p, &r, Flavour::Ros1)
    };
    // Probes until one comes back: the subscription and the bridge are in place.
    let t0 = Instant::now();
    'ready: loop {
        assert!(t0.elapsed() < Duration::from_secs(10), "no probe came back");
        publ.send(Message::text(frame(PROBE, 0))).expect("probe");
        let until = Instant::now() + Duration::from_millis(50);
        while Instant::now() < until {
            if let Ok(Message::Text(t)) = sub.read()
                && let Ok(f) = serde_json::from_str::<Frame>(&t)
                && f.topic == sub_topic
                && f.msg.header.seq == PROBE
            {
                break 'ready;
            }
        }
    }
    let reader = thread::spawn(move || {
        let mut recv: Vec<Option<Instant>> = vec![None; n];
        let (mut got, mut idle) = (0, 0);
        while got < n && idle < 25 {
            match sub.read() {
                Ok(Message::Text(t)) => {
                    let now = Instant::now();
                    idle = 0;
                    if let Ok(f) = serde_json::from_str::<Frame>(&t)
                        && f.topic == sub_topic
                        && let Some(slot) = recv.get_mut(f.msg.header.seq as usize)
                        && slot.is_none()
                    {
                        *slot = Some(now);
                        got += 1;
                    }
                }
                Ok(_) => {}
                // A read timeout (200 ms): 5 s without frames ends the run.
                Err(_) => idle += 1,
            }
        }
        recv
    });
    let frames: Vec<String> = (0..n).map(|k| frame(k as u32, k + 1)).collect();
    let mut sent = Vec::with_capacity(n);
    let mut pacer = Pacer::new(RATE_HZ, Duration::ZERO);
    for f in frames {
        pacer.wait();
        sent.push(Instant::now());
        publ.send(Message::text(f)).expect("send");
    }
    let recv = reader.join().expect("subscriber");
    let _ = publ.close(None);
    let mut lat: Vec<f64> = recv
        .iter()
        .zip(&sent)
        .filter_map(|(r, s)| r.map(|r| r.duration_since(*s).as_secs_f64() * 1e6))
        .collect();
    assert_eq!(lat.len(), n, "every sample's desired pose arrived");
    lat.sort_by(f64::total_cmp);
    lat
}

fn pct(v: &[f64], p: f64) -> f64 {
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// A bridge on its own thread, connected to `url`; dropping the sender stops it.
fn spawn_bridge(url: &str) -> (tokio::sync::oneshot::Sender<()>, thread::JoinHandle<()>) {
    let cfg = BridgeConfig {
        url: url.to_string(),
        token: None,
        master_topic: "/haption/pose".into(),
        joints_topic: None,
        desired_topic: "/teleop/desired".into(),
        slave_topic: None,
        mapping_topic: None,
        flavour: Flavour::Ros1,
        reconnect: ReconnectPolicy::default(),
        max_frame_bytes: 1 << 20,
    };
    let node = Node::new(
        engine(),
        NodeConfig {
            topics: cfg.topics(),
            ..Default::default()
        },
    );
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let t = thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        let mut bridge = Bridge::new(cfg, node);
        rt.block_on(bridge.run(
            async {
                let _ = rx.await;
            },
            &mut |_| {},
        ));
    });
    (tx, t)
}

fn main() {
    // `cargo bench` passes `--bench`; this binary has no options of its own.
    let quick = std::env::var("IOM_BENCH_QUICK").is_ok_and(|v| v == "1");
    let runs: usize = std::env::var("IOM_BENCH_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let n = if quick { 500 } else { 3000 };
    println!(
        "bridge vs serve latency, {RATE_HZ} Hz, {n} samples per row, {runs} runs; load {}",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
    println!("| run | path | p50 (µs) | p99 (µs) | max (µs) |");
    println!("|---|---|---:|---:|---:|");
    let mut ratios = Vec::new();
    for run in 1..=runs {
        let cfg = ServerConfig {
            bind: "127.0.0.1:0".parse().unwrap(),
            ..Default::default()
        };
        let server = RunningServer::spawn(cfg, engine(), 2).expect("server");
        let url = format!("ws://{}", server.handle().local_addr());
        let (stop, bridge) = spawn_bridge(&url);
        // Alternate the order, so that neither path always runs on a warmer machine.
        let mut rows = [("serve", Vec::new()), ("bridge", Vec::new())];
        let order: [usize; 2] = if run % 2 == 1 { [0, 1] } else { [1, 0] };
        for i in order {
            rows[i].1 = match i {
                0 => measure(&url, "/iom/master_pose", "/iom/slave_pose_desired", n),
                _ => measure(&url, "/haption/pose", "/teleop/desired", n),
            };
        }
        for (name, lat) in &rows {
            println!(
                "| {run} | {name} | {:.1} | {:.1} | {:.1} |",
                pct(lat, 0.5),
                pct(lat, 0.99),
                pct(lat, 1.0)
            );
        }
        let (s, b) = (&rows[0].1, &rows[1].1);
        ratios.push((pct(b, 0.5) / pct(s, 0.5), pct(b, 0.99) / pct(s, 0.99)));
        drop(stop);
        bridge.join().expect("bridge");
        server.stop();
    }
    println!();
    println!("| run | bridge/serve p50 | bridge/serve p99 |");
    println!("|---|---:|---:|");
    for (i, (p50, p99)) in ratios.iter().enumerate() {
        println!("| {} | {p50:.2} | {p99:.2} |", i + 1);
    }
    println!(
        "load after: {}",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim()
    );
}
