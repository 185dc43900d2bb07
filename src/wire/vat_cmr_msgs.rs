//! Mirrors of the project's own interface package `vat_cmr_msgs` (the files in
//! `msg/`): the audio clip, a match, a retrieval result and the services
//! (retrieve, enroll, gallery list and remove).

use super::ros_std::{Header, Image};
use super::schema::wire_message;

wire_message! {
    /// `vat_cmr_msgs/msg/AudioClip`: interleaved PCM, `encoding` "S16LE" or "F32LE".
    pub struct AudioClip = "vat_cmr_msgs/msg/AudioClip" {
        pub header: Header,
        pub sample_rate: u32,
        pub channels: u8,
        pub encoding: String,
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }
}

impl AudioClip {
    /// True for the "no sample" clip a request uses to say "take the latest from the topic".
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }
}

wire_message! {
    /// `vat_cmr_msgs/msg/Match`: one retrieved gallery entry with its samples of the
    /// retrieved modalities (empty ones otherwise).
    pub struct Match = "vat_cmr_msgs/msg/Match" {
        pub object_id: String,
        pub gallery_id: u32,
        pub distance: f32,
        pub vision: Image,
        pub touch: Image,
        pub audio: AudioClip,
    }
}

wire_message! {
    /// `vat_cmr_msgs/msg/RetrievalResult`: matches nearest first.
    pub struct RetrievalResult = "vat_cmr_msgs/msg/RetrievalResult" {
        pub header: Header,
        pub query: String,
        pub retrieval: String,
        pub matches: Vec<Match>,
        pub inference_ms: f32,
        pub known: bool,
        pub unknown_threshold: f32,
        pub evidence: String,
        pub touch_topics: Vec<String>,
    }
}

wire_message! {
    /// Request of `vat_cmr_msgs/srv/Retrieve`; `k == 0` means the node's default.
    pub struct RetrieveRequest = "vat_cmr_msgs/srv/Retrieve_Request" {
        pub query: String,
        pub retrieval: String,
        pub k: u32,
        pub include_samples: bool,
        pub vision: Image,
        pub touch: Image,
        pub audio: AudioClip,
    }
}

wire_message! {
    /// Response of `vat_cmr_msgs/srv/Retrieve`.
    pub struct RetrieveResponse = "vat_cmr_msgs/srv/Retrieve_Response" {
        pub success: bool,
        pub message: String,
        pub result: RetrievalResult,
    }
}

wire_message! {
    /// Request of `vat_cmr_msgs/srv/Enroll`.
    pub struct EnrollRequest = "vat_cmr_msgs/srv/Enroll_Request" {
        pub object_id: String,
        pub vision: Image,
        pub touch: Image,
        pub audio: AudioClip,
        pub more_vision: Vec<Image>,
        pub more_touch: Vec<Image>,
        pub more_audio: Vec<AudioClip>,
    }
}

wire_message! {
    /// Response of `vat_cmr_msgs/srv/Enroll`.
    pub struct EnrollResponse = "vat_cmr_msgs/srv/Enroll_Response" {
        pub success: bool,
        pub message: String,
        pub gallery_id: u32,
        pub gallery_ids: Vec<u32>,
    }
}

wire_message! {
    /// Request of `vat_cmr_msgs/srv/GalleryList`; an empty `object_id` lists every object.
    pub struct GalleryListRequest = "vat_cmr_msgs/srv/GalleryList_Request" {
        pub object_id: String,
    }
}

wire_message! {
    /// Response of `vat_cmr_msgs/srv/GalleryList`: `gallery_ids` holds the
    /// `entry_counts[i]` ids of `object_ids[i]`, object after object.
    pub struct GalleryListResponse = "vat_cmr_msgs/srv/GalleryList_Response" {
        pub success: bool,
        pub message: String,
        pub object_ids: Vec<String>,
        pub entry_counts: Vec<u32>,
        pub gallery_ids: Vec<u32>,
    }
}

wire_message! {
    /// Request of `vat_cmr_msgs/srv/GalleryRemove` (either field, or both).
    pub struct GalleryRemoveRequest = "vat_cmr_msgs/srv/GalleryRemove_Request" {
        pub object_id: String,
        pub gallery_ids: Vec<u32>,
    }
}

wire_message! {
    /// Response of `vat_cmr_msgs/srv/GalleryRemove`.
    pub struct GalleryRemoveResponse = "vat_cmr_msgs/srv/GalleryRemove_Response" {
        pub success: bool,
        pub message: String,
        pub removed: u32,
    }
}
