//! `vat-cmr bag play`: publishes a recorded bag's messages over DDS with their
//! original timing (scaled by a rate), like `ros2 bag play`, so a running node
//! consumes it as live input. Messages of the types the node consumes (and the
//! ground-truth String topic) are re-published; others are counted and skipped.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use ros2_client::{MessageTypeName, Publisher};
use serde::{Deserialize, Serialize};

use super::node::NodeError;
use super::peer::Peer;
use super::qos::{latched_qos, reliable_qos, sensor_qos};
use super::topics;
use crate::bag::Bag;
use crate::live::truth::{decode_string, TRUTH_TYPE};
use crate::wire::{AudioClip, AudioData, AudioDataStamped, AudioInfo, Clock, CompressedImage, Image, SensorMessage, Time, WireMessage};

/// std_msgs/msg/String (the ground-truth topic).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

#[derive(Clone, Debug)]
pub struct PlayOptions {
    pub rate: f64,
    pub looped: bool,
    /// `from:=to` topic renames, applied to the bag's topic names.
    pub remaps: Vec<(String, String)>,
    /// Only these topics (bag names, before remapping); empty = all.
    pub topics: Vec<String>,
    /// Wait this long for the first reader of each topic before starting.
    pub wait_for_readers: Duration,
    /// Publish `/clock` from the bag's log time at this rate, like `ros2 bag
    /// play --clock`, so nodes with `use_sim_time` run in bag time (None: no clock).
    pub clock_hz: Option<f64>,
}

impl Default for PlayOptions {
    fn default() -> Self {
        PlayOptions { rate: 1.0, looped: false, remaps: Vec::new(), topics: Vec::new(), wait_for_readers: Duration::from_secs(5), clock_hz: None }
    }
}

#[derive(Clone, Debug, Default)]
pub struct PlaySummary {
    pub published: u64,
    /// Not re-published: unknown types or undecodable bytes, per topic.
    pub skipped: BTreeMap<String, u64>,
    pub loops: u64,
}

enum Pub {
    Image(Publisher<Image>),
    Compressed(Publisher<CompressedImage>),
    Audio(Publisher<AudioData>),
    AudioStamped(Publisher<AudioDataStamped>),
    Info(Publisher<AudioInfo>),
    Clip(Publisher<AudioClip>),
    Truth(Publisher<StringMsg>),
}

fn publisher_for(peer: &mut Peer, topic: &str, type_name: &str) -> Result<Option<Pub>, NodeError> {
    let ty = crate::wire::sensor::normalize_type_name(type_name);
    Ok(Some(match ty.as_ref() {
        Image::TYPE_NAME => Pub::Image(peer.publisher(topic, topics::image_type(), sensor_qos())?),
        CompressedImage::TYPE_NAME => Pub::Compressed(peer.publisher(topic, topics::compressed_type(), sensor_qos())?),
        AudioData::TYPE_NAME => Pub::Audio(peer.publisher(topic, topics::audio_type(), sensor_qos())?),
        AudioDataStamped::TYPE_NAME => Pub::AudioStamped(peer.publisher(topic, topics::audio_stamped_type(), sensor_qos())?),
        AudioInfo::TYPE_NAME => Pub::Info(peer.publisher(topic, topics::audio_info_type(), latched_qos())?),
        AudioClip::TYPE_NAME => Pub::Clip(peer.publisher(topic, topics::audio_clip_type(), sensor_qos())?),
        TRUTH_TYPE => Pub::Truth(peer.publisher(topic, MessageTypeName::new("std_msgs", "String"), reliable_qos())?),
        _ => return Ok(None),
    }))
}

fn publish(p: &Pub, type_name: &str, data: &[u8]) -> Result<(), String> {
    if let Pub::Truth(w) = p {
        let s = decode_string(type_name, data).map_err(|x| x.to_string())?;
        return w.publish(StringMsg { data: s }).map_err(|x| format!("{x:?}"));
    }
    let m = SensorMessage::decode(type_name, data).map_err(|x| x.to_string())?.ok_or("unknown type")?;
    match (p, m) {
        (Pub::Image(w), SensorMessage::Image(m)) => w.publish(m).map_err(|x| format!("{x:?}")),
        (Pub::Compressed(w), SensorMessage::CompressedImage(m)) => w.publish(m).map_err(|x| format!("{x:?}")),
        (Pub::Audio(w), SensorMessage::AudioData(m)) => w.publish(m).map_err(|x| format!("{x:?}")),
        (Pub::AudioStamped(w), SensorMessage::AudioDataStamped(m)) => w.publish(m).map_err(|x| format!("{x:?}")),
        (Pub::Info(w), SensorMessage::AudioInfo(m)) => w.publish(m).map_err(|x| format!("{x:?}")),
        (Pub::Clip(w), SensorMessage::AudioClip(m)) => w.publish(m).map_err(|x| format!("{x:?}")),
        _ => Err("type changed within the topic".to_string()),
    }
}

/// `/clock` from log time, at most `hz` times a second of log time (and
/// always before the first message).
struct BagClock {
    publisher: Publisher<Clock>,
    period_ns: u64,
    last_ns: Option<u64>,
}

impl BagClock {
    fn new(peer: &mut Peer, hz: f64) -> Result<BagClock, NodeError> {
        if !(hz > 0.0 && hz.is_finite()) {
            return Err(NodeError::Invalid { name: "clock", message: format!("{hz} Hz must be a positive number") });
        }
        let publisher = peer.publisher(topics::CLOCK, topics::clock_type(), reliable_qos())?;
        Ok(BagClock { publisher, period_ns: (1e9 / hz) as u64, last_ns: None })
    }

    /// Publishes `log_ns` when a clock message is due; a loop restarts it.
    fn tick(&mut self, log_ns: u64) {
        if self.last_ns.is_some_and(|l| log_ns >= l && log_ns - l < self.period_ns) {
            return;
        }
        self.last_ns = Some(log_ns);
        if let Err(e) = self.publisher.publish(Clock { clock: Time::from_nanos(log_ns as i64) }) {
            log::warn!("/clock: {e:?}");
        }
    }
}

fn remap(name: &str, remaps: &[(String, String)]) -> String {
    remaps.iter().find(|(f, _)| f == name).map(|(_, t)| t.clone()).unwrap_or_else(|| name.to_string())
}

/// Plays `bag` until it ends (or forever with `looped`) or `stop` is set.
pub fn play(peer: &mut Peer, bag: &Bag, o: &PlayOptions, stop: &AtomicBool) -> Result<PlaySummary, NodeError> {
    if !(o.rate > 0.0 && o.rate.is_finite()) {
        return Err(NodeError::Invalid { name: "rate", message: format!("{} must be a positive number", o.rate) });
    }
    let mut pubs: BTreeMap<String, Option<Pub>> = BTreeMap::new();
    let mut summary = PlaySummary::default();
    // Publishers first (from metadata.yaml, else from a first pass), so that
    // readers can match before the clock starts.
    let mut topics: Vec<(String, String)> = match &bag.info {
        Some(info) => info.topics_with_message_count.iter().map(|t| (t.topic_metadata.name.clone(), t.topic_metadata.type_name.clone())).collect(),
        None => {
            let mut seen = BTreeMap::new();
            for raw in bag.messages().flatten() {
                seen.entry(raw.topic.to_string()).or_insert_with(|| raw.type_name.to_string());
            }
            seen.into_iter().collect()
        }
    };
    topics.retain(|(name, _)| o.topics.is_empty() || o.topics.contains(name));
    for (name, type_name) in &topics {
        let p = publisher_for(peer, &remap(name, &o.remaps), type_name)?;
        pubs.insert(name.clone(), p);
    }
    let mut clock = o.clock_hz.map(|hz| BagClock::new(peer, hz)).transpose()?;
    let waited = Instant::now();
    if let Some(c) = &clock {
        let _ = peer.wait_for_reader(&c.publisher, o.wait_for_readers);
    }
    for p in pubs.values().flatten() {
        let left = o.wait_for_readers.saturating_sub(waited.elapsed());
        let _ = match p {
            Pub::Image(w) => peer.wait_for_reader(w, left),
            Pub::Compressed(w) => peer.wait_for_reader(w, left),
            Pub::Audio(w) => peer.wait_for_reader(w, left),
            Pub::AudioStamped(w) => peer.wait_for_reader(w, left),
            Pub::Info(w) => peer.wait_for_reader(w, left),
            Pub::Clip(w) => peer.wait_for_reader(w, left),
            Pub::Truth(w) => peer.wait_for_reader(w, left),
        };
    }
    loop {
        let start = Instant::now();
        let mut first: Option<u64> = None;
        for raw in bag.messages() {
            if stop.load(Ordering::Relaxed) {
                return Ok(summary);
            }
            let raw = raw.map_err(|e| NodeError::Invalid { name: "bag", message: e.to_string() })?;
            let Some(slot) = pubs.get(&*raw.topic) else { continue };
            let f = *first.get_or_insert(raw.log_time_ns);
            let due = Duration::from_secs_f64(raw.log_time_ns.saturating_sub(f) as f64 / 1e9 / o.rate);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            if let Some(c) = clock.as_mut() {
                c.tick(raw.log_time_ns);
            }
            let Some(p) = slot else {
                *summary.skipped.entry(raw.topic.to_string()).or_default() += 1;
                continue;
            };
            match publish(p, &raw.type_name, &raw.data) {
                Ok(()) => summary.published += 1,
                Err(e) => {
                    log::warn!("{}: not re-published: {e}", raw.topic);
                    *summary.skipped.entry(raw.topic.to_string()).or_default() += 1;
                }
            }
        }
        summary.loops += 1;
        if !o.looped {
            return Ok(summary);
        }
    }
}
