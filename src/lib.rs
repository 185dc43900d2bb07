//! vat-cmr: visual-audio-tactile cross-modal retrieval (VAT-CMR) for robots.
//!
//! The library holds everything that is not ROS: the synthetic dataset
//! generator (`dataset`), the ROS 2 wire formats (`wire`) and rosbag2
//! reading and writing (`bag`). The binary (`src/main.rs`) turns its errors into
//! exit codes in one place.

pub mod bag;
pub mod dataset;
pub mod wire;
