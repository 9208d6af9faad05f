//! The node's well-known names: where it listens by default and the topics it owns.
//!
//! One place for the defaults that the server, the node, the clients and the command
//! line share. Pure constants; compiled without features.

/// The rosbridge port (rosbridge_server's default too).
pub const DEFAULT_PORT: u16 = 9090;

/// The default listening address: loopback, [`DEFAULT_PORT`].
pub const DEFAULT_BIND: &str = "127.0.0.1:9090";

/// The websocket URL of a node at [`DEFAULT_BIND`].
pub const DEFAULT_WS_URL: &str = "ws://127.0.0.1:9090";

/// The node's default topic names (each configurable, see `net::node::Topics`).
pub mod topics {
    /// In: the master's pose (`geometry_msgs/PoseStamped`).
    pub const MASTER_POSE: &str = "/iom/master_pose";
    /// In: a real slave's joints (`sensor_msgs/JointState`).
    pub const SLAVE_JOINT_STATES: &str = "/iom/slave_joint_states";
    /// In: re-clutch (`std_msgs/Empty`).
    pub const RECLUTCH: &str = "/iom/reclutch";
    /// In: take the master input over (`std_msgs/Empty`): only an authenticated client of
    /// a server with a token may.
    pub const TAKE_MASTER: &str = "/iom/take_master";
    /// Out: R_sd and p_sd (`geometry_msgs/PoseStamped`).
    pub const SLAVE_POSE_DESIRED: &str = "/iom/slave_pose_desired";
    /// Out: the slave's pose (`geometry_msgs/PoseStamped`).
    pub const SLAVE_POSE: &str = "/iom/slave_pose";
    /// Out: the mapping report (`iom_viz/Mapping`).
    pub const MAPPING: &str = "/iom/mapping";
    /// Out, from the app: the app's own R_sd and p_sd (`geometry_msgs/PoseStamped`),
    /// which its network client publishes by default; a topic of its own, apart from the
    /// node's [`SLAVE_POSE_DESIRED`].
    pub const APP_SLAVE_POSE_DESIRED: &str = "/iom/app/slave_pose_desired";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_agree() {
        let bind: std::net::SocketAddr = DEFAULT_BIND.parse().unwrap();
        assert!(bind.ip().is_loopback());
        assert_eq!(bind.port(), DEFAULT_PORT);
        assert_eq!(DEFAULT_WS_URL, format!("ws://{DEFAULT_BIND}"));
    }
}
