//! Named QoS profiles, in one place.

use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::QosProfile;

/// Sensor topics: best-effort, keep-last 1. A best-effort reader matches both
/// best-effort and reliable writers, and never builds a backlog.
pub fn sensor_qos() -> QosProfile {
    QosProfile::subscription_default().reliability_best_effort().durability(Durability::Volatile).history(History::KeepLast { depth: 1 })
}

/// Results and services: reliable, keep-last 10 (the ROS 2 default profile).
pub fn reliable_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

/// Info topics such as /audio_info from any writer: best-effort, volatile,
/// keep-last 1 (matches every writer, but misses what was sent before it).
pub fn info_qos() -> QosProfile {
    QosProfile::subscription_default().reliability_best_effort().history(History::KeepLast { depth: 1 })
}

/// Latched info topics: reliable, transient-local, keep-last 1, as
/// audio_capture publishes /audio_info (once, at start). A reader of this
/// QoS also gets the sample sent before it started, but matches only
/// transient-local writers, so the node reads /audio_info with both.
pub fn latched_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// `/clock` as rclcpp's `ClockQoS`: best-effort keep-last 1 (matches both
/// best-effort and reliable publishers).
pub fn clock_qos() -> QosProfile {
    sensor_qos()
}

/// /diagnostics as diagnostic_updater publishes it: reliable, volatile,
/// keep-last 1 (rclcpp's `QoS(1)`).
pub fn diagnostics_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 1 })
}

/// Rendered images (~/retrieval/image): reliable keep-last 1, which a
/// best-effort viewer (rqt_image_view, Foxglove) also matches; no backlog.
pub fn image_qos() -> QosProfile {
    diagnostics_qos()
}
