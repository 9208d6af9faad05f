//! Poses in, R_sd out: the node's outputs equal the core's own result to 1e-12, carry the
//! master's stamp, and come in both ROS 1 and ROS 2 shapes.
#![cfg(native_net)]

#[path = "net_support/mod.rs"]
mod support;

use iom_viz::geometry::mapping::{kappa_from_q5, map};
use iom_viz::geometry::so3::{self, rot_from_wxyz, rot_to_wxyz};
use iom_viz::geometry::{BiasCompensation, FopOptions, MapInput, Method, Rot};
use iom_viz::net::node::NodeConfig;
use iom_viz::net::server::ServerConfig;
use iom_viz::session::script::motion::BuiltinMotion;
use nalgebra::Vector3;
use serde_json::json;
use support::*;

const N: u32 = 300;

fn sample(k: u32) -> (Vector3<f64>, Rot) {
    BuiltinMotion::Smooth.pose_at(f64::from(k) * 0.01)
}

fn xyzw(r: &Rot) -> [f64; 4] {
    let [w, x, y, z] = rot_to_wxyz(r);
    [x, y, z, w]
}

/// The core's own result for the stream: eq 30 captured at the first sample with the
/// slave at identity, IOM with κ = x (q5 = 0), the ideal slave R_s(k) = R_sd(k-1).
fn expected() -> Vec<(Vector3<f64>, Rot, Option<f64>)> {
    let mut r_s = Rot::identity();
    let mut p_s = Vector3::zeros();
    let (p0, r0) = sample(0);
    let bias = BiasCompensation::capture(Rot::identity(), p0, r0, p_s, r_s);
    let mut prev = None;
    (0..N)
        .map(|k| {
            let (p, r) = sample(k);
            // Through the same JSON text the client sends, so both sides see equal bits.
            let r = rot_from_wxyz("r", rot_to_wxyz(&r)).unwrap();
            let (p_m, r_m) = bias.apply(&p, &r);
            let out = map(
                Method::Iom,
                &MapInput {
                    r_m,
                    r_s,
                    kappa: kappa_from_q5(0.0),
                    p_m,
                },
                &FopOptions::default(),
                prev,
            );
            prev = out.theta_min.or(prev);
            r_s = out.r_sd;
            p_s = out.p_sd;
            (p_s, r_s, out.theta_min)
        })
        .collect()
}

/// The angle of R1ᵀR2 from its matrix: atan2(‖vee(R − Rᵀ)‖ / 2, (tr R − 1) / 2), well
/// conditioned at 0 and π alike; independent of `so3::distance`'s quaternion route.
fn angle_between_matrices(r1: &Rot, r2: &Rot) -> f64 {
    let m = r1.to_rotation_matrix().matrix().transpose() * r2.to_rotation_matrix().matrix();
    let s = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    );
    (s.norm() / 2.0).atan2((m.trace() - 1.0) / 2.0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn published_poses_map_like_the_core() {
    // A burst of N samples as fast as the test can send: the queue holds all outputs, so
    // this test sees every one (queue overflow is net_load's subject).
    let cfg = ServerConfig {
        client_queue: 4 * N as usize,
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    let mut sub = TestClient::connect(&srv.url()).await;
    sub.subscribe("/iom/slave_pose_desired", None).await;
    sub.subscribe("/iom/mapping", Some("iom_viz/Mapping")).await;
    sub.sync().await;
    // Read concurrently, as a real subscriber does.
    let reader = tokio::spawn(async move {
        let mut v = Vec::new();
        while v.len() < 2 * N as usize {
            match sub.recv_within(WAIT).await {
                Some(f) => v.push(f),
                None => panic!("only {} frames; last {:?}", v.len(), v.last()),
            }
        }
        v
    });
    let mut master = TestClient::connect(&srv.url()).await;
    master
        .send_json(
            json!({"op":"advertise","topic":"/iom/master_pose","type":"geometry_msgs/PoseStamped"}),
        )
        .await;
    for k in 0..N {
        let (p, r) = sample(k);
        master
            .send_json(publish("/iom/master_pose", pose_msg(k, p.into(), xyzw(&r))))
            .await;
    }
    let frames = reader.await.unwrap();
    let exp = expected();
    let (mut got_pose, mut got_map) = (0u32, 0u32);
    for v in frames {
        assert_eq!(v["op"], "publish", "{v}");
        let msg = &v["msg"];
        let k = msg["header"]["seq"].as_u64().unwrap() as u32;
        assert_eq!(
            msg["header"]["stamp"]["secs"],
            1000 + k as i64,
            "stamp of the sample"
        );
        assert_eq!(msg["header"]["stamp"]["nsecs"], k * 7);
        let (p, r, theta) = exp[k as usize];
        if v["topic"] == "/iom/slave_pose_desired" {
            assert_eq!(k, got_pose, "in order");
            got_pose += 1;
            let q = rot_from_wxyz("r_sd", wxyz(msg)).unwrap();
            assert!(so3::distance(&q, &r) < 1e-12, "sample {k}");
            let pos = &msg["pose"]["position"];
            let pos = Vector3::new(
                pos["x"].as_f64().unwrap(),
                pos["y"].as_f64().unwrap(),
                pos["z"].as_f64().unwrap(),
            );
            assert!((pos - p).norm() < 1e-12);
            assert_eq!(msg["header"]["frame_id"], "iom_slave_base");
        } else {
            assert_eq!(v["topic"], "/iom/mapping");
            assert_eq!(k, got_map);
            got_map += 1;
            assert_eq!(msg["method"], "iom");
            assert_eq!(msg["seq"], u64::from(k) + 1);
            assert_eq!(msg["stale"], false);
            let t = msg["theta_min"].as_f64().unwrap();
            assert!((t - theta.unwrap()).abs() < 1e-12);
            assert_eq!(msg["kappa"], json!({"x":1.0,"y":0.0,"z":-0.0}));
            // d∠(R_s, R_sd): the ideal slave sits at the previous R_sd (identity before
            // the first), recomputed here from rotation matrices, not quaternions.
            let r_s = if k == 0 {
                Rot::identity()
            } else {
                exp[k as usize - 1].1
            };
            let d = msg["distance"].as_f64().unwrap();
            let d_exp = angle_between_matrices(&r_s, &r);
            assert!((d - d_exp).abs() < 1e-12, "sample {k}: {d} vs {d_exp}");
            assert!(msg["status"].is_string());
        }
    }
    assert_eq!((got_pose, got_map), (N, N));
    // The very first R_sd is the initial slave orientation (eq 30 at clutch time).
    assert!(so3::distance(&exp[0].1, &Rot::identity()) < 1e-12);
    let s = srv.handle.stats();
    assert_eq!(s.master_samples, u64::from(N));
    assert_eq!(s.dropped, 0);
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ros2_shapes_in_and_out() {
    let srv = start(loopback_config(), default_engine()).await;
    let mut ros2 = TestClient::connect(&srv.url()).await;
    ros2.subscribe("/iom/slave_pose", Some("geometry_msgs/msg/PoseStamped"))
        .await;
    let mut ros1 = TestClient::connect(&srv.url()).await;
    ros1.subscribe("/iom/slave_pose", Some("geometry_msgs/PoseStamped"))
        .await;
    ros1.sync().await;
    ros2.sync().await;
    let mut master = TestClient::connect(&srv.url()).await;
    master
        .send_json(json!({"op":"advertise","topic":"/iom/master_pose","type":"geometry_msgs/msg/PoseStamped"}))
        .await;
    let msg = json!({
        "header": {"stamp": {"sec": 42, "nanosec": 123456789}, "frame_id": "m"},
        "pose": {"position": {"x": 0.5, "y": 0, "z": 0}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}
    });
    master.send_json(publish("/iom/master_pose", msg)).await;
    let a = ros2.next_on("/iom/slave_pose").await;
    assert_eq!(a["header"]["stamp"], json!({"sec":42,"nanosec":123456789}));
    assert!(a["header"].get("seq").is_none());
    let b = ros1.next_on("/iom/slave_pose").await;
    assert_eq!(b["header"]["stamp"], json!({"secs":42,"nsecs":123456789}));
    assert_eq!(b["header"]["seq"], 0);
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn fixed_rate_mode_maps_the_latest_sample() {
    let cfg = ServerConfig {
        rate_hz: Some(200.0),
        node: NodeConfig {
            stale_timeout_ns: 2_000_000_000,
            ..Default::default()
        },
        ..loopback_config()
    };
    let srv = start(cfg, default_engine()).await;
    let mut sub = TestClient::connect(&srv.url()).await;
    sub.subscribe("/iom/slave_pose_desired", None).await;
    sub.sync().await;
    let mut master = TestClient::connect(&srv.url()).await;
    let (p, r) = sample(5);
    master
        .send_json(publish("/iom/master_pose", pose_msg(5, p.into(), xyzw(&r))))
        .await;
    // Several ticks of the same sample: same stamp, same R_sd (the slave is already there).
    let first = sub.next_on("/iom/slave_pose_desired").await;
    for _ in 0..5 {
        let m = sub.next_on("/iom/slave_pose_desired").await;
        assert_eq!(m["header"], first["header"]);
        let (a, b) = (wxyz(&m), wxyz(&first));
        for i in 0..4 {
            assert!((a[i] - b[i]).abs() < 1e-12);
        }
    }
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn relay_and_reclutch() {
    let srv = start(loopback_config(), default_engine()).await;
    let mut watcher = TestClient::connect(&srv.url()).await;
    watcher.subscribe("/iom/master_pose", None).await;
    watcher.subscribe("/app/note", None).await;
    watcher.subscribe("/iom/slave_pose_desired", None).await;
    watcher.sync().await;
    let mut master = TestClient::connect(&srv.url()).await;
    let q0 = xyzw(&so3::exp(&Vector3::new(0.0, 0.4, 0.0)));
    master
        .send_json(publish("/iom/master_pose", pose_msg(1, [0.0; 3], q0)))
        .await;
    let relayed = watcher.next_on("/iom/master_pose").await;
    assert_eq!(relayed["header"]["seq"], 1);
    let d1 = watcher.next_on("/iom/slave_pose_desired").await;
    // Unadvertised non-node topic: refused; advertised: relayed as-is.
    master
        .send_json(json!({"op":"publish","topic":"/app/note","msg":{"data":"x"},"id":"n1"}))
        .await;
    let st = master.next_status().await;
    assert_eq!(st["id"], "n1");
    master
        .send_json(json!({"op":"advertise","topic":"/app/note","type":"std_msgs/String"}))
        .await;
    master
        .send_json(json!({"op":"publish","topic":"/app/note","msg":{"data":"x"}}))
        .await;
    assert_eq!(watcher.next_on("/app/note").await, json!({"data":"x"}));
    // Move the master, then re-clutch: the next sample maps back to where the slave is.
    let q1 = xyzw(&so3::exp(&Vector3::new(0.0, 1.0, 0.3)));
    master
        .send_json(publish("/iom/master_pose", pose_msg(2, [0.0; 3], q1)))
        .await;
    let d2 = watcher.next_on("/iom/slave_pose_desired").await;
    assert_ne!(wxyz(&d1), wxyz(&d2));
    // The acknowledgement is at level info: ask for it.
    master
        .send_json(json!({"op":"set_level","level":"info"}))
        .await;
    master.send_json(publish("/iom/reclutch", json!({}))).await;
    let info = master.next_status().await;
    assert!(
        info["msg"].as_str().unwrap().contains("re-clutch"),
        "{info}"
    );
    let q2 = xyzw(&so3::exp(&Vector3::new(-0.7, 0.0, 0.0)));
    master
        .send_json(publish("/iom/master_pose", pose_msg(3, [0.0; 3], q2)))
        .await;
    let d3 = watcher.next_on("/iom/slave_pose_desired").await;
    let r2 = rot_from_wxyz("d2", wxyz(&d2)).unwrap();
    let r3 = rot_from_wxyz("d3", wxyz(&d3)).unwrap();
    assert!(so3::distance(&r2, &r3) < 1e-12);
    // Joint states set κ (eq 27) for the next sample.
    master
        .send_json(publish(
            "/iom/slave_joint_states",
            json!({"name":["q4","q5"],"position":[0.0, std::f64::consts::FRAC_PI_2]}),
        ))
        .await;
    let mut m = TestClient::connect(&srv.url()).await;
    m.subscribe("/iom/mapping", None).await;
    m.sync().await;
    master
        .send_json(publish("/iom/master_pose", pose_msg(4, [0.0; 3], q2)))
        .await;
    let rep = m.next_on("/iom/mapping").await;
    assert!(
        (rep["kappa"]["z"].as_f64().unwrap() + 1.0).abs() < 1e-15,
        "{rep}"
    );
    srv.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn session_engine_over_the_wire_matches_an_offline_session() {
    use iom_viz::net::engine::SessionEngine;
    use iom_viz::robot::TeleopMan;
    use iom_viz::session::{MasterSample, Session, SessionConfig, StepRecord};
    const K: u32 = 200;
    let engine = SessionEngine::new(
        SessionConfig::default(),
        Method::Iom,
        TeleopMan::HOME,
        SessionEngine::default_joint_names(),
    )
    .unwrap();
    let cfg = ServerConfig {
        client_queue: 4 * K as usize,
        ..loopback_config()
    };
    let srv = start(cfg, Box::new(engine)).await;
    let mut sub = TestClient::connect(&srv.url()).await;
    sub.subscribe("/iom/slave_pose_desired", None).await;
    sub.subscribe("/iom/slave_pose", None).await;
    sub.sync().await;
    let reader = tokio::spawn(async move {
        let mut v = Vec::new();
        while v.len() < 2 * K as usize {
            v.push(sub.recv().await);
        }
        v
    });
    let script = iom_viz::session::script::free_motion();
    let mut master = TestClient::connect(&srv.url()).await;
    let mut offline =
        Session::new(SessionConfig::default(), &[Method::Iom], TeleopMan::HOME).unwrap();
    let mut exp = Vec::new();
    for k in 0..K {
        // 1 kHz stamps: t = k ms, exactly representable in the stamp.
        let t = f64::from(k) * 1e-3;
        let m = script.sample(t);
        let q = xyzw(&m.r);
        let msg = json!({
            "header": {"seq": k, "stamp": {"secs": 0, "nsecs": k * 1_000_000}, "frame_id": ""},
            "pose": {"position": {"x": m.p.x, "y": m.p.y, "z": m.p.z},
                     "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}}
        });
        master.send_json(publish("/iom/master_pose", msg)).await;
        // The core's own result from the same bits the server parsed.
        let r = rot_from_wxyz("r", [q[3], q[0], q[1], q[2]]).unwrap();
        let s = MasterSample {
            t: f64::from(k * 1_000_000) * 1e-9,
            p: m.p,
            r,
        };
        let mut rec = None;
        offline
            .step_with(&s, &mut |_: usize, r: &StepRecord| rec = Some(*r))
            .unwrap();
        exp.push(rec.unwrap());
    }
    let frames = reader.await.unwrap();
    let mut n = 0;
    for v in frames {
        let msg = &v["msg"];
        let k = msg["header"]["seq"].as_u64().unwrap() as usize;
        let got = rot_from_wxyz("got", wxyz(msg)).unwrap();
        let want = if v["topic"] == "/iom/slave_pose_desired" {
            exp[k].r_sd
        } else {
            exp[k].r_s
        };
        assert!(
            so3::distance(&got, &want) < 1e-12,
            "{} sample {k}",
            v["topic"]
        );
        n += 1;
    }
    assert_eq!(n, 2 * K);
    srv.stop().await;
}
