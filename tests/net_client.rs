//! The poll-based rosbridge client (feature `ws-client`, ewebsock) against the node:
//! master poses in, R_sd back out on a topic of its own; a server that restarts is
//! reconnected to.
#![cfg(all(native_net, feature = "ws-client"))]

#[path = "net_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use iom_viz::geometry::so3::{self, rot_from_wxyz};
use iom_viz::net::client::{ClientConfig, ClientEvent, ReconnectPolicy, RosbridgeClient};
use iom_viz::net::protocol::Flavour;
use iom_viz::net::server::ServerConfig;
use serde_json::json;
use support::*;

/// Polls a client, keeping the events of a batch that were not looked at yet.
struct Poller {
    client: RosbridgeClient,
    backlog: Vec<ClientEvent>,
    /// The clock handed to `poll_at` (`None`: plain `poll`, no reconnecting).
    clock: Option<Instant>,
}

impl Poller {
    fn new(client: RosbridgeClient) -> Self {
        Self {
            client,
            backlog: Vec::new(),
            clock: None,
        }
    }

    /// With the reconnect policy at work: polls with `poll_at` and a monotonic clock.
    fn reconnecting(client: RosbridgeClient) -> Self {
        Self {
            clock: Some(Instant::now()),
            ..Self::new(client)
        }
    }

    /// Poll until `pred` accepts an event (bounded: [`WAIT`]).
    async fn until(&mut self, mut pred: impl FnMut(&ClientEvent) -> bool) -> ClientEvent {
        let deadline = Instant::now() + WAIT;
        while Instant::now() < deadline {
            let mut events = std::mem::take(&mut self.backlog);
            events.extend(match self.clock {
                Some(t0) => self.client.poll_at(t0.elapsed().as_secs_f64()),
                None => self.client.poll(),
            });
            if let Some(i) = events.iter().position(&mut pred) {
                let e = events.remove(i);
                self.backlog = events.split_off(i);
                return e;
            }
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        panic!("no matching event in time");
    }
}

/// Wait until the server has a client with `n` subscriptions (bounded).
async fn subscriptions_registered(srv: &Running, n: usize) {
    for _ in 0..1000 {
        if srv
            .handle
            .stats()
            .per_client
            .iter()
            .any(|c| c.subscriptions.len() == n)
        {
            return;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    panic!("subscriptions not registered in time");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ws_client_takes_master_poses_and_publishes_r_sd() {
    let srv = start(loopback_config(), default_engine()).await;
    let mut app = Poller::new(
        RosbridgeClient::connect(ClientConfig {
            url: srv.url(),
            extra_topics: vec!["/iom/slave_pose_desired".into(), "/iom/mapping".into()],
            ..Default::default()
        })
        .unwrap(),
    );
    app.until(|e| matches!(e, ClientEvent::Connected)).await;
    assert!(app.client.is_connected());
    let mut probe = TestClient::connect(&srv.url()).await;
    subscriptions_registered(&srv, 3).await;
    let q = [0.0, 0.2f64.sin(), 0.0, 0.2f64.cos()];
    probe
        .send_json(publish("/iom/master_pose", pose_msg(7, [0.1, 0.2, 0.3], q)))
        .await;
    let ClientEvent::Master(m) = app.until(|e| matches!(e, ClientEvent::Master(_))).await else {
        unreachable!()
    };
    assert_eq!(m.header.seq, Some(7));
    assert_eq!(m.position.x, 0.1);
    let ClientEvent::Pose { topic, pose } =
        app.until(|e| matches!(e, ClientEvent::Pose { .. })).await
    else {
        unreachable!()
    };
    assert_eq!(topic, "/iom/slave_pose_desired");
    assert_eq!(pose.header.stamp, m.header.stamp);
    app.until(|e| {
        matches!(e, ClientEvent::Message { topic, msg } if topic == "/iom/mapping" && msg["method"] == "iom")
    })
    .await;
    // The app publishes its own R_sd back (relayed to any subscriber).
    probe.subscribe("/app/r_sd", None).await;
    probe.sync().await;
    app.client.publish_pose(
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

/// A rosbridge server that goes away and comes back on the same address is reconnected
/// to: the client reports the loss, tries again with growing delays while nothing
/// listens, then subscribes again and takes master poses from the new server. Without a
/// policy it stays closed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ws_client_reconnects_to_a_restarted_server() {
    let srv = start(loopback_config(), default_engine()).await;
    let addr = srv.addr;
    let policy = ReconnectPolicy {
        first_delay_s: 0.02,
        max_delay_s: 0.2,
    };
    let mut app = Poller::reconnecting(
        RosbridgeClient::connect(ClientConfig {
            url: srv.url(),
            reconnect: Some(policy),
            ..Default::default()
        })
        .unwrap(),
    );
    let mut plain = Poller::new(
        RosbridgeClient::connect(ClientConfig {
            url: srv.url(),
            ..Default::default()
        })
        .unwrap(),
    );
    app.until(|e| matches!(e, ClientEvent::Connected)).await;
    plain.until(|e| matches!(e, ClientEvent::Connected)).await;
    srv.stop().await;
    // Lost; then, with nothing listening, attempts that fail and back off.
    let first = app
        .until(|e| matches!(e, ClientEvent::Reconnecting { .. }))
        .await;
    assert_eq!(
        first,
        ClientEvent::Reconnecting {
            attempt: 1,
            in_s: 0.02
        }
    );
    let ClientEvent::Reconnecting { attempt, in_s } = app
        .until(|e| matches!(e, ClientEvent::Reconnecting { attempt: 3, .. }))
        .await
    else {
        unreachable!()
    };
    assert_eq!((attempt, in_s), (3, 0.08));
    assert!(!app.client.is_connected());
    // The server comes back on the same address.
    let srv = start(
        ServerConfig {
            bind: addr,
            ..loopback_config()
        },
        default_engine(),
    )
    .await;
    app.until(|e| matches!(e, ClientEvent::Connected)).await;
    assert!(app.client.is_connected());
    subscriptions_registered(&srv, 1).await;
    let mut probe = TestClient::connect(&srv.url()).await;
    let q = [0.0, 0.1f64.sin(), 0.0, 0.1f64.cos()];
    probe
        .send_json(publish("/iom/master_pose", pose_msg(9, [0.0; 3], q)))
        .await;
    let ClientEvent::Master(m) = app.until(|e| matches!(e, ClientEvent::Master(_))).await else {
        unreachable!()
    };
    assert_eq!(m.header.seq, Some(9));
    // The client without a policy saw the loss and stayed closed.
    plain
        .until(|e| matches!(e, ClientEvent::Closed | ClientEvent::Error(_)))
        .await;
    assert!(!plain.client.is_connected());
    assert!(
        plain.client.poll().is_empty(),
        "no reconnect without a policy"
    );
    srv.stop().await;
}

#[test]
fn reconnect_delays_double_up_to_the_cap() {
    let p = ReconnectPolicy {
        first_delay_s: 0.5,
        max_delay_s: 5.0,
    };
    let d: Vec<f64> = (1..=7).map(|a| p.delay_s(a)).collect();
    assert_eq!(d, [0.5, 1.0, 2.0, 4.0, 5.0, 5.0, 5.0]);
    assert_eq!(p.delay_s(u32::MAX), 5.0);
}
