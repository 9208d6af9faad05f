//! `iom-viz bridge` as a process, connected as a client to a rosbridge server that stands
//! in for the robot's `rosbridge_server`: our server, which relays the topics that are not
//! its own (`/haption/pose` in, `/teleop/desired` and `/teleop/mapping` out), with roslibpy
//! (unchanged) or a plain websocket client as the robot side.
//!
//! - Every desired pose roslibpy receives is what `iom-viz map` (another process, another
//!   code path: the JSON Lines mapper) gives for that master sample, to 1e-9 rad, with the
//!   sample's stamp and seq; when the samples stop the bridge publishes the held R_sd once.
//! - `--record` writes a file that `iom-viz replay` turns into the same desired poses.
//! - The server killed (SIGKILL) and restarted on the same port: the bridge reconnects,
//!   advertises and subscribes again and maps again; a bad pose relayed to it is refused
//!   and counted; SIGTERM stops it with a summary.
//!
//! The roslibpy tests run the server in the test process (the `Server` that `iom-viz serve`
//! runs) so that its per-client stats say when every subscription is in place; the
//! reconnect test runs `iom-viz serve` as a process, to kill it. The tests run one at a
//! time and every wait is bounded. roslibpy comes from IOM_VIZ_PYTHON (default `python3`);
//! without it the roslibpy tests are skipped, unless IOM_VIZ_REQUIRE_ROSLIBPY=1 (or
//! IOM_VIZ_REQUIRE_PY_RECORDINGS=1), which makes them fail.
#![cfg(all(native_net, feature = "cli"))]

#[path = "proc_support/mod.rs"]
mod proc_support;
#[path = "net_support/mod.rs"]
mod support;
use proc_support::{BIN, KillOnDrop};

use std::io::{BufRead, BufReader, Read, Write};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use iom_viz::geometry::so3::{self, rot_from_wxyz};
use iom_viz::net::stats::StatsSnapshot;
use serde_json::{Value, json};
use support::*;

const MASTER: &str = "/haption/pose";
const DESIRED: &str = "/teleop/desired";
const MAPPING: &str = "/teleop/mapping";
/// Agreement with the independent mapping, rad (and m for p_sd).
const TOL: f64 = 1e-9;

/// The process tests share two cores with the rest of the suite: one at a time.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn block_on<F: std::future::Future>(f: F) -> F::Output {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("test runtime")
        .block_on(f)
}

fn python() -> Option<String> {
    let py = std::env::var("IOM_VIZ_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py)
        .args(["-c", "import roslibpy"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    let required = ["IOM_VIZ_REQUIRE_ROSLIBPY", "IOM_VIZ_REQUIRE_PY_RECORDINGS"]
        .iter()
        .any(|v| std::env::var(v).is_ok_and(|v| v == "1"));
    if ok {
        Some(py)
    } else if required {
        panic!("{py} cannot import roslibpy, and IOM_VIZ_REQUIRE_ROSLIBPY=1");
    } else {
        eprintln!("SKIPPED: {py} has no roslibpy (pip install roslibpy; see .ci/test.sh)");
        None
    }
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("iom-viz-bridge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// `iom-viz bridge` with its stderr collected line by line as it comes (to wait on it).
struct BridgeProc {
    child: KillOnDrop,
    err: Arc<Mutex<String>>,
}

impl BridgeProc {
    fn spawn(url: &str, extra: &[&str]) -> BridgeProc {
        let mut child = Command::new(BIN)
            .args([
                "bridge",
                "--connect",
                url,
                "--master-topic",
                MASTER,
                "--desired-topic",
                DESIRED,
            ])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("bridge starts");
        let err = Arc::new(Mutex::new(String::new()));
        let (pipe, sink) = (child.stderr.take().unwrap(), err.clone());
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                let mut s = sink.lock().unwrap();
                s.push_str(&line);
                s.push('\n');
            }
        });
        BridgeProc {
            child: KillOnDrop(child),
            err,
        }
    }

    fn stderr(&self) -> String {
        self.err.lock().unwrap().clone()
    }

    /// Wait (bounded) until the bridge's stderr holds `what` `times` times.
    fn wait_for_line(&mut self, what: &str, times: usize) {
        let deadline = Instant::now() + WAIT;
        while self.stderr().matches(what).count() < times {
            assert!(
                matches!(self.child.0.try_wait(), Ok(None)),
                "the bridge ended; stderr:\n{}",
                self.stderr()
            );
            assert!(
                Instant::now() < deadline,
                "no {what:?} (x{times}) within {WAIT:?}; stderr:\n{}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// SIGTERM, then the exit status (bounded) and the summary line.
    fn stop(mut self) -> String {
        let kill = Command::new("kill")
            .args(["-TERM", &self.child.0.id().to_string()])
            .status()
            .unwrap();
        assert!(kill.success());
        let deadline = Instant::now() + WAIT;
        let status = loop {
            if let Some(s) = self.child.0.try_wait().unwrap() {
                break s;
            }
            assert!(Instant::now() < deadline, "the bridge did not stop");
            std::thread::sleep(Duration::from_millis(20));
        };
        assert!(status.success(), "{status:?}; stderr:\n{}", self.stderr());
        self.wait_for_line("stopped (SIGTERM)", 1);
        self.stderr()
    }
}

/// Poll the server's stats (bounded) until `cond` holds; fail with the script's stderr if
/// the script ends first.
async fn wait_for(
    srv: &Running,
    script: &mut Child,
    what: &str,
    cond: impl Fn(&StatsSnapshot) -> bool,
) {
    let deadline = Instant::now() + WAIT;
    while !cond(&srv.handle.stats()) {
        let running = script.try_wait().expect("wait").is_none();
        if !running || Instant::now() > deadline {
            let _ = script.kill();
            let mut e = String::new();
            let _ = script.stderr.take().unwrap().read_to_string(&mut e);
            panic!("no {what} within {WAIT:?}; script stderr:\n{e}");
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// What roslibpy sent and received.
struct PyRun {
    sent: Vec<Value>,
    desired: Vec<Value>,
    mapping: Vec<Value>,
}

/// roslibpy publishes `n` master poses through `srv` to the bridge (already started with
/// `--mapping-topic MAPPING` and `--stale-ms stale_ms`), one at a time, and collects the
/// bridge's outputs and the held ones after the last sample.
async fn roslibpy_run(py: &str, srv: &Running, n: usize, stale_ms: f64) -> PyRun {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/py/roslibpy_bridge.py");
    let mut child = Command::new(py)
        .args([
            script,
            &srv.addr.port().to_string(),
            &n.to_string(),
            MASTER,
            DESIRED,
            MAPPING,
            &stale_ms.to_string(),
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    let has = |s: &StatsSnapshot, topics: &[&str]| {
        s.per_client.iter().any(|c| {
            topics
                .iter()
                .all(|t| c.subscriptions.iter().any(|x| x == t))
        })
    };
    wait_for(srv, &mut child, "bridge and roslibpy subscriptions", |s| {
        has(s, &[MASTER]) && has(s, &[DESIRED, MAPPING])
    })
    .await;
    writeln!(child.stdin.as_mut().unwrap(), "go").expect("to python");
    let out = tokio::task::spawn_blocking(move || {
        proc_support::output_of(child, Duration::from_secs(60))
    })
    .await
    .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let Some(line) = stdout.lines().last() else {
        panic!(
            "no output; stderr:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    };
    let v: Value = serde_json::from_str(line).expect("summary JSON");
    let list = |k: &str| v[k].as_array().unwrap().clone();
    assert_eq!(
        v["ok"],
        true,
        "no held output after {} samples ({} desired poses, {} reports)",
        list("sent").len(),
        list("desired").len(),
        list("mapping").len()
    );
    PyRun {
        sent: list("sent"),
        desired: list("desired"),
        mapping: list("mapping"),
    }
}

fn orientation(msg: &Value) -> [f64; 4] {
    let o = &msg["pose"]["orientation"];
    ["w", "x", "y", "z"].map(|k| o[k].as_f64().unwrap())
}

fn position(msg: &Value) -> [f64; 3] {
    let p = &msg["pose"]["position"];
    ["x", "y", "z"].map(|k| p[k].as_f64().unwrap())
}

fn stamp_ns(msg: &Value) -> i64 {
    let s = &msg["header"]["stamp"];
    s["secs"].as_i64().unwrap() * 1_000_000_000 + s["nsecs"].as_i64().unwrap()
}

/// The desired pose `d` received (PoseStamped) is the `r_sd`/`p_sd` of a JSON line of
/// `from` (`iom-viz map`, a replay) for sample `k`, to [`TOL`].
fn assert_desired_is(d: &Value, line: &Value, k: usize, from: &str) {
    let r_sd: Vec<f64> = line["r_sd"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let e = angle_between(orientation(d), r_sd.try_into().unwrap());
    assert!(e < TOL, "sample {k}: {e} rad from {from}");
    for (a, b) in position(d).iter().zip(line["p_sd"].as_array().unwrap()) {
        assert!((a - b.as_f64().unwrap()).abs() < TOL, "p_sd of sample {k}");
    }
}

fn angle_between(a: [f64; 4], b: [f64; 4]) -> f64 {
    so3::distance(
        &rot_from_wxyz("a", a).unwrap(),
        &rot_from_wxyz("b", b).unwrap(),
    )
}

/// `iom-viz map --method iom` on `lines`, its output lines.
fn iom_viz_map(lines: &str) -> Vec<Value> {
    let mut child = Command::new(BIN)
        .args(["map", "--method", "iom"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("map starts");
    let mut pipe = child.stdin.take().unwrap();
    let text = lines.to_string();
    let feeder = std::thread::spawn(move || pipe.write_all(text.as_bytes()));
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap().expect("stdin");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The ideal slave with a fixed κ and no eq 30: each desired pose is the IOM mapping of the
/// raw master sample from the previous desired pose (the slave reached it). `iom-viz map`
/// computes the same from those inputs; the held output repeats the last, flagged stale.
#[test]
fn bridge_maps_every_roslibpy_master_pose_as_iom_viz_map_does() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    const N: usize = 40;
    const STALE_MS: f64 = 200.0;
    block_on(async {
        let srv = start(loopback_config(), default_engine()).await;
        let bridge = BridgeProc::spawn(
            &srv.url(),
            &[
                "--mapping-topic",
                MAPPING,
                "--engine",
                "ideal",
                "--kappa",
                "0,0,1",
                "--no-bias",
                "--stale-ms",
                &STALE_MS.to_string(),
            ],
        );
        let run = roslibpy_run(&py, &srv, N, STALE_MS).await;
        assert_eq!(run.sent.len(), N);
        assert_eq!(
            run.desired.len(),
            N + 1,
            "N mapped and one held, nothing more"
        );
        assert_eq!(run.mapping.len(), N + 1);
        let mut lines = String::new();
        for (k, s) in run.sent.iter().enumerate() {
            let r_s = if k == 0 {
                [1.0, 0.0, 0.0, 0.0]
            } else {
                orientation(&run.desired[k - 1])
            };
            lines.push_str(
                &json!({
                    "r_m": orientation(s), "r_s": r_s, "kappa": [0.0, 0.0, 1.0],
                    "p_m": position(s),
                })
                .to_string(),
            );
            lines.push('\n');
        }
        let want = iom_viz_map(&lines);
        assert_eq!(want.len(), N);
        let mut turned = 0.0f64;
        for (k, (d, w)) in run.desired.iter().zip(&want).enumerate() {
            assert_eq!(d["header"]["seq"], k as u64, "the sample's seq");
            assert_eq!(stamp_ns(d), stamp_ns(&run.sent[k]), "the sample's stamp");
            assert_desired_is(d, w, k, "iom-viz map");
            assert_eq!(w["degenerate"], false);
            assert_eq!(run.mapping[k]["stale"], false);
            assert_eq!(run.mapping[k]["header"]["seq"], k as u64);
            turned = turned.max(angle_between(orientation(d), orientation(&run.sent[k])));
        }
        assert!(
            turned > 1e-3,
            "the mapping discarded something: {turned} rad"
        );
        // The held output: the last R_sd and stamp again, the report flagged stale.
        assert_eq!(run.desired[N], run.desired[N - 1]);
        assert_eq!(run.mapping[N]["stale"], true);
        let err = bridge.stop();
        assert!(err.contains("master input stale"), "{err}");
        assert!(
            err.contains(&format!(
                "{N} master samples in, {} desired poses out",
                N + 1
            )),
            "{err}"
        );
        assert!(err.contains("0 refused"), "{err}");
        srv.stop().await;
    });
}

/// `--record` with the session engine: `iom-viz replay` of the file gives the desired poses
/// roslibpy received, with their stamps.
#[cfg(feature = "recordings")]
#[test]
fn bridge_record_replays_to_the_desired_poses_roslibpy_received() {
    let _one = one_at_a_time();
    let Some(py) = python() else { return };
    const N: usize = 40;
    let rec = tmp("bridge.mcap");
    block_on(async {
        let srv = start(loopback_config(), default_engine()).await;
        let bridge = BridgeProc::spawn(
            &srv.url(),
            &[
                "--mapping-topic",
                MAPPING,
                "--record",
                rec.to_str().unwrap(),
            ],
        );
        let run = roslibpy_run(&py, &srv, N, 100.0).await;
        let err = bridge.stop();
        assert!(err.contains("recording"), "{err}");
        assert!(err.contains(" 0 dropped"), "{err}");
        srv.stop().await;
        let out = tmp("bridge.jsonl");
        let r = Command::new(BIN)
            .arg("replay")
            .arg(&rec)
            .arg("--quiet")
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        let lines: Vec<Value> = std::fs::read_to_string(&out)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(lines.len(), N, "one replayed step per master sample");
        for (k, (l, d)) in lines.iter().zip(&run.desired).enumerate() {
            assert_eq!(l["stamp_ns"].as_i64().unwrap(), stamp_ns(d), "stamp {k}");
            assert_desired_is(d, l, k, "the replay");
        }
    });
}

/// The reconnect test's server token: the bridge must authenticate on every connection.
const TOKEN: &str = "br1dge-s3cret";

/// A robot-side client of `url` publishes master samples (20 ms apart, from `seq`) until
/// the first desired pose comes back through the bridge (bounded); its seq.
async fn maps_again(url: &str, seq: &mut u32) -> u64 {
    let mut robot = TestClient::connect(&format!("{url}/?token={TOKEN}")).await;
    robot.subscribe(DESIRED, None).await;
    robot
        .send_json(json!({"op": "advertise", "topic": MASTER, "type": "geometry_msgs/PoseStamped"}))
        .await;
    robot.sync().await;
    let deadline = Instant::now() + WAIT;
    loop {
        assert!(Instant::now() < deadline, "no desired pose within {WAIT:?}");
        robot
            .send_json(publish(
                MASTER,
                pose_msg(*seq, [0.0; 3], [0.0, 0.1, 0.0, 0.995]),
            ))
            .await;
        *seq += 1;
        if let Some(v) = robot.recv_within(Duration::from_millis(20)).await
            && v["op"] == "publish"
            && v["topic"] == DESIRED
        {
            return v["msg"]["header"]["seq"].as_u64().unwrap();
        }
    }
}

/// The robot's server (with a token) dies (SIGKILL: no close frame) and comes back on the
/// same port: the bridge notices, retries by its back-off, authenticates, advertises and
/// subscribes again and maps the new server's samples. A malformed pose relayed to it is refused and counted.
#[test]
fn bridge_reconnects_to_a_restarted_server() {
    let _one = one_at_a_time();
    block_on(async {
        let (mut serve, url) = spawn_serve("127.0.0.1:0");
        let addr = url.strip_prefix("ws://").unwrap().to_string();
        let mut bridge = BridgeProc::spawn(
            &url,
            &[
                "--engine",
                "ideal",
                "--token",
                TOKEN,
                "--reconnect-first-s",
                "0.1",
                "--reconnect-max-s",
                "0.4",
                "--max-frame-bytes",
                "4096",
            ],
        );
        bridge.wait_for_line("connected to", 1);
        let mut seq = 0;
        let first = maps_again(&url, &mut seq).await;
        // A pose that is no pose, relayed as-is by the server (not one of its own topics).
        let mut bad = TestClient::connect(&format!("{url}/?token={TOKEN}")).await;
        bad.send_json(
            json!({"op": "advertise", "topic": MASTER, "type": "geometry_msgs/PoseStamped"}),
        )
        .await;
        bad.send_json(publish(MASTER, json!({"pose": "nope"})))
            .await;
        bad.sync().await;
        bridge.wait_for_line("refused:", 1);
        // A frame over --max-frame-bytes (the server relays up to 1 MiB) ends the
        // connection; the bridge comes back and maps again.
        let mut big = pose_msg(9999, [0.0; 3], [0.0, 0.0, 0.0, 1.0]);
        big["header"]["frame_id"] = json!("x".repeat(8000));
        bad.send_json(publish(MASTER, big)).await;
        bad.sync().await;
        bridge.wait_for_line("connection lost", 1);
        let said = bridge.stderr();
        assert!(
            said.contains("too long"),
            "the loss names the size:\n{said}"
        );
        bridge.wait_for_line("connected to", 2);
        let again = maps_again(&url, &mut seq).await;
        assert!(again > first, "seq {first} then {again}");

        serve.0.kill().unwrap();
        serve.0.wait().unwrap();
        bridge.wait_for_line("connection lost", 2);
        // At least one attempt fails while nothing listens.
        bridge.wait_for_line("cannot connect", 1);
        let (_serve2, url2) = spawn_serve(&addr);
        assert_eq!(url2, url);
        bridge.wait_for_line("connected to", 3);
        let after = maps_again(&url, &mut seq).await;
        assert!(after > again, "seq {again} then {after}");
        let err = bridge.stop();
        assert!(err.contains("1 refused"), "{err}");
        assert!(err.contains("2 reconnects"), "{err}");
    });
}

/// Arguments the bridge cannot work with are refused before it connects anywhere.
#[test]
fn bridge_refuses_bad_arguments() {
    let _one = one_at_a_time();
    for (args, says) in [
        (vec!["--connect", "http://x"], "ws:// URL"),
        (
            vec!["--connect", "ws://127.0.0.1:1", "--duration", "0"],
            "--duration",
        ),
        (
            vec!["--connect", "ws://127.0.0.1:1", "--stale-ms", "0"],
            "--stale-ms",
        ),
        (
            vec!["--connect", "ws://127.0.0.1:1", "--reconnect-first-s", "9"],
            "--reconnect-first-s",
        ),
    ] {
        let out = output_within(
            Command::new(BIN)
                .args([
                    "bridge",
                    "--master-topic",
                    MASTER,
                    "--desired-topic",
                    DESIRED,
                ])
                .args(&args),
        );
        assert!(!out.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(says), "{args:?}: {e}");
    }
    let out = output_within(Command::new(BIN).args([
        "bridge",
        "--connect",
        "ws://127.0.0.1:1",
        "--master-topic",
        MASTER,
        "--desired-topic",
        MASTER,
    ]));
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("the master topic"));
}

/// `iom-viz serve --token TOKEN` on `bind` (the robot's server) and the URL it prints.
fn spawn_serve(bind: &str) -> (KillOnDrop, String) {
    proc_support::spawn_serve(bind, &["--token", TOKEN], Stdio::null())
}

fn output_within(cmd: &mut Command) -> Output {
    proc_support::output_within(cmd, WAIT)
}
