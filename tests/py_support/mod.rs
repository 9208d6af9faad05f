//! The Python interpreter of the interop tests (`IOM_VIZ_PYTHON`, default `python3`), if it
//! can import what a test needs. `.ci/test.sh` installs the packages into its venv and sets
//! `IOM_VIZ_REQUIRE_PY_RECORDINGS=1`, which turns a missing package into a failure instead of
//! a skip.

#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The interpreter when `import {imports}` works; `None` (with a SKIPPED line) when not,
/// unless `IOM_VIZ_REQUIRE_PY_RECORDINGS=1`, which panics. `hint` says what to install.
pub fn python(imports: &str, hint: &str) -> Option<String> {
    let py = std::env::var("IOM_VIZ_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py)
        .args(["-c", &format!("import {imports}")])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Some(py)
    } else if std::env::var("IOM_VIZ_REQUIRE_PY_RECORDINGS").is_ok_and(|v| v == "1") {
        panic!("{py} cannot import {imports}, and IOM_VIZ_REQUIRE_PY_RECORDINGS=1");
    } else {
        eprintln!("SKIPPED: {py} cannot import {imports} ({hint}; see .ci/test.sh)");
        None
    }
}

/// The `rerun` CLI binary of the interpreter's rerun-sdk. The venv's `bin/rerun` is a
/// Python wrapper that starts it as a child; started directly, killing it kills it.
pub fn rerun_cli(py: &str) -> PathBuf {
    let out = Command::new(py)
        .args([
            "-c",
            "import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), 'rerun'))",
        ])
        .output()
        .expect("python");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let p = PathBuf::from(String::from_utf8_lossy(&out.stdout).trim());
    assert!(p.exists(), "no rerun binary at {}", p.display());
    p
}

/// Run `tests/py/{script}` with `args` under `py`; its standard output (the test fails with
/// the script's standard error when it does not succeed).
pub fn run_script(py: &str, script: &str, args: &[&OsStr]) -> Vec<u8> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/py")
        .join(script);
    let out = Command::new(py)
        .arg(&path)
        .args(args)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{script} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// tests/py/ros2_bags.py's bags written into `dir` (emptied first) by rosbags and
/// mcap-ros2-support, and the values it prints; `None` (skipped, see [`python`]) where the
/// interpreter lacks them.
pub fn ros2_bags(dir: &Path) -> Option<serde_json::Value> {
    let py = python(
        "rosbags, mcap_ros2, mcap, ruamel.yaml, numpy",
        "pip install rosbags mcap-ros2-support",
    )?;
    let _ = std::fs::remove_dir_all(dir);
    let out = run_script(&py, "ros2_bags.py", &[dir.as_os_str()]);
    Some(serde_json::from_slice(&out).expect("ros2_bags.py prints JSON"))
}
