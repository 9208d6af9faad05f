//! The fonts `epaint` embeds when its `default_fonts` feature is on, as the bytes of the
//! font files: the items of the published `epaint_default_fonts` 0.34.3, which this crate
//! replaces (see its Cargo.toml for why).
//!
//! `HACK_REGULAR` and `UBUNTU_LIGHT` are the published files. `NOTO_EMOJI_REGULAR` and
//! `EMOJI_ICON` keep only the symbols listed in `subset.sh` (the app's ⏸ ⏹ ⏺ ■ ▶ ◀ ⚠,
//! egui's submenu arrow ⏵, the command key ⌘ and a few other interface symbols), with their outlines, metrics
//! and hinting unchanged, so every glyph the app draws renders exactly as before. An emoji
//! outside that list (in an edited lesson file, say) draws as egui's replacement box.

/// Hack, the monospace face (MIT and the Bitstream Vera licence, `fonts/Hack-Regular.txt`).
pub const HACK_REGULAR: &[u8] = include_bytes!("../fonts/Hack-Regular.ttf");

/// Noto Emoji, reduced to the symbols of `subset.sh` (SIL OFL 1.1, `fonts/OFL.txt`).
pub const NOTO_EMOJI_REGULAR: &[u8] = include_bytes!("../fonts/NotoEmoji-Regular.ttf");

/// Ubuntu Light, the proportional face (Ubuntu Font Licence 1.0, `fonts/UFL.txt`).
pub const UBUNTU_LIGHT: &[u8] = include_bytes!("../fonts/Ubuntu-Light.ttf");

/// emoji-icon-font, reduced to the symbols of `subset.sh` (MIT,
/// `fonts/emoji-icon-font-mit-license.txt`).
pub const EMOJI_ICON: &[u8] = include_bytes!("../fonts/emoji-icon-font.ttf");
