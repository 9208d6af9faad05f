//! The app's client mode end to end (native): the app, driven frame by frame through its
//! real UI loop, connects to the node, takes a master pose published by another client,
//! maps it, and publishes its own R_sd back; a third party receives that R_sd and it is
//! the core's mapping of the pose the app received (1e-12).
#![cfg(all(feature = "app", feature = "net"))]

#[path = "net_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use egui_kittest::Harness;
use iom_viz::app::IomApp;
use iom_viz::app::net_panel::ClientState;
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

#[test]
fn app_publishes_r_sd_of_the_live_master_pose() {
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let srv = rt.block_on(start(loopback_config(), default_engine()));
    let mut app = IomApp::default();
    app.net.url = srv.url();
    app.net.publish_sd = true;
    let sd_topic = app.net.sd_topic.clone();
    app.net.connect();
    let mut h = Harness::builder()
        .with_size([1100.0, 700.0])
        .build_ui_state(|ui, app: &mut IomApp| app.ui(ui), app);
    frames_until(&mut h, |a| a.net.state == ClientState::Connected);
    // The app's master subscription must be in place before the pose is sent.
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
    let r_s = h.state().inputs.r_s;
    let kappa = h.state().derived.kappa;
    // A master orientation far from the default R_m, so following it is visible.
    let q = [0.3f64.sin() * 0.6, 0.3f64.sin() * 0.8, 0.0, 0.3f64.cos()];
    rt.block_on(probe.send_json(publish(
        "/iom/master_pose",
        pose_msg(41, [0.1, -0.2, 0.3], q),
    )));
    frames_until(&mut h, |a| a.net.published >= 1);
    let back = rt.block_on(probe.next_on(&sd_topic));
    let r_m = rot_from_wxyz("sent", [q[3], q[0], q[1], q[2]]).unwrap();
    assert!(so3::distance(&h.state().inputs.r_m, &r_m) < 1e-12);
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
