//! Encoding the node's messages and frames: `publish` frames of PoseStamped, JointState and
//! `iom_viz/Mapping` in either flavour, relayed messages, and `status` replies. Serialised
//! straight from borrowed data (no intermediate JSON tree); floats as ryu's shortest
//! round-trip text, so a pose survives a round trip exactly.

use nalgebra::Vector3;
use serde::Serialize;
use serde_json::Value;

use super::messages::{Header, JointState, Level, Mapping};
use super::types::Flavour;
use crate::geometry::so3::rot_to_wxyz;
use crate::geometry::{Degeneracy, Rot};

#[derive(Serialize)]
struct StampOut1 {
    secs: i64,
    nsecs: u32,
}

#[derive(Serialize)]
struct StampOut2 {
    sec: i64,
    nanosec: u32,
}

#[derive(Serialize)]
#[serde(untagged)]
enum HeaderOut<'a> {
    Ros1 {
        seq: u32,
        stamp: StampOut1,
        frame_id: &'a str,
    },
    Ros2 {
        stamp: StampOut2,
        frame_id: &'a str,
    },
}

impl<'a> HeaderOut<'a> {
    fn new(header: &'a Header, flavour: Flavour) -> Self {
        match flavour {
            Flavour::Ros1 => HeaderOut::Ros1 {
                seq: header.seq.unwrap_or(0),
                stamp: StampOut1 {
                    secs: header.stamp.sec,
                    nsecs: header.stamp.nanosec,
                },
                frame_id: &header.frame_id,
            },
            Flavour::Ros2 => HeaderOut::Ros2 {
                stamp: StampOut2 {
                    sec: header.stamp.sec,
                    nanosec: header.stamp.nanosec,
                },
                frame_id: &header.frame_id,
            },
        }
    }
}

#[derive(Serialize)]
struct Xyz {
    x: f64,
    y: f64,
    z: f64,
}

impl From<&Vector3<f64>> for Xyz {
    fn from(vector: &Vector3<f64>) -> Self {
        Xyz {
            x: vector.x,
            y: vector.y,
            z: vector.z,
        }
    }
}

#[derive(Serialize)]
struct Xyzw {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl From<&Rot> for Xyzw {
    fn from(rotation: &Rot) -> Self {
        let [w, x, y, z] = rot_to_wxyz(rotation);
        Xyzw { x, y, z, w }
    }
}

#[derive(Serialize)]
struct PoseOut {
    position: Xyz,
    orientation: Xyzw,
}

#[derive(Serialize)]
struct PoseStampedOut<'a> {
    header: HeaderOut<'a>,
    pose: PoseOut,
}

#[derive(Serialize)]
struct PublishFrame<'a, M: Serialize> {
    op: &'static str,
    topic: &'a str,
    msg: M,
}

/// The JSON of a `geometry_msgs/PoseStamped` message in a flavour (quaternion with w ≥ 0).
pub fn pose_stamped_json(
    header: &Header,
    position: &Vector3<f64>,
    orientation: &Rot,
    flavour: Flavour,
) -> Value {
    // Serializing plain structs cannot fail.
    serde_json::to_value(pose_out(header, position, orientation, flavour)).unwrap_or(Value::Null)
}

fn pose_out<'a>(
    header: &'a Header,
    position: &Vector3<f64>,
    orientation: &Rot,
    flavour: Flavour,
) -> PoseStampedOut<'a> {
    PoseStampedOut {
        header: HeaderOut::new(header, flavour),
        pose: PoseOut {
            position: position.into(),
            orientation: orientation.into(),
        },
    }
}

fn frame<M: Serialize>(topic: &str, msg: M) -> String {
    // Serializing plain structs of finite-or-null numbers into a String cannot fail.
    serde_json::to_string(&PublishFrame {
        op: "publish",
        topic,
        msg,
    })
    .unwrap_or_default()
}

/// A complete `publish` frame carrying `msg` as it is: what the node relays (a client's
/// message on a topic that is not the node's, and node inputs passed on to watchers).
pub fn publish_frame(topic: &str, msg: &Value) -> String {
    frame(topic, msg)
}

/// A complete `publish` frame carrying a PoseStamped.
pub fn pose_stamped_frame(
    topic: &str,
    header: &Header,
    position: &Vector3<f64>,
    orientation: &Rot,
    flavour: Flavour,
) -> String {
    frame(topic, pose_out(header, position, orientation, flavour))
}

/// A complete `publish` frame carrying a JointState.
pub fn joint_state_frame(topic: &str, js: &JointState, flavour: Flavour) -> String {
    #[derive(Serialize)]
    struct Js<'a> {
        header: HeaderOut<'a>,
        name: &'a [String],
        position: &'a [f64],
        velocity: &'a [f64],
        effort: &'a [f64],
    }
    frame(
        topic,
        Js {
            header: HeaderOut::new(&js.header, flavour),
            name: &js.name,
            position: &js.position,
            velocity: &js.velocity,
            effort: &js.effort,
        },
    )
}

/// A complete `publish` frame carrying an `iom_viz/Mapping`.
pub fn mapping_frame(topic: &str, mapping: &Mapping, flavour: Flavour) -> String {
    #[derive(Serialize)]
    struct M<'a> {
        header: HeaderOut<'a>,
        seq: u64,
        method: &'a str,
        theta_min: Option<f64>,
        kappa: Xyz,
        #[serde(skip_serializing_if = "std::ops::Not::not")]
        kappa_singular: bool,
        distance: f64,
        degenerate_margin: Option<f64>,
        status: Degeneracy,
        degenerate: bool,
        stale: bool,
        master_owner: Option<u64>,
        master_contention: u64,
        #[serde(skip_serializing_if = "Option::is_none")]
        recording_dropped: Option<u64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        rerun_dropped: Option<u64>,
    }
    frame(
        topic,
        M {
            header: HeaderOut::new(&mapping.header, flavour),
            seq: mapping.seq,
            method: &mapping.method,
            theta_min: mapping.theta_min,
            kappa: (&mapping.kappa.into_inner()).into(),
            kappa_singular: mapping.kappa_singular,
            distance: mapping.distance,
            degenerate_margin: mapping.degenerate_margin,
            status: mapping.status,
            degenerate: mapping.status == Degeneracy::Degenerate,
            stale: mapping.stale,
            master_owner: mapping.master_owner,
            master_contention: mapping.master_contention,
            recording_dropped: mapping.recording_dropped,
            rerun_dropped: mapping.rerun_dropped,
        },
    )
}

/// A `status` frame (`{"op":"status","level":..,"msg":..,"id":..}`).
pub fn status_frame(level: Level, msg: &str, id: Option<&str>) -> String {
    #[derive(Serialize)]
    struct S<'a> {
        op: &'static str,
        level: &'static str,
        msg: &'a str,
        #[serde(skip_serializing_if = "Option::is_none")]
        id: Option<&'a str>,
    }
    serde_json::to_string(&S {
        op: "status",
        level: level.as_str(),
        msg,
        id,
    })
    .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::so3;
    use crate::net::protocol::{ServerFrame, Stamp, decode_pose_stamped, parse_server_frame};

    const NOW: Stamp = Stamp { sec: 7, nanosec: 5 };

    #[test]
    fn frames_round_trip_exactly() {
        let r = so3::exp(&Vector3::new(0.3, -1.2, 2.9));
        let h = Header {
            seq: Some(9),
            stamp: Stamp { sec: 1, nanosec: 2 },
            frame_id: "f".into(),
        };
        let p = Vector3::new(0.1, 0.2, 1e-300);
        for fl in [Flavour::Ros1, Flavour::Ros2] {
            let text = pose_stamped_frame("/t", &h, &p, &r, fl);
            let ServerFrame::Publish { topic, msg } = parse_server_frame(&text).unwrap() else {
                panic!()
            };
            assert_eq!(topic, "/t");
            let back = decode_pose_stamped(msg, NOW).unwrap();
            assert_eq!(back.position, p);
            assert_eq!(back.header.stamp, h.stamp);
            assert_eq!(
                back.header.seq,
                if fl == Flavour::Ros1 { Some(9) } else { None }
            );
            // ryu writes the shortest round-trip text, so the quaternion survives exactly
            // (up to the renormalisation in rot_from_wxyz, a few ulp).
            assert!(so3::distance(&back.orientation, &r) < 1e-15);
        }
    }

    #[test]
    fn relayed_frames_keep_the_message() {
        let msg = serde_json::json!({"data": "x", "n": [1, 2.5], "nested": {"b": null}});
        let text = publish_frame("/app/note", &msg);
        assert!(
            text.starts_with(r#"{"op":"publish","topic":"/app/note","msg":"#),
            "{text}"
        );
        assert_eq!(
            parse_server_frame(&text).unwrap(),
            ServerFrame::Publish {
                topic: "/app/note".into(),
                msg
            }
        );
    }

    #[test]
    fn status_frame_shape() {
        let s = status_frame(Level::Error, "bad \"x\"", Some("id1"));
        let v: Value = serde_json::from_str(&s).unwrap();
        assert_eq!(v["op"], "status");
        assert_eq!(v["level"], "error");
        assert_eq!(v["msg"], "bad \"x\"");
        assert_eq!(v["id"], "id1");
        let s = status_frame(Level::Warning, "w", None);
        assert!(!s.contains("\"id\""));
    }
}
