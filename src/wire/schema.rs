//! Field tables: the ROS 2 name and type of every field of a wire struct, in
//! wire order, derived from the Rust declaration by [`wire_message!`] so the
//! table cannot drift from the struct. Tests compare the tables with the
//! `.msg`/`.srv` files in `msg/` and with rosbags' type store.

/// One field of a ROS 2 message: its name and its ROS type in the long,
/// package-qualified form (`uint32`, `uint8[]`, `std_msgs/msg/Header`,
/// `vat_cmr_msgs/msg/Match[]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    pub ros_type: String,
}

/// A Rust type that stands for a ROS 2 field type.
pub trait WireField {
    /// The ROS type in long form (see [`Field`]).
    fn ros_type() -> String;
}

/// A Rust struct that mirrors one ROS 2 message (or service request/response).
pub trait WireMessage: serde::Serialize + serde::de::DeserializeOwned {
    /// The rosbag2 / ROS 2 type name, e.g. `sensor_msgs/msg/Image`.
    const TYPE_NAME: &'static str;
    /// The fields in wire order.
    fn fields() -> Vec<Field>;

    /// The DDS topic type name ROS 2 uses, e.g. `sensor_msgs::msg::dds_::Image_`.
    fn dds_type_name() -> String {
        dds_type_name(Self::TYPE_NAME)
    }
}

/// `pkg/msg/Name` -> `pkg::msg::dds_::Name_` (the RMW's DDS type name).
pub fn dds_type_name(type_name: &str) -> String {
    let parts: Vec<&str> = type_name.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] => format!("{pkg}::{kind}::dds_::{name}_"),
        _ => type_name.replace('/', "::"),
    }
}

macro_rules! primitive_wire_field {
    ($($rust:ty => $ros:literal),* $(,)?) => {
        $(impl WireField for $rust {
            fn ros_type() -> String { $ros.to_string() }
        })*
    };
}

primitive_wire_field! {
    bool => "bool", u8 => "uint8", i8 => "int8", u16 => "uint16", i16 => "int16",
    u32 => "uint32", i32 => "int32", u64 => "uint64", i64 => "int64",
    f32 => "float32", f64 => "float64", String => "string",
}

/// ROS `byte` (e.g. `DiagnosticStatus.level`): one octet on the wire like
/// `uint8`, but its own type in interface text and type stores.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct Byte(pub u8);

impl WireField for Byte {
    fn ros_type() -> String {
        "byte".to_string()
    }
}

impl<T: WireField> WireField for Vec<T> {
    fn ros_type() -> String {
        format!("{}[]", T::ros_type())
    }
}

/// Declares a wire struct (serde, CDR field order = declaration order) and
/// its [`WireMessage`] / [`WireField`] impls from one declaration.
macro_rules! wire_message {
    (
        $(#[$attr:meta])*
        pub struct $name:ident = $type_name:literal {
            $(
                $(#[$fattr:meta])*
                pub $field:ident : $fty:ty
            ),* $(,)?
        }
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
        pub struct $name {
            $( $(#[$fattr])* pub $field: $fty, )*
        }

        impl $crate::wire::schema::WireMessage for $name {
            const TYPE_NAME: &'static str = $type_name;
            fn fields() -> Vec<$crate::wire::schema::Field> {
                vec![$( $crate::wire::schema::Field {
                    name: stringify!($field),
                    ros_type: <$fty as $crate::wire::schema::WireField>::ros_type(),
                } ),*]
            }
        }

        impl $crate::wire::schema::WireField for $name {
            fn ros_type() -> String { $type_name.to_string() }
        }
    };
}
pub(crate) use wire_message;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names_follow_the_rmw_convention() {
        assert_eq!(dds_type_name("sensor_msgs/msg/Image"), "sensor_msgs::msg::dds_::Image_");
        assert_eq!(
            dds_type_name("vat_cmr_msgs/srv/Retrieve_Request"),
            "vat_cmr_msgs::srv::dds_::Retrieve_Request_"
        );
    }

    #[test]
    fn sequences_append_brackets() {
        assert_eq!(<Vec<u8>>::ros_type(), "uint8[]");
        assert_eq!(<Vec<Vec<f32>>>::ros_type(), "float32[][]");
    }
}
