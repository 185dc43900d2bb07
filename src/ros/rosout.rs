//! The crate's log records on `/rosout` (`rcl_interfaces/msg/Log`), as rcl's
//! logging publishes them, so rqt_console, recorded bags and fleet log
//! collectors see the node's start-up line and its warnings. stderr keeps
//! every record too: the binary's logger calls `forward` beside printing.
//! ros2-client's node publisher carries rcl's `/rosout` QoS (reliable,
//! transient-local, keep-last 1000, lifespan 10 s).

use std::sync::{Mutex, OnceLock};

use ros2_client::builtin_interfaces::Time;
use ros2_client::log::LogLevel;
use ros2_client::rosout::{NodeLoggingHandle, RosoutRaw};
use ros2_client::Node;

struct Sink {
    handle: NodeLoggingHandle,
    /// The logger name rcl gives a node's records: its fully qualified name
    /// without the leading `/`, dots for slashes (`robot.vat_cmr`).
    name: String,
}

fn sink() -> &'static Mutex<Option<Sink>> {
    static SINK: OnceLock<Mutex<Option<Sink>>> = OnceLock::new();
    SINK.get_or_init(|| Mutex::new(None))
}

/// From now on, the records of this crate that the logger prints (RUST_LOG,
/// or `--ros-args --log-level`) also go to `node`'s `/rosout` (until `detach`).
pub fn attach(node: &Node, fq_name: &str) {
    let name = fq_name.trim_start_matches('/').replace('/', ".");
    if let Ok(mut s) = sink().lock() {
        *s = Some(Sink { handle: node.logging_handle(), name });
    }
}

/// Stops forwarding (the node is going away).
pub fn detach() {
    if let Ok(mut s) = sink().lock() {
        *s = None;
    }
}

fn ros_level(l: log::Level) -> LogLevel {
    match l {
        log::Level::Error => LogLevel::Error,
        log::Level::Warn => LogLevel::Warn,
        log::Level::Info => LogLevel::Info,
        log::Level::Debug | log::Level::Trace => LogLevel::Debug,
    }
}

/// Publishes `record` on `/rosout` when a node is attached and the record is
/// this crate's. Never blocks on the sink: a record
/// logged while another is being published (the DDS layer's own) is not
/// forwarded.
pub fn forward(record: &log::Record) {
    if !record.target().starts_with("vat_cmr") {
        return;
    }
    let Ok(guard) = sink().try_lock() else { return };
    let Some(s) = guard.as_ref() else { return };
    let msg = record.args().to_string();
    let file = record.file().unwrap_or_default();
    s.handle.rosout_raw(Time::now(), ros_level(record.level()), &s.name, &msg, file, record.target(), record.line().unwrap_or(0));
}
