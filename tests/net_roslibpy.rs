//! A standard rosbridge client library, unchanged, against the node: roslibpy (PyPI).
//! `.ci/test.sh` installs it into a venv and sets IOM_VIZ_PYTHON and
//! IOM_VIZ_REQUIRE_ROSLIBPY=1; elsewhere the test is skipped (with a message) when the
//! interpreter has no roslibpy.
#![cfg(native_net)]

#[path = "proc_support/mod.rs"]
mod proc_support;
#[path = "net_support/mod.rs"]
mod support;

use std::io::Write;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iom_viz::geometry::so3::{self, rot_from_wxyz};
use iom_viz::net::stats::StatsSnapshot;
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

/// Poll the server's stats (bounded by [`WAIT`]) until `cond` gives a value; fail with the
/// script's stderr if it ends first.
async fn wait_for<T>(
    srv: &Running,
    child: &mut Option<Child>,
    what: &str,
    mut cond: impl FnMut(&StatsSnapshot) -> Option<T>,
) -> T {
    let deadline = Instant::now() + WAIT;
    loop {
        if let Some(v) = cond(&srv.handle.stats()) {
            return v;
        }
        let running = child.as_mut().unwrap().try_wait().expect("wait").is_none();
        if !running || Instant::now() > deadline {
            let mut c = child.take().unwrap();
            let _ = c.kill();
            let out = proc_support::output_of(c, Duration::from_secs(60));
            panic!(
                "no {what} within {WAIT:?} (script {}); stderr:\n{}",
                if running { "still running" } else { "ended" },
                String::from_utf8_lossy(&out.stderr)
            );
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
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
    let before: Vec<u64> = srv.handle.stats().per_client.iter().map(|c| c.id).collect();
    let mut child = Command::new(py)
        .args([script, &srv.addr.port().to_string(), &N.to_string()])
        .args(secret)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    let mut go = child.stdin.take().unwrap();
    let mut child = Some(child);
    // Our subscriber reads as the frames come, as a real one does.
    let mine_task = tokio::spawn(async move {
        let mut got = Vec::new();
        while got.len() < N {
            got.push(mine.next_on("/iom/slave_pose_desired").await);
        }
        got
    });
    // roslibpy's client: the one that was not there before. The script waits for a `go`
    // once the node holds both its subscriptions, and again once it holds none.
    let both = ["/iom/mapping", "/iom/slave_pose_desired"];
    let py_id = wait_for(&srv, &mut child, "roslibpy's two subscriptions", |s| {
        s.per_client
            .iter()
            .find(|c| {
                !before.contains(&c.id)
                    && both.iter().all(|t| c.subscriptions.iter().any(|x| x == t))
            })
            .map(|c| c.id)
    })
    .await;
    writeln!(go, "go").expect("to python");
    wait_for(&srv, &mut child, "roslibpy's unsubscriptions", |s| {
        let c = s.per_client.iter().find(|c| c.id == py_id);
        assert!(c.is_some(), "roslibpy's client left without unsubscribing");
        c.filter(|c| c.subscriptions.is_empty()).map(|_| ())
    })
    .await;
    writeln!(go, "go").expect("to python");
    let out = tokio::task::spawn_blocking(move || {
        proc_support::output_of(child.take().unwrap(), Duration::from_secs(60))
    })
    .await
    .unwrap();
    let mine_got = mine_task.await.unwrap();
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

/// roslibpy as a stray second master: another client owns the master input, so each of
/// roslibpy's samples is refused (a `status` error to it, counted) and R_sd does not move.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn roslibpy_as_a_second_master_is_refused() {
    let Some(py) = python() else { return };
    const N: u64 = 20;
    // The owner publishes once; a stale timeout longer than any wait here keeps it the
    // owner however slowly Python starts (the stale hand-over is tested elsewhere).
    let cfg = iom_viz::net::server::ServerConfig {
        node: iom_viz::net::node::NodeConfig {
            stale_timeout_ns: 3_600_000_000_000,
            ..Default::default()
        },
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    let mut owner = TestClient::connect(&srv.url()).await;
    owner.subscribe("/iom/slave_pose_desired", None).await;
    owner.sync().await;
    let q = [0.0, 0.0, 0.0, 1.0];
    owner
        .send_json(publish("/iom/master_pose", pose_msg(1, [0.0; 3], q)))
        .await;
    let first = owner.next_on("/iom/slave_pose_desired").await;
    let owner_id = srv.handle.stats().master_owner.expect("an owner").id;

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/py/roslibpy_refused.py");
    let child = Command::new(py)
        .args([script, &srv.addr.port().to_string(), &N.to_string()])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    let mut child = Some(child);
    let py_errors = wait_for(&srv, &mut child, "N refused samples", |s| {
        (s.master_contention >= N).then(|| {
            s.per_client
                .iter()
                .filter(|c| c.id != owner_id)
                .map(|c| c.errors)
                .max()
                .unwrap_or(0)
        })
    })
    .await;
    let mut c = child.take().unwrap();
    writeln!(c.stdin.take().unwrap(), "go").expect("to python");
    let out =
        tokio::task::spawn_blocking(move || proc_support::output_of(c, Duration::from_secs(60)))
            .await
            .unwrap();
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("\"ok\": true"),
        "script: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = srv.handle.stats();
    assert_eq!(s.master_contention, N);
    assert_eq!(py_errors, N, "one status error per refused sample");
    assert_eq!(s.master_owner.map(|o| o.id), Some(owner_id));
    // The owner's next sample (same pose) is the next output, with R_sd where it was.
    owner
        .send_json(publish("/iom/master_pose", pose_msg(2, [0.0; 3], q)))
        .await;
    let next = owner.next_on("/iom/slave_pose_desired").await;
    assert_eq!(
        next["header"]["seq"], 2,
        "roslibpy's samples made no output"
    );
    let (a, b) = (
        rot_from_wxyz("first", wxyz(&first)).unwrap(),
        rot_from_wxyz("next", wxyz(&next)).unwrap(),
    );
    assert!(so3::distance(&a, &b) < 1e-12);
    srv.stop().await;
}
