//! The poll-based rosbridge client (feature `ws-client`, ewebsock) against the node:
//! master poses in, R_sd back out on a topic of its own.
#![cfg(all(native_net, feature = "ws-client"))]

#[path = "net_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use iom_viz::geometry::so3::{self, rot_from_wxyz};
use iom_viz::net::client::{ClientConfig, ClientEvent, RosbridgeClient};
use iom_viz::net::protocol::Flavour;
use serde_json::json;
use support::*;

/// Events polled but not yet looked at (a poll returns a batch).
static BACKLOG: std::sync::Mutex<Vec<ClientEvent>> = std::sync::Mutex::new(Vec::new());

/// Poll until `pred` accepts an event (bounded: 10 s); later events of the batch are kept.
async fn poll_until(
    c: &mut RosbridgeClient,
    mut pred: impl FnMut(&ClientEvent) -> bool,
) -> ClientEvent {
    let deadline = Instant::now() + WAIT;
    while Instant::now() < deadline {
        let mut events = std::mem::take(&mut *BACKLOG.lock().unwrap());
        events.extend(c.poll());
        if let Some(i) = events.iter().position(&mut pred) {
            let e = events.remove(i);
            *BACKLOG.lock().unwrap() = events.split_off(i);
            return e;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    panic!("no matching event in time");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ws_client_takes_master_poses_and_publishes_r_sd() {
    let srv = start(loopback_config(), default_engine()).await;
    let mut app = RosbridgeClient::connect(ClientConfig {
        url: srv.url(),
        extra_topics: vec!["/iom/slave_pose_desired".into(), "/iom/mapping".into()],
        ..Default::default()
    })
    .unwrap();
    poll_until(&mut app, |e| matches!(e, ClientEvent::Connected)).await;
    assert!(app.is_connected());
    // Let the subscriptions land (the server answers a sync probe after them).
    let mut probe = TestClient::connect(&srv.url()).await;
    let mut ok = false;
    for _ in 0..200 {
        let s = srv.handle.stats();
        if s.per_client.iter().any(|c| c.subscriptions.len() == 3) {
            ok = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(ok, "subscriptions registered");
    let q = [0.0, 0.2f64.sin(), 0.0, 0.2f64.cos()];
    probe
        .send_json(publish("/iom/master_pose", pose_msg(7, [0.1, 0.2, 0.3], q)))
        .await;
    let ClientEvent::Master(m) =
        poll_until(&mut app, |e| matches!(e, ClientEvent::Master(_))).await
    else {
        unreachable!()
    };
    assert_eq!(m.header.seq, Some(7));
    assert_eq!(m.position.x, 0.1);
    let ClientEvent::Pose { topic, pose } =
        poll_until(&mut app, |e| matches!(e, ClientEvent::Pose { .. })).await
    else {
        unreachable!()
    };
    assert_eq!(topic, "/iom/slave_pose_desired");
    assert_eq!(pose.header.stamp, m.header.stamp);
    poll_until(&mut app, |e| {
        matches!(e, ClientEvent::Message { topic, msg } if topic == "/iom/mapping" && msg["method"] == "iom")
    })
    .await;
    // The app publishes its own R_sd back (relayed to any subscriber).
    probe.subscribe("/app/r_sd", None).await;
    probe.sync().await;
    app.publish_pose(
        "/app/r_sd",
        &pose.header,
        &pose.position,
        &pose.orientation,
        Flavour::Ros1,
    );
    let back = probe.next_on("/app/r_sd").await;
    let r = rot_from_wxyz("back", wxyz(&back)).unwrap();
    assert!(so3::distance(&r, &pose.orientation) < 1e-12);
    assert_eq!(back["header"]["seq"], json!(7));
    drop(app);
    srv.stop().await;
}
