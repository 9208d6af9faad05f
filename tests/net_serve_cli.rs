//! `iom-viz serve` fed by `iom-viz master-sim`, as processes; Ctrl-C (SIGINT) stops the
//! node cleanly.
#![cfg(all(native_net, feature = "cli"))]

#[path = "net_support/mod.rs"]
mod support;

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use support::*;

const BIN: &str = env!("CARGO_BIN_EXE_iom-viz");

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_master_sim_and_ctrl_c() {
    serve_and_feed(&[]).await;
}

/// The single busy-polling thread (pinned to CPU 0) serves the same stream, in order, and
/// stops on Ctrl-C like the sleeping runtime.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_busy_poll_master_sim_and_ctrl_c() {
    serve_and_feed(&["--busy-poll", "--pin-cpu", "0"]).await;
}

#[test]
fn pin_cpu_needs_busy_poll() {
    let out = Command::new(BIN)
        .args(["serve", "--bind", "127.0.0.1:0", "--pin-cpu", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--busy-poll"));
}

async fn serve_and_feed(extra: &[&str]) {
    let mut serve = Command::new(BIN)
        .args([
            "serve",
            "--bind",
            "127.0.0.1:0",
            "--stats-every",
            "0",
            "--engine",
            "session",
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("serve starts");
    let mut line = String::new();
    BufReader::new(serve.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .trim()
        .strip_prefix("iom-viz serve: listening on ")
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .to_string();
    let mut sub = TestClient::connect(&url).await;
    sub.subscribe("/iom/mapping", None).await;
    sub.sync().await;
    let sim = Command::new(BIN)
        .args([
            "master-sim",
            "--url",
            &url,
            "--rate",
            "500",
            "--count",
            "200",
            "--script",
            "fig9-3",
        ])
        .output()
        .expect("master-sim runs");
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    assert!(String::from_utf8_lossy(&sim.stderr).contains("sent 200 samples"));
    let mut seqs = Vec::new();
    while seqs.len() < 200 {
        let m = sub.next_on("/iom/mapping").await;
        if m["stale"] == false {
            seqs.push(m["header"]["seq"].as_u64().unwrap());
        }
    }
    assert_eq!(seqs, (0..200).collect::<Vec<_>>());
    // Ctrl-C: the node closes its clients (1001) and exits 0.
    let kill = Command::new("kill")
        .args(["-INT", &serve.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = serve.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "serve did not stop");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
    let mut err = String::new();
    serve
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(err.contains("stopped;"), "{err}");
    assert!(err.contains("200 master samples"), "{err}");
    // The subscriber saw the close.
    assert!(sub.recv_within(Duration::from_secs(5)).await.is_none());
}

#[test]
fn serve_refuses_a_public_bind_without_a_token() {
    let out = Command::new(BIN)
        .args(["serve", "--bind", "0.0.0.0:0"])
        .env_remove("IOM_VIZ_TOKEN")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--token"));
}

#[test]
fn master_sim_lists_the_scripts() {
    let out = Command::new(BIN)
        .args(["master-sim", "--script", "nope"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("fig6") && e.contains("fig9-3") && e.contains("smooth"),
        "{e}"
    );
}
