//! What the app calls the mapping methods: a short label (tables, the robot panel's lanes)
//! and a long one that says what each method does (the geometry mode's method picker),
//! and the one method picker.

use eframe::egui;

use crate::geometry::{EpdmAxis, Method};

/// A combo box labelled `label` that picks any method, each named by `name`; `true` when
/// the user changed `method`.
pub fn method_picker<T: Into<egui::WidgetText>>(
    ui: &mut egui::Ui,
    label: &str,
    method: &mut Method,
    name: impl Fn(Method) -> T,
) -> bool {
    let mut changed = false;
    egui::ComboBox::from_label(label)
        .selected_text(name(*method))
        .show_ui(ui, |ui| {
            for m in Method::ALL {
                changed |= ui.selectable_value(method, m, name(m)).changed();
            }
        });
    changed
}

/// The short label of a method: "IOM", "IOM-paper", "DMM", "EPDM-x", ...
pub fn method_label(m: Method) -> &'static str {
    match m {
        Method::Iom => "IOM",
        Method::IomPaper => "IOM-paper",
        Method::Dmm => "DMM",
        Method::Epdm(EpdmAxis::X) => "EPDM-x",
        Method::Epdm(EpdmAxis::Y) => "EPDM-y",
        Method::Epdm(EpdmAxis::Z) => "EPDM-z",
    }
}

/// The long label of a method: the short one with how it maps, where that is not in
/// the name ("IOM (swing-twist)", "DMM (direct)"; "EPDM-x" as it is).
pub fn method_label_long(m: Method) -> String {
    let how = match m {
        Method::Iom => Some("swing-twist"),
        Method::IomPaper => Some("Lemma 1"),
        Method::Dmm => Some("direct"),
        Method::Epdm(_) => None,
    };
    match how {
        Some(how) => format!("{} ({how})", method_label(m)),
        None => method_label(m).to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_labels_extend_the_short_ones() {
        let long: Vec<String> = Method::ALL.into_iter().map(method_label_long).collect();
        assert_eq!(
            long,
            [
                "IOM (swing-twist)",
                "IOM-paper (Lemma 1)",
                "DMM (direct)",
                "EPDM-x",
                "EPDM-y",
                "EPDM-z"
            ]
        );
    }
}
