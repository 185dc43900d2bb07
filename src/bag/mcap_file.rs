//! Messages of one MCAP file in file order, streamed with the `mcap` crate's
//! linear reader (zstd and lz4 chunks), validating chunk and data CRCs where
//! the writer stored them. A truncated file yields its intact messages, then
//! an error.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::sans_io::LinearReaderOptions;

use super::{BagError, RawMessage};

/// (topic, type name, encoding) of a channel, shared by its messages.
type ChannelNames = (Arc<str>, Arc<str>, Arc<str>);

pub struct McapMessages<R = BufReader<File>> {
    path: PathBuf,
    reader: mcap::io::MessageReader<R>,
    channels: HashMap<u16, ChannelNames>,
    failed: bool,
}

impl McapMessages {
    /// Opens `path`; `record_length_limit` bounds what a corrupt length field can make it allocate.
    pub fn open(path: &Path, record_length_limit: usize) -> Result<Self, BagError> {
        let file = File::open(path).map_err(|source| BagError::Io { path: path.to_path_buf(), source })?;
        Ok(Self::from_reader(path, BufReader::with_capacity(1 << 16, file), record_length_limit))
    }
}

impl<R: Read> McapMessages<R> {
    /// Reads MCAP from any byte source; `path` only names it in errors.
    pub fn from_reader(path: &Path, source: R, record_length_limit: usize) -> Self {
        let options = LinearReaderOptions::default()
            .with_prevalidate_chunk_crcs(true)
            .with_validate_data_section_crc(true)
            .with_validate_summary_section_crc(true)
            .with_record_length_limit(record_length_limit);
        McapMessages {
            path: path.to_path_buf(),
            reader: mcap::io::MessageReader::new_with_options(source, options),
            channels: HashMap::new(),
            failed: false,
        }
    }
}

impl<R: Read> Iterator for McapMessages<R> {
    type Item = Result<RawMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        // mcap 0.26 can panic on some corrupt chunks (an integer underflow when a record
        // overruns its uncompressed chunk, found by cargo fuzz); the reader is not used
        // again after a panic, so catching it keeps "bad input is an error" true.
        let next = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.reader.next()));
        let next = match next {
            Ok(next) => next,
            Err(panic) => {
                self.failed = true;
                let reason = panic
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| panic.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown".into());
                return Some(Err(BagError::McapReaderPanic { path: self.path.clone(), reason }));
            }
        };
        match next? {
            Ok(message) => {
                let channel = &message.channel;
                let (topic, type_name, encoding) = self
                    .channels
                    .entry(channel.id)
                    .or_insert_with(|| {
                        let type_name = channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
                        (channel.topic.as_str().into(), type_name.into(), channel.message_encoding.as_str().into())
                    })
                    .clone();
                Some(Ok(RawMessage {
                    topic,
                    type_name,
                    encoding,
                    log_time_ns: message.log_time,
                    data: message.data.into_owned(),
                }))
            }
            Err(source) => {
                self.failed = true;
                Some(Err(BagError::Mcap { path: self.path.clone(), source }))
            }
        }
    }
}
