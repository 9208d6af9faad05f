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
#[derive(Debug, Clone, Copy, Deserialize)]
pub(super) struct CaseJson {
    pub(super) r_m: Fixed<4>,
    pub(super) r_s: Fixed<4>,
    pub(super) kappa: Fixed<3>,
    #[serde(default)]
    pub(super) p_m: Option<Fixed<3>>,
}
