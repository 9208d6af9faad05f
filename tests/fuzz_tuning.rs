//! Structured fuzzing of the tuning and preset JSON: `Tuning::from_json` on mutated
//! built-in presets, `TuningEditor::restore` on mutated and damaged storage, and preset
//! names. The checks are in `fuzz_support::tuning`.

mod fuzz_support;

use fuzz_support::tuning::{
    check_preset_name, check_restore, check_tuning, storage_text, tuning_text,
};
use fuzz_support::{Rng, Tally, base_seed, ci_cases, unicode_string};

#[test]
fn fuzz_tuning_from_json() {
    let seed = base_seed() ^ 0x7e4e;
    let mut tally = Tally::default();
    for i in 0..ci_cases() {
        let mut rng = Rng::for_case(seed, i);
        tally.add(check_tuning(&tuning_text(&mut rng)));
    }
    tally.report("tuning from_json");
    assert!(tally.accepted() > tally.cases / 10, "{tally:?}");
    assert!(tally.rejected > tally.cases / 10, "{tally:?}");
}

#[test]
fn fuzz_tuning_restore() {
    let seed = base_seed() ^ 0x4e57;
    let mut tally = Tally::default();
    for i in 0..ci_cases() {
        let mut rng = Rng::for_case(seed, i);
        tally.add(check_restore(&storage_text(&mut rng)));
    }
    tally.report("tuning storage restore");
    assert!(tally.accepted() > 0 && tally.rejected > 0, "{tally:?}");
}

#[test]
fn fuzz_preset_names() {
    let seed = base_seed() ^ 0x9a3e;
    let mut tally = Tally::default();
    for i in 0..ci_cases() {
        let mut rng = Rng::for_case(seed, i);
        let name = match rng.below(4) {
            0 => " ".repeat(rng.below(4)),
            1 => "paper defaults".to_string(),
            _ => unicode_string(&mut rng),
        };
        tally.add(check_preset_name(&name));
    }
    tally.report("tuning preset names");
}
