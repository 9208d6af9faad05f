//! The tuning panel: the widgets of a [`Tuning`] and of its presets, around the UI-free
//! [`TuningEditor`] of the session layer (validation, presets, storage JSON). The widgets
//! of one tuning's fields are [`edit_ui`].

mod fields;

use eframe::egui;

use crate::session::tuning::{Tuning, TuningEditor, builtin_presets};
pub use fields::edit_ui;

/// Storage key of the tuning state (current tuning and user presets).
pub const STORAGE_KEY: &str = "iom-viz/tuning";

/// The tuning panel: the [`TuningEditor`] plus what only the widgets need; the app reads
/// and sets the tunings through [`TuningPanel::editor`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TuningPanel {
    /// Panel shown.
    pub open: bool,
    /// Name field for saving a preset.
    pub preset_name: String,
    /// Import/export JSON text.
    pub json: String,
    /// The tunings being edited.
    pub editor: TuningEditor,
}

impl TuningPanel {
    /// The panel.
    pub fn ui(&mut self, ui: &mut egui::Ui) {
        self.presets_ui(ui);
        ui.separator();
        let mut t = self.editor.tuning.clone();
        edit_ui(ui, &mut t);
        if t != self.editor.tuning {
            self.editor.set_tuning(t);
        }
        if let Some(e) = &self.editor.error {
            ui.colored_label(ui.visuals().error_fg_color, format!("Not applied: {e}"));
        }
        ui.separator();
        self.json_ui(ui);
    }

    fn presets_ui(&mut self, ui: &mut egui::Ui) {
        ui.strong("Presets");
        let mut load = None;
        let mut delete = None;
        ui.horizontal_wrapped(|ui| {
            for (name, _) in builtin_presets() {
                if ui.button(name).on_hover_text("built-in preset").clicked() {
                    load = Some(name.to_string());
                }
            }
        });
        if !self.editor.user.is_empty() {
            egui::Grid::new("tuning_user_presets").show(ui, |ui| {
                for name in self.editor.user.keys() {
                    ui.label(name);
                    if ui.small_button("Load").clicked() {
                        load = Some(name.clone());
                    }
                    if ui.small_button("Delete").clicked() {
                        delete = Some(name.clone());
                    }
                    ui.end_row();
                }
            });
        }
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut self.preset_name)
                    .hint_text("preset name")
                    .desired_width(130.0),
            );
            if ui.button("Save preset").clicked() {
                let name = self.preset_name.clone();
                self.editor.messages.clear();
                match self.editor.save_preset(&name) {
                    Ok(()) => self
                        .editor
                        .messages
                        .push(format!("saved \"{}\"", name.trim())),
                    Err(e) => self.editor.messages.push(e.to_string()),
                }
            }
        });
        if let Some(name) = load
            && let Err(e) = self.editor.load_preset(&name)
        {
            self.editor.messages.push(e.to_string());
        }
        if let Some(name) = delete {
            self.editor.delete_preset(&name);
        }
        if !self.editor.messages.is_empty() {
            for m in &self.editor.messages {
                ui.colored_label(ui.visuals().warn_fg_color, m);
            }
            if ui.small_button("Clear messages").clicked() {
                self.editor.messages.clear();
            }
        }
    }

    fn json_ui(&mut self, ui: &mut egui::Ui) {
        ui.collapsing("JSON import / export", |ui| {
            ui.horizontal(|ui| {
                if ui.button("Export").clicked() {
                    self.json = self.editor.tuning.to_json();
                    ui.ctx().copy_text(self.json.clone());
                }
                if ui.button("Import").clicked() {
                    match Tuning::from_json(&self.json) {
                        Ok(t) => self.editor.set_tuning(t),
                        Err(e) => self.editor.messages.push(e.to_string()),
                    }
                }
            });
            ui.add(
                egui::TextEdit::multiline(&mut self.json)
                    .code_editor()
                    .desired_rows(6)
                    .desired_width(f32::INFINITY),
            );
        });
    }
}
