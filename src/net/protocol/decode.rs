//! Decoding and validating the `msg` of a `publish` by the topic's type. A missing header
//! is filled as rosbridge fills it; every other field is required.

use serde::Deserialize;
use serde_json::Value;

use super::error::{ErrorKind, ProtocolError, from_value};
use super::messages::{Header, JointState, NANOS_PER_SEC, PoseStamped, Stamp};
use crate::geometry::so3::{rot_from_wxyz, vec_from};

#[derive(Deserialize)]
struct StampJson {
    #[serde(default)]
    secs: Option<i64>,
    #[serde(default)]
    nsecs: Option<i64>,
    #[serde(default)]
    sec: Option<i64>,
    #[serde(default)]
    nanosec: Option<i64>,
}

#[derive(Deserialize)]
struct HeaderJson {
    #[serde(default)]
    seq: Option<u32>,
    stamp: StampJson,
    #[serde(default)]
    frame_id: Option<String>,
}

#[derive(Deserialize)]
struct PointJson {
    x: f64,
    y: f64,
    z: f64,
}

#[derive(Deserialize)]
struct QuatJson {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

#[derive(Deserialize)]
struct PoseJson {
    position: PointJson,
    orientation: QuatJson,
}

#[derive(Deserialize)]
struct PoseStampedJson {
    #[serde(default)]
    header: Option<HeaderJson>,
    pose: PoseJson,
}

#[derive(Deserialize)]
struct JointStateJson {
    #[serde(default)]
    header: Option<HeaderJson>,
    name: Vec<String>,
    position: Vec<f64>,
    #[serde(default)]
    velocity: Vec<f64>,
    #[serde(default)]
    effort: Vec<f64>,
}

fn bad_value(msg: impl Into<String>) -> ProtocolError {
    ProtocolError::new(ErrorKind::BadValue, msg)
}

fn decode_stamp(stamp: &StampJson) -> Result<Stamp, ProtocolError> {
    let (sec, ns) = match (stamp.secs, stamp.nsecs, stamp.sec, stamp.nanosec) {
        (Some(a), Some(b), None, None) | (None, None, Some(a), Some(b)) => (a, b),
        (Some(a), None, None, None) | (None, None, Some(a), None) => (a, 0),
        _ => {
            return Err(ProtocolError::new(
                ErrorKind::BadField,
                "header.stamp: use {secs, nsecs} (ROS 1) or {sec, nanosec} (ROS 2), not a mix",
            ));
        }
    };
    if !(0..i64::from(NANOS_PER_SEC)).contains(&ns) {
        return Err(bad_value(format!(
            "header.stamp: nanoseconds must be in [0, 1e9), got {ns}"
        )));
    }
    Ok(Stamp {
        sec,
        nanosec: ns as u32,
    })
}

fn decode_header(header: Option<HeaderJson>, now: Stamp) -> Result<Header, ProtocolError> {
    match header {
        None => Ok(Header {
            seq: Some(0),
            stamp: now,
            frame_id: String::new(),
        }),
        Some(header) => Ok(Header {
            seq: header.seq,
            stamp: decode_stamp(&header.stamp)?,
            frame_id: header.frame_id.unwrap_or_default(),
        }),
    }
}

/// Decode and validate a `geometry_msgs/PoseStamped` of either flavour. `now` fills a
/// missing header (as rosbridge does); every other field is required.
pub fn decode_pose_stamped(msg: Value, now: Stamp) -> Result<PoseStamped, ProtocolError> {
    let p: PoseStampedJson = from_value(msg, "msg")?;
    let header = decode_header(p.header, now)?;
    let pos = &p.pose.position;
    let position = vec_from("pose.position", [pos.x, pos.y, pos.z])
        .map_err(|e| bad_value(format!("msg.{e}")))?;
    let o = &p.pose.orientation;
    // ROS orders x, y, z, w; the core takes Hamilton [w, x, y, z].
    let orientation = rot_from_wxyz("pose.orientation", [o.w, o.x, o.y, o.z])
        .map_err(|e| bad_value(format!("msg.{e}")))?;
    Ok(PoseStamped {
        header,
        position,
        orientation,
    })
}

/// Decode and validate a `sensor_msgs/JointState`: finite values, `position` as long as
/// `name`, `velocity` and `effort` empty or as long as `name`, names unique.
pub fn decode_joint_state(msg: Value, now: Stamp) -> Result<JointState, ProtocolError> {
    let j: JointStateJson = from_value(msg, "msg")?;
    let header = decode_header(j.header, now)?;
    let n = j.name.len();
    if j.position.len() != n {
        return Err(bad_value(format!(
            "msg.position: {} values for {n} names",
            j.position.len()
        )));
    }
    for (field, v) in [("velocity", &j.velocity), ("effort", &j.effort)] {
        if !v.is_empty() && v.len() != n {
            return Err(bad_value(format!(
                "msg.{field}: {} values for {n} names (must be 0 or {n})",
                v.len()
            )));
        }
    }
    for (field, v) in [
        ("position", &j.position),
        ("velocity", &j.velocity),
        ("effort", &j.effort),
    ] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(bad_value(format!("msg.{field}[{i}] is not finite")));
        }
    }
    for (i, a) in j.name.iter().enumerate() {
        if j.name[..i].contains(a) {
            return Err(bad_value(format!("msg.name: joint {a:?} appears twice")));
        }
    }
    Ok(JointState {
        header,
        name: j.name,
        position: j.position,
        velocity: j.velocity,
        effort: j.effort,
    })
}

/// Decode a `std_msgs/Empty`: any JSON object (rosbridge ignores extra fields).
pub fn decode_empty(msg: &Value) -> Result<(), ProtocolError> {
    if msg.is_object() {
        Ok(())
    } else {
        Err(ProtocolError::new(
            ErrorKind::BadField,
            "msg: std_msgs/Empty must be a JSON object",
        ))
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::Vector3;

    use super::*;
    use crate::geometry::so3;
    use crate::net::protocol::{ClientOp, parse_request};

    const NOW: Stamp = Stamp { sec: 7, nanosec: 5 };

    fn ros1_pose(q: [f64; 4]) -> String {
        format!(
            r#"{{"op":"publish","id":"p1","topic":"/iom/master_pose","msg":{{"header":{{"seq":3,"stamp":{{"secs":10,"nsecs":20}},"frame_id":"m"}},"pose":{{"position":{{"x":1,"y":2.5,"z":-3}},"orientation":{{"x":{},"y":{},"z":{},"w":{}}}}}}}}}"#,
            q[0], q[1], q[2], q[3]
        )
    }

    fn publish_msg(text: &str) -> Value {
        match parse_request(text).unwrap() {
            ClientOp::Publish { msg, .. } => msg,
            other => panic!("not a publish: {other:?}"),
        }
    }

    #[test]
    fn ros1_pose_decodes_with_xyzw_order() {
        let s = (0.5f64).sqrt();
        let p = decode_pose_stamped(publish_msg(&ros1_pose([s, 0.0, 0.0, s])), NOW).unwrap();
        assert_eq!(p.header.seq, Some(3));
        assert_eq!(
            p.header.stamp,
            Stamp {
                sec: 10,
                nanosec: 20
            }
        );
        assert_eq!(p.header.frame_id, "m");
        assert_eq!(p.position, Vector3::new(1.0, 2.5, -3.0));
        // x = w = √½: 90° about x.
        let expect = so3::exp(&Vector3::new(std::f64::consts::FRAC_PI_2, 0.0, 0.0));
        assert!(so3::distance(&p.orientation, &expect) < 1e-15);
    }

    #[test]
    fn ros2_pose_decodes_and_header_may_be_missing() {
        let t = r#"{"op":"publish","topic":"/a","msg":{"header":{"stamp":{"sec":4,"nanosec":999999999},"frame_id":""},"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        let p = decode_pose_stamped(publish_msg(t), NOW).unwrap();
        assert_eq!(p.header.seq, None);
        assert_eq!(p.header.stamp.nanosec, 999_999_999);
        let t = r#"{"op":"publish","topic":"/a","msg":{"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        let p = decode_pose_stamped(publish_msg(t), NOW).unwrap();
        assert_eq!(p.header.stamp, NOW);
    }

    #[test]
    fn bad_poses_are_typed_errors() {
        let zero = decode_pose_stamped(publish_msg(&ros1_pose([0.0; 4])), NOW).unwrap_err();
        assert_eq!(zero.kind, ErrorKind::BadValue);
        assert!(zero.msg.contains("zero quaternion"), "{zero}");
        let big =
            decode_pose_stamped(publish_msg(&ros1_pose([0.0, 0.0, 0.0, 2.0])), NOW).unwrap_err();
        assert!(big.msg.contains("norm"), "{big}");
        let t = r#"{"op":"publish","topic":"/a","msg":{"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"w":1}}}}"#;
        let e = decode_pose_stamped(publish_msg(t), NOW).unwrap_err();
        assert_eq!(e.kind, ErrorKind::BadField);
        assert!(
            e.msg.contains("msg.pose.orientation") && e.msg.contains("`z`"),
            "{e}"
        );
        let t = r#"{"op":"publish","topic":"/a","msg":{"pose":{"position":{"x":"1","y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        let e = decode_pose_stamped(publish_msg(t), NOW).unwrap_err();
        assert!(e.msg.contains("msg.pose.position.x"), "{e}");
        let t = r#"{"op":"publish","topic":"/a","msg":{"header":{"stamp":{"secs":1,"nsecs":1000000000}},"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        assert_eq!(
            decode_pose_stamped(publish_msg(t), NOW).unwrap_err().kind,
            ErrorKind::BadValue
        );
        let t = r#"{"op":"publish","topic":"/a","msg":{"header":{"stamp":{"secs":1,"nanosec":1}},"pose":{"position":{"x":0,"y":0,"z":0},"orientation":{"x":0,"y":0,"z":0,"w":1}}}}"#;
        assert_eq!(
            decode_pose_stamped(publish_msg(t), NOW).unwrap_err().kind,
            ErrorKind::BadField
        );
    }

    #[test]
    fn joint_state_validation() {
        let ok = serde_json::json!({"name":["q4","q5"],"position":[0.1,0.2]});
        let js = decode_joint_state(ok, NOW).unwrap();
        assert_eq!(js.position_of("q5"), Some(0.2));
        let bad = serde_json::json!({"name":["q4","q5"],"position":[0.1]});
        assert_eq!(
            decode_joint_state(bad, NOW).unwrap_err().kind,
            ErrorKind::BadValue
        );
        let bad = serde_json::json!({"name":["q4","q4"],"position":[0.1,0.2]});
        assert!(decode_joint_state(bad, NOW).is_err());
        let bad = serde_json::json!({"name":["q4"],"position":[0.1],"velocity":[1,2]});
        assert!(decode_joint_state(bad, NOW).is_err());
        let bad = serde_json::json!({"position":[0.1]});
        assert_eq!(
            decode_joint_state(bad, NOW).unwrap_err().kind,
            ErrorKind::BadField
        );
    }
}
