//! `iom-viz replay` on ROS 2 bags written by other people's code (rosbags,
//! mcap-ros2-support: tests/py/ros2_bags.py), as a user runs it: the master topic is
//! chosen or the topics are listed, every storage gives the same lines, the header stamps
//! come through.
#![cfg(all(feature = "cli", feature = "recordings"))]

#[path = "py_support/mod.rs"]
mod py_support;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_iom-viz");

/// tests/py/ros2_bags.py's bags in a fresh folder and what it prints (`None`: skipped).
fn bags() -> Option<(PathBuf, serde_json::Value)> {
    let dir = std::env::temp_dir().join(format!("iom-viz-cli-replay-{}", std::process::id()));
    py_support::ros2_bags(&dir).map(|expected| (dir, expected))
}

fn replay(input: &Path, extra: &[&str], out: &Path) -> Output {
    Command::new(BIN)
        .arg("replay")
        .arg(input)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn bags_replay_from_every_storage_with_their_stamps() {
    let Some((dir, expected)) = bags() else {
        return;
    };
    let stamps: Vec<i64> = expected["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["topic"] == "/master/pose")
        .map(|m| m["stamp_ns"].as_i64().unwrap())
        .collect();
    assert!(stamps.len() >= 3);

    // Three pose topics: the user is asked to choose, with the listing.
    let r = replay(&dir.join("bag_db3"), &[], &dir.join("x.jsonl"));
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("several pose topics"), "{err}");
    for t in [
        "/master/pose (geometry_msgs/msg/PoseStamped",
        "/master/tf",
        "/chatter",
    ] {
        assert!(err.contains(t), "{t} not listed in {err}");
    }
    // A topic of the wrong type is refused by name.
    let r = replay(
        &dir.join("bag_db3"),
        &["--topic", "/chatter"],
        &dir.join("x.jsonl"),
    );
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("std_msgs/msg/String"));

    let mut outputs = Vec::new();
    for input in ["bag_db3", "bag_mcap", "ros2.mcap", "bag_mcap/metadata.yaml"] {
        let out = dir.join(format!("{}.jsonl", input.replace('/', "_")));
        let r = replay(&dir.join(input), &["--topic", "/master/pose"], &out);
        assert!(
            r.status.success(),
            "{input}: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        let text = std::fs::read_to_string(&out).unwrap();
        let got: Vec<i64> = text
            .lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                assert_eq!(v["method"], "iom");
                v["stamp_ns"].as_i64().unwrap()
            })
            .collect();
        assert_eq!(got, stamps, "{input}");
        outputs.push(text);
    }
    // The same samples through the same engine: the same lines, whatever the storage
    // (log times aside, which are the bag's and equal here).
    assert!(outputs.windows(2).all(|w| w[0] == w[1]));
    // A TransformStamped topic works as the master too, through two lanes to CSV.
    let csv = dir.join("tf.csv");
    let r = replay(
        &dir.join("bag_mcap"),
        &[
            "--topic",
            "/master/tf",
            "--method",
            "iom",
            "--method",
            "epdm-x",
        ],
        &csv,
    );
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let n_tf = expected["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["topic"] == "/master/tf")
        .count();
    assert_eq!(
        std::fs::read_to_string(&csv).unwrap().lines().count(),
        1 + 2 * n_tf
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_missing_or_foreign_input_is_named_in_the_error() {
    let dir = std::env::temp_dir().join(format!("iom-viz-cli-replay-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"not an mcap file at all").unwrap();
    for input in [dir.join("nothing-here.mcap"), junk.clone(), dir.clone()] {
        let r = replay(&input, &[], &dir.join("o.jsonl"));
        assert!(!r.status.success());
        let err = String::from_utf8_lossy(&r.stderr);
        let name = input.file_name().unwrap().to_string_lossy();
        assert!(err.contains(&*name), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let r = replay(&junk, &[], &dir.join("o.txt"));
    assert!(!r.status.success());
    let _ = std::fs::remove_dir_all(&dir);
}
