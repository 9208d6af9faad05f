//! Fuzzing of the ROS 2 bag reader: `decode_cdr` on mutated real CDR messages (bit flips,
//! byte edits, truncations, huge string and sequence lengths, a message decoded as another
//! type), and `Ros2Bag::open` + `messages` on mutated bag files (an unchunked MCAP, a
//! zstd-chunked MCAP and a `.db3`, written here around the same messages).
//!
//! Invariants: no panic; every rejection is a typed error with a message (a bag error names
//! the file); a stream has at most one error and it is the last item; and nothing is made
//! up: every float decoded is the bytes of a double found in the input (so a NaN comes out
//! only where the input holds a NaN), and every joint name is a substring of it.
//!
//! The corpus is real: CDR messages that rosbags (ROS 2 Humble typestore) serialised for
//! `tests/py/ros2_bags.py`'s bags, little endian (CDR_LE) and big endian (CDR_BE).
//! `FUZZ_CASES` overrides the 10 000 CDR cases (the bag cases are a twentieth of it).
#![cfg(feature = "recordings")]

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

use iom_viz::formats::ros2::{Ros2Bag, decode_cdr};
use iom_viz::recording::{Event, Item};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

const CORPUS: &[(&str, &str)] = &[
    (
        "geometry_msgs/msg/PoseStamped",
        concat!(
            "00010000f3f25365b935973b010000000000000000000000000000000000000000000000182d4454",
            "fb2109400000000000000000e0e618dc0ccfc2bf97201f13d082d73fbde8e6178463ed3f",
        ),
    ),
    (
        "geometry_msgs/msg/PoseStamped",
        concat!(
            "00010000f4f25365ab45260a0c0000006d61737465725f6261736500c802b94f457e0740915bafc3",
            "7a141fc0e37dd46b4247c23f658fafc813f9d03f4c8aa89eed0ee13f36b56862bc8bc6bf13bb3411",
            "9715e93f",
        ),
    ),
    (
        "geometry_msgs/msg/TransformStamped",
        concat!(
            "00010000f4f25365a23767000c0000006d61737465725f62617365000b0000007374796c75735f74",
            "6970000021403cc28720ee3fef66ce7914aed7bf182d4454fb21f93f4dd89881d70ad03f6f6c7918",
            "eae1bdbfa2bd69d224a5ba3fc4296a2a4c92ee3f",
        ),
    ),
    (
        "geometry_msgs/msg/TransformStamped",
        concat!(
            "00010000f4f2536529f9870c01000000000000000b0000007374796c75735f7469700000e02afaf6",
            "78870140075a3d04ae4720c032bb9e3ad07bc13f8b17034bf041b83f0cbd7e3e8a01e23ffafde6b8",
            "80f4d2bf0aaeab17b182e83f",
        ),
    ),
    (
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        concat!(
            "00010000f4f25365ac518d000100000000000000560d9ca8aebff13f3186bb7814aee7bf65732d38",
            "52c1f03f1cf56c5a0995d73f582d9370f024b3bff04a591a7381d4bfaf60c08fb4d2eb3ffa7e6abc",
            "7493683ffa7e6abc7493783f3cdf4f8d976e823ffa7e6abc7493883fb81e85eb51b88e3f3cdf4f8d",
            "976e923f1b2fdd240681953ffa7e6abc7493983fdacef753e3a59b3fb81e85eb51b89e3f4c378941",
            "60e5a03f3cdf4f8d976ea23f2c8716d9cef7a33f1b2fdd240681a53f0ad7a3703d0aa73ffa7e6abc",
            "7493a83fea263108ac1caa3fdacef753e3a5ab3fc876be9f1a2fad3fb81e85eb51b8ae3f54e3a59b",
            "c420b03f4c37894160e5b03f448b6ce7fba9b13f3cdf4f8d976eb23f343333333333b33f2c8716d9",
            "cef7b33f23dbf97e6abcb43f1b2fdd240681b53f1383c0caa145b63f0ad7a3703d0ab73f022b8716",
            "d9ceb73ffa7e6abc7493b83ff2d24d621058b93fea263108ac1cba3fe27a14ae47e1ba3fdacef753",
            "e3a5bb3f",
        ),
    ),
    (
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        concat!(
            "00010000f4f25365a6b1260a0100000000000000384f573db64d0740ffa6c17e99991dc02b167dd2",
            "1426c33f9159c9ad4509d43fc15dea3b532ee03fb120821b602bca3f0f24980844e1e83f1b2fdd24",
            "0681953f1b2fdd240681a53f54e3a59bc420b03f1b2fdd240681b53fe17a14ae47e1ba3f54e3a59b",
            "c420c03f37894160e5d0c23f1b2fdd240681c53fffd478e92631c83fe17a14ae47e1ca3fc420b072",
            "6891cd3f54e3a59bc420d03f46b6f3fdd478d13f37894160e5d0d23f295c8fc2f528d43f1b2fdd24",
            "0681d53f0d022b8716d9d63fffd478e92631d83fefa7c64b3789d93fe17a14ae47e1da3fd34d6210",
            "5839dc3fc420b0726891dd3fb6f3fdd478e9de3f54e3a59bc420e03fcdcccccccccce03f46b6f3fd",
            "d478e13fbe9f1a2fdd24e23f37894160e5d0e23fb0726891ed7ce33f295c8fc2f528e43fa245b6f3",
            "fdd4e43f1b2fdd240681e53f941804560e2de63f0d022b8716d9e63f86eb51b81e85e73fffd478e9",
            "2631e83f",
        ),
    ),
    (
        "sensor_msgs/msg/JointState",
        concat!(
            "00010000f4f253651f718d000c0000006d61737465725f6261736500020000000d00000073686f75",
            "6c6465725f70616e000000000e00000073686f756c6465725f6c696674000000020000005a41a517",
            "8d11e23fc542e0c781fcef3f0000000000000000",
        ),
    ),
    (
        "sensor_msgs/msg/JointState",
        concat!(
            "00010000f4f2536589a5b90c0c0000006d61737465725f6261736500040000000d00000073686f75",
            "6c6465725f70616e000000000e00000073686f756c6465725f6c69667400000006000000656c626f",
            "770000002200000077726973745f726f6c6c5f6a6f696e745f776974685f615f6c6f6e675f6e616d",
            "650000000400000000000000baec5d1351ccefbfb4f596175633e4bf9209e92f4bf0d33f0ff810ad",
            "32f9ee3f0000000000000000",
        ),
    ),
    ("std_msgs/msg/String", "000100000700000068656c6c6f2000"),
    (
        "std_msgs/msg/String",
        "000100001300000068656c6c6f2068656c6c6f2068656c6c6f2000",
    ),
    (
        "geometry_msgs/msg/PoseStamped",
        concat!(
            "000000006553f2f33b9735b9000000010000000000000000000000000000000000000000400921fb",
            "54442d180000000000000000bfc2cf0cdc18e6e03fd782d0131f20973fed638417e6e8bd",
        ),
    ),
    (
        "geometry_msgs/msg/TransformStamped",
        concat!(
            "000000006553f2f4006737a20000000c6d61737465725f62617365000000000b7374796c75735f74",
            "697000003fee2087c23c4021bfd7ae1479ce66ef3ff921fb54442d183fd00ad78198d84dbfbde1ea",
            "18796c6f3fbaa524d269bda23fee924c2a6a29c4",
        ),
    ),
    (
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        concat!(
            "000000006553f2f4008d51ac00000001000000003ff1bfaea89c0d56bfe7ae1478bb86313ff0c152",
            "382d73653fd795095a6cf51cbfb324f070932d58bfd481731a594af03febd2b48fc060af3f689374",
            "bc6a7efa3f789374bc6a7efa3f826e978d4fdf3c3f889374bc6a7efa3f8eb851eb851eb83f926e97",
            "8d4fdf3c3f95810624dd2f1b3f989374bc6a7efa3f9ba5e353f7ceda3f9eb851eb851eb83fa0e560",
            "4189374c3fa26e978d4fdf3c3fa3f7ced916872c3fa5810624dd2f1b3fa70a3d70a3d70a3fa89374",
            "bc6a7efa3faa1cac083126ea3faba5e353f7ceda3fad2f1a9fbe76c83faeb851eb851eb83fb020c4",
            "9ba5e3543fb0e5604189374c3fb1a9fbe76c8b443fb26e978d4fdf3c3fb33333333333343fb3f7ce",
            "d916872c3fb4bc6a7ef9db233fb5810624dd2f1b3fb645a1cac083133fb70a3d70a3d70a3fb7ced9",
            "16872b023fb89374bc6a7efa3fb95810624dd2f23fba1cac083126ea3fbae147ae147ae23fbba5e3",
            "53f7ceda",
        ),
    ),
    (
        "sensor_msgs/msg/JointState",
        concat!(
            "000000006553f2f4008d711f0000000c6d61737465725f6261736500000000020000000d73686f75",
            "6c6465725f70616e000000000000000e73686f756c6465725f6c696674000000000000023fe2118d",
            "17a5415a3feffc81c7e042c50000000000000000",
        ),
    ),
    ("std_msgs/msg/String", "000000000000000768656c6c6f2000"),
];

const TYPES: [&str; 5] = [
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/TransformStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "sensor_msgs/msg/JointState",
    "std_msgs/msg/String",
];

fn unhex(h: &str) -> Vec<u8> {
    (0..h.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&h[i..i + 2], 16).unwrap())
        .collect()
}

fn corpus() -> Vec<(&'static str, Vec<u8>)> {
    CORPUS.iter().map(|(t, h)| (*t, unhex(h))).collect()
}

fn cases() -> u32 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000)
}

/// One edit of a byte string.
#[derive(Debug, Clone)]
enum Mutation {
    /// Flip bit `bit` of the byte at (index mod len).
    Flip(usize, u8),
    /// Set the byte at (index mod len).
    Set(usize, u8),
    /// Keep the first (n mod (len + 1)) bytes.
    Truncate(usize),
    /// Write a u32 (in both byte orders by the flag) at a 4-aligned offset: huge lengths
    /// and counts where the message has them.
    Length(usize, u32, bool),
    /// Insert bytes at (index mod (len + 1)): shifts every later field.
    Insert(usize, Vec<u8>),
    /// Remove up to 8 bytes at (index mod len).
    Remove(usize, usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let len = prop_oneof![
        Just(u32::MAX),
        Just(0x7fff_ffff),
        Just(0x1000_0000),
        Just(0),
        Just(1),
        0u32..600,
        any::<u32>(),
    ];
    prop_oneof![
        3 => (any::<usize>(), 0u8..8).prop_map(|(i, b)| Mutation::Flip(i, b)),
        2 => (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Mutation::Set(i, b)),
        2 => any::<usize>().prop_map(Mutation::Truncate),
        3 => (any::<usize>(), len, any::<bool>()).prop_map(|(i, v, le)| Mutation::Length(i, v, le)),
        1 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..9))
            .prop_map(|(i, b)| Mutation::Insert(i, b)),
        1 => (any::<usize>(), 1usize..9).prop_map(|(i, n)| Mutation::Remove(i, n)),
    ]
}

fn apply(data: &mut Vec<u8>, m: &Mutation) {
    let n = data.len();
    match m {
        Mutation::Flip(i, b) if n > 0 => data[i % n] ^= 1 << b,
        Mutation::Set(i, v) if n > 0 => data[i % n] = *v,
        Mutation::Truncate(k) => data.truncate(k % (n + 1)),
        Mutation::Length(i, v, le) if n >= 4 => {
            let at = (i % (n / 4)) * 4;
            let b = if *le {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            };
            data[at..at + 4].copy_from_slice(&b);
        }
        Mutation::Insert(i, b) => {
            let at = i % (n + 1);
            data.splice(at..at, b.iter().copied());
        }
        Mutation::Remove(i, k) if n > 0 => {
            let at = i % n;
            data.drain(at..(at + k).min(n));
        }
        _ => {}
    }
}

/// Whether `v`'s 8 bytes, in either order, occur in `data`.
fn found(data: &[u8], v: f64) -> bool {
    let (le, be) = (v.to_le_bytes(), v.to_be_bytes());
    data.windows(8).any(|w| w == le || w == be)
}

/// The floats and names of an event all come from `data`.
fn check_from_input(data: &[u8], event: &Event) -> Result<(), TestCaseError> {
    let (floats, names): (Vec<f64>, &[String]) = match event {
        Event::Master(m) => (m.p.iter().chain(&m.r_wxyz).copied().collect(), &[]),
        Event::Joints(j) => (j.position.clone(), &j.name),
        Event::Clutch { .. } => return Err(TestCaseError::fail("a clutch from a bag")),
    };
    for v in floats {
        prop_assert!(
            found(data, v),
            "{v:e} ({:#x}) is not in the input",
            v.to_bits()
        );
    }
    for name in names {
        prop_assert!(
            name.is_empty() || data.windows(name.len()).any(|w| w == name.as_bytes()),
            "joint name {name:?} is not in the input"
        );
    }
    Ok(())
}

#[test]
fn fuzz_decode_cdr() {
    let corpus = corpus();
    let n = cases();
    let mut runner = TestRunner::new(Config {
        cases: n,
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = (
        0..corpus.len(),
        prop::option::weighted(0.2, 0..TYPES.len()),
        prop::collection::vec(mutation(), 0..5),
    );
    let counts = std::cell::Cell::new((0u64, 0u64, 0u64));
    runner
        .run(&strategy, |(pick, retype, muts)| {
            let (orig_type, orig) = &corpus[pick];
            let ty = retype.map_or(*orig_type, |k| TYPES[k]);
            let mut data = orig.clone();
            for m in &muts {
                apply(&mut data, m);
            }
            let (mut ok, mut err, mut none) = counts.get();
            match decode_cdr(ty, &data) {
                Ok(Some(event)) => {
                    ok += 1;
                    check_from_input(&data, &event)?;
                    if muts.is_empty() && retype.is_none() {
                        // An unmutated message of its own type decodes; a finite one
                        // stays finite.
                        if let Event::Master(m) = &event {
                            prop_assert!(m.p.iter().chain(&m.r_wxyz).all(|x| x.is_finite()));
                        }
                    }
                }
                Ok(None) => {
                    none += 1;
                    prop_assert_eq!(ty, "std_msgs/msg/String");
                }
                Err(e) => {
                    err += 1;
                    prop_assert!(!e.to_string().is_empty());
                    prop_assert!(
                        !(muts.is_empty() && retype.is_none()),
                        "an unmutated message failed: {e}"
                    );
                }
            }
            counts.set((ok, err, none));
            Ok(())
        })
        .unwrap();
    let (ok, err, none) = counts.get();
    eprintln!("fuzz cdr: {n} cases, {err} rejected, {ok} accepted, {none} unsupported type");
    assert!(
        ok > u64::from(n) / 10 && err > u64::from(n) / 10,
        "{ok} {err}"
    );
}

/// The corpus's supported messages, in a fixed order, as (topic, type, log time, data).
fn bag_messages() -> Vec<(&'static str, &'static str, u64, Vec<u8>)> {
    let topic = |t: &str| match t {
        "sensor_msgs/msg/JointState" => "/joints",
        "std_msgs/msg/String" => "/chatter",
        "geometry_msgs/msg/PoseStamped" => "/master",
        "geometry_msgs/msg/TransformStamped" => "/tf",
        _ => "/cov",
    };
    let mut out = Vec::new();
    for round in 0..3u64 {
        for (k, (ty, data)) in corpus().into_iter().enumerate() {
            out.push((
                topic(ty),
                ty,
                1_000_000_000 + round * 1000 + k as u64 * 7,
                data,
            ));
        }
    }
    out
}

fn write_mcap(path: &Path, chunked: bool) {
    let file = BufWriter::new(std::fs::File::create(path).unwrap());
    let opts = mcap::WriteOptions::new()
        .profile("ros2")
        .use_chunks(chunked)
        .chunk_size(Some(700))
        .compression(chunked.then_some(mcap::Compression::Zstd));
    let mut w = opts.create(file).unwrap();
    let mut channels = BTreeMap::new();
    for (seq, (topic, ty, log, data)) in bag_messages().into_iter().enumerate() {
        let id = *channels.entry(topic).or_insert_with(|| {
            let schema = w
                .add_schema(ty, "ros2msg", b"# definition not needed")
                .unwrap();
            w.add_channel(schema, topic, "cdr", &BTreeMap::new())
                .unwrap()
        });
        let header = mcap::records::MessageHeader {
            channel_id: id,
            sequence: seq as u32,
            log_time: log,
            publish_time: log,
        };
        w.write_to_known_channel(&header, &data).unwrap();
    }
    w.finish().unwrap();
}

fn write_db3(path: &Path) {
    let _ = std::fs::remove_file(path);
    let c = rusqlite::Connection::open(path).unwrap();
    c.execute_batch(
        "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
           serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
         CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,
           timestamp INTEGER NOT NULL, data BLOB NOT NULL);
         CREATE INDEX timestamp_idx ON messages (timestamp ASC);",
    )
    .unwrap();
    let mut ids = BTreeMap::new();
    for (topic, ty, log, data) in bag_messages() {
        let next = ids.len() as i64 + 1;
        let id = *ids.entry(topic).or_insert_with(|| {
            c.execute(
                "INSERT INTO topics VALUES (?1, ?2, ?3, 'cdr', '')",
                rusqlite::params![next, topic, ty],
            )
            .unwrap();
            next
        });
        c.execute(
            "INSERT INTO messages(topic_id, timestamp, data) VALUES (?1, ?2, ?3)",
            rusqlite::params![id, log as i64, data],
        )
        .unwrap();
    }
}

/// Reads a (mutated) bag: at most one error, last, naming the file; items from the input.
fn check_bag(path: &Path, bytes: &[u8], compressed: bool) -> Result<bool, TestCaseError> {
    let shown = path.display().to_string();
    let bag = match Ros2Bag::open(path) {
        Ok(b) => b,
        Err(e) => {
            prop_assert!(e.to_string().contains(&shown), "{e}");
            return Ok(false);
        }
    };
    let stream = match bag.messages("/master", Some("/joints")) {
        Ok(s) => s,
        Err(e) => {
            prop_assert!(e.to_string().contains(&shown), "{e}");
            return Ok(false);
        }
    };
    let mut failed = false;
    for r in stream {
        prop_assert!(!failed, "an item after the error");
        match r {
            Ok(Item { event, .. }) => {
                if !compressed {
                    check_from_input(bytes, &event)?;
                }
            }
            Err(e) => {
                prop_assert!(e.to_string().contains(&shown), "{e}");
                failed = true;
            }
        }
    }
    Ok(!failed)
}

#[test]
fn fuzz_bag_files() {
    let dir =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("fuzz_ros2_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut originals = Vec::new();
    for (name, kind) in [("plain.mcap", 0), ("chunked.mcap", 1), ("bag.db3", 2)] {
        let p = dir.join(name);
        match kind {
            0 => write_mcap(&p, false),
            1 => write_mcap(&p, true),
            _ => write_db3(&p),
        }
        let bytes = std::fs::read(&p).unwrap();
        // The unmutated bags read in full.
        assert!(check_bag(&p, &bytes, kind == 1).unwrap(), "{name}");
        originals.push((name, kind == 1, bytes));
    }
    let n = (cases() / 20).max(1);
    let mut runner = TestRunner::new(Config {
        cases: n,
        failure_persistence: None,
        ..Config::default()
    });
    let strategy = (0..originals.len(), prop::collection::vec(mutation(), 1..4));
    let read_to_end = std::cell::Cell::new(0u32);
    let case = std::cell::Cell::new(0u32);
    runner
        .run(&strategy, |(pick, muts)| {
            let (name, compressed, orig) = &originals[pick];
            let mut bytes = orig.clone();
            for m in &muts {
                apply(&mut bytes, m);
            }
            case.set(case.get() + 1);
            let p = dir.join(format!("case_{}_{name}", case.get() % 8));
            std::fs::write(&p, &bytes).unwrap();
            if check_bag(&p, &bytes, *compressed)? {
                read_to_end.set(read_to_end.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    eprintln!(
        "fuzz ros2 bags: {n} cases, {} read to the end",
        read_to_end.get()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
