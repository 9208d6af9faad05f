//! The kernel in 256-bit AVX registers, for CPUs that have them (the binary itself
//! targets SSE2): four lanes per instruction instead of two, and the same operations in
//! the same order, so the same results bit for bit (no fused multiply-add is enabled).

use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

use super::{Block, FopOptions, IomCommand, MAX_LANES, MapInput, MapOutput, Pair};
use crate::geometry::fastmath::Lanes;
use crate::geometry::fop::Fop;
use crate::geometry::so3::{Axis, Rot};

/// Four lanes in a `__m256d`.
///
/// Its operations use AVX instructions without checking for them: values of this
/// type exist only inside the two functions below, which are entered only after
/// `is_x86_feature_detected!("avx")`.
#[derive(Clone, Copy)]
pub(super) struct Avx(__m256d);

macro_rules! binop {
    ($tr:ident, $f:ident, $op:ident) => {
        impl $tr for Avx {
            type Output = Avx;
            #[inline(always)]
            fn $f(self, o: Avx) -> Avx {
                // SAFETY: see the type's docs.
                Avx(unsafe { $op(self.0, o.0) })
            }
        }
    };
}
binop!(Add, add, _mm256_add_pd);
binop!(Sub, sub, _mm256_sub_pd);
binop!(Mul, mul, _mm256_mul_pd);
binop!(Div, div, _mm256_div_pd);

/// The sign bits.
#[inline(always)]
fn sign() -> __m256d {
    // SAFETY: see the type's docs.
    unsafe { _mm256_set1_pd(-0.0) }
}

impl Neg for Avx {
    type Output = Avx;
    #[inline(always)]
    fn neg(self) -> Avx {
        // SAFETY: see the type's docs.
        Avx(unsafe { _mm256_xor_pd(self.0, sign()) })
    }
}

impl Lanes for Avx {
    type Mask = __m256d;
    #[inline(always)]
    fn splat(v: f64) -> Self {
        // SAFETY: see the type's docs.
        Avx(unsafe { _mm256_set1_pd(v) })
    }
    #[inline(always)]
    fn lt(self, o: Self) -> __m256d {
        // SAFETY: see the type's docs.
        unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn select(m: __m256d, t: Self, f: Self) -> Self {
        // SAFETY: see the type's docs.
        Avx(unsafe { _mm256_blendv_pd(f.0, t.0, m) })
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // SAFETY: see the type's docs.
        Avx(unsafe { _mm256_andnot_pd(sign(), self.0) })
    }
    #[inline(always)]
    fn copysign(self, s: Self) -> Self {
        // SAFETY: see the type's docs.
        Avx(unsafe { _mm256_or_pd(_mm256_andnot_pd(sign(), self.0), _mm256_and_pd(sign(), s.0)) })
    }
}

impl Block for Avx {
    const LANES: usize = 4;
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        // SAFETY: see the type's docs.
        Avx(unsafe { _mm256_set_pd(f(3), f(2), f(1), f(0)) })
    }
    #[inline(always)]
    fn store(self, out: &mut [f64; MAX_LANES]) {
        // SAFETY: see the type's docs; the store writes out[0..4].
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) };
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: see the type's docs.
        Avx(unsafe { _mm256_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn gt(self, o: Self) -> __m256d {
        // SAFETY: see the type's docs.
        unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn le(self, o: Self) -> __m256d {
        // SAFETY: see the type's docs.
        unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0) }
    }
    #[inline(always)]
    fn bits(m: __m256d) -> u32 {
        // SAFETY: see the type's docs.
        unsafe { _mm256_movemask_pd(m) as u32 }
    }
}

/// [`super::iom_blocks`] in AVX lanes.
///
/// # Safety
/// The CPU must have AVX.
#[target_feature(enable = "avx")]
pub(super) unsafe fn iom_blocks(
    inputs: &[MapInput],
    opts: &FopOptions,
    previous_theta: Option<&[f64]>,
    out: &mut [MapOutput],
) {
    super::iom_blocks::<Pair<Avx>>(inputs, opts, previous_theta, out)
}

/// [`super::command_blocks`] in AVX lanes.
///
/// # Safety
/// The CPU must have AVX.
#[target_feature(enable = "avx")]
pub(super) unsafe fn command_blocks(
    inputs: &[MapInput],
    opts: &FopOptions,
    previous_theta: Option<&[f64]>,
    out: &mut [IomCommand],
) {
    super::command_blocks::<Pair<Avx>>(inputs, opts, previous_theta, out)
}

/// [`super::fop_blocks`] in AVX lanes.
///
/// # Safety
/// The CPU must have AVX.
#[target_feature(enable = "avx")]
pub(super) unsafe fn fop_blocks(
    r_m: &[Rot],
    r_s: &[Rot],
    kappa: &[Axis],
    opts: &FopOptions,
    previous_theta: Option<&[f64]>,
    out: &mut [Fop],
) {
    super::fop_blocks::<Pair<Avx>>(r_m, r_s, kappa, opts, previous_theta, out)
}
