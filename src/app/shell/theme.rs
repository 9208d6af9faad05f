//! Dark, light, or the system's (the browser's) preference. The 3D views' palette is
//! drawn for a dark background; on a light one every colour of a scene is turned by
//! [`palette::for_light`](crate::app::render::palette::for_light) (its lightness inverted,
//! hue and saturation kept), so that a layer keeps its hue and its contrast with the
//! background in both themes, and a dimmed layer stays dim.

use eframe::egui;

/// Storage key of the theme choice.
pub const STORAGE_KEY: &str = "iom-viz/theme";

/// The theme the app follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Theme {
    /// Dark panels and views (the default: the palette's own).
    #[default]
    Dark,
    /// Light panels and views, for a projector or a bright room.
    Light,
    /// The operating system's or the browser's preference.
    System,
}

impl Theme {
    /// All three, in the menu's order.
    pub const ALL: [Theme; 3] = [Theme::Dark, Theme::Light, Theme::System];

    /// Its name in the URL (`theme=`) and in storage.
    pub fn name(self) -> &'static str {
        match self {
            Theme::Dark => "dark",
            Theme::Light => "light",
            Theme::System => "system",
        }
    }

    /// The theme of a [`Theme::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Its label in the top bar.
    pub fn label(self) -> &'static str {
        match self {
            Theme::Dark => "Dark",
            Theme::Light => "Light",
            Theme::System => "System",
        }
    }

    /// egui's preference for it.
    pub fn preference(self) -> egui::ThemePreference {
        match self {
            Theme::Dark => egui::ThemePreference::Dark,
            Theme::Light => egui::ThemePreference::Light,
            Theme::System => egui::ThemePreference::System,
        }
    }

    /// Make `ctx` follow it.
    pub fn apply(self, ctx: &egui::Context) {
        ctx.set_theme(self.preference());
    }
}

/// The top bar's theme picker; returns `true` when the choice changed (it is applied).
pub fn picker(ui: &mut egui::Ui, theme: &mut Theme) -> bool {
    let before = *theme;
    egui::ComboBox::from_id_salt("iom_theme")
        .selected_text(theme.label())
        .width(72.0)
        .show_ui(ui, |ui| {
            for t in Theme::ALL {
                ui.selectable_value(theme, t, t.label());
            }
        })
        .response
        .on_hover_text("dark, light (for a projector), or the system's preference");
    if *theme != before {
        theme.apply(ui.ctx());
        true
    } else {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for t in Theme::ALL {
            assert_eq!(Theme::from_name(t.name()), Some(t));
        }
        assert_eq!(Theme::from_name("sepia"), None);
    }
}
