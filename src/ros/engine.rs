//! The seam between the node and a retrieval engine: modality and
//! configuration names, the decoded query inputs, and the `Engine` trait the
//! DDS layer calls (implemented by `core_engine`). No DDS here.

use super::sample::{AudioSamples, RgbFrame};

/// One sensing modality, in the canonical order vision, touch, audio.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Modality {
    Vision,
    Touch,
    Audio,
}

impl Modality {
    pub const ALL: [Modality; 3] = [Modality::Vision, Modality::Touch, Modality::Audio];

    pub fn name(self) -> &'static str {
        match self {
            Modality::Vision => "vision",
            Modality::Touch => "touch",
            Modality::Audio => "audio",
        }
    }

    pub fn parse(s: &str) -> Result<Modality, EngineError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "vision" | "visual" => Ok(Modality::Vision),
            "touch" | "tactile" => Ok(Modality::Touch),
            "audio" => Ok(Modality::Audio),
            other => Err(EngineError::UnknownModality(other.to_string())),
        }
    }
}

/// One side of a configuration: one modality or a pair, kept sorted (canonical).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Side(Vec<Modality>);

impl Side {
    /// Parses `audio`, `touch+vision`, `tactile+visual`, ... into canonical order.
    pub fn parse(s: &str) -> Result<Side, EngineError> {
        if s.trim().is_empty() {
            return Err(EngineError::BadConfiguration(format!("empty modality list `{s}`")));
        }
        let mut ms = s.split('+').map(Modality::parse).collect::<Result<Vec<_>, _>>()?;
        ms.sort();
        ms.dedup();
        if ms.len() != s.split('+').count() || ms.len() > 2 {
            return Err(EngineError::BadConfiguration(format!("`{s}` must be one modality or a pair of two different ones")));
        }
        Ok(Side(ms))
    }

    pub fn modalities(&self) -> &[Modality] {
        &self.0
    }

    pub fn contains(&self, m: Modality) -> bool {
        self.0.contains(&m)
    }

    pub fn name(&self) -> String {
        self.0.iter().map(|m| m.name()).collect::<Vec<_>>().join("+")
    }
}

/// A retrieval configuration `query->retrieval` with disjoint sides.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct QueryConfig {
    pub query: Side,
    pub retrieval: Side,
}

impl QueryConfig {
    pub fn new(query: &str, retrieval: &str) -> Result<QueryConfig, EngineError> {
        let query = Side::parse(query)?;
        let retrieval = Side::parse(retrieval)?;
        if query.0.iter().any(|m| retrieval.contains(*m)) {
            return Err(EngineError::BadConfiguration(format!(
                "query `{}` and retrieval `{}` share a modality",
                query.name(),
                retrieval.name()
            )));
        }
        Ok(QueryConfig { query, retrieval })
    }

    /// Parses `query->retrieval`.
    pub fn parse(s: &str) -> Result<QueryConfig, EngineError> {
        let (q, r) = s.split_once("->").ok_or_else(|| EngineError::BadConfiguration(format!("`{s}` is not `query->retrieval`")))?;
        QueryConfig::new(q, r)
    }

    pub fn name(&self) -> String {
        format!("{}->{}", self.query.name(), self.retrieval.name())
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
        let c = QueryConfig::new("tactile", "audio+visual").unwrap();
        assert_eq!(c.name(), "touch->vision+audio");
        assert_eq!(QueryConfig::parse("audio->touch+vision").unwrap().name(), "audio->vision+touch");
        assert!(matches!(QueryConfig::new("smell", "vision"), Err(EngineError::UnknownModality(_))));
        assert!(matches!(QueryConfig::new("vision", "vision+touch"), Err(EngineError::BadConfiguration(_))));
        assert!(matches!(QueryConfig::new("vision+vision", "touch"), Err(EngineError::BadConfiguration(_))));
        assert!(matches!(QueryConfig::new("", "touch"), Err(EngineError::BadConfiguration(_))));
        assert!(QueryConfig::parse("vision touch").is_err());
    }
}
