//! Window queries over one lane's ring and the min/max decimation for drawing.

use super::ring::{BLOCK, Ring};
use super::sample::{Sample, Series};

/// The samples of one lane with t in a closed interval, oldest first.
#[derive(Debug, Clone, Copy)]
pub struct Window<'a> {
    pub(super) ring: &'a Ring,
    pub(super) start: usize,
    pub(super) end: usize,
}

impl<'a> Window<'a> {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.end - self.start
    }

    /// `true` if there are none.
    pub fn is_empty(&self) -> bool {
        self.end == self.start
    }

    /// The i-th sample (oldest first).
    pub fn get(&self, i: usize) -> Option<&'a Sample> {
        (i < self.len()).then(|| self.ring.get(self.start + i))
    }

    /// The samples, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &'a Sample> + 'a {
        let (a, b) = self.ring.slices(self.start, self.end);
        a.iter().chain(b.iter())
    }

    /// One series at most `max_points` points long, as (t, value) pairs in time order.
    ///
    /// Min/max decimation: the window is cut into `max_points / 2` buckets of consecutive
    /// samples and each bucket gives its smallest and its largest value (in time order),
    /// so every spike survives however long the window. Samples without a value are
    /// skipped. With `max_points` ≥ the window length every sample is returned.
    pub fn decimated(&self, series: Series, max_points: usize) -> Vec<[f64; 2]> {
        self.decimated_many(&[series], max_points)
            .pop()
            .unwrap_or_default()
    }

    /// [`Window::decimated`] of several series in one pass over the samples (a long
    /// window is larger than the caches: reading it once per series is what costs).
    pub fn decimated_many(&self, series: &[Series], max_points: usize) -> Vec<Vec<[f64; 2]>> {
        let n = self.len();
        if n <= max_points {
            let mut out: Vec<Vec<[f64; 2]>> =
                series.iter().map(|_| Vec::with_capacity(n)).collect();
            for s in self.iter() {
                for (o, f) in out.iter_mut().zip(series) {
                    if let Some(v) = f.value(s) {
                        o.push([s.t, v]);
                    }
                }
            }
            return out;
        }
        let buckets = (max_points / 2).max(1);
        if n / buckets >= BLOCK && !self.ring.blocks.is_empty() {
            return self.decimated_blocks(series, buckets.saturating_sub(2).max(1));
        }
        let mut out: Vec<Vec<[f64; 2]>> = series
            .iter()
            .map(|_| Vec::with_capacity(2 * buckets))
            .collect();
        // Bucket by bucket (a bucket's samples stay in L1 while every series scans them),
        // each series with its own monomorphised scan.
        for bucket in 0..buckets {
            let (i0, i1) = (bucket * n / buckets, (bucket + 1) * n / buckets);
            let parts = self.ring.slices(self.start + i0, self.start + i1);
            let at = |i: usize| {
                if i < parts.0.len() {
                    &parts.0[i]
                } else {
                    &parts.1[i - parts.0.len()]
                }
            };
            for (o, &f) in out.iter_mut().zip(series) {
                let Some(((a, va), (b, vb))) = scan_series(f, parts) else {
                    continue;
                };
                let (sa, sb) = (at(a), at(b));
                if a == b {
                    o.push([sa.t, va as f64]);
                } else if a < b {
                    o.push([sa.t, va as f64]);
                    o.push([sb.t, vb as f64]);
                } else {
                    o.push([sb.t, vb as f64]);
                    o.push([sa.t, va as f64]);
                }
            }
        }
        out
    }

    /// Long windows: the same min/max decimation from the block summaries kept while
    /// recording (one summary per [`BLOCK`] samples), so the cost does not grow with the
    /// window: buckets are whole blocks, the partial blocks at both ends are scanned
    /// sample by sample as buckets of their own.
    fn decimated_blocks(&self, series: &[Series], buckets: usize) -> Vec<Vec<[f64; 2]>> {
        let ring = self.ring;
        let base = ring.base();
        let (q0, q1) = (base + self.start, base + self.end);
        let (bf, bl) = (q0.div_ceil(BLOCK), q1 / BLOCK);
        let mut out: Vec<Vec<[f64; 2]>> = series
            .iter()
            .map(|_| Vec::with_capacity(2 * buckets + 4))
            .collect();
        let t_of = |seq: usize| ring.get(seq - base).t;
        let push = |o: &mut Vec<[f64; 2]>, a: (usize, f32), b: (usize, f32)| {
            let (f, s) = if a.0 <= b.0 { (a, b) } else { (b, a) };
            o.push([t_of(f.0), f.1 as f64]);
            if s.0 != f.0 {
                o.push([t_of(s.0), s.1 as f64]);
            }
        };
        let raw = |out: &mut [Vec<[f64; 2]>], s0: usize, s1: usize| {
            if s1 <= s0 {
                return;
            }
            let parts = ring.slices(s0 - base, s1 - base);
            for (o, &f) in out.iter_mut().zip(series) {
                if let Some(((a, va), (b, vb))) = scan_series(f, parts) {
                    push(o, (s0 + a, va), (s0 + b, vb));
                }
            }
        };
        raw(&mut out, q0, (bf * BLOCK).min(q1));
        let nb = ring.blocks.len();
        let total = bl.saturating_sub(bf);
        let groups = buckets.min(total.max(1));
        for g in 0..groups {
            let (g0, g1) = (bf + g * total / groups, bf + (g + 1) * total / groups);
            for (o, &f) in out.iter_mut().zip(series) {
                let Some(k) = f.index() else {
                    continue;
                };
                let mut lo: Option<(usize, f32)> = None;
                let mut hi: Option<(usize, f32)> = None;
                for b in g0..g1 {
                    let blk = &ring.blocks[b % nb];
                    let (l, h) = (blk.lo[k], blk.hi[k]);
                    if l.is_finite() && lo.is_none_or(|m| l < m.1) {
                        lo = Some((b * BLOCK + blk.lo_at[k] as usize, l));
                    }
                    if h.is_finite() && hi.is_none_or(|m| h > m.1) {
                        hi = Some((b * BLOCK + blk.hi_at[k] as usize, h));
                    }
                }
                if let (Some(a), Some(b)) = (lo, hi) {
                    push(o, a, b);
                }
            }
        }
        if bl > bf {
            raw(&mut out, bl * BLOCK, q1);
        }
        out
    }
}

impl Window<'_> {
    /// Min/max decimation onto pixel columns: [t0, t1] cut into `columns` equal time
    /// columns (column c is [t0 + c·dt, t0 + (c+1)·dt) with dt = (t1 − t0)/columns, the
    /// last one closed at t1), each giving the smallest and the largest value of every
    /// series among the window's samples in it, in time order, as the (t, value) of the
    /// samples that carry them (one point where one sample is both). A column without a
    /// value gives nothing; samples outside [t0, t1] are not drawn. `out[i]` (one per
    /// series, extra vectors are only cleared) is cleared and refilled, its capacity
    /// reused: a plot decimates into the same buffers frame after frame.
    ///
    /// A column spanning several [`BLOCK`]s reads the recording's block summaries for
    /// the whole blocks inside it, so the cost follows the number of columns, not the
    /// window's length.
    pub fn columns_into(
        &self,
        series: &[Series],
        t0: f64,
        t1: f64,
        columns: usize,
        out: &mut [Vec<[f64; 2]>],
    ) {
        for o in out.iter_mut() {
            o.clear();
        }
        if columns == 0 || !(t0.is_finite() && t1.is_finite() && t1 >= t0) || self.is_empty() {
            return;
        }
        let dt = (t1 - t0) / columns as f64;
        let mut i0 = self.first(|t| t >= t0);
        for c in 0..columns {
            let i1 = if c + 1 == columns {
                self.first(|t| t > t1)
            } else {
                let b = t0 + (c + 1) as f64 * dt;
                self.first(|t| t >= b)
            }
            .max(i0);
            if i1 > i0 {
                self.extrema_into(series, i0, i1, out);
            }
            i0 = i1;
        }
    }

    /// First logical index in the window whose time fails to be below the boundary
    /// (`past(t)` true), by binary search: times are in order.
    fn first(&self, past: impl Fn(f64) -> bool) -> usize {
        let (mut lo, mut hi) = (self.start, self.end);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if past(self.ring.get(mid).t) {
                hi = mid;
            } else {
                lo = mid + 1;
            }
        }
        lo
    }

    /// Appends the min and max of every series over logical indices [i0, i1).
    fn extrema_into(&self, series: &[Series], i0: usize, i1: usize, out: &mut [Vec<[f64; 2]>]) {
        let ring = self.ring;
        let base = ring.base();
        let (q0, q1) = (base + i0, base + i1);
        // Whole blocks only where there are some between the partial ends.
        let (bf, bl) = (q0.div_ceil(BLOCK), q1 / BLOCK);
        let use_blocks = !ring.blocks.is_empty() && bl > bf;
        let raw_end = if use_blocks { bf * BLOCK } else { q1 };
        let nb = ring.blocks.len();
        for (o, &f) in out.iter_mut().zip(series) {
            let mut lo: Option<(usize, f32)> = None;
            let mut hi: Option<(usize, f32)> = None;
            let mut take = |l: (usize, f32), h: (usize, f32)| {
                if lo.is_none_or(|m| l.1 < m.1) {
                    lo = Some(l);
                }
                if hi.is_none_or(|m| h.1 > m.1) {
                    hi = Some(h);
                }
            };
            let raw = |s0: usize, s1: usize, take: &mut dyn FnMut((usize, f32), (usize, f32))| {
                if s1 > s0
                    && let Some(((a, va), (b, vb))) =
                        scan_series(f, ring.slices(s0 - base, s1 - base))
                {
                    take((s0 + a, va), (s0 + b, vb));
                }
            };
            raw(q0, raw_end, &mut take);
            if use_blocks {
                if let Some(k) = f.index() {
                    for b in bf..bl {
                        let blk = &ring.blocks[b % nb];
                        let (l, h) = (blk.lo[k], blk.hi[k]);
                        if l.is_finite() && h.is_finite() {
                            take(
                                (b * BLOCK + blk.lo_at[k] as usize, l),
                                (b * BLOCK + blk.hi_at[k] as usize, h),
                            );
                        }
                    }
                }
                raw(bl * BLOCK, q1, &mut take);
            }
            if let (Some(a), Some(b)) = (lo, hi) {
                let (first, second) = if a.0 <= b.0 { (a, b) } else { (b, a) };
                o.push([ring.get(first.0 - base).t, first.1 as f64]);
                if second.0 != first.0 {
                    o.push([ring.get(second.0 - base).t, second.1 as f64]);
                }
            }
        }
    }
}

/// (index, value) of the smallest and the largest finite value of `f` over two
/// consecutive slices; `None` if there is none.
#[inline]
fn scan<F: Fn(&Sample) -> f32>(
    parts: (&[Sample], &[Sample]),
    f: F,
) -> Option<((usize, f32), (usize, f32))> {
    let mut lo = (usize::MAX, f32::INFINITY);
    let mut hi = (usize::MAX, f32::NEG_INFINITY);
    let mut visit = |i: usize, v: f32| {
        if v.is_finite() {
            if v < lo.1 || lo.0 == usize::MAX {
                lo = (i, v);
            }
            if v > hi.1 || hi.0 == usize::MAX {
                hi = (i, v);
            }
        }
    };
    for (i, s) in parts.0.iter().enumerate() {
        visit(i, f(s));
    }
    let off = parts.0.len();
    for (i, s) in parts.1.iter().enumerate() {
        visit(off + i, f(s));
    }
    (lo.0 != usize::MAX).then_some((lo, hi))
}

fn scan_series(
    series: Series,
    parts: (&[Sample], &[Sample]),
) -> Option<((usize, f32), (usize, f32))> {
    let none = f32::NAN;
    match series {
        Series::Track(i) if i < 3 => scan(parts, |s| s.e_track[i]),
        Series::Bias(i) if i < 3 => scan(parts, |s| s.e_bias[i]),
        Series::MasterSlave(i) if i < 3 => scan(parts, |s| s.e_ms[i]),
        Series::KappaBar(i) if i < 3 => scan(parts, |s| s.kappa_bar[i]),
        Series::ThetaMin => scan(parts, |s| s.theta_min.unwrap_or(none)),
        Series::Margin => scan(parts, |s| s.margin.unwrap_or(none)),
        _ => None,
    }
}
