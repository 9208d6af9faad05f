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
