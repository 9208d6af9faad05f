//! A URDF arm in robot mode under egui_kittest on lavapipe: the SO-100 with its STL
//! meshes and material colours in the robot view (a snapshot), `?urdf=` loading it, a
//! missing mesh drawn as a placeholder and said in the banner, and a bad URDF's error.
//! `UPDATE_SNAPSHOTS=1 cargo test --test app_urdf` refreshes the snapshot (look at it
//! before committing).
#![cfg(feature = "app")]

#[path = "app_support/mod.rs"]
mod app_support;

use app_support::view_harness;
use iom_viz::app::testing::{IomApp, Mode, urdf_load};

const SO100: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/robots/so100/so100.urdf"
);

fn robot_app() -> IomApp {
    IomApp {
        mode: Mode::Robot,
        ..Default::default()
    }
}

#[test]
fn snapshot_so100_with_meshes() {
    let mut app = robot_app();
    let scene = urdf_load::load_path(SO100, &[]).expect("the SO-100 loads");
    assert_eq!(scene.placeholders(), 0);
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    assert!(scene.triangles() > 55_000, "{}", scene.triangles());
    app.robot.urdf_loaded(Ok(scene));
    let mut h = view_harness(app, [640.0, 560.0], IomApp::robot_view_ui);
    h.run_steps(2);
    assert!(
        h.state().shell.messages.is_empty(),
        "{:?}",
        h.state().shell.messages
    );
    h.snapshot("urdf_so100");
}

#[test]
fn urdf_query_loads_the_arm_into_robot_mode() {
    let mut app = IomApp::default();
    app.apply_query(&format!("urdf={}", SO100.replace('/', "%2F")));
    assert_eq!(app.mode, Mode::Robot);
    let mut h = view_harness(app, [320.0, 280.0], IomApp::robot_view_ui);
    h.run_steps(1);
    let st = h.state();
    let u = st.robot.urdf.as_ref().expect("loaded on the first frame");
    assert_eq!(u.arm.chain.name, "so_arm100");
    assert_eq!(u.visuals.visual_count(), 13);
    assert_eq!(u.arm.source, SO100);
}

#[test]
fn missing_mesh_is_a_placeholder_said_in_the_banner() {
    let dir = std::env::temp_dir().join(format!("iom_urdf_missing_{}", std::process::id()));
    std::fs::create_dir_all(dir.join("assets")).unwrap();
    let src = std::path::Path::new(SO100).parent().unwrap().join("assets");
    for e in std::fs::read_dir(&src).unwrap() {
        let e = e.unwrap();
        if e.file_name() != "Upper_Arm.stl" {
            std::fs::copy(e.path(), dir.join("assets").join(e.file_name())).unwrap();
        }
    }
    let urdf = dir.join("so100.urdf");
    std::fs::copy(SO100, &urdf).unwrap();
    let mut app = robot_app();
    app.robot.request_urdf(&urdf.display().to_string());
    let mut h = view_harness(app, [320.0, 280.0], IomApp::robot_view_ui);
    h.run_steps(1);
    let st = h.state();
    let u = st
        .robot
        .urdf
        .as_ref()
        .expect("loaded despite the missing mesh");
    assert_eq!(u.placeholders(), 1);
    assert_eq!(st.shell.messages.len(), 1, "{:?}", st.shell.messages);
    let m = &st.shell.messages[0];
    assert!(
        m.contains("upper_arm") && m.contains("assets/Upper_Arm.stl") && m.contains("not found"),
        "{m}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_urdf_is_said_and_leaves_the_teleop_man() {
    let dir = std::env::temp_dir().join(format!("iom_urdf_bad_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(SO100).unwrap().replacen(
        "<origin xyz=\"0 -0.0452 0.0165\"",
        "<origin xyz=\"0 -0.0452 high\"",
        1,
    );
    let urdf = dir.join("bad.urdf");
    std::fs::write(&urdf, text).unwrap();
    let mut app = robot_app();
    app.robot.request_urdf(&urdf.display().to_string());
    app.robot.request_urdf("/nowhere/robot.urdf");
    let mut h = view_harness(app, [320.0, 280.0], IomApp::robot_view_ui);
    h.run_steps(1);
    assert!(h.state().robot.urdf.is_none());
    let err = h.state().robot.urdf_loader.error.clone().unwrap();
    assert!(err.contains("cannot read /nowhere/robot.urdf"), "{err}");
    h.state_mut()
        .robot
        .request_urdf(&urdf.display().to_string());
    h.run_steps(1);
    let st = h.state();
    assert!(st.robot.urdf.is_none());
    let m = st.shell.messages.last().unwrap();
    assert!(
        m.starts_with("URDF: ") && m.contains("not a readable URDF"),
        "{m}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The SO-100 driven through the robot view's gizmo with IOM: a drag of the master moves
/// it, the arm's wrist follows, and IOM's R_sd stays on γ(θ) = R_m exp(θκ).
#[test]
fn gizmo_drives_the_so100_with_iom() {
    use egui_kittest::kittest::Queryable as _;
    let mut app = robot_app();
    app.robot.urdf_loaded(urdf_load::load_path(SO100, &[]));
    let mut h = view_harness(app, [640.0, 560.0], IomApp::robot_view_ui);
    h.run_steps(2);
    let _ = h.get_by_label("so_arm100 (URDF)");
    let st = h.state();
    assert_eq!(st.robot.sim.config().model.name(), "so_arm100");
    assert_eq!(st.robot.sim.methods(), [iom_viz::geometry::Method::Iom]);
    let (p0, _) = st.robot.sim.master_world();
    let s0 = st.robot.sim.session().slave_pose(0).unwrap();
    assert!((p0 - s0.p).norm() < 1e-9, "clutched at the SO-100's tip");
    // The master's place on screen, then a drag from it 40 px left and 30 px up.
    let v = IomApp::robot_view_area(eframe::egui::Rect::from_min_max(
        eframe::egui::pos2(8.0, 8.0),
        eframe::egui::pos2(632.0, 552.0),
    ));
    let m = st.robot.cam.clip_from_world(v.width() / v.height());
    let c = iom_viz::app::testing::camera::project(&m, v, [p0.x as f32, p0.y as f32, p0.z as f32])
        .expect("master in front");
    let to = c + eframe::egui::vec2(-40.0, -30.0);
    h.hover_at(c);
    h.run_steps(2);
    h.drag_at(c);
    h.run_steps(1);
    for k in 1..=10 {
        h.hover_at(c + (to - c) * (k as f32 / 10.0));
        h.run_steps(1);
    }
    h.drop_at(to);
    h.run_steps(1);
    let (p1, _) = h.state().robot.sim.master_world();
    assert!(h.state().robot.gizmo_moves > 0);
    assert!(
        (p1 - p0).norm() > 0.01,
        "master moved {} m",
        (p1 - p0).norm()
    );
    // Settle (8 frames = 2 s simulated): the tip comes to the master (within the arm's
    // reach: the drag is a few centimetres), and IOM never left γ(θ).
    h.run_steps(8);
    let st = h.state();
    let s1 = st.robot.sim.session().slave_pose(0).unwrap();
    assert!((s1.p - s0.p).norm() > 0.005, "the SO-100 moved");
    assert!(
        (s1.p - p1).norm() < 0.3 * (p1 - p0).norm(),
        "tip {:?} master {p1:?}",
        s1.p
    );
    let sum = st.robot.sim.summaries()[0];
    assert!(
        sum.kappa_max <= 1e-9,
        "IOM R_sd left γ(θ): {} rad",
        sum.kappa_max
    );
}

/// `iom-viz --urdf ARM --package-path DIR`: the arm loads into robot mode on the first
/// frame, its `package://` meshes found under the given folder (and only there).
#[test]
fn start_options_load_the_arm_with_its_package_path() {
    let dir = std::env::temp_dir().join(format!("iom_urdf_package_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = dir.join("arm.urdf");
    let text = std::fs::read_to_string(SO100).unwrap();
    std::fs::write(
        &urdf,
        text.replace("filename=\"assets/", "filename=\"package://so100/assets/"),
    )
    .unwrap();
    let robots = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/robots");
    for (package_paths, placeholders) in [(vec![], 13), (vec![robots.to_string()], 0)] {
        let mut app = IomApp::default();
        app.apply_start(&iom_viz::app::NativeStart {
            urdf: Some(urdf.display().to_string()),
            package_paths,
            ..Default::default()
        });
        assert_eq!(app.mode, Mode::Robot);
        let mut h = view_harness(app, [320.0, 280.0], IomApp::robot_view_ui);
        h.run_steps(1);
        let u = h
            .state()
            .robot
            .urdf
            .as_ref()
            .expect("loaded on the first frame");
        assert_eq!(u.arm.chain.name, "so_arm100");
        assert_eq!(u.placeholders(), placeholders);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
