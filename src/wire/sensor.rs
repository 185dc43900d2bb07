//! The sensor messages the node and the bag tools consume, as one enum, and
//! decoding one from its rosbag2 type name and CDR bytes.

use super::cdr::{self, CdrError};
use super::schema::WireMessage;
use super::{AudioClip, AudioData, AudioDataStamped, AudioInfo, CompressedImage, Image};

/// A decoded message of a type the node consumes.
#[derive(Debug, Clone, PartialEq)]
pub enum SensorMessage {
    Image(Image),
    CompressedImage(CompressedImage),
    AudioData(AudioData),
    AudioDataStamped(AudioDataStamped),
    AudioInfo(AudioInfo),
    AudioClip(AudioClip),
}

/// `pkg/Name` (ROS 1 / short form) -> `pkg/msg/Name`; long names pass through.
pub fn normalize_type_name(type_name: &str) -> std::borrow::Cow<'_, str> {
    let mut parts = type_name.split('/');
    match (parts.next(), parts.next(), parts.next()) {
        (Some(pkg), Some(name), None) => format!("{pkg}/msg/{name}").into(),
        _ => type_name.into(),
    }
}

impl SensorMessage {
    /// The type names this enum decodes.
    pub const TYPE_NAMES: [&'static str; 6] = [
        Image::TYPE_NAME,
        CompressedImage::TYPE_NAME,
        AudioData::TYPE_NAME,
        AudioDataStamped::TYPE_NAME,
        AudioInfo::TYPE_NAME,
        AudioClip::TYPE_NAME,
    ];

    /// Decodes `cdr` as `type_name`; `Ok(None)` when the type is not one the node consumes.
    pub fn decode(type_name: &str, cdr: &[u8]) -> Result<Option<Self>, CdrError> {
        let msg = match normalize_type_name(type_name).as_ref() {
            Image::TYPE_NAME => Self::Image(cdr::decode(cdr)?),
            CompressedImage::TYPE_NAME => Self::CompressedImage(cdr::decode(cdr)?),
            AudioData::TYPE_NAME => Self::AudioData(cdr::decode(cdr)?),
            AudioDataStamped::TYPE_NAME => Self::AudioDataStamped(cdr::decode(cdr)?),
            AudioInfo::TYPE_NAME => Self::AudioInfo(cdr::decode(cdr)?),
            AudioClip::TYPE_NAME => Self::AudioClip(cdr::decode(cdr)?),
            _ => return Ok(None),
        };
        Ok(Some(msg))
    }

    /// Whether `type_name` is one [`SensorMessage::decode`] knows.
    pub fn is_known(type_name: &str) -> bool {
        Self::TYPE_NAMES.contains(&normalize_type_name(type_name).as_ref())
    }

    /// The message's type name.
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::Image(_) => Image::TYPE_NAME,
            Self::CompressedImage(_) => CompressedImage::TYPE_NAME,
            Self::AudioData(_) => AudioData::TYPE_NAME,
            Self::AudioDataStamped(_) => AudioDataStamped::TYPE_NAME,
            Self::AudioInfo(_) => AudioInfo::TYPE_NAME,
            Self::AudioClip(_) => AudioClip::TYPE_NAME,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decodes_by_short_or_long_name_and_ignores_unknown() {
        let bytes = cdr::encode(&AudioData { data: vec![1, 2, 3, 4] }).unwrap();
        let long = SensorMessage::decode("audio_common_msgs/msg/AudioData", &bytes).unwrap();
        let short = SensorMessage::decode("audio_common_msgs/AudioData", &bytes).unwrap();
        assert_eq!(long, Some(SensorMessage::AudioData(AudioData { data: vec![1, 2, 3, 4] })));
        assert_eq!(long, short);
        assert_eq!(SensorMessage::decode("std_msgs/msg/String", &bytes).unwrap(), None);
        assert!(SensorMessage::decode("sensor_msgs/msg/Image", &bytes).is_err());
    }
}
