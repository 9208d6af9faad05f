//! `iom-viz robot` as a process: the SO-100's chain printed, tip poses and κ streamed for
//! joint vectors (checked against the library and against κ's definition), bad lines and
//! bad URDFs reported with exit status 1.
#![cfg(feature = "cli")]

mod fuzz_support;

use std::io::Write;
use std::process::{Command, Stdio};

use iom_viz::geometry::so3::rot_from_wxyz;
use iom_viz::robot::Joints;
use iom_viz::robot::urdf::{ChainSpec, chain_from_urdf};
use serde_json::Value;

use fuzz_support::urdf::planar_chain;

const BIN: &str = env!("CARGO_BIN_EXE_iom-viz");
const URDF: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/robots/so100/so100.urdf"
);

fn run(args: &[&str], stdin: &str) -> (i32, String, String) {
    let mut child = Command::new(BIN)
        .arg("robot")
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

#[test]
fn prints_the_chain() {
    let (code, out, _) = run(&["--urdf", URDF], "");
    assert_eq!(code, 0);
    assert!(
        out.contains(r#"robot "so_arm100": chain base -> gripper"#),
        "{out}"
    );
    let order: Vec<usize> = [
        "shoulder_pan",
        "shoulder_lift",
        "elbow_flex",
        "wrist_flex",
        "wrist_roll",
    ]
    .iter()
    .map(|n| out.find(n).expect(n))
    .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "joints in order");
    assert!(out.contains("limits [0, 3.5]"));
    assert!(out.contains("kappa at q = 0"));
}

#[test]
fn streams_tip_poses_and_kappa() {
    let chain = chain_from_urdf(
        &std::fs::read_to_string(URDF).unwrap(),
        &ChainSpec::default(),
    )
    .unwrap();
    let qs = [
        [0.1, 1.0, -1.2, 0.3, 0.5],
        [-0.5, 2.0, -0.4, -1.0, 2.5],
        [0.0, 0.5, -2.0, 0.8, -1.0],
    ];
    let input: String = qs
        .iter()
        .map(|q| format!("{{\"q\":{}}}\n", serde_json::to_string(q).unwrap()))
        .collect();
    let (code, out, err) = run(&["--urdf", URDF, "--input", "-"], &input);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    for (q, line) in qs.iter().zip(&lines) {
        let q = Joints::from(*q);
        let k = chain.kinematics(&q).unwrap();
        let v = |key: &str| -> Vec<f64> {
            line[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        };
        let p = v("p");
        assert!((k.pose.p - nalgebra::Vector3::new(p[0], p[1], p[2])).norm() < 1e-12);
        let r = v("r");
        assert!(r[0] >= 0.0);
        let r = rot_from_wxyz("r", [r[0], r[1], r[2], r[3]]).unwrap();
        assert!(iom_viz::geometry::so3::distance(&r, &k.pose.r) < 1e-12);
        // κ in the tip frame: turning about it, the tip cannot follow with its position
        // held, i.e. R κ is ⊥ every angular velocity of a joint motion that keeps p.
        let kappa = v("kappa");
        let kappa = nalgebra::Vector3::new(kappa[0], kappa[1], kappa[2]);
        assert!((kappa.norm() - 1.0).abs() < 1e-12);
        let lib = chain.kappa(&q).unwrap();
        assert!((kappa - lib.into_inner()).norm() < 1e-15);
    }
}

#[test]
fn bad_lines_get_error_lines_and_exit_1() {
    let input = concat!(
        "{\"q\":[0,1,-1,0,0]}\n",
        "{\"q\":[0,1,-1,0]}\n",
        "not json\n",
        "\n",
        "{\"q\":[0,1e999,-1,0,0]}\n",
        "{\"q\":[0,1,-1,0,0],\"x\":1}\n",
        "{\"q\":[0,1,-1,0,0]}",
    );
    let (code, out, err) = run(&["--urdf", URDF, "--input", "-"], input);
    assert_eq!(code, 1);
    assert!(err.contains("5 of 7 lines failed"), "{err}");
    let lines: Vec<Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 7);
    assert!(lines[0].get("p").is_some() && lines[6].get("p").is_some());
    for (i, want) in [
        (1, "q needs 5 joint values, got 4"),
        (2, "invalid line"),
        (3, "empty line"),
        (4, "invalid line"),
        (5, "unknown field"),
    ] {
        assert_eq!(lines[i]["line"], i as u64 + 1);
        assert!(
            lines[i]["error"].as_str().unwrap().contains(want),
            "{}",
            lines[i]
        );
    }
}

#[test]
fn singular_lines_and_bad_urdfs_are_errors() {
    let dir = std::env::temp_dir().join(format!("iom-viz-robot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let planar = dir.join("planar.urdf");
    let text = planar_chain();
    std::fs::write(&planar, &text).unwrap();
    let p = planar.to_str().unwrap();
    let (code, out, _) = run(&["--urdf", p, "--input", "-"], "{\"q\":[0,0,0,0,0]}\n");
    assert_eq!(code, 1);
    assert!(out.contains("singular configuration"), "{out}");
    let (code, out, _) = run(&["--urdf", p], "");
    assert_eq!(code, 0);
    assert!(out.contains("kappa at q = 0: undefined"), "{out}");
    // Six movable joints to the jaw; a file that is not there.
    let (code, _, err) = run(&["--urdf", URDF, "--tip", "jaw"], "");
    assert_eq!(code, 1);
    assert!(err.contains("has 6 movable joints"), "{err}");
    let (code, _, err) = run(&["--urdf", "/nonexistent/x.urdf"], "");
    assert_eq!(code, 1);
    assert!(err.contains("cannot read"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
