//! Shared structured-fuzzing code of the tests/fuzz_*.rs files and `benches/fuzz.rs`: a
//! seeded generator, valid seed inputs of every parser, field-by-field mutation of their
//! JSON trees, text-level mutation (truncation, byte edits, raw non-JSON number tokens,
//! deep nesting) and per-parser checks of the invariants.
//!
//! Each `check_*` function runs a parser directly (no `catch_unwind`: a panic fails the
//! test or aborts the bench) and asserts the invariants of the parser's output: accepted
//! values are finite (unit quaternions within 1e-9), rejections are typed errors whose
//! `Display` is non-empty and names the field or path. It returns whether the case was
//! accepted, for the counts.
#![allow(dead_code)]

#[cfg(feature = "cli")]
pub mod jsonl;
pub mod protocol;
pub mod tuning;
pub mod urdf;
pub mod url;

use serde_json::{Map, Value, json};

/// Cases per parser in CI; `FUZZ_CASES` in the environment overrides it.
pub const CI_CASES: u64 = 10_000;

/// The case count for a CI run: `FUZZ_CASES` or [`CI_CASES`].
pub fn ci_cases() -> u64 {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(CI_CASES)
}

/// The base seed: `FUZZ_SEED` in the environment, else a fixed one (CI is reproducible).
pub fn base_seed() -> u64 {
    std::env::var("FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x1f0e_5eed)
}

/// Whether a parser accepted a case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// The parser returned a value (and its invariants held).
    Accepted,
    /// The parser returned an error (and it was typed and named its field).
    Rejected,
}

/// Accepted and rejected counts of one parser.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Tally {
    /// Cases run.
    pub cases: u64,
    /// Cases rejected.
    pub rejected: u64,
}

impl Tally {
    /// Count one outcome.
    pub fn add(&mut self, o: Outcome) {
        self.cases += 1;
        if o == Outcome::Rejected {
            self.rejected += 1;
        }
    }

    /// Cases accepted.
    pub fn accepted(&self) -> u64 {
        self.cases - self.rejected
    }

    /// Print the CI line, `fuzz <parser>: N cases, M rejected, K accepted`, to stderr.
    pub fn report(&self, parser: &str) {
        eprintln!(
            "fuzz {parser}: {} cases, {} rejected, {} accepted",
            self.cases,
            self.rejected,
            self.accepted()
        );
    }
}

/// splitmix64: small, fast, seedable, and good enough to drive mutations.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    /// The generator of case `i` of a run with base seed `seed` (a case is reproducible
    /// from its index alone).
    pub fn for_case(seed: u64, i: u64) -> Self {
        let mut r = Rng(seed ^ i.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        r.next_u64();
        r
    }

    /// 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// `true` with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[a, b)`.
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.unit()
    }

    /// One element of a non-empty slice.
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    /// A uniformly random unit quaternion `[w, x, y, z]` (Shoemake's method).
    pub fn unit_quat(&mut self) -> [f64; 4] {
        let (u1, u2, u3) = (self.unit(), self.unit(), self.unit());
        let tau = std::f64::consts::TAU;
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        [
            b * (tau * u3).cos(),
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
        ]
    }

    /// A "nice" finite number: mostly ordinary, sometimes extreme or exactly special.
    pub fn number(&mut self) -> f64 {
        match self.below(10) {
            0 => *self.pick(&EDGE_FLOATS),
            1 => f64::from_bits(self.next_u64()),
            _ => self.range(-10.0, 10.0),
        }
    }
}

/// Finite floats at the edges: zeros, the extremes, subnormals, the u32/i64 limits.
pub const EDGE_FLOATS: [f64; 16] = [
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    f64::MAX,
    f64::MIN,
    f64::MIN_POSITIVE,
    5e-324,
    -5e-324,
    1e300,
    4294967296.0,
    -2147483649.0,
    9.223372036854776e18,
    1e9,
    999_999_999.0,
];

/// Number-like tokens that are not JSON, or not representable as f64, spliced into the
/// text in place of a value.
pub const RAW_TOKENS: [&str; 16] = [
    "NaN",
    "-NaN",
    "Infinity",
    "-Infinity",
    "1e400",
    "-1e400",
    "1E+999",
    "1e-400",
    "-0",
    "-0.0",
    "0e0",
    "123456789012345678901234567890",
    "-9223372036854775809",
    "18446744073709551616",
    "01",
    ".5",
];

/// The marker of a raw token in a tree; replaced in the serialised text.
const RAW_MARK: &str = "\u{1}raw";

/// A JSON value of an unexpected type or an edge value, for replacing a field.
pub fn weird_value(rng: &mut Rng) -> Value {
    match rng.below(16) {
        0 => Value::Null,
        1 => json!(rng.chance(0.5)),
        2 => json!(rng.pick(&EDGE_FLOATS)),
        3 => json!(rng.next_u64()),
        4 => json!(-(rng.next_u64() as i64).abs()),
        5 => json!(rng.pick(&[
            "", "1", "NaN", "Infinity", "1e400", "-0", "null", "{}", "true"
        ])),
        6 => json!(long_string(rng)),
        7 => json!(unicode_string(rng)),
        8 => json!([]),
        9 => json!({}),
        10 => json!([rng.number(), rng.number(), rng.number()]),
        11 => nested(rng.below(200) + 1),
        12 => raw_marker(rng),
        13 => json!(rng.number()),
        14 => json!({"secs": rng.number(), "nsecs": rng.number()}),
        _ => random_json(rng, 3),
    }
}

/// A string value that becomes a raw token in [`to_text`].
fn raw_marker(rng: &mut Rng) -> Value {
    Value::String(format!("{RAW_MARK}{}", rng.below(RAW_TOKENS.len())))
}

/// A long string: 1 k to 20 k characters, ASCII or not (one test sends 1 MB).
pub fn long_string(rng: &mut Rng) -> String {
    let n = 1000 + rng.below(19_000);
    let c = *rng.pick(&['a', 'é', '😀', '"', '\\', '\u{0}']);
    std::iter::repeat_n(c, n).collect()
}

/// A short string of awkward characters: controls, quotes, surrogates' neighbours, RTL.
pub fn unicode_string(rng: &mut Rng) -> String {
    const CHARS: [char; 14] = [
        '\u{0}',
        '\u{1f}',
        '"',
        '\\',
        '/',
        'é',
        '\u{202e}',
        '\u{fffd}',
        '\u{ffff}',
        '\u{10ffff}',
        '😀',
        '\u{d7ff}',
        '\u{e000}',
        'x',
    ];
    (0..rng.below(12)).map(|_| *rng.pick(&CHARS)).collect()
}

/// `depth` nested arrays (or objects) around a number.
pub fn nested(depth: usize) -> Value {
    let mut v = json!(1);
    for i in 0..depth {
        v = if i % 2 == 0 {
            json!([v])
        } else {
            json!({"a": v})
        };
    }
    v
}

/// Random JSON of bounded depth.
pub fn random_json(rng: &mut Rng, depth: usize) -> Value {
    let leaf = depth == 0 || rng.chance(0.4);
    if leaf {
        return match rng.below(5) {
            0 => Value::Null,
            1 => json!(rng.chance(0.5)),
            2 => json!(rng.number()),
            3 => json!(unicode_string(rng)),
            _ => json!(*rng.pick(&["op", "publish", "topic", "msg", "/iom/master_pose"])),
        };
    }
    if rng.chance(0.5) {
        Value::Array(
            (0..rng.below(4))
                .map(|_| random_json(rng, depth - 1))
                .collect(),
        )
    } else {
        let keys = [
            "op", "id", "topic", "msg", "type", "pose", "header", "x", "w", "r_m", "kappa",
        ];
        let mut m = Map::new();
        for _ in 0..rng.below(4) {
            m.insert((*rng.pick(&keys)).to_string(), random_json(rng, depth - 1));
        }
        Value::Object(m)
    }
}

/// A path into a JSON tree: object keys and array indices.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

fn paths(v: &Value, prefix: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    match v {
        Value::Object(m) => {
            for (k, child) in m {
                prefix.push(Step::Key(k.clone()));
                out.push(prefix.clone());
                paths(child, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, child) in a.iter().enumerate() {
                prefix.push(Step::Index(i));
                out.push(prefix.clone());
                paths(child, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn parent_mut<'a>(root: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    let mut v = root;
    for s in &path[..path.len() - 1] {
        v = match s {
            Step::Key(k) => v.get_mut(k.as_str())?,
            Step::Index(i) => v.get_mut(*i)?,
        };
    }
    Some(v)
}

/// One field-level mutation of a tree: replace a field's value by a weird one, remove
/// it, rename its key, add an unknown sibling, wrap it in an array, or (rarely) replace
/// the whole tree.
pub fn mutate_tree(rng: &mut Rng, root: &mut Value) {
    let mut all = Vec::new();
    paths(root, &mut Vec::new(), &mut all);
    if all.is_empty() || rng.chance(0.03) {
        *root = weird_value(rng);
        return;
    }
    let path = rng.pick(&all).clone();
    let Some(parent) = parent_mut(root, &path) else {
        return;
    };
    let last = path.last().cloned();
    match (parent, last) {
        (Value::Object(m), Some(Step::Key(k))) => match rng.below(6) {
            0 => {
                m.remove(&k);
            }
            1 => {
                if let Some(v) = m.remove(&k) {
                    let typo = match rng.below(3) {
                        0 => k.to_uppercase(),
                        1 => format!("{k}_"),
                        _ => k.chars().rev().collect(),
                    };
                    m.insert(typo, v);
                }
            }
            2 => {
                m.insert(unicode_string(rng), weird_value(rng));
            }
            3 => {
                if let Some(v) = m.get_mut(&k) {
                    *v = json!([v.take()]);
                }
            }
            _ => {
                m.insert(k, weird_value(rng));
            }
        },
        (Value::Array(a), Some(Step::Index(i))) => match rng.below(4) {
            0 => {
                a.remove(i);
            }
            1 => a.push(weird_value(rng)),
            _ => a[i] = weird_value(rng),
        },
        _ => {}
    }
}

/// Serialise a tree, splicing in the raw tokens of its markers.
pub fn to_text(v: &Value) -> String {
    let mut s = v.to_string();
    if s.contains("\\u0001raw") {
        for (i, tok) in RAW_TOKENS.iter().enumerate().rev() {
            s = s.replace(&format!("\"\\u0001raw{i}\""), tok);
        }
    }
    s
}

/// Text-level damage: cut at a character boundary, insert, delete or replace a byte with
/// a JSON-significant character, or wrap in deep nesting.
pub fn mutate_text(rng: &mut Rng, text: &mut String) {
    let boundary = |t: &str, rng: &mut Rng| {
        let mut i = rng.below(t.len() + 1);
        while !t.is_char_boundary(i) {
            i -= 1;
        }
        i
    };
    const CHARS: [char; 14] = [
        '{', '}', '[', ']', '"', ',', ':', '\\', '0', '-', 'e', '.', ' ', 'é',
    ];
    match rng.below(6) {
        0 => {
            let i = boundary(text, rng);
            text.truncate(i);
        }
        1 => {
            let i = boundary(text, rng);
            text.insert(i, *rng.pick(&CHARS));
        }
        2 if !text.is_empty() => {
            let i = boundary(text, rng);
            if i < text.len() {
                text.remove(i);
            }
        }
        3 => {
            let depth = if rng.chance(0.2) {
                10_000
            } else {
                rng.below(300)
            };
            let (open, close) = if rng.chance(0.5) {
                ("[", "]")
            } else {
                ("{\"a\":", "}")
            };
            *text = format!("{}{text}{}", open.repeat(depth), close.repeat(depth));
        }
        4 => {
            let i = boundary(text, rng);
            let tok = rng.pick(&RAW_TOKENS);
            text.insert_str(i, tok);
        }
        _ => {
            // Trailing garbage after a complete value.
            const TAILS: [&str; 6] = [" ", "x", "{}", "\n", ",", "\u{0}"];
            let tail = TAILS[rng.below(TAILS.len())];
            text.push_str(tail);
        }
    }
}

/// A fuzz input from a valid seed tree: 0 to 3 field mutations, then, with some
/// probability, text-level damage.
pub fn mutate(rng: &mut Rng, seed: &Value) -> String {
    let mut v = seed.clone();
    for _ in 0..rng.below(4) {
        mutate_tree(rng, &mut v);
    }
    let mut text = to_text(&v);
    if rng.chance(0.25) {
        mutate_text(rng, &mut text);
    }
    text
}

/// Every prefix of a text that ends on a character boundary, the empty one included and
/// the whole text excluded.
pub fn truncations(text: &str) -> impl Iterator<Item = &str> {
    (0..text.len())
        .filter(|&i| text.is_char_boundary(i))
        .map(move |i| &text[..i])
}

/// Every f64 inside a JSON tree (numbers only).
pub fn numbers(v: &Value, out: &mut Vec<f64>) {
    match v {
        Value::Number(n) => out.extend(n.as_f64()),
        Value::Array(a) => a.iter().for_each(|x| numbers(x, out)),
        Value::Object(m) => m.values().for_each(|x| numbers(x, out)),
        _ => {}
    }
}

/// `|q| = 1` within 1e-9 and every component finite.
pub fn assert_unit(q: [f64; 4], what: &str, input: &str) {
    assert!(
        q.iter().all(|x| x.is_finite()),
        "{what}: non-finite quaternion {q:?}\ninput: {}",
        clip(input)
    );
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(
        (n - 1.0).abs() <= 1e-9,
        "{what}: |q| = {n}\ninput: {}",
        clip(input)
    );
}

/// An input, shortened for a failure message.
pub fn clip(s: &str) -> String {
    if s.len() <= 600 {
        return s.to_string();
    }
    let mut i = 600;
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    format!("{}… ({} bytes)", &s[..i], s.len())
}

/// Two JSON trees equal but for numbers, which agree within 4 ulp (relative): serde_json's
/// default float parser (without its `float_roundtrip` feature) may read ryu's shortest
/// output back one ulp off.
pub fn assert_json_close(a: &Value, b: &Value) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (
                x.as_f64().unwrap_or(f64::NAN),
                y.as_f64().unwrap_or(f64::NAN),
            );
            assert!((x - y).abs() <= 4.0 * f64::EPSILON * y.abs(), "{x} vs {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len());
            x.iter().zip(y).for_each(|(x, y)| assert_json_close(x, y));
        }
        (Value::Object(x), Value::Object(y)) => {
            assert!(x.keys().eq(y.keys()), "{a} vs {b}");
            x.values()
                .zip(y.values())
                .for_each(|(x, y)| assert_json_close(x, y));
        }
        _ => assert_eq!(a, b),
    }
}
