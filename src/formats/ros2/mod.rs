//! ROS 2 bags in: rosbag2 MCAP, sqlite3 storage and rosbag2 directories.
//!
//! [`Ros2Bag::open`] takes an MCAP file (rosbag2's MCAP storage or any ROS 2 MCAP:
//! `ros2msg` schemas, `cdr` messages, chunked and compressed or not), a `.db3` file
//! (rosbag2's sqlite3 storage), or a rosbag2 directory (`metadata.yaml` and the files it
//! lists). [`Ros2Bag::messages`] streams the master poses and joint states of two topics as
//! [`Item`]s, decoding the CDR of the few types the replay needs ([`decode_cdr`]);
//! everything else in the bag is listed by [`Ros2Bag::topics`] and skipped.
//!
//! Times: [`Item::log_time_ns`] is the bag's receive time (MCAP `log_time`, `.db3`
//! `timestamp`); [`MasterPose::stamp_ns`](crate::recording::MasterPose::stamp_ns) the
//! message's `header.stamp`.
//!
//! Natively every kind opens from its path. Where SQLite and the file system are absent (the
//! browser), a rosbag2 MCAP file opens from its bytes ([`Ros2Bag::from_mcap_bytes`]).
//!
//! Order: a file's messages are read in file order, which is rosbag2's receive (log-time)
//! order (MCAP), or sorted by `(timestamp, id)` (`.db3`). A directory's files are read one
//! after the other in the listed order: rosbag2 splits a bag by size or duration, so each
//! file's messages come after the previous file's, and concatenating them keeps log-time
//! order.

#[cfg(native_recordings)]
mod bagdir;
mod cdr;
mod mcap;
#[cfg(native_recordings)]
mod sqlite;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use cdr::{CdrError, JOINT_STATE, POSE_TYPES, decode_cdr};

use crate::recording::Item;
use cdr::Kind;

/// A topic of a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// The topic name, e.g. `/master/pose`.
    pub name: String,
    /// The ROS 2 type, e.g. `geometry_msgs/msg/PoseStamped` (empty for an MCAP channel
    /// without a schema).
    pub type_name: String,
    /// Its message count, where the bag records one (an MCAP summary's statistics,
    /// `metadata.yaml`, a `.db3`'s messages table).
    pub count: Option<u64>,
}

/// Whether a topic's type is one that master poses are read from ([`POSE_TYPES`]).
pub fn is_pose(t: &TopicInfo) -> bool {
    POSE_TYPES.contains(&t.type_name.as_str())
}

/// Whether a topic's type is `sensor_msgs/msg/JointState`.
pub fn is_joint_state(t: &TopicInfo) -> bool {
    t.type_name == JOINT_STATE
}

/// Why [`Ros2Bag::choose_topics`] chose no master topic.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TopicError {
    /// None was given and the bag has several pose topics: the choice is the user's.
    #[error("several pose topics: choose the master's with --topic")]
    SeveralPoseTopics,
    /// The topic given is not there or not a pose, or the bag has no pose topic.
    #[error("{0}")]
    Other(String),
}

/// The listing of a bag's topics, one per line.
pub fn listing(topics: &[TopicInfo]) -> String {
    topics
        .iter()
        .map(|t| {
            let n = t.count.map_or("?".to_string(), |c| c.to_string());
            format!("  {} ({}, {n} messages)", t.name, t.type_name)
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Why a bag could not be opened or read. Every message names the file.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// An I/O error.
    #[error("{}: {doing} failed: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What was being done ("opening", "reading").
        doing: &'static str,
        /// The error.
        source: std::io::Error,
    },
    /// Not a bag of a known kind.
    #[error("{}: not a ROS 2 bag: {detail}", .path.display())]
    NotABag {
        /// The file or directory.
        path: PathBuf,
        /// What it is instead.
        detail: String,
    },
    /// `metadata.yaml` does not parse or lacks what a bag needs.
    #[error("{}: bad rosbag2 metadata: {detail}", .path.display())]
    Metadata {
        /// The `metadata.yaml`.
        path: PathBuf,
        /// The parser's message (with line and column) or what is missing.
        detail: String,
    },
    /// A file that `metadata.yaml` lists is not there.
    #[error("{}: listed in {} but missing", .path.display(), .metadata.display())]
    MissingFile {
        /// The missing file.
        path: PathBuf,
        /// The `metadata.yaml` that lists it.
        metadata: PathBuf,
    },
    /// A bag feature this reader does not handle (compressed bags, another storage plugin,
    /// a message encoding other than CDR).
    #[error("{}: unsupported: {detail}", .path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What and why.
        detail: String,
    },
    /// The MCAP record stream broke (a truncated or corrupt file).
    #[error(
        "{}: MCAP stream broken after message {messages}, at byte {offset}: {source}",
        .path.display()
    )]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Messages read before the break.
        messages: u64,
        /// How far into the file the reader had read.
        offset: u64,
        /// The MCAP reader's error.
        source: ::mcap::McapError,
    },
    /// An SQLite query failed (a damaged `.db3`).
    #[cfg(native_recordings)]
    #[error("{}: SQLite error {context}: {source}", .path.display())]
    Sqlite {
        /// The file.
        path: PathBuf,
        /// The query and how far reading had got.
        context: String,
        /// SQLite's error.
        source: rusqlite::Error,
    },
    /// A record that parses but makes no sense (a negative timestamp, ...).
    #[error("{}: {at}: {detail}", .path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// Which record.
        at: String,
        /// What is wrong.
        detail: String,
    },
    /// A message of the master or joints topic did not decode.
    #[error(
        "{}: message {record} (topic {topic}, log time {log_time_ns} ns): {source}",
        .path.display()
    )]
    Decode {
        /// The file.
        path: PathBuf,
        /// The message's place in the file's stream, from 1.
        record: u64,
        /// Its topic.
        topic: String,
        /// Its log time.
        log_time_ns: u64,
        /// The decoder's error (field and byte offset).
        source: CdrError,
    },
    /// The requested topic is not in the bag.
    #[error("{}: no topic {topic}; the bag has: {available}", .path.display())]
    NoSuchTopic {
        /// The bag.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The bag's topics with their types.
        available: String,
    },
    /// The requested topic has a type that cannot serve its role.
    #[error("{}: topic {topic} has type {type_name}, expected {expected}", .path.display())]
    WrongType {
        /// The bag or file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its type.
        type_name: String,
        /// The types the role accepts.
        expected: &'static str,
    },
    /// The requested topic is recorded with more than one type.
    #[error("{}: topic {topic} has several types ({types}); which one is meant is ambiguous", .path.display())]
    AmbiguousType {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its types.
        types: String,
    },
}

impl BagError {
    #[cfg(native_recordings)]
    fn io(path: &Path, doing: &'static str, source: std::io::Error) -> BagError {
        BagError::Io {
            path: path.to_owned(),
            doing,
            source,
        }
    }
}

/// What a master topic may carry.
const EXPECTED_POSE: &str =
    "geometry_msgs/msg/PoseStamped, TransformStamped or PoseWithCovarianceStamped";

/// A channel's or topic's name, type and message encoding, shared by its messages.
type Names = (Arc<str>, Arc<str>, Arc<str>);

/// A message as stored, before decoding.
pub(crate) struct Raw {
    topic: Arc<str>,
    type_name: Arc<str>,
    encoding: Arc<str>,
    log_time_ns: u64,
    data: Vec<u8>,
    /// Its place in its file's stream, from 1.
    record: u64,
}

/// One storage file.
#[derive(Debug)]
enum StorageFile {
    Mcap(mcap::McapFile),
    #[cfg(native_recordings)]
    Db3(sqlite::Db3File),
}

impl StorageFile {
    #[cfg(native_recordings)]
    fn open(path: &Path) -> Result<StorageFile, BagError> {
        if mcap::has_magic(path)? {
            mcap::McapFile::open(path).map(StorageFile::Mcap)
        } else if sqlite::has_magic(path)? {
            sqlite::Db3File::open(path).map(StorageFile::Db3)
        } else {
            Err(BagError::NotABag {
                path: path.to_owned(),
                detail: "neither an MCAP file nor an SQLite 3 database (.db3)".into(),
            })
        }
    }

    fn path(&self) -> &Path {
        match self {
            StorageFile::Mcap(f) => &f.path,
            #[cfg(native_recordings)]
            StorageFile::Db3(f) => &f.path,
        }
    }

    #[cfg(native_recordings)]
    fn topics(&self) -> &[TopicInfo] {
        match self {
            StorageFile::Mcap(f) => &f.topics,
            #[cfg(native_recordings)]
            StorageFile::Db3(f) => &f.topics,
        }
    }

    fn raw<'a>(&'a self, wanted: &[&str]) -> Result<RawIter<'a>, BagError> {
        #[cfg(not(native_recordings))]
        let _ = wanted;
        Ok(match self {
            StorageFile::Mcap(f) => Box::new(f.raw()?),
            #[cfg(native_recordings)]
            StorageFile::Db3(f) => Box::new(f.raw(wanted)),
        })
    }
}

type RawIter<'a> = Box<dyn Iterator<Item = Result<Raw, BagError>> + 'a>;

/// An opened ROS 2 bag.
#[derive(Debug)]
pub struct Ros2Bag {
    path: PathBuf,
    topics: Vec<TopicInfo>,
    files: Vec<StorageFile>,
}

impl Ros2Bag {
    /// A rosbag2 MCAP file, a `.db3` file, or a rosbag2 directory (metadata.yaml + files;
    /// the path of its `metadata.yaml` opens the directory too).
    ///
    /// Every file is checked to be of its kind, and an MCAP file's channels or a `.db3`'s
    /// topics are read; messages are read only by [`Ros2Bag::messages`].
    #[cfg(native_recordings)]
    pub fn open(path: &Path) -> Result<Ros2Bag, BagError> {
        let meta = std::fs::metadata(path).map_err(|e| BagError::io(path, "opening", e))?;
        let dir = if meta.is_dir() {
            Some(path)
        } else if path.file_name().is_some_and(|n| n == "metadata.yaml") {
            path.parent()
        } else {
            None
        };
        let Some(dir) = dir else {
            let file = StorageFile::open(path)?;
            return Ok(Ros2Bag {
                path: path.to_owned(),
                topics: file.topics().to_vec(),
                files: vec![file],
            });
        };
        let bag = bagdir::read(dir)?;
        let mut files = Vec::with_capacity(bag.files.len());
        for f in &bag.files {
            let file = match bag.storage {
                bagdir::Storage::Mcap => mcap::McapFile::open(f).map(StorageFile::Mcap)?,
                bagdir::Storage::Sqlite3 => sqlite::Db3File::open(f).map(StorageFile::Db3)?,
            };
            files.push(file);
        }
        let mut topics = bag.topics;
        if topics.is_empty() {
            for t in files.iter().flat_map(StorageFile::topics) {
                if !topics
                    .iter()
                    .any(|u| u.name == t.name && u.type_name == t.type_name)
                {
                    topics.push(TopicInfo {
                        count: None,
                        ..t.clone()
                    });
                }
            }
        }
        Ok(Ros2Bag {
            path: dir.to_owned(),
            topics,
            files,
        })
    }

    /// A rosbag2 MCAP file's bytes (`name` names them in messages), as [`Ros2Bag::open`]
    /// opens the file.
    pub fn from_mcap_bytes(name: &Path, bytes: Arc<[u8]>) -> Result<Ros2Bag, BagError> {
        let file = mcap::McapFile::from_bytes(name, bytes)?;
        Ok(Ros2Bag {
            path: name.to_owned(),
            topics: file.topics.clone(),
            files: vec![StorageFile::Mcap(file)],
        })
    }

    /// [`Ros2Bag::messages`] of a bag of MCAP files, owning the bag (the stream outlives
    /// whoever opened it: the app reads it over several frames).
    pub fn into_messages(
        self,
        master: &str,
        joints: Option<&str>,
    ) -> Result<impl Iterator<Item = Result<Item, BagError>> + 'static, BagError> {
        self.check_topic(master, true)?;
        if let Some(j) = joints {
            self.check_topic(j, false)?;
        }
        let mut files = Vec::new();
        for f in self.files {
            match f {
                StorageFile::Mcap(m) => files.push(m),
                #[cfg(native_recordings)]
                StorageFile::Db3(d) => {
                    return Err(BagError::Unsupported {
                        path: d.path.clone(),
                        detail: "a .db3 file is read through Ros2Bag::messages".into(),
                    });
                }
            }
        }
        let opened = files.into_iter().map(|f| {
            let it: RawIter<'static> = Box::new(f.raw()?);
            Ok((f.path, it))
        });
        Ok(Messages::new(Box::new(opened), master, joints))
    }

    /// The master topic and the joint-state topic to read: `master` if given, else the only
    /// topic of a pose type; `joints` if given, else the only JointState topic (none where
    /// there are none or several). An error says why no master topic could be chosen.
    pub fn choose_topics(
        &self,
        master: Option<&str>,
        joints: Option<&str>,
    ) -> Result<(String, Option<String>), TopicError> {
        let master_topic = match master {
            Some(t) => {
                let Some(info) = self.topics.iter().find(|i| i.name == t) else {
                    return Err(TopicError::Other(format!("no topic {t}")));
                };
                if !is_pose(info) {
                    return Err(TopicError::Other(format!(
                        "{t} is a {}, not a pose ({})",
                        info.type_name,
                        POSE_TYPES.join(", ")
                    )));
                }
                t.to_string()
            }
            None => {
                let poses: Vec<&TopicInfo> = self.topics.iter().filter(|i| is_pose(i)).collect();
                match poses.as_slice() {
                    [one] => one.name.clone(),
                    [] => {
                        return Err(TopicError::Other(
                            "no pose topic to read master poses from".into(),
                        ));
                    }
                    _ => return Err(TopicError::SeveralPoseTopics),
                }
            }
        };
        let joints_topic = match joints {
            Some(t) => Some(t.to_string()),
            None => {
                let js: Vec<&TopicInfo> =
                    self.topics.iter().filter(|i| is_joint_state(i)).collect();
                match js.as_slice() {
                    [one] => Some(one.name.clone()),
                    _ => None,
                }
            }
        };
        Ok((master_topic, joints_topic))
    }

    /// The bag's path as opened (the directory for a rosbag2 directory).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The bag's topics, each with its type (a topic recorded with two types is listed
    /// twice) and its message count where the bag records one.
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }

    /// Streams (constant memory) the messages of the two topics in log-time order, decoded:
    /// master poses from `master` (PoseStamped; also TransformStamped and
    /// PoseWithCovarianceStamped), joint states from `joints` (sensor_msgs/msg/JointState).
    /// A truncated/corrupt file yields its readable prefix, then one Err naming where it
    /// stopped, then ends.
    ///
    /// Errors before streaming: a topic that is not in the bag, recorded with several
    /// types, or of a type that its role does not accept. While streaming, a message that
    /// does not decode, is not CDR, or (in a file whose own type differs from the bag's
    /// metadata) has the wrong type, ends the stream with its error too.
    pub fn messages(
        &self,
        master: &str,
        joints: Option<&str>,
    ) -> Result<Box<dyn Iterator<Item = Result<Item, BagError>> + '_>, BagError> {
        self.check_topic(master, true)?;
        if let Some(j) = joints {
            self.check_topic(j, false)?;
        }
        let wanted: Vec<String> = std::iter::once(master)
            .chain(joints)
            .map(Into::into)
            .collect();
        // Each file is opened when the one before it is done.
        let opened = self.files.iter().map(move |f| {
            let wanted: Vec<&str> = wanted.iter().map(String::as_str).collect();
            Ok((f.path().to_owned(), f.raw(&wanted)?))
        });
        Ok(Box::new(Messages::new(Box::new(opened), master, joints)))
    }

    /// That `topic` is in the bag with one type, and one its role (`pose`: master) takes.
    fn check_topic(&self, topic: &str, pose: bool) -> Result<(), BagError> {
        let mut types: Vec<&str> = Vec::new();
        for t in self.topics.iter().filter(|t| t.name == topic) {
            if !types.contains(&t.type_name.as_str()) {
                types.push(&t.type_name);
            }
        }
        match types.as_slice() {
            [] => Err(BagError::NoSuchTopic {
                path: self.path.clone(),
                topic: topic.to_owned(),
                available: if self.topics.is_empty() {
                    "no topics".into()
                } else {
                    self.topics
                        .iter()
                        .map(|t| format!("{} ({})", t.name, t.type_name))
                        .collect::<Vec<_>>()
                        .join(", ")
                },
            }),
            [ty] => check_role(&self.path, topic, ty, pose).map(|_| ()),
            _ => Err(BagError::AmbiguousType {
                path: self.path.clone(),
                topic: topic.to_owned(),
                types: types.join(", "),
            }),
        }
    }
}

/// The kind of `type_name` if it can serve as master (`pose`) or joints.
fn check_role(path: &Path, topic: &str, type_name: &str, pose: bool) -> Result<Kind, BagError> {
    match Kind::of(type_name) {
        Some(k) if k.is_pose() == pose => Ok(k),
        _ => Err(BagError::WrongType {
            path: path.to_owned(),
            topic: topic.to_owned(),
            type_name: if type_name.is_empty() {
                "(none: a channel without a schema)".into()
            } else {
                type_name.to_owned()
            },
            expected: if pose { EXPECTED_POSE } else { JOINT_STATE },
        }),
    }
}

/// The iterator of [`Ros2Bag::messages`] and [`Ros2Bag::into_messages`]: the files one
/// after the other, ending after the first error.
struct Messages<'a> {
    /// Each file's path and raw messages, opened in turn.
    files: Box<dyn Iterator<Item = Result<(PathBuf, RawIter<'a>), BagError>> + 'a>,
    current: Option<(PathBuf, RawIter<'a>)>,
    master: String,
    joints: Option<String>,
    done: bool,
}

impl<'a> Messages<'a> {
    fn new(
        files: Box<dyn Iterator<Item = Result<(PathBuf, RawIter<'a>), BagError>> + 'a>,
        master: &str,
        joints: Option<&str>,
    ) -> Self {
        Messages {
            files,
            current: None,
            master: master.to_owned(),
            joints: joints.map(str::to_owned),
            done: false,
        }
    }
}

/// The item of a raw message of one of the two topics; `None` for other topics.
fn item_of(
    path: &Path,
    raw: Raw,
    master: &str,
    joints: Option<&str>,
) -> Option<Result<Item, BagError>> {
    let pose = if *raw.topic == *master {
        true
    } else if joints == Some(&*raw.topic) {
        false
    } else {
        return None;
    };
    Some(decode(path, raw, pose))
}

fn decode(path: &Path, raw: Raw, pose: bool) -> Result<Item, BagError> {
    let kind = check_role(path, &raw.topic, &raw.type_name, pose)?;
    if !raw.encoding.eq_ignore_ascii_case("cdr") {
        return Err(BagError::Unsupported {
            path: path.to_owned(),
            detail: format!(
                "topic {} has message encoding `{}` (expected `cdr`)",
                raw.topic, raw.encoding
            ),
        });
    }
    let event = cdr::decode_kind(kind, &raw.data).map_err(|source| BagError::Decode {
        path: path.to_owned(),
        record: raw.record,
        topic: raw.topic.to_string(),
        log_time_ns: raw.log_time_ns,
        source,
    })?;
    Ok(Item {
        log_time_ns: raw.log_time_ns,
        event,
    })
}

impl Iterator for Messages<'_> {
    type Item = Result<Item, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.done {
            let Some((path, iter)) = self.current.as_mut() else {
                match self.files.next()? {
                    Ok(file) => self.current = Some(file),
                    Err(e) => {
                        self.done = true;
                        return Some(Err(e));
                    }
                }
                continue;
            };
            match iter.next() {
                None => self.current = None,
                Some(Err(e)) => {
                    self.done = true;
                    return Some(Err(e));
                }
                Some(Ok(raw)) => {
                    if let Some(r) = item_of(path, raw, &self.master, self.joints.as_deref()) {
                        self.done = r.is_err();
                        return Some(r);
                    }
                }
            }
        }
        None
    }
}

/// True when `path` is an MCAP file whose channels use message encoding "cdr" (how the lead's
/// dispatcher tells a rosbag2 MCAP from ours, which uses "json").
///
/// Decided by the file's first records: its header's profile is `ros2`, or else its first
/// channel record uses `cdr`. Not an MCAP file (or an unreadable one): `Ok(false)`; an
/// I/O error opening it: `Err`.
#[cfg(native_recordings)]
pub fn is_ros2_mcap(path: &Path) -> Result<bool, BagError> {
    mcap::is_ros2_mcap(path)
}

/// [`is_ros2_mcap`] for a file's bytes.
pub fn is_ros2_mcap_bytes(bytes: &[u8]) -> bool {
    mcap::is_ros2_mcap_bytes(bytes)
}
