//! Many mappings at once: the swing–twist FOP (eq 9–11) and IOM (eq 28–29) over slices,
//! four cases at a time in [`wide::f64x4`] lanes.
//!
//! # What a lane computes
//! The same as [`fop_twist`], operation for operation: q = R_mᵀR_s with nalgebra's
//! product formula, the sign flip at w < 0, b = v·κ, c = ‖v × κ‖, s = √(w² + b²) and
//! R⊥ = R_m·(w, bκ)/s in nalgebra's order, so w, b, c, s and R_sd are the scalar path's
//! bit for bit. Only the two arctangents differ: [`fastmath::atan_ratio_x4`] takes
//! θ_min = 2·atan(b/w) and d = 2·atan(c/s) from the quotients directly (one division each,
//! below 1 ulp), where the scalar path calls the platform's `atan` on a rounded quotient.
//! θ_min, the distance and the margin therefore agree with [`fop_twist`] to a few ulps
//! (the tests bound them by 1e-13); R_sd is the same.
//!
//! # The degenerate rule and the flags
//! A lane whose margin is below [`FopOptions::degenerate_below`], or ≤ 0, is computed
//! again by [`fop_twist`] itself, with its previous θ, so the degenerate rule is exactly
//! the scalar one. The flags are the scalar ones too: the two margins differ by at most a
//! few 1e-16 (both are π − 2·atan of the same c and s), so a lane within
//! [`CLASSIFY_GUARD`] of either threshold also takes the scalar path, and every other
//! lane classifies its margin on the same side of both thresholds as the scalar path.
//!
//! A slice whose length is not a multiple of 4 ends in a block padded with copies of its
//! last case, so a case's result does not depend on where it stands in the slice.
//!
//! [`fop_twist`]: super::fop::fop_twist

use std::f64::consts::PI;

use nalgebra::Quaternion;
use wide::f64x4;

use super::fastmath;
use super::fop::{Fop, FopOptions, fop_twist};
use super::mapping::{MapInput, MapOutput, Method, map};
use super::so3::{Axis, Rot};

/// A lane whose margin lies within this distance (rad) of [`FopOptions::degenerate_below`]
/// or [`FopOptions::warn_below`], or below it above 0, is left to the scalar path.
///
/// The batch margin and the scalar one are π − 2·atan of the same c and s, with
/// arctangents within 1 ulp and arguments rounded differently by at most two ulps: they
/// differ by at most ~2e-15 (the tests measure ≤ 1e-15). This guard is a thousand times
/// that, and lanes so close to a threshold are rare enough to cost nothing.
pub const CLASSIFY_GUARD: f64 = 1e-12;

/// A slice of a batch call whose length does not match the inputs'.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{what} has {got} entries, but the batch has {expected} cases")]
pub struct BatchLengthError {
    /// Which argument (e.g. "out", "previous_theta", "kappa").
    pub what: &'static str,
    /// The number of cases (the length of the first input slice).
    pub expected: usize,
    /// The argument's length.
    pub got: usize,
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), BatchLengthError> {
    if expected == got {
        Ok(())
    } else {
        Err(BatchLengthError {
            what,
            expected,
            got,
        })
    }
}

/// Four cases in structure-of-arrays form: R_m and R_s as (w, x, y, z), κ as (x, y, z).
struct In4 {
    rm: [f64x4; 4],
    rs: [f64x4; 4],
    k: [f64x4; 3],
}

impl In4 {
    #[inline(always)]
    fn gather(r_m: [&Rot; 4], r_s: [&Rot; 4], k: [&Axis; 4]) -> Self {
        // nalgebra stores a quaternion as [x, y, z, w].
        let q = |r: [&Rot; 4], i: usize| f64x4::new(r.map(|r| r.coords[i]));
        let v = |k: [&Axis; 4], i: usize| f64x4::new(k.map(|k| k[i]));
        In4 {
            rm: [q(r_m, 3), q(r_m, 0), q(r_m, 1), q(r_m, 2)],
            rs: [q(r_s, 3), q(r_s, 0), q(r_s, 1), q(r_s, 2)],
            k: [v(k, 0), v(k, 1), v(k, 2)],
        }
    }
}

/// The results of four lanes, and which of them the scalar path must redo.
struct Out4 {
    theta: [f64; 4],
    distance: [f64; 4],
    margin: [f64; 4],
    /// R⊥ as (w, x, y, z).
    r_perp: [[f64; 4]; 4],
    /// Bit i set: lane i is degenerate or within [`CLASSIFY_GUARD`] of a threshold.
    scalar: u32,
}

/// nalgebra's Hamilton product a·b on (w, x, y, z) lanes, in its operation order (so
/// that the result equals `Rot * Rot` bit for bit).
#[inline(always)]
fn qmul(a: [f64x4; 4], b: [f64x4; 4]) -> [f64x4; 4] {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// The swing–twist FOP of [`fop_twist`] on four lanes, up to the degenerate rule.
#[inline(always)]
fn twist4(c: &In4, opts: &FopOptions) -> Out4 {
    let zero = f64x4::splat(0.0);
    // R_mᵀ is the conjugate: negating x, y, z is exact.
    let [mw, mx, my, mz] = c.rm;
    let q = qmul([mw, -mx, -my, -mz], c.rs);
    // The scalar path flips the sign where w < 0 (strictly: −0 keeps its sign).
    let flip = q[0].simd_lt(zero);
    let [w, vx, vy, vz] = q.map(|x| flip.select(-x, x));
    let [kx, ky, kz] = c.k;
    // nalgebra's dot (a + b) + c and cross product, and norm √((x² + y²) + z²).
    let b = vx * kx + vy * ky + vz * kz;
    let (cx, cy, cz) = (vy * kz - vz * ky, vz * kx - vx * kz, vx * ky - vy * kx);
    let cn = (cx * cx + cy * cy + cz * cz).sqrt();
    let s = (w * w + b * b).sqrt();
    let inv = f64x4::splat(1.0) / s;
    let distance = f64x4::splat(2.0) * fastmath::atan_ratio_x4(cn, s);
    let margin = f64x4::splat(PI) - distance;
    // 2·atan(b/w) ∈ [−π, π]; only −π needs mapping into (−π, π].
    let theta = f64x4::splat(2.0) * fastmath::atan_ratio_x4(b, w);
    let pi = f64x4::splat(PI);
    let theta = theta.simd_le(-pi).select(pi, theta);
    let bi = b * inv;
    let t = [w * inv, bi * kx, bi * ky, bi * kz];
    let r = qmul(c.rm, t);
    // Regular lanes: clear of both thresholds by the guard and above 0. NaN anywhere
    // (thresholds included) fails a comparison and so goes to the scalar path.
    let g = CLASSIFY_GUARD;
    let clear = margin.simd_gt(f64x4::splat(opts.degenerate_below + g))
        & margin.simd_gt(f64x4::splat(g))
        & (margin - f64x4::splat(opts.warn_below))
            .abs()
            .simd_gt(f64x4::splat(g));
    Out4 {
        theta: theta.to_array(),
        distance: distance.to_array(),
        margin: margin.to_array(),
        r_perp: r.map(|x| x.to_array()),
        scalar: !clear.to_bitmask() & 0b1111,
    }
}

/// The four slice indices of block `start` (the last block padded with `len − 1`).
#[inline(always)]
fn lanes(start: usize, len: usize) -> [usize; 4] {
    [0, 1, 2, 3].map(|i| (start + i).min(len - 1))
}

/// The swing–twist foot of perpendicular ([`fop_twist`]) of every case
/// (`r_m[i]`, `r_s[i]`, `kappa[i]`) into `out[i]`, four at a time.
///
/// `previous_theta`, if given, has one entry per case and is passed to the degenerate
/// rule as `Some(previous_theta[i])`: a non-finite entry means no previous θ, as it does
/// for [`fop_twist`]. Agrees with [`fop_twist`] to a few ulps in θ_min, the distance and
/// the margin, with the same R⊥ and the same [`Fop::status`] (see the module docs).
///
/// # Errors
/// A slice whose length differs from `r_m`'s; nothing is written then.
pub fn fop_twist_batch(
    r_m: &[Rot],
    r_s: &[Rot],
    kappa: &[Axis],
    opts: &FopOptions,
    previous_theta: Option<&[f64]>,
    out: &mut [Fop],
) -> Result<(), BatchLengthError> {
    let n = r_m.len();
    check_len("r_s", n, r_s.len())?;
    check_len("kappa", n, kappa.len())?;
    check_len("out", n, out.len())?;
    if let Some(p) = previous_theta {
        check_len("previous_theta", n, p.len())?;
    }
    for start in (0..n).step_by(4) {
        let ix = lanes(start, n);
        let c = In4::gather(
            ix.map(|i| &r_m[i]),
            ix.map(|i| &r_s[i]),
            ix.map(|i| &kappa[i]),
        );
        let o = twist4(&c, opts);
        for (lane, &i) in ix.iter().enumerate().take(n - start) {
            out[i] = if o.scalar & (1 << lane) != 0 {
                fop_twist(
                    &r_m[i],
                    &r_s[i],
                    &kappa[i],
                    opts,
                    previous_theta.map(|p| p[i]),
                )
            } else {
                Fop {
                    theta_min: o.theta[lane],
                    r_perp: rot_of(o.r_perp, lane),
                    distance: o.distance[lane],
                    degenerate_margin: o.margin[lane],
                    status: opts.classify(o.margin[lane]),
                }
            };
        }
    }
    Ok(())
}

/// [`map`] of every case of `inputs` into `out[i]` with one method.
///
/// [`Method::Iom`] runs four cases at a time (the twist FOP as in [`fop_twist_batch`],
/// eq 29: R_sd = R⊥, eq 28: p_sd = p_m); every other method calls [`map`] per case.
/// `previous_theta` is as for [`fop_twist_batch`]: entry i is passed as
/// `Some(previous_theta[i])`, so a non-finite entry means none.
///
/// # Errors
/// `out` or `previous_theta` of another length than `inputs`; nothing is written then.
pub fn map_batch(
    method: Method,
    inputs: &[MapInput],
    opts: &FopOptions,
    previous_theta: Option<&[f64]>,
    out: &mut [MapOutput],
) -> Result<(), BatchLengthError> {
    let n = inputs.len();
    check_len("out", n, out.len())?;
    if let Some(p) = previous_theta {
        check_len("previous_theta", n, p.len())?;
    }
    if method != Method::Iom {
        for (i, (input, o)) in inputs.iter().zip(out.iter_mut()).enumerate() {
            *o = map(method, input, opts, previous_theta.map(|p| p[i]));
        }
        return Ok(());
    }
    for start in (0..n).step_by(4) {
        let ix = lanes(start, n);
        let c = ix.map(|i| &inputs[i]);
        let c = In4::gather(c.map(|c| &c.r_m), c.map(|c| &c.r_s), c.map(|c| &c.kappa));
        let o = twist4(&c, opts);
        for (lane, &i) in ix.iter().enumerate().take(n - start) {
            let input = &inputs[i];
            out[i] = if o.scalar & (1 << lane) != 0 {
                map(Method::Iom, input, opts, previous_theta.map(|p| p[i]))
            } else {
                MapOutput {
                    r_sd: rot_of(o.r_perp, lane),
                    p_sd: input.p_m,
                    theta_min: Some(o.theta[lane]),
                    distance: o.distance[lane],
                    degenerate_margin: Some(o.margin[lane]),
                    status: opts.classify(o.margin[lane]),
                }
            };
        }
    }
    Ok(())
}

/// Lane `lane` of (w, x, y, z) lanes as a rotation (already unit: it is the scalar
/// path's R⊥ bit for bit).
#[inline(always)]
fn rot_of(r: [[f64; 4]; 4], lane: usize) -> Rot {
    Rot::new_unchecked(Quaternion::new(
        r[0][lane], r[1][lane], r[2][lane], r[3][lane],
    ))
}
