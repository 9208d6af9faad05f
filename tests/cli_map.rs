//! `iom-viz map`: good lines, bad lines, empty input, files, the exit status, and the same
//! bytes at any `--threads`.

use std::io::Write;
use std::process::{Command, Output, Stdio};

use iom_viz::geometry::{
    FopOptions, MapInput, Method,
    mapping::map,
    so3::{self, axis_from, rot_from_wxyz},
};
use nalgebra::Vector3;
use serde_json::Value;

fn run(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_iom-viz"))
        .arg("map")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn iom-viz");
    // Fed from another thread: the child writes output while it reads, and a full stdout
    // pipe would block it while this thread still wrote stdin.
    let mut pipe = child.stdin.take().unwrap();
    let stdin = stdin.to_owned();
    let feeder = std::thread::spawn(move || pipe.write_all(stdin.as_bytes()));
    let out = child.wait_with_output().unwrap();
    // A child that refuses its arguments exits without reading.
    match feeder.join().unwrap() {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => panic!("stdin: {e}"),
        _ => out,
    }
}

fn lines(o: &Output) -> Vec<Value> {
    String::from_utf8(o.stdout.clone())
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("every output line is JSON"))
        .collect()
}

const GOOD: &str = r#"{"r_m":[0.9238795325112867,0.3826834323650898,0,0],"r_s":[0.8775825618903728,0,0.479425538604203,0],"kappa":[1,0,0],"p_m":[0.1,-0.2,0.3]}"#;

#[test]
fn good_lines_match_the_library() {
    for method in Method::ALL {
        let out = run(&["--method", method.name()], &format!("{GOOD}\n{GOOD}\n"));
        assert!(out.status.success(), "{method}: {:?}", out);
        let v = lines(&out);
        assert_eq!(v.len(), 2);
        let input = MapInput {
            r_m: rot_from_wxyz("r_m", [0.9238795325112867, 0.3826834323650898, 0.0, 0.0]).unwrap(),
            r_s: rot_from_wxyz("r_s", [0.8775825618903728, 0.0, 0.479425538604203, 0.0]).unwrap(),
            kappa: axis_from("k", [1.0, 0.0, 0.0]).unwrap(),
            p_m: Vector3::new(0.1, -0.2, 0.3),
        };
        let want = map(method, &input, &FopOptions::default(), None);
        let got: Vec<f64> = v[0]["r_sd"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let got = rot_from_wxyz("got", got.try_into().unwrap()).unwrap();
        assert!(so3::distance(&got, &want.r_sd) < 1e-15, "{method}");
        assert_eq!(v[0]["p_sd"], serde_json::json!([0.1, -0.2, 0.3]));
        assert!((v[0]["distance"].as_f64().unwrap() - want.distance).abs() < 1e-15);
        assert_eq!(v[0]["degenerate"], Value::Bool(false));
        match method {
            Method::Epdm(_) => assert!(v[0]["theta_min"].is_null()),
            Method::Dmm => assert_eq!(v[0]["theta_min"].as_f64(), Some(0.0)),
            _ => assert!(
                (v[0]["theta_min"].as_f64().unwrap() - want.theta_min.unwrap()).abs() < 1e-15
            ),
        }
        assert_eq!(v[0], v[1]);
    }
}

#[test]
fn bad_lines_are_reported_in_place_and_the_run_goes_on() {
    let input = [
        GOOD,
        "{not json",
        r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0]}"#,
        r#"{"r_m":[0,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
        r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,0]}"#,
        r#"{"r_m":[1,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
        r#"{"r_m":[2,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0]}"#,
        r#"{"r_m":[1,0,0,0],"r_s":["a",0,0,0],"kappa":[1,0,0]}"#,
        r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[1,0,0],"p_m":[1e999,0,0]}"#,
        GOOD,
    ]
    .join("\n");
    let out = run(&["--method", "iom"], &input);
    assert_eq!(out.status.code(), Some(1));
    let v = lines(&out);
    assert_eq!(v.len(), 10, "one output line per input line");
    assert!(v[0].get("r_sd").is_some() && v[9].get("r_sd").is_some());
    let expect = [
        (2, "invalid JSON"),
        (3, "kappa"),
        (4, "zero quaternion"),
        (5, "zero vector"),
        (6, "4 components"),
        (7, "norm 2"),
        (8, "invalid type"),
        (9, "out of range"),
    ];
    for (i, (line, needle)) in expect.iter().enumerate() {
        let e = &v[i + 1];
        assert_eq!(e["line"].as_u64(), Some(*line as u64), "{e}");
        let msg = e["error"].as_str().unwrap();
        assert!(
            msg.contains(needle),
            "line {line}: {msg:?} lacks {needle:?}"
        );
    }
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.lines().count(), 1, "one-line summary: {stderr:?}");
    assert!(stderr.contains("8 of 10"), "{stderr}");
}

#[test]
fn empty_input_is_success_with_no_output() {
    let out = run(&["--method", "dmm"], "");
    assert!(out.status.success());
    assert!(out.stdout.is_empty());
}

#[test]
fn files_and_unknown_method() {
    let dir = std::env::temp_dir().join(format!("iom-viz-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let inp = dir.join("in.jsonl");
    let outp = dir.join("out.jsonl");
    std::fs::write(&inp, format!("{GOOD}\r\n{GOOD}")).unwrap();
    let out = run(
        &[
            "--method",
            "iom-paper",
            "--input",
            inp.to_str().unwrap(),
            "--output",
            outp.to_str().unwrap(),
        ],
        "",
    );
    assert!(out.status.success(), "{out:?}");
    let text = std::fs::read_to_string(&outp).unwrap();
    assert_eq!(text.lines().count(), 2);
    let out = run(&["--method", "nope"], "");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown method"));
    let out = run(
        &[
            "--method",
            "iom",
            "--input",
            dir.join("missing").to_str().unwrap(),
        ],
        "",
    );
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot open input"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn thread_counts_give_the_same_bytes_and_status() {
    // Enough lines for several chunks, good and bad mixed, CRLF, no final newline.
    let mut input = String::new();
    for i in 0..6000 {
        input += match i % 7 {
            0 => "{not json",
            3 => r#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,0]}"#,
            _ => GOOD,
        };
        input += if i % 5 == 0 { "\r\n" } else { "\n" };
    }
    input.pop();
    let one = run(&["--method", "iom", "--threads", "1"], &input);
    assert_eq!(one.status.code(), Some(1));
    assert_eq!(lines(&one).len(), 6000);
    for threads in ["2", "3", "8"] {
        let other = run(&["--method", "iom", "--threads", threads], &input);
        assert_eq!(other.status.code(), Some(1), "--threads {threads}");
        assert!(
            other.stdout == one.stdout,
            "--threads {threads}: other bytes"
        );
        assert_eq!(other.stderr, one.stderr, "--threads {threads}");
    }
    let default = run(&["--method", "iom"], &input);
    assert!(default.stdout == one.stdout);
    let out = run(&["--method", "iom", "--threads", "0"], GOOD);
    assert_eq!(out.status.code(), Some(2), "clap refuses 0");
    assert!(out.stdout.is_empty());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--threads"));
}
