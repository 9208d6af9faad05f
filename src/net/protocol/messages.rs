//! The messages the node decodes and produces, validated: stamps, headers, poses, joint
//! states, the node's mapping report, and the level of a status reply.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::geometry::{Axis, Degeneracy, Rot};

/// Largest accepted `nsecs` / `nanosec` + 1.
pub(super) const NANOS_PER_SEC: u32 = 1_000_000_000;

/// A ROS time stamp, validated: `nanosec < 10⁹`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Stamp {
    /// Whole seconds (ROS 1 `secs`, ROS 2 `sec`).
    pub sec: i64,
    /// Nanoseconds in `[0, 10⁹)` (ROS 1 `nsecs`, ROS 2 `nanosec`).
    pub nanosec: u32,
}

impl Stamp {
    /// A stamp from nanoseconds since an epoch.
    pub fn from_nanos(ns: u128) -> Self {
        Stamp {
            sec: (ns / NANOS_PER_SEC as u128) as i64,
            nanosec: (ns % NANOS_PER_SEC as u128) as u32,
        }
    }

    /// Signed nanoseconds since the epoch, saturating at the ends of i64.
    pub fn as_signed_nanos(&self) -> i64 {
        self.sec
            .saturating_mul(NANOS_PER_SEC as i64)
            .saturating_add(i64::from(self.nanosec))
    }

    /// A stamp from signed nanoseconds (`nanosec` stays in `[0, 10⁹)` for negative ones).
    pub fn from_signed_nanos(ns: i64) -> Self {
        let n = NANOS_PER_SEC as i64;
        Stamp {
            sec: ns.div_euclid(n),
            nanosec: ns.rem_euclid(n) as u32,
        }
    }

    /// Nanoseconds since the epoch (negative stamps saturate to 0).
    pub fn as_nanos(&self) -> u128 {
        if self.sec < 0 {
            0
        } else {
            self.sec as u128 * NANOS_PER_SEC as u128 + self.nanosec as u128
        }
    }
}

/// A `std_msgs/Header`: `seq` exists only in ROS 1.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Header {
    /// ROS 1 sequence number; `None` for ROS 2 messages.
    pub seq: Option<u32>,
    /// Time stamp.
    pub stamp: Stamp,
    /// Frame id.
    pub frame_id: String,
}

/// A validated `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseStamped {
    /// Header. When the sender left it out, it is filled as rosbridge does: the receive
    /// time, `seq` 0 and an empty `frame_id`.
    pub header: Header,
    /// Position.
    pub position: Vector3<f64>,
    /// Orientation (validated: finite, non-zero, unit within the core's tolerance).
    pub orientation: Rot,
}

/// A validated `sensor_msgs/JointState`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct JointState {
    /// Header (filled like [`PoseStamped::header`] when missing).
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Joint positions (rad or m), as many as names.
    pub position: Vec<f64>,
    /// Joint velocities: empty or as many as names.
    pub velocity: Vec<f64>,
    /// Joint efforts: empty or as many as names.
    pub effort: Vec<f64>,
}

impl JointState {
    /// The position of a named joint.
    pub fn position_of(&self, name: &str) -> Option<f64> {
        self.name
            .iter()
            .position(|n| n == name)
            .and_then(|i| self.position.get(i).copied())
    }
}

/// A status reply's level, ordered from the most to the least severe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Nothing is reported (as a `set_level` threshold only).
    None,
    /// A request was refused.
    Error,
    /// Something the client should know (e.g. dropped messages).
    Warning,
    /// Informational.
    Info,
}

impl Level {
    /// The rosbridge spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Level::None => "none",
            Level::Error => "error",
            Level::Warning => "warning",
            Level::Info => "info",
        }
    }
}

/// The node's mapping report, published on `/iom/mapping` (type `iom_viz/Mapping`).
#[derive(Debug, Clone, PartialEq)]
pub struct Mapping {
    /// The master sample's header (stamp and ROS 1 `seq` of the sample it was computed from).
    pub header: Header,
    /// The node's output sequence number (counts every output set, held ones included).
    pub seq: u64,
    /// Method name (`iom`, `dmm`, ...).
    pub method: String,
    /// θ_min (rad): `None` for EPDM.
    pub theta_min: Option<f64>,
    /// The missing DoF κ used.
    pub kappa: Axis,
    /// κ was not defined at the slave's configuration (a singular URDF arm): the last
    /// defined one was used.
    pub kappa_singular: bool,
    /// d∠(R_s, R_sd) (rad).
    pub distance: f64,
    /// π − d∠(R_s, R⊥) for IOM; `None` otherwise.
    pub degenerate_margin: Option<f64>,
    /// Degeneracy status.
    pub status: Degeneracy,
    /// `true` when no master sample arrived within the stale timeout; R_sd is then held.
    pub stale: bool,
    /// Server id of the client whose master samples are mapped (`None`: no owner yet, or
    /// the owner disconnected).
    pub master_owner: Option<u64>,
    /// Master samples refused so far because another client owned the master input.
    pub master_contention: u64,
    /// Records a recorder lost so far (slow or full disk); `None` when not recording.
    pub recording_dropped: Option<u64>,
    /// Records the live Rerun stream lost so far (its queue full: a slow viewer or file);
    /// `None` when not streaming.
    pub rerun_dropped: Option<u64>,
}
