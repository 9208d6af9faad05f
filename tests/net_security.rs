//! Security: loopback by default, a token for anything else, the auth op and the query
//! parameter, the Origin allow-list, the client limit; and the stale-input rule.
#![cfg(native_net)]

#[path = "net_support/mod.rs"]
mod support;

use std::time::{Duration, Instant};

use futures_util::StreamExt;
use iom_viz::net::node::NodeConfig;
use iom_viz::net::server::{Server, ServerConfig, ServerError};
use serde_json::json;
use support::*;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::tungstenite::{Error as WsError, Message};

fn good_pose(seq: u32) -> serde_json::Value {
    publish(
        "/iom/master_pose",
        pose_msg(seq, [0.0; 3], [0.0, 0.0, 0.0, 1.0]),
    )
}

fn with_token() -> ServerConfig {
    ServerConfig {
        token: Some("s3cret token".into()),
        ..loopback_config()
    }
}

/// An address of TEST-NET-1 (RFC 5737, documentation only): not loopback, and no host
/// has it, so binding it fails (EADDRNOTAVAIL). Tests that must see a non-loopback bind
/// refused use it instead of 0.0.0.0: if the refusal broke, the bind would fail with
/// another error rather than open a listener on every interface.
const UNASSIGNABLE: &str = "192.0.2.1:0";

#[test]
fn non_loopback_is_refused_by_validation() {
    // The rule itself, on the addresses that matter (no socket is involved).
    for bind in ["0.0.0.0:0", "[::]:0", "192.168.1.10:9090", UNASSIGNABLE] {
        let cfg = ServerConfig {
            bind: bind.parse().unwrap(),
            ..Default::default()
        };
        let err = cfg.validate().expect_err(bind);
        assert!(matches!(err, ServerError::Insecure(_)), "{bind}: {err}");
        assert!(err.to_string().contains("--token"), "{bind}: {err}");
        let with_token = ServerConfig {
            token: Some("t".into()),
            ..cfg.clone()
        };
        assert!(with_token.validate().is_ok(), "{bind} with a token");
        let insecure = ServerConfig {
            insecure: true,
            ..cfg
        };
        assert!(insecure.validate().is_ok(), "{bind} with insecure");
    }
    for bind in ["127.0.0.1:0", "127.0.0.2:0", "[::1]:0"] {
        let cfg = ServerConfig {
            bind: bind.parse().unwrap(),
            ..Default::default()
        };
        assert!(cfg.validate().is_ok(), "{bind} is loopback");
    }
    assert!(ServerConfig::default().bind.ip().is_loopback());
    assert_eq!(ServerConfig::default().bind.port(), 9090);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn server_bind_refuses_before_binding() {
    // Server::bind applies the rule before it touches a socket: the error is the
    // refusal, not the bind error an unassignable address would give.
    let cfg = ServerConfig {
        bind: UNASSIGNABLE.parse().unwrap(),
        ..Default::default()
    };
    let err = Server::bind(cfg, default_engine())
        .await
        .err()
        .expect("refused");
    assert!(matches!(err, ServerError::Insecure(_)), "{err}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn token_by_auth_op() {
    let srv = start(with_token(), default_engine()).await;
    let mut c = TestClient::connect(&srv.url()).await;
    // Before auth: everything is refused, nothing is subscribed or mapped.
    c.send_json(json!({"op":"subscribe","topic":"/iom/slave_pose_desired","id":"s"}))
        .await;
    let st = c.next_status().await;
    assert_eq!(st["id"], "s");
    assert!(st["msg"].as_str().unwrap().contains("not authenticated"));
    c.send_json(good_pose(1)).await;
    c.next_status().await;
    assert_eq!(srv.handle.stats().master_samples, 0);
    c.send_json(json!({"op":"auth","token":"s3cret token"}))
        .await;
    c.subscribe("/iom/slave_pose_desired", None).await;
    c.send_json(good_pose(2)).await;
    assert_eq!(
        c.next_on("/iom/slave_pose_desired").await["header"]["seq"],
        2
    );
    // A wrong token: error, then the connection is closed (1008).
    let mut bad = TestClient::connect(&srv.url()).await;
    bad.send_json(json!({"op":"auth","token":"guess","id":"a"}))
        .await;
    let st = bad.next_status().await;
    assert!(st["msg"].as_str().unwrap().contains("wrong token"));
    assert_eq!(close_code(&mut bad).await, Some(CloseCode::Policy));
    srv.stop().await;
}

/// The code of the close frame the server sends next (other frames skipped, at most 10;
/// `None` if the connection ends without one or nothing comes within [`WAIT`]).
async fn close_code(c: &mut TestClient) -> Option<CloseCode> {
    for _ in 0..10 {
        match tokio::time::timeout(WAIT, c.ws.next()).await {
            Ok(Some(Ok(Message::Close(Some(f))))) => return Some(f.code),
            Ok(Some(Ok(_))) => {}
            _ => return None,
        }
    }
    None
}

/// rosauth's MAC (what roslibpy's / roslibjs's `authenticate()` send): a good MAC
/// authenticates; a MAC made with another secret, or too old, is refused and closed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn token_by_rosauth_mac() {
    use iom_viz::net::auth::rosauth_mac;
    use iom_viz::net::protocol::MacAuth;
    let srv = start(with_token(), default_engine()).await;
    let now = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_secs() as i64;
    let fields = |t: i64| MacAuth {
        mac: String::new(),
        client: "10.0.0.7".into(),
        dest: "10.0.0.1".into(),
        rand: "abc123".into(),
        t,
        level: "admin".into(),
        end: t + 600,
    };
    let frame = |secret: &str, t: i64| {
        let f = fields(t);
        json!({"op":"auth","id":"m","mac":rosauth_mac(secret, &f),"client":f.client,
               "dest":f.dest,"rand":f.rand,"t":f.t,"level":f.level,"end":f.end})
    };
    let mut good = TestClient::connect(&srv.url()).await;
    // Success is an `info` status, below the default status level: the proof is that
    // the next requests are served.
    good.send_json(frame("s3cret token", now)).await;
    good.subscribe("/iom/slave_pose_desired", None).await;
    good.send_json(good_pose(3)).await;
    assert_eq!(
        good.next_on("/iom/slave_pose_desired").await["header"]["seq"],
        3
    );
    for (secret, t, why) in [
        ("guess", now, "wrong MAC"),
        ("s3cret token", now - 60, "server's clock"),
    ] {
        let mut bad = TestClient::connect(&srv.url()).await;
        bad.send_json(frame(secret, t)).await;
        let st = bad.next_status().await;
        assert!(st["msg"].as_str().unwrap().contains(why), "{st}");
        assert_eq!(close_code(&mut bad).await, Some(CloseCode::Policy));
    }
    // Half a MAC request is a clear field error, not a crash.
    let mut half = TestClient::connect(&srv.url()).await;
    half.send_json(json!({"op":"auth","mac":"00","client":"c"}))
        .await;
    let st = half.next_status().await;
    assert!(
        st["msg"].as_str().unwrap().contains("auth.dest: missing"),
        "{st}"
    );
    srv.stop().await;
}

/// A client that never authenticates is told why and closed (1008) once the auth timeout
/// has run, never before; an authenticated client on the same server is not affected.
///
/// No upper bound on the time is asserted (a loaded machine only makes it later): the
/// status and the close are awaited with the helpers' bounded waits. The lower bound is
/// causal: `t0` is read before the idle connection exists, so the server's deadline for it
/// starts after `t0`, and tokio's timers never fire before their deadline; only a server
/// that closes early can make it fail.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unauthenticated_clients_time_out() {
    const AUTH_TIMEOUT: Duration = Duration::from_millis(300);
    let cfg = ServerConfig {
        auth_timeout: AUTH_TIMEOUT,
        ..with_token()
    };
    let srv = start(cfg, default_engine()).await;
    // Authenticated in the handshake (query token), so no deadline is ever armed for it,
    // however slowly this test runs.
    let mut good = TestClient::connect(&format!("{}/?token=s3cret%20token", srv.url())).await;
    good.subscribe("/iom/slave_pose_desired", None).await;
    good.sync().await;
    let t0 = Instant::now();
    let mut idle = TestClient::connect(&srv.url()).await;
    let st = idle.next_status().await;
    let waited = t0.elapsed();
    assert!(
        st["msg"]
            .as_str()
            .unwrap()
            .contains("not authenticated within 0.3 s"),
        "{st}"
    );
    assert!(waited >= AUTH_TIMEOUT, "closed early, after {waited:?}");
    assert_eq!(close_code(&mut idle).await, Some(CloseCode::Policy));
    // The authenticated client still works.
    good.send_json(good_pose(7)).await;
    assert_eq!(
        good.next_on("/iom/slave_pose_desired").await["header"]["seq"],
        7
    );
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn token_by_query_parameter() {
    let srv = start(with_token(), default_engine()).await;
    let mut c = TestClient::connect(&format!("{}/?token=s3cret%20token", srv.url())).await;
    c.subscribe("/iom/slave_pose_desired", None).await;
    c.send_json(good_pose(5)).await;
    assert_eq!(
        c.next_on("/iom/slave_pose_desired").await["header"]["seq"],
        5
    );
    let wrong = tokio_tungstenite::connect_async(format!("{}/?token=nope", srv.url())).await;
    match wrong {
        Err(WsError::Http(r)) => assert_eq!(r.status(), 401),
        other => panic!("expected 401, got {:?}", other.map(|_| ())),
    }
    assert!(srv.handle.stats().rejected >= 1);
    srv.stop().await;
}

async fn connect_with_origin(url: &str, origin: &str) -> Result<(), u16> {
    let mut req = url.into_client_request().unwrap();
    req.headers_mut().insert("Origin", origin.parse().unwrap());
    match tokio_tungstenite::connect_async(req).await {
        Ok(_) => Ok(()),
        Err(WsError::Http(r)) => Err(r.status().as_u16()),
        Err(e) => panic!("{e}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn origin_allow_list() {
    let cfg = ServerConfig {
        allowed_origins: vec!["https://iom.example.org".into()],
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    let url = srv.url();
    assert_eq!(
        connect_with_origin(&url, "http://localhost:8080").await,
        Ok(())
    );
    assert_eq!(
        connect_with_origin(&url, "http://127.0.0.1:3000").await,
        Ok(())
    );
    assert_eq!(
        connect_with_origin(&url, "https://iom.example.org").await,
        Ok(())
    );
    assert_eq!(
        connect_with_origin(&url, "https://evil.example.com").await,
        Err(403)
    );
    assert_eq!(
        connect_with_origin(&url, "http://localhost.evil.com").await,
        Err(403)
    );
    assert_eq!(connect_with_origin(&url, "null").await, Err(403));
    // No Origin header (not a browser): allowed.
    TestClient::connect(&url).await;
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn client_limit() {
    let cfg = ServerConfig {
        max_clients: 2,
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    let mut a = TestClient::connect(&srv.url()).await;
    let mut b = TestClient::connect(&srv.url()).await;
    a.sync().await;
    b.sync().await;
    match tokio_tungstenite::connect_async(srv.url()).await {
        Err(WsError::Http(r)) => assert_eq!(r.status(), 503),
        other => panic!("expected 503, got {:?}", other.map(|_| ())),
    }
    drop(a);
    // A place frees up (bounded wait).
    let mut ok = false;
    for _ in 0..100 {
        if srv.handle.stats().clients < 2 {
            ok = tokio_tungstenite::connect_async(srv.url()).await.is_ok();
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(ok);
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stale_input_holds_the_last_r_sd() {
    let cfg = ServerConfig {
        node: NodeConfig {
            stale_timeout_ns: 300_000_000,
            ..Default::default()
        },
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    let mut sub = TestClient::connect(&srv.url()).await;
    sub.subscribe("/iom/mapping", None).await;
    sub.subscribe("/iom/slave_pose_desired", None).await;
    sub.sync().await;
    assert_eq!(srv.handle.stats().input, "waiting");
    let mut master = TestClient::connect(&srv.url()).await;
    let q = [0.0, 0.3f64.sin(), 0.0, 0.3f64.cos()];
    // Read before the send: the server stamps the sample's arrival after this, so the
    // held output (sent once `stale_timeout_ns` has passed since the arrival) comes at
    // least 300 ms after `t_sent` however loaded the machine is. The exact boundary is
    // unit-tested in net::node with injected time.
    let t_sent = Instant::now();
    master
        .send_json(publish("/iom/master_pose", pose_msg(1, [0.0; 3], q)))
        .await;
    let live = sub.next_on("/iom/slave_pose_desired").await;
    let m = sub.next_on("/iom/mapping").await;
    assert_eq!(m["stale"], false);
    assert_eq!(srv.handle.stats().input, "live");
    // Then nothing: after the timeout (never before), the held R_sd, flagged stale.
    let held = sub.next_on("/iom/slave_pose_desired").await;
    let waited = t_sent.elapsed();
    assert!(waited >= Duration::from_millis(300), "{waited:?}");
    assert_eq!(held, live, "the last R_sd, with the stamp of its sample");
    let m = sub.next_on("/iom/mapping").await;
    assert_eq!(m["stale"], true);
    assert_eq!(m["header"]["seq"], 1);
    assert_eq!(srv.handle.stats().input, "stale");
    assert_eq!(srv.handle.stats().stale_events, 1);
    // Reported once, not at every watchdog tick.
    assert!(sub.recv_within(Duration::from_millis(400)).await.is_none());
    // Bad samples do not count as input: still stale.
    master
        .send_json(publish("/iom/master_pose", pose_msg(2, [0.0; 3], [0.0; 4])))
        .await;
    master.next_status().await;
    assert_eq!(srv.handle.stats().input, "stale");
    // A good sample resumes.
    master
        .send_json(publish("/iom/master_pose", pose_msg(3, [0.0; 3], q)))
        .await;
    let m = sub.next_on("/iom/mapping").await;
    assert_eq!(
        (m["stale"].clone(), m["header"]["seq"].clone()),
        (json!(false), json!(3))
    );
    srv.stop().await;
}
