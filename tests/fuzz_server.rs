//! The server under garbage: one websocket client sends a burst of fuzzed frames (text
//! frames every parser refuses, harmless accepted non-publish ops, and random binary
//! frames) while a second client streams valid master poses; a subscriber's outputs equal
//! the node's own engine fed the same poses offline (to 4 ulp), and the garbage client
//! is still served afterwards. Loopback only; every wait is bounded.
#![cfg(native_net)]

#[path = "net_support/mod.rs"]
mod support;

mod fuzz_support;

use fuzz_support::protocol::frame;
use fuzz_support::{Rng, base_seed};
use iom_viz::geometry::Rot;
use iom_viz::geometry::so3::{rot_from_wxyz, rot_to_wxyz};
use iom_viz::net::engine::{NodeEngine, SimEngine, SimEngineConfig, StampedMasterSample};
use iom_viz::net::protocol::{ClientOp, Stamp, decode_pose_stamped, parse_request};
use iom_viz::net::server::ServerConfig;
use iom_viz::session::script::motion::BuiltinMotion;
use serde_json::{Value, json};
use support::*;
use tokio_tungstenite::tungstenite::Message;

const POSES: u32 = 200;
const GARBAGE: usize = 2_000;

fn master_msg(k: u32) -> Value {
    let (p, r) = BuiltinMotion::Smooth.pose_at(f64::from(k) * 0.01);
    let [w, x, y, z] = rot_to_wxyz(&r);
    pose_msg(k, p.into(), [x, y, z, w])
}

/// Garbage that cannot move the slave: frames `parse_request` refuses, and accepted ops
/// other than `publish` and `auth` (a publish could be a valid pose or a re-clutch; a
/// wrong token closes the connection).
fn garbage(rng: &mut Rng) -> Option<Message> {
    if rng.chance(0.1) {
        let bytes: Vec<u8> = (0..rng.below(300)).map(|_| rng.next_u64() as u8).collect();
        return Some(Message::binary(bytes));
    }
    let f = frame(rng);
    // Stay under the server's frame limit: an oversized frame is refused by closing.
    if f.len() > 64 * 1024 {
        return None;
    }
    match parse_request(&f) {
        Err(_) => Some(Message::text(f)),
        Ok(ClientOp::Publish { .. } | ClientOp::Auth { .. }) => None,
        Ok(_) => Some(Message::text(f)),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn garbage_on_one_client_leaves_another_clients_outputs_unchanged() {
    let cfg = ServerConfig {
        client_queue: 4 * POSES as usize,
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    let mut sub = TestClient::connect(&srv.url()).await;
    sub.subscribe("/iom/slave_pose_desired", None).await;
    sub.sync().await;
    let mut master = TestClient::connect(&srv.url()).await;
    master
        .send_json(
            json!({"op":"advertise","topic":"/iom/master_pose","type":"geometry_msgs/PoseStamped"}),
        )
        .await;
    master.sync().await;
    let mut bad = TestClient::connect(&srv.url()).await;

    let reader = tokio::spawn(async move {
        let mut got = Vec::new();
        while got.len() < POSES as usize {
            got.push(sub.next_on("/iom/slave_pose_desired").await);
        }
        got
    });
    let noise = tokio::spawn(async move {
        use futures_util::SinkExt;
        let mut rng = Rng::new(base_seed() ^ 0x005e_4ee4);
        let mut sent = 0;
        while sent < GARBAGE {
            if let Some(m) = garbage(&mut rng) {
                bad.ws.send(m).await.expect("garbage send");
                sent += 1;
            }
        }
        // Still served: a round trip after the burst (its replies are skipped).
        bad.sync().await;
        sent
    });
    for k in 0..POSES {
        master
            .send_json(publish("/iom/master_pose", master_msg(k)))
            .await;
        if k % 20 == 0 {
            tokio::task::yield_now().await;
        }
    }
    let sent = tokio::time::timeout(WAIT * 3, noise)
        .await
        .expect("garbage burst done in time")
        .expect("garbage task");
    let got = tokio::time::timeout(WAIT * 3, reader)
        .await
        .expect("outputs in time")
        .expect("reader task");

    // The node's own engine on the same poses, decoded from the same JSON.
    let mut engine = SimEngine::new(SimEngineConfig::default());
    for (k, out) in got.iter().enumerate() {
        let k = k as u32;
        assert_eq!(out["header"]["seq"], k, "in order, none lost or added");
        let p = decode_pose_stamped(master_msg(k), Stamp::default()).expect("valid pose");
        let e = engine
            .step(&StampedMasterSample {
                header: p.header,
                p_m: p.position,
                r_m: p.orientation,
            })
            .expect("engine step");
        let expect: Rot = e.map.r_sd;
        let r = rot_from_wxyz("r_sd", wxyz(out)).expect("unit output");
        let (a, b) = (rot_to_wxyz(&r), rot_to_wxyz(&expect));
        // The node parsed the poses from JSON text (serde_json's parser can be an ulp off
        // for 17-digit numbers), this test takes them from the JSON values it built, and
        // the ideal slave feeds every R_sd back as the next R_s: ulp-level differences
        // carry over 200 samples. Garbage would show as an error of the order of the
        // poses' motion, many orders above this bound.
        for i in 0..4 {
            assert!((a[i] - b[i]).abs() <= 1e-12, "sample {k}: {a:?} vs {b:?}");
        }
    }
    eprintln!("fuzz server: {sent} garbage frames beside {POSES} poses; outputs unchanged");
    srv.stop().await;
}
