//! Every kind of bad input gets a `status` error to the sender alone, with the request's
//! id; the connection stays open, and the session and other clients are untouched.
#![cfg(native_net)]

#[path = "net_support/mod.rs"]
mod support;

use std::time::Duration;

use futures_util::StreamExt;
use serde_json::json;
use support::*;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;

fn good_pose(seq: u32) -> serde_json::Value {
    publish(
        "/iom/master_pose",
        pose_msg(seq, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_gets_a_status_error_and_the_connection_stays_open() {
    let srv = start(loopback_config(), default_engine()).await;
    let mut bystander = TestClient::connect(&srv.url()).await;
    bystander.subscribe("/iom/slave_pose_desired", None).await;
    bystander.sync().await;
    let mut bad = TestClient::connect(&srv.url()).await;

    let pose_with = |orientation: serde_json::Value| {
        json!({"op":"publish","id":"bad-pose","topic":"/iom/master_pose","msg":{
            "header":{"seq":1,"stamp":{"secs":1,"nsecs":0},"frame_id":""},
            "pose":{"position":{"x":0,"y":0,"z":0},"orientation":orientation}}})
        .to_string()
    };
    // (frame, words the error must contain)
    let cases: Vec<(String, &str)> = vec![
        ("{\"op\":\"publish\",".into(), "malformed JSON"),
        ("[]".into(), "JSON object"),
        ("\"just a string\"".into(), "JSON object"),
        (r#"{"id":"no-op"}"#.into(), "missing \"op\""),
        (r#"{"op":5,"id":"num-op"}"#.into(), "\"op\" must be a string"),
        (r#"{"op":"launch_missiles","id":"u1"}"#.into(), "unknown op"),
        (r#"{"op":"call_service","service":"/x","id":"u2"}"#.into(), "not supported"),
        (r#"{"op":"subscribe","id":"s1"}"#.into(), "missing field `topic`"),
        (r#"{"op":"subscribe","topic":["a"],"id":"s2"}"#.into(), "subscribe.topic"),
        (r#"{"op":"subscribe","topic":"/a","throttle_rate":"fast","id":"s3"}"#.into(), "throttle_rate"),
        (r#"{"op":"subscribe","topic":"/iom/slave_pose_desired","type":"std_msgs/String","id":"s4"}"#.into(), "has type"),
        (r#"{"op":"subscribe","topic":"","id":"s5"}"#.into(), "invalid topic"),
        (r#"{"op":"unsubscribe","topic":"/never","id":"s6"}"#.into(), "not subscribed"),
        (r#"{"op":"advertise","topic":"/iom/master_pose","type":"std_msgs/Empty","id":"a1"}"#.into(), "has type"),
        (r#"{"op":"advertise","topic":"/iom/slave_pose_desired","type":"geometry_msgs/PoseStamped","id":"a2"}"#.into(), "published by this node"),
        (r#"{"op":"advertise","topic":"/x","id":"a3"}"#.into(), "missing field `type`"),
        (r#"{"op":"publish","topic":"/iom/slave_pose","msg":{},"id":"p0"}"#.into(), "published by this node"),
        (r#"{"op":"publish","topic":"/iom/master_pose","id":"p1"}"#.into(), "missing field `msg`"),
        (r#"{"op":"publish","topic":"/iom/master_pose","msg":[1],"id":"p2"}"#.into(), "JSON object"),
        (r#"{"op":"publish","topic":"/iom/master_pose","msg":{},"id":"p3"}"#.into(), "missing field `pose`"),
        (pose_with(json!({"x":0,"y":0,"z":0})), "missing field `w`"),
        (pose_with(json!({"x":0,"y":0,"z":"0","w":1})), "msg.pose.orientation.z"),
        (pose_with(json!({"x":0,"y":0,"z":null,"w":1})), "msg.pose.orientation.z"),
        (pose_with(json!({"x":0,"y":0,"z":0,"w":0})), "zero quaternion"),
        (pose_with(json!({"x":0,"y":0,"z":0,"w":3})), "norm"),
        (r#"{"op":"publish","topic":"/iom/master_pose","id":"nan","msg":{"pose":{"position":{"x":NaN,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#.into(), "non-finite"),
        (r#"{"op":"publish","topic":"/iom/master_pose","id":"inf","msg":{"pose":{"position":{"x":Infinity,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#.into(), "non-finite"),
        (r#"{"op":"publish","topic":"/iom/master_pose","id":"big","msg":{"pose":{"position":{"x":1e400,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#.into(), "non-finite"),
        (r#"{"op":"publish","topic":"/iom/master_pose","id":"st","msg":{"header":{"stamp":{"secs":1,"nsecs":-5}},"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#.into(), "nanoseconds"),
        (r#"{"op":"publish","topic":"/iom/slave_joint_states","id":"j1","msg":{"name":["q1"],"position":[1,2]}}"#.into(), "2 values for 1 names"),
        (r#"{"op":"publish","topic":"/iom/slave_joint_states","id":"j2","msg":{"name":["a"],"position":[1]}}"#.into(), "joint state not used"),
        (r#"{"op":"publish","topic":"/iom/reclutch","id":"r1","msg":5}"#.into(), "JSON object"),
        (r#"{"op":"publish","topic":"/unadvertised","msg":{},"id":"u3"}"#.into(), "not advertised"),
        (r#"{"op":"subscribe","topic":"/a","compression":"cbor","id":"c1"}"#.into(), "compression"),
        (r#"{"op":"set_level","level":"loud","id":"l1"}"#.into(), "set_level.level"),
    ];
    let n_cases = cases.len();
    for (i, (frame, words)) in cases.iter().enumerate() {
        bad.send(frame.clone()).await;
        let st = bad.next_status().await;
        assert_eq!(st["level"], "error", "case {i}: {frame}");
        let msg = st["msg"].as_str().unwrap();
        assert!(msg.contains(words), "case {i}: {frame}\n  got: {msg}");
        // The request id is echoed when there was one (and the JSON was readable).
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(frame)
            && let Some(id) = v.get("id")
        {
            assert_eq!(
                st["id"],
                id.as_str().map_or(id.to_string(), str::to_string),
                "case {i}"
            );
        }
        // Still open, and still serving: a valid sample maps and reaches the bystander.
        bad.send_json(good_pose(i as u32)).await;
        let m = bystander.next_on("/iom/slave_pose_desired").await;
        assert_eq!(m["header"]["seq"], i as u64, "case {i}");
    }
    // A binary frame: refused, connection open.
    bad.ws.send(Message::binary(vec![1u8, 2, 3])).await.unwrap();
    let st = bad.next_status().await;
    assert!(st["msg"].as_str().unwrap().contains("binary"));
    bad.sync().await;
    // No error ever reached the bystander.
    bystander.sync().await;
    let s = srv.handle.stats();
    // cases + binary + two sync probes
    assert_eq!(s.errors, n_cases as u64 + 4); // + the binary frame and three sync probes
    assert_eq!(s.master_samples, n_cases as u64);
    srv.stop().await;
}

use futures_util::SinkExt;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversized_frames_are_refused() {
    let cfg = iom_viz::net::server::ServerConfig {
        max_frame_bytes: 64 * 1024,
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    let mut other = TestClient::connect(&srv.url()).await;
    other.subscribe("/iom/slave_pose_desired", None).await;
    other.sync().await;
    let mut big = TestClient::connect(&srv.url()).await;
    // Just under the limit: an ordinary frame (with padding in an ignored field).
    let pad = "x".repeat(60 * 1024);
    let mut ok = good_pose(1);
    ok["pad"] = json!(pad);
    big.send_json(ok).await;
    assert_eq!(
        other.next_on("/iom/slave_pose_desired").await["header"]["seq"],
        1
    );
    // Over it: a status error, then the connection closes with 1009.
    let mut huge = good_pose(2);
    huge["pad"] = json!("y".repeat(70 * 1024));
    big.send_json(huge).await;
    let st = big.next_status().await;
    assert!(
        st["msg"].as_str().unwrap().contains("frame refused"),
        "{st}"
    );
    let mut code = None;
    for _ in 0..100 {
        match tokio::time::timeout(WAIT, big.ws.next()).await {
            Ok(Some(Ok(Message::Close(Some(c))))) => {
                code = Some(c.code);
                break;
            }
            Ok(Some(Ok(_))) => continue,
            _ => break,
        }
    }
    assert_eq!(code, Some(CloseCode::Size));
    // The others never noticed.
    let mut again = TestClient::connect(&srv.url()).await;
    again.send_json(good_pose(3)).await;
    assert_eq!(
        other.next_on("/iom/slave_pose_desired").await["header"]["seq"],
        3
    );
    let _ = Duration::ZERO;
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_client_cannot_grow_the_node_without_bound() {
    use iom_viz::net::server::MAX_TOPICS_PER_CLIENT;
    let srv = start(loopback_config(), default_engine()).await;
    let mut c = TestClient::connect(&srv.url()).await;
    for i in 0..MAX_TOPICS_PER_CLIENT {
        c.send_json(json!({"op":"subscribe","topic":format!("/t{i}")}))
            .await;
        c.send_json(json!({"op":"advertise","topic":format!("/a{i}"),"type":"std_msgs/Empty"}))
            .await;
    }
    c.send_json(json!({"op":"subscribe","topic":"/one_more","id":"s"}))
        .await;
    let st = c.next_status().await;
    assert_eq!(st["id"], "s");
    assert!(st["msg"].as_str().unwrap().contains("too many"), "{st}");
    c.send_json(json!({"op":"advertise","topic":"/one_more","type":"std_msgs/Empty","id":"a"}))
        .await;
    let st = c.next_status().await;
    assert_eq!(st["id"], "a");
    // Re-subscribing to a topic it already has is fine.
    c.send_json(json!({"op":"subscribe","topic":"/t0","id":"again"}))
        .await;
    c.sync().await;
    assert_eq!(srv.handle.stats().errors, 3);
    srv.stop().await;
}
