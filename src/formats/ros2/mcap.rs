//! rosbag2's MCAP storage (`ros2msg` schemas, `cdr` messages), and MCAP files of other
//! ROS 2 writers: streamed with `mcap::io::MessageReader` in file order, which is rosbag2's
//! receive order (chunked and compressed, as rosbag2 writes it, or not, as rosbags does).
//! A file on disk or its bytes in memory (the browser's way); where mcap's C decompressors
//! are not built in (wasm32), zstd and lz4 chunks are decoded in pure Rust
//! ([`crate::formats::mcap_native::pure_zstd`], [`crate::formats::mcap_native::pure_lz4`]).

use std::cell::Cell;
use std::collections::HashMap;
#[cfg(native_recordings)]
use std::fs::File;
#[cfg(native_recordings)]
use std::io::BufReader;
use std::io::{Cursor, Read, Seek};
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;

use crate::formats::mcap_native::add_pure_decompressors;
use mcap::records::Record;
use mcap::sans_io::{
    LinearReadEvent, LinearReader, LinearReaderOptions, SummaryReadEvent, SummaryReader,
    SummaryReaderOptions,
};

use super::{BagError, Names, Raw, TopicInfo};

/// The MCAP magic that opens (and ends) every MCAP file.
const MAGIC: &[u8] = mcap::MAGIC;

/// The largest record the readers will buffer: the file's size, but at least 256 MiB
/// (records inside a compressed chunk may be larger than the file). A corrupt length fails
/// with a typed error instead of an allocation of that size.
fn record_limit(file_size: u64) -> usize {
    usize::try_from(file_size)
        .unwrap_or(usize::MAX)
        .max(256 << 20)
}

/// Where an MCAP file's bytes are.
#[derive(Debug, Clone)]
enum Source {
    /// A file on disk.
    #[cfg(native_recordings)]
    File,
    /// In memory (a file dropped on the web page, a download).
    Bytes(Arc<[u8]>),
}

/// One MCAP file of a bag.
#[derive(Debug)]
pub(crate) struct McapFile {
    /// Its path (for bytes, the name they were given).
    pub path: PathBuf,
    source: Source,
    size: u64,
    /// One entry per channel (deduplicated by topic and type).
    pub topics: Vec<TopicInfo>,
}

/// A reader of `source`'s bytes from the start.
fn open_source(path: &Path, source: &Source) -> Result<Box<dyn ReadSeek>, BagError> {
    #[cfg(not(native_recordings))]
    let _ = path;
    Ok(match source {
        #[cfg(native_recordings)]
        Source::File => Box::new(BufReader::new(
            File::open(path).map_err(|e| BagError::io(path, "opening", e))?,
        )),
        Source::Bytes(b) => Box::new(Cursor::new(b.clone())),
    })
}

/// A byte source the readers can also seek in (the summary is at the end).
trait ReadSeek: Read + Seek {}
impl<T: Read + Seek> ReadSeek for T {}

/// Whether `bytes` are a ROS 2 MCAP file (as [`is_ros2_mcap`] decides for a file).
pub(crate) fn is_ros2_mcap_bytes(bytes: &[u8]) -> bool {
    bytes.starts_with(MAGIC) && ros2_verdict(Cursor::new(bytes), bytes.len() as u64)
}

/// Whether the file starts with the MCAP magic.
#[cfg(native_recordings)]
pub(crate) fn has_magic(path: &Path) -> Result<bool, BagError> {
    let mut f = File::open(path).map_err(|e| BagError::io(path, "opening", e))?;
    let mut head = [0u8; 8];
    let mut n = 0;
    while n < head.len() {
        match f.read(&mut head[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(BagError::io(path, "reading", e)),
        }
    }
    Ok(n == head.len() && head == MAGIC)
}

/// See [`super::is_ros2_mcap`]: the header record's profile is `ros2`, or the first
/// channel record uses message encoding `cdr`.
#[cfg(native_recordings)]
pub(crate) fn is_ros2_mcap(path: &Path) -> Result<bool, BagError> {
    if !has_magic(path)? {
        return Ok(false);
    }
    let file = File::open(path).map_err(|e| BagError::io(path, "opening", e))?;
    let size = file
        .metadata()
        .map_err(|e| BagError::io(path, "reading the size of", e))?
        .len();
    Ok(ros2_verdict(BufReader::new(file), size))
}

/// The first records' verdict (see [`is_ros2_mcap`]).
fn ros2_verdict(source: impl Read, size: u64) -> bool {
    let mut verdict = None;
    let _ = scan_records(source, size, |rec| {
        match rec {
            Record::Header(h) if h.profile == "ros2" => verdict = Some(true),
            Record::Channel(c) => verdict = Some(c.message_encoding == "cdr"),
            _ => {}
        }
        verdict.is_none()
    });
    verdict.unwrap_or(false)
}

/// Calls `each` on the file's records in order (chunks opened) until it returns false, the
/// file ends, or a record does not parse.
fn scan_records(
    mut source: impl Read,
    size: u64,
    mut each: impl FnMut(Record<'_>) -> bool,
) -> mcap::McapResult<()> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(record_limit(size)),
    );
    add_pure_decompressors(&mut reader);
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(need) => {
                let n = source.read(reader.insert(need))?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                if !each(mcap::parse_record(opcode, data)?) {
                    return Ok(());
                }
            }
        }
    }
    Ok(())
}

/// The summary section, if the file has a readable one.
fn read_summary(mut file: impl Read + Seek, size: u64) -> Option<mcap::Summary> {
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(record_limit(size)),
    );
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need)).ok()?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => {
                reader.notify_seeked(file.seek(to).ok()?);
            }
        }
    }
    reader.finish()
}

/// Adds a channel's topic to `topics`, merging a second channel of the same topic and type.
fn add_topic(topics: &mut Vec<TopicInfo>, name: &str, type_name: &str, count: Option<u64>) {
    match topics
        .iter_mut()
        .find(|t| t.name == name && t.type_name == type_name)
    {
        Some(t) => t.count = t.count.zip(count).map(|(a, b)| a + b),
        None => topics.push(TopicInfo {
            name: name.to_owned(),
            type_name: type_name.to_owned(),
            count,
        }),
    }
}

impl McapFile {
    /// Opens an MCAP file: its channels from the summary (with the message counts of its
    /// statistics), or, when it has no readable summary (an unfinished or truncated
    /// recording), from a scan of its records up to the first that does not parse (counts
    /// unknown; the break is reported by [`McapFile::raw`]).
    #[cfg(native_recordings)]
    pub fn open(path: &Path) -> Result<McapFile, BagError> {
        if !has_magic(path)? {
            return Err(not_mcap(path));
        }
        let size = std::fs::metadata(path)
            .map_err(|e| BagError::io(path, "reading the size of", e))?
            .len();
        Self::with_source(path, Source::File, size)
    }

    /// An MCAP file's bytes, `path` naming them in messages, as [`McapFile::open`] opens a
    /// file.
    pub fn from_bytes(path: &Path, bytes: Arc<[u8]>) -> Result<McapFile, BagError> {
        if !bytes.starts_with(MAGIC) {
            return Err(not_mcap(path));
        }
        let size = bytes.len() as u64;
        Self::with_source(path, Source::Bytes(bytes), size)
    }

    fn with_source(path: &Path, source: Source, size: u64) -> Result<McapFile, BagError> {
        let mut topics = Vec::new();
        if let Some(summary) =
            read_summary(open_source(path, &source)?, size).filter(|s| !s.channels.is_empty())
        {
            let counts = summary.stats.as_ref().map(|s| &s.channel_message_counts);
            let mut channels: Vec<_> = summary.channels.values().collect();
            channels.sort_by_key(|c| c.id);
            for c in channels {
                let ty = c.schema.as_ref().map_or("", |s| s.name.as_str());
                let count = counts.map(|m| m.get(&c.id).copied().unwrap_or(0));
                add_topic(&mut topics, &c.topic, ty, count);
            }
        } else {
            let mut schemas: HashMap<u16, String> = HashMap::new();
            let _ = scan_records(open_source(path, &source)?, size, |rec| {
                match rec {
                    Record::Schema { header, .. } => {
                        schemas.insert(header.id, header.name);
                    }
                    Record::Channel(c) => {
                        let ty = schemas.get(&c.schema_id).map_or("", String::as_str);
                        add_topic(&mut topics, &c.topic, ty, None);
                    }
                    _ => {}
                }
                true
            });
        }
        Ok(McapFile {
            path: path.to_owned(),
            source,
            size,
            topics,
        })
    }

    /// The file's messages in file order, with their channels' topic, type and encoding.
    /// A record stream that breaks yields one [`BagError::Mcap`] (the messages read before
    /// it, and the byte the reader had reached) and ends.
    pub fn raw(&self) -> Result<impl Iterator<Item = Result<Raw, BagError>> + 'static, BagError> {
        let consumed = Rc::new(Cell::new(0u64));
        let source = Counting {
            inner: open_source(&self.path, &self.source)?,
            consumed: consumed.clone(),
        };
        let path = self.path.clone();
        // Chunks are checked against their CRCs before any of their messages is yielded, so
        // that a corrupt chunk gives no made-up messages.
        let options = LinearReaderOptions::default()
            .with_record_length_limit(record_limit(self.size))
            .with_prevalidate_chunk_crcs(true);
        let mut reader = mcap::io::MessageReader::new_with_options(source, options);
        add_pure_decompressors(&mut reader);
        let mut channels: HashMap<u16, Names> = HashMap::new();
        let mut count = 0u64;
        let mut done = false;
        Ok(std::iter::from_fn(move || {
            if done {
                return None;
            }
            match reader.next()? {
                Ok(m) => {
                    count += 1;
                    let c = &m.channel;
                    let (topic, type_name, encoding) = channels
                        .entry(c.id)
                        .or_insert_with(|| {
                            (
                                c.topic.as_str().into(),
                                c.schema.as_ref().map_or("", |s| s.name.as_str()).into(),
                                c.message_encoding.as_str().into(),
                            )
                        })
                        .clone();
                    Some(Ok(Raw {
                        topic,
                        type_name,
                        encoding,
                        log_time_ns: m.log_time,
                        data: m.data.into_owned(),
                        record: count,
                    }))
                }
                Err(source) => {
                    done = true;
                    Some(Err(BagError::Mcap {
                        path: path.clone(),
                        messages: count,
                        offset: consumed.get(),
                        source,
                    }))
                }
            }
        }))
    }
}

/// The error for a file that is not MCAP.
fn not_mcap(path: &Path) -> BagError {
    BagError::NotABag {
        path: path.to_owned(),
        detail: "does not start with the MCAP magic (0x89 'MCAP0' CR LF)".into(),
    }
}

/// Counts the bytes handed to the MCAP reader, which asks for exactly what the next record
/// needs: at an error, the count is where the reader stopped.
struct Counting<R> {
    inner: R,
    consumed: Rc<Cell<u64>>,
}

impl<R: Read> Read for Counting<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.consumed.set(self.consumed.get() + n as u64);
        Ok(n)
    }
}
