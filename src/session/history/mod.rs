//! The recent past of every lane, for the live plots: per-lane ring buffers of compact
//! samples with a fixed capacity (built once; recording never allocates), window queries
//! and min/max decimation for drawing.
//!
//! A [`History`] is a [`StepSink`]: the simulation hands it every lane's [`StepRecord`]
//! each step. Only what the plots and the CSV export need is kept ([`Sample`], 80 bytes,
//! the vectors as `f32`: 60 s at 1 kHz of three lanes is ~14 MB).

use std::fmt::Write as _;

use crate::geometry::{Degeneracy, Method};
use crate::session::script::Script;
use crate::session::{Session, SessionConfig, SessionError, StepRecord, StepSink};

/// Default capacity: 60 s at 1 kHz per lane.
pub const DEFAULT_CAPACITY: usize = 60_000;

/// Default number of points per line drawn (more gains nothing on a screen and costs
/// frame time).
pub const DEFAULT_MAX_POINTS: usize = 2_000;

/// What the plots keep of one [`StepRecord`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t: f64,
    /// log(R_sᵀR_sd), wrist frame, rad (Fig. 7a, Fig. 9 c/f/i).
    pub e_track: [f32; 3],
    /// log(R_mᵀR_sd), wrist frame, rad: what the mapping discarded (Fig. 7b).
    pub e_bias: [f32; 3],
    /// log(R_mᵀR_s), wrist frame, rad: master–slave error (Fig. 6).
    pub e_ms: [f32; 3],
    /// κ̄ of eq 31, rad.
    pub kappa_bar: [f32; 3],
    /// θ_min, rad (`None` for EPDM).
    pub theta_min: Option<f32>,
    /// π − d∠(R_s, R⊥), rad: distance from the degenerate set (`None` unless IOM).
    pub margin: Option<f32>,
    /// Degeneracy status of the step.
    pub status: Degeneracy,
}

fn v3(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

impl Sample {
    /// The compact form of a record.
    pub fn from_record(r: &StepRecord) -> Self {
        Self {
            t: r.t,
            e_track: v3(&r.e_track),
            e_bias: v3(&r.e_bias),
            e_ms: v3(&r.e_master_slave()),
            kappa_bar: v3(&r.kappa_bar),
            theta_min: r.theta_min.map(|x| x as f32),
            margin: r.degenerate_margin.map(|x| x as f32),
            status: r.status,
        }
    }
}

/// One plotted quantity of a [`Sample`] (component index 0, 1, 2 = x, y, z).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Series {
    /// A component of log(R_sᵀR_sd).
    Track(usize),
    /// A component of log(R_mᵀR_sd).
    Bias(usize),
    /// A component of log(R_mᵀR_s).
    MasterSlave(usize),
    /// A component of κ̄ (eq 31).
    KappaBar(usize),
    /// θ_min.
    ThetaMin,
    /// Distance from the degenerate set.
    Margin,
}

impl Series {
    /// Position in [`Block`]'s arrays; `None` for a component index above 2.
    fn index(self) -> Option<usize> {
        let c = |base: usize, i: usize| (i < 3).then_some(base + i);
        match self {
            Series::Track(i) => c(0, i),
            Series::Bias(i) => c(3, i),
            Series::MasterSlave(i) => c(6, i),
            Series::KappaBar(i) => c(9, i),
            Series::ThetaMin => Some(12),
            Series::Margin => Some(13),
        }
    }

    /// The value in a sample; `None` where the lane has none (or it is not finite).
    pub fn value(self, s: &Sample) -> Option<f64> {
        let comp = |v: &[f32; 3], i: usize| v.get(i).copied();
        let v = match self {
            Series::Track(i) => comp(&s.e_track, i),
            Series::Bias(i) => comp(&s.e_bias, i),
            Series::MasterSlave(i) => comp(&s.e_ms, i),
            Series::KappaBar(i) => comp(&s.kappa_bar, i),
            Series::ThetaMin => s.theta_min,
            Series::Margin => s.margin,
        }?;
        v.is_finite().then_some(v as f64)
    }
}

/// A fixed-capacity ring of samples in time order.
#[derive(Debug, Clone, PartialEq)]
struct Ring {
    buf: Vec<Sample>,
    cap: usize,
    /// Index of the oldest sample once `buf` is full (0 before).
    head: usize,
    /// Samples pushed since the last clear (the sequence number of the next one).
    pushed: usize,
    /// Min/max summaries of aligned blocks of [`BLOCK`] consecutive samples, block b at
    /// `blocks[b % blocks.len()]` (room for every block the ring can hold, plus two).
    blocks: Vec<Block>,
    /// The block being filled.
    cur: Block,
}

/// Samples per summary block of the decimation pyramid.
const BLOCK: usize = 32;
/// Number of [`Series`] (see [`Series::index`]).
const N_SERIES: usize = 14;

/// The smallest and largest value of every series over one block, with their offsets in
/// the block. A value that does not exist is NaN and never wins.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Block {
    lo: [f32; N_SERIES],
    hi: [f32; N_SERIES],
    lo_at: [u8; N_SERIES],
    hi_at: [u8; N_SERIES],
}

impl Block {
    const EMPTY: Block = Block {
        lo: [f32::NAN; N_SERIES],
        hi: [f32::NAN; N_SERIES],
        lo_at: [0; N_SERIES],
        hi_at: [0; N_SERIES],
    };

    fn add(&mut self, offset: u8, v: &[f32; N_SERIES]) {
        for (k, &x) in v.iter().enumerate() {
            if x.is_finite() {
                // A NaN bound means "none yet".
                if self.lo[k].is_nan() || x < self.lo[k] {
                    self.lo[k] = x;
                    self.lo_at[k] = offset;
                }
                if self.hi[k].is_nan() || x > self.hi[k] {
                    self.hi[k] = x;
                    self.hi_at[k] = offset;
                }
            }
        }
    }
}

fn values(s: &Sample) -> [f32; N_SERIES] {
    let (a, b, c, d) = (s.e_track, s.e_bias, s.e_ms, s.kappa_bar);
    [
        a[0],
        a[1],
        a[2],
        b[0],
        b[1],
        b[2],
        c[0],
        c[1],
        c[2],
        d[0],
        d[1],
        d[2],
        s.theta_min.unwrap_or(f32::NAN),
        s.margin.unwrap_or(f32::NAN),
    ]
}

impl Ring {
    fn new(cap: usize) -> Self {
        Self {
            buf: Vec::with_capacity(cap),
            cap,
            head: 0,
            pushed: 0,
            blocks: vec![Block::EMPTY; cap / BLOCK + 2],
            cur: Block::EMPTY,
        }
    }

    fn len(&self) -> usize {
        self.buf.len()
    }

    fn get(&self, i: usize) -> &Sample {
        &self.buf[(self.head + i) % self.buf.len()]
    }

    fn last(&self) -> Option<&Sample> {
        (!self.buf.is_empty()).then(|| self.get(self.len() - 1))
    }

    fn push(&mut self, s: Sample) {
        if self.cap == 0 {
            return;
        }
        if self.buf.len() < self.cap {
            self.buf.push(s);
        } else {
            self.buf[self.head] = s;
            self.head = (self.head + 1) % self.cap;
        }
        let k = self.pushed % BLOCK;
        if k == 0 {
            self.cur = Block::EMPTY;
        }
        self.cur.add(k as u8, &values(&s));
        if k == BLOCK - 1 {
            let n = self.blocks.len();
            self.blocks[(self.pushed / BLOCK) % n] = self.cur;
        }
        self.pushed += 1;
    }

    fn clear(&mut self) {
        self.buf.clear();
        self.head = 0;
        self.pushed = 0;
    }

    /// Sequence number of the sample at logical index 0.
    fn base(&self) -> usize {
        self.pushed - self.buf.len()
    }

    /// The logical range [start, end) as at most two contiguous slices, oldest first.
    fn slices(&self, start: usize, end: usize) -> (&[Sample], &[Sample]) {
        let len = self.buf.len();
        let (a, b) = (self.head + start, self.head + end);
        if b <= len {
            (&self.buf[a..b], &[])
        } else if a >= len {
            (&self.buf[a - len..b - len], &[])
        } else {
            (&self.buf[a..], &self.buf[..b - len])
        }
    }

    /// First logical index with t ≥ `t` (binary search: samples are in time order).
    fn lower_bound(&self, t: f64) -> usize {
        let (mut lo, mut hi) = (0, self.len());
        while lo < hi {
            let mid = (lo + hi) / 2;
            if self.get(mid).t < t {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// First logical index with t > `t`.
    fn upper_bound(&self, t: f64) -> usize {
        let (mut lo, mut hi) = (0, self.len());
        while lo < hi {
            let mid = (lo + hi) / 2;
            if self.get(mid).t <= t {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }
}

/// The samples of one lane with t in a closed interval, oldest first.
#[derive(Debug, Clone, Copy)]
pub struct Window<'a> {
    ring: &'a Ring,
    start: usize,
    end: usize,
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

/// One lane's method and samples.
#[derive(Debug, Clone, PartialEq)]
struct LaneHistory {
    method: Method,
    ring: Ring,
}

/// Per-lane ring buffers of [`Sample`]s (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    lanes: Vec<LaneHistory>,
    capacity: usize,
    /// Records refused: for a lane that does not exist, or with a non-finite time.
    pub dropped: usize,
}

impl Default for History {
    /// One IOM lane, [`DEFAULT_CAPACITY`].
    fn default() -> Self {
        Self::new(&[Method::Iom], DEFAULT_CAPACITY)
    }
}

impl History {
    /// One ring of `capacity` samples per method (lane i records lane i's steps).
    pub fn new(methods: &[Method], capacity: usize) -> Self {
        Self {
            lanes: methods
                .iter()
                .map(|&method| LaneHistory {
                    method,
                    ring: Ring::new(capacity),
                })
                .collect(),
            capacity,
            dropped: 0,
        }
    }

    /// Samples kept per lane.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Follow a change of the session's lanes: keeps everything when the methods are the
    /// same, otherwise rebuilds (empty) rings. Allocates only on a change.
    pub fn set_methods(&mut self, methods: &[Method]) {
        if self.methods().eq(methods.iter().copied()) {
            return;
        }
        *self = Self::new(methods, self.capacity);
    }

    /// Forget every sample (keeps the memory).
    pub fn clear(&mut self) {
        for l in &mut self.lanes {
            l.ring.clear();
        }
        self.dropped = 0;
    }

    /// Number of lanes.
    pub fn lanes(&self) -> usize {
        self.lanes.len()
    }

    /// The lanes' methods, in lane order.
    pub fn methods(&self) -> impl Iterator<Item = Method> + '_ {
        self.lanes.iter().map(|l| l.method)
    }

    /// The method of a lane.
    pub fn method(&self, lane: usize) -> Option<Method> {
        self.lanes.get(lane).map(|l| l.method)
    }

    /// The display name of a lane (its method's name, `iom`, `dmm`, ...).
    pub fn lane_name(&self, lane: usize) -> &'static str {
        self.method(lane).map(Method::name).unwrap_or("?")
    }

    /// Samples kept for a lane.
    pub fn len(&self, lane: usize) -> usize {
        self.lanes.get(lane).map_or(0, |l| l.ring.len())
    }

    /// `true` when no lane has a sample.
    pub fn is_empty(&self) -> bool {
        self.lanes.iter().all(|l| l.ring.len() == 0)
    }

    /// The newest sample time over all lanes.
    pub fn t_end(&self) -> Option<f64> {
        self.lanes
            .iter()
            .filter_map(|l| l.ring.last().map(|s| s.t))
            .reduce(f64::max)
    }

    /// The oldest sample time still kept over all lanes.
    pub fn t_start(&self) -> Option<f64> {
        self.lanes
            .iter()
            .filter(|l| l.ring.len() > 0)
            .map(|l| l.ring.get(0).t)
            .reduce(f64::min)
    }

    /// The newest sample of a lane.
    pub fn last(&self, lane: usize) -> Option<&Sample> {
        self.lanes.get(lane).and_then(|l| l.ring.last())
    }

    /// The samples of a lane with t ∈ [t0, t1] (empty for an unknown lane or an empty
    /// interval).
    pub fn window(&self, lane: usize, t0: f64, t1: f64) -> Window<'_> {
        static EMPTY: Ring = Ring {
            buf: Vec::new(),
            cap: 0,
            head: 0,
            pushed: 0,
            blocks: Vec::new(),
            cur: Block::EMPTY,
        };
        let Some(l) = self.lanes.get(lane) else {
            return Window {
                ring: &EMPTY,
                start: 0,
                end: 0,
            };
        };
        let start = l.ring.lower_bound(t0);
        let end = l.ring.upper_bound(t1).max(start);
        Window {
            ring: &l.ring,
            start,
            end,
        }
    }

    /// The samples of a lane with t ∈ [t_end − window, t_end], t_end the newest time of
    /// any lane.
    pub fn recent(&self, lane: usize, window: f64) -> Window<'_> {
        let t1 = self.t_end().unwrap_or(0.0);
        self.window(lane, t1 - window, t1)
    }

    /// The samples of the given lanes with t ∈ [t0, t1] as CSV: a header line with units,
    /// then one row per sample, lane by lane, oldest first. Columns without a value
    /// (θ_min of EPDM, the margin of DMM/EPDM) are empty.
    pub fn to_csv(&self, lanes: &[usize], t0: f64, t1: f64) -> String {
        let mut out = String::from(CSV_HEADER);
        out.push('\n');
        let opt = |v: Option<f32>| v.map(|x| format!("{x:?}")).unwrap_or_default();
        for &lane in lanes {
            let name = self.lane_name(lane);
            for s in self.window(lane, t0, t1).iter() {
                let _ = write!(out, "{lane},{name},{}", s.t);
                for v in [&s.e_track, &s.e_bias, &s.e_ms, &s.kappa_bar] {
                    for x in v {
                        let _ = write!(out, ",{x:?}");
                    }
                }
                let status = match s.status {
                    Degeneracy::Regular => "regular",
                    Degeneracy::NearDegenerate => "near_degenerate",
                    Degeneracy::Degenerate => "degenerate",
                };
                let _ = writeln!(out, ",{},{},{status}", opt(s.theta_min), opt(s.margin));
            }
        }
        out
    }
}

/// The header line of [`History::to_csv`] (units in brackets).
pub const CSV_HEADER: &str = "lane,method,t[s],\
e_track_x[rad],e_track_y[rad],e_track_z[rad],\
e_bias_x[rad],e_bias_y[rad],e_bias_z[rad],\
e_ms_x[rad],e_ms_y[rad],e_ms_z[rad],\
kappa_bar_x[rad],kappa_bar_y[rad],kappa_bar_z[rad],\
theta_min[rad],margin[rad],status";

impl StepSink for History {
    /// Keep the record's [`Sample`]. A time earlier than the lane's newest sample means the
    /// session was reset or seeked without [`History::clear`]: the lane starts over, so
    /// every ring stays in time order.
    fn record(&mut self, lane: usize, record: &StepRecord) {
        if !record.t.is_finite() {
            self.dropped += 1;
            return;
        }
        let Some(l) = self.lanes.get_mut(lane) else {
            self.dropped += 1;
            return;
        };
        if l.ring.last().is_some_and(|s| record.t < s.t) {
            l.ring.clear();
        }
        l.ring.push(Sample::from_record(record));
    }
}

/// Development and test data until the app's simulation feeds the history: run `script`
/// for `seconds` (at most its duration) through a fresh [`Session`] with `methods`, into
/// `history` (set to those methods and cleared first). Returns the steps taken.
pub fn fill_from_script(
    history: &mut History,
    script: &Script,
    config: SessionConfig,
    methods: &[Method],
    seconds: f64,
) -> Result<usize, SessionError> {
    let dt = config.controller.dt;
    let mut session = Session::new(config, methods, script.q0)?;
    history.set_methods(methods);
    history.clear();
    let n = script
        .steps(dt)
        .min((seconds.max(0.0) / dt).round() as usize);
    for k in 0..n {
        session.step_with(&script.sample(k as f64 * dt), history)?;
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::EpdmAxis;
    use crate::session::script;

    /// A record at time t whose e_track.x is `v` (the rest from a real step).
    fn rec(t: f64, v: f64) -> StepRecord {
        let s = script::free_motion();
        let mut session = Session::new(SessionConfig::default(), &[Method::Iom], s.q0).unwrap();
        session.step(&s.sample(0.0)).unwrap();
        let mut r = *session.lanes()[0].last().unwrap();
        r.t = t;
        r.e_track.x = v;
        r
    }

    #[test]
    fn ring_wraps_and_keeps_the_newest_in_order() {
        let mut h = History::new(&[Method::Iom], 5);
        let base = rec(0.0, 0.0);
        for k in 0..12 {
            let mut r = base;
            r.t = k as f64;
            r.e_track.x = k as f64;
            h.record(0, &r);
        }
        assert_eq!(h.len(0), 5);
        let w = h.window(0, f64::NEG_INFINITY, f64::INFINITY);
        let ts: Vec<f64> = w.iter().map(|s| s.t).collect();
        assert_eq!(ts, vec![7.0, 8.0, 9.0, 10.0, 11.0]);
        assert_eq!(h.t_start(), Some(7.0));
        assert_eq!(h.t_end(), Some(11.0));
        assert_eq!(h.last(0).unwrap().e_track[0], 11.0);
        // The buffer never grows past its capacity (no allocation after construction).
        assert_eq!(h.lanes[0].ring.buf.capacity(), 5);
        assert!(std::mem::size_of::<Sample>() <= 80);
    }

    #[test]
    fn window_is_closed_and_survives_wrap() {
        let mut h = History::new(&[Method::Iom, Method::Dmm], 100);
        let base = rec(0.0, 0.0);
        for k in 0..250 {
            let mut r = base;
            r.t = k as f64 * 0.01;
            h.record(0, &r);
            h.record(1, &r);
        }
        // Kept: k = 150..249, t = 1.50..2.49.
        let w = h.window(0, 1.6, 1.7);
        assert_eq!(w.len(), 11, "both ends included");
        assert!((w.get(0).unwrap().t - 1.6).abs() < 1e-12);
        assert!((w.get(10).unwrap().t - 1.7).abs() < 1e-12);
        assert!(w.get(11).is_none());
        assert_eq!(h.window(0, 0.0, 1.0).len(), 0, "older than the ring");
        assert_eq!(h.window(0, 3.0, 2.0).len(), 0, "empty interval");
        assert_eq!(h.window(7, 0.0, 9.0).len(), 0, "unknown lane");
        let r = h.recent(1, 0.095);
        assert_eq!(r.len(), 10);
        assert!((r.get(9).unwrap().t - 2.49).abs() < 1e-12);
    }

    #[test]
    fn time_going_back_restarts_the_lane_and_bad_records_are_dropped() {
        let mut h = History::new(&[Method::Iom], 10);
        for k in 0..5 {
            h.record(0, &rec(k as f64, 0.0));
        }
        h.record(0, &rec(1.5, 0.0));
        assert_eq!(h.len(0), 1);
        h.record(3, &rec(2.0, 0.0));
        h.record(0, &rec(f64::NAN, 0.0));
        assert_eq!(h.dropped, 2);
        assert_eq!(h.len(0), 1);
        h.clear();
        assert!(h.is_empty());
        assert_eq!(h.t_end(), None);
    }

    #[test]
    fn decimation_keeps_extremes_and_bounds_the_point_count() {
        let n = 60_000;
        let mut h = History::new(&[Method::Iom], n);
        let base = rec(0.0, 0.0);
        for k in 0..n {
            let mut r = base;
            r.t = k as f64 * 1e-3;
            // A slow sine with two one-sample spikes.
            r.e_track.x = match k {
                12_345 => 5.0,
                45_678 => -4.0,
                _ => (k as f64 * 1e-3).sin() * 0.1,
            };
            h.record(0, &r);
        }
        let w = h.window(0, 0.0, 60.0);
        assert_eq!(w.len(), n);
        let d = w.decimated(Series::Track(0), 2_000);
        assert!(d.len() <= 2_000 && d.len() >= 1_000, "{}", d.len());
        assert!(
            d.iter()
                .any(|p| p[1] == 5.0f32 as f64 && (p[0] - 12.345).abs() < 1e-9)
        );
        assert!(
            d.iter()
                .any(|p| p[1] == -4.0 && (p[0] - 45.678).abs() < 1e-9)
        );
        assert!(d.windows(2).all(|p| p[0][0] < p[1][0]), "time order");
        assert!(d.iter().all(|p| p[0].is_finite() && p[1].is_finite()));
        // One pass over several series gives the same lines as one pass each.
        let many = w.decimated_many(&[Series::Track(1), Series::Track(0)], 2_000);
        assert_eq!(many[1], d);
        assert_eq!(many[0], w.decimated(Series::Track(1), 2_000));
        // Small windows come back whole.
        let w = h.window(0, 1.0, 1.5);
        assert_eq!(w.decimated(Series::Track(0), 2_000).len(), 501);

        // Across the wrap of a ring: each bucket's min and max against a direct search.
        let mut h = History::new(&[Method::Iom], 1000);
        for k in 0..2_537 {
            let mut r = base;
            r.t = k as f64;
            r.e_track.x = ((k * 7919) % 1013) as f64;
            h.record(0, &r);
        }
        let w = h.window(0, 0.0, 1e9);
        let all: Vec<[f64; 2]> = w.iter().map(|s| [s.t, s.e_track[0] as f64]).collect();
        let d = w.decimated(Series::Track(0), 100);
        assert!(d.len() <= 100);
        for b in 0..50 {
            let bucket = &all[b * 1000 / 50..(b + 1) * 1000 / 50];
            let max = bucket.iter().map(|p| p[1]).fold(f64::MIN, f64::max);
            let min = bucket.iter().map(|p| p[1]).fold(f64::MAX, f64::min);
            let (t0, t1) = (bucket[0][0], bucket[bucket.len() - 1][0]);
            let inside: Vec<f64> = d
                .iter()
                .filter(|p| p[0] >= t0 && p[0] <= t1)
                .map(|p| p[1])
                .collect();
            assert!(inside.contains(&max) && inside.contains(&min), "bucket {b}");
        }
    }

    #[test]
    fn long_windows_decimate_from_block_summaries() {
        // 50 000 samples kept of 137 777 pushed (the ring and the blocks have wrapped);
        // windows long enough for the block path (a block or more per bucket).
        let mut h = History::new(&[Method::Iom], 50_000);
        let base = rec(0.0, 0.0);
        for k in 0..137_777u64 {
            let mut r = base;
            r.t = k as f64 * 1e-3;
            r.e_track.x = match k {
                100_003 => 9.0,
                120_017 => -7.0,
                _ => ((k * 7919) % 1013) as f64 * 1e-3,
            };
            r.theta_min = (k % 3 != 0).then_some(k as f64 * 1e-6);
            h.record(0, &r);
        }
        let exact = |t0: f64, t1: f64, f: Series| {
            let w = h.window(0, t0, t1);
            let vals: Vec<f64> = w.iter().filter_map(|s| f.value(s)).collect();
            (
                vals.iter().copied().fold(f64::INFINITY, f64::min),
                vals.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            )
        };
        for (t0, t1) in [
            (0.0, 1e9),
            (88.7771, 137.0003),
            (99.9995, 120.0165),
            (100.0035, 130.0),
        ] {
            let w = h.window(0, t0, t1);
            assert!(w.len() >= 20_000);
            for f in [Series::Track(0), Series::ThetaMin] {
                let d = w.decimated(f, 200);
                assert!(d.len() <= 200 && d.len() > 100, "{}", d.len());
                assert!(d.windows(2).all(|p| p[0][0] < p[1][0]), "time order");
                // Every point is a real sample of the window.
                for p in &d {
                    let s = h.window(0, p[0], p[0]).get(0).expect("a sample at t");
                    assert_eq!(f.value(s), Some(p[1]));
                    assert!(p[0] >= t0 && p[0] <= t1);
                }
                let (lo, hi) = exact(t0, t1, f);
                let dl = d.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
                let dh = d.iter().map(|p| p[1]).fold(f64::NEG_INFINITY, f64::max);
                assert_eq!((dl, dh), (lo, hi), "{f:?} {t0}..{t1}");
            }
        }
        // The spikes survive.
        let d = h.window(0, 0.0, 1e9).decimated(Series::Track(0), 200);
        assert!(d.contains(&[100.003, 9.0]) && d.contains(&[120.017, -7.0]));
    }

    #[test]
    fn series_without_values_are_empty_and_never_nan() {
        let mut h = History::new(&[Method::Epdm(EpdmAxis::X), Method::Iom], 1000);
        let s = script::free_motion();
        let n = fill_from_script(
            &mut h,
            &s,
            SessionConfig::default(),
            &[Method::Epdm(EpdmAxis::X), Method::Iom],
            0.5,
        )
        .unwrap();
        assert_eq!(n, 500);
        let w = h.window(0, 0.0, 1.0);
        assert_eq!(w.len(), 500);
        assert!(w.decimated(Series::ThetaMin, 100).is_empty());
        assert!(w.decimated(Series::Margin, 100).is_empty());
        let w = h.window(1, 0.0, 1.0);
        for series in [
            Series::Track(0),
            Series::Bias(1),
            Series::MasterSlave(2),
            Series::KappaBar(0),
            Series::ThetaMin,
            Series::Margin,
        ] {
            let d = w.decimated(series, 100);
            assert!(!d.is_empty(), "{series:?}");
            assert!(d.iter().all(|p| p[1].is_finite()), "{series:?}");
        }
        // A NaN that got in is skipped, not drawn.
        let mut bad = rec(1.0, f64::NAN);
        bad.e_track.y = 0.5;
        h.record(1, &bad);
        let w = h.window(1, 0.9, 1.1);
        assert!(w.decimated(Series::Track(0), 100).is_empty());
        assert_eq!(w.decimated(Series::Track(1), 100), vec![[1.0, 0.5]]);
    }

    #[test]
    fn samples_match_the_records() {
        let s = script::free_motion();
        let methods = [Method::Dmm, Method::Iom];
        let cfg = SessionConfig::default();
        let mut h = History::new(&methods, 5000);
        fill_from_script(&mut h, &s, cfg, &methods, 2.0).unwrap();
        let runs = crate::experiment::run_script(&s, cfg, &methods, Some(2000)).expect("same run");
        for (lane, recs) in runs.iter().enumerate() {
            let w = h.window(lane, 0.0, 10.0);
            assert_eq!(w.len(), recs.len());
            for (smp, r) in w.iter().zip(recs) {
                assert_eq!(smp.t, r.t);
                for i in 0..3 {
                    assert!((smp.e_track[i] as f64 - r.e_track[i]).abs() < 1e-6);
                    assert!((smp.e_bias[i] as f64 - r.e_bias[i]).abs() < 1e-6);
                    assert!((smp.kappa_bar[i] as f64 - r.kappa_bar[i]).abs() < 1e-6);
                }
                assert_eq!(smp.margin.is_some(), lane == 1);
            }
        }
    }

    #[test]
    fn csv_of_a_known_window() {
        let mut h = History::new(&[Method::Dmm, Method::Iom], 100);
        let base = rec(0.0, 0.0);
        for k in 0..20 {
            let mut r = base;
            r.t = k as f64 * 0.5;
            r.e_track = nalgebra::Vector3::new(k as f64, 0.25, -0.5);
            r.theta_min = Some(0.125);
            r.degenerate_margin = None;
            h.record(0, &r);
            r.degenerate_margin = Some(2.5);
            h.record(1, &r);
        }
        let csv = h.to_csv(&[0, 1], 2.0, 3.0);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], CSV_HEADER);
        assert!(lines[0].contains("t[s]") && lines[0].contains("margin[rad]"));
        assert_eq!(lines.len(), 1 + 2 * 3, "t = 2.0, 2.5, 3.0 for both lanes");
        let cols = CSV_HEADER.split(',').count();
        for l in &lines[1..] {
            assert_eq!(l.split(',').count(), cols, "{l}");
        }
        let row: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(&row[..6], &["0", "dmm", "2", "4.0", "0.25", "-0.5"]);
        assert_eq!(row[15], "0.125");
        assert_eq!(row[16], "", "DMM has no margin");
        assert_eq!(row[17], "regular");
        let row: Vec<&str> = lines[6].split(',').collect();
        assert_eq!(&row[..4], &["1", "iom", "3", "6.0"]);
        assert_eq!(row[16], "2.5");
        // Tiny values are written with an exponent, not 20 zeros.
        let mut r = base;
        r.t = 10.0;
        r.e_track.x = 5.4e-21;
        h.record(0, &r);
        let csv = h.to_csv(&[0], 10.0, 10.0);
        assert_eq!(
            csv.lines().nth(1).unwrap().split(',').nth(3),
            Some("5.4e-21")
        );
        // Only the lanes asked for.
        assert_eq!(h.to_csv(&[1], 2.0, 3.0).lines().count(), 4);
    }

    #[test]
    fn set_methods_keeps_or_rebuilds() {
        let mut h = History::new(&[Method::Iom], 10);
        h.record(0, &rec(0.0, 0.0));
        h.set_methods(&[Method::Iom]);
        assert_eq!(h.len(0), 1);
        h.set_methods(&[Method::Iom, Method::Dmm]);
        assert_eq!(h.lanes(), 2);
        assert!(h.is_empty());
        assert_eq!(h.lane_name(1), "dmm");
        assert_eq!(h.lane_name(9), "?");
    }
}
