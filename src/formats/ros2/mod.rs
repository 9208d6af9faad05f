//! ROS 2 bags in: rosbag2 MCAP, sqlite3 storage and rosbag2 directories.
#![allow(missing_docs, dead_code)]
use std::path::Path;

use crate::recording::{Event, Item};

pub struct TopicInfo {
    pub name: String,
    pub type_name: String,
    pub count: Option<u64>,
}

#[derive(Debug, thiserror::Error)]
#[error("ROS 2 bags are not readable in this build")]
pub struct BagError;

#[derive(Debug, thiserror::Error)]
#[error("ROS 2 bags are not readable in this build")]
pub struct CdrError;

pub struct Ros2Bag {
    topics: Vec<TopicInfo>,
}

impl Ros2Bag {
    pub fn open(_path: &Path) -> Result<Ros2Bag, BagError> {
        Err(BagError)
    }
    pub fn topics(&self) -> &[TopicInfo] {
        &self.topics
    }
    pub fn messages(
        &self,
        _master: &str,
        _joints: Option<&str>,
    ) -> Result<Box<dyn Iterator<Item = Result<Item, BagError>> + '_>, BagError> {
        Err(BagError)
    }
}

pub fn decode_cdr(_type_name: &str, _data: &[u8]) -> Result<Option<Event>, CdrError> {
    Err(CdrError)
}

pub fn is_ros2_mcap(_path: &Path) -> Result<bool, BagError> {
    Ok(false)
}
