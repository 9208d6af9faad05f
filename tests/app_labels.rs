//! Labels and touch in the 3D views under egui_kittest on lavapipe.
//!
//! Labels: every view the app draws (the ball view with and without Lemma 1, the frames
//! view, the robot view of the Teleop-Man with three lanes, the SO-100's URDF view; replay
//! mode draws these same views), in the whole app at two window sizes: no two label rects
//! overlap, every label lies inside its view, none is dropped for want of room (only a
//! label off the view or larger than it is left out), and a
//! label away from where it asked has a leader line. Checked on the rects the views
//! painted (`shown_labels`), not by calling the layout again.
//!
//! Touch: the events eframe's web runner sends for fingers (each finger as
//! `egui::Event::Touch`, the first one also as the primary pointer): one finger orbits,
//! a pinch zooms without orbiting, and a finger grabs the gizmo's ring with no hover before.
#![cfg(feature = "app")]

#[path = "app_support/mod.rs"]
mod app_support;

use app_support::{app_harness, view_harness};
use eframe::egui;
use egui_kittest::Harness;
use iom_viz::app::testing::label_layout::{DropReason, Placement, overlap_area};
use iom_viz::app::testing::{IomApp, Mode, shown_labels, urdf_load};
use iom_viz::geometry::{Method, so3};
use nalgebra::Vector3;

/// The whole app's window sizes. At 800 points wide the side panels leave the views no
/// width at all (every label is then dropped as too large, which the layout reports), so
/// the smaller size is 1024 × 640, where the views are narrow (about 200 points); each
/// view is also checked alone in an 800 × 560 window.
const SIZES: [[f32; 2]; 2] = [[1280.0, 800.0], [1024.0, 640.0]];

/// The window of the views drawn alone.
const ALONE: [f32; 2] = [800.0, 560.0];

/// Check the labels the view `name` drew last frame; returns how many it showed.
fn check_view(h: &Harness<'static, IomApp>, name: &str, case: &str) -> usize {
    let id = egui::Id::new(("iom_view", name));
    let shown = shown_labels(&h.ctx, id)
        .unwrap_or_else(|| panic!("{case}: the {name} view drew no labels"));
    let view = shown.view;
    let mut rects = Vec::new();
    for l in &shown.labels {
        match l.placement {
            Placement::Placed { rect, leader } => {
                assert!(
                    rect.min.x >= view.min.x
                        && rect.min.y >= view.min.y
                        && rect.max.x <= view.max.x
                        && rect.max.y <= view.max.y,
                    "{case}, {name}: {:?} at {rect:?} leaves the view {view:?}",
                    l.text
                );
                // The layout's own rule, restated: a label farther from its anchor than
                // it asked (beyond 2 points) has a leader line from the anchor.
                let d = |r: egui::Rect| (r.clamp(l.request.anchor) - l.request.anchor).length();
                let asked = egui::Rect::from_min_size(
                    l.request.anchor + egui::vec2(l.request.offset.x, l.request.offset.y)
                        - egui::vec2(0.0, l.request.size.y),
                    l.request.size,
                );
                assert_eq!(
                    leader.is_some(),
                    d(rect) > d(asked) + 2.0,
                    "{case}, {name}: {:?}",
                    l.text
                );
                rects.push((l.text.as_str(), rect));
            }
            Placement::Dropped(why) => {
                // Only a label whose anchor is off the view, or one wider or taller than
                // the view less the layout's margin (4 points a side), may be left out.
                let too_large =
                    l.request.size.x > view.width() - 8.0 || l.request.size.y > view.height() - 8.0;
                let ok = match why {
                    DropReason::AnchorOutside => !view.contains(l.request.anchor),
                    DropReason::TooLarge => too_large,
                    DropReason::NotFinite | DropReason::NoRoom => false,
                };
                assert!(
                    ok,
                    "{case}, {name}: {:?} of {:?} dropped from {view:?} ({why:?})",
                    l.text, l.request.size
                );
            }
        }
    }
    for (i, (ta, a)) in rects.iter().enumerate() {
        for (tb, b) in &rects[i + 1..] {
            assert_eq!(
                overlap_area(a, b),
                0.0,
                "{case}, {name}: {ta:?} at {a:?} overlaps {tb:?} at {b:?}"
            );
        }
    }
    rects.len()
}

/// The master pitched down to near the wrist's limit and turned about x, so the three
/// lanes' wrists part and the limit label shows (as in the robot view's snapshot).
fn part_the_lanes(app: &mut IomApp) {
    app.set_robot_lanes(Method::Iom, true);
    app.robot.sim.advance(0.01, &mut ());
    let (p, r) = app.robot.sim.master_world();
    app.robot.sim.set_master_world(
        p + Vector3::new(-0.05, -0.08, 0.06),
        so3::exp(&Vector3::new(0.5, -1.9, -0.3)) * r,
    );
    for _ in 0..10 {
        app.robot.sim.advance(0.1, &mut ());
    }
    app.robot.sim.paused = true;
}

#[test]
fn geometry_views_labels_stay_inside_and_apart() {
    for size in SIZES {
        for lemma in [false, true] {
            let mut h = app_harness(size);
            h.state_mut().geometry.lemma = lemma;
            h.run_steps(3);
            let case = format!("geometry mode {size:?}, lemma {lemma}");
            assert!(check_view(&h, "ball", &case) >= 8, "{case}");
            assert!(check_view(&h, "frames", &case) >= 3, "{case}");
        }
    }
    for lemma in [false, true] {
        let mut app = IomApp::default();
        app.geometry.lemma = lemma;
        let mut h = view_harness(app, ALONE, IomApp::ball_view_ui);
        h.run_steps(2);
        assert!(check_view(&h, "ball", &format!("ball view alone, lemma {lemma}")) >= 8);
    }
    let mut h = view_harness(IomApp::default(), ALONE, IomApp::frames_view_ui);
    h.run_steps(2);
    assert!(check_view(&h, "frames", "frames view alone") >= 3);
}

#[test]
fn robot_view_labels_stay_inside_and_apart() {
    for size in SIZES {
        let mut h = app_harness(size);
        h.run_steps(1);
        {
            let app = h.state_mut();
            app.mode = Mode::Robot;
            part_the_lanes(app);
        }
        h.run_steps(3);
        let case = format!("robot mode, three lanes, {size:?}");
        assert!(check_view(&h, "robot", &case) >= 6, "{case}");
        check_view(&h, "ball", &case);
        check_view(&h, "frames", &case);
    }
    let mut app = IomApp {
        mode: Mode::Robot,
        ..Default::default()
    };
    part_the_lanes(&mut app);
    let mut h = view_harness(app, ALONE, IomApp::robot_view_ui);
    h.run_steps(2);
    assert!(check_view(&h, "robot", "robot view alone") >= 6);
}

#[test]
fn urdf_view_labels_stay_inside_and_apart() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/robots/so100/so100.urdf"
    );
    for size in SIZES {
        let mut h = app_harness(size);
        h.run_steps(1);
        {
            let app = h.state_mut();
            app.mode = Mode::Robot;
            app.robot.urdf_loaded(Ok(
                urdf_load::load_path(path, &[]).expect("the SO-100 loads")
            ));
        }
        h.run_steps(3);
        let case = format!("SO-100, {size:?}");
        assert!(check_view(&h, "robot", &case) >= 3, "{case}");
    }
    let mut app = IomApp {
        mode: Mode::Robot,
        ..Default::default()
    };
    app.robot.urdf_loaded(Ok(
        urdf_load::load_path(path, &[]).expect("the SO-100 loads")
    ));
    let mut h = view_harness(app, ALONE, IomApp::robot_view_ui);
    h.run_steps(2);
    assert!(check_view(&h, "robot", "SO-100 alone") >= 3);
}

/// The view alone in a 640 × 560 panel: its 3D area (central panel margin 8, header 24).
fn view_rect() -> egui::Rect {
    egui::Rect::from_min_max(egui::pos2(8.0, 32.0), egui::pos2(632.0, 552.0))
}

/// One finger event as eframe's web runner sends it: the touch, and for finger 0 (the
/// primary touch) the pointer events too.
fn finger(h: &mut Harness<'static, IomApp>, id: u64, phase: egui::TouchPhase, pos: egui::Pos2) {
    h.event(egui::Event::Touch {
        device_id: egui::TouchDeviceId(1),
        id: egui::TouchId(id),
        phase,
        pos,
        force: None,
    });
    if id != 0 {
        return;
    }
    let button = |pressed| egui::Event::PointerButton {
        pos,
        button: egui::PointerButton::Primary,
        pressed,
        modifiers: egui::Modifiers::NONE,
    };
    match phase {
        egui::TouchPhase::Start => h.event(button(true)),
        egui::TouchPhase::Move => h.event(egui::Event::PointerMoved(pos)),
        egui::TouchPhase::End | egui::TouchPhase::Cancel => {
            h.event(button(false));
            h.event(egui::Event::PointerGone);
        }
    }
}

/// Two fingers about `c`, `from` apart, moved to `to` apart in `steps` frames.
fn pinch(h: &mut Harness<'static, IomApp>, c: egui::Pos2, from: f32, to: f32, steps: usize) {
    let at = |d: f32| [c - egui::vec2(0.5 * d, 0.0), c + egui::vec2(0.5 * d, 0.0)];
    let [a, b] = at(from);
    finger(h, 0, egui::TouchPhase::Start, a);
    finger(h, 1, egui::TouchPhase::Start, b);
    h.run_steps(1);
    for k in 1..=steps {
        let [a, b] = at(from + (to - from) * k as f32 / steps as f32);
        finger(h, 0, egui::TouchPhase::Move, a);
        finger(h, 1, egui::TouchPhase::Move, b);
        h.run_steps(1);
    }
    let [a, b] = at(to);
    finger(h, 1, egui::TouchPhase::End, b);
    finger(h, 0, egui::TouchPhase::End, a);
    h.run_steps(2);
}

#[test]
fn pinch_zooms_the_ball_view_without_orbiting() {
    let mut h = view_harness(IomApp::default(), [640.0, 560.0], IomApp::ball_view_ui);
    h.run_steps(2);
    let c0 = h.state().geometry.ball_cam;
    pinch(&mut h, view_rect().center(), 80.0, 240.0, 8);
    let c1 = h.state().geometry.ball_cam;
    // Fingers spread threefold: the camera comes threefold closer (up to its clamp).
    let ratio = c0.distance / c1.distance;
    assert!(
        (ratio - 3.0).abs() < 0.3 || c1.distance == 1.0,
        "{c0:?} -> {c1:?}"
    );
    assert_eq!(
        (c1.yaw, c1.pitch),
        (c0.yaw, c0.pitch),
        "a pinch does not orbit"
    );
    pinch(&mut h, view_rect().center(), 240.0, 120.0, 6);
    let c2 = h.state().geometry.ball_cam;
    let back = c2.distance / c1.distance;
    assert!((back - 2.0).abs() < 0.2, "{c1:?} -> {c2:?}");
    assert_eq!((c2.yaw, c2.pitch), (c0.yaw, c0.pitch));
}

#[test]
fn one_finger_orbits_the_ball_view() {
    let mut h = view_harness(IomApp::default(), [640.0, 560.0], IomApp::ball_view_ui);
    h.run_steps(2);
    let c0 = h.state().geometry.ball_cam;
    let p0 = view_rect().center() + egui::vec2(-150.0, 120.0);
    finger(&mut h, 0, egui::TouchPhase::Start, p0);
    h.run_steps(1);
    for k in 1..=10 {
        finger(
            &mut h,
            0,
            egui::TouchPhase::Move,
            p0 + egui::vec2(12.0 * k as f32, -4.0 * k as f32),
        );
        h.run_steps(1);
    }
    finger(
        &mut h,
        0,
        egui::TouchPhase::End,
        p0 + egui::vec2(120.0, -40.0),
    );
    h.run_steps(2);
    let c1 = h.state().geometry.ball_cam;
    assert!(c1.yaw < c0.yaw - 0.5, "{c0:?} -> {c1:?}");
    assert!(c1.pitch < c0.pitch - 0.1, "{c0:?} -> {c1:?}");
    assert_eq!(c1.distance, c0.distance);
}

/// A finger lands on the frames view gizmo's view ring (no hover before, as on a touch
/// screen) and drags it round: R_m turns, R_s stays.
#[test]
fn a_finger_grabs_the_gizmo() {
    let app = IomApp::default();
    let (r_m0, r_s0) = (app.geometry.inputs.r_m, app.geometry.inputs.r_s);
    let mut h = view_harness(app, [640.0, 560.0], IomApp::frames_view_ui);
    h.run_steps(2);
    let c = view_rect().center();
    let r = 85.0;
    let at = |a: f32| c + r * egui::vec2(a.cos(), a.sin());
    finger(&mut h, 0, egui::TouchPhase::Start, at(0.0));
    h.run_steps(1);
    for k in 1..=12 {
        finger(&mut h, 0, egui::TouchPhase::Move, at(k as f32 / 12.0 * 1.2));
        h.run_steps(1);
    }
    finger(&mut h, 0, egui::TouchPhase::End, at(1.2));
    h.run_steps(2);
    let st = h.state();
    let moved = so3::distance(&st.geometry.inputs.r_m, &r_m0);
    assert!(moved > 0.2, "R_m moved by {moved} rad");
    assert_eq!(st.geometry.inputs.r_s, r_s0, "the gizmo edits R_m only");
}
