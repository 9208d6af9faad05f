//! Structured fuzzing of the URL query functions (`url_query`: the app's parameters and
//! the server's `?token=`). The app's own query parser (`app::shell::query`) and the
//! geometry mode's `apply_params` sit behind private modules, so they are reached only
//! through these functions here. The checks are in `fuzz_support::url`.

mod fuzz_support;

use fuzz_support::url::{check_query, encode, query};
use fuzz_support::{Rng, Tally, base_seed, ci_cases, unicode_string};
use iom_viz::url_query::percent_decode;

#[test]
fn fuzz_url_query() {
    let seed = base_seed() ^ 0x0e1;
    let mut tally = Tally::default();
    for i in 0..ci_cases() {
        let mut rng = Rng::for_case(seed, i);
        let q = if rng.chance(0.2) {
            unicode_string(&mut rng)
        } else {
            query(&mut rng)
        };
        tally.add(check_query(&q));
    }
    tally.report("url query");
}

#[test]
fn strict_encoding_round_trips_any_text() {
    let mut rng = Rng::new(base_seed());
    for _ in 0..2_000 {
        let s = unicode_string(&mut rng) + &fuzz_support::url::query(&mut rng);
        assert_eq!(percent_decode(&encode(&s)), s);
    }
}
