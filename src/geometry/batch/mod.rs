//! Many mappings at once: the swing–twist FOP (eq 9–11) and IOM (eq 28–29) over slices,
//! in SIMD lanes: four cases per step in [`wide::f64x4`] (SSE2 on x86-64, scalar code on
//! wasm32), or eight per step in two blocks of 256-bit AVX registers where a runtime
//! check finds them. Both run the same operations in the same order without fused
//! multiply-add, so they give the same bits.
//!
//! # What a lane computes
//! What [`fop_twist`] computes: q = R_mᵀR_s with nalgebra's product formula, the sign
//! flip at w < 0, b = v·κ, c = ‖v × κ‖, s = √(w² + b²) and R⊥ = R_m·(w, bκ)/s in
//! nalgebra's order, so w, b, c, s and R_sd are the scalar path's bit for bit. Only the
//! two arctangents differ. The scalar path takes θ_min = 2·atan(b/w) and d = 2·atan(c/s)
//! with the platform's `atan`; a lane takes the half angles
//! θ_min = 4·atan(b/(s + w)) and d = 4·atan(c/(‖q‖ + s)), ‖q‖ = √(s² + c²), whose
//! quotients lie in [−1, 1] (every sum is of non-negative terms, so nothing cancels), with
//! fdlibm's arctangent ([`fastmath`], below 1 ulp) on three of its five intervals. θ_min,
//! the distance and the margin agree with [`fop_twist`] to a few ulps (measured ≤ 4.5e-16,
//! tested ≤ 1e-13); R_sd is the same.
//!
//! # The degenerate rule and the flags
//! A lane whose margin is below [`FopOptions::degenerate_below`], or ≤ 0, is computed
//! again by [`fop_twist`] itself, with its previous θ, so the degenerate rule is exactly
//! the scalar one. The flags are the scalar ones too: the two margins differ by a few
//! ulps of π, so a lane within [`CLASSIFY_GUARD`] of either threshold also takes the
//! scalar path, and every other lane's margin is on the same side of both thresholds as
//! the scalar path's.
//!
//! # The command alone
//! [`iom_batch`] computes the same lanes up to R⊥ and θ_min but neither the distance nor
//! the margin (a root, an arctangent and its division fewer per case), for callers that
//! need the command. Its status comes from bounds on the distance d = 2·atan2(c, s) tested
//! as c² < tan²(A/2)·s² on the kernel's own c² and s² (`Bounds`), with the same guard
//! and the same scalar fallback, so its statuses and degenerate θ are the scalar path's too.
//!
//! A slice whose length is not a multiple of the step ends in a block padded with copies
//! of its last case, so a case's result does not depend on where it stands in the slice.
//!
//! [`fop_twist`]: super::fop::fop_twist

use std::f64::consts::PI;

use nalgebra::{Quaternion, Vector3};
use wide::f64x4;

use super::fastmath::{self, Lanes};
use super::fop::{Degeneracy, Fop, FopOptions, fop_twist};
use super::mapping::{MapInput, MapOutput, Method, map};
use super::so3::{Axis, Rot};

/// A lane whose margin lies within this distance (rad) of [`FopOptions::degenerate_below`]
/// or [`FopOptions::warn_below`], or below it above 0, is left to the scalar path.
///
/// The batch margin and the scalar one are π minus the same angle, from the same w, b and
/// c, by arctangents within 1 ulp of quotients rounded differently by a few ulps: they
/// differ by a few ulps of π, ~2e-15 at most (the tests measure ≤ 4.5e-16). This guard is
/// hundreds of times that, and lanes so close to a threshold are too rare to cost time.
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

/// `out` and `previous_theta` (if given) against the `n` cases.
fn check_outputs(
    n: usize,
    out: usize,
    previous_theta: Option<&[f64]>,
) -> Result<(), BatchLengthError> {
    check_len("out", n, out)?;
    match previous_theta {
        Some(p) => check_len("previous_theta", n, p.len()),
        None => Ok(()),
    }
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

/// What the kernel needs of its lanes beyond the arctangent's arithmetic: one
/// implementation per instruction set, with the same operations, so the same results.
pub(crate) trait Block: Lanes {
    /// How many lanes (at most [`MAX_LANES`]).
    const LANES: usize;
    /// Lane l set to `f(l)`.
    fn from_fn(f: impl Fn(usize) -> f64) -> Self;
    /// The lanes into `out[..LANES]`.
    fn store(self, out: &mut [f64; MAX_LANES]);
    /// Lane-wise √ (correctly rounded).
    fn sqrt(self) -> Self;
    /// Lane-wise `self > other` (false for NaN).
    fn gt(self, other: Self) -> Self::Mask;
    /// Lane-wise `self ≤ other` (false for NaN).
    fn le(self, other: Self) -> Self::Mask;
    /// Bit l set where lane l of `m` is true.
    fn bits(m: Self::Mask) -> u32;
}

/// The most lanes a [`Block`] has.
const MAX_LANES: usize = 8;

impl Block for f64x4 {
    const LANES: usize = 4;
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        f64x4::new([f(0), f(1), f(2), f(3)])
    }
    #[inline(always)]
    fn store(self, out: &mut [f64; MAX_LANES]) {
        out[..4].copy_from_slice(&self.to_array());
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64x4::sqrt(self)
    }
    #[inline(always)]
    fn gt(self, other: Self) -> f64x4 {
        self.simd_gt(other)
    }
    #[inline(always)]
    fn le(self, other: Self) -> f64x4 {
        self.simd_le(other)
    }
    #[inline(always)]
    fn bits(m: f64x4) -> u32 {
        m.to_bitmask()
    }
}

/// Two blocks side by side, every operation issued for both: two independent dependency
/// chains (the kernel is a long chain of √, division and polynomial steps), so that one
/// block's arithmetic fills the other's waits.
///
/// Only the AVX path pairs its blocks (the SSE2 form of f64x4 already issues two halves).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
#[derive(Clone, Copy)]
pub(crate) struct Pair<V>(V, V);

macro_rules! pair_op {
    ($tr:ident, $f:ident) => {
        impl<V: Block> std::ops::$tr for Pair<V> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                Pair(self.0.$f(o.0), self.1.$f(o.1))
            }
        }
    };
}
pair_op!(Add, add);
pair_op!(Sub, sub);
pair_op!(Mul, mul);
pair_op!(Div, div);

impl<V: Block> std::ops::Neg for Pair<V> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Pair(-self.0, -self.1)
    }
}

impl<V: Block> Lanes for Pair<V> {
    type Mask = (V::Mask, V::Mask);
    #[inline(always)]
    fn splat(v: f64) -> Self {
        Pair(V::splat(v), V::splat(v))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self::Mask {
        (self.0.lt(o.0), self.1.lt(o.1))
    }
    #[inline(always)]
    fn select(m: Self::Mask, t: Self, f: Self) -> Self {
        Pair(V::select(m.0, t.0, f.0), V::select(m.1, t.1, f.1))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Pair(self.0.abs(), self.1.abs())
    }
    #[inline(always)]
    fn copysign(self, s: Self) -> Self {
        Pair(self.0.copysign(s.0), self.1.copysign(s.1))
    }
}

impl<V: Block> Block for Pair<V> {
    const LANES: usize = 2 * V::LANES;
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        Pair(V::from_fn(&f), V::from_fn(|l| f(l + V::LANES)))
    }
    #[inline(always)]
    fn store(self, out: &mut [f64; MAX_LANES]) {
        let mut hi = [0.0; MAX_LANES];
        self.0.store(out);
        self.1.store(&mut hi);
        out[V::LANES..2 * V::LANES].copy_from_slice(&hi[..V::LANES]);
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Pair(self.0.sqrt(), self.1.sqrt())
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self::Mask {
        (self.0.gt(o.0), self.1.gt(o.1))
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self::Mask {
        (self.0.le(o.0), self.1.le(o.1))
    }
    #[inline(always)]
    fn bits(m: Self::Mask) -> u32 {
        V::bits(m.0) | V::bits(m.1) << V::LANES
    }
}

/// A block of cases in structure-of-arrays form: R_m and R_s as (w, x, y, z), κ as
/// (x, y, z).
struct In<V> {
    rm: [V; 4],
    rs: [V; 4],
    k: [V; 3],
}

impl<V: Block> In<V> {
    /// Lane l from case `ix[l]`, whose R_m, R_s and κ the three functions give.
    #[inline(always)]
    fn gather<'a>(
        rm: impl Fn(usize) -> &'a Rot,
        rs: impl Fn(usize) -> &'a Rot,
        k: impl Fn(usize) -> &'a Axis,
    ) -> Self {
        // nalgebra stores a quaternion as [x, y, z, w].
        let q = |r: &dyn Fn(usize) -> &'a Rot, i: usize| V::from_fn(|l| r(l).coords[i]);
        let v = |i: usize| V::from_fn(|l| k(l)[i]);
        In {
            rm: [q(&rm, 3), q(&rm, 0), q(&rm, 1), q(&rm, 2)],
            rs: [q(&rs, 3), q(&rs, 0), q(&rs, 1), q(&rs, 2)],
            k: [v(0), v(1), v(2)],
        }
    }
}

impl<V: Block> In<V> {
    /// The block of `inputs` at the slice indices `ix`.
    #[inline(always)]
    fn of_inputs(inputs: &[MapInput], ix: &[usize; MAX_LANES]) -> Self {
        Self::gather(
            |l| &inputs[ix[l]].r_m,
            |l| &inputs[ix[l]].r_s,
            |l| &inputs[ix[l]].kappa,
        )
    }
}

/// The results of a block, lane by lane, and which lanes the scalar path must redo.
struct Out {
    theta: [f64; MAX_LANES],
    distance: [f64; MAX_LANES],
    margin: [f64; MAX_LANES],
    /// R⊥ as (w, x, y, z).
    r_perp: [[f64; MAX_LANES]; 4],
    /// Bit l set: lane l is degenerate or within [`CLASSIFY_GUARD`] of a threshold.
    scalar: u32,
}

/// nalgebra's Hamilton product a·b on (w, x, y, z) lanes, in its operation order (so
/// that the result equals `Rot * Rot` bit for bit).
#[inline(always)]
fn qmul<V: Block>(a: [V; 4], b: [V; 4]) -> [V; 4] {
    let [aw, ax, ay, az] = a;
    let [bw, bx, by, bz] = b;
    [
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ]
}

/// What both kernels compute of a block: the scalar path's c², s², s and R⊥ bit for bit,
/// and θ_min by the half-angle arctangent.
struct Core<V> {
    cc: V,
    ss: V,
    s: V,
    theta: V,
    r: [V; 4],
}

/// The swing–twist FOP of [`fop_twist`] on a block's lanes up to the distance: θ_min and R⊥.
#[inline(always)]
fn core<V: Block>(c: &In<V>) -> Core<V> {
    let sp = V::splat;
    // R_mᵀ is the conjugate: negating x, y, z is exact.
    let [mw, mx, my, mz] = c.rm;
    let q = qmul([mw, -mx, -my, -mz], c.rs);
    // The scalar path flips the sign where w < 0 (strictly: −0 keeps its sign).
    let flip = q[0].lt(sp(0.0));
    let f = |x: V| V::select(flip, -x, x);
    let (w, vx, vy, vz) = (f(q[0]), f(q[1]), f(q[2]), f(q[3]));
    let [kx, ky, kz] = c.k;
    // nalgebra's dot (a + b) + c and cross product, and norm √((x² + y²) + z²).
    let b = vx * kx + vy * ky + vz * kz;
    let (cx, cy, cz) = (vy * kz - vz * ky, vz * kx - vx * kz, vx * ky - vy * kx);
    let cc = cx * cx + cy * cy + cz * cz;
    let ss = w * w + b * b;
    let s = ss.sqrt();
    let inv = sp(1.0) / s;
    // Half angle: θ/2 = atan2(b, w) (w ≥ 0) gives θ = 4·atan(b/(s + w)), a quotient in
    // [−1, 1] (no cancellation: s + w is a sum of non-negative terms), which needs fewer
    // of fdlibm's intervals than b/w ∈ [−∞, ∞].
    let theta = sp(4.0) * fastmath::atan_unit_signed(b, s + w);
    // θ ∈ [−π, π] up to an ulp (√ may round s below |b| at w = 0): −π and below map to π
    // as in the scalar path, above π clamps to it.
    let pi = sp(PI);
    let theta = V::select(theta.le(-pi), pi, V::select(pi.lt(theta), pi, theta));
    let bi = b * inv;
    let r = qmul(c.rm, [w * inv, bi * kx, bi * ky, bi * kz]);
    Core {
        cc,
        ss,
        s,
        theta,
        r,
    }
}

/// Stores R⊥'s lanes as (w, x, y, z).
#[inline(always)]
fn store_rot<V: Block>(r: [V; 4], out: &mut [[f64; MAX_LANES]; 4]) {
    let [rw, rx, ry, rz] = out;
    r[0].store(rw);
    r[1].store(rx);
    r[2].store(ry);
    r[3].store(rz);
}

/// The swing–twist FOP of [`fop_twist`] on a block's lanes, up to the degenerate rule.
#[inline(always)]
fn twist<V: Block>(c: &In<V>, opts: &FopOptions) -> Out {
    let sp = V::splat;
    let k = core(c);
    // Half angle: with ‖q‖ = √(s² + c²), d/2 = atan2(c, s) gives d = 4·atan(c/(‖q‖ + s)),
    // a quotient in [0, 1] as θ's is.
    let cn = k.cc.sqrt();
    let nq = (k.ss + k.cc).sqrt();
    let distance = sp(4.0) * fastmath::atan_unit_nonneg(cn, nq + k.s);
    let margin = sp(PI) - distance;
    // Regular lanes: clear of both thresholds by the guard and above 0. NaN anywhere
    // (thresholds included) fails a comparison and so goes to the scalar path.
    let g = CLASSIFY_GUARD;
    let clear = V::bits(margin.gt(sp(opts.degenerate_below + g)))
        & V::bits(margin.gt(sp(g)))
        & V::bits((margin - sp(opts.warn_below)).abs().gt(sp(g)));
    let mut o = Out {
        theta: [0.0; MAX_LANES],
        distance: [0.0; MAX_LANES],
        margin: [0.0; MAX_LANES],
        r_perp: [[0.0; MAX_LANES]; 4],
        scalar: !clear & ((1 << V::LANES) - 1),
    };
    k.theta.store(&mut o.theta);
    distance.store(&mut o.distance);
    margin.store(&mut o.margin);
    store_rot(k.r, &mut o.r_perp);
    o
}

/// A test d < A on the distance d = 2·atan2(c, s) ∈ [0, π] without computing d: for
/// A ∈ (0, π], c/s < tan(A/2), i.e. c² < tan²(A/2)·s² (c, s ≥ 0), where c² and s² are
/// the kernel's own, so neither a root nor an arctangent is needed.
#[derive(Debug, Clone, Copy)]
enum Below {
    /// A ≤ 0: no distance is below it.
    Never,
    /// A > π: every distance is.
    Always,
    /// tan²(A/2).
    Ratio(f64),
}

impl Below {
    fn new(a: f64) -> Self {
        if a <= 0.0 {
            Below::Never
        } else if a > PI {
            Below::Always
        } else {
            let t = (0.5 * a).tan();
            Below::Ratio(t * t)
        }
    }

    /// Bit l set where lane l's distance is below the bound.
    #[inline(always)]
    fn bits<V: Block>(self, cc: V, ss: V) -> u32 {
        match self {
            Below::Never => 0,
            Below::Always => (1 << V::LANES) - 1,
            Below::Ratio(t) => V::bits(cc.lt(V::splat(t) * ss)),
        }
    }
}

/// [`FopOptions`] as distance bounds for the kernel without distances: a lane is clear
/// (left to the lanes, not the scalar path) where its margin π − d is above
/// [`FopOptions::degenerate_below`] and above 0, both by [`CLASSIFY_GUARD`], and at least
/// the guard away from [`FopOptions::warn_below`]; it is regular above that.
///
/// The bounds are tested in exact terms of c² and s², while the scalar path's margin is
/// π − 2·atan(c/s) rounded: the two differ by a few ulps of π (a relative error ε in c/s
/// moves d by at most ε·sin d), far inside the guard, so every clear lane has the scalar
/// path's status.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    /// d below this: margin above the degenerate threshold (and 0) by the guard.
    clear: Below,
    /// d below this: margin above the warning threshold by the guard (regular).
    regular: Below,
    /// d not below this: margin below the warning threshold by the guard.
    near: Below,
}

impl Bounds {
    fn new(opts: &FopOptions) -> Self {
        let g = CLASSIFY_GUARD;
        let (db, wb) = (opts.degenerate_below, opts.warn_below);
        if db.is_nan() || wb.is_nan() {
            // As in the kernel with distances: NaN thresholds leave every lane to the
            // scalar path, whose comparisons decide as they always do.
            return Bounds {
                clear: Below::Never,
                regular: Below::Never,
                near: Below::Always,
            };
        }
        let low = if db > 0.0 { db + g } else { g };
        Bounds {
            clear: Below::new(PI - low),
            regular: Below::new(PI - wb - g),
            near: Below::new(PI - wb + g),
        }
    }
}

/// What [`iom_batch`]'s kernel gives for a block.
struct CommandOut {
    theta: [f64; MAX_LANES],
    /// R⊥ as (w, x, y, z).
    r_perp: [[f64; MAX_LANES]; 4],
    /// Bit l set: lane l is [`Degeneracy::Regular`] (else near-degenerate, where clear).
    regular: u32,
    /// Bit l set: lane l is degenerate or within [`CLASSIFY_GUARD`] of a threshold.
    scalar: u32,
}

/// IOM on a block's lanes without the distance and margin: θ_min, R⊥ and the status.
#[inline(always)]
fn command<V: Block>(c: &In<V>, bounds: &Bounds) -> CommandOut {
    let k = core(c);
    let regular = bounds.regular.bits(k.cc, k.ss);
    let clear = bounds.clear.bits(k.cc, k.ss) & (regular | !bounds.near.bits(k.cc, k.ss));
    let mut o = CommandOut {
        theta: [0.0; MAX_LANES],
        r_perp: [[0.0; MAX_LANES]; 4],
        regular,
        scalar: !clear & ((1 << V::LANES) - 1),
    };
    k.theta.store(&mut o.theta);
    store_rot(k.r, &mut o.r_perp);
    o
}

/// The slice indices of the block at `start` (the last block padded with `len − 1`).
#[inline(always)]
fn lanes(start: usize, len: usize) -> [usize; MAX_LANES] {
    let l = |i: usize| (start + i).min(len - 1);
    [l(0), l(1), l(2), l(3), l(4), l(5), l(6), l(7)]
}

/// The swing–twist foot of perpendicular ([`fop_twist`]) of every case
/// (`r_m[i]`, `r_s[i]`, `kappa[i]`) into `out[i]`, four or eight at a time.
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
    check_outputs(n, out.len(), previous_theta)?;
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked just above.
        unsafe { avx::fop_blocks(r_m, r_s, kappa, opts, previous_theta, out) };
        return Ok(());
    }
    fop_blocks::<f64x4>(r_m, r_s, kappa, opts, previous_theta, out);
    Ok(())
}

/// [`map`] of every case of `inputs` into `out[i]` with one method.
///
/// [`Method::Iom`] runs four or eight cases at a time (the twist FOP as in [`fop_twist_batch`],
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
    check_outputs(n, out.len(), previous_theta)?;
    if method != Method::Iom {
        for (i, (input, o)) in inputs.iter().zip(out.iter_mut()).enumerate() {
            *o = map(method, input, opts, previous_theta.map(|p| p[i]));
        }
        return Ok(());
    }
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked just above.
        unsafe { avx::iom_blocks(inputs, opts, previous_theta, out) };
        return Ok(());
    }
    iom_blocks::<f64x4>(inputs, opts, previous_theta, out);
    Ok(())
}

/// One case of [`iom_batch`]: IOM's command and θ_min, without the distances.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IomCommand {
    /// Desired slave orientation R_sd = R⊥ (eq 29).
    pub r_sd: Rot,
    /// Desired slave position p_sd = p_m (eq 28).
    pub p_sd: Vector3<f64>,
    /// θ_min ∈ (−π, π] (eq 11), as [`map`] gives it.
    pub theta_min: f64,
    /// The degeneracy status, as [`map`] gives it.
    pub status: Degeneracy,
}

impl IomCommand {
    /// The command of a [`map`] result of [`Method::Iom`].
    fn of(o: &MapOutput) -> Self {
        IomCommand {
            r_sd: o.r_sd,
            p_sd: o.p_sd,
            theta_min: o.theta_min.unwrap_or(0.0),
            status: o.status,
        }
    }
}

/// IOM (eq 28–29) of every case of `inputs` into `out[i]`, four or eight at a time, as
/// [`map_batch`] with [`Method::Iom`] but without the distance and the margin, for a caller
/// that needs the command only.
///
/// R_sd, p_sd and θ_min are [`map_batch`]'s (R_sd the scalar path's bit for bit, θ_min
/// within a few ulps) and so is the status: the lanes decide it from c² and s², the
/// squares of the two legs whose arctangent is the distance, against bounds computed once
/// per call, which saves a root, the distance's arctangent and its division per case.
/// `previous_theta` is as for [`map_batch`].
///
/// # Errors
/// `out` or `previous_theta` of another length than `inputs`; nothing is written then.
pub fn iom_batch(
    inputs: &[MapInput],
    opts: &FopOptions,
    previous_theta: Option<&[f64]>,
    out: &mut [IomCommand],
) -> Result<(), BatchLengthError> {
    let n = inputs.len();
    check_outputs(n, out.len(), previous_theta)?;
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked just above.
        unsafe { avx::command_blocks(inputs, opts, previous_theta, out) };
        return Ok(());
    }
    command_blocks::<f64x4>(inputs, opts, previous_theta, out);
    Ok(())
}

/// [`iom_batch`] four (or eight) at a time in `V`; the lengths are checked by the caller.
#[inline(always)]
fn command_blocks<V: Block>(
    inputs: &[MapInput],
    opts: &FopOptions,
    previous_theta: Option<&[f64]>,
    out: &mut [IomCommand],
) {
    let n = inputs.len();
    let bounds = Bounds::new(opts);
    for start in (0..n).step_by(V::LANES) {
        let ix = lanes(start, n);
        let c = In::<V>::of_inputs(inputs, &ix);
        let o = command(&c, &bounds);
        for (lane, &i) in ix.iter().enumerate().take((n - start).min(V::LANES)) {
            let input = &inputs[i];
            let slot = &mut out[i];
            if o.scalar & (1 << lane) != 0 {
                let m = map(Method::Iom, input, opts, previous_theta.map(|p| p[i]));
                *slot = IomCommand::of(&m);
            } else {
                // Field by field, as in iom_blocks.
                slot.r_sd = rot_of(&o.r_perp, lane);
                slot.p_sd = input.p_m;
                slot.theta_min = o.theta[lane];
                slot.status = if o.regular & (1 << lane) != 0 {
                    Degeneracy::Regular
                } else {
                    Degeneracy::NearDegenerate
                };
            }
        }
    }
}

/// IOM of every case, four at a time in `V`; the lengths are checked by the caller.
///
/// This loop and those of [`command_blocks`] and [`fop_blocks`] are written out rather
/// than shared through closures: a closure does not take the AVX target feature of the
/// function it is written in, so the kernel in it stops being inlined there (measured:
/// 20× slower).
#[inline(always)]
fn iom_blocks<V: Block>(
    inputs: &[MapInput],
    opts: &FopOptions,
    previous_theta: Option<&[f64]>,
    out: &mut [MapOutput],
) {
    let n = inputs.len();
    for start in (0..n).step_by(V::LANES) {
        let ix = lanes(start, n);
        let c = In::<V>::of_inputs(inputs, &ix);
        let o = twist(&c, opts);
        for (lane, &i) in ix.iter().enumerate().take((n - start).min(V::LANES)) {
            let input = &inputs[i];
            let slot = &mut out[i];
            if o.scalar & (1 << lane) != 0 {
                *slot = map(Method::Iom, input, opts, previous_theta.map(|p| p[i]));
            } else {
                // Field by field: a whole MapOutput built on the stack and copied costs
                // more than the mapping (its wide reloads of narrow stores stall).
                slot.r_sd = rot_of(&o.r_perp, lane);
                slot.p_sd = input.p_m;
                slot.theta_min = Some(o.theta[lane]);
                slot.distance = o.distance[lane];
                slot.degenerate_margin = Some(o.margin[lane]);
                slot.status = opts.classify(o.margin[lane]);
            }
        }
    }
}

/// Lane `lane` of (w, x, y, z) lanes as a rotation (already unit: it is the scalar
/// path's R⊥ bit for bit).
#[inline(always)]
fn rot_of(r: &[[f64; MAX_LANES]; 4], lane: usize) -> Rot {
    Rot::new_unchecked(Quaternion::new(
        r[0][lane], r[1][lane], r[2][lane], r[3][lane],
    ))
}

/// The swing–twist FOP of every case, four at a time in `V`; the lengths are checked by
/// the caller.
#[inline(always)]
fn fop_blocks<V: Block>(
    r_m: &[Rot],
    r_s: &[Rot],
    kappa: &[Axis],
    opts: &FopOptions,
    previous_theta: Option<&[f64]>,
    out: &mut [Fop],
) {
    let n = r_m.len();
    for start in (0..n).step_by(V::LANES) {
        let ix = lanes(start, n);
        let c = In::<V>::gather(|l| &r_m[ix[l]], |l| &r_s[ix[l]], |l| &kappa[ix[l]]);
        let o = twist(&c, opts);
        for (lane, &i) in ix.iter().enumerate().take((n - start).min(V::LANES)) {
            let slot = &mut out[i];
            if o.scalar & (1 << lane) != 0 {
                let prev = previous_theta.map(|p| p[i]);
                *slot = fop_twist(&r_m[i], &r_s[i], &kappa[i], opts, prev);
            } else {
                // Field by field, as in map_batch.
                slot.theta_min = o.theta[lane];
                slot.r_perp = rot_of(&o.r_perp, lane);
                slot.distance = o.distance[lane];
                slot.degenerate_margin = o.margin[lane];
                slot.status = opts.classify(o.margin[lane]);
            }
        }
    }
}

/// The kernel in 256-bit AVX registers, for CPUs that have them (the binary itself
/// targets SSE2): four lanes per instruction instead of two, and the same operations in
/// the same order, so the same results bit for bit (no fused multiply-add is enabled).
#[cfg(target_arch = "x86_64")]
mod avx;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::so3;
    use nalgebra::Unit;

    /// Deterministic cases over all of SO(3), with a few exactly degenerate ones.
    fn cases(n: usize) -> Vec<MapInput> {
        let mut s = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        (0..n)
            .map(|i| {
                let r_m = Rot::from_quaternion(Quaternion::new(next(), next(), next(), next()));
                let k = Unit::new_normalize(Vector3::new(next(), next(), next()));
                let r_s = if i % 7 == 3 {
                    // π about an axis ⊥ κ: margin 0.
                    let u = k.cross(&Vector3::new(next(), next(), next())).normalize();
                    r_m * so3::exp(&(u * PI))
                } else {
                    Rot::from_quaternion(Quaternion::new(next(), next(), next(), next()))
                };
                MapInput {
                    r_m,
                    r_s,
                    kappa: k,
                    p_m: Vector3::new(next(), next(), next()),
                }
            })
            .collect()
    }

    fn blank() -> MapOutput {
        MapOutput {
            r_sd: Rot::identity(),
            p_sd: Vector3::zeros(),
            theta_min: None,
            distance: f64::NAN,
            degenerate_margin: None,
            status: crate::geometry::Degeneracy::Regular,
        }
    }

    /// The AVX lanes and the portable ones give the same bits, so that results do not
    /// depend on the CPU.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_lanes_equal_portable_lanes() {
        if !std::arch::is_x86_feature_detected!("avx") {
            return;
        }
        let cs = cases(203);
        let o = FopOptions::default();
        let prev: Vec<f64> = (0..cs.len()).map(|i| i as f64 * 0.01).collect();
        for p in [None, Some(&prev[..])] {
            let (mut a, mut b) = (vec![blank(); cs.len()], vec![blank(); cs.len()]);
            iom_blocks::<f64x4>(&cs, &o, p, &mut a);
            // SAFETY: AVX is present, checked above.
            unsafe { avx::iom_blocks(&cs, &o, p, &mut b) };
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(x.r_sd.coords, y.r_sd.coords);
                assert_eq!(x.theta_min.map(f64::to_bits), y.theta_min.map(f64::to_bits));
                assert_eq!(x.distance.to_bits(), y.distance.to_bits());
                assert_eq!(
                    x.degenerate_margin.map(f64::to_bits),
                    y.degenerate_margin.map(f64::to_bits)
                );
                assert_eq!(x.status, y.status);
            }
            assert!(a.iter().any(|x| x.degenerate()));
            let command = IomCommand {
                r_sd: Rot::identity(),
                p_sd: Vector3::zeros(),
                theta_min: f64::NAN,
                status: crate::geometry::Degeneracy::Regular,
            };
            let (mut a, mut b) = (vec![command; cs.len()], vec![command; cs.len()]);
            command_blocks::<f64x4>(&cs, &o, p, &mut a);
            // SAFETY: AVX is present, checked above.
            unsafe { avx::command_blocks(&cs, &o, p, &mut b) };
            for (x, y) in a.iter().zip(&b) {
                assert_eq!(x.r_sd.coords, y.r_sd.coords);
                assert_eq!(x.theta_min.to_bits(), y.theta_min.to_bits());
                assert_eq!(x.status, y.status);
            }
        }
    }
}
