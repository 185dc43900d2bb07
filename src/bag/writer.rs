//! Writing a rosbag2 bag in MCAP storage: one `<name>_0.mcap` file (ros2
//! profile, `ros2msg` schemas with their full definitions, CDR messages,
//! chunked with indexes and CRCs) plus a `metadata.yaml`, which
//! `ros2 bag info`, rosbags and Foxglove open.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;

use super::metadata::{self, BagInfo, FileInfo, Nanoseconds, NanosecondsSinceEpoch, TopicMetadata, TopicWithCount};
use super::BagError;
use crate::wire::{cdr, definitions, WireMessage};

/// The rosbag2 metadata version written: 5 is read by Humble and every later distro.
const METADATA_VERSION: u32 = 5;

/// The QoS a recorder offers (reliable, volatile, keep last), in rosbag2's
/// YAML string form, so `ros2 bag play` can replay with it.
pub const RELIABLE_QOS_YAML: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false";

/// Writing options; `Default` is zstd chunks of 1 MiB.
#[derive(Debug, Clone, Copy)]
pub struct WriteOptions {
    pub compression: Option<mcap::Compression>,
    pub chunk_size_bytes: u64,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions { compression: Some(mcap::Compression::Zstd), chunk_size_bytes: 1 << 20 }
    }
}

impl WriteOptions {
    pub fn with_compression(mut self, compression: Option<mcap::Compression>) -> Self {
        self.compression = compression;
        self
    }
    pub fn with_chunk_size_bytes(mut self, bytes: u64) -> Self {
        self.chunk_size_bytes = bytes;
        self
    }
}

struct Topic {
    channel_id: u16,
    type_name: String,
    count: u64,
}

/// Writes a new bag directory. Call [`BagWriter::finish`] to complete it.
pub struct BagWriter {
    dir: PathBuf,
    file_name: String,
    mcap: Option<mcap::Writer<BufWriter<File>>>,
    topics: BTreeMap<String, Topic>,
    start_ns: u64,
    end_ns: u64,
    count: u64,
    scratch: Vec<u8>,
}

impl BagWriter {
    /// Creates `dir` (which must not exist) and its MCAP file.
    pub fn create(dir: &Path, options: WriteOptions) -> Result<Self, BagError> {
        let io = |path: &Path, source| BagError::Io { path: path.to_path_buf(), source };
        std::fs::create_dir(dir).map_err(|e| io(dir, e))?;
        let name = dir.file_name().and_then(|n| n.to_str()).filter(|n| !n.is_empty()).unwrap_or("bag");
        let file_name = format!("{name}_0.mcap");
        let path = dir.join(&file_name);
        let file = File::create(&path).map_err(|e| io(&path, e))?;
        let mcap = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("vat-cmr/", env!("CARGO_PKG_VERSION")))
            .compression(options.compression)
            .chunk_size(Some(options.chunk_size_bytes))
            .create(BufWriter::new(file))
            .map_err(|source| BagError::Mcap { path, source })?;
        Ok(BagWriter {
            dir: dir.to_path_buf(),
            file_name,
            mcap: Some(mcap),
            topics: BTreeMap::new(),
            start_ns: u64::MAX,
            end_ns: 0,
            count: 0,
            scratch: Vec::new(),
        })
    }

    fn mcap_error(&self, source: mcap::McapError) -> BagError {
        BagError::Mcap { path: self.dir.join(&self.file_name), source }
    }

    /// Declares `topic` of a type with a known definition (see [`definitions::full_definition`]);
    /// other types get an empty schema (readers then need the type from elsewhere).
    pub fn add_topic(&mut self, topic: &str, type_name: &str) -> Result<(), BagError> {
        if self.topics.contains_key(topic) {
            return Ok(());
        }
        let definition = definitions::full_definition(type_name).unwrap_or_default();
        let mcap = self.mcap.as_mut().ok_or_else(|| BagError::WriterFinished { path: self.dir.clone() })?;
        let schema_id = mcap.add_schema(type_name, "ros2msg", definition.as_bytes());
        let channel_id = schema_id.and_then(|schema_id| {
            let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), RELIABLE_QOS_YAML.to_string())]);
            mcap.add_channel(schema_id, topic, "cdr", &metadata)
        });
        let channel_id = channel_id.map_err(|e| self.mcap_error(e))?;
        self.topics.insert(topic.to_string(), Topic { channel_id, type_name: type_name.to_string(), count: 0 });
        Ok(())
    }

    /// Serializes `msg` and writes it on `topic` (declared on first use).
    pub fn write<T: WireMessage>(&mut self, topic: &str, log_time_ns: u64, msg: &T) -> Result<(), BagError> {
        let mut bytes = std::mem::take(&mut self.scratch);
        bytes.clear();
        cdr::encode_into(msg, &mut bytes).map_err(|source| BagError::Encode { type_name: T::TYPE_NAME, source })?;
        let written = self.write_cdr(topic, T::TYPE_NAME, log_time_ns, &bytes);
        self.scratch = bytes;
        written
    }

    /// Writes already serialized CDR bytes on `topic` of `type_name`.
    pub fn write_cdr(&mut self, topic: &str, type_name: &str, log_time_ns: u64, cdr: &[u8]) -> Result<(), BagError> {
        self.add_topic(topic, type_name)?;
        let topic_state = self.topics.get_mut(topic).expect("added above");
        let header = MessageHeader {
            channel_id: topic_state.channel_id,
            sequence: topic_state.count as u32,
            log_time: log_time_ns,
            publish_time: log_time_ns,
        };
        topic_state.count += 1;
        let mcap = self.mcap.as_mut().ok_or_else(|| BagError::WriterFinished { path: self.dir.clone() })?;
        if let Err(e) = mcap.write_to_known_channel(&header, cdr) {
            return Err(self.mcap_error(e));
        }
        self.start_ns = self.start_ns.min(log_time_ns);
        self.end_ns = self.end_ns.max(log_time_ns);
        self.count += 1;
        Ok(())
    }

    /// Completes the MCAP file (summary, indexes) and writes `metadata.yaml`.
    pub fn finish(mut self) -> Result<BagInfo, BagError> {
        let mut mcap = self.mcap.take().ok_or_else(|| BagError::WriterFinished { path: self.dir.clone() })?;
        mcap.finish().map_err(|e| self.mcap_error(e))?;
        drop(mcap);
        let start_ns = if self.count == 0 { 0 } else { self.start_ns };
        let duration = Nanoseconds { nanoseconds: self.end_ns.saturating_sub(start_ns) };
        let starting_time = NanosecondsSinceEpoch { nanoseconds_since_epoch: start_ns };
        let info = BagInfo {
            version: METADATA_VERSION,
            storage_identifier: "mcap".into(),
            relative_file_paths: vec![self.file_name.clone()],
            duration,
            starting_time,
            message_count: self.count,
            topics_with_message_count: self
                .topics
                .iter()
                .map(|(name, topic)| TopicWithCount {
                    topic_metadata: TopicMetadata {
                        name: name.clone(),
                        type_name: topic.type_name.clone(),
                        serialization_format: "cdr".into(),
                        offered_qos_profiles: serde_yaml::Value::String(RELIABLE_QOS_YAML.into()),
                        type_description_hash: None,
                    },
                    message_count: topic.count,
                })
                .collect(),
            compression_format: String::new(),
            compression_mode: String::new(),
            files: vec![FileInfo { path: self.file_name.clone(), starting_time, duration, message_count: self.count }],
            custom_data: None,
            ros_distro: None,
        };
        metadata::write(&self.dir, &info)?;
        Ok(info)
    }
}
