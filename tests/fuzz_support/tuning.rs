//! Tuning and preset JSON: the built-in presets as seeds, and the checks of
//! `Tuning::from_json`, `TuningEditor::restore` (the kept storage) and preset names.

use iom_viz::session::tuning::{
    KappaChoice, PresetError, Tuning, TuningEditor, TuningJsonError, builtin_presets,
};
use serde_json::{Value, json};

use super::{Outcome, Rng, assert_unit, clip, unicode_string};

/// The field names `Tuning::validate` reports, as a tuning panel labels them.
const FIELDS: [&str; 12] = [
    "dt",
    "K_p",
    "K_o",
    "manipulability threshold",
    "damping max",
    "damping (orientation)",
    "speed limit",
    "methods",
    "degenerate below",
    "warn below",
    "fixed κ",
    "oR_m",
];

/// A built-in preset as a JSON tree, with a few numbers jittered.
pub fn seed_tuning(rng: &mut Rng) -> Value {
    let presets = builtin_presets();
    let (_, t) = rng.pick(&presets);
    let mut v = serde_json::to_value(t).expect("a tuning serialises");
    if rng.chance(0.5) {
        v["controller"]["k_position"] = json!(rng.range(0.0, 100.0));
        v["o_r_m"] = json!([rng.number(), rng.number(), rng.number()]);
    }
    if rng.chance(0.3) {
        v["kappa"] = json!({"source": "fixed", "axis": [rng.number(), rng.number(), rng.number()]});
    }
    v
}

/// A fuzz tuning text: a mutated seed.
pub fn tuning_text(rng: &mut Rng) -> String {
    let seed = seed_tuning(rng);
    super::mutate(rng, &seed)
}

/// Every number of an accepted tuning is finite, it validates, it survives its own JSON,
/// and its session configuration is made of finite, unit rotations.
pub fn check_accepted(t: &Tuning, input: &str) {
    t.validate()
        .unwrap_or_else(|e| panic!("accepted tuning fails validate: {e}\n{}", clip(input)));
    let c = &t.controller;
    let mut all = vec![
        c.dt,
        c.k_position,
        c.k_orientation,
        c.manipulability_threshold,
        c.damping_max,
        c.damping_orientation,
        t.fop.degenerate_below,
        t.fop.warn_below,
    ];
    all.extend(t.speed_limits);
    all.extend(t.o_r_m);
    if let KappaChoice::Fixed { axis } = t.kappa {
        all.extend(axis);
    }
    assert!(
        all.iter().all(|x| x.is_finite()),
        "{all:?}\n{}",
        clip(input)
    );
    let back = Tuning::from_json(&t.to_json())
        .unwrap_or_else(|e| panic!("own JSON refused: {e}\n{}", clip(input)));
    let value = |t: &Tuning| serde_json::to_value(t).expect("serialises");
    super::assert_json_close(&value(&back), &value(t));
    let s = t.session_config();
    let q = s.o_r_m.quaternion();
    assert_unit([q.w, q.i, q.j, q.k], "oR_m", input);
}

/// Run `Tuning::from_json` on one text and check it. A refusal is typed: `Parse` (serde's
/// message, with line and column: `tuning JSON: …`) exactly when serde refuses the text,
/// or `Invalid` (`tuning: <field>: <rule>`), and then the independently deserialised
/// tuning's `validate` names the same field.
pub fn check_tuning(text: &str) -> Outcome {
    match Tuning::from_json(text) {
        Ok(t) => {
            check_accepted(&t, text);
            Outcome::Accepted
        }
        Err(err) => {
            let msg = err.to_string();
            match &err {
                TuningJsonError::Parse(_) => assert!(msg.starts_with("tuning JSON: ")),
                TuningJsonError::Invalid(e) => assert_eq!(msg, format!("tuning: {e}")),
            }
            if let Some(rest) = msg.strip_prefix("tuning: ") {
                let t: Tuning = serde_json::from_str(text).expect("parsed, then refused");
                let e = t.validate().expect_err("refused, so invalid");
                assert!(FIELDS.contains(&e.field), "unknown field {e}");
                assert_eq!(rest, e.to_string());
                assert!(rest.starts_with(e.field));
            } else {
                assert!(msg.starts_with("tuning JSON: ") && msg.len() > 13, "{msg}");
                assert!(serde_json::from_str::<Tuning>(text).is_err());
            }
            Outcome::Rejected
        }
    }
}

/// A storage text: the applied tuning and user presets, each possibly mutated, and the
/// whole possibly damaged.
pub fn storage_text(rng: &mut Rng) -> String {
    let mut user = serde_json::Map::new();
    for _ in 0..rng.below(4) {
        let name = if rng.chance(0.5) {
            format!("p{}", rng.below(10))
        } else {
            unicode_string(rng)
        };
        let seed = seed_tuning(rng);
        let v: Value = serde_json::from_str(&super::mutate(rng, &seed)).unwrap_or(seed);
        user.insert(name, v);
    }
    let seed = seed_tuning(rng);
    let current: Value = serde_json::from_str(&super::mutate(rng, &seed)).unwrap_or(seed);
    let store = json!({"current": current, "user": user});
    let mut text = super::to_text(&store);
    if rng.chance(0.3) {
        super::mutate_text(rng, &mut text);
    }
    text
}

/// Restore an editor from one storage text and check it: it never fails; what it keeps
/// validates; every stored user preset is either kept (equal to its stored JSON) or
/// dropped with a message naming it; a refused current tuning leaves the defaults.
pub fn check_restore(text: &str) -> Outcome {
    let mut ed = TuningEditor::default();
    ed.restore(text);
    ed.applied.validate().expect("applied validates");
    assert_eq!(ed.tuning, ed.applied);
    for (name, t) in &ed.user {
        t.validate()
            .unwrap_or_else(|e| panic!("kept preset {name:?} invalid: {e}"));
    }
    for m in &ed.messages {
        assert!(!m.trim().is_empty());
    }
    let stored: Option<Value> = serde_json::from_str(text).ok();
    let readable = stored
        .as_ref()
        .and_then(Value::as_object)
        .is_some_and(|o| o.contains_key("current") && o.get("user").is_none_or(Value::is_object));
    if !readable {
        // Not a store at all: defaults and one message.
        assert_eq!(ed.applied, Tuning::default());
        assert_eq!(ed.messages.len(), 1, "{:?}\n{}", ed.messages, clip(text));
        return Outcome::Rejected;
    }
    let stored = stored.expect("readable");
    let mut dropped = 0;
    if let Some(user) = stored.get("user").and_then(Value::as_object) {
        for (name, v) in user {
            match ed.user.get(name) {
                Some(t) => {
                    let expect: Tuning =
                        serde_json::from_value(v.clone()).expect("kept, so parses");
                    assert_eq!(t, &expect);
                }
                None => {
                    dropped += 1;
                    assert!(
                        ed.messages
                            .iter()
                            .any(|m| m.contains(&format!("{name:?}")) || m.contains(name.as_str())),
                        "preset {name:?} dropped silently: {:?}",
                        ed.messages
                    );
                }
            }
        }
    }
    let current_refused = ed.messages.len() > dropped;
    if current_refused {
        assert_eq!(ed.applied, Tuning::default());
    }
    if current_refused || dropped > 0 {
        Outcome::Rejected
    } else {
        Outcome::Accepted
    }
}

/// Save and load a preset under a fuzzed name: a saved name is the trimmed, non-empty,
/// non-built-in name, and it loads back; a refusal says why.
pub fn check_preset_name(name: &str) -> Outcome {
    let mut ed = TuningEditor::default();
    ed.tuning.controller.k_position = 7.0;
    match ed.save_preset(name) {
        Ok(()) => {
            let key = name.trim();
            assert!(!key.is_empty());
            assert!(builtin_presets().iter().all(|(n, _)| *n != key));
            ed.load_preset(key).expect("saved, so loads");
            assert_eq!(ed.applied.controller.k_position, 7.0);
            let json = ed.to_storage_json();
            let mut back = TuningEditor::default();
            back.restore(&json);
            assert!(back.messages.is_empty(), "{:?}", back.messages);
            assert!(back.user.keys().eq(ed.user.keys()));
            Outcome::Accepted
        }
        Err(e) => {
            match &e {
                PresetError::EmptyName => assert!(name.trim().is_empty()),
                PresetError::BuiltinName(n) => {
                    assert_eq!(n, name.trim());
                    assert!(builtin_presets().iter().any(|(b, _)| *b == n.as_str()));
                }
                other => panic!("saving a valid tuning refused: {other}"),
            }
            assert!(!e.to_string().trim().is_empty());
            Outcome::Rejected
        }
    }
}
