//! The fuzz harness at length: each parser's generator and checks (the same as the
//! tests/fuzz_*.rs files, from `tests/fuzz_support`) for a count or a duration, printing
//! cases/s and the accepted/rejected counts per parser. A failed invariant panics.
//!
//! `cargo bench --bench fuzz -- --cases 1000000` or `-- --seconds 30` (per parser);
//! `--seed N` changes the base seed. Without options: 100 000 cases per parser.

#[path = "../tests/fuzz_support/mod.rs"]
mod fuzz_support;

use std::time::{Duration, Instant};

use fuzz_support::{Outcome, Rng, Tally};
use iom_viz::geometry::Method;

/// How long each parser runs.
#[derive(Clone, Copy)]
enum Budget {
    Cases(u64),
    Time(Duration),
}

fn parse_args() -> (Budget, u64) {
    let mut budget = Budget::Cases(100_000);
    let mut seed = fuzz_support::base_seed();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        let value = args.get(i + 1).and_then(|v| v.parse::<f64>().ok());
        match (args[i].as_str(), value) {
            ("--cases", Some(n)) => budget = Budget::Cases(n as u64),
            ("--seconds", Some(s)) => budget = Budget::Time(Duration::from_secs_f64(s)),
            ("--seed", Some(s)) => seed = s as u64,
            // `cargo bench` passes `--bench`; other flags are ignored.
            _ => {
                i += 1;
                continue;
            }
        }
        i += 2;
    }
    (budget, seed)
}

fn run(name: &str, budget: Budget, seed: u64, mut case: impl FnMut(&mut Rng) -> Outcome) {
    let mut tally = Tally::default();
    let start = Instant::now();
    loop {
        let done = match budget {
            Budget::Cases(n) => tally.cases >= n,
            // Check the clock every 256 cases.
            Budget::Time(d) => tally.cases % 256 == 0 && start.elapsed() >= d,
        };
        if done {
            break;
        }
        let mut rng = Rng::for_case(seed, tally.cases);
        tally.add(case(&mut rng));
    }
    let s = start.elapsed().as_secs_f64();
    println!(
        "{name:<32} {:>10} cases {:>9.3} s {:>12.0} cases/s  ({} rejected, {} accepted)",
        tally.cases,
        s,
        tally.cases as f64 / s,
        tally.rejected,
        tally.accepted()
    );
}

fn main() {
    use fuzz_support::{jsonl, protocol, tuning, urdf, url};
    let (budget, seed) = parse_args();
    run("rosbridge parse_request", budget, seed, |r| {
        protocol::check_request(&protocol::frame(r))
    });
    run("rosbridge parse_server_frame", budget, seed, |r| {
        let t = if r.chance(0.5) {
            let s = protocol::seed_server_frame(r);
            fuzz_support::mutate(r, &s)
        } else {
            protocol::frame(r)
        };
        protocol::check_server_frame(&t)
    });
    run("map line", budget, seed, |r| {
        let m = *r.pick(&Method::ALL);
        jsonl::check_line(m, &jsonl::line(r))
    });
    run("url query", budget, seed, |r| {
        url::check_query(&url::query(r))
    });
    run("tuning from_json", budget, seed, |r| {
        tuning::check_tuning(&tuning::tuning_text(r))
    });
    run("tuning storage restore", budget, seed, |r| {
        tuning::check_restore(&tuning::storage_text(r))
    });
    run("tuning preset names", budget, seed, |r| {
        tuning::check_preset_name(&fuzz_support::unicode_string(r))
    });
    run("urdf", budget, seed, |r| {
        urdf::check_urdf(&urdf::urdf_text(r))
    });
}
