//! File formats of recordings: a shell around the pure [`crate::recording`] model.
//!
//! - [`mcap_native`]: our own MCAP recordings (JSON messages with a `jsonschema` schema per
//!   type, Foxglove's `FrameTransforms` / `PosesInFrame` beside the node's topics,
//!   zstd chunks, the tuning in metadata records), written and read.
//! - [`ros2`]: ROS 2 bags in: rosbag2 MCAP (`ros2msg` schemas, CDR messages), sqlite3
//!   storage (`.db3`), and rosbag2 directories (`metadata.yaml` + files); in the browser
//!   rosbag2 MCAP files from their bytes.
//! - [`input`]: opens any of them by looking at what the path is.
//! - [`output`]: replay rows as JSON Lines or CSV for scripts.
//!
//! Our MCAP and rosbag2's MCAP need the `mcap-native` feature and build for wasm32 (the web
//! app opens and records ours, and opens rosbag2's); the rest is native only (the
//! `recordings` feature).

#[cfg(native_recordings)]
pub mod input;
pub mod mcap_native;
#[cfg(native_recordings)]
pub mod output;
#[cfg(all(native_net, native_recordings))]
pub mod recorder;
pub mod ros2;

/// Wall-clock time, ns since the Unix epoch: the log time of what is recorded.
#[cfg(all(native_recordings, any(native_net, feature = "ws-client")))]
pub(crate) fn wall_clock_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos().min(u128::from(u64::MAX)) as u64)
}
