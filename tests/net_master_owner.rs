//! One master at a time, over real websockets on 127.0.0.1: the first client to publish
//! master poses owns the master input; another client's samples get a `status` error
//! naming the owner and do not move R_sd; the owner's disconnect hands the input over; the
//! takeover topic works only for an authenticated client of a server with a token; and
//! `allow_multiple_masters` maps every client, interleaved. Every wait is bounded.
#![cfg(native_net)]

#[path = "net_support/mod.rs"]
mod support;

use std::time::Duration;

use iom_viz::net::node::NodeConfig;
use iom_viz::net::server::ServerConfig;
use serde_json::{Value, json};
use support::*;
use tokio_tungstenite::MaybeTlsStream;

const MASTER: &str = "/iom/master_pose";
const DESIRED: &str = "/iom/slave_pose_desired";
const MAPPING: &str = "/iom/mapping";
const TAKE: &str = "/iom/take_master";
const TOKEN: &str = "owner token";

/// A master pose publish with a request id; the orientation is a rotation of `angle` about z.
fn pose(seq: u32, angle: f64, id: &str) -> Value {
    let (s, c) = (0.5 * angle).sin_cos();
    let mut v = publish(MASTER, pose_msg(seq, [0.0; 3], [0.0, 0.0, s, c]));
    v["id"] = json!(id);
    v
}

/// A stale timeout longer than any wait here: the owner stays the owner between its
/// samples however slowly a loaded machine runs the test (the stale hand-over is the node's
/// unit test, with injected time).
const LONG_STALE_NS: u64 = 3_600_000_000_000;

/// A loopback server whose owner never goes stale during a test.
fn owner_config() -> ServerConfig {
    ServerConfig {
        node: NodeConfig {
            stale_timeout_ns: LONG_STALE_NS,
            ..Default::default()
        },
        ..loopback_config()
    }
}

/// The client's own address, as the server sees its peer.
fn local_addr(c: &TestClient) -> String {
    match c.ws.get_ref() {
        MaybeTlsStream::Plain(s) => s.local_addr().unwrap().to_string(),
        _ => unreachable!("plain ws"),
    }
}

/// A subscriber of R_sd and the mapping report, ready.
async fn watcher(url: &str) -> TestClient {
    let mut w = TestClient::connect(url).await;
    w.subscribe(DESIRED, None).await;
    w.subscribe(MAPPING, None).await;
    w.sync().await;
    w
}

/// Every frame up to the reply of a [`TestClient::sync`], the reply excluded.
async fn frames_until_sync(c: &mut TestClient) -> Vec<Value> {
    c.send_json(json!({"op":"unadvertise","topic":"/__sync__","id":"sync"}))
        .await;
    let mut got = Vec::new();
    for _ in 0..100_000 {
        let v = c.recv().await;
        if v["op"] == "status" && v["id"] == "sync" {
            return got;
        }
        got.push(v);
    }
    panic!("no sync reply");
}

/// The next output set as the watcher sees it: `header.seq`, R_sd as [w, x, y, z], the
/// mapping report.
async fn next_output(w: &mut TestClient) -> (u64, [f64; 4], Value) {
    let d = w.next_on(DESIRED).await;
    let m = w.next_on(MAPPING).await;
    let seq = d["header"]["seq"].as_u64().unwrap();
    assert_eq!(m["header"]["seq"].as_u64(), Some(seq), "{m}");
    (seq, wxyz(&d), m)
}

/// Wait (bounded) until the server has no master owner.
async fn owner_released(srv: &Running) {
    for _ in 0..200 {
        if srv.handle.stats().master_owner.is_none() {
            return;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    panic!("the owner was not released: {:?}", srv.handle.stats());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_publisher_is_refused_and_does_not_move_r_sd() {
    let srv = start(owner_config(), default_engine()).await;
    let mut w = watcher(&srv.url()).await;
    let mut a = TestClient::connect(&srv.url()).await;
    let mut b = TestClient::connect(&srv.url()).await;

    a.send_json(pose(1, 0.0, "a1")).await;
    let (seq, r1, m1) = next_output(&mut w).await;
    assert_eq!(seq, 1);
    let owner_id = m1["master_owner"].as_u64().expect("an owner id");
    assert_eq!(m1["master_contention"], 0);

    // B publishes a very different orientation: refused, with its id, naming A.
    b.send_json(pose(2, 2.0, "b2")).await;
    let st = b.next_status().await;
    assert_eq!(st["level"], "error", "{st}");
    assert_eq!(st["id"], "b2", "{st}");
    let msg = st["msg"].as_str().unwrap();
    let expect = format!("master owned by client {owner_id} ({})", local_addr(&a));
    assert!(msg.contains(&expect), "{msg} should contain {expect}");
    b.sync().await;

    // The next output set is A's next sample (same pose: the ideal slave already sits at
    // its R_sd, so R_sd is unchanged); B's made none and did not move the slave.
    a.send_json(pose(3, 0.0, "a3")).await;
    let (seq, r, m) = next_output(&mut w).await;
    assert_eq!(seq, 3, "B's refused sample made no output");
    for k in 0..4 {
        assert!((r[k] - r1[k]).abs() < 1e-12, "R_sd moved: {r:?} vs {r1:?}");
    }
    assert_eq!(m["master_owner"].as_u64(), Some(owner_id));
    assert_eq!(m["master_contention"], 1, "{m}");

    let s = srv.handle.stats();
    assert_eq!(s.master_contention, 1);
    let o = s.master_owner.expect("owner in stats");
    assert_eq!((o.id, o.addr), (owner_id, local_addr(&a)));
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_owners_disconnect_hands_the_master_over() {
    let srv = start(owner_config(), default_engine()).await;
    let mut w = watcher(&srv.url()).await;
    let mut a = TestClient::connect(&srv.url()).await;
    let mut b = TestClient::connect(&srv.url()).await;
    a.send_json(pose(1, 0.0, "a1")).await;
    let (_, _, m) = next_output(&mut w).await;
    let a_id = m["master_owner"].as_u64().unwrap();
    b.send_json(pose(2, 0.5, "b2")).await;
    assert_eq!(b.next_status().await["id"], "b2");

    let _ = a.ws.close(None).await;
    drop(a);
    owner_released(&srv).await;
    b.send_json(pose(3, 0.5, "b3")).await;
    let (seq, _, m) = next_output(&mut w).await;
    assert_eq!(seq, 3);
    let b_id = m["master_owner"].as_u64().unwrap();
    assert_ne!(b_id, a_id);
    assert!(
        frames_until_sync(&mut b)
            .await
            .iter()
            .all(|v| v["level"] != "error"),
        "B is mapped now"
    );
    let s = srv.handle.stats();
    assert_eq!(s.master_owner.map(|o| o.id), Some(b_id));
    assert_eq!((s.master_contention, s.master_handovers), (1, 1));
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn takeover_without_a_token_is_refused() {
    let srv = start(owner_config(), default_engine()).await;
    let mut w = watcher(&srv.url()).await;
    let mut a = TestClient::connect(&srv.url()).await;
    let mut b = TestClient::connect(&srv.url()).await;
    a.send_json(pose(1, 0.0, "a1")).await;
    next_output(&mut w).await;
    b.send_json(json!({"op":"publish","topic":TAKE,"msg":{},"id":"take"}))
        .await;
    let st = b.next_status().await;
    assert_eq!((&st["level"], &st["id"]), (&json!("error"), &json!("take")));
    assert!(st["msg"].as_str().unwrap().contains("token"), "{st}");
    // Still A's.
    b.send_json(pose(2, 1.0, "b2")).await;
    let st = b.next_status().await;
    assert!(
        st["msg"].as_str().unwrap().contains("master owned by"),
        "{st}"
    );
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_authenticated_client_takes_the_master_over() {
    let cfg = ServerConfig {
        token: Some(TOKEN.into()),
        ..owner_config()
    };
    let srv = start(cfg, default_engine()).await;
    let url = format!("{}/?token={}", srv.url(), TOKEN.replace(' ', "%20"));
    let mut w = watcher(&url).await;
    let mut a = TestClient::connect(&url).await;
    let mut b = TestClient::connect(&url).await;
    b.send_json(json!({"op":"set_level","level":"info"})).await;
    a.send_json(pose(1, 0.0, "a1")).await;
    let (_, _, m) = next_output(&mut w).await;
    let a_id = m["master_owner"].as_u64().unwrap();

    b.send_json(json!({"op":"publish","topic":TAKE,"msg":{},"id":"take"}))
        .await;
    let st = b.next_status().await;
    assert_eq!((&st["level"], &st["id"]), (&json!("info"), &json!("take")));
    let text = st["msg"].as_str().unwrap();
    assert!(
        text.contains(&format!(
            "taken over from client {a_id} ({})",
            local_addr(&a)
        )),
        "{text}"
    );
    // Now A is the one refused, and B's samples are mapped.
    a.send_json(pose(2, 0.0, "a2")).await;
    let st = a.next_status().await;
    assert_eq!((&st["level"], &st["id"]), (&json!("error"), &json!("a2")));
    a.sync().await;
    b.send_json(pose(3, 1.0, "b3")).await;
    let (seq, _, m) = next_output(&mut w).await;
    assert_eq!(seq, 3, "A's refused sample made no output");
    assert_ne!(m["master_owner"].as_u64(), Some(a_id));
    assert_eq!(m["master_contention"], 1);
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn allow_multiple_masters_interleaves() {
    let cfg = ServerConfig {
        node: NodeConfig {
            allow_multiple_masters: true,
            ..Default::default()
        },
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    let mut w = watcher(&srv.url()).await;
    let mut a = TestClient::connect(&srv.url()).await;
    let mut b = TestClient::connect(&srv.url()).await;
    let mut owners = Vec::new();
    for k in 1..=4u32 {
        let c = if k % 2 == 1 { &mut a } else { &mut b };
        c.send_json(pose(k, 0.3 * f64::from(k), "m")).await;
        let (seq, _, m) = next_output(&mut w).await;
        assert_eq!(seq, u64::from(k));
        owners.push(m["master_owner"].as_u64().unwrap());
        assert_eq!(m["master_contention"], 0);
    }
    assert_ne!(owners[0], owners[1]);
    assert_eq!((owners[0], owners[1]), (owners[2], owners[3]));
    for c in [&mut a, &mut b] {
        let got = frames_until_sync(c).await;
        assert!(got.iter().all(|v| v["level"] != "error"), "{got:?}");
    }
    assert_eq!(srv.handle.stats().master_contention, 0);
    srv.stop().await;
}
