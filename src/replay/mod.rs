//! Offline replay of a recorded bag through the retrieval pipeline
//! (`vat-cmr bag eval`): the same latest-sample slots, onset detectors and
//! engine as the node, driven by the bag's log times instead of a clock, so it
//! is deterministic and runs as fast as the machine allows. No DDS here.
//!
//! Triggers. `Every`: each camera frame is a vision query, each tactile frame a
//! touch query, each `/audio_clip` an audio query; a pair query is triggered by
//! its first modality (vision, then touch) and takes the latest sample of the
//! other. `Onset`: as the node does live, touch queries on contact onsets,
//! audio queries once `audio_window_s` of sound after an impact onset has
//! arrived (and on each `/audio_clip`), vision queries at most
//! `vision_rate_hz` times a second of log time. PCM streams (`/audio`,
//! `/audio_stamped`) are always onset-triggered: a chunk is not a sample.

pub mod truth;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::bag::{Bag, BagError, DecodeStats};
use crate::ros::engine::{Engine, EngineError, Modality, QueryConfig, QueryInputs, RetrievalOutput};
use crate::ros::onset::{AudioOnset, TouchOnset};
use crate::ros::params::NodeParams;
use crate::ros::sample::{self, AudioSamples};
use crate::ros::slots::{crop_at_onset, Slots, Stamped, VisionMsg};
use crate::wire::{Header, SensorMessage};

pub use truth::{Truth, TruthError, TRUTH_TYPE};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Trigger {
    Every,
    Onset,
}

/// Which topics carry which stream (the node's defaults, absolute).
#[derive(Clone, Debug)]
pub struct ReplayTopics {
    pub camera: String,
    pub camera_compressed: String,
    pub tactile: String,
    pub audio: String,
    pub audio_stamped: String,
    pub audio_info: String,
    pub audio_clip: String,
    pub truth: String,
}

impl Default for ReplayTopics {
    fn default() -> Self {
        ReplayTopics {
            camera: "/camera/image_raw".into(),
            camera_compressed: "/camera/image_raw/compressed".into(),
            tactile: "/tactile/image_raw".into(),
            audio: "/audio".into(),
            audio_stamped: "/audio_stamped".into(),
            audio_info: "/audio_info".into(),
            audio_clip: "/audio_clip".into(),
            truth: "/vat_cmr/truth".into(),
        }
    }
}

#[derive(Clone, Debug)]
pub struct ReplayOptions {
    pub configs: Vec<QueryConfig>,
    pub trigger: Trigger,
    /// Matches per query (0: the `top_k` parameter).
    pub k: usize,
    /// Audio format of /audio, onset thresholds, windows, max age, vision rate.
    pub params: NodeParams,
    pub topics: ReplayTopics,
}

/// One retrieval of the replay.
#[derive(Clone, Debug, Serialize)]
pub struct ReplayResult {
    /// Stamp of the triggering sample's header (its log time if it has none), ns.
    pub stamp_ns: i64,
    /// Log time of the message that completed the query, ns.
    pub log_time_ns: u64,
    pub configuration: String,
    pub object_ids: Vec<String>,
    pub gallery_ids: Vec<u32>,
    pub distances: Vec<f32>,
    pub inference_ms: f32,
    /// The object shown then, when the ground truth is known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<String>,
}

/// Accuracy (top-1) and MAP@k of one configuration over the queries with a known truth.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ConfigScore {
    pub queries: usize,
    pub with_truth: usize,
    pub top1_correct: usize,
    pub accuracy: f64,
    pub map_at_k: f64,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct ReplaySummary {
    pub messages: u64,
    pub decode: DecodeCounts,
    /// Queries that could not run (a missing modality, a bad sample), per reason.
    pub skipped_queries: BTreeMap<String, u64>,
    pub scores: BTreeMap<String, ConfigScore>,
    pub k: usize,
    /// Log time covered by the bag, s.
    pub bag_seconds: f64,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct DecodeCounts {
    pub decoded: u64,
    pub unknown_types: BTreeMap<String, u64>,
    pub malformed: BTreeMap<String, u64>,
}

impl From<&DecodeStats> for DecodeCounts {
    fn from(s: &DecodeStats) -> Self {
        DecodeCounts { decoded: s.decoded, unknown_types: s.unknown_types.clone(), malformed: s.malformed.clone() }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(transparent)]
    Bag(#[from] BagError),
    #[error("configuration {0} is not served by the loaded models")]
    Unserved(String),
    #[error("no configurations to evaluate")]
    NoConfigurations,
    #[error("the gallery is empty")]
    EmptyGallery,
}

/// The modality whose messages trigger `c` in `Every` mode.
fn trigger_modality(c: &QueryConfig) -> Modality {
    c.query.modalities()[0]
}

struct State<'a> {
    engine: &'a dyn Engine,
    opts: &'a ReplayOptions,
    k: usize,
    counts: BTreeMap<String, usize>,
    slots: Slots,
    touch_onset: TouchOnset,
    audio_onset: AudioOnset,
    pending_audio_onset: Option<(u64, Header, u64)>,
    audio_format: (u8, u32, String),
    last_vision_query: Option<u64>,
    base: Instant,
    first_log_ns: Option<u64>,
    truth: Truth,
    summary: ReplaySummary,
}

impl State<'_> {
    fn at(&mut self, log_ns: u64) -> Instant {
        let first = *self.first_log_ns.get_or_insert(log_ns);
        self.base + Duration::from_nanos(log_ns.saturating_sub(first))
    }

    fn skip(&mut self, why: String) {
        *self.summary.skipped_queries.entry(why).or_default() += 1;
    }

    /// Completes `inputs` with the latest samples of the config's other query modalities.
    fn complete(&self, c: &QueryConfig, inputs: QueryInputs, now: Instant) -> Result<QueryInputs, EngineError> {
        let p = &self.opts.params;
        self.slots.complete(c.query, inputs, now, Duration::from_secs_f64(p.max_sample_age_s), p.audio_window_s)
    }

    fn query(&mut self, c: &QueryConfig, inputs: QueryInputs, now: Instant, stamp_ns: i64, log_ns: u64, sink: &mut dyn FnMut(&ReplayResult, &RetrievalOutput)) {
        let inputs = match self.complete(c, inputs, now) {
            Ok(i) => i,
            Err(e) => return self.skip(format!("{}: {e}", c.name())),
        };
        let out = match self.engine.retrieve(&inputs, c, self.k, false) {
            Ok(o) => o,
            Err(e) => return self.skip(format!("{}: {e}", c.name())),
        };
        let truth = self.truth.at(log_ns);
        let r = ReplayResult {
            stamp_ns,
            log_time_ns: log_ns,
            configuration: c.name(),
            object_ids: out.matches.iter().map(|m| m.object_id.clone()).collect(),
            gallery_ids: out.matches.iter().map(|m| m.gallery_id).collect(),
            distances: out.matches.iter().map(|m| m.distance).collect(),
            inference_ms: out.inference_ms,
            truth: truth.clone(),
        };
        let score = self.summary.scores.entry(c.name()).or_default();
        score.queries += 1;
        if let Some(t) = &truth {
            let rel: Vec<bool> = r.object_ids.iter().map(|id| id == t).collect();
            score.with_truth += 1;
            score.top1_correct += rel.first().copied().unwrap_or(false) as usize;
            // running sums; normalised in `finish`
            score.map_at_k += crate::eval::ap_at_k(&rel, self.k, self.counts.get(t).copied().unwrap_or(0));
        }
        sink(&r, &out);
    }

    fn configs_for(&self, m: Modality) -> Vec<QueryConfig> {
        self.opts.configs.iter().filter(|c| trigger_modality(c) == m).cloned().collect()
    }

    fn on_vision(&mut self, msg: VisionMsg, log_ns: u64, sink: &mut dyn FnMut(&ReplayResult, &RetrievalOutput)) {
        let now = self.at(log_ns);
        let stamp = stamp_or(msg.header(), log_ns);
        let due = match self.opts.trigger {
            Trigger::Every => true,
            Trigger::Onset => {
                let rate = self.opts.params.vision_rate_hz;
                let due = rate > 0.0 && self.last_vision_query.is_none_or(|l| (log_ns.saturating_sub(l)) as f64 / 1e9 >= 1.0 / rate);
                if due {
                    self.last_vision_query = Some(log_ns);
                }
                due
            }
        };
        // Decoded only when queried (a 640x480 frame at 30 Hz is most of the bag).
        let frame = if due || matches!(msg, VisionMsg::Compressed(_)) {
            match msg.decode() {
                Ok(f) => Some(f),
                Err(e) => return self.skip(format!("camera frame: {e}")),
            }
        } else {
            match &msg {
                VisionMsg::Raw(i) => match sample::check_image(i) {
                    Ok(()) => None,
                    Err(e) => return self.skip(format!("camera frame: {e}")),
                },
                VisionMsg::Compressed(_) => None,
            }
        };
        self.slots.vision = Some(Stamped { at: now, value: msg });
        if let (true, Some(frame)) = (due, frame) {
            for c in self.configs_for(Modality::Vision) {
                self.query(&c, QueryInputs { vision: Some(frame.clone()), ..Default::default() }, now, stamp, log_ns, sink);
            }
        }
    }

    fn on_touch(&mut self, img: crate::wire::Image, log_ns: u64, sink: &mut dyn FnMut(&ReplayResult, &RetrievalOutput)) {
        let now = self.at(log_ns);
        let stamp = stamp_or(&img.header, log_ns);
        let frame = match sample::image_from_msg(&img) {
            Ok(f) => f,
            Err(e) => return self.skip(format!("tactile frame: {e}")),
        };
        self.slots.touch = Some(Stamped { at: now, value: img });
        let secs = log_ns.saturating_sub(self.first_log_ns.unwrap_or(log_ns)) as f64 / 1e9;
        let p = &self.opts.params;
        self.touch_onset.threshold = p.touch_onset_threshold as f32;
        self.touch_onset.alpha = p.touch_background_alpha as f32;
        self.touch_onset.refractory_s = p.onset_refractory_s;
        let onset = self.touch_onset.update(&frame, secs);
        if self.opts.trigger == Trigger::Every || onset {
            for c in self.configs_for(Modality::Touch) {
                self.query(&c, QueryInputs { touch: Some(frame.clone()), ..Default::default() }, now, stamp, log_ns, sink);
            }
        }
    }

    fn on_pcm(&mut self, data: &[u8], header: Header, log_ns: u64, sink: &mut dyn FnMut(&ReplayResult, &RetrievalOutput)) {
        let now = self.at(log_ns);
        let (channels, rate, encoding) = self.audio_format.clone();
        let a = match sample::audio_from_pcm(data, &encoding, channels, rate) {
            Ok(a) => a,
            Err(e) => return self.skip(format!("audio chunk: {e}")),
        };
        let p = &self.opts.params;
        if self.audio_onset.sample_rate_hz() != a.sample_rate_hz {
            self.audio_onset = AudioOnset::new(a.sample_rate_hz, p.audio_onset_ratio as f32, p.audio_onset_min_rms as f32, p.onset_refractory_s);
        }
        let window = (p.audio_window_s * a.sample_rate_hz as f64) as usize;
        let onsets = self.audio_onset.update(&a.samples);
        if self.slots.audio.sample_rate_hz != a.sample_rate_hz {
            self.pending_audio_onset = None;
            self.slots.last_audio_onset = None;
        }
        self.slots.audio.push(&a, now, header.clone());
        if let Some(&o) = onsets.last() {
            self.slots.last_audio_onset = Some(o);
            self.pending_audio_onset = Some((o, header, log_ns));
        }
        let ready = self.pending_audio_onset.as_ref().is_some_and(|(o, _, _)| self.slots.audio.end() >= o + window as u64);
        if !ready {
            return;
        }
        let (o, h, onset_log) = self.pending_audio_onset.take().expect("checked above");
        let Some(clip) = self.slots.audio.window(o, window) else { return };
        let stamp = stamp_or(&h, onset_log);
        for c in self.configs_for(Modality::Audio) {
            self.query(&c, QueryInputs { audio: Some(clip.clone()), ..Default::default() }, now, stamp, log_ns, sink);
        }
    }

    fn on_clip(&mut self, clip: crate::wire::AudioClip, log_ns: u64, sink: &mut dyn FnMut(&ReplayResult, &RetrievalOutput)) {
        let now = self.at(log_ns);
        let a = match sample::audio_from_clip(&clip) {
            Ok(a) => a,
            Err(e) => return self.skip(format!("audio clip: {e}")),
        };
        self.slots.clip = Some(Stamped { at: now, value: a.clone() });
        let window = (self.opts.params.audio_window_s * a.sample_rate_hz as f64) as usize;
        let q: AudioSamples = crop_at_onset(&a, window);
        let stamp = stamp_or(&clip.header, log_ns);
        for c in self.configs_for(Modality::Audio) {
            self.query(&c, QueryInputs { audio: Some(q.clone()), ..Default::default() }, now, stamp, log_ns, sink);
        }
    }
}

fn stamp_or(h: &Header, log_ns: u64) -> i64 {
    let s = h.stamp.as_nanos();
    if s > 0 {
        s
    } else {
        log_ns as i64
    }
}

/// Replays `bag` through `engine`; `sink` sees every retrieval in log-time order.
/// `truth` is the ground truth from a file (else the bag's truth topic is used).
pub fn run(
    bag: &Bag,
    engine: &dyn Engine,
    opts: &ReplayOptions,
    truth: Option<Truth>,
    sink: &mut dyn FnMut(&ReplayResult, &RetrievalOutput),
) -> Result<ReplaySummary, ReplayError> {
    if opts.configs.is_empty() {
        return Err(ReplayError::NoConfigurations);
    }
    let served = engine.configurations();
    if let Some(c) = opts.configs.iter().find(|c| !served.contains(c)) {
        return Err(ReplayError::Unserved(c.name()));
    }
    if engine.gallery_len() == 0 {
        return Err(ReplayError::EmptyGallery);
    }
    let p = &opts.params;
    let k = if opts.k == 0 { p.top_k as usize } else { opts.k }.min(engine.gallery_len());
    let from_file = truth.is_some();
    let mut st = State {
        engine,
        opts,
        k,
        counts: engine.object_counts(),
        slots: Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s),
        touch_onset: TouchOnset::new(p.touch_onset_threshold as f32, p.touch_background_alpha as f32, p.onset_refractory_s),
        audio_onset: AudioOnset::new(p.audio_sample_rate_hz, p.audio_onset_ratio as f32, p.audio_onset_min_rms as f32, p.onset_refractory_s),
        pending_audio_onset: None,
        audio_format: (p.audio_channels, p.audio_sample_rate_hz, p.audio_encoding.clone()),
        last_vision_query: None,
        base: Instant::now(),
        first_log_ns: None,
        truth: truth.unwrap_or_default(),
        summary: ReplaySummary { k, ..Default::default() },
    };
    let t = &opts.topics;
    let mut stats = DecodeStats::default();
    let (mut first, mut last) = (None, 0u64);
    // Reading and decompressing overlap with the retrieval on a second thread.
    for raw in bag.messages_read_ahead(64 << 20) {
        let raw = raw?;
        st.summary.messages += 1;
        first.get_or_insert(raw.log_time_ns);
        last = last.max(raw.log_time_ns);
        let log_ns = raw.log_time_ns;
        if &*raw.topic == t.truth.as_str() {
            if !from_file {
                match truth::decode_string(&raw.type_name, &raw.data) {
                    Ok(id) => st.truth.push(log_ns, id),
                    Err(e) => {
                        *stats.malformed.entry(raw.topic.to_string()).or_default() += 1;
                        stats.first_errors.entry(raw.topic.to_string()).or_insert(e.to_string());
                    }
                }
            }
            continue;
        }
        let msg = match SensorMessage::decode(&raw.type_name, &raw.data) {
            Ok(Some(m)) => {
                stats.decoded += 1;
                m
            }
            Ok(None) => {
                *stats.unknown_types.entry(raw.type_name.to_string()).or_default() += 1;
                continue;
            }
            Err(e) => {
                *stats.malformed.entry(raw.topic.to_string()).or_default() += 1;
                stats.first_errors.entry(raw.topic.to_string()).or_insert(e.to_string());
                continue;
            }
        };
        let topic = &*raw.topic;
        match msg {
            SensorMessage::Image(i) if topic == t.camera => st.on_vision(VisionMsg::Raw(i), log_ns, sink),
            SensorMessage::CompressedImage(c) if topic == t.camera_compressed => st.on_vision(VisionMsg::Compressed(c), log_ns, sink),
            SensorMessage::Image(i) if topic == t.tactile => st.on_touch(i, log_ns, sink),
            SensorMessage::AudioData(a) if topic == t.audio => st.on_pcm(&a.data, Header::default(), log_ns, sink),
            SensorMessage::AudioDataStamped(a) if topic == t.audio_stamped => st.on_pcm(&a.audio.data, a.header, log_ns, sink),
            SensorMessage::AudioInfo(i) if topic == t.audio_info => {
                if let Some(f) = crate::ros::sample::audio_format_from_info(&i) {
                    st.audio_format = f;
                }
            }
            SensorMessage::AudioClip(c) if topic == t.audio_clip => st.on_clip(c, log_ns, sink),
            other => *stats.unknown_types.entry(format!("{} on {topic}", other.type_name())).or_default() += 1,
        }
    }
    st.summary.decode = DecodeCounts::from(&stats);
    st.summary.bag_seconds = first.map_or(0.0, |f| (last - f) as f64 / 1e9);
    for s in st.summary.scores.values_mut() {
        if s.with_truth > 0 {
            s.accuracy = s.top1_correct as f64 / s.with_truth as f64;
            s.map_at_k /= s.with_truth as f64;
        }
    }
    Ok(st.summary)
}
