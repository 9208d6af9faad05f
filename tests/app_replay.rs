//! Recordings in the native app under egui_kittest (lavapipe), clicked like a user would:
//! "Record" a scripted robot-mode run, "Stop" (it opens in replay mode), scrub forwards and
//! back, and compare every lane's replayed R_sd with an independent run of the same
//! script stepped here; the markers are listed and a click on one seeks there; a truncated
//! file opens its readable prefix and the banner says so.
#![cfg(all(feature = "app", feature = "recordings", feature = "cli"))]

#[path = "app_support/mod.rs"]
mod app_support;

use std::path::PathBuf;

use app_support::app_harness;
use egui_kittest::kittest::Queryable;
use iom_viz::geometry::{Rot, so3};
use iom_viz::robot::Configuration;
use iom_viz::session::StepRecord;
use iom_viz::session::driver::{Drive, ScriptChoice, Sim};

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("iom-viz-app-replay-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Record Fig. 9's configuration-3 script side by side from the app; return the harness in
/// replay mode and the file.
fn record_and_open(
    dir: &std::path::Path,
) -> (
    egui_kittest::Harness<'static, iom_viz::app::testing::IomApp>,
    PathBuf,
) {
    let path = dir.join("run.mcap");
    let mut h = app_harness([1400.0, 1000.0]);
    h.run_steps(1);
    {
        let app = h.state_mut();
        app.mode = iom_viz::app::testing::Mode::Robot;
        app.set_robot_lanes(iom_viz::geometry::Method::Iom, true);
        app.robot
            .sim
            .set_drive(Drive::Script(ScriptChoice::Rotations(Configuration::Three)));
        app.replay.record_path = path.display().to_string();
    }
    h.run_steps(1);
    h.get_by_label("⏺ Record").click();
    // The click, then the request it made (done before the next frame's panels).
    h.run_steps(2);
    assert!(
        h.state().replay.recorder.is_some(),
        "{:?}",
        h.state().shell.messages
    );
    {
        let app = h.state_mut();
        app.robot.sim.set_speed(10.0);
        app.robot.sim.paused = false;
    }
    // Bounded: the script pauses itself at its end.
    for _ in 0..2_000 {
        h.run_steps(1);
        if h.state().robot.sim.finished() {
            break;
        }
    }
    assert!(h.state().robot.sim.finished());
    // The red indicator is up while recording.
    let _ = h.get_by_label("⏺ REC");
    h.get_by_label("⏹ Stop").click();
    h.run_steps(2);
    assert!(h.state().replay.active(), "{:?}", h.state().shell.messages);
    (h, path)
}

/// The same script stepped here from a fresh simulation of the app's configuration.
fn original(app: &iom_viz::app::testing::IomApp) -> Vec<Vec<StepRecord>> {
    let t = &app.tuning.editor.applied;
    let methods = t.methods();
    let mut sim = Sim::new(t.session_config(), &methods).unwrap();
    sim.set_drive(Drive::Script(ScriptChoice::Rotations(Configuration::Three)));
    let mut out = vec![Vec::new(); methods.len()];
    while sim.single_step(&mut |lane: usize, r: &StepRecord| out[lane].push(*r)) {}
    out
}

fn rot_eq(a: &Rot, b: &Rot) -> f64 {
    so3::distance(a, b)
}

#[test]
fn a_recorded_run_replays_bit_for_bit_and_its_markers_seek() {
    let dir = out_dir("roundtrip");
    let (mut h, _path) = record_and_open(&dir);
    let orig = original(h.state());
    let orig_methods = h.state().robot.sim.methods().to_vec();
    let n = orig[0].len();
    let player_len = h.state().replay.player.as_ref().unwrap().len();
    assert_eq!(player_len, n, "every control step is one recorded sample");
    assert_eq!(h.state().robot.sim.methods().len(), 3);
    // Forwards, back over a checkpoint, to the end, to the start.
    for k in [1, 10, 2_500, 999, n, 1_001, n / 2, 1] {
        h.state_mut().replay_seek(k);
        let app = h.state();
        assert_eq!(app.replay.player.as_ref().unwrap().position(), k);
        for (lane, l) in app.robot.sim.session().lanes().iter().enumerate() {
            let r = l.last().expect("a step was taken");
            let o = &orig[lane][k - 1];
            assert_eq!(r.t, o.t, "lane {lane} at {k}");
            let d = rot_eq(&r.r_sd, &o.r_sd);
            assert!(d <= 1e-12, "lane {lane} at {k}: R_sd off by {d:e} rad");
            assert!((r.p_sd - o.p_sd).norm() <= 1e-12);
            assert_eq!(r.r_sd, o.r_sd, "lane {lane} at {k}: bit for bit");
        }
        // The geometry views follow the selected lane.
        let sel = app.robot.sim.selected();
        assert_eq!(app.geometry.inputs.r_s, orig[sel][k - 1].r_s);
    }
    // What the Rerun menu's "Save" writes in replay mode: the recording re-run from its
    // start to the scrub position, every lane's records in step order, bit for bit.
    let k = n / 2;
    h.state_mut().replay_seek(k);
    let saved = h.state().replay.player.as_ref().unwrap().records_upto(k);
    assert_eq!(saved.len(), k * orig.len());
    for (i, r) in saved.iter().enumerate() {
        let (step, lane) = (i / orig.len(), i % orig.len());
        assert_eq!(r.r_sd, orig[lane][step].r_sd, "record {i}");
        assert_eq!(r.t, orig[lane][step].t, "record {i}");
    }
    let markers = h.state().replay.markers.clone();
    assert!(
        markers
            .iter()
            .any(|m| m.kind == iom_viz::app::testing::MarkerKind::Clutch),
        "{markers:?}"
    );
    let worst: Vec<_> = markers
        .iter()
        .filter(|m| m.kind == iom_viz::app::testing::MarkerKind::WorstTracking)
        .collect();
    assert_eq!(worst.len(), 3, "one per lane: {markers:?}");
    // The worst tracking error is where the list says (independent: the original run).
    for (lane, w) in worst.iter().enumerate() {
        let e_at = orig[lane][w.sample as usize].tracking_error();
        let e_max = orig[lane]
            .iter()
            .map(|r| r.tracking_error())
            .fold(0.0, f64::max);
        assert!(
            (e_at - e_max).abs() <= 1e-9 * e_max.max(1.0),
            "lane {lane}: {e_at} vs {e_max}"
        );
    }
    let target = worst[1];
    let dt = h.state().robot.sim.dt_s();
    let label = format!("{:.3} s  {}", (target.sample + 1) as f64 * dt, target.text);
    h.get_by_label(&label).click();
    h.run_steps(2);
    assert_eq!(
        h.state().replay.player.as_ref().unwrap().position(),
        target.sample as usize + 1
    );
    // A tuning change (one lane) re-runs at once, at the same sample.
    let pos = target.sample as usize + 1;
    h.state_mut()
        .set_robot_lanes(iom_viz::geometry::Method::Dmm, false);
    h.run_steps(1);
    let app = h.state();
    assert_eq!(app.robot.sim.methods(), [iom_viz::geometry::Method::Dmm]);
    assert_eq!(app.replay.player.as_ref().unwrap().position(), pos);
    let lanes = h.state().tuning.editor.applied.methods();
    let _ = lanes;
    let dmm_lane = orig_methods
        .iter()
        .position(|m| *m == iom_viz::geometry::Method::Dmm)
        .unwrap();
    let dmm = &orig[dmm_lane][pos - 1];
    let r = app.robot.sim.session().lanes()[0].last().unwrap();
    assert_eq!(
        r.r_sd, dmm.r_sd,
        "the DMM lane alone replays as it ran beside the others"
    );
    // Play on to the end.
    h.get_by_label("▶ Play").click();
    for _ in 0..2_000 {
        h.run_steps(1);
        if h.state().replay.player.as_ref().unwrap().paused {
            break;
        }
    }
    assert_eq!(h.state().replay.player.as_ref().unwrap().position(), n);
    h.get_by_label("Close replay").click();
    h.run_steps(2);
    assert!(!h.state().replay.active());
}

#[test]
fn a_truncated_recording_opens_its_prefix_and_says_so() {
    let dir = out_dir("truncated");
    let (mut h, path) = record_and_open(&dir);
    let full = h.state().replay.player.as_ref().unwrap().len();
    let bytes = std::fs::read(&path).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    h.state_mut().close_replay();
    h.state_mut().shell.messages.clear();
    assert!(
        h.state_mut().open_recording(&cut),
        "{:?}",
        h.state().shell.messages
    );
    h.run_steps(1);
    let app = h.state();
    let len = app.replay.player.as_ref().unwrap().len();
    assert!(len > 0 && len < full, "{len} of {full}");
    assert!(
        app.shell
            .messages
            .iter()
            .any(|m| m.contains("only the first")),
        "{:?}",
        app.shell.messages
    );
    // Not a recording at all: said, nothing replaced.
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap").unwrap();
    let mut h2 = app_harness([1000.0, 700.0]);
    h2.run_steps(1);
    assert!(!h2.state_mut().open_recording(&junk));
    assert!(!h2.state().replay.active());
    assert!(
        h2.state()
            .shell
            .messages
            .iter()
            .any(|m| m.starts_with("Open:"))
    );
}

#[test]
fn replay_mode_snapshot() {
    let dir = out_dir("snapshot");
    let (mut h, _) = record_and_open(&dir);
    let n = h.state().replay.player.as_ref().unwrap().len();
    h.state_mut().replay_seek(n * 3 / 5);
    h.state_mut().plots.open = true;
    h.run_steps(3);
    h.snapshot("app_replay_mode");
}
