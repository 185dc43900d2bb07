//! The interface text of every wire type, as MCAP `ros2msg` schemas need it:
//! the project's own from `msg/` (compiled in), the standard ones copied from
//! their upstream packages (rcl_interfaces, common_interfaces, audio_common).

use super::msg_def;

/// `builtin_interfaces/msg/Time`.
pub const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";
/// `std_msgs/msg/Header`.
pub const HEADER_MSG: &str = "builtin_interfaces/Time stamp\nstring frame_id\n";
/// `rosgraph_msgs/msg/Clock` (comments dropped).
pub const CLOCK_MSG: &str = "builtin_interfaces/Time clock\n";
/// `std_msgs/msg/String` (e.g. a ground-truth topic).
pub const STRING_MSG: &str = "string data\n";
/// `sensor_msgs/msg/Image`.
pub const IMAGE_MSG: &str = "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n";
/// `sensor_msgs/msg/CompressedImage`.
pub const COMPRESSED_IMAGE_MSG: &str = "std_msgs/Header header\nstring format\nuint8[] data\n";
/// `audio_common_msgs/msg/AudioData`.
pub const AUDIO_DATA_MSG: &str = "uint8[] data\n";
/// `audio_common_msgs/msg/AudioDataStamped`.
pub const AUDIO_DATA_STAMPED_MSG: &str = "std_msgs/Header header\naudio_common_msgs/AudioData audio\n";
/// `audio_common_msgs/msg/AudioInfo`.
pub const AUDIO_INFO_MSG: &str = "uint8 channels\nuint32 sample_rate\nstring sample_format\nuint32 bitrate\nstring coding_format\n";
/// `diagnostic_msgs/msg/KeyValue`.
pub const KEY_VALUE_MSG: &str = "string key\nstring value\n";
/// `diagnostic_msgs/msg/DiagnosticStatus` (its level constants, then the fields).
pub const DIAGNOSTIC_STATUS_MSG: &str =
    "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\nstring message\nstring hardware_id\nKeyValue[] values\n";
/// `diagnostic_msgs/msg/DiagnosticArray`.
pub const DIAGNOSTIC_ARRAY_MSG: &str = "std_msgs/Header header\nDiagnosticStatus[] status\n";
/// `vat_cmr_msgs/msg/AudioClip` (msg/msg/AudioClip.msg).
pub const AUDIO_CLIP_MSG: &str = include_str!("../../msg/msg/AudioClip.msg");
/// `vat_cmr_msgs/msg/Match` (msg/msg/Match.msg).
pub const MATCH_MSG: &str = include_str!("../../msg/msg/Match.msg");
/// `vat_cmr_msgs/msg/RetrievalResult` (msg/msg/RetrievalResult.msg).
pub const RETRIEVAL_RESULT_MSG: &str = include_str!("../../msg/msg/RetrievalResult.msg");
/// `vat_cmr_msgs/srv/Retrieve` (msg/srv/Retrieve.srv).
pub const RETRIEVE_SRV: &str = include_str!("../../msg/srv/Retrieve.srv");
/// `vat_cmr_msgs/srv/Enroll` (msg/srv/Enroll.srv).
pub const ENROLL_SRV: &str = include_str!("../../msg/srv/Enroll.srv");
/// `vat_cmr_msgs/srv/GalleryList` (msg/srv/GalleryList.srv).
pub const GALLERY_LIST_SRV: &str = include_str!("../../msg/srv/GalleryList.srv");
/// `vat_cmr_msgs/srv/GalleryRemove` (msg/srv/GalleryRemove.srv).
pub const GALLERY_REMOVE_SRV: &str = include_str!("../../msg/srv/GalleryRemove.srv");

/// The `.msg` text of a message type (long name), if known.
pub fn msg_text(type_name: &str) -> Option<&'static str> {
    Some(match type_name {
        "builtin_interfaces/msg/Time" => TIME_MSG,
        "std_msgs/msg/Header" => HEADER_MSG,
        "rosgraph_msgs/msg/Clock" => CLOCK_MSG,
        "sensor_msgs/msg/Image" => IMAGE_MSG,
        "sensor_msgs/msg/CompressedImage" => COMPRESSED_IMAGE_MSG,
        "audio_common_msgs/msg/AudioData" => AUDIO_DATA_MSG,
        "audio_common_msgs/msg/AudioDataStamped" => AUDIO_DATA_STAMPED_MSG,
        "audio_common_msgs/msg/AudioInfo" => AUDIO_INFO_MSG,
        "vat_cmr_msgs/msg/AudioClip" => AUDIO_CLIP_MSG,
        "vat_cmr_msgs/msg/Match" => MATCH_MSG,
        "vat_cmr_msgs/msg/RetrievalResult" => RETRIEVAL_RESULT_MSG,
        "std_msgs/msg/String" => STRING_MSG,
        "diagnostic_msgs/msg/KeyValue" => KEY_VALUE_MSG,
        "diagnostic_msgs/msg/DiagnosticStatus" => DIAGNOSTIC_STATUS_MSG,
        "diagnostic_msgs/msg/DiagnosticArray" => DIAGNOSTIC_ARRAY_MSG,
        _ => return None,
    })
}

/// The full `ros2msg` schema text of a message type, as rosbag2 writes it into
/// MCAP: the type's own text, then each nested type once, depth first, after a
/// line of 80 `=` and `MSG: pkg/Name`. `None` if any nested type is unknown.
pub fn full_definition(type_name: &str) -> Option<String> {
    let mut out = msg_text(type_name)?.to_string();
    let mut seen = vec![type_name.to_string()];
    append_dependencies(type_name, &mut out, &mut seen)?;
    Some(out)
}

fn append_dependencies(type_name: &str, out: &mut String, seen: &mut Vec<String>) -> Option<()> {
    let package = type_name.split('/').next()?;
    let fields = msg_def::parse_msg(package, msg_text(type_name)?).ok()?;
    for field in fields {
        let base = field.ros_type.split('[').next().unwrap_or(&field.ros_type).to_string();
        if !base.contains('/') || seen.contains(&base) {
            continue;
        }
        seen.push(base.clone());
        let text = msg_text(&base)?;
        out.push_str(&"=".repeat(80));
        out.push_str("\nMSG: ");
        out.push_str(&base.replace("/msg/", "/"));
        out.push('\n');
        out.push_str(text);
        append_dependencies(&base, out, seen)?;
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_definition_lists_every_nested_type_once() {
        let text = full_definition("vat_cmr_msgs/msg/RetrievalResult").unwrap();
        for nested in ["std_msgs/Header", "builtin_interfaces/Time", "vat_cmr_msgs/Match",
                       "sensor_msgs/Image", "vat_cmr_msgs/AudioClip"] {
            assert_eq!(text.matches(&format!("MSG: {nested}\n")).count(), 1, "{nested}");
        }
        assert_eq!(full_definition("sensor_msgs/msg/Imu"), None);
        let text = full_definition("diagnostic_msgs/msg/DiagnosticArray").unwrap();
        for nested in ["std_msgs/Header", "diagnostic_msgs/DiagnosticStatus", "diagnostic_msgs/KeyValue"] {
            assert_eq!(text.matches(&format!("MSG: {nested}\n")).count(), 1, "{nested}");
        }
    }
}
