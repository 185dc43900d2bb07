//! vat-cmr: visual-audio-tactile cross-modal retrieval (VAT-CMR) for robots.
//!
//! The library holds everything that is not ROS: the synthetic dataset
//! generator (`dataset`) and the ROS 2 wire formats (`wire`).
//! reading and writing (`bag`). The binary (`src/main.rs`) turns its errors into
//! exit codes in one place.

pub mod dataset;
pub mod wire;
