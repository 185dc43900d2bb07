//! Wire formats: serde mirrors of the ROS 2 messages the node reads and
//! writes, their field tables, their interface text, and CDR. No ROS library
//! is imported here; the node and the bag tools both sit on this module.

pub mod audio_common;
pub mod cdr;
pub mod definitions;
pub mod diagnostic;
pub mod msg_def;
pub mod ros_std;
pub mod schema;
pub mod sensor;
pub mod vat_cmr_msgs;

pub use audio_common::{AudioData, AudioDataStamped, AudioInfo};
pub use cdr::CdrError;
pub use diagnostic::{DiagnosticArray, DiagnosticStatus, KeyValue};
pub use ros_std::{Clock, CompressedImage, Header, Image, Time};
pub use schema::{Byte, Field, WireField, WireMessage};
pub use sensor::SensorMessage;
pub use vat_cmr_msgs::{
    AudioClip, EnrollRequest, EnrollResponse, GalleryListRequest, GalleryListResponse,
    GalleryRemoveRequest, GalleryRemoveResponse, Match, RetrievalResult, RetrieveRequest,
    RetrieveResponse,
};
