//! Shared helpers of the tests/net_*.rs integration tests: a server on an ephemeral
//! loopback port and a small websocket test client. Every wait is bounded in time.
#![allow(dead_code)]

use std::net::SocketAddr;
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use iom_viz::net::engine::{NodeEngine, SimEngine, SimEngineConfig};
use iom_viz::net::server::{Server, ServerConfig, ServerHandle};
use serde_json::{Value, json};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

/// Longest any single wait in a test may take.
pub const WAIT: Duration = Duration::from_secs(10);

pub fn loopback_config() -> ServerConfig {
    ServerConfig {
        bind: "127.0.0.1:0".parse().unwrap(),
        ..Default::default()
    }
}

pub fn default_engine() -> Box<dyn NodeEngine> {
    Box::new(SimEngine::new(SimEngineConfig::default()))
}

pub struct Running {
    pub handle: ServerHandle,
    pub addr: SocketAddr,
    pub task: tokio::task::JoinHandle<()>,
}

impl Running {
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    pub async fn stop(self) {
        self.handle.shutdown();
        tokio::time::timeout(WAIT, self.task)
            .await
            .expect("server stops in time")
            .expect("server task ok");
    }
}

pub async fn start(cfg: ServerConfig, engine: Box<dyn NodeEngine>) -> Running {
    let server = Server::bind(cfg, engine).await.expect("bind");
    let addr = server.local_addr();
    let handle = server.handle();
    let task = tokio::spawn(server.run(std::future::pending()));
    Running { handle, addr, task }
}

pub struct TestClient {
    pub ws: WebSocketStream<MaybeTlsStream<TcpStream>>,
}

impl TestClient {
    pub async fn connect(url: &str) -> TestClient {
        let (ws, _) = tokio::time::timeout(WAIT, tokio_tungstenite::connect_async(url))
            .await
            .expect("connect in time")
            .expect("connect");
        TestClient { ws }
    }

    pub async fn send(&mut self, text: impl Into<String>) {
        let t: String = text.into();
        self.ws.send(Message::text(t)).await.expect("send");
    }

    pub async fn send_json(&mut self, v: Value) {
        self.send(v.to_string()).await;
    }

    /// The next text frame as JSON; `None` on close or timeout.
    pub async fn recv_within(&mut self, d: Duration) -> Option<Value> {
        let deadline = tokio::time::Instant::now() + d;
        loop {
            let m = tokio::time::timeout_at(deadline, self.ws.next())
                .await
                .ok()??;
            match m {
                Ok(Message::Text(t)) => {
                    return Some(serde_json::from_str(&t).expect("server JSON"));
                }
                Ok(Message::Close(_)) | Err(_) => return None,
                Ok(_) => continue,
            }
        }
    }

    pub async fn recv(&mut self) -> Value {
        self.recv_within(WAIT).await.expect("a frame in time")
    }

    /// The next frame whose op is `status` (other frames are skipped, at most 100000).
    pub async fn next_status(&mut self) -> Value {
        for _ in 0..100_000 {
            let v = self.recv().await;
            if v["op"] == "status" {
                return v;
            }
        }
        panic!("no status frame");
    }

    /// The next `publish` on `topic` (others skipped, at most 100000).
    pub async fn next_on(&mut self, topic: &str) -> Value {
        for _ in 0..100_000 {
            let v = self.recv().await;
            if v["op"] == "publish" && v["topic"] == topic {
                return v["msg"].clone();
            }
        }
        panic!("nothing on {topic}");
    }

    pub async fn subscribe(&mut self, topic: &str, ty: Option<&str>) {
        let mut v = json!({"op":"subscribe","topic":topic,"id":format!("sub:{topic}")});
        if let Some(t) = ty {
            v["type"] = json!(t);
        }
        self.send_json(v).await;
    }

    /// A round trip through the server: after it, everything sent before was handled.
    pub async fn sync(&mut self) {
        self.send_json(json!({"op":"unadvertise","topic":"/__sync__","id":"sync"}))
            .await;
        for _ in 0..100_000 {
            let v = self.recv().await;
            if v["op"] == "status" && v["id"] == "sync" {
                return;
            }
        }
        panic!("no sync reply");
    }
}

/// A ROS 1 PoseStamped publish frame.
pub fn pose_msg(seq: u32, p: [f64; 3], q_xyzw: [f64; 4]) -> Value {
    json!({
        "header": {"seq": seq, "stamp": {"secs": 1000 + seq as i64, "nsecs": seq * 7}, "frame_id": "master"},
        "pose": {
            "position": {"x": p[0], "y": p[1], "z": p[2]},
            "orientation": {"x": q_xyzw[0], "y": q_xyzw[1], "z": q_xyzw[2], "w": q_xyzw[3]}
        }
    })
}

pub fn publish(topic: &str, msg: Value) -> Value {
    json!({"op":"publish","topic":topic,"msg":msg})
}

/// The orientation of a received PoseStamped as Hamilton [w, x, y, z].
pub fn wxyz(msg: &Value) -> [f64; 4] {
    let o = &msg["pose"]["orientation"];
    [
        o["w"].as_f64().unwrap(),
        o["x"].as_f64().unwrap(),
        o["y"].as_f64().unwrap(),
        o["z"].as_f64().unwrap(),
    ]
}
