//! `iom-viz map` lines: valid cases as seeds, and the checks of `map_line`, of the typed
//! validation behind it (`CaseJson::to_input`) and of `map_stream`.

use iom_viz::cli::jsonl::{CaseJson, ErrorJson, ResultJson, map_line, map_stream};
use iom_viz::geometry::{FopOptions, Method};
use serde_json::{Value, json};

use super::{Outcome, Rng, assert_unit, clip};

/// A valid case line as a tree: random unit quaternions, a κ of any length, with or
/// without a position; sometimes near the degenerate set (R_s close to R_m turned by π).
pub fn seed_case(rng: &mut Rng) -> Value {
    let r_m = rng.unit_quat();
    let r_s = if rng.chance(0.1) {
        // π about a random axis from R_m: near the FOP's degenerate set.
        let [w, x, y, z] = r_m;
        [-x, w, -z, y]
    } else {
        rng.unit_quat()
    };
    let mut v = json!({
        "r_m": r_m,
        "r_s": r_s,
        "kappa": [rng.number(), rng.number(), rng.number()],
    });
    if rng.chance(0.7) {
        v["p_m"] = json!([rng.number(), rng.number(), rng.number()]);
    }
    v
}

/// A fuzz line: a mutated seed case.
pub fn line(rng: &mut Rng) -> String {
    let seed = seed_case(rng);
    super::mutate(rng, &seed)
}

/// The field names an error about a case's values must name one of.
const FIELDS: [&str; 4] = ["r_m", "r_s", "kappa", "p_m"];

/// Map one line with `method` and check it: accepted output finite, R_sd a unit
/// quaternion with w ≥ 0, p_sd = p_m (eq 28), d∠ in [0, π]; a refused line's message is
/// non-empty, and when the JSON was a well-typed case, the typed `GeometryError` from
/// validation names the field.
pub fn check_line(method: Method, text: &str) -> Outcome {
    let opts = FopOptions::default();
    let case: Option<CaseJson> = serde_json::from_str(text).ok();
    match map_line(method, &opts, text) {
        Ok(r) => {
            let case = case.expect("an accepted line is a well-typed case");
            assert_unit(r.r_sd, "r_sd", text);
            assert!(r.r_sd[0] >= 0.0, "w < 0: {:?}", r.r_sd);
            assert!(r.p_sd.iter().all(|x| x.is_finite()), "{:?}", r.p_sd);
            let p_m = case.p_m.clone().unwrap_or(vec![0.0; 3]);
            assert_eq!(r.p_sd.to_vec(), p_m, "p_sd = p_m (eq 28)");
            assert!(
                r.distance.is_finite()
                    && (0.0..=std::f64::consts::PI + 1e-12).contains(&r.distance),
                "distance {}\n{}",
                r.distance,
                clip(text)
            );
            if let Some(t) = r.theta_min {
                assert!(t.is_finite(), "θ_min {t}\n{}", clip(text));
            }
            // The output line itself serialises without nulls in number fields.
            let out = serde_json::to_string(&r).expect("serialise");
            let back: ResultJson = serde_json::from_str(&out).expect("output parses back");
            // Within 4 ulp: serde_json's default float parser (without `float_roundtrip`)
            // may read ryu's shortest output back one ulp off.
            let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b.abs();
            assert!(
                (0..4).all(|i| close(back.r_sd[i], r.r_sd[i])),
                "{back:?} {r:?}"
            );
            assert!(
                (0..3).all(|i| close(back.p_sd[i], r.p_sd[i])),
                "{back:?} {r:?}"
            );
            assert!(close(back.distance, r.distance));
            assert_eq!(back.degenerate, r.degenerate);
            Outcome::Accepted
        }
        Err(msg) => {
            assert!(!msg.trim().is_empty(), "empty error for {}", clip(text));
            if let Some(case) = case {
                let e = case
                    .to_input()
                    .expect_err("map_line refused a case that validates");
                let shown = e.to_string();
                assert!(
                    FIELDS.iter().any(|f| shown.contains(f)),
                    "error names no field: {shown}"
                );
                assert_eq!(msg, shown);
            }
            Outcome::Rejected
        }
    }
}

/// Map a whole stream of lines and check that there is one output line per input line,
/// in order, each a result or an error line with its 1-based line number, and that the
/// summary counts agree.
pub fn check_stream(method: Method, lines: &[String]) {
    let input = lines.join("\n");
    let mut out = Vec::new();
    let s = map_stream(method, &FopOptions::default(), input.as_bytes(), &mut out)
        .expect("in-memory IO does not fail");
    let out = String::from_utf8(out).expect("output is UTF-8");
    let got: Vec<&str> = out.lines().collect();
    // `lines()` of the input: a trailing empty line after the last '\n' is no line.
    let expect = input.split('\n').count() - usize::from(input.ends_with('\n'));
    let expect = if input.is_empty() { 0 } else { expect };
    assert_eq!(got.len(), expect, "one output line per input line");
    assert_eq!(s.lines as usize, expect);
    let mut failed = 0;
    for (i, l) in got.iter().enumerate() {
        if let Ok(e) = serde_json::from_str::<ErrorJson>(l) {
            failed += 1;
            assert_eq!(e.line as usize, i + 1);
            assert!(!e.error.is_empty());
        } else {
            let r: ResultJson = serde_json::from_str(l).unwrap_or_else(|e| panic!("line {l}: {e}"));
            assert_unit(r.r_sd, "stream r_sd", l);
        }
    }
    assert_eq!(s.failed, failed);
}
