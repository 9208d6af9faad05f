//! Recordings end to end: `serve --record` fed by `master-sim` (processes), replayed by
//! `iom-viz replay`, gives the node's outputs bit for bit; a node killed with SIGKILL
//! leaves a file readable up to its last complete chunk; cut files give their readable
//! prefix and an error naming the file and the offset; a synthetic recording with
//! jitter, a gap and a clutch replays as stepping the engine directly does.
#![cfg(all(native_net, feature = "cli", feature = "recordings"))]

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

use iom_viz::formats::mcap_native::{McapRecorder, NativeMessage, NativeReader, topics};
use iom_viz::geometry::Method;
use iom_viz::net::engine::{NodeEngine, SessionEngine, StampedMasterSample};
use iom_viz::net::protocol::{Header, Stamp};
use iom_viz::recording::replay::{MarkerKind, Replay, ReplaySettings, ReplayStep};
use iom_viz::recording::{Event, Item, MasterPose, RecordingMeta};
use iom_viz::robot::Configuration;
use iom_viz::session::script;
#[path = "proc_support/mod.rs"]
mod proc_support;
use proc_support::{BIN, KillOnDrop};

const WAIT: Duration = Duration::from_secs(20);

/// The process tests share the two cores with the rest of the suite: one at a time.
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("iom-viz-rec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn master_sim(url: &str, script: &str, count: u32) {
    let sim = output_within(Command::new(BIN).args([
        "master-sim",
        "--url",
        url,
        "--rate",
        "1000",
        "--count",
        &count.to_string(),
        "--script",
        script,
    ]));
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
}

/// The R_sd and p_sd the node published (its recording's `/iom/slave_pose_desired`),
/// with their stamps, skipping held (stale) outputs.
fn recorded_outputs(path: &Path) -> Vec<(i64, [f64; 7])> {
    let mut stale_seqs = std::collections::HashSet::new();
    let mut poses = Vec::new();
    for m in NativeReader::open(path).unwrap() {
        match m.unwrap() {
            NativeMessage::Pose { topic, msg, .. } if topic == topics::SLAVE_POSE_DESIRED => {
                let p = msg.pose;
                poses.push((
                    msg.header.stamp.as_ns(),
                    [
                        p.position.x,
                        p.position.y,
                        p.position.z,
                        p.orientation.w,
                        p.orientation.x,
                        p.orientation.y,
                        p.orientation.z,
                    ],
                ));
            }
            NativeMessage::Mapping { msg, .. } if msg.stale => {
                stale_seqs.insert(poses.len() - 1);
            }
            _ => {}
        }
    }
    poses
        .into_iter()
        .enumerate()
        .filter(|(i, _)| !stale_seqs.contains(i))
        .map(|(_, p)| p)
        .collect()
}

fn replayed(jsonl: &Path) -> Vec<(i64, [f64; 7])> {
    // The numbers are read from their text with Rust's exact parser: serde_json's default
    // one can be an ulp off, which is what this test must not hide or invent.
    #[derive(serde::Deserialize)]
    struct Line<'a> {
        stamp_ns: i64,
        #[serde(borrow)]
        p_sd: Vec<&'a serde_json::value::RawValue>,
        #[serde(borrow)]
        r_sd: Vec<&'a serde_json::value::RawValue>,
    }
    let text = std::fs::read_to_string(jsonl).unwrap();
    text.lines()
        .map(|l| {
            let v: Line = serde_json::from_str(l).unwrap();
            let f = |r: &serde_json::value::RawValue| r.get().parse::<f64>().unwrap();
            let mut a = [0.0; 7];
            for (i, r) in v.p_sd.iter().chain(&v.r_sd).enumerate() {
                a[i] = f(r);
            }
            (v.stamp_ns, a)
        })
        .collect()
}

/// Quaternions q and −q are the same rotation; the node writes whichever it computed, so
/// compare bit for bit up to that one sign.
fn same_pose_bits(a: &[f64; 7], b: &[f64; 7]) -> bool {
    let eq = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
    let neg: Vec<f64> = b[3..].iter().map(|x| -x).collect();
    eq(&a[..3], &b[..3]) && (eq(&a[3..], &b[3..]) || eq(&a[3..], &neg))
}

#[test]
fn a_recorded_live_session_replays_bit_for_bit() {
    let _one = one_at_a_time();
    let rec = tmp("live.mcap");
    // Every step's outputs, to compare each with the replay's.
    let (mut serve, url) = spawn_serve(&[
        "--record",
        rec.to_str().unwrap(),
        "--record-outputs-hz",
        "all",
        "--method",
        "iom",
    ]);
    master_sim(&url, "smooth", 1500);
    terminate(&mut serve);
    let recorded = recorded_outputs(&rec);
    assert_eq!(recorded.len(), 1500, "every sample's output recorded");

    let out = tmp("live.jsonl");
    replay_ok(&rec, &[], &out);
    let mine = replayed(&out);
    assert_eq!(mine.len(), recorded.len());
    for (i, (a, b)) in mine.iter().zip(&recorded).enumerate() {
        assert_eq!(a.0, b.0, "stamp of sample {i}");
        assert!(
            same_pose_bits(&a.1, &b.1),
            "sample {i}: {:?} vs {:?}",
            a.1,
            b.1
        );
    }
    // The slave moved and turned: the comparison is not between two constant streams.
    let first = recorded.first().unwrap().1;
    let last = recorded.last().unwrap().1;
    assert!(
        first[..3]
            .iter()
            .zip(&last[..3])
            .any(|(a, b)| (a - b).abs() > 1e-3)
    );
    assert!(
        first[3..]
            .iter()
            .zip(&last[3..])
            .any(|(a, b)| (a - b).abs() > 1e-3)
    );
    // The replay written as MCAP carries its input: replayed again, the same lines.
    let again = tmp("again.mcap");
    replay_ok(&rec, &[], &again);
    let out2 = tmp("again.jsonl");
    replay_ok(&again, &[], &out2);
    assert_eq!(replayed(&out2), mine);
    // The bounded controller: its replay written as MCAP says so in its metadata, so
    // replaying that file again runs it too, bit for bit. (Whether it agrees with the
    // pseudo-inverse controller depends on whether a late sample saturates a joint, which
    // a live run on a busy machine does not fix; the controller's own tests check that.)
    let qp = tmp("qp.mcap");
    replay_ok(&rec, &["--controller", "hierarchical_qp"], &qp);
    let (qp_direct, qp_again) = (tmp("qp.jsonl"), tmp("qp_again.jsonl"));
    for (input, extra, out) in [
        (&rec, &["--controller", "hierarchical_qp"][..], &qp_direct),
        (&qp, &[][..], &qp_again),
    ] {
        replay_ok(input, extra, out);
    }
    let qp_lines = replayed(&qp_direct);
    assert_eq!(replayed(&qp_again), qp_lines);
    assert_eq!(qp_lines.len(), mine.len());
    let meta = iom_viz::formats::input::Input::open(&qp, None, None)
        .unwrap()
        .meta
        .unwrap();
    assert_eq!(
        meta.extra.get("controller").map(String::as_str),
        Some("hierarchical_qp")
    );
    let r = output_within(Command::new(BIN).args([
        "replay",
        rec.to_str().unwrap(),
        "--engine",
        "ideal",
        "--controller",
        "hierarchical_qp",
        "--out",
        "-",
    ]));
    assert!(!r.status.success());
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("--controller is only for --engine session")
    );
    // Another method reads the same recording (lanes), in the same run.
    let two = tmp("two.csv");
    replay_ok(&rec, &["--method", "iom", "--method", "dmm"], &two);
    let csv = std::fs::read_to_string(&two).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 1500);
    assert!(csv.lines().nth(2).unwrap().contains(",dmm,"));
}

const SO100: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/robots/so100/so100.urdf"
);

#[test]
fn a_urdf_arm_node_records_its_arm_and_replays_on_it() {
    let _one = one_at_a_time();
    let rec = tmp("so100.mcap");
    let (mut serve, url) = spawn_serve(&[
        "--record",
        rec.to_str().unwrap(),
        "--record-outputs-hz",
        "all",
        "--robot",
        SO100,
    ]);
    master_sim(&url, "smooth", 600);
    terminate(&mut serve);
    let recorded = recorded_outputs(&rec);
    assert_eq!(recorded.len(), 600);
    let meta = iom_viz::formats::input::Input::open(&rec, None, None)
        .unwrap()
        .meta
        .unwrap();
    assert_eq!(
        meta.extra.get("robot_urdf").map(String::as_str),
        Some(SO100)
    );
    // The replay takes the arm from the recording: the node's outputs, bit for bit.
    let out = tmp("so100.jsonl");
    replay_ok(&rec, &[], &out);
    let mine = replayed(&out);
    assert_eq!(mine.len(), recorded.len());
    for (i, (a, b)) in mine.iter().zip(&recorded).enumerate() {
        assert!(
            same_pose_bits(&a.1, &b.1),
            "sample {i}: {:?} vs {:?}",
            a.1,
            b.1
        );
    }
    // The desired poses start at the SO-100's home tip pose (clutched there), not the
    // Teleop-Man's wrist.
    let so100 = {
        let text = std::fs::read_to_string(SO100).unwrap();
        let chain = iom_viz::robot::urdf::chain_from_urdf(&text, &Default::default()).unwrap();
        iom_viz::robot::RobotModel::from(iom_viz::robot::UrdfArm::new(chain, SO100))
    };
    let home = so100.fk(&so100.home()).unwrap().p;
    let first = recorded[0].1;
    assert!((nalgebra::Vector3::new(first[0], first[1], first[2]) - home).norm() < 0.01);
    // The same recording on the built-in Teleop-Man is another arm: other outputs.
    let tm = tmp("so100_as_tm.jsonl");
    replay_ok(&rec, &["--robot", "teleop-man"], &tm);
    let on_tm = replayed(&tm);
    assert_eq!(on_tm.len(), mine.len());
    assert!(
        (on_tm[0].1[0] - mine[0].1[0]).abs() > 0.1,
        "{:?} vs {:?}",
        on_tm[0],
        mine[0]
    );
    // Fig. 8's configurations belong to the Teleop-Man.
    let r = output_within(Command::new(BIN).args([
        "replay",
        rec.to_str().unwrap(),
        "--start",
        "config3",
        "--out",
        "-",
    ]));
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("Teleop-Man configuration"), "{err}");
}

#[test]
fn outputs_recorded_at_100_hz_are_the_replay_s_steps_of_their_stamps() {
    let _one = one_at_a_time();
    let rec = tmp("outputs_100hz.mcap");
    // `serve --record`'s default rate.
    let (mut serve, url) = spawn_serve(&["--record", rec.to_str().unwrap()]);
    master_sim(&url, "smooth", 600);
    terminate(&mut serve);
    let recorded = recorded_outputs(&rec);
    // 600 samples at 1 kHz span about 60 slots of 10 ms (more if the sender's clock jitters
    // across slot edges, or a status changes).
    assert!(
        (40..200).contains(&recorded.len()),
        "{} outputs recorded",
        recorded.len()
    );
    let meta = iom_viz::formats::input::Input::open(&rec, None, None)
        .unwrap()
        .meta
        .unwrap();
    assert_eq!(
        meta.extra.get("outputs_hz").map(String::as_str),
        Some("100")
    );
    // Every input is there: the replay gives all 600 steps, and the recorded ones among
    // them bit for bit.
    let out = tmp("outputs_100hz.jsonl");
    replay_ok(&rec, &[], &out);
    let mine = replayed(&out);
    assert_eq!(mine.len(), 600);
    let mut at = 0;
    for (stamp, pose) in &recorded {
        let k = at
            + mine[at..]
                .iter()
                .position(|(s, _)| s == stamp)
                .expect("its stamp");
        assert!(same_pose_bits(pose, &mine[k].1), "stamp {stamp}");
        at = k + 1;
    }
}

#[test]
fn serve_refuses_a_bad_robot_with_the_reason() {
    let bad = tmp("six.urdf");
    let text = std::fs::read_to_string(SO100).unwrap();
    std::fs::write(&bad, &text[..text.len() / 2]).unwrap();
    for (args, says) in [
        (
            vec!["--robot", bad.to_str().unwrap()],
            "not a readable URDF",
        ),
        (
            vec!["--robot", "/nonexistent/arm.urdf"],
            "cannot read the URDF",
        ),
        (vec!["--robot", SO100, "--tip", "nowhere"], "nowhere"),
        (
            vec!["--robot", SO100, "--start", "config2"],
            "Teleop-Man configuration",
        ),
        (
            vec!["--robot", SO100, "--engine", "ideal"],
            "--robot is only for --engine session",
        ),
    ] {
        let r = output_within(
            Command::new(BIN)
                .args(["serve", "--bind", "127.0.0.1:0"])
                .args(&args),
        );
        assert!(!r.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

#[test]
fn a_node_killed_mid_recording_leaves_a_readable_prefix() {
    let _one = one_at_a_time();
    let rec = tmp("killed.mcap");
    let (mut serve, url) = spawn_serve(&["--record", rec.to_str().unwrap()]);
    // 3 s at 1 kHz: several chunks are closed (size and the 1 s flush) before the kill.
    master_sim(&url, "fig6", 3000);
    std::thread::sleep(Duration::from_millis(1500));
    serve.0.kill().unwrap();
    let _ = serve.0.wait();
    let mut masters = 0;
    let mut error = None;
    for m in NativeReader::open(&rec).unwrap() {
        match m {
            Ok(NativeMessage::Item(Item {
                event: Event::Master(_),
                ..
            })) => masters += 1,
            Ok(_) => {}
            Err(e) => {
                error = Some(e.to_string());
                break;
            }
        }
    }
    assert!(masters >= 2000, "only {masters} samples readable");
    // No summary was written: the reader says where the file ends.
    let e = error.expect("a cut file ends with an error");
    assert!(e.contains("killed.mcap"), "{e}");
    // The CLI replays the prefix, says so, and fails.
    let out = tmp("killed.jsonl");
    let r = output_within(Command::new(BIN).args([
        "replay",
        rec.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("stopped early"), "{err}");
    assert_eq!(replayed(&out).len(), masters);
}

#[test]
fn record_takes_a_node_stream_that_replays() {
    let _one = one_at_a_time();
    let (_serve, url) = spawn_serve(&[]);
    let file = tmp("recorded.mcap");
    let mut rec = KillOnDrop(
        Command::new(BIN)
            .args(["record", "--connect", &url, "--duration", "6", "--out"])
            .arg(&file)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("record starts"),
    );
    // Give it time to subscribe (the server relays only to subscribers), then publish.
    std::thread::sleep(Duration::from_millis(1500));
    master_sim(&url, "smooth", 800);
    let status = wait_exit(&mut rec.0);
    let mut err = String::new();
    std::io::Read::read_to_string(&mut rec.0.stderr.take().unwrap(), &mut err).unwrap();
    assert!(status.success(), "{err}");
    assert!(err.contains("800 master samples"), "{err}");
    let mut stamps = Vec::new();
    for m in NativeReader::open(&file).unwrap() {
        if let NativeMessage::Item(Item {
            event: Event::Master(p),
            ..
        }) = m.unwrap()
        {
            stamps.push(p.stamp_ns);
        }
    }
    assert_eq!(stamps.len(), 800);
    assert!(stamps.windows(2).all(|w| w[1] > w[0]), "stamps in order");
    let out = tmp("recorded.jsonl");
    let r = output_within(
        Command::new(BIN)
            .arg("replay")
            .arg(&file)
            .arg("--out")
            .arg(&out),
    );
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(replayed(&out).len(), 800);
}

fn synthetic_items() -> Vec<Item> {
    // fig9-3's motion sampled with jitter, a 250 ms gap (stale) and a clutch, as a real
    // rosbridge stream would deliver it.
    let script = script::rotations(Configuration::Three);
    let mut items = Vec::new();
    let mut t_ns: i64 = 1_700_000_000_000_000_000;
    let mut rng = 0x9e3779b97f4a7c15u64;
    for i in 0..2000 {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let jitter = (rng % 400_000) as i64 - 200_000;
        t_ns += 1_000_000 + jitter;
        if i == 900 {
            t_ns += 250_000_000;
        }
        if i == 1500 {
            items.push(Item {
                log_time_ns: t_ns as u64,
                event: Event::Clutch { stamp_ns: t_ns },
            });
        }
        let s = script.sample(i as f64 * 1e-3);
        items.push(Item {
            log_time_ns: t_ns as u64 + 50_000,
            event: Event::Master(MasterPose::new(t_ns, &s.p, &s.r)),
        });
    }
    items
}

#[test]
fn replay_through_a_file_equals_stepping_the_engine() {
    let items = synthetic_items();
    // Directly: the node's session engine, fed as the node feeds it.
    let settings = ReplaySettings::default();
    let mut engine = SessionEngine::new(
        settings.session.clone(),
        Method::Iom,
        settings.q0,
        settings.joint_names.clone(),
    )
    .unwrap()
    .with_timing(settings.timing);
    let mut direct = Vec::new();
    for it in &items {
        match &it.event {
            Event::Master(m) => {
                let r = iom_viz::geometry::so3::rot_from_wxyz("m", m.r_wxyz).unwrap();
                let out = engine
                    .step(&StampedMasterSample {
                        header: Header {
                            seq: None,
                            stamp: Stamp::from_signed_nanos(m.stamp_ns),
                            frame_id: String::new(),
                        },
                        p_m: m.p.into(),
                        r_m: r,
                    })
                    .unwrap();
                direct.push(*engine.last_record().unwrap());
                assert_eq!(out.map.r_sd, engine.last_record().unwrap().r_sd);
            }
            Event::Clutch { .. } => engine.reclutch(),
            Event::Joints(_) => unreachable!(),
        }
    }
    // Through our MCAP in memory and back.
    let mut rec =
        McapRecorder::new(Cursor::new(Vec::new()), &RecordingMeta::default(), &["iom"]).unwrap();
    for it in &items {
        rec.item(it).unwrap();
    }
    let bytes = rec.finish().unwrap().into_inner();
    let reader = NativeReader::new(Path::new("memory.mcap"), Cursor::new(bytes));
    let mut replay = Replay::new(ReplaySettings::default()).unwrap();
    let mut got = Vec::new();
    let mut stale = Vec::new();
    let mut clutches = 0;
    struct Sink<'a>(
        &'a mut Vec<iom_viz::session::StepRecord>,
        &'a mut Vec<u64>,
        &'a mut u32,
    );
    impl iom_viz::recording::replay::ReplaySink for Sink<'_> {
        fn step(&mut self, s: &ReplayStep<'_>) {
            self.0.push(*s.record.unwrap());
        }
        fn marker(&mut self, m: &iom_viz::recording::replay::Marker) {
            match m.kind {
                MarkerKind::StaleGap { .. } => self.1.push(m.sample),
                MarkerKind::Clutch => *self.2 += 1,
                _ => {}
            }
        }
    }
    for m in reader {
        if let NativeMessage::Item(i) = m.unwrap() {
            replay.feed(&i, &mut Sink(&mut got, &mut stale, &mut clutches));
        }
    }
    assert_eq!(got.len(), direct.len());
    for (i, (a, b)) in got.iter().zip(&direct).enumerate() {
        assert_eq!(a, b, "step {i}");
    }
    assert_eq!(stale, vec![900]);
    assert_eq!(clutches, 1);
    // The real Δt was integrated: the same samples at a fixed 1 ms step differ.
    let mut fixed =
        iom_viz::session::Session::new(settings.session.clone(), &[Method::Iom], settings.q0)
            .unwrap();
    let mut last = None;
    for it in items.iter().take(600) {
        if let Event::Master(m) = &it.event {
            let s = iom_viz::session::MasterSample::from_parts(0.0, m.p, m.r_wxyz).unwrap();
            fixed
                .step_with(&s, &mut |_l: usize, r: &iom_viz::session::StepRecord| {
                    last = Some(*r)
                })
                .unwrap();
        }
    }
    assert_ne!(last.unwrap().q, got[599].q);
}

#[test]
fn cut_files_give_their_prefix_and_say_where_they_stop() {
    let items = synthetic_items();
    let mut rec =
        McapRecorder::new(Cursor::new(Vec::new()), &RecordingMeta::default(), &["iom"]).unwrap();
    for (i, it) in items.iter().enumerate() {
        rec.item(it).unwrap();
        if i % 500 == 499 {
            rec.flush().unwrap();
        }
    }
    let bytes = rec.finish().unwrap().into_inner();
    let whole = NativeReader::new(Path::new("x.mcap"), Cursor::new(bytes.clone()))
        .filter(|m| matches!(m, Ok(NativeMessage::Item(_))))
        .count();
    assert_eq!(whole, items.len());
    let mut prev = 0;
    for cut in [
        9,
        100,
        bytes.len() / 3,
        bytes.len() / 2,
        bytes.len() - 40,
        bytes.len() - 1,
    ] {
        let mut n = 0;
        let mut err = None;
        for m in NativeReader::new(Path::new("cut.mcap"), Cursor::new(bytes[..cut].to_vec())) {
            match m {
                Ok(NativeMessage::Item(_)) => n += 1,
                Ok(_) => {}
                Err(e) => err = Some(e.to_string()),
            }
        }
        let e = err.unwrap_or_else(|| panic!("cut at {cut}: no error"));
        assert!(e.contains("cut.mcap") && e.contains("bytes"), "{e}");
        assert!(n >= prev, "a longer prefix reads more");
        assert!(n <= items.len());
        prev = n;
    }
    // Cut after the last chunk: every sample is still there.
    assert_eq!(prev, items.len());
}

/// [`proc_support::spawn_serve`] on a free loopback port, stderr kept.
fn spawn_serve(extra: &[&str]) -> (KillOnDrop, String) {
    proc_support::spawn_serve("127.0.0.1:0", extra, Stdio::piped())
}

fn output_within(cmd: &mut Command) -> Output {
    proc_support::output_within(cmd, WAIT)
}

fn wait_exit(child: &mut Child) -> std::process::ExitStatus {
    proc_support::wait_exit(child, WAIT)
}

/// SIGTERM to `serve`, which must exit cleanly (its recorder drains and writes the summary).
fn terminate(serve: &mut KillOnDrop) {
    let kill = Command::new("kill")
        .args(["-TERM", &serve.0.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    assert!(wait_exit(&mut serve.0).success());
}

/// `iom-viz replay INPUT EXTRA… --out OUT`, which must succeed.
fn replay_ok(input: &Path, extra: &[&str], out: &Path) {
    let r = output_within(
        Command::new(BIN)
            .arg("replay")
            .arg(input)
            .args(extra)
            .arg("--out")
            .arg(out),
    );
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
}
