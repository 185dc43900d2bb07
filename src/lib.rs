//! vat-cmr: visual-audio-tactile cross-modal retrieval (VAT-CMR) for robots.
//!
//! The library holds everything that is not ROS: the synthetic dataset
//! generator (`dataset`), model bundles run through tract (`bundle`), sensor
//! preprocessing (`preprocess`), configurations, search and the query
//! pipeline (`retrieval`), the stored gallery (`gallery`), dataset splits as
//! the gallery and evaluation read them (`split`) and the evaluation
//! protocol (`eval`). The binary (`src/main.rs`) turns its errors into exit
//! codes in one place.

pub mod bundle;
pub mod dataset;
pub mod eval;
pub mod gallery;
pub mod preprocess;
pub mod retrieval;
pub mod split;
