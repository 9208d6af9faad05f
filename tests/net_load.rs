//! Load: a slow subscriber loses only its own oldest frames (counted, reported) and never
//! delays the mapping or the others; 50 clients; clients vanishing mid-stream; throttling.
#![cfg(native_net)]

#[path = "net_support/mod.rs"]
mod support;

use std::time::Duration;

use iom_viz::net::server::ServerConfig;
use serde_json::json;
use support::*;
use tokio::io::AsyncWriteExt;
use tokio::net::TcpSocket;

fn pose(seq: u32) -> serde_json::Value {
    let a = f64::from(seq) * 1e-3;
    publish(
        "/iom/master_pose",
        pose_msg(
            seq,
            [a, 0.0, 0.0],
            [
                a.sin() * 0.2,
                0.0,
                0.0,
                (1.0 - (a.sin() * 0.2).powi(2)).sqrt(),
            ],
        ),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_subscriber_loses_its_oldest_frames_only() {
    let cfg = ServerConfig {
        client_queue: 32,
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    // A subscriber with a small receive window that does not read at all. Not smaller:
    // with a 2 kB window, once the client reads again Linux reopened the window a few
    // hundred bytes at a time, paced by its persist timer, and reading the backlog could
    // take minutes (the test hung in about one run of six).
    let sock = TcpSocket::new_v4().unwrap();
    sock.set_recv_buffer_size(16 * 1024).unwrap();
    let tcp = sock.connect(srv.addr).await.unwrap();
    let (ws, _) =
        tokio_tungstenite::client_async(srv.url(), tokio_tungstenite::MaybeTlsStream::Plain(tcp))
            .await
            .unwrap();
    let mut slow = TestClient { ws };
    for t in [
        "/iom/slave_pose_desired",
        "/iom/slave_pose",
        "/iom/mapping",
        "/iom/master_pose",
    ] {
        slow.subscribe(t, None).await;
    }
    slow.sync().await;
    let mut fast = TestClient::connect(&srv.url()).await;
    fast.subscribe("/iom/slave_pose_desired", None).await;
    fast.sync().await;
    let mut master = TestClient::connect(&srv.url()).await;
    // Lock-step: each sample's R_sd reaches the fast client before the next is sent.
    let mut sent = 0u32;
    let slow_dropped = || {
        srv.handle
            .stats()
            .per_client
            .iter()
            .map(|c| c.dropped)
            .max()
            .unwrap_or(0)
    };
    while sent < 20_000 && (sent < 500 || slow_dropped() == 0) {
        master.send_json(pose(sent)).await;
        let m = fast.next_on("/iom/slave_pose_desired").await;
        assert_eq!(
            m["header"]["seq"], sent,
            "the fast client gets every sample, in order"
        );
        sent += 1;
    }
    let s = srv.handle.stats();
    assert_eq!(s.master_samples, u64::from(sent), "every sample was mapped");
    let per: Vec<_> = s
        .per_client
        .iter()
        .map(|c| (c.subscriptions.len(), c.dropped))
        .collect();
    // The slow client (4 subscriptions) dropped; the fast one (1) and the master did not.
    assert!(per.iter().any(|&(n, d)| n == 4 && d > 0), "{per:?}");
    assert!(
        per.iter().filter(|&&(n, _)| n < 4).all(|&(_, d)| d == 0),
        "{per:?}"
    );
    assert_eq!(s.dropped, per.iter().map(|p| p.1).sum::<u64>());
    // Now the slow client reads: it is told about the drops, and the newest sample is
    // still there (the queue drops the oldest).
    let last = sent - 1;
    let (mut warned, mut saw_last) = (false, false);
    for _ in 0..200_000 {
        let Some(v) = slow.recv_within(Duration::from_secs(5)).await else {
            break;
        };
        if v["op"] == "status" && v["msg"].as_str().unwrap_or("").contains("dropped") {
            warned = true;
        }
        if v["topic"] == "/iom/slave_pose_desired" && v["msg"]["header"]["seq"] == last {
            saw_last = true;
            break;
        }
    }
    assert!(warned, "a drop report");
    assert!(saw_last, "the newest frame survives");
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fifty_clients_all_get_every_sample() {
    const CLIENTS: usize = 50;
    const SAMPLES: u32 = 100;
    let srv = start(loopback_config(), default_engine()).await;
    let mut readers = Vec::new();
    for _ in 0..CLIENTS {
        let mut c = TestClient::connect(&srv.url()).await;
        c.subscribe("/iom/slave_pose_desired", None).await;
        c.sync().await;
        readers.push(tokio::spawn(async move {
            let mut seqs = Vec::new();
            while seqs.len() < SAMPLES as usize {
                let m = c.next_on("/iom/slave_pose_desired").await;
                seqs.push(m["header"]["seq"].as_u64().unwrap() as u32);
            }
            seqs
        }));
    }
    assert_eq!(srv.handle.stats().clients, CLIENTS);
    let mut master = TestClient::connect(&srv.url()).await;
    for k in 0..SAMPLES {
        master.send_json(pose(k)).await;
    }
    for r in readers {
        let seqs = tokio::time::timeout(WAIT, r).await.unwrap().unwrap();
        assert_eq!(seqs, (0..SAMPLES).collect::<Vec<_>>());
    }
    assert_eq!(srv.handle.stats().dropped, 0);
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn clients_vanishing_mid_stream_leave_the_rest_untouched() {
    let srv = start(loopback_config(), default_engine()).await;
    let mut keeper = TestClient::connect(&srv.url()).await;
    keeper.subscribe("/iom/slave_pose_desired", None).await;
    keeper.sync().await;
    let mut doomed = Vec::new();
    for _ in 0..20 {
        let mut c = TestClient::connect(&srv.url()).await;
        c.subscribe("/iom/slave_pose_desired", None).await;
        c.subscribe("/iom/mapping", None).await;
        doomed.push(c);
    }
    // Half-open handshakes and half-sent frames: raw sockets that stop mid-way.
    let mut raw = Vec::new();
    for i in 0..5 {
        let mut s = tokio::net::TcpStream::connect(srv.addr).await.unwrap();
        let text = if i % 2 == 0 {
            "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n".to_string()
        } else {
            "GET /".to_string()
        };
        s.write_all(text.as_bytes()).await.unwrap();
        raw.push(s);
    }
    let mut master = TestClient::connect(&srv.url()).await;
    for k in 0..400u32 {
        master.send_json(pose(k)).await;
        if k % 20 == 10 && !doomed.is_empty() {
            let c = doomed.pop().unwrap();
            if k % 40 == 10 {
                drop(c); // TCP close without a websocket close
            } else {
                let mut c = c;
                let _ = c.ws.close(None).await;
            }
        }
        if k == 200 {
            raw.clear();
        }
        let m = keeper.next_on("/iom/slave_pose_desired").await;
        assert_eq!(m["header"]["seq"], k);
    }
    // The master vanishes too; a new one takes over once the server has seen the owner
    // go (until then the one-master rule refuses the newcomer). Bounded wait.
    drop(master);
    for _ in 0..200 {
        if srv.handle.stats().master_owner.is_none() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(srv.handle.stats().master_owner.is_none(), "owner released");
    let mut master2 = TestClient::connect(&srv.url()).await;
    master2.send_json(pose(1000)).await;
    assert_eq!(
        keeper.next_on("/iom/slave_pose_desired").await["header"]["seq"],
        1000
    );
    // Eventually only the keeper and master2 remain (bounded wait).
    let mut n = usize::MAX;
    for _ in 0..100 {
        n = srv.handle.stats().clients;
        if n == 2 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert_eq!(n, 2);
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn throttle_rate_and_queue_length() {
    let srv = start(loopback_config(), default_engine()).await;
    let mut all = TestClient::connect(&srv.url()).await;
    all.subscribe("/iom/slave_pose_desired", None).await;
    all.sync().await;
    let mut thr = TestClient::connect(&srv.url()).await;
    thr.send_json(json!({"op":"subscribe","topic":"/iom/slave_pose_desired","throttle_rate":40,"queue_length":1,"id":"t"}))
        .await;
    thr.sync().await;
    let mut master = TestClient::connect(&srv.url()).await;
    const N: u32 = 100;
    let t0 = tokio::time::Instant::now();
    for k in 0..N {
        master.send_json(pose(k)).await;
        all.next_on("/iom/slave_pose_desired").await;
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let elapsed_ms = t0.elapsed().as_millis() as u32;
    let mut got = Vec::new();
    for _ in 0..N {
        match thr.recv_within(Duration::from_millis(500)).await {
            Some(v) if v["op"] == "publish" => {
                got.push(v["msg"]["header"]["seq"].as_u64().unwrap() as u32)
            }
            Some(_) => {}
            None => break,
        }
    }
    // 100 ms after the stream stops the stale rule re-sends the held R_sd (same seq).
    got.dedup();
    // At most one per 40 ms (+1 for the start, +1 for the queued one), at least two.
    // `t0` is read before the first sample is sent, so a loaded machine only makes
    // `elapsed_ms` longer and the bound looser: it fails only if the throttle lets more
    // through.
    assert!(got.len() >= 2, "{got:?}");
    assert!(
        got.len() as u32 <= elapsed_ms / 40 + 2,
        "{} in {elapsed_ms} ms",
        got.len()
    );
    assert!(got.windows(2).all(|w| w[0] < w[1]), "{got:?}");
    // queue_length 1 keeps the newest: the last sample arrives after the stream stops.
    assert_eq!(*got.last().unwrap(), N - 1, "{got:?}");
    srv.stop().await;
}
