//! The native app's "Rerun" menu under egui_kittest (lavapipe), clicked like a user would:
//! a scripted drive saved to `.rrd`, a manual (gizmo-style) drive saved from the steps the
//! app took, and a live stream into a headless `rerun --port P --save FILE` receiver, each
//! read back with Rerun's own tools (`rerun rrd verify`, tests/py/rerun_check.py with
//! `rerun.experimental.RrdReader`) against a session stepped here, independently of the
//! app's driver; bad input said in the banner; a snapshot of the open menu.
//!
//! The Python parts need rerun-sdk (`IOM_VIZ_PYTHON`); they are skipped with a message when
//! it is missing, and fail instead when `IOM_VIZ_REQUIRE_PY_RECORDINGS=1`.
//! `UPDATE_SNAPSHOTS=1 cargo test --test app_rerun` refreshes the snapshot.
#![cfg(all(feature = "app", feature = "rerun"))]

#[path = "app_support/mod.rs"]
mod app_support;
#[path = "py_support/mod.rs"]
mod py_support;

use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use app_support::app_harness;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use iom_viz::app::testing::{IomApp, Mode};
use iom_viz::geometry::{Method, so3};
use iom_viz::rerun_log::{self, Plot};
use iom_viz::robot::Configuration;
use iom_viz::session::driver::{Drive, ScriptChoice};
use iom_viz::session::{MasterSample, RecordBuffer, Session, StepRecord};
use nalgebra::Vector3;
use serde_json::json;

/// A bound on every wait (debug builds on a loaded 2-core machine), never a timing.
const WAIT: Duration = Duration::from_secs(180);

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("iom-viz-app-rerun-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn python() -> Option<String> {
    py_support::python("rerun, rerun.experimental", "pip install rerun-sdk==0.36.3")
}

fn run_ok(cmd: &mut Command, what: &str) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    let deadline = Instant::now() + WAIT;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{what} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn verify(py: &str, rrd: &Path, footers: bool) {
    run_ok(
        Command::new(py_support::rerun_cli(py))
            .args(["rrd", "verify", "--check-footers", &footers.to_string()])
            .arg(rrd),
        "rerun rrd verify",
    );
}

/// What the file must hold, per lane (named after its method): the rows of each plot
/// counted from the records, the 3D rows at the default 60 Hz, R_sd (x, y, z, w) and
/// ‖e_track‖ at every step's stamp (tests/py/rerun_check.py checks them).
fn expected(lanes: &[(String, Vec<StepRecord>)], events_min: usize) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for (name, recs) in lanes {
        let n = recs.len();
        let count = |f: &dyn Fn(&StepRecord) -> bool| recs.iter().filter(|r| f(r)).count();
        let stamp = |r: &StepRecord| rerun_log::experiment::stamp_ns(r.t);
        out.insert(
            name.clone(),
            json!({
                "steps": n,
                "plots": {
                    "tracking_error": n,
                    "e_track": n,
                    "e_bias": n,
                    "kappa_bar": n,
                    "e_master_slave": n,
                    "theta_min": count(&|r| r.theta_min.is_some()),
                    "degenerate_margin": count(&|r| r.degenerate_margin.is_some()),
                    "kappa_misalignment": count(&|r| r.e_bias.norm() > 1e-6),
                },
                "spatial_rows": rerun_log::spatial_rows(n, 1_000_000, Some(rerun_log::DEFAULT_SPATIAL_HZ)),
                "r_sd": recs.iter().map(|r| {
                    let q = r.r_sd.quaternion();
                    json!([stamp(r), q.i, q.j, q.k, q.w])
                }).collect::<Vec<_>>(),
                "tracking_error": recs.iter().map(|r| json!([stamp(r), r.e_track.norm()])).collect::<Vec<_>>(),
            }),
        );
    }
    json!({
        "lanes": out,
        "plot_names": Plot::ALL.iter().map(|p| p.name()).collect::<Vec<_>>(),
        "events_min": events_min,
    })
}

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

/// The app in robot mode with IOM, DMM and EPDM-x side by side.
fn robot_app() -> Harness<'static, IomApp> {
    let mut h = app_harness([1280.0, 800.0]);
    h.run_steps(2);
    h.get_by_label("Robot").click();
    h.run_steps(1);
    h.state_mut().set_robot_lanes(Method::Iom, true);
    // Back to t = 0, paused: the frames so far have stepped.
    h.state_mut().robot.sim.paused = true;
    h.state_mut().robot.sim.reset();
    h.run_steps(1);
    assert_eq!(h.state().robot.sim.steps(), 0);
    assert_eq!(h.state().mode, Mode::Robot);
    assert_eq!(h.state().robot.sim.methods().len(), 3);
    h
}

/// Open the menu (it stays open after a click inside) and click one of its items; the
/// app does what it asks at the frame after the click.
fn menu_click(h: &mut Harness<'static, IomApp>, item: &str) {
    if h.query_by_label(item).is_none() {
        h.get_by_label("Rerun").click();
        h.run_steps(2);
    }
    h.get_by_label(item).click();
    h.run_steps(2);
}

/// Frames (the simulation paused: no steps) until no save or close runs, bounded.
fn wait_idle(h: &mut Harness<'static, IomApp>) {
    let deadline = Instant::now() + WAIT;
    while h.state().shell.rerun.busy() {
        assert!(Instant::now() < deadline, "the Rerun jobs did not end");
        std::thread::sleep(Duration::from_millis(50));
        h.step();
    }
    h.step();
}

fn banner(h: &Harness<'static, IomApp>) -> String {
    h.state().shell.messages.join("\n")
}

/// The script's steps 0..steps run on a bare session (no app, no driver) with the app's
/// session configuration: the records the app's simulation took.
fn script_records(
    h: &Harness<'static, IomApp>,
    choice: ScriptChoice,
    steps: u64,
) -> Vec<(String, Vec<StepRecord>)> {
    let sim = &h.state().robot.sim;
    let script = choice.script();
    let dt = sim.dt_s();
    let methods = sim.methods().to_vec();
    let config = sim.session().config().to_owned();
    let mut session = Session::new(config, &methods, script.q0).unwrap();
    let mut buf = RecordBuffer::new(methods.len(), steps as usize);
    for k in 0..steps {
        let s = script.sample(k as f64 * dt);
        session.step_with(&s, &mut buf).unwrap();
    }
    let lanes: Vec<_> = methods
        .iter()
        .enumerate()
        .map(|(i, m)| (m.name().to_string(), buf.lane(i).to_vec()))
        .collect();
    // The bare session is the app's: its last records are the simulation's, bit for bit.
    for (i, (_, recs)) in lanes.iter().enumerate() {
        assert_eq!(recs.last(), sim.session().lanes()[i].last(), "lane {i}");
    }
    lanes
}

/// A scripted drive played through the app's frames, paused, saved through the menu: the
/// file is the script from t = 0 to the pause, every lane, R_sd within 1e-6 of the session.
#[test]
fn save_a_scripted_drive_through_the_menu() {
    let dir = out_dir("script");
    let rrd = dir.join("fig9.rrd");
    let mut h = robot_app();
    let choice = ScriptChoice::Rotations(Configuration::Two);
    h.state_mut().robot.sim.set_drive(Drive::Script(choice));
    h.state_mut().robot.sim.paused = false;
    // 250 steps a frame (kittest's 1/4 s).
    h.run_steps(4);
    h.state_mut().robot.sim.paused = true;
    h.run_steps(1);
    let steps = h.state().robot.sim.steps();
    assert!(steps >= 750, "{steps} steps");
    h.state_mut().shell.rerun.path = rrd.display().to_string();
    menu_click(&mut h, "Save session to .rrd…");
    wait_idle(&mut h);
    let said = banner(&h);
    assert!(
        said.contains(&format!(
            "saved {steps} steps × 3 lanes to {}",
            rrd.display()
        )),
        "{said}"
    );
    assert!(said.contains("bit-identical to the session"), "{said}");
    assert_eq!(h.state().robot.sim.steps(), steps, "saving steps nothing");
    let lanes = script_records(&h, choice, steps);
    let Some(py) = python() else { return };
    verify(&py, &rrd, true);
    check_with_python(&py, &rrd, &expected(&lanes, 1), &dir);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A manual drive: the master moved between frames (as the gizmo does), a step from the
/// panel's "Step" button among them; "Save" writes exactly the steps taken, checked against
/// a bare session fed the same master poses.
#[test]
fn save_a_manual_drive_writes_the_steps_taken() {
    let dir = out_dir("manual");
    let rrd = dir.join("manual.rrd");
    let mut h = robot_app();
    assert_eq!(h.state().robot.sim.drive(), Drive::Manual);
    h.state_mut().robot.sim.paused = false;
    // (first step, steps, raw master pose) of each stretch at one pose.
    let mut segments = Vec::new();
    for k in 0..4 {
        let (p, r) = h.state().robot.sim.master_raw();
        let p = p + Vector3::new(0.01, -0.005, 0.004) * k as f64;
        let r = so3::exp(&Vector3::new(0.05, -0.12, 0.03)) * r;
        h.state_mut().robot.sim.set_master_raw(p, r);
        let before = h.state().robot.sim.steps();
        h.run_steps(1);
        let after = h.state().robot.sim.steps();
        segments.push((before, after - before, p, r));
    }
    h.state_mut().robot.sim.paused = true;
    h.run_steps(1);
    let before = h.state().robot.sim.steps();
    h.get_by_label("Step").click();
    h.run_steps(1);
    let (p, r) = h.state().robot.sim.master_raw();
    segments.push((before, h.state().robot.sim.steps() - before, p, r));
    assert_eq!(segments.last().unwrap().1, 1, "one step from the panel");
    let steps = h.state().robot.sim.steps();
    h.state_mut().shell.rerun.path = rrd.display().to_string();
    menu_click(&mut h, "Save session to .rrd…");
    wait_idle(&mut h);
    let said = banner(&h);
    assert!(
        said.contains(&format!("saved {steps} steps × 3 lanes")),
        "{said}"
    );
    assert!(!said.contains("dropped"), "{said}");
    // The same poses into a bare session.
    let sim = &h.state().robot.sim;
    let methods = sim.methods().to_vec();
    let dt = sim.dt_s();
    let config = sim.session().config().to_owned();
    let mut session = Session::new(config, &methods, sim.home).unwrap();
    let mut buf = RecordBuffer::new(methods.len(), steps as usize);
    let mut k = 0;
    for (first, n, p, r) in segments {
        assert_eq!(first, k, "contiguous stretches");
        for _ in 0..n {
            let s = MasterSample {
                t: k as f64 * dt,
                p,
                r,
            };
            session.step_with(&s, &mut buf).unwrap();
            k += 1;
        }
    }
    let lanes: Vec<_> = methods
        .iter()
        .enumerate()
        .map(|(i, m)| (m.name().to_string(), buf.lane(i).to_vec()))
        .collect();
    for (i, (_, recs)) in lanes.iter().enumerate() {
        assert_eq!(recs.len() as u64, steps);
        assert_eq!(recs.last(), sim.session().lanes()[i].last(), "lane {i}");
    }
    let Some(py) = python() else { return };
    verify(&py, &rrd, true);
    check_with_python(&py, &rrd, &expected(&lanes, 1), &dir);
    let _ = std::fs::remove_dir_all(&dir);
}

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

fn wait_listening(port: u16, child: &mut Child) {
    let deadline = Instant::now() + Duration::from_secs(30);
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the receiver exited early: {st}");
        }
        assert!(Instant::now() < deadline, "nothing listens on {port}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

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
            "{} still growing",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Streaming toggled on in the menu, a script played through the app's frames, toggled off:
/// the receiver's file holds every step of every lane (nothing dropped, nothing unsent).
#[test]
fn stream_live_into_a_headless_receiver() {
    let Some(py) = python() else { return };
    let dir = out_dir("live");
    let live = dir.join("live.rrd");
    let port = free_port();
    let mut recv = Receiver(Some(
        Command::new(py_support::rerun_cli(&py))
            .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save"])
            .arg(&live)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("rerun --port P --save FILE"),
    ));
    wait_listening(port, recv.0.as_mut().unwrap());
    let mut h = robot_app();
    let choice = ScriptChoice::Rotations(Configuration::One);
    h.state_mut().robot.sim.set_drive(Drive::Script(choice));
    h.run_steps(1);
    h.state_mut().shell.rerun.url = format!("rerun+http://127.0.0.1:{port}/proxy");
    menu_click(&mut h, "Stream live to viewer");
    assert!(h.state().shell.rerun.streaming(), "{}", banner(&h));
    // Connected before any step, so that nothing waits on the connection.
    let deadline = Instant::now() + Duration::from_secs(30);
    while h.state().shell.rerun.connected() != Some(true) {
        assert!(Instant::now() < deadline, "no connection: {}", banner(&h));
        std::thread::sleep(Duration::from_millis(20));
        h.step();
    }
    h.state_mut().robot.sim.paused = false;
    h.run_steps(3);
    h.state_mut().robot.sim.paused = true;
    h.run_steps(1);
    let steps = h.state().robot.sim.steps();
    assert!(steps >= 500, "{steps}");
    menu_click(&mut h, "Stream live to viewer");
    assert!(!h.state().shell.rerun.streaming());
    wait_idle(&mut h);
    let said = banner(&h);
    let logged = steps * 3;
    assert!(
        said.contains(&format!(
            "{logged} steps logged, 0 dropped (queue full), 0 not sent (no viewer), 0 refused"
        )),
        "{said}"
    );
    wait_settled(&live);
    drop(recv);
    let lanes = script_records(&h, choice, steps);
    verify(&py, &live, false);
    check_with_python(&py, &live, &expected(&lanes, 0), &dir);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Nothing listens: said once in the banner, the steps counted as not sent, the app keeps
/// stepping; a bad URL and bad or unwritable paths are said in the banner, nothing starts.
#[test]
fn refused_viewers_and_bad_input_are_said_in_the_banner() {
    let dir = out_dir("bad");
    let mut h = robot_app();
    h.state_mut().shell.rerun.url = "http://127.0.0.1:9876".into();
    menu_click(&mut h, "Stream live to viewer");
    assert!(!h.state().shell.rerun.streaming());
    assert!(
        banner(&h).contains("not a Rerun proxy URL"),
        "{}",
        banner(&h)
    );
    // One step, so that there is something to save.
    h.state_mut().robot.sim.single_step(&mut ());
    h.run_steps(1);
    for (path, says) in [
        (String::new(), "give the file"),
        (dir.join("x.mcap").display().to_string(), "must end in .rrd"),
        (
            dir.join("no/such/dir/x.rrd").display().to_string(),
            "cannot write",
        ),
    ] {
        h.state_mut().shell.messages.clear();
        h.state_mut().shell.rerun.path = path.clone();
        menu_click(&mut h, "Save session to .rrd…");
        wait_idle(&mut h);
        let said = banner(&h);
        assert!(said.contains(says), "{path:?}: {said}");
    }
    // No step since a reset: nothing to save.
    h.state_mut().robot.sim.reset();
    h.run_steps(1);
    h.state_mut().shell.messages.clear();
    h.state_mut().shell.rerun.path = dir.join("empty.rrd").display().to_string();
    menu_click(&mut h, "Save session to .rrd…");
    wait_idle(&mut h);
    assert!(banner(&h).contains("nothing to save"), "{}", banner(&h));
    assert!(!dir.join("empty.rrd").exists());

    h.state_mut().shell.messages.clear();
    let port = free_port();
    h.state_mut().shell.rerun.url = format!("rerun+http://127.0.0.1:{port}/proxy");
    menu_click(&mut h, "Stream live to viewer");
    assert!(h.state().shell.rerun.streaming(), "{}", banner(&h));
    h.state_mut().robot.sim.paused = false;
    // Past the 2 s the connection gets before it is reported (wall time, bounded).
    let deadline = Instant::now() + Duration::from_secs(60);
    while !banner(&h).contains("nothing answers at") {
        assert!(Instant::now() < deadline, "not said: {}", banner(&h));
        std::thread::sleep(Duration::from_millis(50));
        h.step();
    }
    let stepped = h.state().robot.sim.steps();
    h.run_steps(4);
    assert!(h.state().robot.sim.steps() > stepped, "the app goes on");
    menu_click(&mut h, "Stream live to viewer");
    wait_idle(&mut h);
    let said = banner(&h);
    assert_eq!(said.matches("nothing answers at").count(), 1, "{said}");
    let closed = said
        .lines()
        .find(|l| l.contains("closed:"))
        .unwrap_or_else(|| panic!("no closing line: {said}"));
    let unsent: u64 = closed
        .split(" not sent")
        .next()
        .unwrap()
        .rsplit(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(unsent > 0, "{closed}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn snapshot_open_rerun_menu() {
    let mut h = app_harness([1280.0, 800.0]);
    h.run_steps(2);
    h.get_by_label("Rerun").click();
    h.run_steps(2);
    assert!(h.query_by_label("Save session to .rrd…").is_some());
    assert!(h.query_by_label("Stream live to viewer").is_some());
    h.snapshot("app_rerun_menu");
}
