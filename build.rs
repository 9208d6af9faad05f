//! Names the cfg combinations that repeat across the crate (see `cfg_aliases`).

fn main() {
    cfg_aliases::cfg_aliases! {
        // The tokio + tokio-tungstenite node: the `net` feature on a native target.
        native_net: { all(feature = "net", not(target_arch = "wasm32")) },
        // Every recording format (ROS 2 bags, the C zstd): the `recordings` feature natively.
        native_recordings: { all(feature = "recordings", not(target_arch = "wasm32")) },
    }
}
