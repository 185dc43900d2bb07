//! Offline replay of a recorded bag through the retrieval pipeline
//! (`vat-cmr bag eval`): the live layer's slots, triggers and engine, as the
//! node uses them, driven by the bag's log times instead of a clock, so it is
//! deterministic and runs as fast as the machine allows. No DDS here.
//!
//! The replay is a loop over a bag's messages into the node's driver,
//! `live::session`: which messages trigger which queries is decided there
//! (modes `Every` and `Onset`). With no configurations given, they are the
//! node's `*_configuration` parameters, each triggered by the modality its
//! parameter names, as in the node; a configuration given explicitly is
//! triggered by its first query modality (vision, then touch, then audio).
//! A pair query takes the latest sample of its other modality.

use std::collections::BTreeMap;
use std::time::Duration;

use serde::Serialize;

use crate::bag::{Bag, BagError, DecodeStats};
use crate::live::engine::{Engine, QueryOptions, RetrievalOutput};
use crate::live::params::NodeParams;
use crate::live::session::{self, Arrival, FeedError, Session, Stream};
use crate::live::triggers::{Job, TriggerMode};
use crate::live::truth::{self, Truth};
use crate::modality::Configuration;
use crate::wire::{SensorMessage, Time};

/// Which topics carry which stream (the node's defaults, absolute).
#[derive(Clone, Debug)]
pub struct ReplayTopics {
    pub camera: String,
    pub camera_compressed: String,
    /// One per `tactile_topics` entry, in order.
    pub tactile: Vec<String>,
    pub audio: String,
    pub audio_stamped: String,
    pub audio_info: String,
    pub audio_clip: String,
    pub truth: String,
}

impl Default for ReplayTopics {
    fn default() -> Self {
        ReplayTopics::of(&NodeParams::default())
    }
}

impl ReplayTopics {
    /// The topics the node reads with parameters `p` (its `tactile_topics`), absolute.
    pub fn of(p: &NodeParams) -> Self {
        use crate::live::topics::{self, absolute};
        ReplayTopics {
            camera: absolute(topics::CAMERA),
            camera_compressed: absolute(topics::CAMERA_COMPRESSED),
            tactile: p.tactile_topics.iter().map(|t| absolute(t)).collect(),
            audio: absolute(topics::AUDIO),
            audio_stamped: absolute(topics::AUDIO_STAMPED),
            audio_info: absolute(topics::AUDIO_INFO),
            audio_clip: absolute(topics::AUDIO_CLIP),
            truth: topics::TRUTH.into(),
        }
    }

    /// The stream `topic` carries (None: not a sensor topic of the node).
    fn stream(&self, topic: &str) -> Option<Stream> {
        if let Some(i) = self.tactile.iter().position(|t| t == topic) {
            return Some(Stream::Tactile(i as u8));
        }
        [
            (&self.camera, Stream::Camera),
            (&self.camera_compressed, Stream::CameraCompressed),
            (&self.audio, Stream::Audio),
            (&self.audio_stamped, Stream::AudioStamped),
            (&self.audio_info, Stream::AudioInfo),
            (&self.audio_clip, Stream::AudioClip),
        ]
        .into_iter()
        .find_map(|(t, s)| (t == topic).then_some(s))
    }
}

#[derive(Clone, Debug)]
pub struct ReplayOptions {
    /// Configurations to evaluate, each triggered by its first query
    /// modality; empty: the node's `*_configuration` parameters, as the node
    /// triggers them.
    pub configs: Vec<Configuration>,
    pub trigger: TriggerMode,
    /// Matches per query (0: the `top_k` parameter).
    pub k: usize,
    /// Audio format of /audio, onset thresholds, windows, max age, vision rate.
    pub params: NodeParams,
    pub topics: ReplayTopics,
}

/// One retrieval of the replay: the node's result, with the log time of the
/// message that completed the query and the object shown then. Its JSON line
/// (`bag eval --out`) has the fields `stamp_ns` (the triggering sample's
/// header stamp, or its log time when it has none), `log_time_ns`,
/// `configuration`, `object_ids`, `gallery_ids`, `distances`,
/// `inference_ms`, `known`, `evidence`, `touch_topics` (when the query had touch)
/// and, when the truth is known, `truth`.
#[derive(Clone, Debug)]
pub struct ReplayRecord<'a> {
    pub result: &'a RetrievalOutput,
    pub log_time_ns: u64,
    pub truth: Option<String>,
}

impl Serialize for ReplayRecord<'_> {
    fn serialize<S: serde::Serializer>(&self, ser: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let r = self.result;
        let mut m = ser.serialize_map(None)?;
        m.serialize_entry("stamp_ns", &r.header.stamp.as_nanos())?;
        m.serialize_entry("log_time_ns", &self.log_time_ns)?;
        m.serialize_entry("configuration", &r.config.name())?;
        m.serialize_entry("object_ids", &r.matches.iter().map(|x| x.object_id.as_str()).collect::<Vec<_>>())?;
        m.serialize_entry("gallery_ids", &r.matches.iter().map(|x| x.gallery_id).collect::<Vec<_>>())?;
        m.serialize_entry("distances", &r.matches.iter().map(|x| x.distance).collect::<Vec<_>>())?;
        m.serialize_entry("inference_ms", &r.inference_ms)?;
        m.serialize_entry("known", &r.known)?;
        m.serialize_entry("evidence", r.evidence.name())?;
        if !r.touch_topics.is_empty() {
            m.serialize_entry("touch_topics", &r.touch_topics)?;
        }
        if let Some(t) = &self.truth {
            m.serialize_entry("truth", t)?;
        }
        m.end()
    }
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
    #[error(transparent)]
    Config(#[from] session::ConfigError),
    #[error("no configurations to evaluate")]
    NoConfigurations,
    #[error("the gallery is empty")]
    EmptyGallery,
}

/// Where each result goes.
type Sink<'a> = &'a mut dyn FnMut(&ReplayRecord);

/// The replay's state: the node's session, driven by log time.
struct State<'a> {
    engine: &'a Engine,
    opts: &'a ReplayOptions,
    k: usize,
    counts: BTreeMap<String, usize>,
    session: Session,
    first_log_ns: Option<u64>,
    truth: Truth,
    summary: ReplaySummary,
}

impl State<'_> {
    fn skip(&mut self, why: String) {
        *self.summary.skipped_queries.entry(why).or_default() += 1;
    }

    fn query(&mut self, job: Job, log_ns: u64, sink: Sink) {
        let c = &job.config;
        let mut out = match self.engine.retrieve(&job.inputs, c, &QueryOptions::from_params(&self.opts.params, self.k, false)) {
            Ok(o) => o,
            Err(e) => return self.skip(format!("{}: {e}", c.name())),
        };
        let first = self.first_log_ns.unwrap_or(log_ns);
        out.header = job.header;
        out.touch_topics = job.touch_topics;
        if out.header.stamp.as_nanos() <= 0 {
            out.header.stamp = Time::from_nanos((first + job.at.as_nanos() as u64) as i64);
        }
        let truth = self.truth.at(log_ns);
        let score = self.summary.scores.entry(c.name()).or_default();
        score.queries += 1;
        if let Some(t) = &truth {
            let rel: Vec<bool> = out.matches.iter().map(|m| &m.object_id == t).collect();
            score.with_truth += 1;
            score.top1_correct += rel.first().copied().unwrap_or(false) as usize;
            // running sums; normalised in `finish`
            score.map_at_k += crate::eval::ap_at_k(&rel, self.k, self.counts.get(t).copied().unwrap_or(0));
        }
        sink(&ReplayRecord { result: &out, log_time_ns: log_ns, truth });
    }

    /// Feeds one decoded sensor message on `topic` to the session and runs what is due.
    fn on_message(&mut self, msg: SensorMessage, topic: &str, log_ns: u64, stats: &mut DecodeStats, sink: Sink) {
        let Some(stream) = self.opts.topics.stream(topic) else {
            *stats.unknown_types.entry(format!("{} on {topic}", msg.type_name())).or_default() += 1;
            return;
        };
        let at = Arrival { now: at(&mut self.first_log_ns, log_ns), stamp: Time::from_nanos(log_ns as i64) };
        let fed = match self.session.feed(stream, msg, at, &self.opts.params) {
            Ok(fed) => fed,
            // as before the session: an audio format the node cannot decode is ignored
            Err(FeedError::AudioFormat(_)) => return,
            Err(e @ FeedError::WrongType { .. }) => {
                *stats.unknown_types.entry(format!("{e} ({topic})")).or_default() += 1;
                return;
            }
            Err(e) => return self.skip(e.to_string()),
        };
        for job in fed.due {
            match job {
                Ok(job) => self.query(job, log_ns, sink),
                Err(e) => self.skip(e.to_string()),
            }
        }
    }
}

/// Log time since the first sensor message (the live layer's clock).
fn at(first_log_ns: &mut Option<u64>, log_ns: u64) -> Duration {
    let first = *first_log_ns.get_or_insert(log_ns);
    Duration::from_nanos(log_ns.saturating_sub(first))
}

/// Checks the options against the engine; the number of matches per query.
fn check(engine: &Engine, opts: &ReplayOptions, configs: &[(crate::modality::Modality, Configuration)]) -> Result<usize, ReplayError> {
    if configs.is_empty() {
        return Err(ReplayError::NoConfigurations);
    }
    let served = engine.configurations();
    if let Some((_, c)) = configs.iter().find(|(_, c)| !served.contains(c)) {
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
    let configs = match opts.configs.as_slice() {
        [] => session::continuous_configs(&opts.params, &engine.configurations())?,
        explicit => session::first_query_triggers(explicit),
    };
    let k = check(engine, opts, &configs)?;
    let from_file = truth.is_some();
    let mut st = State {
        engine,
        opts,
        k,
        counts: engine.object_counts(),
        session: Session::new(opts.trigger, configs, engine.configurations(), &opts.params, engine.vision_input()),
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
    // a contact still held for query_window_s at the end of the bag goes out, at its own time
    for job in st.session.tick(None, &opts.params) {
        match job {
            Ok(job) => {
                let log_ns = st.first_log_ns.unwrap_or(0) + job.at.as_nanos() as u64;
                st.query(job, log_ns, sink)
            }
            Err(e) => st.skip(e.to_string()),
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
