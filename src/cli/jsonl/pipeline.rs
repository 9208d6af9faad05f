//! [`map_parallel`]: the input cut into chunks of whole lines, mapped on worker threads and
//! written back in input order, in bounded memory.
//!
//! A reader thread fills chunks, `threads` workers map them, and the calling thread writes
//! them out by sequence number. A fixed set of chunks circulates (reader → workers →
//! writer → reader), so the memory held does not grow with the input: at most
//! [`Pipeline::in_flight`] chunks exist, each holding whole lines up to about
//! [`Pipeline::chunk_bytes`] (plus one line of at most [`MAX_LINE_BYTES`](super::MAX_LINE_BYTES)) and their output.

use std::collections::BTreeMap;
use std::io::{self, BufReader, Read, Write};
use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, SyncSender, TryRecvError};
use std::sync::{Mutex, PoisonError};

use super::{Line, MAX_LINE_BYTES, Raw, Summary, map_raw_into, read_line_bounded};
use crate::geometry::{FopOptions, Method};

/// How [`map_parallel`] splits the work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pipeline {
    /// Worker threads that map chunks. With 1 everything runs on the calling thread.
    pub threads: NonZeroUsize,
    /// A chunk is cut once it holds this many bytes of lines.
    pub chunk_bytes: usize,
    /// A chunk is cut once it holds this many lines, so that a run of short (e.g. empty)
    /// lines does not make one chunk's output large.
    pub chunk_lines: usize,
}

impl Pipeline {
    /// Chunks of 256 KiB: large enough that handing a chunk between threads costs little
    /// next to mapping its ~1,000 lines, small enough to keep the memory held small.
    pub const DEFAULT_CHUNK_BYTES: usize = 256 << 10;
    /// Lines per chunk at most.
    pub const DEFAULT_CHUNK_LINES: usize = 4096;

    /// `threads` workers with the default chunk sizes.
    pub fn with_threads(threads: NonZeroUsize) -> Self {
        Pipeline {
            threads,
            chunk_bytes: Self::DEFAULT_CHUNK_BYTES,
            chunk_lines: Self::DEFAULT_CHUNK_LINES,
        }
    }

    /// How many chunks exist at once: one per worker, one being read, one being written,
    /// and as many again so that a slow chunk does not stall the others while its
    /// successors wait to be written in order.
    pub fn in_flight(&self) -> usize {
        2 * self.threads.get() + 2
    }
}

impl Default for Pipeline {
    /// One worker per available processor.
    fn default() -> Self {
        Self::with_threads(std::thread::available_parallelism().unwrap_or(NonZeroUsize::MIN))
    }
}

/// Whole input lines and, once mapped, their output lines.
struct Chunk {
    /// Order of the chunk in the input.
    seq: u64,
    /// Input line number (1-based) of the chunk's first line, minus one.
    lines_before: u64,
    /// The lines' bytes, back to back.
    data: Vec<u8>,
    /// Each line: its range in `data`, or `None` for a line over [`MAX_LINE_BYTES`](super::MAX_LINE_BYTES).
    spans: Vec<Option<(usize, usize)>>,
    /// The output lines.
    out: Vec<u8>,
    /// How many of the lines failed.
    failed: u64,
    /// Why mapping the chunk stopped early (serialising into memory, which does not fail).
    error: Option<io::Error>,
}

impl Chunk {
    fn new(cfg: &Pipeline) -> Self {
        Chunk {
            seq: 0,
            lines_before: 0,
            data: Vec::with_capacity(cfg.chunk_bytes + 4096),
            spans: Vec::with_capacity(cfg.chunk_lines.min(1 << 16)),
            out: Vec::with_capacity(cfg.chunk_bytes + 4096),
            failed: 0,
            error: None,
        }
    }

    fn summary(&self) -> Summary {
        Summary {
            lines: self.spans.len() as u64,
            failed: self.failed,
        }
    }

    /// Map every line into `out`.
    fn map(&mut self, method: Method, opts: &FopOptions) {
        self.out.clear();
        self.failed = 0;
        self.error = None;
        for (i, span) in self.spans.iter().enumerate() {
            let raw = match *span {
                Some((start, end)) => Raw::Text(&self.data[start..end]),
                None => Raw::TooLong,
            };
            let number = self.lines_before + i as u64 + 1;
            match map_raw_into(method, opts, number, raw, &mut self.out) {
                Ok(failed) => self.failed += u64::from(failed),
                Err(e) => {
                    self.error = Some(e);
                    return;
                }
            }
        }
    }
}

/// How filling a chunk ended.
enum Fill {
    /// The chunk is full; there may be more input.
    Full,
    /// The input ended.
    Eof,
    /// Reading failed; the chunk holds the whole lines read before.
    Failed(io::Error),
}

/// Fill `chunk` with whole lines. A chunk is also cut when the reader's buffer is empty,
/// so that lines already read are mapped while the next read waits (a slow pipe).
fn fill<R: Read>(reader: &mut BufReader<R>, chunk: &mut Chunk, cfg: &Pipeline) -> Fill {
    chunk.data.clear();
    chunk.spans.clear();
    loop {
        let start = chunk.data.len();
        match read_line_bounded(reader, &mut chunk.data, MAX_LINE_BYTES) {
            Err(e) => {
                chunk.data.truncate(start);
                return Fill::Failed(e);
            }
            Ok(Line::Eof) => return Fill::Eof,
            Ok(Line::TooLong) => chunk.spans.push(None),
            Ok(Line::Text) => chunk.spans.push(Some((start, chunk.data.len()))),
        }
        if chunk.data.len() >= cfg.chunk_bytes
            || chunk.spans.len() >= cfg.chunk_lines
            || reader.buffer().is_empty()
        {
            return Fill::Full;
        }
    }
}

/// Map a whole JSON Lines stream on `cfg.threads` worker threads, writing one line per
/// input line in input order: the same bytes as [`map_stream`](super::map_stream).
///
/// Memory is bounded by `cfg` (see [`Pipeline::in_flight`]), not by the input's length. A
/// read error ends the run after the output of every whole line read before it; a write
/// error stops the reader and is returned.
pub fn map_parallel<R: Read + Send, W: Write>(
    method: Method,
    opts: &FopOptions,
    input: R,
    mut output: W,
    cfg: &Pipeline,
) -> io::Result<Summary> {
    let cfg = Pipeline {
        chunk_bytes: cfg.chunk_bytes.max(1),
        chunk_lines: cfg.chunk_lines.max(1),
        ..*cfg
    };
    // Reads as large as a chunk: fewer system calls, and a chunk is rarely cut short by
    // an emptied buffer.
    let mut reader = BufReader::with_capacity(cfg.chunk_bytes.clamp(8 << 10, 1 << 20), input);
    if cfg.threads.get() == 1 {
        return map_inline(method, opts, &mut reader, &mut output, &cfg);
    }
    let k = cfg.in_flight();
    let (work_tx, work_rx) = mpsc::sync_channel::<Chunk>(k);
    let (done_tx, done_rx) = mpsc::sync_channel::<Chunk>(k);
    let (free_tx, free_rx) = mpsc::sync_channel::<Chunk>(k);
    let work_rx = Mutex::new(work_rx);
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let reader_thread =
            scope.spawn(|| read_chunks(&mut reader, &cfg, k, work_tx, free_rx, &stop));
        for _ in 0..cfg.threads.get() {
            let done_tx = done_tx.clone();
            let work_rx = &work_rx;
            scope.spawn(move || map_chunks(method, opts, work_rx, done_tx));
        }
        drop(done_tx);
        let written = write_chunks(&mut output, done_rx, free_tx, &stop);
        let read = reader_thread
            .join()
            .unwrap_or_else(|p| std::panic::resume_unwind(p));
        let summary = written?;
        read?;
        output.flush()?;
        Ok(summary)
    })
}

/// `threads == 1`: the same chunks, read, mapped and written in turn on this thread.
fn map_inline<R: Read, W: Write>(
    method: Method,
    opts: &FopOptions,
    reader: &mut BufReader<R>,
    output: &mut W,
    cfg: &Pipeline,
) -> io::Result<Summary> {
    let mut chunk = Chunk::new(cfg);
    let mut summary = Summary::default();
    loop {
        let fill = fill(reader, &mut chunk, cfg);
        chunk.lines_before = summary.lines;
        chunk.map(method, opts);
        if let Some(e) = chunk.error.take() {
            return Err(e);
        }
        output.write_all(&chunk.out)?;
        summary += chunk.summary();
        match fill {
            Fill::Full => {}
            Fill::Eof => break,
            Fill::Failed(e) => {
                output.flush()?;
                return Err(e);
            }
        }
    }
    output.flush()?;
    Ok(summary)
}

/// The reader thread: fill chunks (new ones up to `k`, then those the writer hands back)
/// and pass them to the workers in order, until the input ends or fails or the writer
/// asks to stop. Dropping `work` at the end lets the workers finish.
fn read_chunks<R: Read>(
    reader: &mut BufReader<R>,
    cfg: &Pipeline,
    k: usize,
    work: SyncSender<Chunk>,
    free: Receiver<Chunk>,
    stop: &AtomicBool,
) -> io::Result<()> {
    let mut made = 0;
    let mut seq = 0u64;
    let mut lines = 0u64;
    while !stop.load(Ordering::Relaxed) {
        let mut chunk = if made < k {
            made += 1;
            Chunk::new(cfg)
        } else {
            match free.recv() {
                Ok(c) => c,
                // The writer is gone: nobody wants more output.
                Err(_) => return Ok(()),
            }
        };
        let fill = fill(reader, &mut chunk, cfg);
        chunk.seq = seq;
        chunk.lines_before = lines;
        lines += chunk.spans.len() as u64;
        // Only the last chunk can be empty; it is not sent, so that the sequence numbers
        // the writer waits for have no gap.
        if !chunk.spans.is_empty() {
            seq += 1;
            if work.send(chunk).is_err() {
                return Ok(());
            }
        }
        match fill {
            Fill::Full => {}
            Fill::Eof => return Ok(()),
            Fill::Failed(e) => return Err(e),
        }
    }
    Ok(())
}

/// A worker: map chunks until the reader is done.
fn map_chunks(
    method: Method,
    opts: &FopOptions,
    work: &Mutex<Receiver<Chunk>>,
    done: SyncSender<Chunk>,
) {
    loop {
        // The lock is held only while taking a chunk; a poisoned lock means another worker
        // panicked, which the scope reports, so taking the receiver anyway is sound.
        let next = work.lock().unwrap_or_else(PoisonError::into_inner).recv();
        let Ok(mut chunk) = next else { return };
        chunk.map(method, opts);
        if done.send(chunk).is_err() {
            return;
        }
    }
}

/// The writer (the calling thread): write chunks in sequence order and hand them back to
/// the reader. After a write error it stops the reader and goes on draining, so that no
/// thread waits on it, and returns the error.
fn write_chunks<W: Write>(
    output: &mut W,
    done: Receiver<Chunk>,
    free: SyncSender<Chunk>,
    stop: &AtomicBool,
) -> io::Result<Summary> {
    let mut pending: BTreeMap<u64, Chunk> = BTreeMap::new();
    let mut next = 0u64;
    let mut summary = Summary::default();
    let mut error: Option<io::Error> = None;
    loop {
        let chunk = match done.try_recv() {
            Ok(c) => c,
            Err(TryRecvError::Empty) => {
                // Nothing ready: what is written so far reaches the reader of the output
                // while the next chunk is mapped.
                if error.is_none()
                    && let Err(e) = output.flush()
                {
                    stop.store(true, Ordering::Relaxed);
                    error = Some(e);
                }
                match done.recv() {
                    Ok(c) => c,
                    Err(_) => break,
                }
            }
            Err(TryRecvError::Disconnected) => break,
        };
        pending.insert(chunk.seq, chunk);
        while let Some(mut chunk) = pending.remove(&next) {
            next += 1;
            if error.is_none() {
                let res = match chunk.error.take() {
                    Some(e) => Err(e),
                    None => output.write_all(&chunk.out),
                };
                match res {
                    Ok(()) => summary += chunk.summary(),
                    Err(e) => {
                        stop.store(true, Ordering::Relaxed);
                        error = Some(e);
                    }
                }
            }
            // The reader may be gone (input ended); then the chunk is simply dropped.
            let _ = free.send(chunk);
        }
    }
    match error {
        Some(e) => Err(e),
        None => Ok(summary),
    }
}
