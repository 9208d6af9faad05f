//! The JSON messages of our MCAP recordings and their JSON Schemas.
//!
//! The node's topics carry the ROS 2 JSON form a rosbridge v2 client sees
//! (`geometry_msgs/msg/PoseStamped`, `sensor_msgs/msg/JointState`, `iom_viz/msg/Mapping`);
//! `/tf` and `/iom/poses` carry Foxglove's `foxglove.FrameTransforms` and
//! `foxglove.PosesInFrame` (the schemas Foxglove publishes, same titles and fields), so
//! Foxglove's 3D and plot panels read the file as it is.

use serde::{Deserialize, Deserializer, Serialize};
use serde_json::value::RawValue;

use crate::geometry::{Degeneracy, Rot};
use crate::net::protocol::Stamp;

/// A JSON number read to the bit from its text by the standard library's correctly rounded
/// parser. serde_json reads exactly too only with its `float_roundtrip` feature (on in this
/// crate; without it 17-digit numbers may come back one ulp off); a recording must give
/// back exactly the f64 it was written from whatever builds the reader, or a replay would
/// not be bit-identical to the live run.
fn exact<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    let raw: &RawValue = Deserialize::deserialize(d)?;
    raw.get()
        .parse::<f64>()
        .map_err(|_| serde::de::Error::custom(format!("expected a number, found {}", raw.get())))
}

fn exact_opt<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    let raw: &RawValue = Deserialize::deserialize(d)?;
    if raw.get() == "null" {
        return Ok(None);
    }
    raw.get()
        .parse::<f64>()
        .map(Some)
        .map_err(|_| serde::de::Error::custom(format!("expected a number, found {}", raw.get())))
}

fn exact_vec<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    let raws: Vec<&RawValue> = Deserialize::deserialize(d)?;
    raws.iter()
        .map(|raw| {
            raw.get().parse::<f64>().map_err(|_| {
                serde::de::Error::custom(format!("expected a number, found {}", raw.get()))
            })
        })
        .collect()
}

/// A ROS 2 `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimeMsg {
    /// Seconds.
    pub sec: i64,
    /// Nanoseconds in `[0, 10⁹)`.
    pub nanosec: u32,
}

impl TimeMsg {
    /// From signed nanoseconds (the rosbridge [`Stamp`]'s rule: `nanosec` in `[0, 10⁹)`).
    pub fn from_ns(ns: i64) -> Self {
        let s = Stamp::from_signed_nanos(ns);
        Self {
            sec: s.sec,
            nanosec: s.nanosec,
        }
    }

    /// Signed nanoseconds, saturating.
    pub fn as_ns(&self) -> i64 {
        Stamp {
            sec: self.sec,
            nanosec: self.nanosec,
        }
        .as_signed_nanos()
    }
}

/// A `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeaderMsg {
    /// Stamp.
    pub stamp: TimeMsg,
    /// Frame id.
    #[serde(default)]
    pub frame_id: String,
}

/// x, y, z.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Vec3Msg {
    /// x.
    #[serde(deserialize_with = "exact")]
    pub x: f64,
    /// y.
    #[serde(deserialize_with = "exact")]
    pub y: f64,
    /// z.
    #[serde(deserialize_with = "exact")]
    pub z: f64,
}

/// A quaternion x, y, z, w (ROS and Foxglove order).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuatMsg {
    /// x.
    #[serde(deserialize_with = "exact")]
    pub x: f64,
    /// y.
    #[serde(deserialize_with = "exact")]
    pub y: f64,
    /// z.
    #[serde(deserialize_with = "exact")]
    pub z: f64,
    /// w.
    #[serde(deserialize_with = "exact")]
    pub w: f64,
}

impl QuatMsg {
    /// From [w, x, y, z].
    pub fn from_wxyz(q: [f64; 4]) -> Self {
        Self {
            w: q[0],
            x: q[1],
            y: q[2],
            z: q[3],
        }
    }

    /// From a rotation.
    pub fn from_rot(r: &Rot) -> Self {
        let c = r.coords;
        Self {
            x: c[0],
            y: c[1],
            z: c[2],
            w: c[3],
        }
    }

    /// As [w, x, y, z].
    pub fn wxyz(&self) -> [f64; 4] {
        [self.w, self.x, self.y, self.z]
    }
}

impl From<[f64; 3]> for Vec3Msg {
    fn from(p: [f64; 3]) -> Self {
        Self {
            x: p[0],
            y: p[1],
            z: p[2],
        }
    }
}

impl Vec3Msg {
    /// As an array.
    pub fn xyz(&self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

/// A `geometry_msgs/Pose` (also `foxglove.Pose`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseMsg {
    /// Position.
    pub position: Vec3Msg,
    /// Orientation.
    pub orientation: QuatMsg,
}

/// A `geometry_msgs/msg/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseStampedMsg {
    /// Header.
    pub header: HeaderMsg,
    /// Pose.
    pub pose: PoseMsg,
}

/// A `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointStateMsg {
    /// Header.
    pub header: HeaderMsg,
    /// Names.
    pub name: Vec<String>,
    /// Positions.
    #[serde(deserialize_with = "exact_vec")]
    pub position: Vec<f64>,
    /// Velocities (may be empty).
    #[serde(default)]
    pub velocity: Vec<f64>,
    /// Efforts (may be empty).
    #[serde(default)]
    pub effort: Vec<f64>,
}

/// An `iom_viz/msg/Event`: a clutch, a stale gap, an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventMsg {
    /// When.
    pub stamp: TimeMsg,
    /// `clutch`, `stale`, `dropped`, `error`.
    pub kind: String,
    /// Free text.
    #[serde(default)]
    pub detail: String,
}

/// An `iom_viz/msg/Mapping` (the node's `/iom/mapping`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MappingMsg {
    /// The master sample's header.
    pub header: HeaderMsg,
    /// Output sequence number.
    pub seq: u64,
    /// Method name.
    pub method: String,
    /// θ_min, rad (`null` for EPDM).
    #[serde(deserialize_with = "exact_opt")]
    pub theta_min: Option<f64>,
    /// κ in the wrist frame.
    pub kappa: Vec3Msg,
    /// κ was not defined at the slave's configuration (a singular URDF arm): the last
    /// defined one was used. Written only when true.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub kappa_singular: bool,
    /// d∠(R_s, R_sd), rad.
    #[serde(deserialize_with = "exact")]
    pub distance: f64,
    /// π − d∠(R_s, R⊥), rad (IOM only).
    #[serde(deserialize_with = "exact_opt")]
    pub degenerate_margin: Option<f64>,
    /// Degeneracy.
    pub status: Degeneracy,
    /// R_sd held because the input is stale.
    pub stale: bool,
    /// Records the recorder dropped so far (slow or full disk).
    #[serde(default)]
    pub recording_dropped: u64,
}

/// A Foxglove `time` (unsigned: a negative stamp is written as 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FoxTime {
    /// Seconds.
    pub sec: u64,
    /// Nanoseconds.
    pub nsec: u32,
}

impl FoxTime {
    /// From signed nanoseconds, clamped at 0.
    pub fn from_ns(ns: i64) -> Self {
        let ns = ns.max(0) as u64;
        Self {
            sec: ns / 1_000_000_000,
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// A `foxglove.FrameTransform`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransformMsg {
    /// Stamp.
    pub timestamp: FoxTime,
    /// Parent frame.
    pub parent_frame_id: String,
    /// Child frame.
    pub child_frame_id: String,
    /// parent_from_child translation.
    pub translation: Vec3Msg,
    /// parent_from_child rotation.
    pub rotation: QuatMsg,
}

/// A `foxglove.FrameTransforms`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransformsMsg {
    /// The transforms.
    pub transforms: Vec<FrameTransformMsg>,
}

/// A `foxglove.PosesInFrame`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PosesInFrameMsg {
    /// Stamp.
    pub timestamp: FoxTime,
    /// Frame of the poses.
    pub frame_id: String,
    /// The poses.
    pub poses: Vec<PoseMsg>,
}

const TIME_ROS: &str = r#"{"type":"object","properties":{"sec":{"type":"integer"},"nanosec":{"type":"integer","minimum":0,"maximum":999999999}},"required":["sec","nanosec"]}"#;
const TIME_FOX: &str = r#"{"type":"object","title":"time","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#;
const VEC3: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}},"required":["x","y","z"]}"#;
const QUAT: &str = r#"{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}},"required":["x","y","z","w"]}"#;

fn header() -> String {
    format!(
        r#"{{"type":"object","properties":{{"stamp":{TIME_ROS},"frame_id":{{"type":"string"}}}},"required":["stamp"]}}"#
    )
}

fn pose() -> String {
    format!(
        r#"{{"type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}},"required":["position","orientation"]}}"#
    )
}

/// A message type of our recordings: schema name and JSON Schema text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `geometry_msgs/msg/PoseStamped`.
    PoseStamped,
    /// `sensor_msgs/msg/JointState`.
    JointState,
    /// `iom_viz/msg/Mapping`.
    Mapping,
    /// `iom_viz/msg/Event`.
    Event,
    /// `foxglove.FrameTransforms`.
    FrameTransforms,
    /// `foxglove.PosesInFrame`.
    PosesInFrame,
}

impl Kind {
    /// Every kind.
    pub const ALL: [Kind; 6] = [
        Kind::PoseStamped,
        Kind::JointState,
        Kind::Mapping,
        Kind::Event,
        Kind::FrameTransforms,
        Kind::PosesInFrame,
    ];

    /// The schema name.
    pub fn name(self) -> &'static str {
        match self {
            Kind::PoseStamped => "geometry_msgs/msg/PoseStamped",
            Kind::JointState => "sensor_msgs/msg/JointState",
            Kind::Mapping => "iom_viz/msg/Mapping",
            Kind::Event => "iom_viz/msg/Event",
            Kind::FrameTransforms => "foxglove.FrameTransforms",
            Kind::PosesInFrame => "foxglove.PosesInFrame",
        }
    }

    /// The kind of a schema name.
    pub fn from_name(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The JSON Schema (draft 2020-12 compatible) of the message.
    pub fn schema(self) -> String {
        let numbers = r#"{"type":"array","items":{"type":"number"}}"#;
        let body = match self {
            Kind::PoseStamped => format!(
                r#""type":"object","properties":{{"header":{},"pose":{}}},"required":["header","pose"]"#,
                header(),
                pose()
            ),
            Kind::JointState => format!(
                r#""type":"object","properties":{{"header":{},"name":{{"type":"array","items":{{"type":"string"}}}},"position":{numbers},"velocity":{numbers},"effort":{numbers}}},"required":["header","name","position"]"#,
                header()
            ),
            Kind::Mapping => format!(
                r#""type":"object","properties":{{"header":{},"seq":{{"type":"integer","minimum":0}},"method":{{"type":"string"}},"theta_min":{{"type":["number","null"]}},"kappa":{VEC3},"kappa_singular":{{"type":"boolean"}},"distance":{{"type":"number"}},"degenerate_margin":{{"type":["number","null"]}},"status":{{"type":"string","enum":["regular","near_degenerate","degenerate"]}},"stale":{{"type":"boolean"}},"recording_dropped":{{"type":"integer","minimum":0}}}},"required":["header","seq","method","kappa","distance","status","stale"]"#,
                header()
            ),
            Kind::Event => format!(
                r#""type":"object","properties":{{"stamp":{TIME_ROS},"kind":{{"type":"string"}},"detail":{{"type":"string"}}}},"required":["stamp","kind"]"#
            ),
            Kind::FrameTransforms => format!(
                r#""type":"object","properties":{{"transforms":{{"type":"array","items":{{"title":"foxglove.FrameTransform","type":"object","properties":{{"timestamp":{TIME_FOX},"parent_frame_id":{{"type":"string"}},"child_frame_id":{{"type":"string"}},"translation":{VEC3},"rotation":{QUAT}}}}}}}}}"#
            ),
            Kind::PosesInFrame => format!(
                r#""type":"object","properties":{{"timestamp":{TIME_FOX},"frame_id":{{"type":"string"}},"poses":{{"type":"array","items":{{"title":"foxglove.Pose","type":"object","properties":{{"position":{VEC3},"orientation":{QUAT}}}}}}}}}"#
            ),
        };
        format!(
            r#"{{"$schema":"https://json-schema.org/draft/2020-12/schema","title":"{}",{body}}}"#,
            self.name()
        )
    }
}

/// A PoseStamped in exactly the compact layout our writer gives it (serde_json's, fields in
/// declaration order, no whitespace, a frame id of plain ASCII), decoded without serde:
/// the master samples are most of a recording, and serde's generic path (field names
/// matched as strings, each number buffered as a raw value and then parsed) was most of a
/// replay's decoding time. `None` for anything else (another layout, whitespace, escapes,
/// an unknown field, a number JSON does not allow, an integer out of range): the caller
/// then decodes with serde, which accepts or rejects it. Where this returns a message,
/// serde returns the same one, bit for bit (tests/recording_fast_decode.rs): the numbers
/// go through the same correctly rounded parser as [`exact`]'s.
pub fn pose_stamped_compact(data: &[u8]) -> Option<PoseStampedMsg> {
    // Checked once here, so that each number's text is sliced out without another check.
    let text = std::str::from_utf8(data).ok()?;
    let mut s = Scan { s: text, i: 0 };
    s.lit(b"{\"header\":{\"stamp\":{\"sec\":")?;
    let sec = s.int()?;
    s.lit(b",\"nanosec\":")?;
    let nanosec = u32::try_from(s.int()?).ok()?;
    s.lit(b"},\"frame_id\":\"")?;
    let frame_id = s.plain_str()?;
    s.lit(b"},\"pose\":{\"position\":{\"x\":")?;
    let px = s.num()?;
    s.lit(b",\"y\":")?;
    let py = s.num()?;
    s.lit(b",\"z\":")?;
    let pz = s.num()?;
    s.lit(b"},\"orientation\":{\"x\":")?;
    let qx = s.num()?;
    s.lit(b",\"y\":")?;
    let qy = s.num()?;
    s.lit(b",\"z\":")?;
    let qz = s.num()?;
    s.lit(b",\"w\":")?;
    let qw = s.num()?;
    s.lit(b"}}}")?;
    (s.i == data.len()).then_some(())?;
    Some(PoseStampedMsg {
        header: HeaderMsg {
            stamp: TimeMsg { sec, nanosec },
            frame_id,
        },
        pose: PoseMsg {
            position: Vec3Msg {
                x: px,
                y: py,
                z: pz,
            },
            orientation: QuatMsg {
                x: qx,
                y: qy,
                z: qz,
                w: qw,
            },
        },
    })
}

/// A cursor over a message's bytes for [`pose_stamped_compact`].
struct Scan<'a> {
    s: &'a str,
    i: usize,
}

impl Scan<'_> {
    fn byte(&self, at: usize) -> Option<u8> {
        self.s.as_bytes().get(at).copied()
    }

    fn lit(&mut self, want: &[u8]) -> Option<()> {
        let end = self.i.checked_add(want.len())?;
        (self.s.as_bytes().get(self.i..end)? == want).then(|| self.i = end)
    }

    fn digits(&mut self) -> usize {
        let start = self.i;
        while self.byte(self.i).is_some_and(|b| b.is_ascii_digit()) {
            self.i += 1;
        }
        self.i - start
    }

    /// A JSON number's extent (RFC 8259's grammar: `-? (0 | [1-9][0-9]*) (. [0-9]+)?
    /// ([eE] [+-]? [0-9]+)?`) and whether it is an integer.
    fn number_token(&mut self) -> Option<(usize, bool)> {
        let start = self.i;
        if self.byte(self.i) == Some(b'-') {
            self.i += 1;
        }
        match self.byte(self.i)? {
            b'0' => self.i += 1,
            b'1'..=b'9' => {
                self.digits();
            }
            _ => return None,
        }
        let mut integer = true;
        if self.byte(self.i) == Some(b'.') {
            self.i += 1;
            integer = false;
            (self.digits() > 0).then_some(())?;
        }
        if matches!(self.byte(self.i), Some(b'e' | b'E')) {
            self.i += 1;
            integer = false;
            if matches!(self.byte(self.i), Some(b'+' | b'-')) {
                self.i += 1;
            }
            (self.digits() > 0).then_some(())?;
        }
        Some((start, integer))
    }

    fn num(&mut self) -> Option<f64> {
        let (start, _) = self.number_token()?;
        self.s.get(start..self.i)?.parse().ok()
    }

    fn int(&mut self) -> Option<i64> {
        let (start, integer) = self.number_token()?;
        // serde_json reads `-0` as a float, which an integer field refuses.
        (integer && !self.s.as_bytes()[start..].starts_with(b"-0")).then_some(())?;
        self.s.get(start..self.i)?.parse().ok()
    }

    /// A string's contents up to its closing quote, if they are printable ASCII without
    /// escapes.
    fn plain_str(&mut self) -> Option<String> {
        let start = self.i;
        loop {
            match self.byte(self.i)? {
                b'"' => break,
                b'\\' | 0..=0x1f | 0x80..=0xff => return None,
                _ => self.i += 1,
            }
        }
        let s = self.s.get(start..self.i)?.to_owned();
        self.i += 1;
        Some(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_is_json_with_its_title() {
        for k in Kind::ALL {
            let v: serde_json::Value = serde_json::from_str(&k.schema()).expect("valid JSON");
            assert_eq!(v["title"], k.name());
            assert_eq!(Kind::from_name(k.name()), Some(k));
        }
    }

    #[test]
    fn numbers_read_back_to_the_bit() {
        // 17-digit values, where serde_json without `float_roundtrip` is one ulp off.
        let mut x = 0.1f64;
        for i in 0..20_000u32 {
            x = (x * 1.618_033_988_749_895 + f64::from(i) * 1e-7).fract() - 0.5;
            let v = Vec3Msg {
                x,
                y: -x * 3.0,
                z: x / 7.0,
            };
            let back: Vec3Msg = serde_json::from_str(&serde_json::to_string(&v).unwrap()).unwrap();
            assert_eq!(back.x.to_bits(), v.x.to_bits());
            assert_eq!(back.y.to_bits(), v.y.to_bits());
            assert_eq!(back.z.to_bits(), v.z.to_bits());
        }
        assert!(serde_json::from_str::<Vec3Msg>(r#"{"x":null,"y":0,"z":0}"#).is_err());
    }

    #[test]
    fn ros_time_round_trips_negative_stamps() {
        for ns in [-1_500_000_000i64, -1, 0, 1, 1_700_000_000_123_456_789] {
            let t = TimeMsg::from_ns(ns);
            assert!(t.nanosec < 1_000_000_000);
            assert_eq!(t.as_ns(), ns);
        }
    }
}
