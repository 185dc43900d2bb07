//! vat-cmr: visual-audio-tactile cross-modal retrieval (VAT-CMR) for robots.
//!
//! The library holds everything that is not ROS: the synthetic dataset
//! generator (`dataset`), model bundles run through tract (`bundle`), sensor
//! preprocessing (`preprocess`), configurations, search and the query
//! pipeline (`retrieval`), the stored gallery (`gallery`), dataset splits as
//! the gallery and evaluation read them (`split`), the evaluation protocol
//! (`eval`), the ROS 2 wire formats (`wire`) and rosbag2 reading and writing
//! (`bag`), offline replay of bags through the pipeline (`replay`), and the ROS 2 node (`ros`), the only module that talks DDS. The binary (`src/main.rs`) turns
//! its errors into exit codes in one place.

pub mod bag;
pub mod bundle;
pub mod dataset;
pub mod eval;
pub mod gallery;
pub mod preprocess;
pub mod replay;
pub mod retrieval;
pub mod ros;
pub mod split;
pub mod wire;
