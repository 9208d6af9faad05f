//! CPU cost of the live plots: recording into the [`History`], min/max
//! decimation of one line, and a whole headless frame of the plots panel with three lanes
//! (DMM, EPDM-x, IOM: 3 × 3 plots, 3 × 11 lines) for a 10 s and a 60 s window, laid out
//! and tessellated by egui, over unchanged data and while following a running session. Read every number against `baseline/empty_frame` measured in
//! the same run. Run: `cargo bench --bench plots`, then
//! `python3 benches/table.py plots baseline/empty_frame`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use eframe::egui;
use iom_viz::app::testing::PlotsPanel;
use iom_viz::geometry::{EpdmAxis, Method};
use iom_viz::session::history::{self, History, Series};
use iom_viz::session::script;
use iom_viz::session::{Session, SessionConfig, StepSink};

#[path = "support/mod.rs"]
mod support;
use support::frame;

fn benches(c: &mut Criterion) {
    let methods = [Method::Dmm, Method::Epdm(EpdmAxis::X), Method::Iom];
    let s = script::free_motion();
    // 60 s of data: the free-motion script (23.4 s) run back to back, times continued.
    let mut h = History::new(&methods, history::DEFAULT_CAPACITY);
    let mut session = Session::new(SessionConfig::default(), &methods, s.q0).unwrap();
    let mut rec = None;
    for k in 0..history::DEFAULT_CAPACITY {
        let t = k as f64 * 1e-3;
        let mut sample = s.sample(t % s.duration());
        sample.t = t;
        session.step_with(&sample, &mut h).unwrap();
        rec.get_or_insert(*session.lanes()[2].last().unwrap());
    }
    let rec = rec.unwrap();

    let mut g = c.benchmark_group("plots");
    g.sample_size(30)
        .measurement_time(std::time::Duration::from_secs(3));
    let ctx = egui::Context::default();
    support::bench_empty_frame(&mut g, &ctx);
    g.bench_function("history/record_3_lanes", |b| {
        let mut hh = History::new(&methods, 1000);
        let mut r = rec;
        b.iter(|| {
            r.t += 1e-3;
            for lane in 0..3 {
                hh.record(lane, black_box(&r));
            }
        })
    });
    let w = h.window(2, 0.0, 60.0);
    assert_eq!(w.len(), history::DEFAULT_CAPACITY);
    g.bench_function("decimate/60k_to_2000", |b| {
        b.iter(|| w.decimated(black_box(Series::Track(0)), 2000).len())
    });
    // What one lane's row of the default columns needs: 11 series, ~2 points per pixel.
    let row = [
        Series::Track(0),
        Series::Track(1),
        Series::Track(2),
        Series::KappaBar(0),
        Series::KappaBar(1),
        Series::KappaBar(2),
        Series::Bias(0),
        Series::Bias(1),
        Series::Bias(2),
        Series::ThetaMin,
        Series::Margin,
    ];
    g.bench_function("decimate/60k_11_series_to_800", |b| {
        b.iter(|| w.decimated_many(black_box(&row), 800).len())
    });
    for (name, window) in [
        ("frame/plots_3_lanes_10s", 10.0),
        ("frame/plots_3_lanes_60s", 60.0),
    ] {
        let ctx = egui::Context::default();
        let mut p = PlotsPanel::default();
        p.window_s = window;
        let mut draw = |ui: &mut egui::Ui| {
            egui::CentralPanel::default().show_inside(ui, |ui| {
                p.ui(ui, &h);
            });
        };
        for _ in 0..3 {
            frame(&ctx, &mut draw);
        }
        g.bench_function(name, |b| b.iter(|| frame(&ctx, &mut draw)));
    }
    // Following a running session: 16 steps of every lane per frame (1 kHz at 60 frames/s),
    // so the window slides and every plot's data change each frame. The steps alone are
    // `session/step_16`, to subtract.
    let mut live = h.clone();
    let mut t_live = history::DEFAULT_CAPACITY as f64 * 1e-3;
    let mut step16 = |hist: &mut History| {
        for _ in 0..16 {
            t_live += 1e-3;
            let mut sample = s.sample(t_live % s.duration());
            sample.t = t_live;
            session.step_with(&sample, hist).unwrap();
        }
    };
    let mut spare = h.clone();
    g.bench_function("session/step_16", |b| b.iter(|| step16(&mut spare)));
    {
        let ctx = egui::Context::default();
        let mut p = PlotsPanel::default();
        p.window_s = 10.0;
        for _ in 0..3 {
            frame(&ctx, |ui| {
                egui::CentralPanel::default().show_inside(ui, |ui| p.ui(ui, &live));
            });
        }
        g.bench_function("frame/plots_3_lanes_10s_following", |b| {
            b.iter(|| {
                step16(&mut live);
                frame(&ctx, |ui| {
                    egui::CentralPanel::default().show_inside(ui, |ui| p.ui(ui, &live));
                })
            })
        });
    }
    g.finish();
}

criterion_group!(plots, benches);
criterion_main!(plots);
