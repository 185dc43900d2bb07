//! When a retrieval is due: the one trigger state machine that the node (on
//! its clock) and `bag eval` (on the bag's log time) both drive. Sensor
//! messages go in (a camera frame, a tactile frame, a PCM chunk, a clip, an
//! audio format), due retrievals come out as `Job`s with their inputs
//! completed from the latest-sample slots. No DDS, no engine.
//!
//! Modes. `Onset` (the node, and `bag eval --trigger onset`): touch queries on
//! contact onsets, audio queries once `audio_window_s` of sound after an
//! impact onset has arrived, and on each `/audio_clip`; vision queries at most
//! `vision_rate_hz` times a second. `Every` (`bag eval --trigger every`): each
//! camera frame is a vision query and each tactile frame a touch query. PCM
//! chunks are onset-triggered in both modes: a chunk is not a sample.
//!
//! Time is a `Duration` since the stream started: the node passes its clock
//! (`Instant::elapsed`), replay the log time since the first message.

use std::time::Duration;

use super::engine::{RequestError, SensorData};
use super::params::NodeParams;
use super::sample::{self, AudioFormat, SampleError};
use super::slots::{crop_at_onset, Slots, Stamped, VisionMsg};
use crate::modality::{Configuration, Modality, Side};
use crate::preprocess::onset::{AudioOnset, TouchOnset};
use crate::wire::{AudioClip, AudioInfo, Header, Image};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TriggerMode {
    /// Every camera and tactile frame is a query.
    Every,
    /// Contact and impact onsets, and vision at `vision_rate_hz`.
    Onset,
}

impl std::str::FromStr for TriggerMode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "every" => Ok(TriggerMode::Every),
            "onset" => Ok(TriggerMode::Onset),
            other => Err(format!("--trigger {other}: expected every or onset")),
        }
    }
}

/// A retrieval that is due.
#[derive(Clone, Debug)]
pub struct Job {
    pub config: Configuration,
    /// The triggering sample and the latest samples of the config's other query modalities.
    pub inputs: SensorData,
    /// The triggering sample's header.
    pub header: Header,
    /// When the triggering sample arrived (an impact's: the chunk holding its onset).
    pub at: Duration,
    /// The tactile topics whose frames are the touch query (`tactile_topics`
    /// names; the one that fired first); empty when the query has no touch.
    pub touch_topics: Vec<String>,
}

/// A sensor message that could not be used (nothing is triggered by it).
#[derive(Debug, thiserror::Error)]
#[error("{what}: {source}")]
pub struct Dropped {
    pub what: &'static str,
    #[source]
    pub source: SampleError,
}

/// A due retrieval whose other query modalities are missing or stale.
#[derive(Debug, thiserror::Error)]
#[error("{}: {source}", config.name())]
pub struct Incomplete {
    pub config: Configuration,
    #[source]
    pub source: RequestError,
}

/// What a sensor message did besides its jobs, for the node's statistics
/// (`Triggers::take_events` hands over what happened since the last take).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TriggerEvents {
    /// Time spent decoding messages to samples (None: nothing was decoded).
    pub decode_ms: Option<f32>,
    /// Valid camera frames with no vision query due (the `vision_rate_hz` cap).
    pub rate_capped: u32,
    /// Contact onsets detected.
    pub touch_contacts: u32,
    /// Impact onsets detected.
    pub audio_impacts: u32,
}

/// `f()` and the milliseconds it took.
fn timed<T>(f: impl FnOnce() -> T) -> (T, f32) {
    let t0 = std::time::Instant::now();
    let out = f();
    (out, crate::pipeline::ms_since(t0))
}

/// What one sensor message triggered, per configuration in order.
pub type Due = Vec<Result<Job, Incomplete>>;

/// A rate cap that schedules against the nominal period (the generic cell
/// rate algorithm, a token bucket of capacity 1 with a slack): a frame is
/// admitted unless it comes more than `slack` before its slot, the
/// theoretical time of the next frame; the slot then moves one period on
/// from the later of itself and the frame's time less the slack, so a frame
/// up to `slack` late keeps the schedule too. `slack` is a period, at most
/// `MAX_SLACK`. So a camera at the cap's rate is fully admitted while its
/// arrival jitter stays within the slack either side of its schedule (25 ms
/// at 30 Hz: DDS delivery of a 6 MB frame varies by 10-20 ms), and the
/// admitted count over any span `s` never exceeds `s x rate + 1 + 2 x slack
/// x rate` (32 a second at 30 Hz; an idle spell earns no burst past that). At
/// the default 1 Hz it admits what the old `elapsed >= period` rule did, up to
/// frames 25 ms early.
#[derive(Clone, Debug, Default)]
pub struct RateCap {
    /// The theoretical arrival time of the next frame.
    next: Option<Duration>,
}

/// The most a frame may come before its nominal time and still be admitted.
pub const MAX_SLACK: Duration = Duration::from_millis(25);

impl RateCap {
    /// Whether a frame at `now` is admitted under `rate_hz` (0: none is).
    pub fn admit(&mut self, now: Duration, rate_hz: f64) -> bool {
        if !(rate_hz > 0.0) {
            return false;
        }
        let period = Duration::from_secs_f64(1.0 / rate_hz);
        let slack = period.min(MAX_SLACK);
        if let Some(next) = self.next {
            if now + slack <= next {
                return false;
            }
        }
        self.next = Some(self.next.map_or(now, |n| n.max(now.saturating_sub(slack))) + period);
        true
    }
}

/// Due jobs dropped because the worker was still busy, counted so the node
/// can warn about them at a bounded rate: at the first drop, then at most
/// once every `every`, with the count since the last warning.
#[derive(Clone, Debug)]
pub struct DropReport {
    every: Duration,
    count: u64,
    last: Option<Duration>,
}

impl DropReport {
    pub fn new(every: Duration) -> Self {
        DropReport { every, count: 0, last: None }
    }

    /// One more drop at `now`: the number to report (this one included)
    /// when a report is due, else None.
    pub fn dropped(&mut self, now: Duration) -> Option<u64> {
        self.count += 1;
        if self.last.is_some_and(|l| now.saturating_sub(l) < self.every) {
            return None;
        }
        self.last = Some(now);
        Some(std::mem::take(&mut self.count))
    }
}

/// An impact onset waiting for `audio_window_s` of sound after it; with
/// `query_window_s`, the contact of the same event rides along (`touch`), and
/// `opener` is the sense whose onset came first.
struct PendingOnset {
    position: u64,
    header: Header,
    at: Duration,
    touch: Option<HeldContact>,
    opener: Modality,
}

/// A contact query held `query_window_s` for an impact of the same event.
struct HeldContact {
    inputs: SensorData,
    topics: Vec<usize>,
    header: Header,
    at: Duration,
}

/// The configuration an event's query runs as (`query_window_s`): `c` with
/// its query widened by the senses of `senses` it lacks, in that order, up to
/// two query senses (the models' largest side); its retrieval side what `c`
/// names less the query's senses, else the one sense left. `c` itself when
/// that configuration is not served.
pub fn widened(c: Configuration, senses: &[Modality], served: &[Configuration]) -> Configuration {
    let mut q = c.query.modalities();
    for m in senses {
        if q.len() < 2 && !q.contains(m) {
            q.push(*m);
        }
    }
    let Ok(query) = Side::new(&q) else { return c };
    let mut rest: Vec<Modality> = c.retrieval.modalities().into_iter().filter(|m| !query.contains(*m)).collect();
    if rest.is_empty() {
        rest = Modality::ALL.into_iter().filter(|m| !query.contains(*m)).collect();
    }
    match Side::new(&rest).and_then(|r| Configuration::new(query, r)) {
        Ok(w) if served.contains(&w) => w,
        _ => c,
    }
}

pub struct Triggers {
    mode: TriggerMode,
    /// (triggering modality, configuration), in the order they are queried.
    configs: Vec<(Modality, Configuration)>,
    /// The configurations the models serve (what an event's query may widen to).
    served: Vec<Configuration>,
    /// A contact query held for an impact of the same event (`query_window_s`).
    held_contact: Option<HeldContact>,
    /// The tactile topics (`tactile_topics`), each with its own contact detector.
    tactile_topics: Vec<String>,
    touch: Vec<TouchOnset>,
    audio: AudioOnset,
    pending_audio_onset: Option<PendingOnset>,
    vision_cap: RateCap,
    /// Format of /audio and /audio_stamped; /audio_info replaces it.
    audio_format: AudioFormat,
    events: TriggerEvents,
}

fn drop_as(what: &'static str) -> impl FnOnce(SampleError) -> Dropped {
    move |source| Dropped { what, source }
}

impl Triggers {
    /// `served`: the configurations the models serve (`Engine::configurations`).
    pub fn new(mode: TriggerMode, configs: Vec<(Modality, Configuration)>, served: Vec<Configuration>, p: &NodeParams) -> Self {
        Triggers {
            mode,
            configs,
            served,
            held_contact: None,
            tactile_topics: p.tactile_topics.clone(),
            touch: p.tactile_topics.iter().map(|_| TouchOnset::new(p.touch_onset_threshold as f32, p.touch_background_alpha as f32, p.onset_refractory_s)).collect(),
            audio: AudioOnset::new(p.audio_sample_rate_hz, p.audio_onset_ratio as f32, p.audio_onset_min_rms as f32, p.onset_refractory_s),
            pending_audio_onset: None,
            vision_cap: RateCap::default(),
            audio_format: AudioFormat { channels: p.audio_channels, sample_rate_hz: p.audio_sample_rate_hz, encoding: p.audio_encoding.clone() },
            events: TriggerEvents::default(),
        }
    }

    /// What happened since the last call (decode time, rate-capped frames, onsets).
    pub fn take_events(&mut self) -> TriggerEvents {
        std::mem::take(&mut self.events)
    }

    fn decoded<T>(&mut self, (out, ms): (T, f32)) -> T {
        *self.events.decode_ms.get_or_insert(0.0) += ms;
        out
    }

    /// Jobs of every configuration that `m` triggers, completed from
    /// `slots`; `touch_topics`: the tactile topics of a touch trigger.
    #[allow(clippy::too_many_arguments)]
    fn jobs(&self, m: Modality, slots: &Slots, inputs: SensorData, touch_topics: &[usize], header: &Header, at: Duration, now: Duration, p: &NodeParams) -> Due {
        let max_age = Duration::from_secs_f64(p.max_sample_age_s);
        let named = |topics: &[usize]| topics.iter().filter_map(|i| self.tactile_topics.get(*i).cloned()).collect::<Vec<String>>();
        // A touch query completed from the slots takes the newest tactile frame.
        let completed = named(&slots.latest_touch_topic(now, max_age).into_iter().collect::<Vec<_>>());
        let configs: Vec<&Configuration> = self.configs.iter().filter(|(t, _)| *t == m).map(|(_, c)| c).collect();
        let senses = self.event_senses(m, slots, &inputs, now, max_age, p);
        let mut inputs = Some(inputs);
        let mut due = Vec::with_capacity(configs.len());
        for (i, c) in configs.iter().enumerate() {
            // The triggering sample is moved into the last job, cloned for the others.
            let mine = if i + 1 == configs.len() { inputs.take().unwrap_or_default() } else { inputs.clone().unwrap_or_default() };
            let c = widened(**c, &senses, &self.served);
            let topics = match (c.query.contains(Modality::Touch), touch_topics.is_empty()) {
                (false, _) => Vec::new(),
                (true, false) => named(touch_topics),
                (true, true) => completed.clone(),
            };
            due.push(match slots.complete(c.query, mine, now, max_age, p.audio_window_s) {
                Ok(inputs) => Ok(Job { config: c, inputs, header: header.clone(), at, touch_topics: topics }),
                Err(source) => Err(Incomplete { config: c, source }),
            });
        }
        due
    }

    /// The senses an onset's query widens by under `query_window_s` (none when
    /// it is 0, or in `Every` mode, or for a vision trigger): the other onset
    /// sense of the same event when `inputs` holds it, then the latest camera
    /// frame when it is at most `max_age` old.
    fn event_senses(&self, m: Modality, slots: &Slots, inputs: &SensorData, now: Duration, max_age: Duration, p: &NodeParams) -> Vec<Modality> {
        if !(p.query_window_s > 0.0) || self.mode == TriggerMode::Every || m == Modality::Vision {
            return Vec::new();
        }
        let mut senses: Vec<Modality> = [Modality::Touch, Modality::Audio].into_iter().filter(|s| *s != m && inputs.has(*s)).collect();
        if slots.vision.as_ref().is_some_and(|v| now.saturating_sub(v.at) <= max_age) {
            senses.push(Modality::Vision);
        }
        senses
    }

    /// The held contact's query when `query_window_s` has passed since it by
    /// `now` (or, with `now` None, at once: the end of a replay), else nothing.
    pub fn due_by(&mut self, slots: &Slots, now: Option<Duration>, p: &NodeParams) -> Due {
        let window = Duration::from_secs_f64(p.query_window_s);
        let ripe = self.held_contact.as_ref().is_some_and(|h| now.is_none_or(|n| n >= h.at + window));
        match (ripe, self.held_contact.take()) {
            (true, Some(h)) => {
                let now = now.unwrap_or(h.at + window);
                self.jobs(Modality::Touch, slots, h.inputs, &h.topics, &h.header, h.at, now, p)
            }
            (_, held) => {
                self.held_contact = held;
                Vec::new()
            }
        }
    }

    fn vision_due(&mut self, now: Duration, p: &NodeParams) -> bool {
        self.mode == TriggerMode::Every || self.vision_cap.admit(now, p.vision_rate_hz)
    }

    /// A camera frame (raw or compressed). A raw frame is decoded only when
    /// queried (a 640x480 frame at 30 Hz is most of the traffic), and checked
    /// otherwise; a compressed one is decoded to be checked.
    pub fn on_vision(&mut self, slots: &mut Slots, msg: VisionMsg, now: Duration, p: &NodeParams) -> Result<Due, Dropped> {
        let due = self.vision_due(now, p);
        let frame = match (&msg, due) {
            (VisionMsg::Raw(i), false) => sample::check_image(i).map(|()| None),
            _ => self.decoded(timed(|| msg.decode_at(slots.vision_input))).map(Some),
        }
        .map_err(drop_as("camera frame"))?;
        if !due && self.configs.iter().any(|(m, _)| *m == Modality::Vision) {
            self.events.rate_capped = self.events.rate_capped.saturating_add(1);
        }
        let header = msg.header().clone();
        slots.vision = Some(Stamped { at: now, value: msg });
        match (due, frame) {
            (true, Some(f)) => Ok(self.jobs(Modality::Vision, slots, SensorData { vision: Some(f), ..Default::default() }, &[], &header, now, now, p)),
            _ => Ok(Vec::new()),
        }
    }

    /// A frame of tactile topic `topic` (an index into `tactile_topics`): a
    /// query on its contact onset (or on every frame). The frames of the
    /// other topics in contact, at most `touch_query_window_s` old, are
    /// touch evidence of the same query.
    pub fn on_touch(&mut self, slots: &mut Slots, topic: usize, img: Image, now: Duration, p: &NodeParams) -> Result<Due, Dropped> {
        let frame = self.decoded(timed(|| sample::image_from_msg(&img))).map_err(drop_as("tactile frame"))?;
        let header = img.header.clone();
        slots.set_touch(topic, Stamped { at: now, value: img });
        if self.touch.len() <= topic {
            self.touch.resize_with(topic + 1, || TouchOnset::new(p.touch_onset_threshold as f32, p.touch_background_alpha as f32, p.onset_refractory_s));
        }
        let detector = &mut self.touch[topic];
        detector.threshold = p.touch_onset_threshold as f32;
        detector.alpha = p.touch_background_alpha as f32;
        detector.refractory_s = p.onset_refractory_s;
        let onset = detector.update(&frame, now.as_nanos() as f64 / 1e9);
        if onset {
            log::debug!("contact onset on {}", self.tactile_topics.get(topic).map_or("?", |t| t.as_str()));
            self.events.touch_contacts = self.events.touch_contacts.saturating_add(1);
        }
        if !(onset || self.mode == TriggerMode::Every) {
            return Ok(Vec::new());
        }
        let (more, mut topics) = self.touching_others(slots, topic, now, p);
        topics.insert(0, topic);
        let inputs = SensorData { touch: Some(frame), touch_more: more, ..Default::default() };
        let window = Duration::from_secs_f64(p.query_window_s);
        if self.mode == TriggerMode::Every || window.is_zero() {
            return Ok(self.jobs(Modality::Touch, slots, inputs, &topics, &header, now, now, p));
        }
        let contact = HeldContact { inputs, topics, header, at: now };
        // an impact of the same event is waiting for its sound: the contact joins its query
        if let Some(o) = self.pending_audio_onset.as_mut().filter(|o| o.touch.is_none() && now.saturating_sub(o.at) <= window) {
            o.touch = Some(contact);
            return Ok(Vec::new());
        }
        // else it is held for an impact to come; a contact held before goes out now
        let due = self.due_by(slots, None, p);
        self.held_contact = Some(contact);
        Ok(due)
    }

    /// The latest frames of the tactile topics other than `topic` that are
    /// in contact and at most `touch_query_window_s` old, with their topics.
    fn touching_others(&self, slots: &Slots, topic: usize, now: Duration, p: &NodeParams) -> (Vec<image::RgbImage>, Vec<usize>) {
        let window = Duration::from_secs_f64(p.touch_query_window_s);
        let (mut frames, mut topics) = (Vec::new(), Vec::new());
        for (j, d) in self.touch.iter().enumerate() {
            let Some(s) = slots.touch_of(j).filter(|s| j != topic && d.in_contact() && now.saturating_sub(s.at) <= window && !window.is_zero()) else { continue };
            // kept frames were decoded once already: this cannot fail, but a frame that did is left out
            if let Ok(f) = sample::image_from_msg(&s.value) {
                frames.push(f);
                topics.push(j);
            }
        }
        (frames, topics)
    }

    /// A PCM chunk of /audio or /audio_stamped in the current audio format:
    /// an audio query once `audio_window_s` of sound after an impact onset is in.
    pub fn on_pcm(&mut self, slots: &mut Slots, data: &[u8], header: Header, now: Duration, p: &NodeParams) -> Result<Due, Dropped> {
        let format = &self.audio_format;
        let decoded = timed(|| format.decode(data));
        let a = self.decoded(decoded).map_err(drop_as("audio chunk"))?;
        if self.audio.sample_rate_hz() != a.sample_rate_hz {
            self.audio = AudioOnset::new(a.sample_rate_hz, p.audio_onset_ratio as f32, p.audio_onset_min_rms as f32, p.onset_refractory_s);
        }
        self.audio.ratio = p.audio_onset_ratio as f32;
        self.audio.min_rms = p.audio_onset_min_rms as f32;
        self.audio.refractory_s = p.onset_refractory_s;
        let window = (p.audio_window_s * a.sample_rate_hz as f64) as usize;
        let onsets = self.audio.update(&a.samples);
        self.events.audio_impacts = self.events.audio_impacts.saturating_add(onsets.len() as u32);
        if slots.audio.sample_rate_hz != a.sample_rate_hz {
            // The onset detector's positions restart with the ring.
            self.drop_pending_onset();
            slots.last_audio_onset = None;
        }
        slots.audio.push(&a, now, header.clone());
        if let Some(&position) = onsets.last() {
            log::debug!("impact onset");
            slots.last_audio_onset = Some(position);
            // a contact held within query_window_s before it is the same event
            let window = Duration::from_secs_f64(p.query_window_s);
            // (a contact that rode on an impact this one replaces stays with this one)
            let earlier = self.pending_audio_onset.take().and_then(|o| o.touch);
            let touch = earlier.or_else(|| self.held_contact.take_if(|h| now.saturating_sub(h.at) <= window));
            let opener = if touch.is_some() { Modality::Touch } else { Modality::Audio };
            let (header, at) = touch.as_ref().map_or((header, now), |h| (h.header.clone(), h.at));
            self.pending_audio_onset = Some(PendingOnset { position, header, at, touch, opener });
        }
        let ready = self.pending_audio_onset.as_ref().is_some_and(|o| slots.audio.end() >= o.position + window as u64);
        if !ready {
            return Ok(Vec::new());
        }
        let o = self.pending_audio_onset.take().expect("checked above");
        let Some(clip) = slots.audio.window(o.position, window) else {
            // the sound is gone from the ring: a contact of the event goes out alone
            let mut due = Vec::new();
            if let Some(touch) = o.touch {
                due = self.due_by(slots, None, p);
                self.held_contact = Some(touch);
                due.extend(self.due_by(slots, None, p));
            }
            return Ok(due);
        };
        let mut inputs = SensorData { audio: Some(clip), ..Default::default() };
        let topics = match o.touch {
            Some(h) => {
                (inputs.touch, inputs.touch_more) = (h.inputs.touch, h.inputs.touch_more);
                h.topics
            }
            None => Vec::new(),
        };
        Ok(self.jobs(self.event_trigger(o.opener), slots, inputs, &topics, &o.header, o.at, now, p))
    }

    /// Forgets a pending impact; a contact that rode on it is held again (it
    /// goes out when its window has passed), not lost.
    fn drop_pending_onset(&mut self) {
        if let Some(touch) = self.pending_audio_onset.take().and_then(|o| o.touch) {
            if self.held_contact.is_some() {
                log::warn!("the audio format changed between a contact and its sound while another contact was held: the earlier contact's query is dropped");
            }
            self.held_contact = Some(touch);
        }
    }

    /// The configurations a touch-and-sound event queries: those of the sense
    /// whose onset came first, or the other's when that one triggers none.
    fn event_trigger(&self, opener: Modality) -> Modality {
        let other = if opener == Modality::Touch { Modality::Audio } else { Modality::Touch };
        if self.configs.iter().any(|(t, _)| *t == opener) {
            opener
        } else {
            other
        }
    }

    /// A complete clip on /audio_clip: always an audio query (from its onset).
    pub fn on_clip(&mut self, slots: &mut Slots, clip: AudioClip, now: Duration, p: &NodeParams) -> Result<Due, Dropped> {
        let a = self.decoded(timed(|| sample::audio_from_clip(&clip))).map_err(drop_as("audio clip"))?;
        let window = (p.audio_window_s * a.sample_rate_hz as f64) as usize;
        let query = crop_at_onset(&a, window);
        slots.clip = Some(Stamped { at: now, value: a });
        Ok(self.jobs(Modality::Audio, slots, SensorData { audio: Some(query), ..Default::default() }, &[], &clip.header, now, now, p))
    }

    /// An /audio_info: the format of the PCM streams from now on (None: one the
    /// node cannot decode, ignored).
    pub fn on_audio_info(&mut self, info: &AudioInfo) -> Option<&AudioFormat> {
        let f = AudioFormat::from_info(info)?;
        self.audio_format = f;
        Some(&self.audio_format)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::CompressedImage;

    fn frame(v: u8) -> Image {
        Image { width: 4, height: 4, encoding: "rgb8".into(), step: 12, data: vec![v; 48], ..Default::default() }
    }

    fn config(name: &str) -> (Modality, Configuration) {
        let c: Configuration = name.parse().unwrap();
        (c.query.modalities()[0], c)
    }

    fn secs(s: f64) -> Duration {
        Duration::from_secs_f64(s)
    }

    #[test]
    fn vision_is_capped_at_vision_rate_hz_of_the_clock_in_onset_mode_only() {
        let p = NodeParams { vision_rate_hz: 1.0, ..Default::default() };
        for (mode, want) in [(TriggerMode::Onset, 2), (TriggerMode::Every, 4)] {
            let mut t = Triggers::new(mode, vec![config("vision->touch")], Configuration::all(), &p);
            let mut s = Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s);
            let jobs: usize = [0.0, 0.5, 1.0, 1.5].iter().map(|&at| t.on_vision(&mut s, VisionMsg::Raw(frame(9)), secs(at), &p).unwrap().len()).sum();
            assert_eq!(jobs, want, "{mode:?}");
        }
    }

    /// Arrival times of a camera at `hz` for `secs`, each off its nominal
    /// time by up to `jitter_s` either way (a fixed pseudo-random sequence).
    fn jittered(hz: f64, span_s: f64, jitter_s: f64) -> Vec<Duration> {
        let mut x = 12345u64;
        (0..(hz * span_s) as u64)
            .map(|k| {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let u = (x >> 11) as f64 / (1u64 << 53) as f64;
                secs(1.0 + k as f64 / hz + (2.0 * u - 1.0) * jitter_s)
            })
            .collect()
    }

    fn admitted(times: &[Duration], rate_hz: f64) -> Vec<Duration> {
        let mut cap = RateCap::default();
        times.iter().copied().filter(|&t| cap.admit(t, rate_hz)).collect()
    }

    #[test]
    fn a_jittery_camera_at_the_cap_rate_is_fully_admitted() {
        // 30 Hz with +-8 ms of arrival jitter under a 30 Hz cap: every frame.
        let frames = jittered(30.0, 20.0, 0.008);
        assert_eq!(admitted(&frames, 30.0).len(), frames.len());
        // Frames exactly on the period, and a camera a little slower than the cap.
        let exact: Vec<Duration> = (0..300).map(|k| secs(k as f64 / 30.0)).collect();
        assert_eq!(admitted(&exact, 30.0).len(), 300);
        assert_eq!(admitted(&jittered(29.5, 10.0, 0.008), 30.0).len(), 295);
        // A frame 12 ms late, then one 12 ms early: both within the slack of their slots.
        let mut late_early: Vec<Duration> = (0..30).map(|k| secs(k as f64 / 30.0)).collect();
        late_early[10] += Duration::from_millis(12);
        late_early[11] -= Duration::from_millis(12);
        assert_eq!(admitted(&late_early, 30.0).len(), 30);
    }

    #[test]
    fn the_cap_never_admits_more_than_its_rate() {
        // 60 Hz (jittered) under 30 Hz: half the frames.
        let n = admitted(&jittered(60.0, 20.0, 0.004), 30.0).len();
        assert!((590..=602).contains(&n), "{n}");
        // A camera a little faster than the cap is held to the cap.
        let n = admitted(&jittered(31.0, 20.0, 0.004), 30.0).len();
        assert!((590..=602).contains(&n), "{n}");
        // Over any window of the admitted stream: at most window x rate + 1 + 2 x slack x rate.
        let got = admitted(&jittered(90.0, 10.0, 0.005), 30.0);
        for (i, t) in got.iter().enumerate() {
            let within = got[i..].iter().take_while(|u| u.saturating_sub(*t) < secs(1.0)).count();
            assert!(within <= 32, "{within} in 1 s from {t:?}");
        }
        // An idle spell earns no burst: after 5 s of nothing, 60 Hz again gives 30 Hz (+2 of slack).
        let mut cap = RateCap::default();
        assert!(cap.admit(secs(0.0), 30.0));
        let after: usize = (0..60).filter(|k| cap.admit(secs(5.0 + *k as f64 / 60.0), 30.0)).count();
        assert!((30..=32).contains(&after), "{after}");
        // 0 Hz: nothing.
        assert!(!RateCap::default().admit(secs(1.0), 0.0));
    }

    #[test]
    fn the_default_1_hz_cap_is_unchanged() {
        // 1 Hz cap on a 30 Hz camera: one frame a second, the first at once.
        let frames: Vec<Duration> = (0..300).map(|k| secs(k as f64 / 30.0)).collect();
        let got = admitted(&frames, 1.0);
        assert_eq!(got.len(), 10);
        assert_eq!(got[..3], [secs(0.0), secs(1.0), secs(2.0)]);
        // A frame 30 ms early is not admitted at 1 Hz (25 ms slack); 20 ms early is.
        let mut cap = RateCap::default();
        assert!(cap.admit(secs(0.0), 1.0) && !cap.admit(secs(0.97), 1.0) && cap.admit(secs(0.98), 1.0));
    }

    #[test]
    fn drops_are_reported_at_once_then_at_most_every_10_s_with_their_count() {
        let mut r = DropReport::new(secs(10.0));
        assert_eq!(r.dropped(secs(1.0)), Some(1));
        // 30 more drops over the next 9 s: silent.
        assert!((0..30).all(|k| r.dropped(secs(1.5 + k as f64 * 0.3)).is_none()));
        // The next after 10 s reports all 31.
        assert_eq!(r.dropped(secs(11.0)), Some(31));
        assert_eq!(r.dropped(secs(11.1)), None);
        assert_eq!(r.dropped(secs(30.0)), Some(2));
    }

    #[test]
    fn events_count_rate_capped_frames_and_decode_time() {
        let p = NodeParams { vision_rate_hz: 1.0, ..Default::default() };
        let mut t = Triggers::new(TriggerMode::Onset, vec![config("vision->touch")], Configuration::all(), &p);
        let mut s = Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s);
        for at in [0.0, 0.3, 0.6] {
            t.on_vision(&mut s, VisionMsg::Raw(frame(9)), secs(at), &p).unwrap();
        }
        let e = t.take_events();
        assert_eq!(e.rate_capped, 2, "{e:?}");
        assert!(e.decode_ms.is_some_and(|ms| ms >= 0.0), "the due frame was decoded: {e:?}");
        assert_eq!(t.take_events(), TriggerEvents::default(), "taken once");
        t.on_vision(&mut s, VisionMsg::Raw(frame(9)), secs(0.7), &p).unwrap();
        assert_eq!(t.take_events().decode_ms, None, "a capped raw frame is only checked");
    }

    #[test]
    fn a_broken_frame_triggers_nothing_and_is_not_kept() {
        let p = NodeParams::default();
        let mut t = Triggers::new(TriggerMode::Every, vec![config("vision->touch")], Configuration::all(), &p);
        let mut s = Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s);
        // A compressed frame is checked even when no query is due.
        let junk = CompressedImage { format: "jpeg".into(), data: vec![1, 2, 3], ..Default::default() };
        let e = t.on_vision(&mut s, VisionMsg::Compressed(junk), secs(0.0), &p).unwrap_err();
        assert_eq!(e.what, "camera frame");
        assert!(s.vision.is_none());
        let mut short = frame(1);
        short.data.truncate(5);
        assert_eq!(t.on_touch(&mut s, 0, short, secs(0.1), &p).unwrap_err().what, "tactile frame");
        assert!(s.touch_of(0).is_none());
    }

    #[test]
    fn a_pair_query_without_its_other_modality_is_incomplete() {
        let p = NodeParams::default();
        let mut t = Triggers::new(TriggerMode::Every, vec![config("vision+touch->audio")], Configuration::all(), &p);
        let mut s = Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s);
        let due = t.on_vision(&mut s, VisionMsg::Raw(frame(3)), secs(0.0), &p).unwrap();
        assert!(matches!(&due[..], [Err(Incomplete { source: RequestError::MissingInput("touch"), .. })]), "{due:?}");
        t.on_touch(&mut s, 0, frame(4), secs(0.1), &p).unwrap();
        let due = t.on_vision(&mut s, VisionMsg::Raw(frame(3)), secs(0.2), &p).unwrap();
        assert!(matches!(&due[..], [Ok(Job { inputs: SensorData { vision: Some(_), touch: Some(_), audio: None, .. }, .. })]), "{due:?}");
    }

    #[test]
    fn an_impact_query_comes_once_the_audio_window_after_the_onset_is_in() {
        let p = NodeParams { audio_sample_rate_hz: 16_000, audio_window_s: 0.5, audio_buffer_s: 2.0, ..Default::default() };
        let mut t = Triggers::new(TriggerMode::Onset, vec![config("audio->vision")], Configuration::all(), &p);
        let mut s = Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s);
        let mut due_at = Vec::new();
        for k in 0..12 {
            let header = Header { stamp: crate::wire::Time::from_nanos(k as i64 * 100_000_000), frame_id: String::new() };
            for job in t.on_pcm(&mut s, &ring_chunk(k), header, secs(k as f64 * 0.1), &p).unwrap() {
                due_at.push((k, job.unwrap()));
            }
        }
        // The onset is at the start of chunk 3 (sample 4800); the 8000 samples after it are in with chunk 7.
        assert_eq!(due_at.len(), 1);
        let (k, job) = &due_at[0];
        assert_eq!(*k, 7);
        assert_eq!(job.at, secs(0.3), "the job is stamped with the onset chunk");
        assert_eq!(job.header.stamp.as_nanos(), 300_000_000);
        assert_eq!(job.inputs.audio.as_ref().unwrap().samples.len(), 8000);
    }

    /// Chunk `k` of 0.1 s at 16 kHz: quiet, then a decaying 440 Hz ring from the start of chunk 3.
    fn ring_chunk(k: usize) -> Vec<u8> {
        let x: Vec<f32> = (0..1600)
            .map(|i| {
                let n = k * 1600 + i;
                let t = n.saturating_sub(4800) as f32 / 16_000.0;
                let ring = if n >= 4800 { 0.5 * (-t * 4.0).exp() * (2.0 * std::f32::consts::PI * 440.0 * t).sin() } else { 0.0 };
                ring + 0.001 * ((n * 7919 % 13) as f32 / 13.0 - 0.5)
            })
            .collect();
        sample::pcm_s16le(&x)
    }

    fn gel(v: u8) -> Image {
        Image { width: 32, height: 32, encoding: "rgb8".into(), step: 96, data: vec![v; 32 * 96], ..Default::default() }
    }

    /// A tap: a resting gel, a contact at 0.25 s, and the ring of ring_chunk from 0.3 s,
    /// with `window_s` as query_window_s; every job due, with the time of the call that made it due.
    fn tap(window_s: f64, camera: bool) -> (Vec<(f64, Job)>, Triggers, Slots, NodeParams) {
        let p = NodeParams { audio_sample_rate_hz: 16_000, audio_window_s: 0.5, audio_buffer_s: 2.0, query_window_s: window_s, ..Default::default() };
        let configs = vec![config("touch->vision+audio"), config("audio->vision+touch")];
        let mut t = Triggers::new(TriggerMode::Onset, configs, Configuration::all(), &p);
        let mut s = Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s);
        let mut due = Vec::new();
        let mut keep = |at: f64, d: Due| due.extend(d.into_iter().map(|j| (at, j.unwrap())));
        if camera {
            keep(0.0, t.on_vision(&mut s, VisionMsg::Raw(frame(9)), secs(0.0), &p).unwrap());
        }
        keep(0.0, t.on_touch(&mut s, 0, gel(100), secs(0.0), &p).unwrap());
        for k in 0..3 {
            keep(k as f64 * 0.1, t.on_pcm(&mut s, &ring_chunk(k), Header::default(), secs(k as f64 * 0.1), &p).unwrap());
        }
        keep(0.25, t.on_touch(&mut s, 0, gel(200), secs(0.25), &p).unwrap());
        for k in 3..9 {
            keep(k as f64 * 0.1, t.on_pcm(&mut s, &ring_chunk(k), Header::default(), secs(k as f64 * 0.1), &p).unwrap());
        }
        (due, t, s, p)
    }

    #[test]
    fn a_tap_is_one_event_queried_once_with_touch_and_sound_when_query_window_s_is_set() {
        let (due, mut t, s, p) = tap(0.2, false);
        // one query, of the contact's configuration, from touch and sound, once the sound is in (chunk 7)
        assert_eq!(due.len(), 1, "{:?}", due.iter().map(|(at, j)| (at, j.config.name())).collect::<Vec<_>>());
        let (at, job) = &due[0];
        assert_eq!((job.config.name().as_str(), (*at * 10.0).round()), ("touch+audio->vision", 7.0));
        assert_eq!(job.at, secs(0.25), "the event is stamped with its first onset");
        assert!(job.inputs.touch.is_some() && job.inputs.audio.as_ref().is_some_and(|a| a.samples.len() == 8000));
        assert_eq!(job.touch_topics, ["tactile/image_raw"]);
        assert!(t.due_by(&s, None, &p).is_empty(), "nothing is left held");
        // with the window at 0, the contact and the impact are queried apart, each as configured
        let (due, ..) = tap(0.0, false);
        let got: Vec<(f64, String)> = due.iter().map(|(at, j)| ((*at * 100.0).round(), j.config.name())).collect();
        assert_eq!(got, [(25.0, "touch->vision+audio".to_string()), (70.0, "audio->vision+touch".to_string())]);
    }

    #[test]
    fn a_contact_without_sound_goes_out_when_its_window_has_passed_with_the_camera_frame() {
        let p = NodeParams { query_window_s: 0.2, ..Default::default() };
        for camera in [false, true] {
            let mut t = Triggers::new(TriggerMode::Onset, vec![config("touch->vision+audio")], Configuration::all(), &p);
            let mut s = Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s);
            if camera {
                t.on_vision(&mut s, VisionMsg::Raw(frame(9)), secs(0.0), &p).unwrap();
            }
            t.on_touch(&mut s, 0, gel(100), secs(0.0), &p).unwrap();
            assert!(t.on_touch(&mut s, 0, gel(200), secs(1.0), &p).unwrap().is_empty(), "held for an impact");
            assert!(t.due_by(&s, Some(secs(1.19)), &p).is_empty());
            let due = t.due_by(&s, Some(secs(1.2)), &p);
            let job = due[0].as_ref().unwrap();
            // a camera frame at most max_sample_age_s old joins the query; the rest is retrieved
            let want = if camera { "vision+touch->audio" } else { "touch->vision+audio" };
            assert_eq!((due.len(), job.config.name().as_str(), job.at), (1, want, secs(1.0)));
            assert_eq!(job.inputs.vision.is_some(), camera);
            assert!(t.due_by(&s, Some(secs(5.0)), &p).is_empty());
        }
    }

    #[test]
    fn a_widened_query_keeps_what_its_configuration_returns_less_the_senses_it_queries() {
        let all = Configuration::all();
        let c = |n: &str| -> Configuration { n.parse().unwrap() };
        let w = |n: &str, senses: &[Modality]| widened(c(n), senses, &all).name();
        assert_eq!(w("touch->vision+audio", &[Modality::Audio, Modality::Vision]), "touch+audio->vision");
        assert_eq!(w("touch->vision+audio", &[Modality::Vision]), "vision+touch->audio");
        assert_eq!(w("audio->touch", &[Modality::Touch]), "touch+audio->vision", "the sense left when none of the returned ones is");
        assert_eq!(w("audio->vision", &[]), "audio->vision");
        assert_eq!(w("vision+touch->audio", &[Modality::Audio]), "vision+touch->audio", "two query senses at most");
        // a configuration the models do not serve is not widened to
        assert_eq!(widened(c("touch->vision+audio"), &[Modality::Audio], &[c("touch->vision+audio")]).name(), "touch->vision+audio");
    }
}
