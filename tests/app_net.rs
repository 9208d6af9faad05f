//! The app's client mode end to end (native): the app, driven frame by frame through its
//! real UI loop, connects to the node, takes a master pose published by another client,
//! maps it, and publishes its own R_sd back; a third party receives that R_sd and it is
//! the core's mapping of the pose the app received (1e-12).
#![cfg(all(feature = "app", feature = "net"))]

#[path = "net_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use iom_viz::app::testing::{ClientState, IomApp};
use iom_viz::geometry::mapping::map;
use iom_viz::geometry::so3::{self, rot_from_wxyz};
use iom_viz::geometry::{FopOptions, MapInput};
use nalgebra::Vector3;
use support::*;

/// Run app frames (with a short sleep, the client's socket lives on its own thread) until
/// `done` holds; bounded by [`WAIT`].
fn frames_until(h: &mut Harness<'_, IomApp>, mut done: impl FnMut(&IomApp) -> bool) {
    let deadline = Instant::now() + WAIT;
    while !done(h.state()) {
        assert!(Instant::now() < deadline, "app did not get there in time");
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// `app` connected (client mode, publishing R_sd) to `srv`, its master subscription in
/// place, and a probe client subscribed to the app's R_sd topic.
fn connected_app(
    rt: &tokio::runtime::Runtime,
    srv: &Running,
    mut app: IomApp,
) -> (Harness<'static, IomApp>, TestClient, String) {
    app.net.url = srv.url();
    app.net.publish_sd = true;
    let sd_topic = app.net.sd_topic.clone();
    app.net.connect();
    let mut h = Harness::builder()
        .with_size([1100.0, 700.0])
        .build_ui_state(|ui, app: &mut IomApp| app.ui(ui), app);
    frames_until(&mut h, |a| a.net.state == ClientState::Connected);
    // The app's master subscription must be in place before a pose is sent.
    let deadline = Instant::now() + WAIT;
    while !srv
        .handle
        .stats()
        .per_client
        .iter()
        .any(|c| !c.subscriptions.is_empty())
    {
        assert!(Instant::now() < deadline, "app subscribed in time");
        h.step();
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut probe = rt.block_on(TestClient::connect(&srv.url()));
    rt.block_on(async {
        probe.subscribe(&sd_topic, None).await;
        probe.sync().await;
    });
    (h, probe, sd_topic)
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap()
}

#[test]
fn app_publishes_r_sd_of_the_live_master_pose() {
    let rt = runtime();
    let srv = rt.block_on(start(loopback_config(), default_engine()));
    let (mut h, mut probe, sd_topic) = connected_app(&rt, &srv, IomApp::default());
    let r_s = h.state().geometry.inputs.r_s;
    let kappa = h.state().geometry.derived.kappa;
    // A master orientation far from the default R_m, so following it is visible.
    let q = [0.3f64.sin() * 0.6, 0.3f64.sin() * 0.8, 0.0, 0.3f64.cos()];
    rt.block_on(probe.send_json(publish(
        "/iom/master_pose",
        pose_msg(41, [0.1, -0.2, 0.3], q),
    )));
    frames_until(&mut h, |a| a.net.published >= 1);
    let back = rt.block_on(probe.next_on(&sd_topic));
    let r_m = rot_from_wxyz("sent", [q[3], q[0], q[1], q[2]]).unwrap();
    assert!(so3::distance(&h.state().geometry.inputs.r_m, &r_m) < 1e-12);
    // The stamp of the master sample rides along (latency measurement by the client).
    assert_eq!(back["header"]["stamp"]["secs"], 1041);
    let got = rot_from_wxyz("back", wxyz(&back)).unwrap();
    let want = map(
        h.state().method(),
        &MapInput {
            r_m,
            r_s,
            kappa,
            p_m: Vector3::zeros(),
        },
        &FopOptions::default(),
        None,
    );
    assert!(
        so3::distance(&got, &want.r_sd) < 1e-12,
        "published R_sd is the core's IOM output"
    );
    drop(h);
    rt.block_on(srv.stop());
}

/// Robot mode with a manual master: a live pose becomes the simulation's raw master
/// reading, the simulated slave follows it, and the R_sd the app publishes back is the
/// simulation's own, on γ(θ) = R_m exp(θκ) (IOM) to 1e-9.
#[test]
fn robot_mode_takes_live_poses_as_the_master() {
    use iom_viz::session::driver::Drive;
    let rt = runtime();
    let srv = rt.block_on(start(loopback_config(), default_engine()));
    let mut app = IomApp::default();
    app.mode = iom_viz::app::testing::Mode::Robot;
    assert_eq!(app.robot.sim.drive(), Drive::Manual);
    let (mut h, mut probe, sd_topic) = connected_app(&rt, &srv, app);
    // Clutch on a first pose, then move the master by 0.4 rad about y and 5 cm in x.
    let q0 = [0.0, 0.0, 0.0, 1.0];
    rt.block_on(probe.send_json(publish(
        "/iom/master_pose",
        pose_msg(1, [0.3, 0.0, 0.2], q0),
    )));
    frames_until(&mut h, |a| a.net.published >= 1);
    let q1 = [0.0, 0.2f64.sin(), 0.0, 0.2f64.cos()];
    rt.block_on(probe.send_json(publish(
        "/iom/master_pose",
        pose_msg(2, [0.35, 0.0, 0.2], q1),
    )));
    frames_until(&mut h, |a| a.net.published >= 2);
    // The step of the frame that published (publishing follows the step in that frame).
    let rec = *h.state().robot.sim.last().expect("the simulation stepped");
    let (p_raw, r_raw) = h.state().robot.sim.master_raw();
    assert!((p_raw - Vector3::new(0.35, 0.0, 0.2)).norm() < 1e-12);
    let want = rot_from_wxyz("sent", [q1[3], q1[0], q1[1], q1[2]]).unwrap();
    assert!(so3::distance(&r_raw, &want) < 1e-12);
    // Drain to the second R_sd and compare it with the step that produced it.
    let mut back = rt.block_on(probe.next_on(&sd_topic));
    while back["header"]["seq"] != 1 {
        back = rt.block_on(probe.next_on(&sd_topic));
    }
    let got = rot_from_wxyz("back", wxyz(&back)).unwrap();
    assert!(so3::distance(&got, &rec.r_sd) < 1e-12);
    assert!(rec.kappa_misalignment().unwrap_or(0.0) <= 1e-9);
    // The slave follows: run frames until the tracking error is small.
    frames_until(&mut h, |a| {
        a.robot
            .sim
            .last()
            .is_some_and(|r| r.tracking_error() < 1e-3)
    });
    drop(h);
    rt.block_on(srv.stop());
}

/// The app's embedded server keeps one master too: the first client to publish drives
/// R_m; a second client's samples are refused with a status error naming the owner and
/// leave R_m alone; the network panel shows the owner and the refusals.
#[test]
fn embedded_server_takes_one_master() {
    let rt = runtime();
    let mut app = IomApp::default();
    app.net.open = true;
    app.net.server_opts.bind = "127.0.0.1:0".into();
    // Ownership lapses one stale timeout after the owner's last sample. Two clients'
    // frames reach the node in either order, so with the default 100 ms a loaded machine
    // could let the stray's sample in first, after the lapse: the test holds ownership
    // for 10 s instead (what it checks is the refusal, not the timeout).
    app.net.server_opts.stale_timeout_s = Some(10.0);
    app.net.start_server(app.method(), 0.0);
    assert!(app.net.server_error.is_none(), "{:?}", app.net.server_error);
    let addr = app.net.server_stats().expect("running").local_addr.clone();
    let url = format!("ws://{addr}");
    let mut h = Harness::builder()
        .with_size([1100.0, 700.0])
        .build_ui_state(|ui, app: &mut IomApp| app.ui(ui), app);
    let mut owner = rt.block_on(TestClient::connect(&url));
    let mut stray = rt.block_on(TestClient::connect(&url));
    let q_owner = [0.0, 0.4f64.sin(), 0.0, 0.4f64.cos()];
    let q_stray = [0.7f64.sin(), 0.0, 0.0, 0.7f64.cos()];
    let r_owner = rot_from_wxyz("owner", [q_owner[3], q_owner[0], q_owner[1], q_owner[2]]).unwrap();
    rt.block_on(owner.send_json(publish("/iom/master_pose", pose_msg(1, [0.0; 3], q_owner))));
    frames_until(&mut h, |a| {
        so3::distance(&a.geometry.inputs.r_m, &r_owner) < 1e-12
    });
    rt.block_on(async {
        owner
            .send_json(publish("/iom/master_pose", pose_msg(2, [0.0; 3], q_owner)))
            .await;
        stray
            .send_json(publish("/iom/master_pose", pose_msg(3, [0.0; 3], q_stray)))
            .await;
    });
    let st = rt.block_on(stray.next_status());
    assert!(
        st["msg"].as_str().unwrap().contains("master owned by"),
        "{st}"
    );
    // The panel's stats catch up (every 0.5 s of the app's clock) and show the refusal.
    frames_until(&mut h, |a| {
        a.net
            .server_stats()
            .is_some_and(|s| s.master_contention == 1)
    });
    assert!(so3::distance(&h.state().geometry.inputs.r_m, &r_owner) < 1e-12);
    // The server keeps the app repainting, so a fixed number of frames, not `run`.
    h.run_steps(2);
    h.get_by_label_contains("refused samples 1");
    drop(h);
}

/// A wrong URL, as a new user types it: the panel says plainly what failed (the URL, and
/// that nothing accepted the connection there), shows the next attempt, and its button
/// stops the retrying.
#[test]
fn wrong_url_is_explained_and_retried() {
    // A port nothing listens on: bind one, note it, close it.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut app = IomApp::default();
    app.net.open = true;
    app.net.url = format!("ws://127.0.0.1:{port}");
    app.net.connect();
    let mut h = Harness::builder()
        .with_size([1100.0, 700.0])
        .build_ui_state(|ui, app: &mut IomApp| app.ui(ui), app);
    frames_until(&mut h, |a| a.net.state == ClientState::Reconnecting);
    let err = h.state().net.live.last_error.clone().unwrap_or_default();
    assert!(
        err.starts_with(&format!(
            "ws://127.0.0.1:{port}: nothing accepted the connection"
        )),
        "{err}"
    );
    h.run_steps(2);
    h.get_by_label_contains("nothing accepted the connection");
    h.get_by_label_contains("attempt ");
    assert!(h.state().net.retry.is_some_and(|(attempt, _)| attempt >= 1));
    h.get_by_label("Stop retrying").click();
    h.run_steps(2);
    assert_eq!(h.state().net.state, ClientState::Off);
    h.get_by_label("Connect");
}
