//! A zstd chunk decompressor for mcap's sans-io reader in pure Rust (ruzstd), for builds
//! without the C zstd (wasm32: the web app's recordings). Natively the C zstd stays the
//! reader's; [`super::NativeReader::with_pure_zstd`] picks this one so that the two can be
//! compared on the same files.
//!
//! ruzstd's [`FrameDecoder::decode_from_to`] decodes whole blocks from what it is given and
//! says how much it took, which is the contract of [`Decompressor`]: no full block in
//! `src` means no progress, and the reader buffers more. A chunk may hold several frames
//! and skippable frames; each frame gets a fresh decoder.

use mcap::sans_io::decompressor::{DecompressResult, Decompressor};
use mcap::{McapError, McapResult};
use ruzstd::decoding::FrameDecoder;
use ruzstd::decoding::errors::{FrameDecoderError, ReadFrameHeaderError};

/// The largest zstd frame header (magic, descriptor, window, dictionary id, content size).
const MAX_FRAME_HEADER: usize = 18;

/// Bytes to buffer per call: one full block (128 KiB of content at most) with its header and
/// a frame header, so that every call can make progress.
const READ_HINT: usize = 128 * 1024 + 3 + MAX_FRAME_HEADER;

/// The `"zstd"` chunk decompressor of ruzstd (see the module's text).
#[derive(Default)]
pub struct PureZstd {
    /// The frame being decoded; `None` between frames.
    frame: Option<FrameDecoder>,
}

impl PureZstd {
    /// A decompressor ready for the first chunk.
    pub fn new() -> Self {
        Self::default()
    }
}

fn failed(e: FrameDecoderError) -> McapError {
    McapError::DecompressionError(format!("zstd (ruzstd): {e}"))
}

const NO_PROGRESS: DecompressResult = DecompressResult {
    consumed: 0,
    wrote: 0,
};

impl Decompressor for PureZstd {
    fn next_read_size(&self) -> usize {
        READ_HINT
    }

    fn decompress(&mut self, src: &[u8], dst: &mut [u8]) -> McapResult<DecompressResult> {
        let starting = self.frame.is_none();
        let frame = self.frame.get_or_insert_with(FrameDecoder::new);
        let (consumed, wrote) = match frame.decode_from_to(src, dst) {
            Ok(r) => r,
            Err(e) if starting => {
                self.frame = None;
                return match e {
                    // A skippable frame: its 8-byte header was read; pass over its content.
                    FrameDecoderError::ReadFrameHeaderError(ReadFrameHeaderError::SkipFrame {
                        length,
                        ..
                    }) => {
                        let whole = (length as usize).saturating_add(8);
                        Ok(if src.len() >= whole {
                            DecompressResult {
                                consumed: whole,
                                wrote: 0,
                            }
                        } else {
                            NO_PROGRESS
                        })
                    }
                    // The frame header is not all there yet.
                    _ if src.len() < MAX_FRAME_HEADER => Ok(NO_PROGRESS),
                    e => Err(failed(e)),
                };
            }
            Err(e) => return Err(failed(e)),
        };
        // ruzstd counts a trailing checksum as read even when fewer than its 4 bytes were
        // given; say no progress instead, and the reader gives more.
        if consumed > src.len() {
            return Ok(NO_PROGRESS);
        }
        if frame.is_finished() && frame.can_collect() == 0 {
            self.frame = None;
        }
        Ok(DecompressResult { consumed, wrote })
    }

    fn reset(&mut self) -> McapResult<()> {
        self.frame = None;
        Ok(())
    }

    fn name(&self) -> &'static str {
        "zstd"
    }
}
