//! Rerun recordings checked by Rerun's own tools: `iom-viz experiment fig9 --rrd` read back
//! with `rerun rrd verify` and the Python SDK's `RrdReader` (rerun-sdk, PyPI, the SDK's
//! version), and a live stream into a headless `rerun --port P --save FILE` receiver.
//!
//! `.ci/test.sh` installs rerun-sdk into its venv and sets IOM_VIZ_PYTHON and
//! IOM_VIZ_REQUIRE_PY_RECORDINGS=1; elsewhere the Python parts are skipped (with a
//! message) when the interpreter has no `rerun`.
#![cfg(all(feature = "rerun", feature = "cli"))]

#[path = "py_support/mod.rs"]
mod py_support;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use iom_viz::experiment::{self, Experiment};
use iom_viz::rerun_log::{
    self, EventLevel, LaneSpec, Plot, RerunLogError, RerunSink, SinkOptions, StampKind,
};
use iom_viz::session::script;
use iom_viz::session::{RecordBuffer, Session, SessionConfig};
use serde_json::json;

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("iom-viz-rerun-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The venv's python, when it has rerun-sdk (fails instead when the environment says it
/// must).
fn python() -> Option<String> {
    py_support::python("rerun, rerun.experimental", "pip install rerun-sdk==0.36.3")
}

/// The child's output once it ends, killing it past `limit`.
fn wait_bounded(mut child: Child, limit: Duration) -> (Output, bool) {
    let deadline = Instant::now() + limit;
    let mut killed = false;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            killed = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    (child.wait_with_output().expect("output"), killed)
}

/// Run a command with a time limit; its output, or a panic with it.
fn run_ok(cmd: &mut Command, what: &str) -> Output {
    let child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    let (out, killed) = wait_bounded(child, Duration::from_secs(120));
    assert!(
        !killed && out.status.success(),
        "{what} failed (killed: {killed}):\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `rerun rrd verify`; `footers`: also require the footer that a finished file sink
/// writes (a receiver's `--save` file is streamed and has none).
fn verify(py: &str, rrd: &Path, footers: bool) {
    run_ok(
        Command::new(py_support::rerun_cli(py))
            .args(["rrd", "verify", "--check-footers", &footers.to_string()])
            .arg(rrd),
        "rerun rrd verify",
    );
}

/// The script's checks, given the expected contents as JSON.
fn check_with_python(py: &str, rrd: &Path, expected: &serde_json::Value, dir: &Path) {
    let exp = dir.join("expected.json");
    std::fs::write(&exp, serde_json::to_string(expected).unwrap()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/py/rerun_check.py");
    let out = run_ok(
        Command::new(py).arg(&script).arg(rrd).arg(&exp),
        "tests/py/rerun_check.py",
    );
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
}

/// What a recording of these lanes must hold: per lane, the rows of each plot (counted
/// from the records, not by the sink), the 3D rows, and R_sd (x, y, z, w) at each
/// `sim_time`.
fn expected(
    lanes: &[(String, Vec<iom_viz::session::StepRecord>)],
    spatial_rows: usize,
    events_min: usize,
) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for (name, recs) in lanes {
        let count = |f: &dyn Fn(&iom_viz::session::StepRecord) -> bool| {
            recs.iter().filter(|r| f(r)).count()
        };
        let n = recs.len();
        let plots = json!({
            "tracking_error": n,
            "e_track": n,
            "e_bias": n,
            "kappa_bar": n,
            "e_master_slave": n,
            "theta_min": count(&|r| r.theta_min.is_some()),
            "degenerate_margin": count(&|r| r.degenerate_margin.is_some()),
            "kappa_misalignment": count(&|r| r.e_bias.norm() > 1e-6),
        });
        let r_sd: Vec<_> = recs
            .iter()
            .map(|r| {
                let q = r.r_sd.quaternion();
                json!([rerun_log::experiment::stamp_ns(r.t), q.i, q.j, q.k, q.w])
            })
            .collect();
        let tracking: Vec<_> = recs
            .iter()
            .map(|r| json!([rerun_log::experiment::stamp_ns(r.t), r.e_track.norm()]))
            .collect();
        out.insert(
            name.clone(),
            json!({
                "steps": n,
                "plots": plots,
                "spatial_rows": spatial_rows,
                "r_sd": r_sd,
                "tracking_error": tracking,
            }),
        );
    }
    json!({
        "lanes": out,
        "plot_names": Plot::ALL.iter().map(|p| p.name()).collect::<Vec<_>>(),
        "events_min": events_min,
    })
}

/// The fig9 experiment through the CLI into an .rrd, with every step drawn
/// (`--rrd-hz 0`), read back by Rerun's verifier and reader.
#[test]
fn experiment_rrd_reads_back_with_rerun() {
    const STEPS: usize = 600;
    let dir = out_dir("fig9");
    let rrd = dir.join("fig9.rrd");
    let st = Command::new(env!("CARGO_BIN_EXE_iom-viz"))
        .args(["experiment", "fig9", "--max-steps", &STEPS.to_string()])
        .args(["--rrd-hz", "0", "--out"])
        .arg(&dir)
        .arg("--rrd")
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let bytes = std::fs::read(&rrd).unwrap();
    assert!(bytes.len() > 10_000, "{} bytes", bytes.len());
    // The same runs in-process (the session is deterministic: bit-identical records).
    let runs = experiment::run(Experiment::Fig9, Some(STEPS)).unwrap();
    let lanes: Vec<_> = runs.iter().map(|r| (r.stem(), r.records.clone())).collect();
    assert_eq!(lanes.len(), 9);
    let Some(py) = python() else { return };
    verify(&py, &rrd, true);
    // One clutch entry per configuration.
    check_with_python(&py, &rrd, &expected(&lanes, STEPS, 3), &dir);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The default 3D rate: 60 Hz on the sim_time grid, so 1 kHz steps give one 3D row per
/// 1/60 s slot, scalars every step.
#[test]
fn decimated_rrd_has_60_hz_spatial_rows() {
    const STEPS: usize = 1000;
    let dir = out_dir("fig7");
    let rrd = dir.join("fig7.rrd");
    let st = Command::new(env!("CARGO_BIN_EXE_iom-viz"))
        .args([
            "experiment",
            "fig7",
            "--max-steps",
            &STEPS.to_string(),
            "--out",
        ])
        .arg(&dir)
        .arg("--rrd")
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let runs = experiment::run(Experiment::Fig7, Some(STEPS)).unwrap();
    let lanes: Vec<_> = runs.iter().map(|r| (r.stem(), r.records.clone())).collect();
    // Steps at k ms; slots of 1/60 s: slot ⌊k·60/1000⌋ takes values 0..=59 for k < 1000.
    let slots: std::collections::BTreeSet<i64> = (0..STEPS as i64)
        .map(|k| (k * 1_000_000).div_euclid(16_666_667))
        .collect();
    assert_eq!(slots.len(), 60);
    assert_eq!(
        rerun_log::spatial_rows(STEPS, 1_000_000, Some(60.0)),
        slots.len()
    );
    let Some(py) = python() else { return };
    verify(&py, &rrd, true);
    check_with_python(&py, &rrd, &expected(&lanes, slots.len(), 1), &dir);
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

/// Kills the receiver on every path out of the test.
struct Receiver(Option<Child>);

impl Drop for Receiver {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Wait (bounded) until something listens on the port.
fn wait_listening(port: u16, child: &mut Child) {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return;
        }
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

/// A short session streamed per step (the live mode) to a headless receiver that saves
/// what it gets; after the receiver stops, the file holds the same data.
#[test]
fn live_stream_reaches_a_headless_receiver() {
    let Some(py) = python() else { return };
    const STEPS: usize = 300;
    let dir = out_dir("live");
    let live = dir.join("live.rrd");
    let port = free_port();
    let child = Command::new(py_support::rerun_cli(&py))
        .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save"])
        .arg(&live)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rerun --port P --save FILE");
    let mut recv = Receiver(Some(child));
    wait_listening(port, recv.0.as_mut().unwrap());

    let methods = experiment::Experiment::Fig9.methods();
    let script = script::rotations(iom_viz::robot::Configuration::ALL[0]);
    let config = SessionConfig::default();
    let dt = config.controller.dt;
    let mut session = Session::new(config, methods, script.q0).unwrap();
    let mut buf = RecordBuffer::new(methods.len(), STEPS);
    let opts = SinkOptions {
        stamp: StampKind::Duration,
        spatial_hz: None,
        // A bound, not a timing: the unoptimised SDK of a debug build on a loaded machine
        // has taken over 20 s to push these 900 steps through gRPC.
        flush_timeout: Duration::from_secs(180),
        ..SinkOptions::live()
    };
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let mut sink = RerunSink::connect(&url, LaneSpec::of_methods(methods), opts).unwrap();
    sink.log_event(0, "clutch", EventLevel::Info).unwrap();
    for k in 0..STEPS {
        let sample = script.sample(k as f64 * dt);
        let before = (0..methods.len())
            .map(|i| buf.lane(i).len())
            .collect::<Vec<_>>();
        session.step_with(&sample, &mut buf).unwrap();
        for (i, n) in before.iter().enumerate() {
            let r = buf.lane(i)[*n];
            sink.log_step(i, rerun_log::experiment::stamp_ns(r.t), &r)
                .unwrap();
        }
    }
    sink.finish().unwrap();
    // The receiver writes what arrives as it arrives; once the file stops growing (bounded
    // wait) it holds everything, and the receiver is stopped.
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut last = (0, Instant::now());
    loop {
        let len = std::fs::metadata(&live).map(|m| m.len()).unwrap_or(0);
        if len != last.0 {
            last = (len, Instant::now());
        } else if len > 0 && last.1.elapsed() > Duration::from_secs(2) {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "{} still growing after 20 s",
            live.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(recv);
    verify(&py, &live, false);
    let lanes: Vec<_> = methods
        .iter()
        .enumerate()
        .map(|(i, m)| (m.name().to_string(), buf.lane(i).to_vec()))
        .collect();
    check_with_python(&py, &live, &expected(&lanes, STEPS, 1), &dir);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Bad input is a typed error, never a panic.
#[test]
fn bad_lanes_and_options_are_refused() {
    let dir = out_dir("bad");
    let rrd = dir.join("x.rrd");
    let m = iom_viz::geometry::Method::Iom;
    let lane = |n: &str| LaneSpec {
        name: n.into(),
        method: m,
        group: None,
    };
    let e = RerunSink::save(&rrd, vec![], SinkOptions::buffered()).unwrap_err();
    assert!(matches!(e, RerunLogError::NoLanes), "{e}");
    let e = RerunSink::save(&rrd, vec![lane("a/b")], SinkOptions::buffered()).unwrap_err();
    assert!(matches!(e, RerunLogError::BadLaneName(_)), "{e}");
    let e = RerunSink::save(&rrd, vec![lane("a"), lane("a")], SinkOptions::buffered()).unwrap_err();
    assert!(matches!(e, RerunLogError::DuplicateLane(_)), "{e}");
    let opts = SinkOptions {
        spatial_hz: Some(f64::NAN),
        ..SinkOptions::buffered()
    };
    let e = RerunSink::save(&rrd, vec![lane("a")], opts).unwrap_err();
    assert!(matches!(e, RerunLogError::InvalidOption(_)), "{e}");
    assert!(!rrd.exists(), "no file for refused options");
    let mut sink = RerunSink::save(&rrd, vec![lane("a")], SinkOptions::buffered()).unwrap();
    let runs = experiment::run(Experiment::Fig7, Some(1)).unwrap();
    let e = sink.log_step(1, 0, &runs[0].records[0]).unwrap_err();
    assert!(
        matches!(e, RerunLogError::NoSuchLane { index: 1, lanes: 1 }),
        "{e}"
    );
    sink.finish().unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_iom-viz"))
        .args([
            "experiment",
            "fig7",
            "--max-steps",
            "5",
            "--rrd-hz=-1",
            "--out",
        ])
        .arg(&dir)
        .arg("--rrd")
        .arg(dir.join("y.rrd"))
        .output()
        .unwrap();
    assert!(!st.status.success());
    assert!(String::from_utf8_lossy(&st.stderr).contains("--rrd-hz"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `iom-viz replay REC --rrd FILE` through two lanes, read back by Rerun's verifier and
/// reader against the same replay run in-process (deterministic: the same records).
#[cfg(feature = "recordings")]
#[test]
fn replay_rrd_reads_back_with_rerun() {
    use iom_viz::formats::mcap_native::McapRecorder;
    use iom_viz::geometry::Method;
    use iom_viz::recording::replay::{Replay, ReplaySettings, ReplayStep};
    use iom_viz::recording::{Event, Item, MasterPose, RecordingMeta};
    const STEPS: usize = 1000;
    let dir = out_dir("replay");
    let rec_path = dir.join("in.mcap");
    let s = script::rotations(iom_viz::robot::Configuration::Two);
    let mut items = Vec::new();
    for i in 0..STEPS {
        let t_ns = i as i64 * 1_000_000;
        if i == 500 {
            items.push(Item {
                log_time_ns: t_ns as u64,
                event: Event::Clutch { stamp_ns: t_ns },
            });
        }
        let m = s.sample(i as f64 * 1e-3);
        items.push(Item {
            log_time_ns: t_ns as u64,
            event: Event::Master(MasterPose::new(t_ns, &m.p, &m.r)),
        });
    }
    let mut w = McapRecorder::create(&rec_path, &RecordingMeta::default(), &[]).unwrap();
    for it in &items {
        w.item(it).unwrap();
    }
    w.finish().unwrap();
    let rrd = dir.join("replay.rrd");
    let st = Command::new(env!("CARGO_BIN_EXE_iom-viz"))
        .arg("replay")
        .arg(&rec_path)
        .args(["--method", "iom", "--method", "dmm", "--out"])
        .arg(dir.join("replay.jsonl"))
        .arg("--rrd")
        .arg(&rrd)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let methods = [Method::Iom, Method::Dmm];
    let mut replay = Replay::new(ReplaySettings {
        methods: methods.to_vec(),
        ..ReplaySettings::default()
    })
    .unwrap();
    let mut lanes: Vec<(String, Vec<iom_viz::session::StepRecord>)> = methods
        .iter()
        .map(|m| (m.name().to_string(), Vec::new()))
        .collect();
    for it in &items {
        replay.feed(it, &mut |s: &ReplayStep<'_>| {
            lanes[s.lane].1.push(*s.record.unwrap());
        });
    }
    assert_eq!(lanes[0].1.len(), STEPS);
    let Some(py) = python() else { return };
    verify(&py, &rrd, true);
    let spatial = rerun_log::spatial_rows(STEPS, 1_000_000, Some(rerun_log::DEFAULT_SPATIAL_HZ));
    // The clutch is an event entry.
    check_with_python(&py, &rrd, &expected(&lanes, spatial, 1), &dir);
    let _ = std::fs::remove_dir_all(&dir);
}
