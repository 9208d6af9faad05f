//! Structured fuzzing of `iom-viz map`'s JSON Lines parser: valid cases mutated field by
//! field and as text, mapped by every method (`map_line` directly), and fuzzed streams
//! through `map_stream`. The checks are in `fuzz_support::jsonl`.
#![cfg(feature = "cli")]

mod fuzz_support;

use fuzz_support::jsonl::{check_line, check_stream, line};
use fuzz_support::{Rng, Tally, base_seed, ci_cases};
use iom_viz::geometry::Method;

#[test]
fn fuzz_map_line() {
    let seed = base_seed() ^ 0x6a51;
    let mut tally = Tally::default();
    for i in 0..ci_cases() {
        let mut rng = Rng::for_case(seed, i);
        let method = *rng.pick(&Method::ALL);
        tally.add(check_line(method, &line(&mut rng)));
    }
    tally.report("map line");
    assert!(tally.accepted() > tally.cases / 10, "{tally:?}");
    assert!(tally.rejected > tally.cases / 10, "{tally:?}");
}

#[test]
fn fuzz_map_stream() {
    let seed = base_seed() ^ 0x57ea;
    let streams = (ci_cases() / 100).max(1);
    for i in 0..streams {
        let mut rng = Rng::for_case(seed, i);
        let lines: Vec<String> = (0..rng.below(30)).map(|_| line(&mut rng)).collect();
        check_stream(*rng.pick(&Method::ALL), &lines);
    }
    eprintln!("fuzz map stream: {streams} streams of up to 30 lines");
}
