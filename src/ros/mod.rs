//! The ROS 2 side: the only module that imports ros2-client and rustdds. It
//! adapts DDS messages to the live layer (`crate::live`) and back: node
//! wiring (`node`), a client/publisher peer (`peer`), the DDS domain of
//! `ROS_DOMAIN_ID` (`domain`), named QoS profiles (`qos`), endpoint names
//! and types (`topics`), the log bridge to `/rosout` (`rosout`), `bag play`
//! (`bag_play`), the
//! simulated sensors' publishers (`simulate`) and the private network
//! namespace the tests and the demo run in (`netns`).

pub mod bag_play;
pub mod domain;
pub mod netns;
pub mod node;
pub mod peer;
pub mod qos;
pub mod rosout;
pub mod simulate;
pub mod topics;

pub use node::{run, NodeError};
