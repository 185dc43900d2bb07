//! The node's endpoint names, defined once: relative ROS names (before the
//! namespace and remaps), as the node subscribes, `bag eval` reads recordings
//! and `bag record-sim` writes them. Their DDS types are `ros::topics`.

use super::params::RosArgs;

pub const CAMERA: &str = "camera/image_raw";
pub const CAMERA_COMPRESSED: &str = "camera/image_raw/compressed";
pub const TACTILE: &str = "tactile/image_raw";
pub const AUDIO: &str = "audio";
pub const AUDIO_STAMPED: &str = "audio_stamped";
pub const AUDIO_INFO: &str = "audio_info";
pub const AUDIO_CLIP: &str = "audio_clip";
pub const RETRIEVAL: &str = "~/retrieval";
/// The rendered query + matches panel (`sensor_msgs/Image`, rgb8).
pub const RETRIEVAL_IMAGE: &str = "~/retrieval/image";
/// Absolute, as every ROS node publishes its diagnostics.
pub const DIAGNOSTICS: &str = "/diagnostics";
pub const RETRIEVE: &str = "retrieve";
pub const ENROLL: &str = "enroll";
pub const GALLERY_LIST: &str = "gallery/list";
pub const GALLERY_REMOVE: &str = "gallery/remove";

/// The ground truth of recordings: std_msgs/msg/String object ids.
pub const TRUTH: &str = "/vat_cmr/truth";

/// A relative name as the node resolves it with no namespace or remaps
/// (`camera/image_raw` -> `/camera/image_raw`, `~/retrieval` -> `/vat_cmr/retrieval`).
pub fn absolute(relative: &str) -> String {
    RosArgs::default().resolve(relative)
}
