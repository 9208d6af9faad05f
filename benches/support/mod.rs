//! Shared by the app's frame benchmarks: one headless 1280×800 egui frame, tessellated as
//! eframe would before painting.

use eframe::egui;

/// The raw input of a 1280×800 window with no events.
pub fn input() -> egui::RawInput {
    egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(1280.0, 800.0),
        )),
        ..Default::default()
    }
}

/// Run one full frame of `f` and tessellate it; returns the number of clipped meshes.
pub fn frame(ctx: &egui::Context, mut f: impl FnMut(&mut egui::Ui)) -> usize {
    let out = ctx.run_ui(input(), |ui| f(ui));
    ctx.tessellate(out.shapes, out.pixels_per_point).len()
}

/// `baseline/empty_frame`: an egui frame with one label in an empty panel, the unit every
/// frame benchmark is read against (measured in the same run).
pub fn bench_empty_frame(
    g: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    ctx: &egui::Context,
) {
    g.bench_function("baseline/empty_frame", |b| {
        b.iter(|| {
            frame(ctx, |ui| {
                egui::CentralPanel::default().show_inside(ui, |ui| {
                    ui.label("empty");
                });
            })
        })
    });
}
