//! Replay throughput and recording size.
//!
//! `cargo bench --bench replay [-- --minutes M]` (default 60: a 1 h recording at 1 kHz):
//! 1. writes a synthetic recording of M minutes of master samples (fig6's motion, with
//!    1 kHz stamps and jitter) as our MCAP (input only, as `record` writes it);
//! 2. times, in the same run: reading + decoding alone (the baseline; also with ruzstd, the
//!    web build's zstd decoder, in place of the C zstd), and reading +
//!    decoding + one IOM lane of the session engine with a null sink (all on one thread,
//!    then with reading on a second thread as `iom-viz replay` runs), and with the JSON
//!    Lines sink; samples/s, the ratio to the baseline, and RSS before and after;
//! 3. opens the recording in the app (with the `app` feature): the time from the open to
//!    the end of the first frame that shows it (as the app opens it: its start read, the
//!    rest on a thread) against opening it whole (the baseline, the same run), and the
//!    frames and time until the rest is read and scanned for markers;
//! 4. writes fig6's whole run with every topic (as `serve --record` and `replay --out
//!    X.mcap` do) and prints bytes per master sample: with the recorder's defaults (display
//!    channels at 60 Hz, output topics at 100 Hz), with the output topics at every step,
//!    and with every topic at every step.

use std::io::{Cursor, Write};
use std::path::Path;
use std::time::Instant;

use iom_viz::formats::input::Input;
use iom_viz::formats::mcap_native::{McapRecorder, NativeMessage, NativeReader};
use iom_viz::formats::output::{McapSink, TextSink};
use iom_viz::recording::replay::{Replay, ReplaySettings, ReplayStep};
use iom_viz::recording::{Event, Item, MasterPose, RecordingMeta};
use iom_viz::session::script;

fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

fn items(n: usize) -> impl Iterator<Item = Item> {
    let s = script::free_motion();
    let d = s.duration();
    let mut t_ns: i64 = 1_700_000_000_000_000_000;
    let mut rng = 0x2545f4914f6cdd1du64;
    (0..n).map(move |i| {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        t_ns += 1_000_000 + (rng % 200_000) as i64 - 100_000;
        let m = s.sample((i as f64 * 1e-3) % d);
        Item {
            log_time_ns: t_ns as u64 + 30_000,
            event: Event::Master(MasterPose::new(t_ns, &m.p, &m.r)),
        }
    })
}

fn read_all(path: &Path, mut f: impl FnMut(&Item)) -> u64 {
    let mut n = 0;
    for m in NativeReader::open(path).expect("open") {
        if let NativeMessage::Item(i) = m.expect("read") {
            f(&i);
            n += 1;
        }
    }
    n
}

/// Open `path` in a fresh app with `head` items read before the first frame, and run that
/// frame: seconds to the end of it, and then frames and seconds until the rest is read and
/// scanned (0 if it opened whole).
#[cfg(feature = "app")]
fn open_in_app(path: &Path, head: usize) -> (f64, usize, f64) {
    #[path = "support/mod.rs"]
    #[allow(dead_code)]
    mod support;
    let ctx = eframe::egui::Context::default();
    let mut app = iom_viz::app::testing::IomApp::default();
    app.shell.has_renderer = true;
    support::frame(&ctx, |ui| app.ui(ui));
    app.replay.open_head_items = head;
    let t = Instant::now();
    assert!(app.open_recording(path), "{:?}", app.shell.messages);
    support::frame(&ctx, |ui| app.ui(ui));
    let first_s = t.elapsed().as_secs_f64();
    let mut frames = 0;
    while app.replay.busy() {
        support::frame(&ctx, |ui| app.ui(ui));
        frames += 1;
    }
    (first_s, frames, t.elapsed().as_secs_f64() - first_s)
}

fn main() {
    let mut minutes = 60.0f64;
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--minutes") {
        minutes = args
            .get(i + 1)
            .and_then(|v| v.parse().ok())
            .expect("--minutes M");
    }
    let n = (minutes * 60_000.0) as usize;
    let dir = std::env::temp_dir().join(format!("iom-viz-replay-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("input.mcap");

    let t = Instant::now();
    let mut rec = McapRecorder::create(&path, &RecordingMeta::default(), &["iom"]).unwrap();
    for it in items(n) {
        rec.item(&it).unwrap();
    }
    rec.finish().unwrap();
    let size = std::fs::metadata(&path).unwrap().len();
    println!(
        "wrote {n} samples ({minutes} min at 1 kHz) in {:.2} s: {:.1} MB, {:.1} B/sample (input only)",
        t.elapsed().as_secs_f64(),
        size as f64 / 1e6,
        size as f64 / n as f64
    );

    let rss0 = rss_kb();
    let t = Instant::now();
    let read = read_all(&path, |_| {});
    let base_s = t.elapsed().as_secs_f64();
    assert_eq!(read as usize, n);

    // The same with ruzstd for the zstd chunks (the web build's decoder).
    let t = Instant::now();
    let mut pure_read = 0u64;
    for m in NativeReader::open(&path).expect("open").with_pure_zstd() {
        if let NativeMessage::Item(_) = m.expect("read") {
            pure_read += 1;
        }
    }
    let pure_s = t.elapsed().as_secs_f64();
    assert_eq!(pure_read as usize, n);

    let mut replay = Replay::new(ReplaySettings::default()).unwrap();
    let mut steps = 0u64;
    let t = Instant::now();
    read_all(&path, |i| {
        replay.feed(i, &mut |_s: &ReplayStep<'_>| steps += 1)
    });
    let lane_s = t.elapsed().as_secs_f64();
    assert_eq!(steps as usize, n);
    let rss1 = rss_kb();

    let mut replay = Replay::new(ReplaySettings::default()).unwrap();
    let mut steps = 0u64;
    let input = Input::open(&path, None, None).unwrap();
    let t = Instant::now();
    input
        .for_each_pipelined(|i| replay.feed(i, &mut |_s: &ReplayStep<'_>| steps += 1))
        .unwrap();
    let piped_s = t.elapsed().as_secs_f64();
    assert_eq!(steps as usize, n);

    let mut replay = Replay::new(ReplaySettings::default()).unwrap();
    let out = std::fs::File::create(dir.join("out.jsonl")).unwrap();
    let mut sink = TextSink::jsonl(std::io::BufWriter::with_capacity(1 << 16, out));
    let t = Instant::now();
    Input::open(&path, None, None)
        .unwrap()
        .for_each_pipelined(|i| replay.feed(i, &mut sink))
        .unwrap();
    sink.finish().unwrap().flush().unwrap();
    let jsonl_s = t.elapsed().as_secs_f64();
    let rss2 = rss_kb();

    let rate = |s: f64| n as f64 / s;
    println!("| what | time | samples/s | × read+decode |");
    println!("|---|---|---|---|");
    println!(
        "| read + decode (baseline) | {base_s:.2} s | {:.0} | 1.00 |",
        rate(base_s)
    );
    println!(
        "| read + decode, zstd by ruzstd (the web's decoder) | {pure_s:.2} s | {:.0} | {:.2} |",
        rate(pure_s),
        pure_s / base_s
    );
    println!(
        "| + 1 IOM lane (session engine), null sink | {lane_s:.2} s | {:.0} | {:.2} |",
        rate(lane_s),
        lane_s / base_s
    );
    println!(
        "| + 1 IOM lane, reading on a second thread (as `replay` runs) | {piped_s:.2} s | {:.0} | {:.2} |",
        rate(piped_s),
        piped_s / base_s
    );
    println!(
        "| + 1 IOM lane, reading on a second thread, JSON Lines out | {jsonl_s:.2} s | {:.0} | {:.2} |",
        rate(jsonl_s),
        jsonl_s / base_s
    );
    println!("RSS: {rss0} kB before, {rss1} kB after the lane run, {rss2} kB after the JSONL run");

    #[cfg(feature = "app")]
    {
        let (whole_s, _, _) = open_in_app(&path, usize::MAX);
        let (first_s, frames, rest_s) = open_in_app(&path, iom_viz::app::testing::OPEN_HEAD_ITEMS);
        println!(
            "open in the app, whole (baseline): first frame after {whole_s:.3} s; as the app \
             opens it: first frame after {first_s:.3} s ({:.3} of the baseline), then \
             {frames} frames and {rest_s:.2} s until read and scanned",
            first_s / whole_s
        );
    }

    // Size with every topic: fig6's run through one lane, written as `replay --out X.mcap`.
    let s = script::free_motion();
    let steps = (s.duration() / 1e-3) as usize;
    let fig6: Vec<Item> = items(steps).collect();
    // The recorder's defaults (display channels at 60 Hz, output topics at 100 Hz), then
    // the output topics every step (`--record-outputs-hz all`), then every topic every step.
    let display = Some(iom_viz::formats::mcap_native::DISPLAY_HZ);
    let outputs = Some(iom_viz::formats::mcap_native::OUTPUTS_HZ);
    for (what, hz, outputs_hz) in [
        (
            "display channels at 60 Hz, output topics at 100 Hz (the defaults)",
            display,
            outputs,
        ),
        (
            "display channels at 60 Hz, output topics every step",
            display,
            None,
        ),
        ("display channels and output topics every step", None, None),
    ] {
        let mut rec =
            McapRecorder::new(Cursor::new(Vec::new()), &RecordingMeta::default(), &["iom"])
                .unwrap();
        rec.display_hz(hz);
        rec.outputs_hz(outputs_hz);
        let mut sink = McapSink::new(rec);
        let mut replay = Replay::new(ReplaySettings::default()).unwrap();
        for it in &fig6 {
            replay.feed(it, &mut sink);
        }
        let bytes = sink.finish().unwrap().into_inner().len();
        println!(
            "fig6 ({steps} samples, every topic, {what}): {bytes} B, {:.1} B per master sample",
            bytes as f64 / steps as f64
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
