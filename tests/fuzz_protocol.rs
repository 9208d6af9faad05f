//! Structured fuzzing of the rosbridge text frames: `parse_request` and the `publish`
//! decoders on valid ops mutated field by field and as text, on every truncation of valid
//! frames and on deep nesting; and the client side's `parse_server_frame`. The checks are
//! in `fuzz_support::protocol`; a panic anywhere fails the test.
//!
//! Binary frames have no decode path: the server answers every one with the same typed
//! `Refused` status (see `fuzz_server.rs`, which sends them).

mod fuzz_support;

use fuzz_support::protocol::{
    check_request, check_server_frame, frame, seed_frame, seed_server_frame,
};
use fuzz_support::{Rng, Tally, base_seed, ci_cases, mutate, truncations};
use iom_viz::net::protocol::{ErrorKind, parse_request};

#[test]
fn fuzz_parse_request() {
    let seed = base_seed();
    let mut tally = Tally::default();
    for i in 0..ci_cases() {
        let mut rng = Rng::for_case(seed, i);
        tally.add(check_request(&frame(&mut rng)));
    }
    tally.report("rosbridge parse_request");
    // Both sides are exercised: a harness that only ever rejects checks nothing.
    assert!(tally.accepted() > tally.cases / 10, "{tally:?}");
    assert!(tally.rejected > tally.cases / 10, "{tally:?}");
}

#[test]
fn fuzz_every_truncation_of_valid_frames() {
    let mut tally = Tally::default();
    let mut rng = Rng::new(base_seed());
    for _ in 0..40 {
        let full = fuzz_support::to_text(&seed_frame(&mut rng));
        // The unsupported-op seed (call_service) is refused whole; its prefixes still run.
        assert!(
            parse_request(&full).is_ok() || full.contains("call_service"),
            "seed is valid: {full}"
        );
        for cut in truncations(&full) {
            // A proper prefix of a JSON object is never a JSON object.
            let o = check_request(cut);
            assert_eq!(o, fuzz_support::Outcome::Rejected, "{cut}");
            tally.add(o);
        }
    }
    tally.report("rosbridge truncations");
    assert!(tally.cases >= 5_000, "{tally:?}");
}

#[test]
fn deep_nesting_and_huge_inputs_are_typed_errors() {
    let deep_arr = format!("{}1{}", "[".repeat(10_000), "]".repeat(10_000));
    let deep_obj = format!("{}1{}", "{\"a\":".repeat(10_000), "}".repeat(10_000));
    for deep in [&deep_arr, &deep_obj] {
        let e = parse_request(deep).unwrap_err();
        assert_eq!(e.kind, ErrorKind::MalformedJson, "{e}");
        let in_msg = format!(r#"{{"op":"publish","topic":"/iom/master_pose","msg":{deep}}}"#);
        let e = parse_request(&in_msg).unwrap_err();
        assert_eq!(e.kind, ErrorKind::MalformedJson, "{e}");
        assert!(e.to_string().contains("recursion"), "{e}");
    }
    // A 1 MB topic name parses (the server's frame limit is the guard) and is checked.
    let long = format!(r#"{{"op":"subscribe","topic":"/{}"}}"#, "a".repeat(1 << 20));
    assert_eq!(check_request(&long), fuzz_support::Outcome::Accepted);
    // Numbers beyond f64 are refused as non-finite, with the kind saying so.
    for tok in ["1e400", "-1e400", "NaN", "Infinity", "-Infinity"] {
        let t = format!(
            r#"{{"op":"publish","topic":"/a","msg":{{"pose":{{"position":{{"x":{tok},"y":0,"z":0}},"orientation":{{"x":0,"y":0,"z":0,"w":1}}}}}}}}"#
        );
        assert_eq!(
            parse_request(&t).unwrap_err().kind,
            ErrorKind::NonFinite,
            "{tok}"
        );
    }
}

#[test]
fn fuzz_parse_server_frame() {
    let seed = base_seed() ^ 0x5e4e;
    let mut tally = Tally::default();
    for i in 0..ci_cases() {
        let mut rng = Rng::for_case(seed, i);
        let text = if rng.chance(0.5) {
            let s = seed_server_frame(&mut rng);
            mutate(&mut rng, &s)
        } else {
            frame(&mut rng)
        };
        tally.add(check_server_frame(&text));
    }
    tally.report("rosbridge parse_server_frame");
    assert!(tally.accepted() > 0 && tally.rejected > 0, "{tally:?}");
}

/// Found by the long fuzz run: serde read a frame struct from a JSON array by field order,
/// so `["publish","/t",{..}]` was a publish. Frames are objects, on both sides.
#[test]
fn array_frames_are_refused() {
    use iom_viz::net::protocol::parse_server_frame;
    let arr = r#"["publish","/iom/slave_pose_desired",{"a":1}]"#;
    let e = parse_server_frame(arr).unwrap_err();
    assert!(e.to_string().contains("must be a JSON object"), "{e}");
    assert!(parse_request(arr).is_err());
    assert!(parse_request(r#"["publish","/iom/master_pose",{}]"#).is_err());
}
