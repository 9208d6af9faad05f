//! rosbridge frames: valid client ops as seeds, and the checks of `parse_request`, the
//! `publish` decoders and the client side's `parse_server_frame`.

use iom_viz::geometry::so3::rot_to_wxyz;
use iom_viz::net::protocol::{
    AuthCredential, ClientOp, ErrorKind, Flavour, ProtocolError, ServerFrame, Stamp, decode_empty,
    decode_joint_state, decode_pose_stamped, parse_request, parse_server_frame, pose_stamped_frame,
};
use serde_json::{Value, json};

use super::{Outcome, Rng, assert_unit, clip};

const NOW: Stamp = Stamp { sec: 5, nanosec: 6 };

/// A valid PoseStamped `msg` (ROS 1 header, ROS 2 header, or none) with a random unit
/// quaternion in ROS order x, y, z, w.
pub fn pose_msg(rng: &mut Rng) -> Value {
    let [w, x, y, z] = rng.unit_quat();
    let pose = json!({
        "position": {"x": rng.number(), "y": rng.number(), "z": rng.number()},
        "orientation": {"x": x, "y": y, "z": z, "w": w},
    });
    match rng.below(3) {
        0 => json!({
            "header": {"seq": rng.below(1000), "stamp": {"secs": rng.below(1 << 31), "nsecs": rng.below(1_000_000_000)}, "frame_id": "master"},
            "pose": pose,
        }),
        1 => json!({
            "header": {"stamp": {"sec": rng.below(1 << 31), "nanosec": rng.below(1_000_000_000)}, "frame_id": ""},
            "pose": pose,
        }),
        _ => json!({"pose": pose}),
    }
}

/// A valid client frame of every op the parser knows (and one it refuses by name).
pub fn seed_frame(rng: &mut Rng) -> Value {
    let topic = *rng.pick(&[
        "/iom/master_pose",
        "/iom/slave_joint_states",
        "/iom/reclutch",
        "/iom/mapping",
        "/other",
    ]);
    let id = json!(format!("id:{}", rng.below(100)));
    match rng.below(14) {
        0..=3 => {
            json!({"op": "publish", "id": id, "topic": "/iom/master_pose", "msg": pose_msg(rng)})
        }
        4 => json!({"op": "publish", "topic": "/iom/slave_joint_states", "msg": {
            "header": {"stamp": {"secs": 1, "nsecs": 2}},
            "name": ["q1", "q2", "q3", "q4", "q5"],
            "position": [rng.number(), rng.number(), rng.number(), rng.number(), rng.number()],
            "velocity": [], "effort": [0.0, 0.0, 0.0, 0.0, 0.0],
        }}),
        5 => json!({"op": "publish", "topic": "/iom/reclutch", "msg": {}}),
        6 => {
            json!({"op": "subscribe", "id": id, "topic": topic, "type": "geometry_msgs/msg/PoseStamped",
                    "throttle_rate": rng.below(100), "queue_length": rng.below(10), "compression": "none"})
        }
        7 => json!({"op": "unsubscribe", "id": id, "topic": topic}),
        8 => {
            json!({"op": "advertise", "id": id, "topic": topic, "type": "geometry_msgs/PoseStamped", "latch": false})
        }
        9 => json!({"op": "unadvertise", "topic": topic}),
        10 => json!({"op": *rng.pick(&["set_level", "status_level"]), "id": id,
                     "level": *rng.pick(&["none", "error", "warning", "info"])}),
        11 => json!({"op": "auth", "token": "s3cret"}),
        12 => json!({"op": "auth", "mac": "ab12", "client": "127.0.0.1", "dest": "127.0.0.1",
                     "rand": "r", "t": if rng.chance(0.5) { json!(1_700_000_000.5) } else { json!({"secs": 1_700_000_000, "nsecs": 0}) },
                     "level": "admin", "end": 1_700_000_100}),
        _ => json!({"op": "call_service", "id": id, "service": "/rosapi/topics", "args": {}}),
    }
}

/// A fuzz frame: a mutated seed, or (rarely) random JSON.
pub fn frame(rng: &mut Rng) -> String {
    if rng.chance(0.05) {
        return super::to_text(&super::random_json(rng, 4));
    }
    let seed = seed_frame(rng);
    super::mutate(rng, &seed)
}

/// The words that name a field or path in a `BadField` / `BadValue` message.
const PATH_WORDS: [&str; 11] = [
    "frame",
    "msg",
    "publish",
    "subscribe",
    "advertise",
    "unadvertise",
    "unsubscribe",
    "set_level",
    "status_level",
    "auth",
    "header",
];

/// A rejection is typed: non-empty Display, and a field or path named for field errors.
pub fn check_error(e: &ProtocolError, input: &str) {
    let shown = e.to_string();
    assert!(!shown.trim().is_empty(), "empty error for {}", clip(input));
    if matches!(e.kind, ErrorKind::BadField | ErrorKind::BadValue) {
        assert!(
            PATH_WORDS.iter().any(|w| shown.contains(w)),
            "{:?} error names no field: {shown}\ninput: {}",
            e.kind,
            clip(input)
        );
    }
}

/// Decode a `publish`'s msg by each type and check what is accepted.
pub fn check_msg(msg: &Value, input: &str) -> Outcome {
    let mut any = Outcome::Rejected;
    match decode_pose_stamped(msg.clone(), NOW) {
        Ok(p) => {
            any = Outcome::Accepted;
            assert!(
                p.position.iter().all(|x| x.is_finite()),
                "non-finite position {:?}\ninput: {}",
                p.position,
                clip(input)
            );
            let q = p.orientation.quaternion();
            assert_unit([q.w, q.i, q.j, q.k], "decoded orientation", input);
            assert!(p.header.stamp.nanosec < 1_000_000_000);
            // Independently: the decoded rotation is the sent quaternion, normalised.
            let o = &msg["pose"]["orientation"];
            let sent: Vec<f64> = ["w", "x", "y", "z"]
                .iter()
                .map(|k| o[k].as_f64().expect("accepted means numeric"))
                .collect();
            let n = sent.iter().map(|x| x * x).sum::<f64>().sqrt();
            let got = [q.w, q.i, q.j, q.k];
            let dot: f64 = (0..4).map(|i| got[i] * sent[i] / n).sum();
            assert!(
                (dot.abs() - 1.0).abs() <= 1e-9,
                "decoded {got:?} is not the sent {sent:?}\ninput: {}",
                clip(input)
            );
            // What the node would send back is finite and parses back to the same pose.
            let out =
                pose_stamped_frame("/t", &p.header, &p.position, &p.orientation, Flavour::Ros2);
            let back = match parse_request(&out) {
                Ok(ClientOp::Publish { msg, .. }) => decode_pose_stamped(msg, NOW)
                    .unwrap_or_else(|e| panic!("re-decoding {out}: {e}")),
                other => panic!("re-parsing {out}: {other:?}"),
            };
            // serde_json's default float parser (without its `float_roundtrip` feature)
            // may read a shortest-representation float back one ulp off: a relative
            // 4-ulp tolerance.
            for (a, b) in back.position.iter().zip(p.position.iter()) {
                assert!(
                    (a - b).abs() <= 4.0 * f64::EPSILON * b.abs(),
                    "position {a} came back as {b}\ninput: {}",
                    clip(input)
                );
            }
            let (a, b) = (rot_to_wxyz(&back.orientation), rot_to_wxyz(&p.orientation));
            assert!((0..4).all(|i| (a[i] - b[i]).abs() <= 1e-15), "{a:?} {b:?}");
        }
        Err(e) => check_error(&e, input),
    }
    match decode_joint_state(msg.clone(), NOW) {
        Ok(js) => {
            any = Outcome::Accepted;
            let n = js.name.len();
            assert_eq!(js.position.len(), n);
            assert!(js.velocity.is_empty() || js.velocity.len() == n);
            assert!(js.effort.is_empty() || js.effort.len() == n);
            for v in [&js.position, &js.velocity, &js.effort] {
                assert!(v.iter().all(|x| x.is_finite()), "{v:?}\n{}", clip(input));
            }
        }
        Err(e) => check_error(&e, input),
    }
    match decode_empty(msg) {
        Ok(()) => {}
        Err(e) => check_error(&e, input),
    }
    any
}

/// Run `parse_request` (and, for a publish, the decoders) on one frame and check it.
///
/// Accepted ops are checked against an independent reading of the same text with
/// `serde_json` (op name, topic, id); rejections carry the frame's string id when the
/// frame is a JSON object.
pub fn check_request(text: &str) -> Outcome {
    let independent: Option<Value> = serde_json::from_str(text).ok();
    let field = |k: &str| independent.as_ref().and_then(|v| v.get(k)).cloned();
    match parse_request(text) {
        Err(e) => {
            check_error(&e, text);
            if let Some(Value::String(id)) = field("id")
                && e.kind != ErrorKind::MalformedJson
            {
                assert_eq!(e.id.as_deref(), Some(id.as_str()), "id not echoed: {e}");
            }
            if !matches!(
                e.kind,
                ErrorKind::MalformedJson | ErrorKind::NonFinite | ErrorKind::MissingOp
            ) {
                assert!(e.op.is_some(), "op not named: {e}\n{}", clip(text));
            }
            Outcome::Rejected
        }
        Ok(op) => {
            let sent_op = field("op");
            let sent_op = sent_op.as_ref().and_then(Value::as_str).unwrap_or("");
            let expect_op = if sent_op == "status_level" {
                "set_level"
            } else {
                sent_op
            };
            assert_eq!(op.op(), expect_op, "{}", clip(text));
            if let Some(Value::String(id)) = field("id") {
                assert_eq!(op.id(), Some(id.as_str()));
            }
            match &op {
                ClientOp::Publish { topic, msg, .. } => {
                    assert_eq!(
                        field("topic").as_ref().and_then(Value::as_str),
                        Some(topic.as_str())
                    );
                    assert!(msg.is_object());
                    check_msg(msg, text);
                }
                ClientOp::Subscribe { topic, .. }
                | ClientOp::Advertise { topic, .. }
                | ClientOp::Unadvertise { topic, .. }
                | ClientOp::Unsubscribe { topic, .. } => {
                    assert_eq!(
                        field("topic").as_ref().and_then(Value::as_str),
                        Some(topic.as_str())
                    );
                }
                ClientOp::Auth {
                    credential: AuthCredential::Mac(m),
                    ..
                } => {
                    assert!(
                        m.t.abs() <= 1_000_000_000_000_000 && m.end.abs() <= 1_000_000_000_000_000
                    );
                }
                ClientOp::Auth { .. } | ClientOp::SetLevel { .. } => {}
            }
            Outcome::Accepted
        }
    }
}

/// A server frame as the node sends them, for the client-side parser.
pub fn seed_server_frame(rng: &mut Rng) -> Value {
    match rng.below(3) {
        0 => json!({"op": "publish", "topic": "/iom/slave_pose_desired", "msg": pose_msg(rng)}),
        1 => {
            json!({"op": "status", "level": *rng.pick(&["error", "warning", "info"]), "msg": "x: y", "id": "a"})
        }
        _ => json!({"op": "status", "level": "info", "msg": {"k": 1}}),
    }
}

/// Run the client side's `parse_server_frame` on one frame and check it.
pub fn check_server_frame(text: &str) -> Outcome {
    match parse_server_frame(text) {
        Err(e) => {
            check_error(&e, text);
            Outcome::Rejected
        }
        Ok(ServerFrame::Publish { topic, msg }) => {
            let v: Value = serde_json::from_str(text).expect("accepted means JSON");
            assert_eq!(v["topic"].as_str(), Some(topic.as_str()), "{}", clip(text));
            assert_eq!(v["msg"], msg, "{}", clip(text));
            Outcome::Accepted
        }
        Ok(ServerFrame::Status { .. }) => Outcome::Accepted,
    }
}
