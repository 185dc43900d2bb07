//! The node's `/diagnostics` statuses from its statistics, as
//! diagnostic_updater would name them (`<node>: <task>`): retrieval
//! latencies, sensor messages received and dropped, and the gallery and
//! models in use. Values are strings with units in their keys
//! (`encode_ms_p99`). No DDS here.

use std::time::Duration;

use super::engine::Fingerprints;
use crate::gallery::sync::SyncStatus;
use super::stats::{Counts, NodeStats, Percentiles, WINDOW};
use crate::wire::{Byte, DiagnosticStatus, KeyValue};

/// What a report needs besides the statistics.
pub struct ReportContext<'a> {
    /// The node's name (no namespace), the statuses' prefix.
    pub node: &'a str,
    /// The host, or empty.
    pub hardware_id: &'a str,
    pub gallery_len: usize,
    pub fingerprints: &'a Fingerprints,
    /// A shared (PostgreSQL) gallery's link to the other nodes; None for a file.
    pub sync: Option<&'a SyncStatus>,
    /// The parameters `evidence` and `sensing_profile`: how results are ranked and judged now.
    pub evidence: &'a str,
    pub sensing_profile: &'a str,
}

/// How long without reading the change log makes a shared gallery stale
/// (the log is read at least every `gallery::sync::POLL`).
pub const STALE_AFTER_S: f64 = 3.0;

/// The value shown for a percentile with no samples in the window.
pub const NO_SAMPLES: &str = "n/a";

fn kv(key: impl Into<String>, value: impl ToString) -> KeyValue {
    KeyValue { key: key.into(), value: value.to_string() }
}

fn status(ctx: &ReportContext, task: &str, level: Byte, message: String, values: Vec<KeyValue>) -> DiagnosticStatus {
    DiagnosticStatus { level, name: format!("{}: {task}", ctx.node), message, hardware_id: ctx.hardware_id.to_string(), values }
}

/// The statuses of one report; the counts "in the last period" are those
/// since the previous call.
pub fn statuses(stats: &mut NodeStats, ctx: &ReportContext, now: Duration) -> Vec<DiagnosticStatus> {
    let period = stats.take_period();
    vec![retrieval(stats, &period, ctx, now), sensors(stats, &period, ctx), gallery(ctx)]
}

fn latency_values(stats: &mut NodeStats, now: Duration) -> Vec<KeyValue> {
    let mut values = vec![kv("window_s", WINDOW.as_secs())];
    for (stage, p) in stats.latencies(now) {
        let n = stage.name();
        let ms = |f: fn(&Percentiles) -> f32| p.as_ref().map_or(NO_SAMPLES.to_string(), |p| format!("{:.3}", f(p)));
        values.push(kv(format!("{n}_ms_p50"), ms(|p| p.p50)));
        values.push(kv(format!("{n}_ms_p90"), ms(|p| p.p90)));
        values.push(kv(format!("{n}_ms_p99"), ms(|p| p.p99)));
        values.push(kv(format!("{n}_ms_max"), ms(|p| p.max)));
        values.push(kv(format!("{n}_samples"), p.map_or(0, |p| p.count)));
    }
    values
}

fn retrieval(stats: &mut NodeStats, period: &Counts, ctx: &ReportContext, now: Duration) -> DiagnosticStatus {
    let mut values = latency_values(stats, now);
    values.extend([
        kv("retrievals", stats.retrievals),
        kv("unknown_results", stats.unknown_results),
        kv("evidence", ctx.evidence),
        kv("sensing_profile", ctx.sensing_profile),
        kv("retrieval_errors", stats.total.retrieval_errors),
        kv("last_error", stats.last_error.as_deref().unwrap_or("")),
        kv("panels_rendered", stats.panels_rendered),
        kv("panels_skipped_renderer_busy", stats.total.panels_skipped),
    ]);
    let (level, message) = if period.retrieval_errors > 0 {
        (DiagnosticStatus::WARN, format!("{} retrievals failed in the last period: {}", period.retrieval_errors, stats.last_error.as_deref().unwrap_or("")))
    } else if period.panels_skipped > 0 {
        (DiagnosticStatus::OK, format!("{} retrievals; {} panels skipped (renderer busy) in the last period", stats.retrievals, period.panels_skipped))
    } else {
        (DiagnosticStatus::OK, format!("{} retrievals", stats.retrievals))
    };
    status(ctx, "retrieval", level, message, values)
}

fn sensors(stats: &NodeStats, period: &Counts, ctx: &ReportContext) -> DiagnosticStatus {
    let mut values: Vec<KeyValue> = stats.received.iter().map(|(t, n)| kv(format!("received {t}"), n)).collect();
    values.extend(stats.total.dropped.iter().map(|((t, r), n)| kv(format!("dropped {t} ({})", r.name()), n)));
    values.extend([
        kv("frames_dropped_total", stats.total.faults()),
        kv("frames_dropped_last_period", period.faults()),
        kv("touch_contacts", stats.touch_contacts),
        kv("audio_impacts", stats.audio_impacts),
        kv("last_drop", stats.last_drop.as_deref().unwrap_or("")),
    ]);
    let (level, message) = match period.faults() {
        0 => (DiagnosticStatus::OK, format!("{} messages received", stats.received.values().sum::<u64>())),
        n => (DiagnosticStatus::WARN, format!("{n} messages dropped in the last period; latest: {}", stats.last_drop.as_deref().unwrap_or(""))),
    };
    status(ctx, "sensors", level, message, values)
}

fn gallery(ctx: &ReportContext) -> DiagnosticStatus {
    let f = ctx.fingerprints;
    let mut values = vec![kv("gallery_entries", ctx.gallery_len), kv("models_sha256", &f.models)];
    values.extend(f.bundles.iter().map(|(name, digest)| kv(format!("bundle {name} files_sha256"), digest)));
    values.extend([kv("gallery_entries_sha256", &f.gallery_entries), kv("gallery_dataset_manifest_sha256", &f.gallery_dataset)]);
    let (level, message) = match ctx.gallery_len {
        0 => (DiagnosticStatus::WARN, "the gallery is empty: enrol objects with /enroll".to_string()),
        n => (DiagnosticStatus::OK, format!("{n} gallery entries")),
    };
    match ctx.sync {
        Some(s) => shared_gallery(ctx, s, level, message, values),
        None => status(ctx, "gallery", level, message, values),
    }
}

/// The gallery status of a shared gallery: its store, change sequence,
/// propagation percentiles, and WARN with the lag while it is stale.
fn shared_gallery(ctx: &ReportContext, s: &SyncStatus, level: Byte, message: String, mut values: Vec<KeyValue>) -> DiagnosticStatus {
    let ms = |f: fn(&(f64, f64, f64, usize)) -> f64| s.propagation_ms.as_ref().map_or(NO_SAMPLES.to_string(), |p| format!("{:.1}", f(p)));
    values.extend([
        kv("store", &s.store),
        kv("store_connected", s.connected),
        kv("change_seq", s.seq),
        kv("lag_s", format!("{:.1}", s.lag_s)),
        kv("stale", !s.connected || s.lag_s > STALE_AFTER_S),
        kv("reconnects", s.reconnects),
        kv("last_store_error", &s.last_error),
        kv("propagation_ms_p50", ms(|p| p.0)),
        kv("propagation_ms_p99", ms(|p| p.1)),
        kv("propagation_ms_max", ms(|p| p.2)),
        kv("propagation_samples", s.propagation_ms.map_or(0, |p| p.3)),
    ]);
    if !s.connected || s.lag_s > STALE_AFTER_S {
        let why = if s.connected { String::new() } else { format!(": {}", s.last_error) };
        let message = format!("stale: no change from the shared gallery for {:.1} s (serving {} entries from memory; last change {}){why}", s.lag_s, ctx.gallery_len, s.seq);
        return status(ctx, "gallery", DiagnosticStatus::WARN, message, values);
    }
    status(ctx, "gallery", level, format!("{message}; shared, change {}", s.seq), values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::stats::DropReason;
    use crate::pipeline::StageMs;

    fn ctx(f: &Fingerprints, gallery_len: usize) -> ReportContext<'_> {
        ReportContext { node: "vat_cmr", hardware_id: "", gallery_len, fingerprints: f, sync: None, evidence: "all", sensing_profile: "nominal" }
    }

    #[test]
    fn statuses_are_named_for_the_node_with_latency_keys() {
        let f = Fingerprints { models: "abc".into(), bundles: vec![("tiny".into(), "def".into())], ..Default::default() };
        let mut st = NodeStats::default();
        let s = statuses(&mut st, &ctx(&f, 3), Duration::ZERO);
        let names: Vec<&str> = s.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["vat_cmr: retrieval", "vat_cmr: sensors", "vat_cmr: gallery"]);
        assert_eq!(s[0].value("encode_ms_p99"), Some(NO_SAMPLES));
        assert_eq!((s[0].value("evidence"), s[0].value("sensing_profile")), (Some("all"), Some("nominal")));
        assert_eq!(s[2].value("bundle tiny files_sha256"), Some("def"));
        st.retrieved(Duration::from_secs(1), &StageMs { encode: 12.5, ..Default::default() }, true);
        let s = statuses(&mut st, &ctx(&f, 3), Duration::from_secs(1));
        for stage in ["decode", "preprocess", "encode", "fuse", "search"] {
            for q in ["p50", "p90", "p99", "max"] {
                assert!(s[0].value(&format!("{stage}_ms_{q}")).is_some(), "{stage}_ms_{q}");
            }
        }
        assert_eq!(s[0].value("encode_ms_p99"), Some("12.500"));
        assert_eq!((s[0].value("retrievals"), s[0].level), (Some("1"), DiagnosticStatus::OK));
    }

    #[test]
    fn drops_warn_for_one_period_and_an_empty_gallery_warns() {
        let f = Fingerprints::default();
        let mut st = NodeStats::default();
        st.dropped("camera/image_raw", DropReason::Undecodable, "image is 0x0: zero size");
        let s = statuses(&mut st, &ctx(&f, 0), Duration::ZERO);
        assert_eq!(s[1].level, DiagnosticStatus::WARN);
        assert!(s[1].message.contains("zero size"), "{}", s[1].message);
        assert_eq!(s[1].value("dropped camera/image_raw (undecodable)"), Some("1"));
        assert_eq!(s[1].value("frames_dropped_last_period"), Some("1"));
        assert_eq!(s[2].level, DiagnosticStatus::WARN, "empty gallery");
        let s = statuses(&mut st, &ctx(&f, 5), Duration::ZERO);
        assert_eq!((s[1].level, s[1].value("frames_dropped_last_period"), s[1].value("frames_dropped_total")), (DiagnosticStatus::OK, Some("0"), Some("1")));
        assert_eq!(s[2].level, DiagnosticStatus::OK);
        st.retrieval_failed("the gallery is empty");
        let s = statuses(&mut st, &ctx(&f, 5), Duration::ZERO);
        assert_eq!(s[0].level, DiagnosticStatus::WARN);
    }

    #[test]
    fn a_shared_gallery_shows_propagation_and_warns_while_stale() {
        let f = Fingerprints::default();
        let mut st = NodeStats::default();
        let live = SyncStatus { store: "postgresql://robot:***@/vat".into(), connected: true, seq: 17, lag_s: 0.2, propagation_ms: Some((3.0, 9.5, 12.0, 40)), ..Default::default() };
        let c = ReportContext { sync: Some(&live), ..ctx(&f, 5) };
        let s = statuses(&mut st, &c, Duration::ZERO);
        assert_eq!((s[2].level, s[2].value("propagation_ms_p99"), s[2].value("change_seq"), s[2].value("stale")), (DiagnosticStatus::OK, Some("9.5"), Some("17"), Some("false")));
        assert_eq!(s[2].value("store"), Some("postgresql://robot:***@/vat"));
        let lost = SyncStatus { connected: false, lag_s: 12.3, last_error: "connection refused".into(), ..live };
        let c = ReportContext { sync: Some(&lost), ..ctx(&f, 5) };
        let s = statuses(&mut st, &c, Duration::ZERO);
        assert_eq!((s[2].level, s[2].value("stale")), (DiagnosticStatus::WARN, Some("true")));
        assert!(s[2].message.contains("stale") && s[2].message.contains("12.3 s") && s[2].message.contains("connection refused"), "{}", s[2].message);
    }
}
