//! The bridge's frame handling without sockets: the greeting, a master sample in and its
//! outputs out (checked against the mapping computed directly), bad frames, the stale hold
//! while connected and while disconnected, and the ROS 2 shapes.

use serde_json::{Value, json};

use super::*;
use crate::geometry::so3::{self, axis_from, rot_from_wxyz};
use crate::geometry::{FopOptions, MapInput, Method, mapping::map};
use crate::net::engine::{SimEngine, SimEngineConfig, SimKappaSource};
use crate::net::node::NodeConfig;

const STALE_NS: u64 = 100_000_000;

fn config(flavour: Flavour) -> BridgeConfig {
    BridgeConfig {
        url: "ws://127.0.0.1:1".into(),
        token: Some("t0k".into()),
        master_topic: "/haption/pose".into(),
        joints_topic: Some("/robot/joints".into()),
        desired_topic: "/teleop/desired".into(),
        slave_topic: None,
        mapping_topic: Some("/teleop/mapping".into()),
        flavour,
        reconnect: ReconnectPolicy::default(),
        max_frame_bytes: 1 << 20,
    }
}

/// An ideal slave with a fixed κ = z and no eq 30: R_sd is the mapping of R_m itself.
fn bridge(flavour: Flavour) -> Bridge {
    let cfg = config(flavour);
    let engine = SimEngine::new(SimEngineConfig {
        method: Method::Iom,
        kappa: SimKappaSource::Fixed(axis_from("k", [0.0, 0.0, 1.0]).unwrap()),
        bias_compensation: false,
        ..Default::default()
    });
    let node = Node::new(
        Box::new(engine),
        NodeConfig {
            topics: cfg.topics(),
            stale_timeout_ns: STALE_NS,
            ..Default::default()
        },
    );
    Bridge::new(cfg, node)
}

fn parse(frames: &[String]) -> Vec<Value> {
    frames
        .iter()
        .map(|f| serde_json::from_str(f).unwrap())
        .collect()
}

/// The master orientation of [`master_frame`]: `angle` about (0, 0.6, 0.8), [w, x, y, z].
fn master_wxyz(angle: f64) -> [f64; 4] {
    let (s, c) = (angle / 2.0).sin_cos();
    [c, 0.0, 0.6 * s, 0.8 * s]
}

/// A master sample as the server relays it (ROS 1 shapes).
fn master_frame(seq: u32, angle: f64) -> String {
    let [w, x, y, z] = master_wxyz(angle);
    json!({"op": "publish", "topic": "/haption/pose", "msg": {
        "header": {"seq": seq, "stamp": {"secs": 50 + seq, "nsecs": 1000 * seq}, "frame_id": "m"},
        "pose": {"position": {"x": 0.1, "y": -0.2, "z": 0.3},
                 "orientation": {"x": x, "y": y, "z": z, "w": w}}}})
    .to_string()
}

fn on_text(b: &mut Bridge, text: &str, now_ns: u64) -> (Vec<Value>, Vec<BridgeEvent>) {
    let (mut out, mut evs) = (Vec::new(), Vec::new());
    b.on_text(text, now_ns, &mut out, &mut |e| evs.push(e));
    (parse(&out), evs)
}

fn wxyz(msg: &Value) -> [f64; 4] {
    let o = &msg["pose"]["orientation"];
    ["w", "x", "y", "z"].map(|k| o[k].as_f64().unwrap())
}

#[test]
fn the_greeting_authenticates_advertises_and_subscribes() {
    let mut b = bridge(Flavour::Ros1);
    let g = parse(&b.greeting());
    let ops: Vec<(&str, &str, &str)> = g
        .iter()
        .map(|f| {
            (
                f["op"].as_str().unwrap(),
                f["topic"].as_str().unwrap_or(""),
                f["type"].as_str().unwrap_or(""),
            )
        })
        .collect();
    assert_eq!(
        ops,
        [
            ("auth", "", ""),
            ("advertise", "/teleop/desired", "geometry_msgs/PoseStamped"),
            ("advertise", "/teleop/mapping", "iom_viz/Mapping"),
            ("subscribe", "/haption/pose", "geometry_msgs/PoseStamped"),
            ("subscribe", "/robot/joints", "sensor_msgs/JointState"),
        ]
    );
    assert_eq!(g[0]["token"], "t0k");
}

#[test]
fn every_master_sample_is_mapped_with_its_stamp() {
    let mut b = bridge(Flavour::Ros1);
    // The ideal slave reaches R_sd at once: each step starts from the previous R_sd.
    let mut r_s = crate::geometry::Rot::identity();
    for k in 0..5u32 {
        let angle = 0.3 + 0.2 * f64::from(k);
        let (out, evs) = on_text(&mut b, &master_frame(k, angle), u64::from(k) * 1_000_000);
        assert!(evs.is_empty(), "{evs:?}");
        assert_eq!(out.len(), 2, "desired pose and mapping report");
        let (d, m) = (&out[0], &out[1]);
        assert_eq!(d["topic"], "/teleop/desired");
        assert_eq!(m["topic"], "/teleop/mapping");
        let h = &d["msg"]["header"];
        assert_eq!(h["seq"], k);
        assert_eq!(h["stamp"], json!({"secs": 50 + k, "nsecs": 1000 * k}));
        assert_eq!(m["msg"]["stale"], false);
        let r_m = rot_from_wxyz("r_m", master_wxyz(angle)).unwrap();
        let want = map(
            Method::Iom,
            &MapInput {
                r_m,
                r_s,
                kappa: axis_from("k", [0.0, 0.0, 1.0]).unwrap(),
                p_m: nalgebra::Vector3::new(0.1, -0.2, 0.3),
            },
            &FopOptions::default(),
            None,
        );
        let got = rot_from_wxyz("got", wxyz(&d["msg"])).unwrap();
        assert!(so3::distance(&got, &want.r_sd) < 1e-12, "sample {k}");
        // κ = z, and the rotation has a part about z: the mapping discards it.
        assert!(so3::distance(&got, &r_m) > 1e-3, "sample {k}");
        r_s = want.r_sd;
    }
    let s = b.stats();
    assert_eq!((s.master_in, s.mapped, s.refused), (5, 5, 0));
}

#[test]
fn bad_frames_are_counted_and_the_stream_goes_on() {
    let mut b = bridge(Flavour::Ros1);
    let bad = [
        "not json".to_string(),
        "[1, 2]".to_string(),
        json!({"op": "call_service", "service": "/x"}).to_string(),
        json!({"op": "publish", "topic": "/haption/pose"}).to_string(),
        json!({"op": "publish", "topic": "/haption/pose", "msg": {"pose": 3}}).to_string(),
        // A zero quaternion is no rotation.
        master_frame(0, 0.0).replace("\"w\":1.0", "\"w\":0.0"),
        json!({"op": "publish", "topic": "/robot/joints", "msg": {"name": ["a"], "position": []}})
            .to_string(),
        // Joint names the ideal engine does not know (no q5) with a fixed κ: not used.
        json!({"op": "publish", "topic": "/robot/joints", "msg": {"name": ["q5"], "position": [0.1]}})
            .to_string(),
    ];
    for (i, f) in bad.iter().enumerate() {
        let (out, evs) = on_text(&mut b, f, 0);
        assert!(out.is_empty(), "frame {i}: {out:?}");
        assert!(
            matches!(evs.as_slice(), [BridgeEvent::Refused(_)]),
            "frame {i}: {evs:?}"
        );
    }
    assert_eq!(b.stats().refused, bad.len() as u64);
    assert_eq!(b.stats().master_in, 0);
    // Other topics and info statuses are no refusals; a warning is a server error.
    let (out, evs) = on_text(
        &mut b,
        &json!({"op": "publish", "topic": "/other", "msg": {}}).to_string(),
        0,
    );
    assert!(out.is_empty() && evs.is_empty());
    on_text(
        &mut b,
        &json!({"op": "status", "level": "warning", "msg": "no such type"}).to_string(),
        0,
    );
    assert_eq!(b.stats().server_errors, 1);
    let (out, _) = on_text(&mut b, &master_frame(1, 0.5), 0);
    assert_eq!(out.len(), 2);
    assert_eq!(b.stats().refused, bad.len() as u64);
}

fn tick(b: &mut Bridge, now_ns: u64, connected: bool) -> Vec<Value> {
    let mut out = Vec::new();
    b.on_tick(now_ns, connected, &mut out, &mut |_| {});
    parse(&out)
}

#[test]
fn a_stale_input_publishes_the_held_outputs_once() {
    let mut b = bridge(Flavour::Ros1);
    assert!(
        tick(&mut b, 10 * STALE_NS, true).is_empty(),
        "nothing to hold yet"
    );
    let (live, _) = on_text(&mut b, &master_frame(3, 0.7), 0);
    assert!(
        tick(&mut b, STALE_NS, true).is_empty(),
        "not older than the timeout"
    );
    let held = tick(&mut b, STALE_NS + 1, true);
    assert_eq!(held.len(), 2);
    // The same R_sd, p_sd and stamp; the report says stale.
    assert_eq!(held[0]["msg"], live[0]["msg"]);
    assert_eq!(held[1]["msg"]["stale"], true);
    assert!(
        tick(&mut b, 5 * STALE_NS, true).is_empty(),
        "published once"
    );
    assert_eq!(b.stats().held, 1);
    // Fresh samples are mapped again.
    let (again, _) = on_text(&mut b, &master_frame(4, 0.8), 6 * STALE_NS);
    assert_eq!(again[1]["msg"]["stale"], false);
}

#[test]
fn held_outputs_of_a_stale_lapse_while_disconnected_go_out_after_the_greeting() {
    let mut b = bridge(Flavour::Ros1);
    let (live, _) = on_text(&mut b, &master_frame(3, 0.7), 0);
    assert!(tick(&mut b, 2 * STALE_NS, false).is_empty());
    assert_eq!(b.stats().held, 0);
    let g = parse(&b.greeting());
    let n = g.len();
    assert_eq!(g[n - 2]["msg"], live[0]["msg"], "the held R_sd, last");
    assert_eq!(g[n - 1]["msg"]["stale"], true);
    assert_eq!(b.stats().held, 1);
    // Only once.
    assert_eq!(parse(&b.greeting()).len(), n - 2);
}

#[test]
fn ros2_type_names_and_stamps() {
    let mut b = bridge(Flavour::Ros2);
    let g = parse(&b.greeting());
    assert_eq!(g[1]["type"], "geometry_msgs/msg/PoseStamped");
    assert_eq!(g[2]["type"], "iom_viz/msg/Mapping");
    assert_eq!(g[3]["type"], "geometry_msgs/msg/PoseStamped");
    assert_eq!(g[4]["type"], "sensor_msgs/msg/JointState");
    let f = json!({"op": "publish", "topic": "/haption/pose", "msg": {
        "header": {"stamp": {"sec": 7, "nanosec": 9}, "frame_id": "m"},
        "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}})
    .to_string();
    let (out, _) = on_text(&mut b, &f, 0);
    assert_eq!(
        out[0]["msg"]["header"]["stamp"],
        json!({"sec": 7, "nanosec": 9})
    );
    assert!(out[0]["msg"]["header"].get("seq").is_none());
}

#[test]
fn unwanted_outputs_are_not_published() {
    let cfg = BridgeConfig {
        mapping_topic: None,
        token: None,
        joints_topic: None,
        ..config(Flavour::Ros1)
    };
    let node = Node::new(
        Box::new(SimEngine::new(SimEngineConfig::default())),
        NodeConfig::default(),
    );
    let mut b = Bridge::new(cfg, node);
    let g = parse(&b.greeting());
    assert_eq!(g.len(), 2, "one advertisement, one subscription: {g:?}");
    let (out, _) = on_text(&mut b, &master_frame(0, 0.2), 0);
    assert_eq!(out.len(), 1);
    assert_eq!(out[0]["topic"], "/teleop/desired");
}

#[test]
fn joint_states_reach_the_engine() {
    let cfg = config(Flavour::Ros1);
    let node = Node::new(
        Box::new(SimEngine::new(SimEngineConfig {
            bias_compensation: false,
            ..Default::default()
        })),
        NodeConfig::default(),
    );
    let mut b = Bridge::new(cfg, node);
    let js = |q5: f64| {
        json!({"op": "publish", "topic": "/robot/joints", "msg": {
            "header": {"seq": 0, "stamp": {"secs": 1, "nsecs": 0}, "frame_id": ""},
            "name": ["q4", "q5"], "position": [0.0, q5]}})
        .to_string()
    };
    let (out, evs) = on_text(&mut b, &js(0.4), 0);
    assert!(out.is_empty() && evs.is_empty(), "{evs:?}");
    assert_eq!(b.stats().joints_in, 1);
    // κ of eq 27 from the joint: [cos q5, 0, −sin q5].
    let (out, _) = on_text(&mut b, &master_frame(0, 0.3), 0);
    let k = &out[1]["msg"]["kappa"];
    assert!(
        (k["x"].as_f64().unwrap() - 0.4f64.cos()).abs() < 1e-12,
        "{k}"
    );
    assert!(
        (k["z"].as_f64().unwrap() + 0.4f64.sin()).abs() < 1e-12,
        "{k}"
    );
}
