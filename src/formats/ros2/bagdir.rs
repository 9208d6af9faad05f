//! rosbag2 directories: `metadata.yaml` (`rosbag2_bagfile_information`) and the storage
//! files it lists.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::{BagError, TopicInfo};

/// What `metadata.yaml` says that the reader needs.
#[derive(Debug)]
pub(crate) struct BagDir {
    /// `mcap` or `sqlite3`.
    pub storage: Storage,
    /// The storage files, in the listed order, resolved against the directory.
    pub files: Vec<PathBuf>,
    /// `topics_with_message_count`.
    pub topics: Vec<TopicInfo>,
}

/// A storage plugin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Storage {
    Mcap,
    Sqlite3,
}

#[derive(Deserialize)]
struct Metadata {
    rosbag2_bagfile_information: Info,
}

#[derive(Deserialize)]
struct Info {
    storage_identifier: String,
    relative_file_paths: Vec<String>,
    #[serde(default)]
    topics_with_message_count: Vec<TopicCount>,
    #[serde(default)]
    compression_format: Option<String>,
    #[serde(default)]
    compression_mode: Option<String>,
}

#[derive(Deserialize)]
struct TopicCount {
    topic_metadata: TopicMeta,
    #[serde(default)]
    message_count: Option<u64>,
}

#[derive(Deserialize)]
struct TopicMeta {
    name: String,
    #[serde(rename = "type")]
    type_name: String,
}

/// Reads `dir/metadata.yaml` and checks that every listed file exists.
pub(crate) fn read(dir: &Path) -> Result<BagDir, BagError> {
    let meta_path = dir.join("metadata.yaml");
    let text = match std::fs::read_to_string(&meta_path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(BagError::NotABag {
                path: dir.to_owned(),
                detail: "a directory without metadata.yaml (not a rosbag2 bag)".into(),
            });
        }
        Err(e) => return Err(BagError::io(&meta_path, "reading", e)),
    };
    let bad = |detail: String| BagError::Metadata {
        path: meta_path.clone(),
        detail,
    };
    let meta: Metadata = serde_yaml_ng::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let info = meta.rosbag2_bagfile_information;
    let storage = match info.storage_identifier.as_str() {
        "mcap" => Storage::Mcap,
        "sqlite3" => Storage::Sqlite3,
        other => {
            return Err(BagError::Unsupported {
                path: meta_path.clone(),
                detail: format!("storage_identifier `{other}` (expected `mcap` or `sqlite3`)"),
            });
        }
    };
    let mode = info.compression_mode.unwrap_or_default();
    if !(mode.is_empty() || mode.eq_ignore_ascii_case("none")) {
        return Err(BagError::Unsupported {
            path: meta_path.clone(),
            detail: format!(
                "compression_mode `{mode}` ({}): decompress the bag first \
                 (`ros2 bag convert`)",
                info.compression_format.unwrap_or_default()
            ),
        });
    }
    if info.relative_file_paths.is_empty() {
        return Err(bad("relative_file_paths lists no files".into()));
    }
    let mut files = Vec::with_capacity(info.relative_file_paths.len());
    for rel in &info.relative_file_paths {
        files.push(resolve(dir, rel).ok_or_else(|| BagError::MissingFile {
            path: dir.join(rel),
            metadata: meta_path.clone(),
        })?);
    }
    let topics = info
        .topics_with_message_count
        .into_iter()
        .map(|t| TopicInfo {
            name: t.topic_metadata.name,
            type_name: t.topic_metadata.type_name,
            count: t.message_count,
        })
        .collect();
    Ok(BagDir {
        storage,
        files,
        topics,
    })
}

/// A listed file: relative to the bag directory, or, as early rosbag2 versions wrote
/// them, relative to its parent (`<bag name>/<bag name>_0.db3`).
fn resolve(dir: &Path, rel: &str) -> Option<PathBuf> {
    let direct = dir.join(rel);
    if direct.is_file() {
        return Some(direct);
    }
    let via_parent = dir.parent()?.join(rel);
    let under_dir = via_parent
        .parent()
        .zip(dir.file_name())
        .is_some_and(|(p, name)| p.file_name() == Some(name));
    (under_dir && via_parent.is_file()).then_some(via_parent)
}
