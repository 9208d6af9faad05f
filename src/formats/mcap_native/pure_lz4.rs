//! An lz4 chunk decompressor for mcap's sans-io reader in pure Rust (`lz4_flex`'s frame
//! decoder), for builds without the C lz4 (wasm32: rosbag2 MCAP files opened in the
//! browser; ROS 2 writers may compress chunks with lz4, ours never do). Natively the C lz4
//! stays the reader's; [`PureLz4`] is tested against it on the same files.
//!
//! `lz4_flex` decodes LZ4 frames from a reader, not block by block from what it is given,
//! so this decompressor asks mcap's reader for the whole compressed chunk
//! ([`Decompressor::next_read_size`] beyond any chunk: the reader buffers the chunk's
//! remaining bytes, at most its record length limit), decodes it at once (every frame in
//! it, linked blocks and checksums included) and then hands the output out as the reader
//! takes it.

use std::io::Read;

use mcap::sans_io::decompressor::{DecompressResult, Decompressor};
use mcap::{McapError, McapResult};

/// The `"lz4"` chunk decompressor of `lz4_flex` (see the module's text).
#[derive(Default)]
pub struct PureLz4 {
    /// The chunk's content once decoded.
    out: Vec<u8>,
    /// Bytes of `out` handed out.
    given: usize,
    decoded: bool,
}

impl PureLz4 {
    /// A decompressor ready for the first chunk.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Decompressor for PureLz4 {
    fn next_read_size(&self) -> usize {
        if self.decoded { 0 } else { usize::MAX }
    }

    fn decompress(&mut self, src: &[u8], dst: &mut [u8]) -> McapResult<DecompressResult> {
        let mut consumed = 0;
        if !self.decoded {
            let mut frames = lz4_flex::frame::FrameDecoder::new(src);
            self.out.clear();
            match frames.read_to_end(&mut self.out) {
                Ok(_) => {}
                // Fewer bytes than the whole chunk: the reader gives more.
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                    self.out.clear();
                    return Ok(DecompressResult {
                        consumed: 0,
                        wrote: 0,
                    });
                }
                Err(e) => {
                    return Err(McapError::DecompressionError(format!(
                        "lz4 (lz4_flex): {e}"
                    )));
                }
            }
            self.decoded = true;
            self.given = 0;
            consumed = src.len();
        }
        let wrote = dst.len().min(self.out.len() - self.given);
        dst[..wrote].copy_from_slice(&self.out[self.given..self.given + wrote]);
        self.given += wrote;
        Ok(DecompressResult { consumed, wrote })
    }

    fn reset(&mut self) -> McapResult<()> {
        self.out.clear();
        self.given = 0;
        self.decoded = false;
        Ok(())
    }

    fn name(&self) -> &'static str {
        "lz4"
    }
}
