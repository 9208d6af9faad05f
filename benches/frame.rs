//! CPU cost of one app frame, headless: geometry (`Derived::compute`), building each
//! view's 3D scene, and the whole UI (panels, plot, 3D labels, gizmo) laid out and
//! tessellated by egui; no GPU, so the paint callbacks are emitted but not executed. Read every
//! number against `baseline/empty_frame` (an egui frame with an empty panel) measured in
//! the same run. Run: `cargo bench --bench frame`, then
//! `python3 benches/table.py frame baseline/empty_frame`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use eframe::egui;
use iom_viz::app::testing::{Derived, Emphasis, Inputs, IomApp, Mode, ball_view, frames_view};
use iom_viz::geometry::FopOptions;
use iom_viz::session::driver::{Drive, ScriptChoice};

#[path = "support/mod.rs"]
mod support;
use support::frame;

fn benches(c: &mut Criterion) {
    let inputs = Inputs::default();
    let opts = FopOptions::default();
    let d = Derived::compute(&inputs, &opts, None);
    let e = Emphasis::normal(egui::Color32::BLACK);

    let mut g = c.benchmark_group("frame");
    g.sample_size(30)
        .measurement_time(std::time::Duration::from_secs(4));
    let ctx = egui::Context::default();
    support::bench_empty_frame(&mut g, &ctx);
    g.bench_function("geometry/derived", |b| {
        b.iter(|| Derived::compute(black_box(&inputs), &opts, None))
    });
    g.bench_function("scene/ball", |b| {
        b.iter(|| ball_view::build(black_box(&d), false, &e))
    });
    g.bench_function("scene/ball_lemma", |b| {
        b.iter(|| ball_view::build(black_box(&d), true, &e))
    });
    g.bench_function("scene/frames", |b| {
        b.iter(|| frames_view::build(black_box(&inputs), &d, &e))
    });
    for (name, lesson_step) in [("frame/app", None), ("frame/app_lesson", Some(5))] {
        let ctx = egui::Context::default();
        let mut app = IomApp::default();
        // As if a renderer were installed: the views then also emit their paint
        // callbacks, lay out their labels and run the gizmo (the GPU work itself is not
        // measured: there is no GPU here).
        app.shell.has_renderer = true;
        if let Some(i) = lesson_step {
            app.geometry.enter_lesson_step(i);
        }
        // Warm up fonts and layout caches like a running app.
        for _ in 0..3 {
            frame(&ctx, |ui| app.ui(ui));
        }
        g.bench_function(name, |b| {
            b.iter(|| {
                // Recompute the geometry each frame, as a drag of R_m would.
                app.recompute();
                frame(&ctx, |ui| app.ui(ui))
            })
        });
    }
    // Robot mode with IOM, DMM and EPDM-x side by side on a moving master: each frame
    // advances the 1 kHz simulation by the frame's dt (1/60 s: ~17 steps × 3 lanes), links
    // the geometry views, builds the robot, ball and frames scenes and lays out the panel.
    {
        let ctx = egui::Context::default();
        let mut app = IomApp::default();
        app.shell.has_renderer = true;
        app.mode = Mode::Robot;
        app.set_robot_lanes(iom_viz::geometry::Method::Iom, true);
        app.robot
            .sim
            .set_drive(Drive::Script(ScriptChoice::Rotations(
                iom_viz::robot::Configuration::Two,
            )));
        app.robot.sim.paused = false;
        for _ in 0..3 {
            frame(&ctx, |ui| app.ui(ui));
        }
        g.bench_function("scene/robot_side_by_side", |b| {
            b.iter(|| iom_viz::app::testing::robot_view::build(black_box(&app.robot.sim), &e))
        });
        g.bench_function("frame/robot_side_by_side", |b| {
            b.iter(|| {
                // Loop the script so that every frame steps.
                if app.robot.sim.finished() {
                    app.robot.sim.seek(0.0, &mut ());
                    app.robot.sim.paused = false;
                }
                frame(&ctx, |ui| app.ui(ui))
            })
        });
        // The same with the live plots open (3 lanes × 3 plots, 10 s window), the history
        // fed by the simulation: the lecture / debugging layout.
        app.plots.open = true;
        for _ in 0..3 {
            frame(&ctx, |ui| app.ui(ui));
        }
        g.bench_function("frame/robot_side_by_side_plots", |b| {
            b.iter(|| {
                if app.robot.sim.finished() {
                    app.history.clear();
                    app.robot.sim.seek(0.0, &mut app.history);
                    app.robot.sim.paused = false;
                }
                frame(&ctx, |ui| app.ui(ui))
            })
        });
    }
    // The SO-100 from its URDF (13 STL visuals, ~60k triangles) against the Teleop-Man,
    // one IOM lane each on the same manual master: the robot scene alone (every cached
    // mesh moved to its link's pose) and the whole robot-mode frame.
    {
        let urdf = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/assets/robots/so100/so100.urdf"
        );
        let scene = iom_viz::app::testing::urdf_load::load_path(urdf, &[]).expect("SO-100");
        for (name, so100) in [("teleop_man", false), ("so100", true)] {
            let ctx = egui::Context::default();
            let mut app = IomApp::default();
            app.shell.has_renderer = true;
            app.mode = Mode::Robot;
            if so100 {
                app.robot.urdf_loaded(Ok(scene.clone()));
            }
            for _ in 0..3 {
                frame(&ctx, |ui| app.ui(ui));
            }
            assert_eq!(app.robot.driven_urdf().is_some(), so100);
            g.bench_function(format!("scene/robot_{name}"), |b| {
                b.iter(|| match app.robot.driven_urdf() {
                    Some(u) => {
                        iom_viz::app::testing::urdf_view::build(black_box(&app.robot.sim), u, &e)
                    }
                    None => iom_viz::app::testing::robot_view::build(black_box(&app.robot.sim), &e),
                })
            });
            g.bench_function(format!("frame/robot_{name}"), |b| {
                b.iter(|| frame(&ctx, |ui| app.ui(ui)))
            });
        }
    }
    g.finish();
}

criterion_group!(frame_benches, benches);
criterion_main!(frame_benches);
