//! Mirrors of `audio_common_msgs` (ros-drivers/audio_common): raw audio
//! bytes with and without a header, and the stream's format.

use super::ros_std::Header;
use super::schema::wire_message;

wire_message! {
    /// `audio_common_msgs/msg/AudioData`: encoded audio bytes (PCM for the node,
    /// its format from parameters or `/audio_info`).
    pub struct AudioData = "audio_common_msgs/msg/AudioData" {
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }
}

wire_message! {
    /// `audio_common_msgs/msg/AudioDataStamped`.
    pub struct AudioDataStamped = "audio_common_msgs/msg/AudioDataStamped" {
        pub header: Header,
        pub audio: AudioData,
    }
}

wire_message! {
    /// `audio_common_msgs/msg/AudioInfo`: `sample_format` e.g. "S16LE",
    /// `coding_format` e.g. "wave" or "mp3", `bitrate` in bits/s.
    pub struct AudioInfo = "audio_common_msgs/msg/AudioInfo" {
        pub channels: u8,
        pub sample_rate: u32,
        pub sample_format: String,
        pub bitrate: u32,
        pub coding_format: String,
    }
}
