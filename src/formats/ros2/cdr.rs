//! CDR (XCDR1, OMG DDS-XTypes 7.4.3 "plain CDR") decoding of the few ROS 2 messages a
//! replay needs: `geometry_msgs/msg/{PoseStamped, TransformStamped,
//! PoseWithCovarianceStamped}` and `sensor_msgs/msg/JointState`.
//!
//! A message is a 4-byte encapsulation header (representation id, big endian: 0x0000
//! CDR_BE or 0x0001 CDR_LE; two option bytes) and the body, in which every primitive of
//! n bytes starts at a multiple of n counted from the end of the header; strings are a
//! uint32 length including the terminating NUL, then the bytes; sequences a uint32 count,
//! then the elements. XCDR2 (representation ids 0x0006..0x000b: 4-byte alignment of
//! doubles, delimiter headers on sequences of strings) is what ROS 2 does not write by
//! default and is refused by name.
//!
//! Every read is bounds-checked against the message, and a length or count is compared
//! with the bytes left before anything is allocated for it, so a truncated or corrupt
//! message is a [`CdrError`], never a panic or a huge allocation.
//!
//! Values are passed through as recorded: a non-finite position or quaternion component
//! reaches the replay, which refuses that sample with a marker (it knows the sample's place
//! in the session; the decoder does not).

use crate::recording::{Event, JointSample, MasterPose};

/// Why a CDR message could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// The message is shorter than its 4-byte encapsulation header.
    #[error("CDR message of {len} bytes has no 4-byte encapsulation header")]
    NoHeader {
        /// The message length.
        len: usize,
    },
    /// The encapsulation header names a representation other than XCDR1 plain CDR.
    #[error(
        "CDR encapsulation {id:#06x} is not supported (expected 0x0000 CDR_BE or 0x0001 CDR_LE{})",
        if (0x0006..=0x000b).contains(id) { "; this is XCDR2" } else { "" }
    )]
    Encapsulation {
        /// The representation identifier.
        id: u16,
    },
    /// The message ends inside a field.
    #[error("CDR message truncated in {field}: needs {need} bytes at byte {offset}, has {len}")]
    Truncated {
        /// The field being read (`header.frame_id`, `position[3]`, ...).
        field: &'static str,
        /// Bytes the field needs.
        need: usize,
        /// Where the field starts, from the start of the message (header included).
        offset: usize,
        /// The message length.
        len: usize,
    },
    /// A string length or sequence count that the rest of the message cannot hold.
    #[error(
        "CDR {field} at byte {offset}: length {count} needs at least {need} bytes, only {left} left"
    )]
    Length {
        /// The string or sequence.
        field: &'static str,
        /// Where its length is, from the start of the message.
        offset: usize,
        /// The length or count as recorded.
        count: u32,
        /// The fewest bytes that many elements take.
        need: u64,
        /// Bytes left after the length.
        left: usize,
    },
    /// A joint name that is not UTF-8.
    #[error("CDR {field} at byte {offset} is not UTF-8")]
    NotUtf8 {
        /// The string.
        field: &'static str,
        /// Where its bytes start.
        offset: usize,
    },
    /// A `JointState` whose positions do not pair with its names.
    #[error("JointState has {names} names but {positions} positions (expected as many, or none)")]
    JointLengths {
        /// `name.len()`.
        names: usize,
        /// `position.len()`.
        positions: usize,
    },
}

/// The pose types a master topic may have.
pub const POSE_TYPES: [&str; 3] = [
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/TransformStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
];

/// The joint state type.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";

/// The supported message kinds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    PoseStamped,
    TransformStamped,
    PoseWithCovarianceStamped,
    JointState,
}

impl Kind {
    /// The kind of a ROS 2 type name (`pkg/msg/Type`, or the ROS 1 style `pkg/Type` that
    /// some tools write into MCAP schemas).
    pub(crate) fn of(type_name: &str) -> Option<Kind> {
        let name = type_name.trim();
        let (pkg, rest) = name.split_once('/')?;
        let ty = rest.strip_prefix("msg/").unwrap_or(rest);
        match (pkg, ty) {
            ("geometry_msgs", "PoseStamped") => Some(Kind::PoseStamped),
            ("geometry_msgs", "TransformStamped") => Some(Kind::TransformStamped),
            ("geometry_msgs", "PoseWithCovarianceStamped") => Some(Kind::PoseWithCovarianceStamped),
            ("sensor_msgs", "JointState") => Some(Kind::JointState),
            _ => None,
        }
    }

    /// Whether a master topic may have this kind.
    pub(crate) fn is_pose(self) -> bool {
        self != Kind::JointState
    }
}

/// Decode one CDR message of a supported type. `Ok(None)` for an unsupported type.
///
/// A pose type gives [`Event::Master`] (`stamp_ns` = `header.stamp.sec * 1e9 +
/// header.stamp.nanosec`; `r_wxyz` from the message's `x, y, z, w`), a
/// `sensor_msgs/msg/JointState` [`Event::Joints`] (names and positions; velocities and
/// efforts are read for bounds but not kept). A `JointState` with names and no positions
/// is kept with empty positions (ROS allows any of its arrays to be empty); one with
/// positions of another count than its names is an error.
pub fn decode_cdr(type_name: &str, data: &[u8]) -> Result<Option<Event>, CdrError> {
    let Some(kind) = Kind::of(type_name) else {
        return Ok(None);
    };
    decode_kind(kind, data).map(Some)
}

/// [`decode_cdr`] for a known kind.
pub(crate) fn decode_kind(kind: Kind, data: &[u8]) -> Result<Event, CdrError> {
    let mut r = Reader::new(data)?;
    let stamp_ns = r.header()?;
    match kind {
        Kind::PoseStamped => {
            let (p, r_wxyz) = r.pose()?;
            Ok(Event::Master(MasterPose {
                stamp_ns,
                p,
                r_wxyz,
            }))
        }
        Kind::TransformStamped => {
            r.skip_string("child_frame_id")?;
            // geometry_msgs/Transform: Vector3 translation, Quaternion rotation, the same
            // layout as Pose.
            let (p, r_wxyz) = r.pose()?;
            Ok(Event::Master(MasterPose {
                stamp_ns,
                p,
                r_wxyz,
            }))
        }
        Kind::PoseWithCovarianceStamped => {
            let (p, r_wxyz) = r.pose()?;
            r.skip_f64s(36, "pose.covariance")?;
            Ok(Event::Master(MasterPose {
                stamp_ns,
                p,
                r_wxyz,
            }))
        }
        Kind::JointState => {
            let n = r.count(4, "name")?;
            let mut name = Vec::with_capacity(n);
            for _ in 0..n {
                name.push(r.string("name[i]")?);
            }
            let position = r.f64_seq("position")?;
            let nv = r.count(8, "velocity")?;
            r.skip_f64s(nv, "velocity[i]")?;
            let ne = r.count(8, "effort")?;
            r.skip_f64s(ne, "effort[i]")?;
            if !position.is_empty() && position.len() != name.len() {
                return Err(CdrError::JointLengths {
                    names: name.len(),
                    positions: position.len(),
                });
            }
            Ok(Event::Joints(JointSample {
                stamp_ns,
                name,
                position,
            }))
        }
    }
}

/// Reads the body of an XCDR1 message; `pos` counts from the start of the body (where
/// alignment is measured), errors report offsets from the start of the message.
struct Reader<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

/// The encapsulation header's length.
const HEADER: usize = 4;

impl<'a> Reader<'a> {
    fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        let Some((head, body)) = data.split_first_chunk::<HEADER>() else {
            return Err(CdrError::NoHeader { len: data.len() });
        };
        let id = u16::from_be_bytes([head[0], head[1]]);
        let little = match id {
            0x0000 => false,
            0x0001 => true,
            _ => return Err(CdrError::Encapsulation { id }),
        };
        Ok(Reader {
            body,
            pos: 0,
            little,
        })
    }

    /// `n` bytes at the next multiple of `align`.
    fn take(&mut self, n: usize, align: usize, field: &'static str) -> Result<&'a [u8], CdrError> {
        let start = self.pos.next_multiple_of(align);
        let end = start.checked_add(n).filter(|&e| e <= self.body.len());
        match end {
            Some(end) => {
                self.pos = end;
                Ok(&self.body[start..end])
            }
            None => Err(CdrError::Truncated {
                field,
                need: n,
                offset: HEADER + start.min(self.body.len()),
                len: HEADER + self.body.len(),
            }),
        }
    }

    fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        let b: [u8; 4] = self.take(4, 4, field)?.try_into().expect("4 bytes");
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        self.u32(field).map(|u| u as i32)
    }

    fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        let b: [u8; 8] = self.take(8, 8, field)?.try_into().expect("8 bytes");
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    /// A string or sequence length, checked against the bytes left: each element takes at
    /// least `min_elem` bytes (4 for a string: its own length).
    fn count(&mut self, min_elem: u64, field: &'static str) -> Result<usize, CdrError> {
        let offset = HEADER + self.pos.next_multiple_of(4);
        let count = self.u32(field)?;
        let left = self.body.len() - self.pos;
        let need = u64::from(count) * min_elem;
        if need > left as u64 {
            return Err(CdrError::Length {
                field,
                offset,
                count,
                need,
                left,
            });
        }
        Ok(count as usize)
    }

    /// A string's bytes without the terminating NUL (a length of 0, which some writers
    /// use for the empty string, is read as empty too).
    fn string_bytes(&mut self, field: &'static str) -> Result<(&'a [u8], usize), CdrError> {
        let n = self.count(1, field)?;
        let start = HEADER + self.pos;
        let bytes = self.take(n, 1, field)?;
        Ok((bytes.strip_suffix(&[0]).unwrap_or(bytes), start))
    }

    fn skip_string(&mut self, field: &'static str) -> Result<(), CdrError> {
        self.string_bytes(field).map(|_| ())
    }

    fn string(&mut self, field: &'static str) -> Result<String, CdrError> {
        let (bytes, offset) = self.string_bytes(field)?;
        std::str::from_utf8(bytes)
            .map(str::to_owned)
            .map_err(|_| CdrError::NotUtf8 { field, offset })
    }

    fn skip_f64s(&mut self, n: usize, field: &'static str) -> Result<(), CdrError> {
        if n > 0 {
            self.take(n * 8, 8, field)?;
        }
        Ok(())
    }

    fn f64_seq(&mut self, field: &'static str) -> Result<Vec<f64>, CdrError> {
        let n = self.count(8, field)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.f64(field)?);
        }
        Ok(out)
    }

    /// `std_msgs/Header`: the stamp as ns (builtin_interfaces/Time: int32 sec, uint32
    /// nanosec), the frame id skipped.
    fn header(&mut self) -> Result<i64, CdrError> {
        let sec = self.i32("header.stamp.sec")?;
        let nanosec = self.u32("header.stamp.nanosec")?;
        self.skip_string("header.frame_id")?;
        // |sec| * 1e9 + nanosec < 2^31 * 1e9 + 2^32 < i64::MAX: no overflow.
        Ok(i64::from(sec) * 1_000_000_000 + i64::from(nanosec))
    }

    /// `geometry_msgs/Pose` (or `Transform`): a point and a quaternion stored x, y, z, w,
    /// returned as `[w, x, y, z]`.
    fn pose(&mut self) -> Result<([f64; 3], [f64; 4]), CdrError> {
        let p = [
            self.f64("pose.position.x")?,
            self.f64("pose.position.y")?,
            self.f64("pose.position.z")?,
        ];
        let x = self.f64("pose.orientation.x")?;
        let y = self.f64("pose.orientation.y")?;
        let z = self.f64("pose.orientation.z")?;
        let w = self.f64("pose.orientation.w")?;
        Ok((p, [w, x, y, z]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PoseStamped encoded by hand, little or big endian, with `frame` as frame id.
    fn pose_stamped(little: bool, sec: i32, nsec: u32, frame: &str, v: [f64; 7]) -> Vec<u8> {
        let mut d = vec![0, u8::from(little), 0, 0];
        let u32b = |x: u32| {
            if little {
                x.to_le_bytes()
            } else {
                x.to_be_bytes()
            }
        };
        d.extend(u32b(sec as u32));
        d.extend(u32b(nsec));
        d.extend(u32b(frame.len() as u32 + 1));
        d.extend(frame.as_bytes());
        d.push(0);
        while (d.len() - 4) % 8 != 0 {
            d.push(0);
        }
        for x in v {
            d.extend(if little {
                x.to_le_bytes()
            } else {
                x.to_be_bytes()
            });
        }
        d
    }

    #[test]
    fn pose_stamped_both_endians() {
        let v = [1.5, -2.25, 3e-300, 0.1, 0.2, 0.3, 0.9];
        for little in [true, false] {
            for frame in ["", "a", "abc", "abcd"] {
                let d = pose_stamped(little, -3, 999_999_999, frame, v);
                let e = decode_cdr("geometry_msgs/msg/PoseStamped", &d)
                    .unwrap()
                    .unwrap();
                let Event::Master(m) = e else { panic!() };
                assert_eq!(m.stamp_ns, -3_000_000_000 + 999_999_999);
                assert_eq!(m.p, [1.5, -2.25, 3e-300]);
                assert_eq!(m.r_wxyz, [0.9, 0.1, 0.2, 0.3]);
            }
        }
    }

    #[test]
    fn every_truncation_is_an_error() {
        let d = pose_stamped(true, 1, 2, "frame", [0.0; 7]);
        for n in 0..d.len() {
            assert!(
                decode_cdr("geometry_msgs/PoseStamped", &d[..n]).is_err(),
                "{n}"
            );
        }
    }

    #[test]
    fn huge_string_length_is_refused_before_allocating() {
        let mut d = pose_stamped(true, 1, 2, "f", [0.0; 7]);
        d[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = decode_cdr("geometry_msgs/msg/PoseStamped", &d).unwrap_err();
        assert!(
            matches!(
                e,
                CdrError::Length {
                    count: u32::MAX,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("header.frame_id"), "{e}");
    }

    #[test]
    fn xcdr2_and_unknown_types() {
        let mut d = pose_stamped(true, 1, 2, "f", [0.0; 7]);
        d[1] = 7;
        let e = decode_cdr("geometry_msgs/msg/PoseStamped", &d).unwrap_err();
        assert!(e.to_string().contains("XCDR2"), "{e}");
        assert_eq!(decode_cdr("std_msgs/msg/String", &d), Ok(None));
    }
}
