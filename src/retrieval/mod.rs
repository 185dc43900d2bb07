//! Cross-modal retrieval without ROS: configuration names (`config`), exact
//! Euclidean search over an embedding matrix (`search`), and the query
//! pipeline from preprocessed sensor tensors to ranked gallery entries
//! (`pipeline`).

pub mod config;
pub mod pipeline;
pub mod search;

pub use config::{Configuration, Modality, Side};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RetrievalError {
    #[error("unknown modality {0:?} (vision, touch, audio; aliases visual, tactile)")]
    UnknownModality(String),
    #[error("modality {0} appears twice in one side")]
    RepeatedModality(String),
    #[error("a side has one or two modalities, not {0}")]
    SideSize(usize),
    #[error("configuration {0:?} has no `->` between query and retrieval")]
    NoArrow(String),
    #[error("modality {0} is on both the query and the retrieval side")]
    Overlap(String),
    #[error("query has {got} values, the gallery holds {expected}-dimensional embeddings")]
    Dimension { expected: usize, got: usize },
    #[error("query batch has {got} values, not a multiple of the dimension {dim}")]
    BatchShape { dim: usize, got: usize },
    #[error("embedding has a NaN or infinite value")]
    NonFinite,
}
