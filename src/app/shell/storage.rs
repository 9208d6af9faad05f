//! What persists between runs in eframe's storage (a file natively, localStorage on the
//! web): the geometry settings under [`STORAGE_KEY`] and the tuning (with the user's
//! presets) under [`crate::app::tuning::STORAGE_KEY`].

use crate::app::geometry_mode::GeometryMode;
use crate::app::geometry_mode::lesson;
use crate::app::geometry_mode::model::Settings;
use crate::app::tuning::{self, TuningPanel};

/// Storage key of the persisted [`Settings`].
pub const STORAGE_KEY: &str = "iom-viz/settings";

/// Restore the geometry settings and the tuning; a stored value that cannot be used is
/// reported in `messages` and the defaults stay.
pub fn restore(
    storage: &dyn eframe::Storage,
    geometry: &mut GeometryMode,
    tuning: &mut TuningPanel,
    messages: &mut Vec<String>,
) {
    if let Some(json) = storage.get_string(STORAGE_KEY) {
        match Settings::from_json(&json) {
            Ok((inputs, lemma, step)) => {
                geometry.inputs = inputs;
                geometry.lemma = lemma;
                geometry.lesson = step.filter(|&s| s < lesson::steps().len());
            }
            Err(e) => messages.push(format!("{e} - using defaults")),
        }
    }
    if let Some(json) = storage.get_string(tuning::STORAGE_KEY) {
        tuning.editor.restore(&json);
        messages.extend(
            tuning
                .editor
                .messages
                .iter()
                .map(|m| format!("Tuning: {m}")),
        );
    }
}

/// The stored theme, if any and known (an unknown one is reported in `messages`).
pub fn restore_theme(
    storage: &dyn eframe::Storage,
    messages: &mut Vec<String>,
) -> Option<super::theme::Theme> {
    let name = storage.get_string(super::theme::STORAGE_KEY)?;
    let t = super::theme::Theme::from_name(&name);
    if t.is_none() {
        messages.push(format!("stored theme {name:?} unknown - using dark"));
    }
    t
}

/// Store the geometry settings and the tuning.
pub fn save(storage: &mut dyn eframe::Storage, geometry: &GeometryMode, tuning: &TuningPanel) {
    storage.set_string(STORAGE_KEY, geometry.settings().to_json());
    storage.set_string(tuning::STORAGE_KEY, tuning.editor.to_storage_json());
}
