//! The app's URL query, split once: each part of the app gets its own keys.
//!
//! - `ws=URL`: connect the network client at start (the web's live-pose entry);
//! - `robot=`, `side=`, `speed=`: robot mode ([`crate::app::robot_mode::RobotMode::apply_params`]);
//! - `plots=`, `tuning=`: open those panels; `lesson=N`: open the lesson at step N;
//! - `urdf=URL`: load a URDF arm into robot mode (its meshes fetched relative to it);
//! - `rec=URL`: fetch one of our MCAP recordings and open it in replay mode;
//! - `theme=dark|light|system`: the theme ([`super::theme`]);
//! - everything else: the geometry inputs (`rm`, `rs`, `q5`, `kappa`, `method`,
//!   [`crate::app::geometry_mode::model::apply_params`]), which report unknown keys.
//!
//! Keys are matched as written; `ws`, `plots` and `tuning` only with a `=`. Values are
//! percent-decoded except those of `plots` and `tuning` (plain words); the geometry keys
//! are decoded too.

use crate::url_query::{self, percent_decode};

/// The keys of robot mode.
const ROBOT_KEYS: [&str; 3] = ["robot", "side", "speed"];

/// A key that opens a panel, with its value as written (checked by the panel's wiring).
/// Every panel key is a variant, so the wiring handles each one without a fallback.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PanelParam<'a> {
    /// `plots=VALUE`.
    Plots(&'a str),
    /// `tuning=VALUE`.
    Tuning(&'a str),
    /// `lesson=N` (1-based step).
    Lesson(&'a str),
    /// `urdf=URL` (a URDF arm for robot mode; percent-encoded).
    Urdf(&'a str),
    /// `theme=dark|light|system`.
    Theme(&'a str),
    /// `rec=URL` (a recording for replay mode; percent-encoded).
    Rec(&'a str),
}

impl<'a> PanelParam<'a> {
    /// The panel parameter of `key=value`, if `key` is a panel key.
    fn new(key: &str, value: &'a str) -> Option<Self> {
        match key {
            "plots" => Some(Self::Plots(value)),
            "tuning" => Some(Self::Tuning(value)),
            "lesson" => Some(Self::Lesson(value)),
            "urdf" => Some(Self::Urdf(value)),
            "theme" => Some(Self::Theme(value)),
            "rec" => Some(Self::Rec(value)),
            _ => None,
        }
    }

    /// The key as written in the query.
    pub fn key(self) -> &'static str {
        match self {
            Self::Plots(_) => "plots",
            Self::Tuning(_) => "tuning",
            Self::Lesson(_) => "lesson",
            Self::Urdf(_) => "urdf",
            Self::Theme(_) => "theme",
            Self::Rec(_) => "rec",
        }
    }

    /// The value as written in the query.
    pub fn value(self) -> &'a str {
        match self {
            Self::Plots(value)
            | Self::Tuning(value)
            | Self::Lesson(value)
            | Self::Urdf(value)
            | Self::Theme(value)
            | Self::Rec(value) => value,
        }
    }
}

/// Compares as the `(key, value)` pair written in the query.
impl PartialEq<(&str, &str)> for PanelParam<'_> {
    fn eq(&self, (key, value): &(&str, &str)) -> bool {
        self.key() == *key && self.value() == *value
    }
}

/// A URL query split by the part of the app that takes each key, each part in the
/// query's order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct QueryParts<'a> {
    /// The last non-empty `ws=` value, decoded.
    pub ws: Option<String>,
    /// Robot-mode keys and their decoded values.
    pub robot: Vec<(&'a str, String)>,
    /// Panel keys and their values as written.
    pub panels: Vec<PanelParam<'a>>,
    /// Every other key and value, both decoded.
    pub geometry: Vec<(String, String)>,
}

/// Split `query` (a leading `?` is accepted; empty pairs are skipped; a pair without `=`
/// has an empty value).
pub fn split(query: &str) -> QueryParts<'_> {
    let mut parts = QueryParts::default();
    for piece in url_query::pieces(query) {
        let (key, value) = url_query::key_value(piece);
        let has_value = value.is_some();
        let value = value.unwrap_or("");
        if has_value && key == "ws" {
            let url = percent_decode(value);
            if !url.is_empty() {
                parts.ws = Some(url);
            }
        } else if ROBOT_KEYS.contains(&key) {
            parts.robot.push((key, percent_decode(value)));
        } else if let Some(panel) = PanelParam::new(key, value).filter(|_| has_value) {
            parts.panels.push(panel);
        } else {
            parts
                .geometry
                .push((percent_decode(key), percent_decode(value)));
        }
    }
    parts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geometry(pairs: &[(&str, &str)]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect()
    }

    #[test]
    fn ws_param_is_split_off_and_decoded() {
        let parts = split("?method=iom&ws=ws%3A%2F%2F127.0.0.1%3A9090&q5=0.3");
        assert_eq!(parts.ws.as_deref(), Some("ws://127.0.0.1:9090"));
        assert_eq!(
            parts.geometry,
            geometry(&[("method", "iom"), ("q5", "0.3")])
        );
        let parts = split("ws=&rm=1,0,0,0");
        assert_eq!(parts.ws, None);
        assert_eq!(parts.geometry, geometry(&[("rm", "1,0,0,0")]));
        assert_eq!(split(""), QueryParts::default());
    }

    #[test]
    fn each_part_gets_its_keys_in_order() {
        let parts = split("plots=demo&robot=fig%396&q%35=0.1&side&tuning=1&ws&plots&speed=2");
        assert_eq!(
            parts.robot,
            [
                ("robot", "fig96".into()),
                ("side", String::new()),
                ("speed", "2".into())
            ]
        );
        assert_eq!(parts.panels, [("plots", "demo"), ("tuning", "1")]);
        // Without `=`, `ws` and `plots` are geometry keys (reported as unknown there).
        assert_eq!(
            parts.geometry,
            geometry(&[("q5", "0.1"), ("ws", ""), ("plots", "")])
        );
        // `rec=URL` is replay mode's, as written; without `=` it is a geometry key.
        let parts = split("rec=rec%2Ffig6.mcap&rec");
        assert_eq!(parts.panels, [("rec", "rec%2Ffig6.mcap")]);
        assert_eq!(parts.geometry, geometry(&[("rec", "")]));
    }
}
