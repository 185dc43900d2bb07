//! vat-cmr: visual-audio-tactile cross-modal retrieval (VAT-CMR) for robots.
//!
//! The library holds everything that is not ROS: the synthetic dataset
//! generator (`dataset`). The binary (`src/main.rs`) turns its errors into
//! exit codes in one place.

pub mod dataset;
