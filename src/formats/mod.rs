//! File formats of recordings: a shell around the pure [`crate::recording`] model.
//!
//! - [`mcap_native`]: our own MCAP recordings (JSON messages with a `jsonschema` schema per
//!   type, Foxglove's `FrameTransforms` / `PosesInFrame` beside the node's topics,
//!   zstd chunks, the tuning in metadata records), written and read.
//! - [`ros2`]: ROS 2 bags in: rosbag2 MCAP (`ros2msg` schemas, CDR messages), sqlite3
//!   storage (`.db3`), and rosbag2 directories (`metadata.yaml` + files).
//! - [`input`]: opens any of them by looking at what the path is.
//! - [`output`]: replay rows as JSON Lines or CSV for scripts.
//!
//! Native only (the `recordings` feature).

pub mod input;
pub mod mcap_native;
pub mod output;
#[cfg(native_net)]
pub mod recorder;
pub mod ros2;
