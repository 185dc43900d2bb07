//! vat-cmr: visual-audio-tactile cross-modal retrieval (VAT-CMR) for robots.
//!
//! Layers, bottom to top (a module imports only from layers below it; see
//! docs/architecture.md):
//!
//! - `wire` (ROS 2 message types and CDR), `modality` (modality and
//!   configuration names), `codec` (`SampleBytes` and the one PNG and WAV
//!   codec), `dataset` (the synthetic generator and the on-disk split
//!   reader), `hash`;
//! - `preprocess` (sensor data -> model input tensors) and `bag` (rosbag2);
//! - `bundle` (model bundles run through tract), `search` and `evidence`
//!   (the fused score of every pair of a query sense and an enrolled sense);
//! - `pipeline` (the query pipeline) and `gallery` (the stored gallery);
//! - `live` (the live retrieval layer: slots, triggers, engine, services,
//!   parameters; no DDS), `eval` (the evaluation protocol), `enrol`
//!   (galleries built from dataset splits and the generator, the default
//!   gallery) and `sim` (simulated sensors from the generator); the core
//!   (`search` up to `live`) never imports `dataset`;
//! - `ros` (the ROS 2 node and tools: the only module that talks DDS) and
//!   `replay` (bags through the live layer, offline).
//!
//! The binary (`src/main.rs`, `src/cli/`) turns errors into exit codes in one place.

pub mod bag;
pub mod bundle;
pub mod codec;
pub mod dataset;
pub mod enrol;
pub mod eval;
pub mod evidence;
pub mod gallery;
pub mod hash;
pub mod live;
pub mod modality;
pub mod pipeline;
pub mod preprocess;
pub mod replay;
pub mod ros;
pub mod search;
pub mod sim;
pub mod wire;
