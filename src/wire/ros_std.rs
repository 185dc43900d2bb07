//! Mirrors of the standard ROS 2 messages the node consumes:
//! `builtin_interfaces/Time`, `std_msgs/Header`, `sensor_msgs/Image`,
//! `sensor_msgs/CompressedImage`, `rosgraph_msgs/Clock`.

use super::schema::wire_message;

wire_message! {
    /// `builtin_interfaces/msg/Time`.
    pub struct Time = "builtin_interfaces/msg/Time" {
        pub sec: i32,
        pub nanosec: u32,
    }
}

impl Time {
    /// Nanoseconds since the epoch; negative stamps count down from it.
    pub fn as_nanos(&self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// The stamp for `nanos` ns since the epoch (saturating outside the i32 seconds range).
    pub fn from_nanos(nanos: i64) -> Self {
        let sec = nanos.div_euclid(1_000_000_000);
        let nanosec = nanos.rem_euclid(1_000_000_000) as u32;
        Time { sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32, nanosec }
    }
}

wire_message! {
    /// `rosgraph_msgs/msg/Clock`: simulated time, published on `/clock`.
    pub struct Clock = "rosgraph_msgs/msg/Clock" {
        pub clock: Time,
    }
}

wire_message! {
    /// `std_msgs/msg/Header`.
    pub struct Header = "std_msgs/msg/Header" {
        pub stamp: Time,
        pub frame_id: String,
    }
}

wire_message! {
    /// `sensor_msgs/msg/Image`: raw pixels, `step` bytes per row.
    pub struct Image = "sensor_msgs/msg/Image" {
        pub header: Header,
        pub height: u32,
        pub width: u32,
        pub encoding: String,
        pub is_bigendian: u8,
        pub step: u32,
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }
}

impl Image {
    /// True for the "no sample" image a request uses to say "take the latest from the topic".
    pub fn is_empty(&self) -> bool {
        self.data.is_empty() && self.width == 0 && self.height == 0
    }
}

wire_message! {
    /// `sensor_msgs/msg/CompressedImage`: `format` is e.g. "jpeg" or "png" (image_transport
    /// also writes "rgb8; jpeg compressed bgr8").
    pub struct CompressedImage = "sensor_msgs/msg/CompressedImage" {
        pub header: Header,
        pub format: String,
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_nanos_round_trip_including_negative() {
        for nanos in [0i64, 1, 999_999_999, 1_000_000_000, 1_700_000_000_123_456_789, -1, -1_500_000_000] {
            let t = Time::from_nanos(nanos);
            assert!(t.nanosec < 1_000_000_000);
            assert_eq!(t.as_nanos(), nanos, "{t:?}");
        }
    }
}
