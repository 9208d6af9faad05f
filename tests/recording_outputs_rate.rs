//! `McapRecorder::outputs_hz` (`serve --record-outputs-hz`, `replay --outputs-hz`): the
//! output topics at a lower rate, the inputs whole. Checked on Fig. 6's free motion at
//! 1 kHz replayed through IOM: the mapping reports are the first step of each slot plus the
//! steps whose status or stale hold changed, each one equal to the every-step file's report
//! of the same step; the master samples are all there, so replaying the smaller file gives
//! every step's outputs bit for bit; and the file is smaller.
#![cfg(feature = "recordings")]

use std::io::Cursor;
use std::path::Path;

use iom_viz::formats::mcap_native::messages::MappingMsg;
use iom_viz::formats::mcap_native::{
    McapRecorder, NativeMessage, NativeReader, OUTPUTS_HZ_KEY, topics,
};
use iom_viz::formats::output::McapSink;
use iom_viz::recording::replay::{Replay, ReplaySettings, ReplayStep};
use iom_viz::recording::{Event, Item, MasterPose, RecordingMeta};
use iom_viz::session::StepRecord;
use iom_viz::session::script;

/// Fig. 6's motion at 1 kHz (4 s), with a 0.3 s gap in the middle (slots without a step).
fn items() -> Vec<Item> {
    let s = script::free_motion();
    let mut out = Vec::new();
    let mut t_ns: i64 = 1_700_000_000_000_000_000;
    for i in 0..4_000 {
        t_ns += if i == 2_000 { 300_000_000 } else { 1_000_000 };
        let m = s.sample((i as f64 * 1e-3) % s.duration());
        out.push(Item {
            log_time_ns: t_ns as u64 + 20_000,
            event: Event::Master(MasterPose::new(t_ns, &m.p, &m.r)),
        });
    }
    out
}

fn record(items: &[Item], outputs_hz: Option<f64>) -> Vec<u8> {
    record_with(items, &RecordingMeta::default(), Some(outputs_hz))
}

/// `items` replayed through IOM into a recorder with `meta`, its output rate set to
/// `outputs_hz` (`None`: left at the recorder's default).
fn record_with(items: &[Item], meta: &RecordingMeta, outputs_hz: Option<Option<f64>>) -> Vec<u8> {
    let mut rec = McapRecorder::new(Cursor::new(Vec::new()), meta, &["iom"]).unwrap();
    if let Some(hz) = outputs_hz {
        rec.outputs_hz(hz);
    }
    let mut sink = McapSink::new(rec);
    let mut replay = Replay::new(ReplaySettings::default()).unwrap();
    for it in items {
        replay.feed(it, &mut sink);
    }
    sink.finish().unwrap().into_inner()
}

/// The file's master samples and its mapping reports.
fn read(bytes: &[u8]) -> (Vec<Item>, Vec<MappingMsg>) {
    let (mut inputs, mut mapping) = (Vec::new(), Vec::new());
    for m in NativeReader::new(Path::new("t.mcap"), Cursor::new(bytes)) {
        match m.unwrap() {
            NativeMessage::Item(i) => inputs.push(i),
            NativeMessage::Mapping { topic, msg, .. } => {
                assert_eq!(topic, topics::MAPPING);
                mapping.push(*msg);
            }
            _ => {}
        }
    }
    (inputs, mapping)
}

fn steps(items: &[Item]) -> Vec<StepRecord> {
    let mut replay = Replay::new(ReplaySettings::default()).unwrap();
    let mut out = Vec::new();
    for it in items {
        replay.feed(it, &mut |s: &ReplayStep<'_>| {
            out.extend(s.record.copied());
        });
    }
    out
}

#[test]
fn outputs_at_100_hz_keep_the_inputs_and_every_change() {
    let items = items();
    let every = record(&items, None);
    let at_100 = record(&items, Some(100.0));
    let (in_every, map_every) = read(&every);
    let (in_100, map_100) = read(&at_100);
    assert_eq!(in_every, items, "the inputs are written whole");
    assert_eq!(in_100, items, "the inputs are written whole at 100 Hz too");
    assert_eq!(map_every.len(), items.len());
    // The first report of each 10 ms slot, plus the changes of status or stale hold.
    let slot = |m: &MappingMsg| m.header.stamp.as_ns().div_euclid(10_000_000);
    let mut want = Vec::new();
    let mut last: Option<(i64, _, bool)> = None;
    for m in &map_every {
        let key = (slot(m), m.status, m.stale);
        if last != Some(key) {
            want.push(m.clone());
            last = Some(key);
        }
    }
    assert_eq!(map_100.len(), want.len());
    for (a, b) in map_100.iter().zip(&want) {
        assert_eq!(a.seq, b.seq);
        assert_eq!(a.distance.to_bits(), b.distance.to_bits());
        assert_eq!(a.theta_min.map(f64::to_bits), b.theta_min.map(f64::to_bits));
        assert_eq!((a.status, a.stale), (b.status, b.stale));
    }
    assert!(map_100.len() < items.len() / 5, "{} reports", map_100.len());
    // The smaller file replays to every step's outputs, bit for bit.
    let (a, b) = (steps(&in_every), steps(&in_100));
    assert_eq!(a.len(), items.len());
    assert!(
        a.iter()
            .zip(&b)
            .all(|(x, y)| x.r_sd == y.r_sd && x.p_sd == y.p_sd && x.q == y.q)
    );
    assert!(
        at_100.len() * 2 < every.len(),
        "{} B against {} B",
        at_100.len(),
        every.len()
    );
}

/// The metadata's `outputs_hz` is the rate in force at the first message: the default
/// 100 Hz, one set before it, or none for every step, also where the metadata handed to
/// the recorder (a replay's, copied from its input) named another rate.
#[test]
fn the_metadata_says_the_output_rate() {
    let items = &items()[..50];
    let mut from_input = RecordingMeta::default();
    from_input.extra.insert(OUTPUTS_HZ_KEY.into(), "100".into());
    for (set, meta, expected) in [
        (None, RecordingMeta::default(), Some("100")),
        (Some(None), from_input.clone(), None),
        (Some(Some(30.0)), from_input, Some("30")),
        (Some(Some(f64::NAN)), RecordingMeta::default(), None),
    ] {
        let bytes = record_with(items, &meta, set);
        let mut reader = NativeReader::new(Path::new("t.mcap"), Cursor::new(&bytes[..]));
        assert!(reader.next().is_some());
        let got = reader.meta().expect("metadata before the first message");
        assert_eq!(
            got.extra.get(OUTPUTS_HZ_KEY).map(String::as_str),
            expected,
            "{set:?}"
        );
    }
    // A recorder without lanes (`iom-viz record`) has no output topics to rate.
    let rec = McapRecorder::new(Cursor::new(Vec::new()), &RecordingMeta::default(), &[]).unwrap();
    let bytes = rec.finish().unwrap().into_inner();
    let mut reader = NativeReader::new(Path::new("t.mcap"), Cursor::new(&bytes[..]));
    assert!(reader.next().is_none());
    assert_eq!(
        reader.meta().map(|m| m.extra.get(OUTPUTS_HZ_KEY)),
        Some(None)
    );
}
