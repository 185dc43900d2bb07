//! The DDS names and types of everything the node reads, writes and serves,
//! and the `ros2_client::Message` marker for the wire mirrors.

use ros2_client::{Message, MessageTypeName, Name, ServiceTypeName};

use crate::live::params::{split_name, RosArgs};
use crate::wire::{
    AudioClip, AudioData, AudioDataStamped, AudioInfo, Clock, CompressedImage, DiagnosticArray, EnrollRequest, EnrollResponse, GalleryListRequest,
    GalleryListResponse, GalleryRemoveRequest, GalleryRemoveResponse, Image, RetrievalResult, RetrieveRequest, RetrieveResponse,
};

impl Message for Image {}
impl Message for Clock {}
impl Message for CompressedImage {}
impl Message for AudioData {}
impl Message for AudioDataStamped {}
impl Message for AudioInfo {}
impl Message for AudioClip {}
impl Message for RetrievalResult {}
impl Message for DiagnosticArray {}
impl Message for RetrieveRequest {}
impl Message for RetrieveResponse {}
impl Message for EnrollRequest {}
impl Message for EnrollResponse {}
impl Message for GalleryListRequest {}
impl Message for GalleryListResponse {}
impl Message for GalleryRemoveRequest {}
impl Message for GalleryRemoveResponse {}

/// The endpoint names, defined in the live layer.
pub use crate::live::topics::{
    AUDIO, AUDIO_CLIP, AUDIO_INFO, AUDIO_STAMPED, CAMERA, CAMERA_COMPRESSED, DIAGNOSTICS, ENROLL, GALLERY_LIST, GALLERY_REMOVE, RETRIEVAL, RETRIEVAL_IMAGE, RETRIEVE,
    TACTILE,
};

/// `/clock`, absolute, as every ROS node reads simulated time.
pub const CLOCK: &str = "/clock";

pub fn clock_type() -> MessageTypeName {
    MessageTypeName::new("rosgraph_msgs", "Clock")
}
pub fn image_type() -> MessageTypeName {
    MessageTypeName::new("sensor_msgs", "Image")
}
pub fn compressed_type() -> MessageTypeName {
    MessageTypeName::new("sensor_msgs", "CompressedImage")
}
pub fn audio_type() -> MessageTypeName {
    MessageTypeName::new("audio_common_msgs", "AudioData")
}
pub fn audio_stamped_type() -> MessageTypeName {
    MessageTypeName::new("audio_common_msgs", "AudioDataStamped")
}
pub fn audio_info_type() -> MessageTypeName {
    MessageTypeName::new("audio_common_msgs", "AudioInfo")
}
pub fn audio_clip_type() -> MessageTypeName {
    MessageTypeName::new("vat_cmr_msgs", "AudioClip")
}
pub fn result_type() -> MessageTypeName {
    MessageTypeName::new("vat_cmr_msgs", "RetrievalResult")
}
pub fn diagnostics_type() -> MessageTypeName {
    MessageTypeName::new("diagnostic_msgs", "DiagnosticArray")
}
pub fn retrieve_type() -> ServiceTypeName {
    ServiceTypeName::new("vat_cmr_msgs", "Retrieve")
}
pub fn enroll_type() -> ServiceTypeName {
    ServiceTypeName::new("vat_cmr_msgs", "Enroll")
}
pub fn gallery_list_type() -> ServiceTypeName {
    ServiceTypeName::new("vat_cmr_msgs", "GalleryList")
}
pub fn gallery_remove_type() -> ServiceTypeName {
    ServiceTypeName::new("vat_cmr_msgs", "GalleryRemove")
}

#[derive(Debug, thiserror::Error)]
#[error("name {name}: {message}")]
pub struct NameError {
    pub name: String,
    pub message: String,
}

/// The ros2-client `Name` of a relative endpoint after namespace and remaps:
/// `/robot/camera/image_raw` becomes `Name::new("/robot/camera", "image_raw")`.
pub fn resolved(args: &RosArgs, relative: &str) -> Result<Name, NameError> {
    let full = args.resolve(relative);
    let (ns, base) = split_name(&full);
    Name::new(&ns, &base).map_err(|e| NameError { name: full, message: format!("{e:?}") })
}
