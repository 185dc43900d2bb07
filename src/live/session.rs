//! One live session: the driver that the node (on its clock) and `bag eval`
//! (on a bag's log time) both hold. Each decoded sensor message goes in with
//! the stream it came on and its time; what is due comes out: the jobs to run
//! and the trigger events for the statistics. The session owns the
//! latest-sample slots and the trigger state machine, so the two callers
//! cannot set them up or dispatch to them differently. No DDS here.
//!
//! Which configurations a message triggers is decided once, by
//! `continuous_configs` (the `*_configuration` parameters: each names the
//! modality whose onsets trigger it) and `Triggers::jobs`.

use std::sync::Mutex;
use std::time::Duration;

use super::params::NodeParams;
use super::slots::{Slots, VisionMsg};
use super::topics;
use super::triggers::{Due, Dropped, TriggerEvents, TriggerMode, Triggers};
use crate::modality::{Configuration, ModalityError, Modality};
use crate::wire::{Header, SensorMessage, Time};

/// The sensor streams a session reads, one per subscription of the node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stream {
    Camera,
    CameraCompressed,
    /// The tactile topic of this index in `tactile_topics`.
    Tactile(u8),
    Audio,
    AudioStamped,
    AudioInfo,
    AudioClip,
}

impl Stream {
    /// Every stream of a session with `tactile` tactile topics.
    pub fn all(tactile: usize) -> Vec<Stream> {
        let tactile = (0..tactile.min(256)).map(|i| Stream::Tactile(i as u8));
        [Stream::Camera, Stream::CameraCompressed].into_iter().chain(tactile).chain([Stream::Audio, Stream::AudioStamped, Stream::AudioInfo, Stream::AudioClip]).collect()
    }

    /// The stream's relative topic name (before namespace and remaps); a
    /// tactile stream's is its entry of `tactile_topics` in `p`.
    pub fn topic(self, p: &NodeParams) -> &'static str {
        match self {
            Stream::Camera => topics::CAMERA,
            Stream::CameraCompressed => topics::CAMERA_COMPRESSED,
            Stream::Tactile(i) => p.tactile_topics.get(i as usize).map_or(topics::TACTILE, |t| intern(t)),
            Stream::Audio => topics::AUDIO,
            Stream::AudioStamped => topics::AUDIO_STAMPED,
            Stream::AudioInfo => topics::AUDIO_INFO,
            Stream::AudioClip => topics::AUDIO_CLIP,
        }
    }
}

/// A topic name as `&'static str` (the statistics' keys), leaked once per
/// distinct name: `tactile_topics` is read at start-up, so they are few.
fn intern(name: &str) -> &'static str {
    static NAMES: Mutex<Vec<&'static str>> = Mutex::new(Vec::new());
    let mut names = NAMES.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(n) = names.iter().find(|n| **n == name) {
        return n;
    }
    let n: &'static str = Box::leak(name.to_string().into_boxed_str());
    names.push(n);
    n
}

/// When a message arrived: on the session's clock (time since the stream
/// started: the node's steady clock, or log time since a bag's first
/// message), and as a ROS time that stamps messages without a header.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Arrival {
    pub now: Duration,
    pub stamp: Time,
}

/// What one message did: the jobs due (per configuration, in order) and what
/// happened besides (decode time, rate-capped frames, onsets).
#[derive(Debug, Default)]
pub struct Fed {
    pub due: Due,
    pub events: TriggerEvents,
}

#[derive(Debug, thiserror::Error)]
pub enum FeedError {
    /// The message could not be used; nothing is triggered by it.
    #[error(transparent)]
    Dropped(#[from] Dropped),
    /// An audio format the node cannot decode (the PCM streams keep the old one).
    #[error("audio_info ignored: {0}")]
    AudioFormat(String),
    /// A message of another type than its stream carries.
    #[error("{type_name} on the {stream:?} stream")]
    WrongType { stream: Stream, type_name: &'static str },
}

/// A `*_configuration` parameter that cannot be served as written.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("configuration parameter {name}: {source}")]
    Parse { name: &'static str, source: ModalityError },
    #[error("configuration parameter {name}: {config} does not query {modality}")]
    NotQueried { name: &'static str, config: String, modality: &'static str },
}

/// The continuous-retrieval configurations of the `*_configuration`
/// parameters that `served` contains, each with the modality that triggers
/// it: the modality its parameter is named after. One the models do not
/// serve is left out with a warning.
pub fn continuous_configs(params: &NodeParams, served: &[Configuration]) -> Result<Vec<(Modality, Configuration)>, ConfigError> {
    let mut configs = Vec::new();
    for (m, name, value) in [
        (Modality::Touch, "touch_configuration", &params.touch_configuration),
        (Modality::Audio, "audio_configuration", &params.audio_configuration),
        (Modality::Vision, "vision_configuration", &params.vision_configuration),
    ] {
        if value.is_empty() {
            continue;
        }
        let c: Configuration = value.parse().map_err(|source| ConfigError::Parse { name, source })?;
        if !c.query.contains(m) {
            return Err(ConfigError::NotQueried { name, config: c.name(), modality: m.name() });
        }
        if !served.contains(&c) {
            log::warn!("{name} = {}: not served by the loaded models; continuous {} retrieval is off", c.name(), m.name());
            continue;
        }
        configs.push((m, c));
    }
    Ok(configs)
}

/// Configurations given explicitly (`bag eval --config`), each triggered by
/// its first query modality (vision, then touch, then audio).
pub fn first_query_triggers(configs: &[Configuration]) -> Vec<(Modality, Configuration)> {
    configs.iter().map(|c| (c.query.modalities()[0], *c)).collect()
}

/// The slots and triggers of one stream of sensor messages. Both sit behind
/// their own lock, so the node's services can read the latest samples while
/// a message is being fed.
pub struct Session {
    slots: Mutex<Slots>,
    triggers: Mutex<Triggers>,
}

impl Session {
    /// `configs`: (triggering modality, configuration) in query order;
    /// `served`: every configuration the models serve (what `query_window_s`
    /// may widen a query to); `vision_input`: the size camera frames are
    /// decoded to (the vision encoders' input, `Engine::vision_input`).
    pub fn new(mode: TriggerMode, configs: Vec<(Modality, Configuration)>, served: Vec<Configuration>, p: &NodeParams, vision_input: Option<(u32, u32)>) -> Session {
        let mut slots = Slots::new(p.audio_sample_rate_hz, p.audio_buffer_s);
        slots.vision_input = vision_input;
        Session { slots: Mutex::new(slots), triggers: Mutex::new(Triggers::new(mode, configs, served, p)) }
    }

    /// What is due by `now` with no message: a contact held for
    /// `query_window_s` whose window has passed (the node asks on a timer).
    /// With `now` None, everything held goes out (the end of a replay).
    pub fn tick(&self, now: Option<Duration>, p: &NodeParams) -> Due {
        let mut t = self.triggers.lock().unwrap_or_else(|e| e.into_inner());
        let s = self.slots.lock().unwrap_or_else(|e| e.into_inner());
        t.due_by(&s, now, p)
    }

    /// The latest samples (for /retrieve and /enroll without samples).
    pub fn slots(&self) -> &Mutex<Slots> {
        &self.slots
    }

    /// Feeds one message that arrived on `stream` at `at`.
    pub fn feed(&self, stream: Stream, msg: SensorMessage, at: Arrival, p: &NodeParams) -> Result<Fed, FeedError> {
        // A poisoned lock means a panic elsewhere; the state it guards is still consistent per message.
        let mut t = self.triggers.lock().unwrap_or_else(|e| e.into_inner());
        let mut s = self.slots.lock().unwrap_or_else(|e| e.into_inner());
        let (t, s) = (&mut *t, &mut *s);
        let now = at.now;
        let due = match (stream, msg) {
            (Stream::Camera, SensorMessage::Image(i)) => t.on_vision(s, VisionMsg::Raw(i), now, p),
            (Stream::CameraCompressed, SensorMessage::CompressedImage(c)) => t.on_vision(s, VisionMsg::Compressed(c), now, p),
            (Stream::Tactile(k), SensorMessage::Image(i)) => t.on_touch(s, k as usize, i, now, p),
            // /audio carries no header: its chunks are stamped on arrival.
            (Stream::Audio, SensorMessage::AudioData(a)) => t.on_pcm(s, &a.data, Header { stamp: at.stamp.clone(), frame_id: String::new() }, now, p),
            (Stream::AudioStamped, SensorMessage::AudioDataStamped(a)) => t.on_pcm(s, &a.audio.data, a.header, now, p),
            (Stream::AudioClip, SensorMessage::AudioClip(c)) => t.on_clip(s, c, now, p),
            (Stream::AudioInfo, SensorMessage::AudioInfo(info)) => {
                if t.on_audio_info(&info).is_none() {
                    let what = format!("{} channels at {} Hz, format `{}`, coding `{}`", info.channels, info.sample_rate, info.sample_format, info.coding_format);
                    return Err(FeedError::AudioFormat(what));
                }
                Ok(Vec::new())
            }
            (stream, other) => return Err(FeedError::WrongType { stream, type_name: other.type_name() }),
        };
        let events = t.take_events();
        // a dropped message leaves a held contact held (the next message or tick sends it);
        // one whose window has passed goes out before this message's jobs
        let due = due?;
        let mut held = t.due_by(s, Some(now), p);
        held.extend(due);
        Ok(Fed { due: held, events })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::Image;

    fn frame(v: u8) -> Image {
        Image { width: 4, height: 4, encoding: "rgb8".into(), step: 12, data: vec![v; 48], ..Default::default() }
    }

    fn all_served() -> Vec<Configuration> {
        ["vision+touch->audio", "audio->vision", "vision->touch", "touch->vision+audio", "audio->vision+touch", "vision->touch+audio"].iter().map(|c| c.parse().unwrap()).collect()
    }

    /// Regression (issue 33): `touch_configuration:=vision+touch->audio` fired
    /// on tactile frames in the node but on camera frames in `bag eval`.
    #[test]
    fn a_configuration_is_triggered_by_the_modality_its_parameter_names() {
        let p = NodeParams {
            touch_configuration: "vision+touch->audio".into(),
            audio_configuration: "audio->vision".into(),
            vision_configuration: "vision->touch".into(),
            ..Default::default()
        };
        let configs = continuous_configs(&p, &all_served()).unwrap();
        let names: Vec<(Modality, String)> = configs.iter().map(|(m, c)| (*m, c.name())).collect();
        assert_eq!(names, [(Modality::Touch, "vision+touch->audio".to_string()), (Modality::Audio, "audio->vision".into()), (Modality::Vision, "vision->touch".into())]);
        let session = Session::new(TriggerMode::Every, configs, all_served(), &p, None);
        let at = |s: f64| Arrival { now: Duration::from_secs_f64(s), stamp: Time::default() };
        // A camera frame triggers only vision->touch, not the pair query it could complete.
        let fed = session.feed(Stream::Camera, SensorMessage::Image(frame(3)), at(0.0), &p).unwrap();
        let jobs: Vec<String> = fed.due.iter().map(|j| j.as_ref().unwrap().config.name()).collect();
        assert_eq!(jobs, ["vision->touch"]);
        // A tactile frame triggers the pair query, completed with the camera frame.
        let fed = session.feed(Stream::Tactile(0), SensorMessage::Image(frame(4)), at(0.1), &p).unwrap();
        let jobs: Vec<String> = fed.due.iter().map(|j| j.as_ref().unwrap().config.name()).collect();
        assert_eq!(jobs, ["vision+touch->audio"]);
    }

    #[test]
    fn a_configuration_that_does_not_query_its_parameters_modality_is_refused() {
        let p = NodeParams { touch_configuration: "vision->audio".into(), ..Default::default() };
        let e = continuous_configs(&p, &all_served()).unwrap_err();
        assert!(e.to_string().contains("touch_configuration") && e.to_string().contains("does not query touch"), "{e}");
        let p = NodeParams { vision_configuration: "vision->smell".into(), ..Default::default() };
        assert!(matches!(continuous_configs(&p, &all_served()), Err(ConfigError::Parse { name: "vision_configuration", .. })));
    }

    #[test]
    fn a_message_on_the_wrong_stream_is_an_error_and_changes_nothing() {
        let p = NodeParams::default();
        let session = Session::new(TriggerMode::Every, continuous_configs(&p, &all_served()).unwrap(), all_served(), &p, None);
        let e = session.feed(Stream::AudioClip, SensorMessage::Image(frame(1)), Arrival::default(), &p).unwrap_err();
        assert!(matches!(e, FeedError::WrongType { stream: Stream::AudioClip, .. }), "{e}");
        assert!(session.slots().lock().unwrap().touch_of(0).is_none() && session.slots().lock().unwrap().vision.is_none());
    }

    fn two_fingers(window_s: f64) -> (Session, NodeParams) {
        let p = NodeParams { tactile_topics: vec!["finger/left".into(), "finger/right".into()], touch_query_window_s: window_s, ..Default::default() };
        let configs = vec![(Modality::Touch, "touch->vision".parse().unwrap())];
        (Session::new(TriggerMode::Onset, configs, all_served(), &p, None), p)
    }

    /// Feeds tactile frame `v` on finger `k` at `s` seconds: the touch topics of the jobs due, and how many extra touch frames each has.
    fn touch(session: &Session, p: &NodeParams, k: u8, v: u8, s: f64) -> Vec<(Vec<String>, usize)> {
        let gel = Image { width: 32, height: 32, encoding: "rgb8".into(), step: 96, data: vec![v; 32 * 96], ..Default::default() };
        let fed = session.feed(Stream::Tactile(k), SensorMessage::Image(gel), Arrival { now: Duration::from_secs_f64(s), stamp: Time::default() }, p).unwrap();
        fed.due.into_iter().map(|j| j.unwrap()).map(|j| (j.touch_topics, j.inputs.touch_more.len())).collect()
    }

    #[test]
    fn a_contact_on_any_tactile_topic_triggers_and_names_it() {
        let (session, p) = two_fingers(0.2);
        assert_eq!(Stream::all(2), [Stream::Camera, Stream::CameraCompressed, Stream::Tactile(0), Stream::Tactile(1), Stream::Audio, Stream::AudioStamped, Stream::AudioInfo, Stream::AudioClip]);
        assert_eq!((Stream::Tactile(1).topic(&p), Stream::Tactile(0).topic(&p)), ("finger/right", "finger/left"));
        // Resting gels on both, then a contact on the right finger only.
        assert!(touch(&session, &p, 0, 100, 0.0).is_empty() && touch(&session, &p, 1, 100, 0.0).is_empty());
        assert!(touch(&session, &p, 0, 100, 0.05).is_empty());
        assert_eq!(touch(&session, &p, 1, 200, 0.1), [(vec!["finger/right".to_string()], 0)]);
        // The left finger closes 50 ms later: its onset triggers too, with the right finger (in contact, 50 ms old) as more evidence.
        assert_eq!(touch(&session, &p, 0, 200, 0.15), [(vec!["finger/left".to_string(), "finger/right".to_string()], 1)]);
        // Still in contact: no new onset on either.
        assert!(touch(&session, &p, 1, 200, 0.2).is_empty() && touch(&session, &p, 0, 200, 0.2).is_empty());
    }

    #[test]
    fn other_fingers_count_only_in_contact_and_within_the_query_window() {
        let (session, p) = two_fingers(0.2);
        for k in [0, 1] {
            touch(&session, &p, k, 100, 0.0);
        }
        // The right finger's last frame (in contact) is 0.5 s old when the left one closes: not evidence.
        assert_eq!(touch(&session, &p, 1, 200, 0.1).len(), 1);
        assert_eq!(touch(&session, &p, 0, 200, 0.6), [(vec!["finger/left".to_string()], 0)]);
        // With the window at 0, only the topic that fired counts.
        let (session, p) = two_fingers(0.0);
        for k in [0, 1] {
            touch(&session, &p, k, 100, 0.0);
        }
        touch(&session, &p, 1, 200, 0.1);
        assert_eq!(touch(&session, &p, 0, 200, 0.12), [(vec!["finger/left".to_string()], 0)]);
        // A resting finger is never evidence, however recent its frame.
        let (session, p) = two_fingers(0.2);
        for k in [0, 1] {
            touch(&session, &p, k, 100, 0.0);
        }
        touch(&session, &p, 1, 100, 0.1);
        assert_eq!(touch(&session, &p, 0, 200, 0.11), [(vec!["finger/left".to_string()], 0)]);
    }
}
