//! The ROS 2 node and its tools: the only module that imports ros2-client
//! (in `qos`, `topics`, `node` and `peer`). Parameters, sample decoding,
//! latest-sample slots, onset detection, request handling and the engines are
//! plain Rust beside them. The engine is the retrieval core (`core_engine`).

pub mod bag_play;
pub mod core_engine;
pub mod engine;
pub mod netns;
pub mod node;
pub mod onset;
pub mod params;
pub mod peer;
pub mod qos;
pub mod sample;
pub mod services;
pub mod simulate;
pub mod slots;
pub mod topics;

pub use engine::{Engine, EngineError, Modality, QueryConfig, QueryInputs, RetrievalOutput};
pub use node::{run, NodeError};
pub use params::{NodeParams, RosArgs};
