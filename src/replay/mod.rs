//! Offline replay of a recorded bag through the retrieval pipeline
//! (`vat-cmr bag eval`): the live layer's slots, triggers and engine, as the
//! node uses them, driven by the bag's log times instead of a clock, so it is
//! deterministic and runs as fast as the machine allows. No DDS here.
//!
//! Which messages trigger which queries is `live::triggers` (modes `Every`
//! and `Onset`); a configuration is triggered by its first query modality
//! (vision, then touch, then audio) and a pair query takes the latest sample
//! of its other modality.

use std::collections::BTreeMap;
use std::time::Duration;

use serde::Serialize;

use crate::bag::{Bag, BagError, DecodeStats};
use crate::live::engine::{Engine, RetrievalOutput, UnknownRule};
use crate::live::params::NodeParams;
use crate::live::slots::{Slots, VisionMsg};
use crate::live::triggers::{Due, Dropped, Job, TriggerMode, Triggers};
use crate::live::truth::{self, Truth};
use crate::modality::{Configuration, Modality};
use crate::wire::{Header, SensorMessage};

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
        use crate::live::topics::{self, absolute};
        ReplayTopics {
            camera: absolute(topics::CAMERA),
            camera_compressed: absolute(topics::CAMERA_COMPRESSED),
            tactile: absolute(topics::TACTILE),
            audio: absolute(topics::AUDIO),
            audio_stamped: absolute(topics::AUDIO_STAMPED),
            audio_info: absolute(topics::AUDIO_INFO),
            audio_clip: absolute(topics::AUDIO_CLIP),
            truth: topics::TRUTH.into(),
        }
    }
}

#[derive(Clone, Debug)]
pub struct ReplayOptions {
    pub configs: Vec<Configuration>,
    pub trigger: TriggerMode,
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
    /// False when the best match is farther than the rejection distance.
    pub known: bool,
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

/// The modality whose messages trigger `c`: its first query modality
/// (vision, then touch, then audio).
fn trigger_modality(c: &Configuration) -> Modality {
    c.query.modalities()[0]
}

/// Where each result goes.
type Sink<'a> = &'a mut dyn FnMut(&ReplayResult, &RetrievalOutput);

/// The replay's state: the live layer's slots and triggers, driven by log time.
struct State<'a> {
    engine: &'a Engine,
    opts: &'a ReplayOptions,
    k: usize,
    counts: BTreeMap<String, usize>,
    slots: Slots,
    triggers: Triggers,
    first_log_ns: Option<u64>,
    truth: Truth,
    summary: ReplaySummary,
}

impl State<'_> {
    fn skip(&mut self, why: String) {
        *self.summary.skipped_queries.entry(why).or_default() += 1;
    }

    /// Runs what one sensor message triggered.
    fn run(&mut self, due: Result<Due, Dropped>, log_ns: u64, sink: Sink) {
        let due = match due {
            Ok(d) => d,
            Err(e) => return self.skip(e.to_string()),
        };
        for job in due {
            match job {
                Ok(job) => self.query(job, log_ns, sink),
                Err(e) => self.skip(e.to_string()),
            }
        }
    }

    fn query(&mut self, job: Job, log_ns: u64, sink: Sink) {
        let c = &job.config;
        let out = match self.engine.retrieve(&job.inputs, c, self.k, false, &UnknownRule::from_params(&self.opts.params)) {
            Ok(o) => o,
            Err(e) => return self.skip(format!("{}: {e}", c.name())),
        };
        let first = self.first_log_ns.unwrap_or(log_ns);
        let truth = self.truth.at(log_ns);
        let r = ReplayResult {
            stamp_ns: stamp_or(&job.header, first + job.at.as_nanos() as u64),
            log_time_ns: log_ns,
            configuration: c.name(),
            object_ids: out.matches.iter().map(|m| m.object_id.clone()).collect(),
            gallery_ids: out.matches.iter().map(|m| m.gallery_id).collect(),
            distances: out.matches.iter().map(|m| m.distance).collect(),
            inference_ms: out.inference_ms,
            known: out.known,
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

    /// Feeds one decoded sensor message on `topic` to the triggers.
    fn on_message(&mut self, msg: SensorMessage, topic: &str, log_ns: u64, stats: &mut DecodeStats, sink: Sink) {
        let t = &self.opts.topics;
        let p = &self.opts.params;
        let (s, tr) = (&mut self.slots, &mut self.triggers);
        let due = match msg {
            SensorMessage::Image(i) if topic == t.camera => {
                let now = at(&mut self.first_log_ns, log_ns);
                tr.on_vision(s, VisionMsg::Raw(i), now, p)
            }
            SensorMessage::CompressedImage(c) if topic == t.camera_compressed => {
                let now = at(&mut self.first_log_ns, log_ns);
                tr.on_vision(s, VisionMsg::Compressed(c), now, p)
            }
            SensorMessage::Image(i) if topic == t.tactile => tr.on_touch(s, i, at(&mut self.first_log_ns, log_ns), p),
            SensorMessage::AudioData(a) if topic == t.audio => tr.on_pcm(s, &a.data, Header::default(), at(&mut self.first_log_ns, log_ns), p),
            SensorMessage::AudioDataStamped(a) if topic == t.audio_stamped => tr.on_pcm(s, &a.audio.data, a.header, at(&mut self.first_log_ns, log_ns), p),
            SensorMessage::AudioInfo(i) if topic == t.audio_info => {
                tr.on_audio_info(&i);
                return;
            }
            SensorMessage::AudioClip(c) if topic == t.audio_clip => tr.on_clip(s, c, at(&mut self.first_log_ns, log_ns), p),
            other => {
                *stats.unknown_types.entry(format!("{} on {topic}", other.type_name())).or_default() += 1;
                return;
            }
        };
        self.run(due, log_ns, sink);
    }
}

/// Log time since the first sensor message (the live layer's clock).
fn at(first_log_ns: &mut Option<u64>, log_ns: u64) -> Duration {
    let first = *first_log_ns.get_or_insert(log_ns);
    Duration::from_nanos(log_ns.saturating_sub(first))
}

fn stamp_or(h: &Header, log_ns: u64) -> i64 {
    let s = h.stamp.as_nanos();
    if s > 0 {
        s
    } else {
        log_ns as i64
    }
}

/// Checks the options against the engine; the number of matches per query.
fn check(engine: &Engine, opts: &ReplayOptions) -> Result<usize, ReplayError> {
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
    let k = if opts.k == 0 { opts.params.top_k as usize } else { opts.k };
    Ok(k.min(engine.gallery_len()))
}

/// Counts a message that is not a sensor message the replay reads.
fn count_error(stats: &mut DecodeStats, topic: &str, e: impl std::fmt::Display) {
    *stats.malformed.entry(topic.to_string()).or_default() += 1;
    stats.first_errors.entry(topic.to_string()).or_insert(e.to_string());
}

/// Replays `bag` through `engine`; `sink` sees every retrieval in log-time order.
/// `truth` is the ground truth from a file (else the bag's truth topic is used).
pub fn run(bag: &Bag, engine: &Engine, opts: &ReplayOptions, truth: Option<Truth>, sink: Sink) -> Result<ReplaySummary, ReplayError> {
    let k = check(engine, opts)?;
    let p = &opts.params;
    let from_file = truth.is_some();
    let configs = opts.configs.iter().map(|c| (trigger_modality(c), c.clone())).collect();
    let mut slots = Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s);
    slots.vision_input = engine.vision_input(); // as the node decodes camera frames
    let mut st = State {
        engine,
        opts,
        k,
        counts: engine.object_counts(),
        slots,
        triggers: Triggers::new(opts.trigger, configs, p),
        first_log_ns: None,
        truth: truth.unwrap_or_default(),
        summary: ReplaySummary { k, ..Default::default() },
    };
    let mut stats = DecodeStats::default();
    let (mut first, mut last) = (None, 0u64);
    // Reading and decompressing overlap with the retrieval on a second thread.
    for raw in bag.messages_read_ahead(64 << 20) {
        let raw = raw?;
        st.summary.messages += 1;
        first.get_or_insert(raw.log_time_ns);
        last = last.max(raw.log_time_ns);
        if &*raw.topic == opts.topics.truth.as_str() {
            if !from_file {
                match truth::decode_string(&raw.type_name, &raw.data) {
                    Ok(id) => st.truth.push(raw.log_time_ns, id),
                    Err(e) => count_error(&mut stats, &raw.topic, e),
                }
            }
            continue;
        }
        match SensorMessage::decode(&raw.type_name, &raw.data) {
            Ok(Some(m)) => {
                stats.decoded += 1;
                st.on_message(m, &raw.topic, raw.log_time_ns, &mut stats, sink);
            }
            Ok(None) => *stats.unknown_types.entry(raw.type_name.to_string()).or_default() += 1,
            Err(e) => count_error(&mut stats, &raw.topic, e),
        }
    }
    Ok(finish(st.summary, &stats, first.map_or(0.0, |f| (last - f) as f64 / 1e9)))
}

/// The summary with its decode counts and normalised scores.
fn finish(mut summary: ReplaySummary, stats: &DecodeStats, bag_seconds: f64) -> ReplaySummary {
    summary.decode = DecodeCounts::from(stats);
    summary.bag_seconds = bag_seconds;
    for s in summary.scores.values_mut() {
        if s.with_truth > 0 {
            s.accuracy = s.top1_correct as f64 / s.with_truth as f64;
            s.map_at_k /= s.with_truth as f64;
        }
    }
    summary
}
