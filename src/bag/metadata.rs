//! rosbag2 `metadata.yaml`: the parts a reader needs (storage plugin, file
//! list, per-message compression) and writing one that `ros2 bag info`,
//! rosbags and Foxglove accept.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::BagError;

/// The document root: `rosbag2_bagfile_information: {...}`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MetadataFile {
    pub rosbag2_bagfile_information: BagInfo,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct BagInfo {
    pub version: u32,
    /// `mcap` or `sqlite3`.
    pub storage_identifier: String,
    #[serde(default)]
    pub relative_file_paths: Vec<String>,
    #[serde(default)]
    pub duration: Nanoseconds,
    #[serde(default)]
    pub starting_time: NanosecondsSinceEpoch,
    #[serde(default)]
    pub message_count: u64,
    #[serde(default)]
    pub topics_with_message_count: Vec<TopicWithCount>,
    /// `zstd` or empty.
    #[serde(default)]
    pub compression_format: String,
    /// ``, `FILE` or `MESSAGE` (any case).
    #[serde(default)]
    pub compression_mode: String,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub files: Vec<FileInfo>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub custom_data: Option<serde_yaml::Mapping>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ros_distro: Option<String>,
}

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct NanosecondsSinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TopicWithCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    /// A YAML string (rosbag2 < Jazzy) or a list (Jazzy and later); kept as written.
    #[serde(default)]
    pub offered_qos_profiles: serde_yaml::Value,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub type_description_hash: Option<String>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FileInfo {
    pub path: String,
    pub starting_time: NanosecondsSinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

/// How the messages of a bag are compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    None,
    /// Each message's bytes are one zstd frame.
    MessageZstd,
}

impl BagInfo {
    /// The per-message compression, or an error for modes this reader cannot read.
    pub fn compression(&self) -> Result<Compression, BagError> {
        let mode = self.compression_mode.to_ascii_lowercase();
        match (mode.as_str(), self.compression_format.as_str()) {
            ("" | "none", _) => Ok(Compression::None),
            ("message", "zstd") => Ok(Compression::MessageZstd),
            _ => Err(BagError::UnsupportedCompression {
                mode: self.compression_mode.clone(),
                format: self.compression_format.clone(),
            }),
        }
    }
}

/// Reads and parses `dir/metadata.yaml`.
pub fn read(dir: &Path) -> Result<BagInfo, BagError> {
    let path = dir.join("metadata.yaml");
    let text = std::fs::read_to_string(&path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            BagError::MissingMetadata { dir: dir.to_path_buf() }
        } else {
            BagError::Io { path: path.clone(), source }
        }
    })?;
    let file: MetadataFile =
        serde_yaml::from_str(&text).map_err(|source| BagError::BadMetadata { path, source })?;
    Ok(file.rosbag2_bagfile_information)
}

/// Writes `dir/metadata.yaml`.
pub fn write(dir: &Path, info: &BagInfo) -> Result<(), BagError> {
    let path = dir.join("metadata.yaml");
    let file = MetadataFile { rosbag2_bagfile_information: info.clone() };
    let text = serde_yaml::to_string(&file).map_err(|source| BagError::BadMetadata { path: path.clone(), source })?;
    std::fs::write(&path, text).map_err(|source| BagError::Io { path, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_jazzy_style_metadata_file() {
        let text = r#"
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 5
  starting_time:
    nanoseconds_since_epoch: 7
  message_count: 2
  topics_with_message_count:
    - topic_metadata:
        name: /audio
        type: audio_common_msgs/msg/AudioData
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
        type_description_hash: RIHS01_00
      message_count: 2
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - b_0.mcap
  files:
    - path: b_0.mcap
      starting_time:
        nanoseconds_since_epoch: 7
      duration:
        nanoseconds: 5
      message_count: 2
  custom_data: ~
  ros_distro: jazzy
"#;
        let info = serde_yaml::from_str::<MetadataFile>(text).unwrap().rosbag2_bagfile_information;
        assert_eq!(info.relative_file_paths, ["b_0.mcap"]);
        assert_eq!(info.topics_with_message_count[0].topic_metadata.type_name, "audio_common_msgs/msg/AudioData");
        assert_eq!(info.compression().unwrap(), Compression::None);
        let file = BagInfo { compression_mode: "FILE".into(), compression_format: "zstd".into(), ..info };
        assert!(matches!(file.compression(), Err(BagError::UnsupportedCompression { .. })));
    }
}
