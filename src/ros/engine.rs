//! The seam between the node and a retrieval engine: configurations as users
//! spell them (the core's `retrieval::config` types), the decoded query
//! inputs, and the `Engine` trait the DDS layer calls (implemented by
//! `core_engine`). No DDS here.

use super::sample::{AudioSamples, RgbFrame};

pub use crate::retrieval::config::{Configuration as QueryConfig, Modality, Side};
use crate::retrieval::RetrievalError;

/// A configuration from its query and retrieval sides as users spell them
/// (`tactile`, `audio+visual`, any pair order).
pub fn parse_config(query: &str, retrieval: &str) -> Result<QueryConfig, EngineError> {
    Ok(QueryConfig::new(query.parse()?, retrieval.parse()?)?)
}

/// A configuration from its `query->retrieval` name.
pub fn parse_config_name(name: &str) -> Result<QueryConfig, EngineError> {
    Ok(name.parse::<QueryConfig>()?)
}

impl From<RetrievalError> for EngineError {
    fn from(e: RetrievalError) -> Self {
        match e {
            RetrievalError::UnknownModality(m) => EngineError::UnknownModality(m),
            other => EngineError::BadConfiguration(other.to_string()),
        }
    }
}

/// Decoded samples of any modalities (query inputs or an enrolment).
#[derive(Clone, Debug, Default)]
pub struct QueryInputs {
    pub vision: Option<RgbFrame>,
    pub touch: Option<RgbFrame>,
    /// Mono audio, starting at the impact onset.
    pub audio: Option<AudioSamples>,
}

impl QueryInputs {
    pub fn has(&self, m: Modality) -> bool {
        match m {
            Modality::Vision => self.vision.is_some(),
            Modality::Touch => self.touch.is_some(),
            Modality::Audio => self.audio.is_some(),
        }
    }
}

/// One retrieved gallery entry, with its stored samples when they were asked for.
#[derive(Clone, Debug)]
pub struct RetrievedMatch {
    pub object_id: String,
    pub gallery_id: u32,
    pub distance: f32,
    pub samples: QueryInputs,
}

#[derive(Clone, Debug)]
pub struct RetrievalOutput {
    pub config: QueryConfig,
    /// Nearest first.
    pub matches: Vec<RetrievedMatch>,
    pub inference_ms: f32,
}

#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error("unknown modality `{0}` (expected vision, touch or audio; aliases visual, tactile)")]
    UnknownModality(String),
    #[error("bad configuration: {0}")]
    BadConfiguration(String),
    #[error("configuration {0} is not served by the loaded models")]
    Unsupported(String),
    #[error("no {0} sample: none in the request and no recent one on its topic")]
    MissingInput(&'static str),
    #[error("k = {k} is larger than the gallery ({gallery} entries)")]
    KTooLarge { k: usize, gallery: usize },
    #[error("the gallery is empty")]
    EmptyGallery,
    #[error("bad object id `{0}`: use 1..64 characters [A-Za-z0-9_-]")]
    BadObjectId(String),
    #[error("{0}")]
    Input(String),
    #[error("engine failure: {0}")]
    Internal(String),
}

/// What the node needs from a retrieval engine. Implementations are shared
/// between the service handlers and the continuous-retrieval worker.
pub trait Engine: Send + Sync {
    /// Number of gallery entries.
    fn gallery_len(&self) -> usize;

    /// Gallery entries per object id (the relevant-item counts for MAP).
    fn object_counts(&self) -> std::collections::BTreeMap<String, usize>;

    /// Configurations the engine serves.
    fn configurations(&self) -> Vec<QueryConfig>;

    /// Ranks the gallery for `config` from the query modalities of `inputs`.
    fn retrieve(&self, inputs: &QueryInputs, config: &QueryConfig, k: usize, include_samples: bool) -> Result<RetrievalOutput, EngineError>;

    /// Adds a gallery entry (all three modalities) and persists it before returning its id.
    fn enroll(&self, object_id: &str, inputs: &QueryInputs) -> Result<u32, EngineError>;
}

/// Validates an object id for enrolment (kept printable and file-safe).
pub fn check_object_id(id: &str) -> Result<(), EngineError> {
    let ok = !id.is_empty() && id.len() <= 64 && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if ok {
        Ok(())
    } else {
        Err(EngineError::BadObjectId(id.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn configurations_are_canonical_with_aliases_in_any_order() {
        let c = parse_config("tactile", "audio+visual").unwrap();
        assert_eq!(c.name(), "touch->vision+audio");
        assert_eq!(parse_config_name("audio->touch+vision").unwrap().name(), "audio->vision+touch");
        assert!(matches!(parse_config("smell", "vision"), Err(EngineError::UnknownModality(_))));
        assert!(matches!(parse_config("vision", "vision+touch"), Err(EngineError::BadConfiguration(_))));
        assert!(matches!(parse_config("vision+vision", "touch"), Err(EngineError::BadConfiguration(_))));
        assert!(matches!(parse_config("", "touch"), Err(EngineError::UnknownModality(_))));
        assert!(parse_config_name("vision touch").is_err());
    }
}
