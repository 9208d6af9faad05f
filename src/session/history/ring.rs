//! One lane's fixed-capacity ring of samples, with the min/max summaries of aligned
//! blocks that let long windows decimate without reading every sample.

use super::sample::Sample;

/// A fixed-capacity ring of samples in time order.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Ring {
    pub(super) buf: Vec<Sample>,
    pub(super) cap: usize,
    /// Index of the oldest sample once `buf` is full (0 before).
    pub(super) head: usize,
    /// Samples pushed since the last clear (the sequence number of the next one).
    pub(super) pushed: usize,
    /// Min/max summaries of aligned blocks of [`BLOCK`] consecutive samples, block b at
    /// `blocks[b % blocks.len()]` (room for every block the ring can hold, plus two).
    pub(super) blocks: Vec<Block>,
    /// The block being filled.
    pub(super) cur: Block,
    /// Which run of samples the ring holds: new at creation and at every clear.
    pub(super) epoch: Epoch,
}

/// A process-wide unique number for a ring's run of samples since its creation or its
/// last clear: with [`Ring::pushed`] it says whether a reader's earlier view of the ring
/// is a prefix of what it holds now (same epoch, more pushed), so that a plot can extend
/// what it decimated instead of starting over. A clone shares its original's epoch.
///
/// Not part of the ring's value: two rings with the same samples compare equal whatever
/// their epochs.
#[derive(Debug, Clone, Copy)]
pub(super) struct Epoch(pub(super) u64);

impl Epoch {
    fn next() -> Self {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        Epoch(NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed))
    }
}

impl PartialEq for Epoch {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// Samples per summary block of the decimation pyramid.
pub(super) const BLOCK: usize = 32;
/// Number of plotted series (see `Series::index`).
const N_SERIES: usize = 14;

/// The smallest and largest value of every series over one block, with their offsets in
/// the block. A value that does not exist is NaN and never wins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Block {
    pub(super) lo: [f32; N_SERIES],
    pub(super) hi: [f32; N_SERIES],
    pub(super) lo_at: [u8; N_SERIES],
    pub(super) hi_at: [u8; N_SERIES],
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
    /// A ring with room for nothing (the window of an unknown lane).
    pub(super) const EMPTY: Ring = Ring {
        buf: Vec::new(),
        cap: 0,
        head: 0,
        pushed: 0,
        blocks: Vec::new(),
        cur: Block::EMPTY,
        epoch: Epoch(0),
    };

    pub(super) fn new(cap: usize) -> Self {
        Self {
            buf: Vec::with_capacity(cap),
            cap,
            head: 0,
            pushed: 0,
            blocks: vec![Block::EMPTY; cap / BLOCK + 2],
            cur: Block::EMPTY,
            epoch: Epoch::next(),
        }
    }

    pub(super) fn len(&self) -> usize {
        self.buf.len()
    }

    pub(super) fn get(&self, i: usize) -> &Sample {
        &self.buf[(self.head + i) % self.buf.len()]
    }

    pub(super) fn last(&self) -> Option<&Sample> {
        (!self.buf.is_empty()).then(|| self.get(self.len() - 1))
    }

    pub(super) fn push(&mut self, s: Sample) {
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

    pub(super) fn clear(&mut self) {
        self.buf.clear();
        self.head = 0;
        self.pushed = 0;
        self.epoch = Epoch::next();
    }

    /// Sequence number of the sample at logical index 0.
    pub(super) fn base(&self) -> usize {
        self.pushed - self.buf.len()
    }

    /// The logical range [start, end) as at most two contiguous slices, oldest first.
    pub(super) fn slices(&self, start: usize, end: usize) -> (&[Sample], &[Sample]) {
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
    pub(super) fn lower_bound(&self, t: f64) -> usize {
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
    pub(super) fn upper_bound(&self, t: f64) -> usize {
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
