//! rosbag2 bags without a ROS 2 install: reading a bag directory
//! (`metadata.yaml` plus `.mcap` or `.db3` files) or a single `.mcap` file in
//! log-time order, decoding the sensor messages the node consumes, and
//! writing MCAP bags.
//!
//! Malformed input gives a [`BagError`] (the iterators yield it and go on with
//! the next file) or a counted skip; never a panic or a hang.

pub mod decode;
pub mod mcap_file;
mod mcap_parallel;
pub mod metadata;
pub mod order;
pub mod reader;
pub mod sqlite_file;
pub mod writer;

use std::path::PathBuf;
use std::sync::Arc;

pub use decode::{DecodeStats, SensorMessages};
pub use reader::{Bag, Messages, ReadAhead, ReadOptions};
pub use writer::{BagWriter, WriteOptions};

/// One serialized message as stored in a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawMessage {
    pub topic: Arc<str>,
    /// rosbag2 type name, e.g. `sensor_msgs/msg/Image` (empty if the file has no schema).
    pub type_name: Arc<str>,
    /// Serialization format, `cdr` for ROS 2.
    pub encoding: Arc<str>,
    /// When the recorder received it, ns since the epoch.
    pub log_time_ns: u64,
    /// The serialized message (CDR with its encapsulation header).
    pub data: Vec<u8>,
}

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{dir} is a directory without metadata.yaml, so not a rosbag2 bag")]
    MissingMetadata { dir: PathBuf },
    #[error("{path}: malformed metadata.yaml: {source}")]
    BadMetadata {
        path: PathBuf,
        #[source]
        source: serde_yaml::Error,
    },
    #[error("{path}: listed in metadata.yaml but missing")]
    MissingStorageFile { path: PathBuf },
    #[error("{dir}: metadata.yaml lists no storage files")]
    NoStorageFiles { dir: PathBuf },
    #[error("unsupported storage `{storage}` (this reader knows mcap and sqlite3)")]
    UnsupportedStorage { storage: String },
    #[error("{path}: neither an MCAP file, a .db3 file nor a bag directory")]
    UnknownFormat { path: PathBuf },
    #[error("unsupported bag compression mode `{mode}` format `{format}` (supported: none, per-message zstd)")]
    UnsupportedCompression { mode: String, format: String },
    #[error("{path}: MCAP: {source}")]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("{path}: MCAP reader failed on corrupt data: {reason}")]
    McapReaderPanic { path: PathBuf, reason: String },
    #[error("{path}: sqlite3: {source}")]
    Sqlite {
        path: PathBuf,
        #[source]
        source: rusqlite::Error,
    },
    #[error("{path}: message on `{topic}` at {log_time_ns} ns does not decompress: {reason}")]
    BadMessageCompression { path: PathBuf, topic: String, log_time_ns: u64, reason: String },
    #[error("cannot encode a {type_name} for the bag: {source}")]
    Encode {
        type_name: &'static str,
        #[source]
        source: crate::wire::CdrError,
    },
    #[error("{path}: the writer was already finished")]
    WriterFinished { path: PathBuf },
    #[error("{path}: the chunk index promised {expected} messages, the chunks hold {got}")]
    IndexMismatch { path: PathBuf, expected: u64, got: u64 },
}
