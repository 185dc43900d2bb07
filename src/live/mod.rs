//! Live retrieval without DDS: what the node does between receiving sensor
//! messages and answering with results, as plain Rust that the ROS 2 node
//! (`ros`) and offline replay (`replay`) both drive.
//!
//! - `clock`: the node's clock (system time, or `/clock` with `use_sim_time`);
//! - `sample`: sensor messages -> decoded samples (one decoder per format);
//! - `slots`: the latest sample of each modality and a ring of recent audio;
//! - `topics`: the node's endpoint names;
//! - `session`: the one driver of slots and triggers (node and replay);
//! - `triggers`: which messages trigger which retrievals;
//! - `engine`: the retrieval engine (bundles + gallery) and its errors;
//! - `stats`: latencies per stage, messages dropped per topic and reason, onsets;
//! - `diagnostics`: the node's /diagnostics statuses from those statistics;
//! - `panel`: the rendered query-and-matches image of ~/retrieval/image;
//! - `services`: /retrieve, /enroll, /gallery/list and /gallery/remove handling;
//! - `params`: the node's parameters and the ROS 2 argument conventions;
//! - `truth`: ground truth of a recording (which object was shown when).
//!
//! Like image_pipeline's processors, nothing here knows about the node.

pub mod clock;
pub mod diagnostics;
pub mod engine;
pub mod panel;
pub mod params;
pub mod sample;
pub mod services;
pub mod slots;
pub mod stats;
pub mod topics;
pub mod session;
pub mod triggers;
pub mod truth;

pub use engine::{Engine, EngineError, LoadError, Modality, Configuration, SensorData, RequestError, RetrievalOutput, StoreError};
pub use params::{NodeParams, RosArgs};
