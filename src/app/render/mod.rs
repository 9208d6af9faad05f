//! Everything the app draws with: the 3D renderer (a CPU [`Scene3d`] per view, painted by
//! the wgpu pipeline of [`gpu`], its labels placed by [`label_layout`]), the orbit
//! [`camera`], the conversions to the transform gizmo ([`gizmo`]) and the [`palette`]
//! that holds every colour of the app.

pub mod camera;
pub mod gizmo;
pub mod gpu;
pub mod label_layout;
pub mod palette;
pub mod scene;

use eframe::egui;

pub use gpu::{install, show};
pub use scene::{MarkerStyle, Scene3d};

/// A 3D view's header row in `header`: the title (cut short with "…" when the view is
/// too narrow for it), the "Reset camera" button, then `extra` in small type where there
/// is room, all clipped to `header`, so that a narrow view's header never runs into the
/// next view's. `true` when the button was clicked.
pub fn view_header(
    ui: &mut egui::Ui,
    header: egui::Rect,
    title: &str,
    extra: Option<&str>,
) -> bool {
    ui.set_clip_rect(header.intersect(ui.clip_rect()));
    let mut reset = false;
    ui.horizontal(|ui| {
        // `small_button`'s look: body text, no vertical padding.
        let button = egui::Button::new("Reset camera").small();
        let button_w = egui::WidgetText::from("Reset camera")
            .into_galley(
                ui,
                Some(egui::TextWrapMode::Extend),
                f32::INFINITY,
                egui::TextStyle::Body,
            )
            .size()
            .x
            + 2.0 * ui.spacing().button_padding.x
            + ui.spacing().item_spacing.x;
        let title_w = (ui.available_width() - button_w).max(16.0);
        ui.allocate_ui(egui::vec2(title_w, ui.available_height()), |ui| {
            ui.add(egui::Label::new(egui::RichText::new(title).strong()).truncate());
        });
        reset = ui.add(button).clicked();
        if let Some(extra) = extra {
            ui.add(egui::Label::new(egui::RichText::new(extra).small()).truncate());
        }
    });
    reset
}

/// What a 3D view shows instead of its scene when no wgpu render state exists.
pub fn no_renderer_notice(ui: &egui::Ui, view: egui::Rect) {
    ui.painter_at(view).text(
        view.center(),
        egui::Align2::CENTER_CENTER,
        "3D view needs the wgpu renderer",
        egui::FontId::proportional(14.0),
        ui.visuals().warn_fg_color,
    );
}
