//! ROS 2 bags written by independent writers (rosbags' rosbag2 writer in MCAP and sqlite3
//! storage, mcap-ros2-support's MCAP writer with its own CDR encoder, the mcap package's
//! writer) read back through `formats::ros2`: topics, types and counts, every decoded
//! sample bit-equal to the values the script wrote, header stamps and log times, unknown
//! topics skipped, wrong and ambiguous types refused, and truncated copies read to their
//! readable prefix and one error naming the file and where it stopped.
//!
//! `tests/py/ros2_bags.py` writes the bags; it needs rosbags and mcap-ros2-support.
//! `.ci/test.sh` installs them into a venv and sets IOM_VIZ_PYTHON and
//! IOM_VIZ_REQUIRE_PY_RECORDINGS=1; elsewhere the tests are skipped (with a message) when
//! the interpreter lacks them.
#![cfg(feature = "recordings")]

#[path = "py_support/mod.rs"]
mod py_support;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use iom_viz::formats::ros2::{BagError, Ros2Bag, TopicInfo, decode_cdr};
use iom_viz::recording::{Event, Item, JointSample, MasterPose};
use serde_json::Value;

const POSE_TOPICS: [&str; 3] = ["/master/pose", "/master/tf", "/master/pose_cov"];
const JOINTS: &str = "/slave/joint_states";

/// The bags and the script's expectations, written once per test process.
struct Fixture {
    dir: PathBuf,
    expected: Value,
}

fn fixture() -> Option<&'static Fixture> {
    static FIX: OnceLock<Option<Fixture>> = OnceLock::new();
    FIX.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("recording_ros2_{}", std::process::id()));
        let expected = py_support::ros2_bags(&dir)?;
        Some(Fixture { dir, expected })
    })
    .as_ref()
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|b| f64::from_bits(b.as_u64().unwrap()))
        .collect()
}

/// The item the script wrote for one row, or `None` for a type the reader skips.
fn expected_item(row: &Value) -> Option<Item> {
    let log_time_ns = row["log_time"].as_u64().unwrap();
    let stamp_ns = row["stamp_ns"].as_i64();
    let event = match row["type"].as_str().unwrap() {
        "sensor_msgs/msg/JointState" => Event::Joints(JointSample {
            stamp_ns: stamp_ns.unwrap(),
            name: row["name"]
                .as_array()
                .unwrap()
                .iter()
                .map(|n| n.as_str().unwrap().to_owned())
                .collect(),
            position: f64s(&row["position"]),
        }),
        "std_msgs/msg/String" => return None,
        _ => Event::Master(MasterPose {
            stamp_ns: stamp_ns.unwrap(),
            p: f64s(&row["p"]).try_into().unwrap(),
            r_wxyz: f64s(&row["r_wxyz"]).try_into().unwrap(),
        }),
    };
    Some(Item { log_time_ns, event })
}

/// The expected stream of `messages(master, joints)`.
fn expected_stream(fix: &Fixture, master: &str, joints: Option<&str>) -> Vec<Item> {
    fix.expected["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| {
            let t = r["topic"].as_str().unwrap();
            t == master || Some(t) == joints
        })
        .map(|r| expected_item(r).unwrap())
        .collect()
}

/// Items equal with every float compared by its bits.
fn assert_bits_eq(got: &Item, want: &Item, what: &str) {
    assert_eq!(got.log_time_ns, want.log_time_ns, "{what}: log time");
    match (&got.event, &want.event) {
        (Event::Master(g), Event::Master(w)) => {
            assert_eq!(g.stamp_ns, w.stamp_ns, "{what}: stamp");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&g.p), bits(&w.p), "{what}: p");
            assert_eq!(bits(&g.r_wxyz), bits(&w.r_wxyz), "{what}: r");
        }
        (Event::Joints(g), Event::Joints(w)) => {
            assert_eq!(g.stamp_ns, w.stamp_ns, "{what}: stamp");
            assert_eq!(g.name, w.name, "{what}: names");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&g.position), bits(&w.position), "{what}: positions");
        }
        (g, w) => panic!("{what}: got {g:?}, want {w:?}"),
    }
}

fn expected_topics(fix: &Fixture) -> Vec<TopicInfo> {
    fix.expected["topics"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| TopicInfo {
            name: t["name"].as_str().unwrap().into(),
            type_name: t["type"].as_str().unwrap().into(),
            count: t["count"].as_u64(),
        })
        .collect()
}

fn sorted(mut t: Vec<TopicInfo>) -> Vec<TopicInfo> {
    t.sort_by(|a, b| a.name.cmp(&b.name));
    t
}

/// Every pose topic as master, with and without the joints: the full decoded streams.
fn check_all_streams(fix: &Fixture, bag: &Ros2Bag) {
    let what = bag.path().display().to_string();
    for master in POSE_TOPICS {
        for joints in [Some(JOINTS), None] {
            let got: Vec<Item> = bag
                .messages(master, joints)
                .unwrap_or_else(|e| panic!("{what}: {e}"))
                .collect::<Result<_, _>>()
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            let want = expected_stream(fix, master, joints);
            assert_eq!(got.len(), want.len(), "{what} {master} {joints:?}");
            assert!(want.len() >= 5, "the fixture has samples on {master}");
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert_bits_eq(g, w, &format!("{what} {master} #{i}"));
            }
        }
    }
}

/// The topics with counts, and every stream.
fn check_bag(fix: &Fixture, path: &Path, counts: bool) {
    let bag = Ros2Bag::open(path).unwrap_or_else(|e| panic!("{e}"));
    let mut want = expected_topics(fix);
    if !counts {
        for t in &mut want {
            t.count = None;
        }
    }
    assert_eq!(
        sorted(bag.topics().to_vec()),
        sorted(want),
        "{}",
        path.display()
    );
    check_all_streams(fix, &bag);
}

fn only_file(dir: &Path, ext: &str) -> PathBuf {
    let files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    files.into_iter().next().unwrap()
}

#[test]
fn rosbags_mcap_storage_directory_and_file() {
    let Some(fix) = fixture() else { return };
    let dir = fix.dir.join("bag_mcap");
    check_bag(fix, &dir, true);
    check_bag(fix, &dir.join("metadata.yaml"), true);
    // rosbags writes a summary with statistics: the file form has the counts too.
    check_bag(fix, &only_file(&dir, "mcap"), true);
}

#[test]
fn rosbags_sqlite3_storage_directory_and_file() {
    let Some(fix) = fixture() else { return };
    let dir = fix.dir.join("bag_db3");
    check_bag(fix, &dir, true);
    check_bag(fix, &only_file(&dir, "db3"), true);
}

#[test]
fn mcap_ros2_writer_file_with_zstd_chunks() {
    let Some(fix) = fixture() else { return };
    let path = fix.dir.join("ros2.mcap");
    let bytes = std::fs::read(&path).unwrap();
    let chunks = bytes.windows(4).filter(|w| *w == b"zstd").count();
    assert!(chunks >= 3, "several zstd chunks expected, found {chunks}");
    check_bag(fix, &path, true);
    assert!(iom_viz::formats::ros2::is_ros2_mcap(&path).unwrap());
    let db3 = only_file(&fix.dir.join("bag_db3"), "db3");
    assert!(!iom_viz::formats::ros2::is_ros2_mcap(&db3).unwrap());
    assert!(
        iom_viz::formats::ros2::is_ros2_mcap(&only_file(&fix.dir.join("bag_mcap"), "mcap"))
            .unwrap()
    );
}

#[test]
fn split_bag_reads_its_files_in_order() {
    let Some(fix) = fixture() else { return };
    check_bag(fix, &fix.dir.join("bag_split"), true);
}

#[test]
fn big_endian_cdr_from_rosbags() {
    let Some(fix) = fixture() else { return };
    let rows = fix.expected["messages"].as_array().unwrap();
    let be = fix.expected["big_endian"].as_array().unwrap();
    assert_eq!(be.len(), 5);
    for m in be {
        let hex = m["hex"].as_str().unwrap();
        let data: Vec<u8> = (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect();
        assert_eq!(&data[..2], &[0, 0], "CDR_BE encapsulation");
        let ty = m["type"].as_str().unwrap();
        let got = decode_cdr(ty, &data).unwrap();
        let row = &rows[m["index"].as_u64().unwrap() as usize];
        match expected_item(row) {
            Some(want) => {
                let got = Item {
                    log_time_ns: want.log_time_ns,
                    event: got.expect("a supported type"),
                };
                assert_bits_eq(&got, &want, ty);
            }
            None => assert_eq!(got, None, "{ty} is not decoded"),
        }
    }
}

#[test]
fn unknown_wrong_and_ambiguous_topics() {
    let Some(fix) = fixture() else { return };
    for path in [
        fix.dir.join("bag_mcap"),
        fix.dir.join("bag_db3"),
        fix.dir.join("ros2.mcap"),
    ] {
        let bag = Ros2Bag::open(&path).unwrap();
        let shown = path.display().to_string();
        let e = bag.messages("/chatter", None).err().unwrap();
        assert!(matches!(e, BagError::WrongType { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("std_msgs/msg/String") && msg.contains(&shown),
            "{msg}"
        );
        let e = bag.messages(JOINTS, None).err().unwrap();
        assert!(e.to_string().contains("sensor_msgs/msg/JointState"), "{e}");
        let e = bag
            .messages("/master/pose", Some("/master/tf"))
            .err()
            .unwrap();
        assert!(e.to_string().contains("TransformStamped"), "{e}");
        let e = bag.messages("/nope", None).err().unwrap();
        assert!(matches!(e, BagError::NoSuchTopic { .. }), "{e}");
        assert!(
            e.to_string()
                .contains("/master/pose (geometry_msgs/msg/PoseStamped)"),
            "{e}"
        );
    }
    let path = fix.dir.join("ambiguous.mcap");
    let bag = Ros2Bag::open(&path).unwrap();
    assert_eq!(bag.topics().len(), 2);
    let e = bag.messages("/master/pose", None).err().unwrap();
    assert!(matches!(e, BagError::AmbiguousType { .. }), "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("PoseStamped") && msg.contains("JointState") && msg.contains("ambiguous"),
        "{msg}"
    );
}

/// A copy of a bag directory with `metadata.yaml` edited, or a file removed.
fn edited_copy(fix: &Fixture, name: &str, edit: impl Fn(&str) -> String, drop: bool) -> PathBuf {
    let src = fix.dir.join("bag_mcap");
    let dst = fix.dir.join(name);
    let _ = std::fs::remove_dir_all(&dst);
    std::fs::create_dir(&dst).unwrap();
    for e in std::fs::read_dir(&src).unwrap() {
        let p = e.unwrap().path();
        let file = p.file_name().unwrap();
        if file == "metadata.yaml" {
            let text = std::fs::read_to_string(&p).unwrap();
            std::fs::write(dst.join(file), edit(&text)).unwrap();
        } else if !drop {
            std::fs::copy(&p, dst.join(file)).unwrap();
        }
    }
    dst
}

#[test]
fn bad_directories_and_files_are_clear_errors() {
    let Some(fix) = fixture() else { return };
    let keep = |t: &str| t.to_owned();
    let dir = edited_copy(fix, "missing_file", keep, true);
    let e = Ros2Bag::open(&dir).unwrap_err();
    assert!(matches!(e, BagError::MissingFile { .. }), "{e}");
    assert!(e.to_string().contains("bag_mcap.mcap") && e.to_string().contains("metadata.yaml"));

    let dir = edited_copy(
        fix,
        "other_storage",
        |t| t.replace("storage_identifier: mcap", "storage_identifier: rosbag_v2"),
        false,
    );
    let e = Ros2Bag::open(&dir).unwrap_err();
    assert!(
        matches!(e, BagError::Unsupported { .. }) && e.to_string().contains("rosbag_v2"),
        "{e}"
    );

    let dir = edited_copy(
        fix,
        "compressed",
        |t| {
            t.replace("compression_mode: ''", "compression_mode: FILE")
                .replace("compression_format: ''", "compression_format: zstd")
        },
        false,
    );
    let e = Ros2Bag::open(&dir).unwrap_err();
    assert!(e.to_string().contains("compression_mode `FILE`"), "{e}");

    let dir = edited_copy(
        fix,
        "bad_yaml",
        |t| t.replace("relative_file_paths:", "relative_file_paths: [unclosed"),
        false,
    );
    let e = Ros2Bag::open(&dir).unwrap_err();
    assert!(
        matches!(e, BagError::Metadata { .. }) && e.to_string().contains("metadata.yaml"),
        "{e}"
    );

    let dir = fix.dir.join("no_metadata");
    std::fs::create_dir_all(&dir).unwrap();
    let e = Ros2Bag::open(&dir).unwrap_err();
    assert!(e.to_string().contains("without metadata.yaml"), "{e}");

    let junk = fix.dir.join("junk.db3");
    std::fs::write(&junk, b"not a bag at all, just text").unwrap();
    let e = Ros2Bag::open(&junk).unwrap_err();
    assert!(
        matches!(e, BagError::NotABag { .. }) && e.to_string().contains("junk.db3"),
        "{e}"
    );
    assert!(!iom_viz::formats::ros2::is_ros2_mcap(&junk).unwrap());

    let empty = fix.dir.join("empty.db3");
    let _ = std::fs::remove_file(&empty);
    rusqlite::Connection::open(&empty)
        .unwrap()
        .execute_batch("CREATE TABLE other(x INTEGER)")
        .unwrap();
    let e = Ros2Bag::open(&empty).unwrap_err();
    assert!(e.to_string().contains("`topics` table"), "{e}");

    let e = Ros2Bag::open(&fix.dir.join("does_not_exist.mcap")).unwrap_err();
    assert!(matches!(e, BagError::Io { .. }), "{e}");
}

/// Cuts of `path` at several offsets (mid-record ones among them): each opens with a typed
/// error, or reads the expected stream's prefix and then either ends (the cut took nothing
/// the stream needs) or gives one error naming the file and where it stopped.
fn check_truncations(fix: &Fixture, path: &Path, ext: &str) {
    let bytes = std::fs::read(path).unwrap();
    let n = bytes.len();
    let want = expected_stream(fix, "/master/pose", Some(JOINTS));
    let mut cuts = vec![
        0,
        7,
        8,
        20,
        100,
        333,
        n / 5,
        n / 3 + 1,
        n / 2,
        n / 2 + 17,
        2 * n / 3 + 5,
        n * 9 / 10,
    ];
    cuts.extend([n - 100, n - 30, n - 9, n - 8, n - 1]);
    let mut stopped = 0;
    for cut in cuts {
        let cut_path = fix.dir.join(format!(
            "cut_{cut}_{}.{ext}",
            path.file_stem().unwrap().to_string_lossy()
        ));
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let shown = cut_path.display().to_string();
        let bag = match Ros2Bag::open(&cut_path) {
            Ok(b) => b,
            Err(e) => {
                assert!(e.to_string().contains(&shown), "{e}");
                continue;
            }
        };
        let stream = match bag.messages("/master/pose", Some(JOINTS)) {
            Ok(s) => s,
            Err(e) => {
                // Truncated before the channel records: the topic is unknown.
                assert!(matches!(e, BagError::NoSuchTopic { .. }), "{e}");
                continue;
            }
        };
        let mut got = 0;
        let mut err = None;
        for r in stream {
            assert!(err.is_none(), "{shown}: an item after the error");
            match r {
                Ok(item) => {
                    assert!(got < want.len(), "{shown}: more items than written");
                    assert_bits_eq(&item, &want[got], &format!("{shown} #{got}"));
                    got += 1;
                }
                Err(e) => err = Some(e),
            }
        }
        match err {
            Some(e) => {
                stopped += 1;
                let msg = e.to_string();
                assert!(msg.contains(&shown), "{msg}");
                assert!(msg.contains("byte") || msg.contains("message"), "{msg}");
                eprintln!("cut at {cut}/{n}: {got} items, then: {msg}");
            }
            None => assert_eq!(got, want.len(), "{shown}: ended early without an error"),
        }
    }
    assert!(
        stopped >= 3,
        "{}: only {stopped} cuts gave the error",
        path.display()
    );
}

#[test]
fn truncated_unchunked_mcap() {
    let Some(fix) = fixture() else { return };
    check_truncations(fix, &only_file(&fix.dir.join("bag_mcap"), "mcap"), "mcap");
}

#[test]
fn truncated_chunked_mcap() {
    let Some(fix) = fixture() else { return };
    check_truncations(fix, &fix.dir.join("ros2.mcap"), "mcap");
}

/// SQLite reads the missing part of a truncated file as zeros and makes up rows from it
/// (a cut 8 bytes short gave a message at log time 0), and a file offset says nothing about
/// which messages come before it: every cut is refused at open, naming the file and both
/// sizes.
#[test]
fn truncated_db3_is_refused() {
    let Some(fix) = fixture() else { return };
    let path = only_file(&fix.dir.join("bag_db3"), "db3");
    let bytes = std::fs::read(&path).unwrap();
    let n = bytes.len();
    for cut in [
        0,
        15,
        16,
        99,
        100,
        4096,
        n / 2,
        n - 4096,
        n - 100,
        n - 8,
        n - 1,
    ] {
        let cut_path = fix.dir.join(format!("cut_{cut}.db3"));
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let e = Ros2Bag::open(&cut_path).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(&cut_path.display().to_string()), "{msg}");
        if cut >= 100 {
            assert!(matches!(e, BagError::Malformed { .. }), "{msg}");
            assert!(
                msg.contains(&format!("byte {cut}")) && msg.contains(&n.to_string()),
                "{msg}"
            );
        }
    }
}

/// An MCAP of rosbags' big-endian PoseStamped: two good messages, one cut short, one good;
/// and a JSON channel on the joints topic.
fn write_with_bad_message(fix: &Fixture, path: &Path) {
    let be = &fix.expected["big_endian"].as_array().unwrap()[0];
    assert_eq!(be["type"], "geometry_msgs/msg/PoseStamped");
    let hex = be["hex"].as_str().unwrap();
    let good: Vec<u8> = (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect();
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .create(file)
        .unwrap();
    let none = std::collections::BTreeMap::new();
    let pose = w
        .add_schema("geometry_msgs/msg/PoseStamped", "ros2msg", b"")
        .unwrap();
    let pose = w.add_channel(pose, "/master/pose", "cdr", &none).unwrap();
    let joints = w
        .add_schema("sensor_msgs/msg/JointState", "jsonschema", b"{}")
        .unwrap();
    let joints = w.add_channel(joints, JOINTS, "json", &none).unwrap();
    let msgs: [(u16, &[u8]); 5] = [
        (pose, &good),
        (pose, &good),
        (pose, &good[..good.len() - 3]),
        (pose, &good),
        (joints, b"{}"),
    ];
    for (i, (channel_id, data)) in msgs.into_iter().enumerate() {
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: i as u32,
            log_time: 100 + i as u64,
            publish_time: 100 + i as u64,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_bad_message_ends_the_stream_with_its_place() {
    let Some(fix) = fixture() else { return };
    let path = fix.dir.join("bad_message.mcap");
    write_with_bad_message(fix, &path);
    let bag = Ros2Bag::open(&path).unwrap();
    let got: Vec<_> = bag.messages("/master/pose", None).unwrap().collect();
    assert_eq!(got.len(), 3, "{got:?}");
    assert!(got[0].is_ok() && got[1].is_ok());
    let e = got[2].as_ref().unwrap_err();
    assert!(matches!(e, BagError::Decode { record: 3, .. }), "{e}");
    let msg = e.to_string();
    for part in [
        path.display().to_string().as_str(),
        "message 3",
        "/master/pose",
        "log time 102",
        "pose.orientation.w",
    ] {
        assert!(msg.contains(part), "{part:?} not in {msg}");
    }
    let e = bag.messages("/nope", Some(JOINTS)).err().unwrap();
    assert!(matches!(e, BagError::NoSuchTopic { .. }), "{e}");
}

#[test]
fn a_non_cdr_channel_is_refused_by_name() {
    let Some(fix) = fixture() else { return };
    // An MCAP of ours (JSON messages) read as a ROS 2 bag.
    let json = fix.dir.join("only_json.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&json).unwrap());
    let mut w = mcap::WriteOptions::new().create(file).unwrap();
    let none = std::collections::BTreeMap::new();
    let s = w
        .add_schema("geometry_msgs/msg/PoseStamped", "jsonschema", b"{}")
        .unwrap();
    let c = w.add_channel(s, "/master/pose", "json", &none).unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: c,
        sequence: 0,
        log_time: 5,
        publish_time: 5,
    };
    w.write_to_known_channel(&header, b"{}").unwrap();
    w.finish().unwrap();
    assert!(!iom_viz::formats::ros2::is_ros2_mcap(&json).unwrap());
    let bag = Ros2Bag::open(&json).unwrap();
    let got: Vec<_> = bag.messages("/master/pose", None).unwrap().collect();
    assert_eq!(got.len(), 1);
    let msg = got[0].as_ref().unwrap_err().to_string();
    assert!(
        msg.contains("message encoding `json`") && msg.contains("only_json.mcap"),
        "{msg}"
    );
}
