//! URL queries: the pure `url_query` module (the app's own query parser sits behind
//! private modules and is not reachable from tests).

use iom_viz::url_query::{key_value, pairs, percent_decode, pieces, raw_pieces};

use super::{Outcome, Rng};

/// A query-like string: mostly the characters that matter (`%`, hex digits, `+`, `&`,
/// `=`, `?`) and some multi-byte ones.
pub fn query(rng: &mut Rng) -> String {
    const CHARS: [&str; 22] = [
        "%",
        "%",
        "2",
        "0",
        "F",
        "f",
        "c",
        "3",
        "A",
        "9",
        "g",
        "+",
        "&",
        "=",
        "?",
        "é",
        "😀",
        "%C3%A9",
        "%FF",
        "%+A",
        "token",
        "ws%3A%2F%2Fh",
    ];
    let n = rng.below(40);
    (0..n).map(|_| *rng.pick(&CHARS)).collect()
}

/// A strict encoder written here (every byte outside `[A-Za-z0-9_.~-]` as `%XY`), to
/// check decoding independently.
pub fn encode(s: &str) -> String {
    let mut out = String::new();
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || b"-_.~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

/// Check the query functions on one string. None of them can refuse, so every case is
/// "accepted"; the checks are structural:
/// - pieces are non-empty, contain no `&`, and joined with `&` give the query less its
///   empty pieces (and its leading `?` for [`pieces`]);
/// - a piece is `key` or `key=value` exactly;
/// - [`pairs`] decodes the same keys and values as [`percent_decode`] of the pieces;
/// - decoding a string without `%` and `+` is the identity, and grows a text at most 3×;
/// - `percent_decode(encode(d))` gives back `d` for the decoded text `d`.
pub fn check_query(q: &str) -> Outcome {
    let raw: Vec<&str> = raw_pieces(q).collect();
    for p in &raw {
        assert!(!p.is_empty() && !p.contains('&'), "{p:?} of {q:?}");
    }
    let kept: Vec<&str> = q.split('&').filter(|p| !p.is_empty()).collect();
    assert_eq!(raw, kept);
    let stripped = q.strip_prefix('?').unwrap_or(q);
    let ps: Vec<&str> = pieces(q).collect();
    assert_eq!(ps, raw_pieces(stripped).collect::<Vec<_>>());
    let decoded: Vec<(String, String)> = pairs(q).collect();
    assert_eq!(decoded.len(), ps.len());
    for (piece, (k, v)) in ps.iter().zip(&decoded) {
        let (rk, rv) = key_value(piece);
        match rv {
            Some(rv) => assert_eq!(format!("{rk}={rv}"), *piece),
            None => {
                assert_eq!(rk, *piece);
                assert!(!piece.contains('='));
            }
        }
        assert_eq!(*k, percent_decode(rk));
        assert_eq!(*v, percent_decode(rv.unwrap_or("")));
    }
    let d = percent_decode(q);
    if !q.contains('%') && !q.contains('+') {
        assert_eq!(d, q);
    }
    // Decoding gives at most one byte per input byte; each invalid byte becomes at most
    // one U+FFFD (3 bytes).
    assert!(d.len() <= 3 * q.len(), "{q:?} → {d:?}");
    assert_eq!(percent_decode(&encode(&d)), d, "round trip of {d:?}");
    Outcome::Accepted
}
