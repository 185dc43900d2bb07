//! Decoding the bag's messages of the types the node consumes, counting
//! (per type or topic) what is skipped: unknown types, non-CDR encodings,
//! and CDR that does not match its declared type.

use std::collections::BTreeMap;

use crate::wire::SensorMessage;

use super::{BagError, RawMessage};

/// What [`SensorMessages`] decoded and skipped so far.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DecodeStats {
    pub decoded: u64,
    /// Skipped because the type is not one the node consumes, per type name.
    pub unknown_types: BTreeMap<String, u64>,
    /// Skipped because the bytes do not decode as the declared type, per topic.
    pub malformed: BTreeMap<String, u64>,
    /// The first decode error of each malformed topic, for the log.
    pub first_errors: BTreeMap<String, String>,
}

impl DecodeStats {
    pub fn skipped(&self) -> u64 {
        self.unknown_types.values().sum::<u64>() + self.malformed.values().sum::<u64>()
    }
}

/// A decoded sensor message with where it came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub topic: std::sync::Arc<str>,
    pub log_time_ns: u64,
    pub message: SensorMessage,
}

/// Adapts an iterator of raw messages into decoded sensor messages; storage
/// errors pass through.
pub struct SensorMessages<I> {
    inner: I,
    stats: DecodeStats,
}

impl<I> SensorMessages<I> {
    pub fn new(inner: I) -> Self {
        SensorMessages { inner, stats: DecodeStats::default() }
    }
    pub fn stats(&self) -> &DecodeStats {
        &self.stats
    }
    pub fn inner(&self) -> &I {
        &self.inner
    }
}

impl<I: Iterator<Item = Result<RawMessage, BagError>>> Iterator for SensorMessages<I> {
    type Item = Result<Decoded, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            let raw = match self.inner.next()? {
                Ok(raw) => raw,
                Err(e) => return Some(Err(e)),
            };
            let decoded = if &*raw.encoding == "cdr" {
                SensorMessage::decode(&raw.type_name, &raw.data)
            } else {
                Ok(None)
            };
            match decoded {
                Ok(Some(message)) => {
                    self.stats.decoded += 1;
                    return Some(Ok(Decoded { topic: raw.topic, log_time_ns: raw.log_time_ns, message }));
                }
                Ok(None) => {
                    let key = format!("{} ({})", raw.type_name, raw.encoding);
                    *self.stats.unknown_types.entry(key).or_default() += 1;
                }
                Err(e) => {
                    let topic = raw.topic.to_string();
                    *self.stats.malformed.entry(topic.clone()).or_default() += 1;
                    self.stats.first_errors.entry(topic).or_insert_with(|| e.to_string());
                }
            }
        }
    }
}
