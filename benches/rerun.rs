//! What logging to Rerun costs: (1) a fig9 session (3 lanes) stepped without a sink, with
//! the buffered sink and with the per-step sink, both writing an .rrd file, as ratios to
//! the bare run measured in the same process, rounds interleaved; (2) the time to log a
//! 1 h run at 1 kHz (3.6 M steps, one lane) with the buffered sink at the default 60 Hz 3D
//! rate, and the file's size.
//!
//! `cargo bench --bench rerun [-- --rounds N] [-- --hour-lanes N]`.

use std::time::{Duration, Instant};

use iom_viz::experiment::Experiment;
use iom_viz::rerun_log::{LaneSpec, RerunSink, SinkOptions};
use iom_viz::robot::Configuration;
use iom_viz::session::script;
use iom_viz::session::{RecordBuffer, Session, SessionConfig, StepRecord, StepSink};

const STEPS: usize = 20_000;

struct Logging<'a> {
    sink: &'a mut RerunSink,
    stamp_ns: i64,
}

impl StepSink for Logging<'_> {
    fn record(&mut self, lane: usize, record: &StepRecord) {
        self.sink
            .log_step(lane, self.stamp_ns, record)
            .expect("log_step");
    }
}

fn tmp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!(
        "iom-viz-bench-rerun-{}-{name}.rrd",
        std::process::id()
    ))
}

/// One run of the session; `mode` None: records into a buffer only.
fn session_run(mode: Option<SinkOptions>) -> Duration {
    let methods = Experiment::Fig9.methods();
    let script = script::rotations(Configuration::ALL[1]);
    let config = SessionConfig::default();
    let dt = config.controller.dt;
    let mut session = Session::new(config, methods, script.q0).unwrap();
    let path = tmp("session");
    let t0 = Instant::now();
    match mode {
        None => {
            let mut buf = RecordBuffer::new(methods.len(), STEPS);
            for k in 0..STEPS {
                session
                    .step_with(&script.sample(k as f64 * dt), &mut buf)
                    .unwrap();
            }
            std::hint::black_box(&buf);
        }
        Some(opts) => {
            let mut sink = RerunSink::save(&path, LaneSpec::of_methods(methods), opts).unwrap();
            for k in 0..STEPS {
                let t = k as f64 * dt;
                let mut s = Logging {
                    sink: &mut sink,
                    stamp_ns: (t * 1e9).round() as i64,
                };
                session.step_with(&script.sample(t), &mut s).unwrap();
            }
            sink.finish().unwrap();
        }
    }
    let e = t0.elapsed();
    let _ = std::fs::remove_file(&path);
    e
}

/// Log `steps` records of `lanes` lanes (10 s of fig9 records repeated with shifted
/// stamps: the session's own cost stays out of the measurement).
fn hour_log(steps: usize, lanes: usize) -> (Duration, u64) {
    let runs = iom_viz::experiment::run(Experiment::Fig9, Some(10_000)).unwrap();
    let base: Vec<&[StepRecord]> = runs.iter().take(lanes).map(|r| &r.records[..]).collect();
    let specs: Vec<LaneSpec> = runs
        .iter()
        .take(lanes)
        .map(|r| LaneSpec {
            name: r.stem(),
            method: r.method,
            group: None,
        })
        .collect();
    let path = tmp("hour");
    let t0 = Instant::now();
    let mut sink = RerunSink::save(&path, specs, SinkOptions::buffered()).unwrap();
    for k in 0..steps {
        for (lane, recs) in base.iter().enumerate() {
            let r = &recs[k % recs.len()];
            sink.log_step(lane, k as i64 * 1_000_000, r).unwrap();
        }
    }
    sink.finish().unwrap();
    let e = t0.elapsed();
    let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_file(&path);
    (e, size)
}

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else to parse.
    let rounds = arg("--rounds", 5);
    let hour_lanes = arg("--hour-lanes", 1);
    let mut bare = Vec::new();
    let mut buffered = Vec::new();
    let mut per_step = Vec::new();
    session_run(None);
    for _ in 0..rounds {
        bare.push(session_run(None).as_secs_f64());
        buffered.push(session_run(Some(SinkOptions::buffered())).as_secs_f64());
        per_step.push(session_run(Some(SinkOptions::live())).as_secs_f64());
    }
    let (b, f, p) = (
        median(bare.clone()),
        median(buffered.clone()),
        median(per_step.clone()),
    );
    let ratios = |v: &[f64]| -> String {
        let mut r: Vec<f64> = v.iter().zip(&bare).map(|(x, b)| x / b).collect();
        r.sort_by(f64::total_cmp);
        format!("{:.2}–{:.2}", r[0], r[r.len() - 1])
    };
    println!("session fig9 (3 lanes), {STEPS} steps, {rounds} rounds interleaved, medians:");
    println!(
        "  no sink         {:8.1} ms  ({:.2} µs/step)",
        b * 1e3,
        b * 1e6 / STEPS as f64
    );
    println!(
        "  buffered sink   {:8.1} ms  ratio {:.2} (per round {})",
        f * 1e3,
        f / b,
        ratios(&buffered)
    );
    println!(
        "  per-step sink   {:8.1} ms  ratio {:.2} (per round {})",
        p * 1e3,
        p / b,
        ratios(&per_step)
    );
    let steps = 3_600_000;
    for i in 0..2 {
        let (e, size) = hour_log(steps, hour_lanes);
        println!(
            "1 h at 1 kHz, {hour_lanes} lane(s), buffered, 3D at 60 Hz (run {}): {:.2} s, {:.1} MB .rrd",
            i + 1,
            e.as_secs_f64(),
            size as f64 / 1e6
        );
    }
}
