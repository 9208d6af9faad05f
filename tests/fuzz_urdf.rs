//! Structured fuzzing of URDF loading: damaged SO-100 and generated URDFs through
//! `chain_from_urdf` and the kinematics of what it accepts. The checks are in
//! `fuzz_support::urdf`.

mod fuzz_support;

use fuzz_support::urdf::{SO100, check_urdf, small_chain, urdf_text};
use fuzz_support::{Outcome, Rng, Tally, base_seed, ci_cases, truncations};

#[test]
fn fuzz_urdf() {
    let seed = base_seed() ^ 0x0d4f;
    let mut tally = Tally::default();
    for i in 0..ci_cases() {
        let mut rng = Rng::for_case(seed, i);
        tally.add(check_urdf(&urdf_text(&mut rng)));
    }
    tally.report("urdf");
    assert!(tally.accepted() > tally.cases / 20, "{tally:?}");
    assert!(tally.rejected > tally.cases / 10, "{tally:?}");
}

/// Every prefix of the small chain is refused (none is a whole document), the whole is
/// accepted, and so is the SO-100.
#[test]
fn urdf_truncations_are_refused() {
    let text = small_chain();
    for t in truncations(text.trim_end()) {
        assert_eq!(check_urdf(t), Outcome::Rejected, "{t:?}");
    }
    assert_eq!(check_urdf(&text), Outcome::Accepted);
    assert_eq!(check_urdf(SO100), Outcome::Accepted);
}
