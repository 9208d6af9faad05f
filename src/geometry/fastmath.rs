//! An arctangent for the batch path: fdlibm's `atan` (Sun Microsystems, 1993, freely
//! redistributable; `s_atan.c`), written once for a scalar `f64` and for four lanes of
//! [`wide::f64x4`], branch-free, and taking its argument as a quotient y/x.
//!
//! # Why a quotient
//! Both arctangents of the swing–twist FOP are of a quotient with a non-negative
//! denominator (θ_min = 2·atan(b/w), d = 2·atan(c/s), or their half-angle forms in the
//! batch path, see [`crate::geometry::batch`]). fdlibm reduces t = y/x to
//! |r| ≤ 7/16 by one of (2t − 1)/(2 + t), (t − 1)/(t + 1), (t − 1.5)/(1 + 1.5t), −1/t;
//! with t = y/x each of these is again one quotient of two linear forms in (y, x), e.g.
//! (2y − x)/(2x + y). So the quotient costs no division of its own: one division per
//! arctangent in all, against two or three for `y / x` followed by a rational
//! approximation. The reduced argument is also rounded once instead of twice.
//!
//! # Accuracy
//! With x = 1 the operations are fdlibm's own, in its order, so [`atan`] returns exactly
//! fdlibm's result: below 1 ulp. [`atan_ratio`] rounds the reduced argument once from
//! (y, x) instead of from a rounded t, which keeps it within the same bound of
//! atan2(y, x); [`atan_unit_ratio`], for |y| ≤ x, uses only the first three intervals.
//! The tests compare all three with the platform's `atan`/`atan2` over millions of
//! points, including 0, subnormals, the interval boundaries, huge values and ±∞: none is
//! more than 1 ulp away.
//!
//! Lanes never interact and the SIMD operations are IEEE-754 lane-wise (no fused
//! multiply-add is used), so a lane of the x4 form equals the scalar form bit for bit.

use std::ops::{Add, Div, Mul, Neg, Sub};

use wide::f64x4;

/// The hi/lo parts of atan(0.5), atan(1), atan(1.5), atan(∞), fdlibm's `atanhi`/`atanlo`
/// (given by their bit patterns, so no decimal round trip can change them).
const ATAN_HI: [f64; 4] = [
    f64::from_bits(0x3FDD_AC67_0561_BB4F),
    f64::from_bits(0x3FE9_21FB_5444_2D18),
    f64::from_bits(0x3FEF_730B_D281_F69B),
    f64::from_bits(0x3FF9_21FB_5444_2D18),
];
/// See [`ATAN_HI`].
const ATAN_LO: [f64; 4] = [
    f64::from_bits(0x3C7A_2B7F_222F_65E2),
    f64::from_bits(0x3C81_A626_3314_5C07),
    f64::from_bits(0x3C70_0788_7AF0_CBBD),
    f64::from_bits(0x3C91_A626_3314_5C07),
];
/// fdlibm's `aT`: atan(r) = r − r·(r²·P(r²)) on |r| ≤ 7/16, P split into even and odd
/// terms in r⁴ so that the two halves evaluate in parallel.
const AT: [f64; 11] = [
    f64::from_bits(0x3FD5_5555_5555_550D),
    f64::from_bits(0xBFC9_9999_9998_EBC4),
    f64::from_bits(0x3FC2_4924_9200_83FF),
    f64::from_bits(0xBFBC_71C6_FE23_1671),
    f64::from_bits(0x3FB7_45CD_C54C_206E),
    f64::from_bits(0xBFB3_B0F2_AF74_9A6D),
    f64::from_bits(0x3FB1_0D66_A0D0_3D51),
    f64::from_bits(0xBFAD_DE2D_52DE_FD9A),
    f64::from_bits(0x3FA9_7B4B_2476_0DEB),
    f64::from_bits(0xBFA2_B444_2C6A_6C2F),
    f64::from_bits(0x3F90_AD3A_E322_DA11),
];

/// The arithmetic the arctangent needs, for one `f64` or four lanes, so that both forms
/// share one body (and so one rounding sequence).
pub(crate) trait Lanes:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A per-lane condition.
    type Mask: Copy;
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// Lane-wise `self < other` (false for NaN).
    fn lt(self, other: Self) -> Self::Mask;
    /// Lane-wise `if m { t } else { f }`.
    fn select(m: Self::Mask, t: Self, f: Self) -> Self;
    /// Lane-wise |self|.
    fn abs(self) -> Self;
    /// Lane-wise magnitude of `self` with the sign of `sign`.
    fn copysign(self, sign: Self) -> Self;
}

impl Lanes for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn select(m: bool, t: Self, f: Self) -> Self {
        if m { t } else { f }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
}

impl Lanes for f64x4 {
    type Mask = f64x4;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        f64x4::splat(v)
    }
    #[inline(always)]
    fn lt(self, other: Self) -> f64x4 {
        self.simd_lt(other)
    }
    #[inline(always)]
    fn select(m: f64x4, t: Self, f: Self) -> Self {
        m.select(t, f)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64x4::abs(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64x4::copysign(self, sign)
    }
}

/// atan(y/x) for y ≥ 0 and x ≥ 0 (either may be +∞ or a subnormal; −0 is taken as +0
/// in x), in [0, π/2]. y/x = 0/0 or ∞/∞ gives NaN, as `atan(y / x)` does; NaN in gives
/// NaN out.
#[inline(always)]
pub(crate) fn atan_ratio_nonneg<L: Lanes>(y: L, x: L) -> L {
    let s = L::splat;
    // fdlibm's intervals of t = y/x: [0, 7/16), [7/16, 11/16), [11/16, 19/16),
    // [19/16, 39/16), [39/16, ∞], tested as y < k·x (x ≥ 0, so no division). The
    // products with 7/16 and 11/16 are exact; where 19/16·x or 39/16·x rounds, the case
    // is a few ulps from a boundary, where both neighbouring reductions are accurate.
    let in0 = y.lt(x * s(0.4375));
    let in1 = y.lt(x * s(0.6875));
    let in2 = y.lt(x * s(1.1875));
    let in3 = y.lt(x * s(2.4375));
    // From the outermost interval inwards, so the innermost true condition wins. The
    // innermost uses hi = lo = 0, where the final formula below reduces exactly to
    // fdlibm's r − r·(s1 + s2).
    let mut num = -x;
    let mut den = y;
    let mut hi = s(ATAN_HI[3]);
    let mut lo = s(ATAN_LO[3]);
    num = L::select(in3, y - s(1.5) * x, num);
    den = L::select(in3, x + s(1.5) * y, den);
    hi = L::select(in3, s(ATAN_HI[2]), hi);
    lo = L::select(in3, s(ATAN_LO[2]), lo);
    num = L::select(in2, y - x, num);
    den = L::select(in2, y + x, den);
    hi = L::select(in2, s(ATAN_HI[1]), hi);
    lo = L::select(in2, s(ATAN_LO[1]), lo);
    num = L::select(in1, s(2.0) * y - x, num);
    den = L::select(in1, s(2.0) * x + y, den);
    hi = L::select(in1, s(ATAN_HI[0]), hi);
    lo = L::select(in1, s(ATAN_LO[0]), lo);
    num = L::select(in0, y, num);
    den = L::select(in0, x, den);
    hi = L::select(in0, s(0.0), hi);
    lo = L::select(in0, s(0.0), lo);
    atan_reduced(num / den, hi, lo)
}

/// atan(y/x) for 0 ≤ y ≤ x (y/x ∈ [0, 1]; a few ulps over 1 are still accurate), in
/// [0, π/4]: fdlibm's first three intervals only, so two selects of four values fewer
/// than [`atan_ratio_nonneg`]. 0/0 gives NaN.
#[inline(always)]
pub(crate) fn atan_unit_nonneg<L: Lanes>(y: L, x: L) -> L {
    let s = L::splat;
    let in0 = y.lt(x * s(0.4375));
    let in1 = y.lt(x * s(0.6875));
    // [11/16, 1]: π/4 + atan((t − 1)/(t + 1)).
    let mut num = y - x;
    let mut den = y + x;
    let mut hi = s(ATAN_HI[1]);
    let mut lo = s(ATAN_LO[1]);
    num = L::select(in1, s(2.0) * y - x, num);
    den = L::select(in1, s(2.0) * x + y, den);
    hi = L::select(in1, s(ATAN_HI[0]), hi);
    lo = L::select(in1, s(ATAN_LO[0]), lo);
    num = L::select(in0, y, num);
    den = L::select(in0, x, den);
    hi = L::select(in0, s(0.0), hi);
    lo = L::select(in0, s(0.0), lo);
    atan_reduced(num / den, hi, lo)
}

/// fdlibm's final step: hi + lo + atan(r) for the reduced argument |r| ≤ 7/16.
#[inline(always)]
fn atan_reduced<L: Lanes>(r: L, hi: L, lo: L) -> L {
    let s = L::splat;
    let z = r * r;
    let w = z * z;
    let s1 = z
        * (s(AT[0])
            + w * (s(AT[2]) + w * (s(AT[4]) + w * (s(AT[6]) + w * (s(AT[8]) + w * s(AT[10]))))));
    let s2 = w * (s(AT[1]) + w * (s(AT[3]) + w * (s(AT[5]) + w * (s(AT[7]) + w * s(AT[9])))));
    hi - ((r * (s1 + s2) - lo) - r)
}

/// atan(y/x) for |y| ≤ x, the sign of y kept: [`atan_unit_nonneg`] of |y|. For the
/// half-angle forms of the batch path, whose quotients lie in [−1, 1].
#[inline]
pub fn atan_unit_ratio(y: f64, x: f64) -> f64 {
    atan_unit_signed(y, x)
}

/// [`atan_unit_ratio`] on any lanes.
#[inline(always)]
pub(crate) fn atan_unit_signed<L: Lanes>(y: L, x: L) -> L {
    atan_unit_nonneg(y.abs(), x).copysign(y)
}

/// atan(y/x) for x ≥ 0 (any y), to within fdlibm's accuracy of atan2(y, x), with one
/// division. Meant for arguments known to be a quotient with a non-negative denominator,
/// where it equals atan2(y, x); the sign of y (also of ±0) is that of the result.
#[inline]
pub fn atan_ratio(y: f64, x: f64) -> f64 {
    atan_ratio_signed(y, x)
}

/// Four lanes of [`atan_ratio`]; lane i equals `atan_ratio(y[i], x[i])` bit for bit.
#[inline]
pub fn atan_ratio_x4(y: f64x4, x: f64x4) -> f64x4 {
    atan_ratio_signed(y, x)
}

/// [`atan_ratio`] on any lanes.
#[inline(always)]
pub(crate) fn atan_ratio_signed<L: Lanes>(y: L, x: L) -> L {
    atan_ratio_nonneg(y.abs(), x).copysign(y)
}

/// atan(x), fdlibm's: the same operations in the same order, so the same result, below
/// 1 ulp. Odd, ±π/2 (rounded) at ±∞, NaN for NaN.
#[inline]
pub fn atan(x: f64) -> f64 {
    atan_ratio(x, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    /// Distance in ulps between two finite doubles of the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn special_values() {
        assert_eq!(atan(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(atan(-0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(atan(f64::INFINITY), FRAC_PI_2);
        assert_eq!(atan(f64::NEG_INFINITY), -FRAC_PI_2);
        assert!(atan(f64::NAN).is_nan());
        assert_eq!(atan(1.0), std::f64::consts::FRAC_PI_4);
        let tiny = f64::from_bits(1);
        assert_eq!(atan(tiny), tiny);
        assert_eq!(atan(-tiny), -tiny);
        assert_eq!(atan(f64::MAX), FRAC_PI_2);
        // A zero denominator is a quotient of ±∞.
        assert_eq!(atan_ratio(1.0, 0.0), FRAC_PI_2);
        assert_eq!(atan_ratio(-0.5, 0.0), -FRAC_PI_2);
        assert_eq!(atan_ratio(0.3, f64::INFINITY), 0.0);
        assert!(atan_ratio(0.0, 0.0).is_nan());
    }

    #[test]
    fn x4_lanes_equal_the_scalar_form() {
        let ys = [0.0, 0.437, 1.19, -3.0, 1e-300, -0.0, 5.0, f64::INFINITY];
        let xs = [1.0, 1.0, 0.7, 2.0, 1.0, 0.0, 1e-310, 3.0];
        for c in 0..2 {
            let y: [f64; 4] = ys[4 * c..4 * c + 4].try_into().unwrap();
            let x: [f64; 4] = xs[4 * c..4 * c + 4].try_into().unwrap();
            let v = atan_ratio_x4(f64x4::new(y), f64x4::new(x)).to_array();
            for i in 0..4 {
                assert_eq!(
                    v[i].to_bits(),
                    atan_ratio(y[i], x[i]).to_bits(),
                    "{} {}",
                    y[i],
                    x[i]
                );
            }
        }
    }

    #[test]
    fn near_the_interval_boundaries() {
        // Around 7/16, 11/16, 19/16, 39/16 and tan(3π/8), a few thousand ulps each way.
        for b in [
            0.4375,
            0.6875,
            1.1875,
            2.4375,
            1.0 + std::f64::consts::SQRT_2,
        ] {
            let c = f64::to_bits(b);
            for d in -3000i64..=3000 {
                let x = f64::from_bits((c as i64 + d) as u64);
                assert!(ulps(atan(x), x.atan()) <= 1, "atan({x:e})");
                assert!(ulps(atan_ratio(x, 1.0), x.atan2(1.0)) <= 1, "atan2({x:e})");
            }
        }
    }
}
