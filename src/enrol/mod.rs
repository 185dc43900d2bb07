//! Galleries from the producers of samples, above the gallery that stores
//! them: built from a dataset split on disk or rendered by the generator
//! (`build`), and the default gallery the node serves out of the box
//! (`default`). The gallery itself imports neither the generator nor the
//! split reader.

pub mod build;
pub mod default;

use crate::codec::CodecError;
use crate::dataset::split::SplitError;
use crate::gallery::GalleryError;

#[derive(Debug, thiserror::Error)]
pub enum EnrolError {
    #[error(transparent)]
    Gallery(#[from] GalleryError),
    #[error(transparent)]
    Split(#[from] SplitError),
    #[error("rendering a synthetic sample: {0}")]
    Sample(#[source] CodecError),
    #[error("the world's objects: {0}")]
    World(String),
}
