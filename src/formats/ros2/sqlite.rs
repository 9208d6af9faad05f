//! rosbag2's sqlite3 storage (`.db3`, the default up to ROS 2 Humble): tables
//! `topics(id, name, type, serialization_format, ...)` and `messages(id, topic_id,
//! timestamp, data)`, opened read-only.
//!
//! Messages are read in pages of [`PAGE`] rows ordered by `(timestamp, id)`, each page
//! starting after the last row of the one before (keyset pagination): memory stays at one
//! page, no statement outlives a call, and rosbag2's `timestamp_idx` index serves both the
//! order and the start of each page.

use std::collections::{HashMap, VecDeque};
use std::io::Read;
use std::path::{Path, PathBuf};

use rusqlite::{Connection, OpenFlags};

use super::{BagError, Names, Raw, TopicInfo};

/// Rows per page.
const PAGE: usize = 256;

/// Every SQLite 3 database starts with these 16 bytes.
const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";

/// One `.db3` file of a bag.
pub(crate) struct Db3File {
    pub path: PathBuf,
    conn: Connection,
    /// `topics.id` to name, type and serialization format.
    by_id: HashMap<i64, Names>,
    /// The topics with their message counts (`None` when the count query failed: a
    /// damaged file whose readable messages are still streamed).
    pub topics: Vec<TopicInfo>,
}

impl std::fmt::Debug for Db3File {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Db3File")
            .field("path", &self.path)
            .field("topics", &self.topics)
            .finish_non_exhaustive()
    }
}

/// The file's length, and the length its header says it has, when it is shorter.
///
/// The header's page count (bytes 28..32, valid when the
/// change counter at 24..28 equals the version-valid-for number at 92..96) times its page
/// size (16..18, 1 meaning 65536) tells such a file apart.
fn truncation(path: &Path) -> Result<Option<(u64, u64)>, BagError> {
    let mut f = std::fs::File::open(path).map_err(|e| BagError::io(path, "opening", e))?;
    let len = f
        .metadata()
        .map_err(|e| BagError::io(path, "reading the size of", e))?
        .len();
    let mut h = [0u8; 100];
    if f.read_exact(&mut h).is_err() {
        return Ok(Some((len, 100)));
    }
    let be32 = |i: usize| u32::from_be_bytes([h[i], h[i + 1], h[i + 2], h[i + 3]]);
    if be32(24) != be32(92) || be32(28) == 0 {
        return Ok(None);
    }
    let page = match u16::from_be_bytes([h[16], h[17]]) {
        1 => 65536,
        p => u64::from(p),
    };
    let want = page * u64::from(be32(28));
    Ok((len < want).then_some((len, want)))
}

/// Whether the file starts with the SQLite 3 header.
pub(crate) fn has_magic(path: &Path) -> Result<bool, BagError> {
    let mut f = std::fs::File::open(path).map_err(|e| BagError::io(path, "opening", e))?;
    let mut head = [0u8; 16];
    match f.read_exact(&mut head) {
        Ok(()) => Ok(&head == SQLITE_MAGIC),
        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Ok(false),
        Err(e) => Err(BagError::io(path, "reading", e)),
    }
}

impl Db3File {
    /// Opens a `.db3` file read-only and reads its topics.
    ///
    /// A file shorter than its header says is refused: SQLite reads the missing part of a
    /// page as zeros and answers with made-up rows (a zero timestamp and an all-zero
    /// message, which is valid big-endian CDR), and a file offset says nothing about which
    /// messages come before it, so no prefix of such a file can be trusted.
    pub fn open(path: &Path) -> Result<Db3File, BagError> {
        if !has_magic(path)? {
            return Err(BagError::NotABag {
                path: path.to_owned(),
                detail: "does not start with the SQLite 3 header (\"SQLite format 3\\0\")".into(),
            });
        }
        if let Some((have, want)) = truncation(path)? {
            return Err(BagError::Malformed {
                path: path.to_owned(),
                at: format!("byte {have}"),
                detail: format!(
                    "truncated: its header says the database has {want} bytes; SQLite would \
                     read the missing pages as zeros, so none of its messages can be trusted"
                ),
            });
        }
        let sql = |context: &str, source| BagError::Sqlite {
            path: path.to_owned(),
            context: context.to_owned(),
            source,
        };
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| sql("opening", e))?;
        let tables: Vec<String> = conn
            .prepare(
                "SELECT name FROM sqlite_master WHERE type = 'table' \
                 AND name IN ('topics', 'messages')",
            )
            .and_then(|mut s| s.query_map([], |r| r.get(0))?.collect())
            .map_err(|e| sql("listing the tables", e))?;
        for want in ["topics", "messages"] {
            if !tables.iter().any(|t| t == want) {
                return Err(BagError::NotABag {
                    path: path.to_owned(),
                    detail: format!("an SQLite database without rosbag2's `{want}` table"),
                });
            }
        }
        let rows: Vec<(i64, String, String, String)> = conn
            .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
            .and_then(|mut s| {
                s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?
                    .collect()
            })
            .map_err(|e| sql("reading the topics table", e))?;
        let counts: Option<HashMap<i64, u64>> = conn
            .prepare("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id")
            .and_then(|mut s| {
                s.query_map([], |r| Ok((r.get(0)?, r.get::<_, i64>(1)? as u64)))?
                    .collect()
            })
            .ok();
        let mut by_id = HashMap::new();
        let mut topics: Vec<TopicInfo> = Vec::new();
        for (id, name, ty, format) in rows {
            let count = counts.as_ref().map(|c| c.get(&id).copied().unwrap_or(0));
            match topics
                .iter_mut()
                .find(|t| t.name == name && t.type_name == ty)
            {
                Some(t) => t.count = t.count.zip(count).map(|(a, b)| a + b),
                None => topics.push(TopicInfo {
                    name: name.clone(),
                    type_name: ty.clone(),
                    count,
                }),
            }
            by_id.insert(id, (name.into(), ty.into(), format.into()));
        }
        Ok(Db3File {
            path: path.to_owned(),
            conn,
            by_id,
            topics,
        })
    }

    /// The messages of the topics named in `wanted`, ordered by `(timestamp, id)`. A query
    /// that fails (a damaged file) yields one [`BagError::Sqlite`] naming the last message
    /// read, and ends.
    pub fn raw<'a>(&'a self, wanted: &[&str]) -> impl Iterator<Item = Result<Raw, BagError>> + 'a {
        let ids: Vec<String> = self
            .by_id
            .iter()
            .filter(|(_, (name, _, _))| wanted.contains(&&**name))
            .map(|(id, _)| id.to_string())
            .collect();
        // The ids are integers from the file, formatted by us: no injection.
        let query = format!(
            "SELECT id, topic_id, timestamp, data FROM messages \
             WHERE topic_id IN ({}) AND (timestamp, id) > (?1, ?2) \
             ORDER BY timestamp, id LIMIT {PAGE}",
            ids.join(", ")
        );
        let mut page: VecDeque<(i64, i64, i64, Vec<u8>)> = VecDeque::new();
        let mut after = (i64::MIN, i64::MIN);
        let mut exhausted = ids.is_empty();
        let mut done = false;
        let mut count = 0u64;
        std::iter::from_fn(move || {
            if done {
                return None;
            }
            if page.is_empty() && !exhausted {
                let read = self.conn.prepare_cached(&query).and_then(|mut s| {
                    s.query_map(after, |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?
                        .collect::<Result<VecDeque<_>, _>>()
                });
                match read {
                    Ok(rows) => {
                        exhausted = rows.len() < PAGE;
                        page = rows;
                    }
                    Err(source) => {
                        done = true;
                        return Some(Err(BagError::Sqlite {
                            path: self.path.clone(),
                            context: format!(
                                "reading the messages after message {count} (timestamp {}, id {})",
                                after.0, after.1
                            ),
                            source,
                        }));
                    }
                }
            }
            let (id, topic_id, timestamp, data) = page.pop_front()?;
            after = (timestamp, id);
            count += 1;
            let malformed = |detail: String| BagError::Malformed {
                path: self.path.clone(),
                at: format!("message {count} (messages.id {id})"),
                detail,
            };
            // The query selects only known topic ids; a row of another is a broken file.
            let Some((topic, type_name, encoding)) = self.by_id.get(&topic_id).cloned() else {
                done = true;
                return Some(Err(malformed(format!("unknown topic_id {topic_id}"))));
            };
            let Ok(log_time_ns) = u64::try_from(timestamp) else {
                done = true;
                return Some(Err(malformed(format!("negative timestamp {timestamp}"))));
            };
            Some(Ok(Raw {
                topic,
                type_name,
                encoding,
                log_time_ns,
                data,
                record: count,
            }))
        })
    }
}
