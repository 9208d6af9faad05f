//! A standard rosbridge client library, unchanged, against the node: roslibpy (PyPI).
//! `.ci/test.sh` installs it into a venv and sets IOM_VIZ_PYTHON and
//! IOM_VIZ_REQUIRE_ROSLIBPY=1; elsewhere the test is skipped (with a message) when the
//! interpreter has no roslibpy.
#![cfg(native_net)]

#[path = "net_support/mod.rs"]
mod support;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iom_viz::geometry::so3::{self, rot_from_wxyz};
use support::*;

fn python() -> Option<String> {
    let py = std::env::var("IOM_VIZ_PYTHON").unwrap_or_else(|_| "python3".into());
    let ok = Command::new(&py)
        .args(["-c", "import roslibpy"])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if ok {
        Some(py)
    } else if std::env::var("IOM_VIZ_REQUIRE_ROSLIBPY").is_ok_and(|v| v == "1") {
        panic!("{py} cannot import roslibpy, and IOM_VIZ_REQUIRE_ROSLIBPY=1");
    } else {
        eprintln!("SKIPPED: {py} has no roslibpy (pip install roslibpy; see .ci/test.sh)");
        None
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn roslibpy_publishes_and_subscribes_unchanged() {
    roslibpy_round_trip(None).await;
}

/// roslibpy's own `Ros.authenticate` (rosauth's MAC scheme) against a node with a token.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn roslibpy_authenticates_with_the_rosauth_mac() {
    roslibpy_round_trip(Some("py-s3cret")).await;
}

async fn roslibpy_round_trip(secret: Option<&'static str>) {
    let Some(py) = python() else { return };
    const N: usize = 50;
    let cfg = iom_viz::net::server::ServerConfig {
        token: secret.map(String::from),
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    // Our own subscriber, to compare what roslibpy decoded with what was sent.
    let url = match secret {
        Some(s) => format!("{}/?token={s}", srv.url()),
        None => srv.url(),
    };
    let mut mine = TestClient::connect(&url).await;
    mine.subscribe("/iom/slave_pose_desired", None).await;
    mine.sync().await;
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/py/roslibpy_check.py");
    let port = srv.addr.port().to_string();
    let child = tokio::task::spawn_blocking(move || {
        let mut child = Command::new(py)
            .args([script, &port, &N.to_string()])
            .args(secret)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("python starts");
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            if child.try_wait().expect("wait").is_some() || Instant::now() > deadline {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = child.kill();
        child.wait_with_output().expect("output")
    });
    let mut mine_got = Vec::new();
    while mine_got.len() < N {
        mine_got.push(mine.next_on("/iom/slave_pose_desired").await);
    }
    let out = child.await.unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout.lines().last().unwrap_or_else(|| {
        panic!(
            "no output; stderr:\n{}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    let v: serde_json::Value = serde_json::from_str(line).expect("summary JSON");
    assert_eq!(v["ok"], true, "roslibpy saw everything: {line}");
    let desired = v["desired"].as_array().unwrap();
    let mapping = v["mapping"].as_array().unwrap();
    assert_eq!(desired.len(), N);
    assert_eq!(mapping.len(), N);
    for (k, (d, m)) in desired.iter().zip(&mine_got).enumerate() {
        assert_eq!(d["header"]["seq"], k as u64);
        assert_eq!(
            d["header"]["stamp"]["secs"],
            100 + k as u64,
            "the sample's stamp"
        );
        assert_eq!(d["header"]["stamp"]["nsecs"], k as u64);
        let a = rot_from_wxyz("py", wxyz(d)).unwrap();
        let b = rot_from_wxyz("mine", wxyz(m)).unwrap();
        assert!(so3::distance(&a, &b) < 1e-12);
        assert_eq!(mapping[k]["method"], "iom");
    }
    assert_eq!(srv.handle.stats().master_samples, N as u64);
    assert_eq!(srv.handle.stats().errors, 1, "only our own sync probe");
    srv.stop().await;
}
