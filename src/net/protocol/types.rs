//! The message types the node knows: their rosbridge type names (ROS 1 and ROS 2
//! spellings), their kinds and the flavour a name implies.

use serde::{Deserialize, Serialize};

/// `geometry_msgs/PoseStamped` (ROS 1).
pub const POSE_STAMPED_ROS1: &str = "geometry_msgs/PoseStamped";
/// `geometry_msgs/msg/PoseStamped` (ROS 2).
pub const POSE_STAMPED_ROS2: &str = "geometry_msgs/msg/PoseStamped";
/// `sensor_msgs/JointState` (ROS 1).
pub const JOINT_STATE_ROS1: &str = "sensor_msgs/JointState";
/// `sensor_msgs/msg/JointState` (ROS 2).
pub const JOINT_STATE_ROS2: &str = "sensor_msgs/msg/JointState";
/// `std_msgs/Empty` (ROS 1).
pub const EMPTY_ROS1: &str = "std_msgs/Empty";
/// `std_msgs/msg/Empty` (ROS 2).
pub const EMPTY_ROS2: &str = "std_msgs/msg/Empty";
/// The node's mapping report (ROS 1 style name).
pub const MAPPING_ROS1: &str = "iom_viz/Mapping";
/// The node's mapping report (ROS 2 style name).
pub const MAPPING_ROS2: &str = "iom_viz/msg/Mapping";

/// Which ROS generation's JSON shapes a message uses. It only changes the header: ROS 1
/// has `seq` and `stamp{secs,nsecs}`, ROS 2 has no `seq` and `stamp{sec,nanosec}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Flavour {
    /// ROS 1 (`geometry_msgs/PoseStamped`, `secs/nsecs`, `seq`).
    #[default]
    Ros1,
    /// ROS 2 (`geometry_msgs/msg/PoseStamped`, `sec/nanosec`).
    Ros2,
}

/// The message kinds the node decodes or produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MsgKind {
    /// `geometry_msgs/PoseStamped`.
    PoseStamped,
    /// `sensor_msgs/JointState`.
    JointState,
    /// `std_msgs/Empty`.
    Empty,
    /// `iom_viz/Mapping`.
    Mapping,
}

impl MsgKind {
    /// The type name of this kind in a flavour.
    pub fn type_name(self, flavour: Flavour) -> &'static str {
        match (self, flavour) {
            (MsgKind::PoseStamped, Flavour::Ros1) => POSE_STAMPED_ROS1,
            (MsgKind::PoseStamped, Flavour::Ros2) => POSE_STAMPED_ROS2,
            (MsgKind::JointState, Flavour::Ros1) => JOINT_STATE_ROS1,
            (MsgKind::JointState, Flavour::Ros2) => JOINT_STATE_ROS2,
            (MsgKind::Empty, Flavour::Ros1) => EMPTY_ROS1,
            (MsgKind::Empty, Flavour::Ros2) => EMPTY_ROS2,
            (MsgKind::Mapping, Flavour::Ros1) => MAPPING_ROS1,
            (MsgKind::Mapping, Flavour::Ros2) => MAPPING_ROS2,
        }
    }
}

/// The kind and flavour of a type name, `None` for a type the node does not know.
pub fn parse_type(name: &str) -> Option<(MsgKind, Flavour)> {
    Some(match name {
        POSE_STAMPED_ROS1 => (MsgKind::PoseStamped, Flavour::Ros1),
        POSE_STAMPED_ROS2 => (MsgKind::PoseStamped, Flavour::Ros2),
        JOINT_STATE_ROS1 => (MsgKind::JointState, Flavour::Ros1),
        JOINT_STATE_ROS2 => (MsgKind::JointState, Flavour::Ros2),
        EMPTY_ROS1 => (MsgKind::Empty, Flavour::Ros1),
        EMPTY_ROS2 => (MsgKind::Empty, Flavour::Ros2),
        MAPPING_ROS1 => (MsgKind::Mapping, Flavour::Ros1),
        MAPPING_ROS2 => (MsgKind::Mapping, Flavour::Ros2),
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names() {
        for k in [
            MsgKind::PoseStamped,
            MsgKind::JointState,
            MsgKind::Empty,
            MsgKind::Mapping,
        ] {
            for f in [Flavour::Ros1, Flavour::Ros2] {
                assert_eq!(parse_type(k.type_name(f)), Some((k, f)));
            }
        }
        assert_eq!(parse_type("geometry_msgs/Pose"), None);
    }
}
