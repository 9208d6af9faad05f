//! rosbag2's MCAP storage (`ros2msg` schemas, `cdr` messages), and MCAP files of other
//! ROS 2 writers: streamed with `mcap::io::MessageReader` in file order, which is rosbag2's
//! receive order (chunked and compressed, as rosbag2 writes it, or not, as rosbags does).

use std::cell::Cell;
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::{Path, PathBuf};
use std::rc::Rc;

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

/// One MCAP file of a bag.
#[derive(Debug)]
pub(crate) struct McapFile {
    pub path: PathBuf,
    size: u64,
    /// One entry per channel (deduplicated by topic and type).
    pub topics: Vec<TopicInfo>,
}

/// Whether the file starts with the MCAP magic.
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
pub(crate) fn is_ros2_mcap(path: &Path) -> Result<bool, BagError> {
    if !has_magic(path)? {
        return Ok(false);
    }
    let file = File::open(path).map_err(|e| BagError::io(path, "opening", e))?;
    let size = file
        .metadata()
        .map_err(|e| BagError::io(path, "reading the size of", e))?
        .len();
    let mut verdict = None;
    let _ = scan_records(BufReader::new(file), size, |rec| {
        match rec {
            Record::Header(h) if h.profile == "ros2" => verdict = Some(true),
            Record::Channel(c) => verdict = Some(c.message_encoding == "cdr"),
            _ => {}
        }
        verdict.is_none()
    });
    Ok(verdict.unwrap_or(false))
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
fn read_summary(path: &Path, size: u64) -> Option<mcap::Summary> {
    let mut file = File::open(path).ok()?;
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
    pub fn open(path: &Path) -> Result<McapFile, BagError> {
        if !has_magic(path)? {
            return Err(BagError::NotABag {
                path: path.to_owned(),
                detail: "does not start with the MCAP magic (0x89 'MCAP0' CR LF)".into(),
            });
        }
        let size = std::fs::metadata(path)
            .map_err(|e| BagError::io(path, "reading the size of", e))?
            .len();
        let mut topics = Vec::new();
        if let Some(summary) = read_summary(path, size).filter(|s| !s.channels.is_empty()) {
            let counts = summary.stats.as_ref().map(|s| &s.channel_message_counts);
            let mut channels: Vec<_> = summary.channels.values().collect();
            channels.sort_by_key(|c| c.id);
            for c in channels {
                let ty = c.schema.as_ref().map_or("", |s| s.name.as_str());
                let count = counts.map(|m| m.get(&c.id).copied().unwrap_or(0));
                add_topic(&mut topics, &c.topic, ty, count);
            }
        } else {
            let file = File::open(path).map_err(|e| BagError::io(path, "opening", e))?;
            let mut schemas: HashMap<u16, String> = HashMap::new();
            let _ = scan_records(BufReader::new(file), size, |rec| {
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
            size,
            topics,
        })
    }

    /// The file's messages in file order, with their channels' topic, type and encoding.
    /// A record stream that breaks yields one [`BagError::Mcap`] (the messages read before
    /// it, and the byte the reader had reached) and ends.
    pub fn raw(&self) -> Result<impl Iterator<Item = Result<Raw, BagError>> + '_, BagError> {
        let file = File::open(&self.path).map_err(|e| BagError::io(&self.path, "opening", e))?;
        let consumed = Rc::new(Cell::new(0u64));
        let source = Counting {
            inner: BufReader::new(file),
            consumed: consumed.clone(),
        };
        // Chunks are checked against their CRCs before any of their messages is yielded, so
        // that a corrupt chunk gives no made-up messages.
        let options = LinearReaderOptions::default()
            .with_record_length_limit(record_limit(self.size))
            .with_prevalidate_chunk_crcs(true);
        let reader = mcap::io::MessageReader::new_with_options(source, options);
        let mut channels: HashMap<u16, Names> = HashMap::new();
        let mut count = 0u64;
        let mut done = false;
        let mut reader = reader;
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
                        path: self.path.clone(),
                        messages: count,
                        offset: consumed.get(),
                        source,
                    }))
                }
            }
        }))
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
