//! `iom-viz serve` fed by `iom-viz master-sim`, as processes; SIGINT (Ctrl-C) and SIGTERM
//! stop the node cleanly.
//!
//! The tests of this file run one at a time ([`one_at_a_time`]): one of them serves from a
//! thread that never sleeps, pinned to CPU 0, and on a two-core machine the others would
//! run on that core beside it. Their assertions are on behaviour only (what arrives, in
//! which order, the exit status and the messages); every wait is bounded.
#![cfg(all(native_net, feature = "cli"))]

#[path = "proc_support/mod.rs"]
mod proc_support;
#[path = "net_support/mod.rs"]
mod support;
use proc_support::{BIN, KillOnDrop, spawn_serve};

use std::io::Read;
use std::process::{Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use futures_util::StreamExt;
use support::*;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;

/// Held by every test of this file for its whole run (see the module docs).
fn one_at_a_time() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    // A failed test poisons the lock; the next one may still run.
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The runtime of the async tests, built inside the test so that [`one_at_a_time`] is held
/// around it without holding a lock across an await.
fn block_on<F: std::future::Future>(f: F) -> F::Output {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("test runtime")
        .block_on(f)
}

#[test]
fn serve_master_sim_and_ctrl_c() {
    let _alone = one_at_a_time();
    block_on(serve_and_feed(&[], "INT"));
}

/// SIGTERM (what `kill`, systemd and container runtimes send) stops the node as Ctrl-C does.
#[test]
fn serve_master_sim_and_sigterm() {
    let _alone = one_at_a_time();
    block_on(serve_and_feed(&[], "TERM"));
}

/// The single busy-polling thread (pinned to CPU 0) serves the same stream, in order, and
/// stops on Ctrl-C and SIGTERM like the sleeping runtime.
#[test]
fn serve_busy_poll_master_sim_and_signals() {
    let _alone = one_at_a_time();
    block_on(serve_and_feed(&["--busy-poll", "--pin-cpu", "0"], "INT"));
    block_on(serve_and_feed(&["--busy-poll", "--pin-cpu", "0"], "TERM"));
}

#[test]
fn pin_cpu_needs_busy_poll() {
    let _alone = one_at_a_time();
    let out =
        output_within(Command::new(BIN).args(["serve", "--bind", "127.0.0.1:0", "--pin-cpu", "0"]));
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--busy-poll"));
}

/// Serve, feed 200 samples with master-sim, check they arrive in order, then stop the node
/// with `signal` (`INT` or `TERM`) and check it exits 0, says so, prints its totals and
/// sends every client a close frame.
async fn serve_and_feed(extra: &[&str], signal: &str) {
    let mut args = vec!["--engine", "session"];
    args.extend_from_slice(extra);
    let (mut serve, url) = spawn_serve("127.0.0.1:0", &args, Stdio::piped());
    let serve = &mut serve.0;
    let mut sub = TestClient::connect(&url).await;
    sub.subscribe("/iom/mapping", None).await;
    sub.sync().await;
    let sim = output_within(Command::new(BIN).args([
        "master-sim",
        "--url",
        &url,
        "--rate",
        "500",
        "--count",
        "200",
        "--script",
        "fig9-3",
    ]));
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
    // The signal: the node closes its clients (1001) and exits 0.
    let kill = Command::new("kill")
        .args([&format!("-{signal}"), &serve.id().to_string()])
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
    assert!(
        err.contains(&format!("SIG{signal}, closing every client")),
        "{err}"
    );
    assert!(err.contains("stopped;"), "{err}");
    assert!(err.contains("200 master samples"), "{err}");
    // The subscriber got the node's close frame, "going away" (other frames skipped: the
    // stale rule may have re-sent the held output).
    let mut code = None;
    for _ in 0..1000 {
        match tokio::time::timeout(WAIT, sub.ws.next()).await {
            Ok(Some(Ok(Message::Close(f)))) => {
                code = f.map(|f| f.code);
                break;
            }
            Ok(Some(Ok(_))) => {}
            other => panic!("no close frame: {other:?}"),
        }
    }
    assert_eq!(code, Some(CloseCode::Away));
}

/// The next master sample mapped by the node at `url`, as its seq (a fresh subscriber).
async fn next_mapped_seq(url: &str) -> u64 {
    let mut sub = TestClient::connect(url).await;
    sub.subscribe("/iom/mapping", None).await;
    sub.sync().await;
    loop {
        let m = sub.next_on("/iom/mapping").await;
        if m["stale"] == false {
            return m["header"]["seq"].as_u64().unwrap();
        }
    }
}

/// `master-sim --reconnect` rides out a node restart: the node stops (SIGTERM), comes back
/// on the same address, and the stream goes on where the motion's clock is.
#[test]
fn master_sim_reconnects_to_a_restarted_node() {
    let _alone = one_at_a_time();
    block_on(async {
        let (mut serve, url) = spawn_serve("127.0.0.1:0", &[], Stdio::null());
        let addr = url.strip_prefix("ws://").unwrap().to_string();
        let mut sim = KillOnDrop(
            Command::new(BIN)
                .args([
                    "master-sim",
                    "--url",
                    &url,
                    "--rate",
                    "200",
                    "--duration",
                    "60",
                    "--reconnect",
                ])
                .stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("master-sim starts"),
        );
        let before = next_mapped_seq(&url).await;
        let kill = Command::new("kill")
            .args(["-TERM", &serve.0.id().to_string()])
            .status()
            .unwrap();
        assert!(kill.success());
        let deadline = Instant::now() + WAIT;
        while serve.0.try_wait().unwrap().is_none() {
            assert!(Instant::now() < deadline, "serve did not stop");
            std::thread::sleep(Duration::from_millis(20));
        }
        // master-sim notices, retries while nothing listens, and finds the new node.
        let (_serve2, url2) = spawn_serve(&addr, &[], Stdio::null());
        assert_eq!(url2, url);
        let after = next_mapped_seq(&url).await;
        assert!(
            after > before,
            "the motion went on: seq {before} then {after}"
        );
        assert!(
            matches!(sim.0.try_wait(), Ok(None)),
            "master-sim kept running"
        );
        let _ = sim.0.kill();
        let mut err = String::new();
        let _ = sim.0.stderr.take().unwrap().read_to_string(&mut err);
        assert!(err.contains("connection lost"), "{err}");
        assert!(err.contains("reconnected to"), "{err}");
    });
}

/// A non-loopback bind without a token is refused before any socket is opened. The address
/// is TEST-NET-1 (RFC 5737), which no host has: were the refusal broken, binding it would
/// fail with "cannot listen" (or, with `ip_nonlocal_bind`, listen where no traffic comes)
/// instead of opening a listener on every interface as 0.0.0.0 would. That 0.0.0.0 and
/// `[::]` are refused is net_security's validation test.
#[test]
fn serve_refuses_a_public_bind_without_a_token() {
    let _alone = one_at_a_time();
    let out = output_within(
        Command::new(BIN)
            .args(["serve", "--bind", "192.0.2.1:0"])
            .env_remove("IOM_VIZ_TOKEN"),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("refusing to listen on 192.0.2.1:0") && err.contains("--token"),
        "{err}"
    );
    assert!(!err.contains("cannot listen"), "{err}");
}

#[test]
fn master_sim_lists_the_scripts() {
    let _alone = one_at_a_time();
    let out = output_within(Command::new(BIN).args(["master-sim", "--script", "nope"]));
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("fig6") && e.contains("fig9-3") && e.contains("smooth"),
        "{e}"
    );
}

fn output_within(cmd: &mut Command) -> Output {
    proc_support::output_within(cmd, WAIT)
}
