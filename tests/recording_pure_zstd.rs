//! The pure-Rust zstd path of our MCAP reader (ruzstd, what the web build decodes with)
//! against the C zstd (the native reader's): the same files give the same records and the
//! same items, on our own recordings (several zstd chunks, and uncompressed chunks as the
//! web build writes them), on copies cut short, and on rosbag2 MCAP files written by
//! independent writers (tests/py/ros2_bags.py: mcap-ros2-support's zstd and lz4 chunks of
//! 600 B, rosbags' writer; lz4 by lz4_flex against the C lz4); a corrupt chunk is an
//! error, not a panic.
#![cfg(feature = "recordings")]

#[path = "py_support/mod.rs"]
mod py_support;

use std::io::Cursor;
use std::path::Path;

use iom_viz::formats::mcap_native::pure_lz4::PureLz4;
use iom_viz::formats::mcap_native::pure_zstd::PureZstd;
use iom_viz::formats::mcap_native::{McapFileError, McapRecorder, NativeMessage, NativeReader};
use iom_viz::formats::ros2::Ros2Bag;
use iom_viz::recording::{Event, Item, JointSample, MasterPose, RecordingMeta};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// A recording of `n` master samples with joint states and a clutch every 5 000, varied
/// enough that zstd has work to do.
fn recording(n: usize, zstd: bool) -> Vec<u8> {
    let meta = RecordingMeta {
        tool: "recording_pure_zstd".into(),
        methods: vec!["iom".into()],
        ..RecordingMeta::default()
    };
    let mut w =
        McapRecorder::with_compression(Cursor::new(Vec::new()), &meta, &["iom"], zstd).unwrap();
    for k in 0..n {
        let t = k as f64 * 1e-3;
        let stamp_ns = (k as i64) * 1_000_000;
        let log_time_ns = stamp_ns as u64 + 17;
        let (s, c) = (0.5 * t).sin_cos();
        w.item(&Item {
            log_time_ns,
            event: Event::Master(MasterPose {
                stamp_ns,
                p: [0.3 + 0.1 * s, -0.2 * c, 0.5 + t.sin() * 1e-3],
                r_wxyz: [c, s, 0.0, 0.0],
            }),
        })
        .unwrap();
        if k % 10 == 0 {
            w.item(&Item {
                log_time_ns,
                event: Event::Joints(JointSample {
                    stamp_ns,
                    name: (1..=5).map(|j| format!("q{j}")).collect(),
                    position: (0..5).map(|j| (t + j as f64).cos()).collect(),
                }),
            })
            .unwrap();
        }
        if k % 5_000 == 4_999 {
            w.item(&Item {
                log_time_ns,
                event: Event::Clutch { stamp_ns },
            })
            .unwrap();
        }
    }
    w.finish().unwrap().into_inner()
}

fn messages(bytes: &[u8], pure: bool) -> (Vec<NativeMessage>, Option<McapFileError>) {
    let r = NativeReader::new(Path::new("test.mcap"), Cursor::new(bytes));
    let r = if pure { r.with_pure_zstd() } else { r };
    let mut out = Vec::new();
    for m in r {
        match m {
            Ok(m) => out.push(m),
            Err(e) => return (out, Some(e)),
        }
    }
    (out, None)
}

/// Every record of `bytes` (chunks decompressed) as (opcode, bytes), and the error that
/// stopped the reader, if any; `pure`: zstd by ruzstd, lz4 by lz4_flex.
fn records(bytes: &[u8], pure: bool) -> (Vec<(u8, Vec<u8>)>, Option<String>) {
    let mut r = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(64 << 20),
    );
    if pure {
        r.add_decompressor(PureZstd::new()).unwrap();
        r.add_decompressor(PureLz4::new()).unwrap();
    }
    let mut src = bytes;
    let mut out = Vec::new();
    while let Some(e) = r.next_event() {
        match e {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let k = n.min(src.len());
                r.insert(n)[..k].copy_from_slice(&src[..k]);
                src = &src[k..];
                r.notify_read(k);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => out.push((opcode, data.to_vec())),
            Err(e) => return (out, Some(e.to_string())),
        }
    }
    (out, None)
}

/// The compression string of every chunk.
fn chunk_compressions(bytes: &[u8]) -> Vec<String> {
    let mut r =
        LinearReader::new_with_options(LinearReaderOptions::default().with_emit_chunks(true));
    let mut src = bytes;
    let mut out = Vec::new();
    while let Some(e) = r.next_event() {
        match e.unwrap() {
            LinearReadEvent::ReadRequest(n) => {
                let k = n.min(src.len());
                r.insert(n)[..k].copy_from_slice(&src[..k]);
                src = &src[k..];
                r.notify_read(k);
            }
            LinearReadEvent::Record { opcode, data } => {
                if let mcap::records::Record::Chunk { header, .. } =
                    mcap::parse_record(opcode, data).unwrap()
                {
                    out.push(header.compression);
                }
            }
        }
    }
    out
}

fn items(m: &[NativeMessage]) -> Vec<&Item> {
    m.iter()
        .filter_map(|m| match m {
            NativeMessage::Item(i) => Some(i),
            _ => None,
        })
        .collect()
}

#[test]
fn ruzstd_reads_our_recordings_as_the_c_zstd_does() {
    let n = 30_000;
    let zstd = recording(n, true);
    let chunks = chunk_compressions(&zstd);
    assert!(chunks.len() >= 3, "several chunks: {chunks:?}");
    assert!(chunks.iter().all(|c| c == "zstd"), "{chunks:?}");
    let (c, ce) = messages(&zstd, false);
    let (p, pe) = messages(&zstd, true);
    assert!(ce.is_none() && pe.is_none(), "{ce:?} {pe:?}");
    assert_eq!(c, p);
    let masters = items(&c)
        .iter()
        .filter(|i| matches!(i.event, Event::Master(_)))
        .count();
    assert_eq!(masters, n);
    assert_eq!(records(&zstd, false), records(&zstd, true));

    // Uncompressed chunks (what the web build writes): the same items.
    let plain = recording(n, false);
    let chunks = chunk_compressions(&plain);
    assert!(chunks.iter().all(|c| c.is_empty()), "{chunks:?}");
    assert!(plain.len() > zstd.len());
    let (u, ue) = messages(&plain, true);
    assert!(ue.is_none(), "{ue:?}");
    assert_eq!(items(&u), items(&c));
}

#[test]
fn cut_short_both_read_a_prefix_of_the_whole() {
    let zstd = recording(12_000, true);
    let (whole, _) = messages(&zstd, false);
    let whole = items(&whole);
    for frac in [0.1, 0.37, 0.5, 0.83, 0.99] {
        let cut = &zstd[..(zstd.len() as f64 * frac) as usize];
        let (c, ce) = messages(cut, false);
        let (p, pe) = messages(cut, true);
        assert!(
            ce.is_some() && pe.is_some(),
            "cut at {frac}: an error names the end"
        );
        // The chunk cut short streams out what was decoded before its end, in blocks for
        // ruzstd and in bytes for the C zstd: both read a prefix of the whole, and the
        // chunks before it complete.
        let (c, p) = (items(&c), items(&p));
        assert!(!p.is_empty() || frac < 0.2, "cut at {frac}");
        assert_eq!(c[..], whole[..c.len()], "C zstd, cut at {frac}");
        assert_eq!(p[..], whole[..p.len()], "ruzstd, cut at {frac}");
    }
}

#[test]
fn a_corrupt_zstd_chunk_is_an_error_not_a_panic() {
    let zstd = recording(12_000, true);
    // Flip bytes inside zstd frames (found by their magic number), past the frame header.
    let frames: Vec<usize> = zstd
        .windows(4)
        .enumerate()
        .filter(|(_, w)| *w == [0x28, 0xb5, 0x2f, 0xfd])
        .map(|(i, _)| i)
        .collect();
    assert!(frames.len() >= 2, "{frames:?}");
    for at in [frames[0] + 40, frames[0] + 3_000, frames[1] + 500] {
        let mut bad = zstd.clone();
        for b in &mut bad[at..at + 16] {
            *b ^= 0xa5;
        }
        let (_, ce) = messages(&bad, false);
        let (_, pe) = messages(&bad, true);
        // Both stop with an error (the chunk's decoding or its CRC fails either way).
        assert!(ce.is_some(), "C zstd at {at}");
        assert!(pe.is_some(), "ruzstd at {at}");
    }
}

#[test]
fn ruzstd_and_lz4_flex_read_rosbag2_mcap_files_as_the_c_decoders_do() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("recording_pure_zstd_{}", std::process::id()));
    if py_support::ros2_bags(&dir).is_none() {
        return;
    }
    let mut files = Vec::new();
    let mut stack = vec![dir.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "mcap") {
                files.push(p);
            }
        }
    }
    let ros2 = dir.join("ros2.mcap");
    assert!(files.contains(&ros2), "{files:?}");
    assert!(files.contains(&dir.join("ros2_lz4.mcap")), "{files:?}");
    let (mut zstd_chunks, mut lz4_chunks) = (0, 0);
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        let kinds = chunk_compressions(&bytes);
        zstd_chunks += kinds.iter().filter(|c| *c == "zstd").count();
        lz4_chunks += kinds.iter().filter(|c| *c == "lz4").count();
        let (c, ce) = records(&bytes, false);
        let (p, pe) = records(&bytes, true);
        assert_eq!(ce, pe, "{}", f.display());
        assert!(!c.is_empty(), "{}", f.display());
        assert!(c == p, "{}: the records differ", f.display());
    }
    assert!(zstd_chunks >= 5, "zstd chunks read: {zstd_chunks}");
    assert!(lz4_chunks >= 3, "lz4 chunks read: {lz4_chunks}");
    // Damaged lz4 chunks (a byte changed anywhere, the file cut anywhere): an error or
    // other records, never a panic, from both decoders.
    let lz4 = std::fs::read(dir.join("ros2_lz4.mcap")).unwrap();
    for k in 0..200 {
        let at = (k * 7919 + 13) % lz4.len();
        let mut bad = lz4.clone();
        bad[at] ^= 0x5a;
        let _ = records(&bad, true);
        let _ = records(&bad, false);
        let _ = records(&lz4[..at], true);
        // And the bag reader the app and the replay use, to its last message.
        for b in [&bad[..], &lz4[..at]] {
            if let Ok(bag) = Ros2Bag::from_mcap_bytes(Path::new("bad.mcap"), b.into())
                && let Ok(it) = bag.into_messages("/master/pose", None)
            {
                let _ = it.count();
            }
        }
        // Our own reader on the same damage.
        let _ = messages(&bad, true);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A damaged length field (the first record's, made ~2⁶² bytes): an error naming the file,
/// not an allocation of that size.
#[test]
fn a_huge_record_length_is_an_error_not_an_allocation() {
    let mut bytes = recording(2_000, true);
    // Magic (8 bytes), then the header record: opcode, then its u64 length.
    bytes[16] = 0x40;
    for pure in [false, true] {
        let (m, e) = messages(&bytes, pure);
        assert!(m.is_empty());
        let e = e.expect("an error").to_string();
        assert!(e.contains("test.mcap"), "{e}");
    }
}
