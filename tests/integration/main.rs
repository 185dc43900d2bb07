//! The integration tests, one binary (as ripgrep keeps them): each module
//! tests one area through the public library or the `vat-cmr` binary
//! (started by `util::vat_cmr`), against independent implementations where
//! there are any (Python rosbags, mcap, onnxruntime). The DDS tests are
//! apart (`tests/dds.rs`): they need their own harness and network namespace.

mod util;

mod bag_eval;
mod bag_reader;
mod bag_writer;
mod colcon;
mod dataset;
mod eval_parity;
mod fleet;
mod fleet_tls;
mod fuzz;
mod retrieval;
mod tract_parity;
mod wire;
