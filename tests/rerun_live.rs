//! `iom-viz serve --rerun` as processes, fed by `master-sim`: `save=FILE` finished by
//! SIGTERM is a complete `.rrd` whose R_sd equals what the node published (its own
//! `--record`ing, running at the same time: the recorder and the Rerun stream share the
//! node); `connect=URL` streams into a headless `rerun --port P --save FILE` receiver of the
//! PyPI rerun-sdk (the SDK's version); a refused connection is said once and the node
//! keeps mapping.
//!
//! The files are read back with Rerun's own tools (`rerun rrd verify`, the Python SDK's
//! `RrdReader` through tests/py/rerun_dump.py). `.ci/test.sh` installs rerun-sdk into its
//! venv and sets IOM_VIZ_PYTHON and IOM_VIZ_REQUIRE_PY_RECORDINGS=1; elsewhere those tests
//! are skipped (with a message) when the interpreter has no `rerun`.
#![cfg(all(native_net, feature = "cli", feature = "rerun", feature = "recordings"))]

#[path = "py_support/mod.rs"]
mod py_support;

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Read};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use iom_viz::formats::mcap_native::{NativeMessage, NativeReader, topics};
use iom_viz::rerun_log::{Plot, lane_path};

const BIN: &str = env!("CARGO_BIN_EXE_iom-viz");
/// A bound on every process of these tests (debug builds on a loaded 2-core machine).
const WAIT: Duration = Duration::from_secs(120);
/// Samples master-sim sends at 1 kHz: a few seconds of a live session.
const SAMPLES: u32 = 2500;

/// The process tests share the cores: one at a time.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("iom-viz-rerun-live-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The venv's python, when it has rerun-sdk (fails instead when the environment says it
/// must).
fn python() -> Option<String> {
    py_support::python("rerun, rerun.experimental", "pip install rerun-sdk==0.36.3")
}

/// Kills a child on every path out of a test.
struct KillOnDrop(Option<Child>);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take()
            && matches!(c.try_wait(), Ok(None))
        {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The child's output once it ends (bounded: killed past [`WAIT`]).
fn output_within(mut child: Child, what: &str) -> Output {
    let deadline = Instant::now() + WAIT;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let out = child.wait_with_output().expect("output");
            panic!(
                "{what} did not end within {WAIT:?}; stderr:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

fn run_ok(cmd: &mut Command, what: &str) -> Output {
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    let out = output_within(child, what);
    assert!(
        out.status.success(),
        "{what} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `serve` with these flags on a free port; its URL. Its stderr is read when it ends.
fn spawn_serve(extra: &[&str]) -> (KillOnDrop, String) {
    let mut child = Command::new(BIN)
        .args(["serve", "--bind", "127.0.0.1:0", "--stats-every", "0"])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("serve starts");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .trim()
        .strip_prefix("iom-viz serve: listening on ")
        .unwrap_or_else(|| {
            let mut err = String::new();
            let _ = child.stderr.take().unwrap().read_to_string(&mut err);
            panic!("unexpected first line {line:?}; stderr:\n{err}")
        })
        .to_string();
    (KillOnDrop(Some(child)), url)
}

fn master_sim(url: &str, count: u32) {
    run_ok(
        Command::new(BIN).args([
            "master-sim",
            "--url",
            url,
            "--rate",
            "1000",
            "--count",
            &count.to_string(),
            "--script",
            "smooth",
        ]),
        "master-sim",
    );
}

/// Stop the node with `signal` and return its stderr; it must exit 0.
fn stop(mut serve: KillOnDrop, signal: &str) -> String {
    let child = serve.0.take().unwrap();
    run_ok(
        Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]),
        "kill",
    );
    let out = output_within(child, "serve after the signal");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "serve exited {}:\n{err}", out.status);
    err
}

/// The node's published R_sd by stamp (w, x, y, z), from its recording's
/// `/iom/slave_pose_desired`.
fn published_r_sd(mcap: &Path) -> HashMap<i64, [f64; 4]> {
    let mut out = HashMap::new();
    for m in NativeReader::open(mcap).unwrap() {
        if let NativeMessage::Pose { topic, msg, .. } = m.unwrap()
            && topic == topics::SLAVE_POSE_DESIRED
        {
            let o = msg.pose.orientation;
            out.insert(msg.header.stamp.as_ns(), [o.w, o.x, o.y, o.z]);
        }
    }
    out
}

/// What tests/py/rerun_dump.py read from a file.
#[derive(serde::Deserialize)]
struct Dump {
    recordings: Vec<String>,
    #[serde(rename = "static")]
    static_paths: Vec<String>,
    rows: HashMap<String, u64>,
    slave_desired: HashMap<String, Vec<(i64, [f64; 4])>>,
}

fn dump(py: &str, rrd: &Path) -> Dump {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/rerun_dump.py");
    let out = run_ok(
        Command::new(py).arg(&script).arg(rrd),
        "tests/py/rerun_dump.py",
    );
    serde_json::from_slice(&out.stdout).expect("the dump is JSON")
}

/// `rerun rrd verify`; `footers`: also require the footer a finished file sink writes (a
/// receiver's `--save` file is streamed and has none).
fn verify(py: &str, rrd: &Path, footers: bool) {
    run_ok(
        Command::new(py_support::rerun_cli(py))
            .args(["rrd", "verify", "--check-footers", &footers.to_string()])
            .arg(rrd),
        "rerun rrd verify",
    );
}

/// A `serve --rerun` file against the node's own recording: one `iom-viz` recording with
/// the lane's entities, rows on the `stamp` timeline, and every logged R_sd equal to the
/// published one of the same stamp (1e-6: Rerun stores f32; q and −q are one rotation).
/// Returns how many R_sd rows were compared.
fn check_against_recording(d: &Dump, published: &HashMap<i64, [f64; 4]>) -> usize {
    assert_eq!(d.recordings, ["iom-viz"], "one iom-viz recording");
    let p = |root: &str, leaf: &str| lane_path(root, "iom", leaf).to_string();
    for leaf in ["master", "slave", "slave_desired", "kappa"] {
        let e = p("world", leaf);
        assert!(d.rows.get(&e).copied().unwrap_or(0) > 0, "no rows on {e}");
        assert!(d.static_paths.contains(&e), "{e}: no static axes");
    }
    for leaf in ["log_m", "log_s", "log_sd", "gamma", "gamma_perp"] {
        let e = p("ball", leaf);
        assert!(d.rows.get(&e).copied().unwrap_or(0) > 0, "no rows on {e}");
    }
    for j in 1..=5 {
        let e = p("world", &format!("robot/link{j}"));
        assert!(d.rows.get(&e).copied().unwrap_or(0) > 0, "no rows on {e}");
        assert!(
            d.static_paths
                .contains(&p("world", &format!("robot/link{j}/arm"))),
            "link{j}: no static geometry"
        );
    }
    // κ's misalignment has no row while nothing is discarded; the others one per step.
    let steps = d.rows[&p("plots", Plot::TrackingError.name())];
    for plot in Plot::ALL {
        let e = p("plots", plot.name());
        assert!(d.static_paths.contains(&e), "{e}: no static SeriesLines");
        if plot != Plot::KappaMisalignment {
            assert_eq!(d.rows.get(&e).copied(), Some(steps), "{e}");
        }
    }
    assert!(
        steps as usize <= published.len(),
        "{steps} steps, {} published",
        published.len()
    );
    assert!(d.static_paths.iter().any(|e| e == "/ball/boundary"));
    let rows = &d.slave_desired["iom"];
    assert!(!rows.is_empty());
    for &(stamp, [x, y, z, w]) in rows {
        let q = published.get(&stamp).unwrap_or_else(|| {
            panic!("slave_desired at {stamp} ns, which the node did not publish")
        });
        let diff = |s: f64| {
            [(w, q[0]), (x, q[1]), (y, q[2]), (z, q[3])]
                .iter()
                .map(|(a, b)| (a - s * b).abs())
                .fold(0.0, f64::max)
        };
        let d = diff(1.0).min(diff(-1.0));
        assert!(
            d <= 1e-6,
            "R_sd at {stamp} ns: logged (x y z w) {x} {y} {z} {w}, published (w x y z) {q:?}, diff {d:.2e}"
        );
    }
    rows.len()
}

/// The summary line's counts: (logged, dropped, not sent).
fn summary(stderr: &str) -> (u64, u64, u64) {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("iom-viz serve: rerun ") && l.contains("steps logged"))
        .unwrap_or_else(|| panic!("no Rerun summary line in:\n{stderr}"));
    let num = |after: &str| -> u64 {
        let tail = line.split(after).next().unwrap();
        tail.rsplit(' ').next().unwrap().parse().unwrap()
    };
    (
        num(" steps logged"),
        num(" dropped (queue full)"),
        num(" not sent (no viewer)"),
    )
}

/// `serve --rerun save=F --record M` + master-sim, stopped by SIGTERM: both files are
/// complete, and what Rerun got is what the node published.
#[test]
fn save_is_a_complete_rrd_after_sigterm_and_matches_the_published_r_sd() {
    let Some(py) = python() else { return };
    let _one = one_at_a_time();
    let dir = out_dir("save");
    let rrd = dir.join("live.rrd");
    let mcap = dir.join("live.mcap");
    let (serve, url) = spawn_serve(&[
        "--rerun",
        &format!("save={}", rrd.display()),
        "--record",
        mcap.to_str().unwrap(),
        // Every step, so that the file holds all that the node published.
        "--record-outputs-hz",
        "all",
    ]);
    master_sim(&url, SAMPLES);
    let err = stop(serve, "TERM");
    let (logged, dropped, unsent) = summary(&err);
    assert_eq!(unsent, 0, "{err}");
    assert!(logged > 0, "{err}");
    assert!(err.contains("recording "), "{err}");
    verify(&py, &rrd, true);
    let d = dump(&py, &rrd);
    let published = published_r_sd(&mcap);
    assert_eq!(
        published.len(),
        SAMPLES as usize,
        "the node published every sample"
    );
    let n = check_against_recording(&d, &published);
    assert_eq!(
        d.rows[&lane_path("plots", "iom", "tracking_error").to_string()],
        logged
    );
    eprintln!("save: {logged} steps logged, {dropped} dropped, {n} R_sd rows compared");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A free loopback port (bound, then released for the receiver).
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Wait (bounded) until something listens on the port.
fn wait_listening(port: u16, child: &mut Child) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the receiver exited early: {st}");
        }
        assert!(
            Instant::now() < deadline,
            "nothing listens on {port} after 30 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Wait (bounded) until a file the receiver writes stops growing.
fn wait_settled(path: &Path) {
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut last = (0, Instant::now());
    loop {
        let len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        if len != last.0 {
            last = (len, Instant::now());
        } else if len > 0 && last.1.elapsed() > Duration::from_secs(2) {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "{} still growing after 60 s",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Live: a headless receiver from the same package (`rerun --port P --save
/// live.rrd`), `serve --rerun connect=...` + master-sim for a few seconds, stop, verify.
#[test]
fn connect_streams_into_a_headless_receiver() {
    let Some(py) = python() else { return };
    let _one = one_at_a_time();
    let dir = out_dir("connect");
    let live = dir.join("live.rrd");
    let mcap = dir.join("live.mcap");
    let port = free_port();
    let mut recv = KillOnDrop(Some(
        Command::new(py_support::rerun_cli(&py))
            .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save"])
            .arg(&live)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("rerun --port P --save FILE"),
    ));
    wait_listening(port, recv.0.as_mut().unwrap());
    let (serve, url) = spawn_serve(&[
        "--rerun",
        &format!("connect=rerun+http://127.0.0.1:{port}/proxy"),
        "--record",
        mcap.to_str().unwrap(),
        // Every step, so that the file holds all that the node published.
        "--record-outputs-hz",
        "all",
    ]);
    master_sim(&url, SAMPLES);
    let err = stop(serve, "INT");
    let (logged, _, unsent) = summary(&err);
    assert!(logged > 0, "{err}");
    assert_eq!(unsent, 0, "{err}");
    assert!(!err.contains("nothing answers"), "{err}");
    wait_settled(&live);
    drop(recv);
    verify(&py, &live, false);
    let d = dump(&py, &live);
    let n = check_against_recording(&d, &published_r_sd(&mcap));
    assert_eq!(
        d.rows[&lane_path("plots", "iom", "tracking_error").to_string()],
        logged
    );
    eprintln!("connect: {logged} steps logged, {n} R_sd rows compared");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Nothing listens at the URL: the node says so once, maps every sample, and stops
/// promptly on SIGTERM.
#[test]
fn a_refused_connection_is_said_once_and_mapping_goes_on() {
    let _one = one_at_a_time();
    let port = free_port();
    let (serve, url) = spawn_serve(&[
        "--rerun",
        &format!("connect=rerun+http://127.0.0.1:{port}/proxy"),
    ]);
    // Longer than the grace the connection gets before it is reported.
    master_sim(&url, 3000);
    let err = stop(serve, "TERM");
    assert_eq!(err.matches("nothing answers at").count(), 1, "{err}");
    let stopped = err
        .lines()
        .find(|l| l.contains("stopped;"))
        .unwrap_or_else(|| panic!("no closing line:\n{err}"));
    // Every sample mapped; a stall of the sender longer than the stale timeout (a loaded
    // machine) adds a held output, so the outputs are at least the samples.
    assert!(stopped.contains("3000 master samples, "), "{stopped}");
    let outputs: u64 = stopped
        .split("master samples, ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no output count: {stopped}"));
    assert!(outputs >= 3000, "{stopped}");
    // Past the grace, the steps are counted and not logged.
    let (_, _, unsent) = summary(&err);
    assert!(unsent > 0, "{err}");
}

/// Bad values are refused before the node starts, with the reason.
#[test]
fn bad_rerun_values_are_refused_at_start() {
    for (value, says) in [
        ("save=x.mcap", "must end in .rrd"),
        ("connect=", "needs a URL"),
        ("connect=http://127.0.0.1:9876", "not a Rerun proxy URL"),
        ("viewer", "expected spawn, connect"),
    ] {
        let out = run_ok_or_fail(Command::new(BIN).args(["serve", "--rerun", value]));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{value}: accepted");
        assert!(err.contains(says), "{value}: {err}");
    }
    let out = run_ok_or_fail(Command::new(BIN).args([
        "serve",
        "--bind",
        "127.0.0.1:0",
        "--engine",
        "ideal",
        "--rerun",
        "save=x.rrd",
    ]));
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--engine session"));
}

/// A command that is expected to end by itself (bounded), whatever its status.
fn run_ok_or_fail(cmd: &mut Command) -> Output {
    let child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    output_within(child, "iom-viz serve with a bad value")
}
