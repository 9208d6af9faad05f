//! Opens any recording the replay understands, by looking at the path: our MCAP, a
//! rosbag2 MCAP (CDR channels), a `.db3`, or a rosbag2 directory.

use std::path::{Path, PathBuf};

use super::mcap_native::{McapFileError, NativeMessage, NativeReader, topics};
use super::ros2::{BagError, Ros2Bag, TopicError, TopicInfo};
use crate::recording::{Item, RecordingMeta};

/// Why an input could not be opened or read.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// Our MCAP.
    #[error(transparent)]
    Mcap(#[from] McapFileError),
    /// A ROS 2 bag.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// No master topic was given and the bag has several pose topics.
    #[error("{path}: {}; topics:\n{listing}", TopicError::SeveralPoseTopics)]
    SeveralPoseTopics {
        /// The input.
        path: PathBuf,
        /// Every topic with its type and count.
        listing: String,
        /// The bag's topics, to choose from.
        topics: Vec<TopicInfo>,
    },
    /// The master topic given is not a pose topic of the bag, or there is none.
    #[error("{path}: {detail}; topics:\n{listing}")]
    Topic {
        /// The input.
        path: PathBuf,
        /// What is wrong.
        detail: String,
        /// Every topic with its type and count.
        listing: String,
    },
}

/// What kind of file it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputKind {
    /// Ours (JSON channels).
    Native,
    /// A ROS 2 bag (MCAP with CDR channels, `.db3`, or a rosbag2 directory).
    Ros2,
}

/// An opened input: its kind, metadata, topics and the chosen master topic.
pub struct Input {
    /// The path.
    pub path: PathBuf,
    /// The kind.
    pub kind: InputKind,
    /// Our metadata (ours only).
    pub meta: Option<RecordingMeta>,
    /// The master topic read.
    pub master_topic: String,
    /// The joint-state topic read, if any.
    pub joints_topic: Option<String>,
    bag: Option<Ros2Bag>,
}

pub use super::ros2::listing;

fn is_mcap(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

impl Input {
    /// Open `path`, choosing the master topic: `master` if given; for ours
    /// `/iom/master_pose`; for a bag the only topic of a pose type (an error lists the
    /// topics when there are none or several). `joints` likewise picks a JointState topic
    /// (a bag's only one when not given; none if the bag has several).
    pub fn open(
        path: &Path,
        master: Option<&str>,
        joints: Option<&str>,
    ) -> Result<Input, InputError> {
        let native = path.is_file() && is_mcap(path) && !super::ros2::is_ros2_mcap(path)?;
        if native {
            // The metadata record follows the schemas and channels at the start.
            let mut r = NativeReader::open(path)?;
            let mut meta = None;
            for m in r.by_ref().take(1) {
                m?;
            }
            if let Some(m) = r.meta() {
                meta = Some(m.clone());
            }
            return Ok(Input {
                path: path.to_path_buf(),
                kind: InputKind::Native,
                meta,
                master_topic: master.unwrap_or(topics::MASTER_POSE).to_string(),
                joints_topic: Some(joints.unwrap_or(topics::JOINT_STATES).to_string()),
                bag: None,
            });
        }
        let bag = Ros2Bag::open(path)?;
        let topic_err = |e: TopicError| match e {
            TopicError::SeveralPoseTopics => InputError::SeveralPoseTopics {
                path: path.to_path_buf(),
                listing: listing(bag.topics()),
                topics: bag.topics().to_vec(),
            },
            TopicError::Other(detail) => InputError::Topic {
                path: path.to_path_buf(),
                detail,
                listing: listing(bag.topics()),
            },
        };
        let (master_topic, joints_topic) = bag.choose_topics(master, joints).map_err(topic_err)?;
        Ok(Input {
            path: path.to_path_buf(),
            kind: InputKind::Ros2,
            meta: None,
            master_topic,
            joints_topic,
            bag: Some(bag),
        })
    }

    /// The bag's topics (ROS 2 inputs).
    pub fn topics(&self) -> Option<&[TopicInfo]> {
        self.bag.as_ref().map(|b| b.topics())
    }

    /// The items in log-time order, streamed. A read error ends the stream after the
    /// readable prefix.
    pub fn items(
        &self,
    ) -> Result<Box<dyn Iterator<Item = Result<Item, InputError>> + '_>, InputError> {
        match &self.bag {
            Some(bag) => {
                let it = bag.messages(&self.master_topic, self.joints_topic.as_deref())?;
                Ok(Box::new(it.map(|r| r.map_err(InputError::from))))
            }
            None => {
                let r = NativeReader::open(&self.path)?.with_master_topic(&self.master_topic);
                Ok(Box::new(r.filter_map(|m| match m {
                    Ok(NativeMessage::Item(i)) => Some(Ok(i)),
                    Ok(_) => None,
                    Err(e) => Some(Err(InputError::from(e))),
                })))
            }
        }
    }
}

/// Items per hand-over between the reading thread and the replay.
const BATCH: usize = 1024;

impl Input {
    /// [`Input::items`] read and decoded on a second thread while `f` (the replay) runs on
    /// this one: reading and decoding cost more than a session step, and a replay is
    /// otherwise single-threaded. Items reach `f` in order, in batches of [`BATCH`]
    /// (bounded: at most four batches in flight, so memory stays constant). A read error
    /// is returned after every item before it has been given to `f`.
    pub fn for_each_pipelined(self, mut f: impl FnMut(&Item)) -> Result<(), InputError> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Result<Vec<Item>, InputError>>(4);
        // Emptied batches go back to the reader so that steady state does not allocate.
        let (back_tx, back_rx) = std::sync::mpsc::channel::<Vec<Item>>();
        std::thread::scope(|s| {
            s.spawn(move || {
                let input = self;
                let items = match input.items() {
                    Ok(i) => i,
                    Err(e) => {
                        let _ = tx.send(Err(e));
                        return;
                    }
                };
                let fresh = |back_rx: &std::sync::mpsc::Receiver<Vec<Item>>| {
                    back_rx
                        .try_recv()
                        .unwrap_or_else(|_| Vec::with_capacity(BATCH))
                };
                let mut batch = fresh(&back_rx);
                for r in items {
                    match r {
                        Ok(i) => {
                            batch.push(i);
                            if batch.len() == BATCH {
                                let full = std::mem::replace(&mut batch, fresh(&back_rx));
                                if tx.send(Ok(full)).is_err() {
                                    return;
                                }
                            }
                        }
                        Err(e) => {
                            if !batch.is_empty() {
                                let _ = tx.send(Ok(std::mem::take(&mut batch)));
                            }
                            let _ = tx.send(Err(e));
                            return;
                        }
                    }
                }
                if !batch.is_empty() {
                    let _ = tx.send(Ok(batch));
                }
            });
            for msg in rx {
                let mut batch = msg?;
                for i in &batch {
                    f(i);
                }
                batch.clear();
                let _ = back_tx.send(batch);
            }
            Ok(())
        })
    }
}
