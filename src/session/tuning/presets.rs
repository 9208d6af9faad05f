//! Built-in and user presets of a [`Tuning`], the working copy being edited and the
//! JSON kept between sessions (a file natively, localStorage on the web).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{KappaChoice, Lanes, Tuning, TuningError};
use crate::robot::{ControllerConfig, ControllerKind};

/// The built-in presets, by name.
pub fn builtin_presets() -> Vec<(&'static str, Tuning)> {
    let d = Tuning::default();
    let kappa_x = KappaChoice::Fixed {
        axis: [1.0, 0.0, 0.0],
    };
    vec![
        ("paper defaults", d.clone()),
        (
            "fig6/7: DMM vs IOM, κ = x",
            Tuning {
                lanes: Lanes {
                    dmm: true,
                    iom: true,
                    ..Lanes::default()
                },
                kappa: kappa_x,
                ..d.clone()
            },
        ),
        (
            "fig9: DMM, EPDM-x, IOM",
            Tuning {
                lanes: Lanes {
                    dmm: true,
                    epdm: true,
                    iom: true,
                    iom_paper: false,
                },
                ..d.clone()
            },
        ),
        (
            "bounded controller (hierarchical QP)",
            Tuning {
                controller: ControllerConfig {
                    kind: ControllerKind::HierarchicalQp,
                    ..d.controller
                },
                ..d.clone()
            },
        ),
        (
            "soft gains (K = 10/s)",
            Tuning {
                controller: ControllerConfig {
                    k_position: 10.0,
                    k_orientation: 10.0,
                    ..d.controller
                },
                ..d
            },
        ),
    ]
}

/// Why a preset could not be saved or loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PresetError {
    /// The name is empty (after trimming).
    #[error("preset name is empty")]
    EmptyName,
    /// The name is a built-in preset's.
    #[error("\"{0}\" is a built-in preset")]
    BuiltinName(String),
    /// No user or built-in preset has the name.
    #[error("no preset \"{0}\"")]
    NotFound(String),
    /// The working copy is not a valid tuning.
    #[error(transparent)]
    Invalid(#[from] TuningError),
}

/// What is kept in storage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Stored {
    current: serde_json::Value,
    #[serde(default)]
    user: BTreeMap<String, serde_json::Value>,
}

/// A working copy of the tuning, the last valid one and the user presets: what a tuning
/// panel edits, without the panel. Only a copy that passes [`Tuning::validate`] becomes
/// [`TuningEditor::applied`]; [`TuningEditor::take_changed`] tells the owner of the
/// session when to rebuild it (`sim.set_config(t.session_config(), &t.methods())`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TuningEditor {
    /// The working copy being edited.
    pub tuning: Tuning,
    /// The last valid tuning (what the session should run with).
    pub applied: Tuning,
    /// User presets by name.
    pub user: BTreeMap<String, Tuning>,
    /// Why the working copy is not applied, if it is not.
    pub error: Option<String>,
    /// Last storage/preset message (load problems, saved, ...).
    pub messages: Vec<String>,
    changed: bool,
}

impl TuningEditor {
    /// `true` once after [`TuningEditor::applied`] changed.
    pub fn take_changed(&mut self) -> bool {
        std::mem::take(&mut self.changed)
    }

    /// Set the working copy; it is applied if valid (else the error is kept and shown).
    pub fn set_tuning(&mut self, t: Tuning) {
        self.tuning = t;
        self.sync();
    }

    /// Apply the working copy if it differs from the applied one and is valid.
    fn sync(&mut self) {
        if self.tuning == self.applied {
            self.error = None;
            return;
        }
        match self.tuning.validate() {
            Ok(()) => {
                self.applied = self.tuning.clone();
                self.error = None;
                self.changed = true;
            }
            Err(e) => self.error = Some(e.to_string()),
        }
    }

    /// Save the working copy as a user preset (it must be valid and the name non-empty;
    /// the names of built-in presets are taken).
    pub fn save_preset(&mut self, name: &str) -> Result<(), PresetError> {
        let name = name.trim();
        if name.is_empty() {
            return Err(PresetError::EmptyName);
        }
        if builtin_presets().iter().any(|(n, _)| *n == name) {
            return Err(PresetError::BuiltinName(name.to_string()));
        }
        self.tuning.validate()?;
        self.user.insert(name.to_string(), self.tuning.clone());
        Ok(())
    }

    /// Load a preset (user presets first, then built-in).
    pub fn load_preset(&mut self, name: &str) -> Result<(), PresetError> {
        let t = self
            .user
            .get(name)
            .cloned()
            .or_else(|| {
                builtin_presets()
                    .into_iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, t)| t)
            })
            .ok_or_else(|| PresetError::NotFound(name.to_string()))?;
        self.set_tuning(t);
        Ok(())
    }

    /// Delete a user preset.
    pub fn delete_preset(&mut self, name: &str) -> bool {
        self.user.remove(name).is_some()
    }

    /// The state to keep between sessions (the applied tuning and the user presets).
    pub fn to_storage_json(&self) -> String {
        let value = |t: &Tuning| serde_json::to_value(t).unwrap_or_default();
        let s = Stored {
            current: value(&self.applied),
            user: self
                .user
                .iter()
                .map(|(k, t)| (k.clone(), value(t)))
                .collect(),
        };
        serde_json::to_string(&s).unwrap_or_default()
    }

    /// Restore from [`TuningEditor::to_storage_json`]. Never fails: a corrupt store, a
    /// corrupt or invalid current tuning (→ defaults) or user preset (→ dropped) is
    /// reported in [`TuningEditor::messages`].
    pub fn restore(&mut self, json: &str) {
        let stored: Stored = match serde_json::from_str(json) {
            Ok(s) => s,
            Err(e) => {
                self.messages.push(format!(
                    "stored tuning unreadable ({e}) - using the defaults"
                ));
                return;
            }
        };
        let parse = |v: serde_json::Value| -> Result<Tuning, String> {
            let t: Tuning = serde_json::from_value(v).map_err(|e| e.to_string())?;
            t.validate().map_err(|e| e.to_string())?;
            Ok(t)
        };
        match parse(stored.current) {
            Ok(t) => {
                self.tuning = t.clone();
                self.applied = t;
                self.changed = true;
            }
            Err(e) => self
                .messages
                .push(format!("stored tuning refused ({e}) - using the defaults")),
        }
        for (name, v) in stored.user {
            match parse(v) {
                Ok(t) => {
                    self.user.insert(name, t);
                }
                Err(e) => self
                    .messages
                    .push(format!("stored preset \"{name}\" dropped: {e}")),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn editor_applies_only_valid_tunings() {
        let mut p = TuningEditor::default();
        let mut t = Tuning::default();
        t.controller.k_position = 20.0;
        p.set_tuning(t.clone());
        assert!(p.take_changed());
        assert!(!p.take_changed());
        assert_eq!(p.applied, t);
        let mut bad = t.clone();
        bad.controller.dt = 0.0;
        p.set_tuning(bad);
        assert!(!p.take_changed());
        assert_eq!(p.applied, t, "the last valid tuning stays applied");
        assert!(p.error.as_deref().unwrap().contains("dt"));
    }

    #[test]
    fn presets_save_load_delete_and_survive_storage() {
        let mut p = TuningEditor::default();
        p.tuning.controller.k_orientation = 12.5;
        p.save_preset("  mine ").unwrap();
        assert!(p.save_preset("").is_err());
        assert!(p.save_preset("paper defaults").is_err());
        p.load_preset("fig9: DMM, EPDM-x, IOM").unwrap();
        assert_eq!(p.applied.methods().len(), 3);
        let json = p.to_storage_json();
        let mut q = TuningEditor::default();
        q.restore(&json);
        assert!(q.messages.is_empty(), "{:?}", q.messages);
        assert_eq!(q.applied, p.applied);
        assert_eq!(q.user["mine"].controller.k_orientation, 12.5);
        q.load_preset("mine").unwrap();
        assert_eq!(q.applied.controller.k_orientation, 12.5);
        assert!(q.delete_preset("mine"));
        assert!(!q.delete_preset("mine"));
        assert!(q.load_preset("mine").is_err());
    }

    #[test]
    fn corrupt_storage_gives_messages_and_defaults() {
        for bad in ["", "{", "[1,2]", r#"{"current": 5}"#] {
            let mut p = TuningEditor::default();
            p.restore(bad);
            assert_eq!(p.applied, Tuning::default(), "{bad}");
            assert_eq!(p.messages.len(), 1, "{bad}: {:?}", p.messages);
        }
        // A valid store with one bad user preset keeps the rest.
        let mut p = TuningEditor::default();
        p.tuning.controller.k_position = 7.0;
        p.sync();
        p.save_preset("good").unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&p.to_storage_json()).unwrap();
        let mut broken = v["user"]["good"].clone();
        broken["controller"]["dt"] = serde_json::json!(-1.0);
        v["user"]["broken"] = broken;
        let mut q = TuningEditor::default();
        q.restore(&v.to_string());
        assert_eq!(q.applied.controller.k_position, 7.0);
        assert!(q.user.contains_key("good") && !q.user.contains_key("broken"));
        assert_eq!(q.messages.len(), 1);
        assert!(q.messages[0].contains("broken") && q.messages[0].contains("dt"));
    }
}
