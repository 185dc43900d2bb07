//! Mirrors of `diagnostic_msgs` (ros2/common_interfaces): the node's
//! `/diagnostics` array of statuses, each a level, a name, a message, a
//! hardware id and key/value strings.

use super::ros_std::Header;
use super::schema::{wire_message, Byte};

wire_message! {
    /// `diagnostic_msgs/msg/KeyValue`.
    pub struct KeyValue = "diagnostic_msgs/msg/KeyValue" {
        pub key: String,
        pub value: String,
    }
}

wire_message! {
    /// `diagnostic_msgs/msg/DiagnosticStatus`: `level` is one of the `OK`,
    /// `WARN`, `ERROR`, `STALE` bytes below.
    pub struct DiagnosticStatus = "diagnostic_msgs/msg/DiagnosticStatus" {
        pub level: Byte,
        pub name: String,
        pub message: String,
        pub hardware_id: String,
        pub values: Vec<KeyValue>,
    }
}

impl DiagnosticStatus {
    pub const OK: Byte = Byte(0);
    pub const WARN: Byte = Byte(1);
    pub const ERROR: Byte = Byte(2);
    pub const STALE: Byte = Byte(3);

    /// The value of `key`, if present.
    pub fn value(&self, key: &str) -> Option<&str> {
        self.values.iter().find(|kv| kv.key == key).map(|kv| kv.value.as_str())
    }
}

wire_message! {
    /// `diagnostic_msgs/msg/DiagnosticArray`, as published on `/diagnostics`.
    pub struct DiagnosticArray = "diagnostic_msgs/msg/DiagnosticArray" {
        pub header: Header,
        pub status: Vec<DiagnosticStatus>,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::definitions::msg_text;
    use crate::wire::msg_def::parse_msg;
    use crate::wire::schema::WireMessage;

    fn pairs<T: WireMessage>() -> Vec<(String, String)> {
        T::fields().into_iter().map(|f| (f.name.to_string(), f.ros_type)).collect()
    }

    fn upstream(type_name: &str) -> Vec<(String, String)> {
        let fields = parse_msg("diagnostic_msgs", msg_text(type_name).unwrap()).unwrap();
        fields.into_iter().map(|f| (f.name.to_string(), f.ros_type)).collect()
    }

    #[test]
    fn field_tables_match_the_upstream_msg_files() {
        assert_eq!(pairs::<KeyValue>(), upstream(KeyValue::TYPE_NAME));
        assert_eq!(pairs::<DiagnosticStatus>(), upstream(DiagnosticStatus::TYPE_NAME));
        assert_eq!(pairs::<DiagnosticArray>(), upstream(DiagnosticArray::TYPE_NAME));
    }

    #[test]
    fn cdr_bytes_are_the_ros_layout() {
        let s = DiagnosticStatus { level: DiagnosticStatus::WARN, name: "n".into(), values: vec![KeyValue { key: "k".into(), value: "v".into() }], ..Default::default() };
        let a = DiagnosticArray { status: vec![s.clone()], ..Default::default() };
        let bytes = crate::wire::cdr::encode(&a).unwrap();
        // encapsulation, header (stamp 8, frame_id len 4 + "\0"), pad to 4, status count
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        assert_eq!(&bytes[4 + 8..4 + 8 + 5], &[1, 0, 0, 0, 0]);
        assert_eq!(&bytes[4 + 16..4 + 20], &[1, 0, 0, 0]);
        assert_eq!(bytes[4 + 20], DiagnosticStatus::WARN.0);
        let back: DiagnosticArray = crate::wire::cdr::decode(&bytes).unwrap();
        assert_eq!(back, a);
        assert_eq!(back.status[0].value("k"), Some("v"));
    }
}
