//! The node's running statistics, as plain values: per-stage latency over a
//! recent window (percentiles), sensor messages received and dropped per
//! topic with the reason, onsets, retrievals and rendered panels. The node
//! records into one `NodeStats`; `diagnostics` turns it into /diagnostics
//! statuses. No DDS here.
//!
//! Time is a `Duration` since the node started, as for the triggers.

use std::collections::{BTreeMap, VecDeque};
use std::time::Duration;

use super::triggers::TriggerEvents;
use crate::pipeline::StageMs;

/// A timed stage of a retrieval, from message to neighbours.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Stage {
    /// A sensor message to a sample (every decoded message, queried or not).
    Decode,
    /// Samples to encoder input tensors.
    Preprocess,
    /// The encoders (a pair's concurrently).
    Encode,
    /// Fusion (of a pair) and projection.
    Fuse,
    /// The gallery search.
    Search,
}

impl Stage {
    pub const ALL: [Stage; 5] = [Stage::Decode, Stage::Preprocess, Stage::Encode, Stage::Fuse, Stage::Search];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Decode => "decode",
            Stage::Preprocess => "preprocess",
            Stage::Encode => "encode",
            Stage::Fuse => "fuse",
            Stage::Search => "search",
        }
    }
}

/// Why a sensor message triggered no retrieval.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum DropReason {
    /// Malformed: it could not be decoded (bad CDR, size, encoding, NaN audio, ...).
    Undecodable,
    /// A query was due but the configuration's other modality was missing or stale.
    Incomplete,
    /// A query was due while the retrieval worker was busy with another.
    WorkerBusy,
    /// A valid camera frame with no vision query due (`vision_rate_hz`): by design.
    VisionRateCap,
}

impl DropReason {
    pub fn name(self) -> &'static str {
        match self {
            DropReason::Undecodable => "undecodable",
            DropReason::Incomplete => "stale_or_missing_modality",
            DropReason::WorkerBusy => "worker_busy",
            DropReason::VisionRateCap => "vision_rate_cap",
        }
    }

    /// Whether the drop means something is wrong (the rate cap is by design).
    pub fn is_fault(self) -> bool {
        self != DropReason::VisionRateCap
    }
}

/// Nearest-rank percentiles of a window of latencies, in milliseconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Percentiles {
    pub count: usize,
    pub p50: f32,
    pub p90: f32,
    pub p99: f32,
    pub max: f32,
}

/// The nearest-rank `q` quantile (0 < q <= 1) of ascending `sorted` values.
pub fn nearest_rank(sorted: &[f32], q: f64) -> f32 {
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

impl Percentiles {
    /// Of `values` (any order); None when empty.
    pub fn of(values: impl IntoIterator<Item = f32>) -> Option<Percentiles> {
        let mut v: Vec<f32> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f32::total_cmp);
        let q = |q| nearest_rank(&v, q);
        Some(Percentiles { count: v.len(), p50: q(0.5), p90: q(0.9), p99: q(0.99), max: v[v.len() - 1] })
    }
}

/// The latencies of the last `span` (at most `cap` of them).
#[derive(Clone, Debug)]
pub struct LatencyWindow {
    span: Duration,
    cap: usize,
    samples: VecDeque<(Duration, f32)>,
}

impl LatencyWindow {
    pub fn new(span: Duration, cap: usize) -> Self {
        LatencyWindow { span, cap: cap.max(1), samples: VecDeque::new() }
    }

    pub fn record(&mut self, at: Duration, ms: f32) {
        if self.samples.len() == self.cap {
            self.samples.pop_front();
        }
        self.samples.push_back((at, ms));
    }

    /// Percentiles of the samples recorded in the `span` before `now`.
    pub fn summary(&mut self, now: Duration) -> Option<Percentiles> {
        while self.samples.front().is_some_and(|(at, _)| now.saturating_sub(*at) > self.span) {
            self.samples.pop_front();
        }
        Percentiles::of(self.samples.iter().map(|(_, ms)| *ms))
    }
}

/// The window of the latency percentiles.
pub const WINDOW: Duration = Duration::from_secs(60);
/// At most this many latencies per stage are kept (a 30 Hz camera's 60 s).
pub const WINDOW_CAP: usize = 2048;

/// Counters that /diagnostics also reports per period (since the last report).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counts {
    /// (topic, reason) -> messages dropped.
    pub dropped: BTreeMap<(&'static str, DropReason), u64>,
    pub retrieval_errors: u64,
    pub panels_skipped: u64,
}

impl Counts {
    /// Dropped messages that mean something is wrong (see [`DropReason::is_fault`]).
    pub fn faults(&self) -> u64 {
        self.dropped.iter().filter(|((_, r), _)| r.is_fault()).map(|(_, n)| n).sum()
    }
}

/// Everything the node counts and times.
#[derive(Clone, Debug)]
pub struct NodeStats {
    stages: BTreeMap<Stage, LatencyWindow>,
    /// Topic -> messages received.
    pub received: BTreeMap<&'static str, u64>,
    /// Totals since start.
    pub total: Counts,
    /// The totals at the last [`NodeStats::take_period`].
    reported: Counts,
    /// The latest drop's topic, reason and error text.
    pub last_drop: Option<String>,
    pub last_error: Option<String>,
    pub touch_contacts: u64,
    pub audio_impacts: u64,
    pub retrievals: u64,
    /// Retrievals answered `known: false`.
    pub unknown_results: u64,
    pub panels_rendered: u64,
}

impl Default for NodeStats {
    fn default() -> Self {
        NodeStats {
            stages: Stage::ALL.into_iter().map(|s| (s, LatencyWindow::new(WINDOW, WINDOW_CAP))).collect(),
            received: BTreeMap::new(),
            total: Counts::default(),
            reported: Counts::default(),
            last_drop: None,
            last_error: None,
            touch_contacts: 0,
            audio_impacts: 0,
            retrievals: 0,
            unknown_results: 0,
            panels_rendered: 0,
        }
    }
}

impl NodeStats {
    pub fn record(&mut self, stage: Stage, at: Duration, ms: f32) {
        if let Some(w) = self.stages.get_mut(&stage) {
            w.record(at, ms);
        }
    }

    /// A message received on `topic`, and what the triggers saw in it.
    pub fn received(&mut self, topic: &'static str, events: &TriggerEvents, at: Duration) {
        *self.received.entry(topic).or_insert(0) += 1;
        if let Some(ms) = events.decode_ms {
            self.record(Stage::Decode, at, ms);
        }
        for _ in 0..events.rate_capped {
            *self.total.dropped.entry((topic, DropReason::VisionRateCap)).or_insert(0) += 1;
        }
        self.touch_contacts += u64::from(events.touch_contacts);
        self.audio_impacts += u64::from(events.audio_impacts);
    }

    /// A message of `topic` dropped for `reason`; `detail` is the error text.
    pub fn dropped(&mut self, topic: &'static str, reason: DropReason, detail: &str) {
        *self.total.dropped.entry((topic, reason)).or_insert(0) += 1;
        self.last_drop = Some(format!("{topic} ({}): {detail}", reason.name()));
    }

    /// A retrieval answered, with its stage times and its verdict.
    pub fn retrieved(&mut self, at: Duration, ms: &StageMs, known: bool) {
        self.retrievals += 1;
        self.unknown_results += u64::from(!known);
        for (stage, v) in [(Stage::Preprocess, ms.preprocess), (Stage::Encode, ms.encode), (Stage::Fuse, ms.fuse), (Stage::Search, ms.search)] {
            self.record(stage, at, v);
        }
    }

    pub fn retrieval_failed(&mut self, error: &str) {
        self.total.retrieval_errors += 1;
        self.last_error = Some(error.to_string());
    }

    pub fn panel_rendered(&mut self) {
        self.panels_rendered += 1;
    }

    /// A panel not rendered: the renderer was still busy with the previous one.
    pub fn panel_skipped(&mut self) {
        self.total.panels_skipped += 1;
    }

    /// The percentiles of each stage over the window before `now`.
    pub fn latencies(&mut self, now: Duration) -> Vec<(Stage, Option<Percentiles>)> {
        self.stages.iter_mut().map(|(s, w)| (*s, w.summary(now))).collect()
    }

    /// The counts since the previous call (the report period), and the totals.
    pub fn take_period(&mut self) -> Counts {
        let mut period = Counts {
            retrieval_errors: self.total.retrieval_errors - self.reported.retrieval_errors,
            panels_skipped: self.total.panels_skipped - self.reported.panels_skipped,
            ..Default::default()
        };
        for (k, n) in &self.total.dropped {
            let before = self.reported.dropped.get(k).copied().unwrap_or(0);
            if *n > before {
                period.dropped.insert(*k, n - before);
            }
        }
        self.reported = self.total.clone();
        period
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The textbook definition: the smallest value with at least q of the values at or below it.
    fn naive_quantile(values: &[f32], q: f64) -> f32 {
        let mut best = f32::INFINITY;
        for &v in values {
            let at_or_below = values.iter().filter(|x| **x <= v).count();
            if at_or_below as f64 >= q * values.len() as f64 && v < best {
                best = v;
            }
        }
        best
    }

    #[test]
    fn percentiles_are_nearest_rank_like_the_naive_definition() {
        let values: Vec<f32> = (0..997).map(|i| ((i * 7919) % 1000) as f32 / 10.0).collect();
        let p = Percentiles::of(values.clone()).unwrap();
        assert_eq!(p.count, 997);
        for (got, q) in [(p.p50, 0.5), (p.p90, 0.9), (p.p99, 0.99), (p.max, 1.0)] {
            assert_eq!(got, naive_quantile(&values, q), "q = {q}");
        }
        let one = Percentiles::of([3.5]).unwrap();
        assert_eq!((one.p50, one.p99, one.max), (3.5, 3.5, 3.5));
        assert_eq!(Percentiles::of([]), None);
        assert_eq!(Percentiles::of([f32::NAN]), None, "non-finite values are ignored");
        let ten = Percentiles::of((1..=10).map(|i| i as f32)).unwrap();
        assert_eq!((ten.p50, ten.p90, ten.p99, ten.max), (5.0, 9.0, 10.0, 10.0));
    }

    #[test]
    fn the_window_forgets_old_and_capped_samples() {
        let s = Duration::from_secs;
        let mut w = LatencyWindow::new(s(60), 3);
        w.record(s(0), 100.0);
        w.record(s(50), 1.0);
        w.record(s(55), 2.0);
        assert_eq!(w.summary(s(59)).unwrap().max, 100.0);
        assert_eq!(w.summary(s(61)).unwrap().max, 2.0, "the sample of t = 0 is older than 60 s");
        w.record(s(62), 3.0);
        w.record(s(63), 4.0);
        let p = w.summary(s(63)).unwrap();
        assert_eq!((p.count, p.p50), (3, 3.0), "at most 3 kept");
        assert_eq!(w.summary(s(200)), None);
    }

    #[test]
    fn drops_are_counted_per_topic_and_reason_and_per_period() {
        let mut st = NodeStats::default();
        st.dropped("camera/image_raw", DropReason::Undecodable, "zero size");
        st.dropped("camera/image_raw", DropReason::Undecodable, "zero size");
        st.dropped("tactile/image_raw", DropReason::WorkerBusy, "busy");
        st.received("camera/image_raw", &TriggerEvents { rate_capped: 1, ..Default::default() }, Duration::ZERO);
        assert_eq!(st.total.dropped[&("camera/image_raw", DropReason::Undecodable)], 2);
        assert_eq!(st.total.dropped[&("tactile/image_raw", DropReason::WorkerBusy)], 1);
        assert_eq!(st.total.dropped[&("camera/image_raw", DropReason::VisionRateCap)], 1);
        assert_eq!(st.total.faults(), 3, "the rate cap is not a fault");
        assert_eq!(st.last_drop.as_deref(), Some("tactile/image_raw (worker_busy): busy"));
        let period = st.take_period();
        assert_eq!(period.faults(), 3);
        assert_eq!(st.take_period(), Counts::default(), "nothing new in the next period");
        st.dropped("audio_clip", DropReason::Incomplete, "no vision sample");
        let period = st.take_period();
        assert_eq!(period.dropped.into_iter().collect::<Vec<_>>(), [(("audio_clip", DropReason::Incomplete), 1)]);
        assert_eq!(st.total.faults(), 4);
    }

    #[test]
    fn retrievals_and_onsets_feed_their_stages_and_counters() {
        let mut st = NodeStats::default();
        let at = Duration::from_secs(1);
        st.received("tactile/image_raw", &TriggerEvents { decode_ms: Some(2.0), touch_contacts: 1, ..Default::default() }, at);
        st.received("audio", &TriggerEvents { audio_impacts: 2, ..Default::default() }, at);
        st.retrieved(at, &StageMs { preprocess: 1.0, encode: 10.0, fuse: 0.5, search: 0.25 }, true);
        st.retrieved(at, &StageMs { preprocess: 3.0, encode: 30.0, fuse: 1.5, search: 0.75 }, false);
        let l: BTreeMap<Stage, Option<Percentiles>> = st.latencies(at).into_iter().collect();
        assert_eq!(l[&Stage::Decode].unwrap().max, 2.0);
        assert_eq!((l[&Stage::Encode].unwrap().p50, l[&Stage::Encode].unwrap().max), (10.0, 30.0));
        assert_eq!(l[&Stage::Search].unwrap().count, 2);
        assert_eq!((st.touch_contacts, st.audio_impacts, st.retrievals, st.unknown_results), (1, 2, 2, 1));
        assert_eq!(st.received["audio"], 1);
    }
}
