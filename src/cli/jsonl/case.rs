//! A case line parsed into fixed-size arrays on the stack, so that parsing a line allocates
//! nothing.
//!
//! It accepts and refuses exactly what [`CaseJson`](super::CaseJson) does, with the same
//! messages: the same `serde` derive with the same name, fields and attributes, and arrays
//! read element by element as `f64` like `Vec<f64>` is (same `expecting` text), only
//! counted instead of collected. A wrong count is reported by validation as
//! [`GeometryError::WrongLength`] after the whole line parsed, as with the `Vec` fields.

use std::fmt;

use serde::Deserialize;
use serde::de::{Deserializer, SeqAccess, Visitor};

use crate::geometry::GeometryError;

/// Up to `N` numbers of a JSON array and how many the array had.
#[derive(Debug, Clone, Copy)]
pub(super) struct Fixed<const N: usize> {
    /// The first `N` elements (zero where the array was shorter).
    values: [f64; N],
    /// How many elements the array had, also beyond `N`.
    len: usize,
}

impl<const N: usize> Fixed<N> {
    /// The `N` components, or the error `arr` gives for a `Vec` of another length.
    pub(super) fn get(&self, what: &'static str) -> Result<[f64; N], GeometryError> {
        if self.len == N {
            Ok(self.values)
        } else {
            Err(GeometryError::WrongLength {
                what,
                expected: N,
                got: self.len,
            })
        }
    }
}

struct FixedVisitor<const N: usize>;

impl<'de, const N: usize> Visitor<'de> for FixedVisitor<N> {
    type Value = Fixed<N>;

    // `Vec<T>`'s visitor says this; a field that is no array must read the same.
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a sequence")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Fixed<N>, A::Error> {
        let mut values = [0.0; N];
        let mut len = 0;
        // Elements past N are still parsed as f64, so that a bad one is the same error as
        // in a `Vec<f64>`.
        while let Some(x) = seq.next_element::<f64>()? {
            if let Some(slot) = values.get_mut(len) {
                *slot = x;
            }
            len += 1;
        }
        Ok(Fixed { values, len })
    }
}

impl<'de, const N: usize> Deserialize<'de> for Fixed<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_seq(FixedVisitor::<N>)
    }
}

/// [`super::CaseJson`] without allocations. It has that type's name, since serde's messages
/// name the Rust struct (e.g. "expected struct CaseJson with 4 elements").
#[derive(Debug, Clone, Deserialize)]
pub(super) struct CaseJson {
    pub(super) r_m: Fixed<4>,
    pub(super) r_s: Fixed<4>,
    pub(super) kappa: Fixed<3>,
    #[serde(default)]
    pub(super) p_m: Option<Fixed<3>>,
}

/// Powers of ten, exact in f64.
const POW10: [f64; 20] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19,
];

/// Most digits a number may have for [`number`]: with up to 19 the significand never
/// overflows a u64.
const MAX_DIGITS: usize = 19;

/// Significands up to this are exact in an f64 (2^53).
const EXACT_SIGNIFICAND: u64 = 1 << 53;

/// A number spelt `-?(0|[1-9][0-9]*)(\.[0-9]+)?` with at most [`MAX_DIGITS`] digits, read
/// to the bit as serde_json reads it (with `float_roundtrip`, which this crate turns on:
/// correctly rounded). A significand exact in an f64 divided by an exact power of ten is
/// one correctly rounded operation (Clinger's fast path); a longer one (most 17-digit
/// numbers) goes through the standard library's correctly rounded parser. `None` for
/// any other spelling, which then goes to serde_json.
fn number(s: &[u8], i: &mut usize) -> Option<f64> {
    let mut j = *i;
    let negative = s.get(j) == Some(&b'-');
    j += usize::from(negative);
    // Wrapping: past MAX_DIGITS digits the value is thrown away below.
    let mut significand = 0u64;
    let digits = |j: &mut usize, significand: &mut u64| {
        let start = *j;
        while let Some(&c @ b'0'..=b'9') = s.get(*j) {
            *significand = significand
                .wrapping_mul(10)
                .wrapping_add(u64::from(c - b'0'));
            *j += 1;
        }
        *j - start
    };
    let whole = match s.get(j) {
        // One leading zero only, as JSON wants.
        Some(b'0') => {
            j += 1;
            if matches!(s.get(j), Some(b'0'..=b'9')) {
                return None;
            }
            1
        }
        Some(b'1'..=b'9') => digits(&mut j, &mut significand),
        _ => return None,
    };
    let mut fraction = 0;
    if s.get(j) == Some(&b'.') {
        j += 1;
        fraction = digits(&mut j, &mut significand);
        if fraction == 0 {
            return None;
        }
    }
    if whole + fraction > MAX_DIGITS || matches!(s.get(j), Some(b'e' | b'E')) {
        return None;
    }
    let x = if significand <= EXACT_SIGNIFICAND {
        let mut x = significand as f64;
        if fraction > 0 {
            x /= POW10[fraction];
        }
        if negative { -x } else { x }
    } else {
        // The spelling was checked above: ASCII digits, an optional sign and point.
        std::str::from_utf8(&s[*i..j]).ok()?.parse::<f64>().ok()?
    };
    *i = j;
    Some(x)
}

/// Step over `lit` at `s[*i..]`.
fn expect(s: &[u8], i: &mut usize, lit: &[u8]) -> Option<()> {
    let end = *i + lit.len();
    (s.get(*i..end)? == lit).then(|| *i = end)
}

/// `n,n,...]` with exactly `N` numbers of [`number`]'s spelling.
fn array<const N: usize>(s: &[u8], i: &mut usize) -> Option<Fixed<N>> {
    let mut values = [0.0; N];
    for (k, v) in values.iter_mut().enumerate() {
        if k > 0 {
            expect(s, i, b",")?;
        }
        *v = number(s, i)?;
    }
    expect(s, i, b"]")?;
    Some(Fixed { values, len: N })
}

/// The line as compact JSON writers (serde_json, Python's `json.dumps` with
/// `separators=(",", ":")`) write a case: `{"r_m":[..],"r_s":[..],"kappa":[..]}` with an
/// optional `"p_m":[..]` last, no whitespace, plain numbers. Such a line is a case that
/// serde_json reads to the same values, so `None` (any other line, also a valid one) only
/// means: let serde_json read it.
pub(super) fn compact(line: &[u8]) -> Option<CaseJson> {
    let mut i = 0;
    expect(line, &mut i, br#"{"r_m":["#)?;
    let r_m = array::<4>(line, &mut i)?;
    expect(line, &mut i, br#","r_s":["#)?;
    let r_s = array::<4>(line, &mut i)?;
    expect(line, &mut i, br#","kappa":["#)?;
    let kappa = array::<3>(line, &mut i)?;
    let p_m = match expect(line, &mut i, br#","p_m":["#) {
        Some(()) => Some(array::<3>(line, &mut i)?),
        None => None,
    };
    expect(line, &mut i, b"}")?;
    (i == line.len()).then_some(CaseJson {
        r_m,
        r_s,
        kappa,
        p_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn serde_f64(s: &str) -> Option<f64> {
        serde_json::from_str::<f64>(s).ok()
    }

    /// `number` on a whole string: Some only if it read all of it.
    fn ours(s: &str) -> Option<f64> {
        let mut i = 0;
        number(s.as_bytes(), &mut i).filter(|_| i == s.len())
    }

    #[test]
    fn numbers_at_the_edges() {
        for s in [
            "0",
            "-0",
            "0.0",
            "-0.0",
            "1",
            "-1",
            "0.5",
            "9999999999999999999",
            "999999999999999999.9",
            "0.000000000000000001",
            "18446744073709551615",
            "0.15374606059683366",
            "-0.9082995296471789",
            "1.7976931348623157",
            "123456789012345678.9",
            "4.9406564584124654",
            "0.1",
            "0.30000000000000004",
        ] {
            let (a, b) = (ours(s), serde_f64(s));
            if let Some(a) = a {
                let b = b.unwrap_or_else(|| panic!("{s}: serde_json refused what we read"));
                assert_eq!(a.to_bits(), b.to_bits(), "{s}: {a} vs {b}");
            }
        }
        // Spellings left to serde_json: too many digits, exponents, JSON-invalid ones.
        for s in [
            "12345678901234567890",
            "0.12345678901234567890",
            "1e5",
            "1E5",
            "01",
            "1.",
            "-",
            ".5",
            "+1",
            "--1",
            "1.2.3",
        ] {
            assert_eq!(ours(s), None, "{s}");
        }
        assert_eq!(ours("-0").map(f64::to_bits), Some((-0.0f64).to_bits()));
    }

    #[test]
    fn compact_reads_what_serde_reads() {
        let line =
            br#"{"r_m":[1,0,0,0],"r_s":[0.5,-0.5,0.5,-0.5],"kappa":[0,0,2],"p_m":[-0,1.25,3]}"#;
        let c = compact(line).expect("compact");
        let s: CaseJson = serde_json::from_slice(line).unwrap();
        assert_eq!(format!("{c:?}"), format!("{s:?}"));
        for other in [
            &br#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,2]} "#[..],
            br#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,2,1]}"#,
            br#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,2],"p_m":null}"#,
            br#"{"r_s":[1,0,0,0],"r_m":[1,0,0,0],"kappa":[0,0,2]}"#,
            br#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0, 0,2]}"#,
            br#"{"r_m":[1,0,0,0],"r_s":[1,0,0,0],"kappa":[0,0,2],"x":1}"#,
        ] {
            assert!(
                compact(other).is_none(),
                "{}",
                String::from_utf8_lossy(other)
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 20_000, ..ProptestConfig::default() })]

        /// Any digit string in the accepted spelling reads to serde_json's bits; near-misses
        /// (exponents, extra zeros or points) are left to it.
        #[test]
        fn number_is_serde_jsons(s in "-?(0|[1-9][0-9]{0,20})(\\.[0-9]{1,21})?([eE][+-]?[0-9]{1,3})?|-?0[0-9]{1,3}|[0-9.]{1,6}") {
            if let Some(a) = ours(&s) {
                let b = serde_f64(&s);
                prop_assert!(b.is_some(), "{} read by us, refused by serde_json", s);
                prop_assert_eq!(a.to_bits(), b.unwrap().to_bits(), "{}", s);
            }
        }

        /// Shortest (zmij) spellings of arbitrary finite floats, as serde_json writes them.
        #[test]
        fn written_floats_read_back_as_serde_does(bits in any::<u64>(), small in -1.0f64..1.0) {
            for x in [f64::from_bits(bits), small] {
                if !x.is_finite() { continue; }
                let s = serde_json::to_string(&x).unwrap();
                if let Some(a) = ours(&s) {
                    prop_assert_eq!(a.to_bits(), serde_f64(&s).unwrap().to_bits(), "{}", s);
                }
            }
        }
    }
}
