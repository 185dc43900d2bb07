//! Latest-sample slots: only the newest message of each modality is kept (with
//! its arrival time, for the max-age rule), plus a bounded ring of recent audio
//! for onset-aligned windows. Memory is bounded under any input rate. No DDS.

use std::collections::VecDeque;
use std::time::Duration;

use super::engine::{RequestError, Modality, SensorData, Side};
use image::RgbImage;

use super::sample::{self, AudioSamples, SampleError};
use crate::wire::{CompressedImage, Header, Image};

/// The newest camera message, raw or compressed (decoded only when used).
#[derive(Clone, Debug)]
pub enum VisionMsg {
    Raw(Image),
    Compressed(CompressedImage),
}

impl VisionMsg {
    pub fn header(&self) -> &Header {
        match self {
            VisionMsg::Raw(i) => &i.header,
            VisionMsg::Compressed(c) => &c.header,
        }
    }

    pub fn decode(&self) -> Result<RgbImage, SampleError> {
        match self {
            VisionMsg::Raw(i) => sample::image_from_msg(i),
            VisionMsg::Compressed(c) => sample::image_from_compressed(c),
        }
    }

    /// Decodes straight to `size` (the vision encoders' input) when given:
    /// the pixels the full decode and the encoders' resize would give (a raw
    /// frame bit for bit, a JPEG within `decode_compressed_at`'s tolerance),
    /// at a fraction of the cost for a large frame.
    pub fn decode_at(&self, size: Option<(u32, u32)>) -> Result<RgbImage, SampleError> {
        match (self, size) {
            (VisionMsg::Raw(i), Some((w, h))) => sample::image_from_msg_at(i, w, h),
            (VisionMsg::Compressed(c), Some((w, h))) => sample::image_from_compressed_at(c, w, h),
            (_, None) => self.decode(),
        }
    }
}

/// A sample and when it arrived (time since the stream started, see `triggers`).
#[derive(Clone, Debug)]
pub struct Stamped<T> {
    pub at: Duration,
    pub value: T,
}

/// A bounded ring of mono audio with absolute sample positions.
pub struct AudioRing {
    pub sample_rate_hz: u32,
    capacity: usize,
    samples: VecDeque<f32>,
    /// Absolute position of `samples[0]`.
    start: u64,
    pub last_at: Option<Duration>,
    pub last_header: Header,
}

impl AudioRing {
    pub fn new(sample_rate_hz: u32, seconds: f64) -> Self {
        let capacity = ((sample_rate_hz as f64 * seconds).ceil() as usize).max(1);
        AudioRing { sample_rate_hz, capacity, samples: VecDeque::with_capacity(capacity), start: 0, last_at: None, last_header: Header::default() }
    }

    /// Appends samples; a rate change restarts the ring (positions restart too).
    pub fn push(&mut self, a: &AudioSamples, at: Duration, header: Header) {
        if a.sample_rate_hz != self.sample_rate_hz {
            let secs = self.capacity as f64 / self.sample_rate_hz as f64;
            *self = AudioRing::new(a.sample_rate_hz, secs);
        }
        self.samples.extend(a.samples.iter().copied());
        let excess = self.samples.len().saturating_sub(self.capacity);
        self.samples.drain(..excess);
        self.start += excess as u64;
        self.last_at = Some(at);
        self.last_header = header;
    }

    /// Absolute position one past the newest sample.
    pub fn end(&self) -> u64 {
        self.start + self.samples.len() as u64
    }

    pub fn len(&self) -> usize {
        self.samples.len()
    }

    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// `n` samples from absolute position `from` (clipped to what is held).
    pub fn window(&self, from: u64, n: usize) -> Option<AudioSamples> {
        let from = from.max(self.start);
        if from >= self.end() {
            return None;
        }
        let i = (from - self.start) as usize;
        let j = (i + n).min(self.samples.len());
        Some(AudioSamples { sample_rate_hz: self.sample_rate_hz, samples: self.samples.range(i..j).copied().collect() })
    }

    /// The whole held audio.
    pub fn all(&self) -> AudioSamples {
        AudioSamples { sample_rate_hz: self.sample_rate_hz, samples: self.samples.iter().copied().collect() }
    }
}

/// The node's latest samples.
pub struct Slots {
    pub vision: Option<Stamped<VisionMsg>>,
    /// The vision encoders' input size (`Engine::vision_input`): camera
    /// frames are decoded straight to it. None: decoded at full size.
    pub vision_input: Option<(u32, u32)>,
    /// The newest frame of each tactile topic (`tactile_topics` order; grown
    /// as topics first send).
    pub tactile: Vec<Option<Stamped<Image>>>,
    /// The newest complete clip from /audio_clip.
    pub clip: Option<Stamped<AudioSamples>>,
    pub audio: AudioRing,
    /// Onset (absolute position) of the newest impact in the ring.
    pub last_audio_onset: Option<u64>,
}

impl Slots {
    pub fn new(sample_rate_hz: u32, buffer_s: f64) -> Self {
        Slots { vision: None, vision_input: None, tactile: Vec::new(), clip: None, audio: AudioRing::new(sample_rate_hz, buffer_s), last_audio_onset: None }
    }

    fn fresh(at: Duration, now: Duration, max_age: Duration) -> bool {
        now.saturating_sub(at) <= max_age
    }

    /// The latest vision frame, decoded at full size, if not older than `max_age`.
    pub fn latest_vision(&self, now: Duration, max_age: Duration) -> Result<RgbImage, RequestError> {
        self.latest_vision_at(now, max_age, None)
    }

    /// The same decoded at `size` (None: full size).
    fn latest_vision_at(&self, now: Duration, max_age: Duration, size: Option<(u32, u32)>) -> Result<RgbImage, RequestError> {
        let s = self.vision.as_ref().filter(|s| Self::fresh(s.at, now, max_age)).ok_or(RequestError::MissingInput(Modality::Vision.name()))?;
        s.value.decode_at(size).map_err(|source| RequestError::Sample { what: "latest vision frame", source })
    }

    /// Keeps `frame` as the newest of tactile topic `topic`.
    pub fn set_touch(&mut self, topic: usize, frame: Stamped<Image>) {
        if self.tactile.len() <= topic {
            self.tactile.resize(topic + 1, None);
        }
        self.tactile[topic] = Some(frame);
    }

    /// The newest frame of tactile topic `topic`, if it has sent one.
    pub fn touch_of(&self, topic: usize) -> Option<&Stamped<Image>> {
        self.tactile.get(topic).and_then(Option::as_ref)
    }

    /// The tactile topic whose latest frame is the newest of all, if not older than `max_age`.
    pub fn latest_touch_topic(&self, now: Duration, max_age: Duration) -> Option<usize> {
        let fresh = self.tactile.iter().enumerate().filter_map(|(i, s)| s.as_ref().filter(|s| Self::fresh(s.at, now, max_age)).map(|s| (s.at, i)));
        // the newest; of equally new ones the first topic
        fresh.max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1))).map(|(_, i)| i)
    }

    /// The newest tactile frame of any topic, if not older than `max_age`.
    pub fn latest_touch(&self, now: Duration, max_age: Duration) -> Result<RgbImage, RequestError> {
        let s = self.latest_touch_topic(now, max_age).and_then(|i| self.touch_of(i)).ok_or(RequestError::MissingInput(Modality::Touch.name()))?;
        sample::image_from_msg(&s.value).map_err(|source| RequestError::Sample { what: "latest tactile frame", source })
    }

    /// Fills the modalities of `query` that `inputs` lacks with the latest
    /// samples (a pair query's other modality; vision at `vision_input`), or
    /// says which one is missing.
    pub fn complete(&self, query: Side, mut inputs: SensorData, now: Duration, max_age: Duration, audio_window_s: f64) -> Result<SensorData, RequestError> {
        for m in query.modalities() {
            if inputs.has(m) {
                continue;
            }
            match m {
                Modality::Vision => inputs.vision = Some(self.latest_vision_at(now, max_age, self.vision_input)?),
                Modality::Touch => inputs.touch = Some(self.latest_touch(now, max_age)?),
                Modality::Audio => inputs.audio = Some(self.latest_audio(now, max_age, audio_window_s)?),
            }
        }
        Ok(inputs)
    }

    /// The latest audio: `window_s` seconds (at the source's own rate) from
    /// the newest clip on /audio_clip, or from the last impact onset in the
    /// /audio ring, whichever is newer.
    pub fn latest_audio(&self, now: Duration, max_age: Duration, window_s: f64) -> Result<AudioSamples, RequestError> {
        let ring_fresh = self.audio.last_at.filter(|t| Self::fresh(*t, now, max_age));
        let clip_fresh = self.clip.as_ref().filter(|c| Self::fresh(c.at, now, max_age));
        let samples = |rate: u32| (window_s * rate as f64) as usize;
        match (clip_fresh, ring_fresh) {
            (Some(c), r) if r.is_none_or(|r| c.at >= r) => Ok(crop_at_onset(&c.value, samples(c.value.sample_rate_hz))),
            (_, Some(_)) if !self.audio.is_empty() => {
                let window = samples(self.audio.sample_rate_hz);
                match self.last_audio_onset.and_then(|o| self.audio.window(o, window)) {
                    Some(w) => Ok(w),
                    None => Ok(crop_at_onset(&self.audio.all(), window)),
                }
            }
            _ => Err(RequestError::MissingInput(Modality::Audio.name())),
        }
    }
}

/// `window` samples from the impact onset found by energy (the core's detector).
pub fn crop_at_onset(a: &AudioSamples, window: usize) -> AudioSamples {
    let onset = crate::preprocess::onset::detect_onset(&a.samples, a.sample_rate_hz).min(a.samples.len().saturating_sub(1));
    let end = (onset + window).min(a.samples.len());
    AudioSamples { sample_rate_hz: a.sample_rate_hz, samples: a.samples[onset..end].to_vec() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_is_bounded_and_positions_are_absolute() {
        let mut r = AudioRing::new(100, 1.0);
        let now = Duration::ZERO;
        for k in 0..10 {
            let chunk = AudioSamples { sample_rate_hz: 100, samples: (0..37).map(|i| (k * 37 + i) as f32).collect() };
            r.push(&chunk, now, Header::default());
        }
        assert_eq!(r.len(), 100);
        assert_eq!(r.end(), 370);
        let w = r.window(300, 5).unwrap();
        assert_eq!(w.samples, vec![300.0, 301.0, 302.0, 303.0, 304.0]);
        // Positions that fell out of the ring are clipped to the oldest held.
        assert_eq!(r.window(0, 1).unwrap().samples, vec![270.0]);
        assert!(r.window(370, 1).is_none());
    }

    #[test]
    fn stale_or_missing_samples_are_refused() {
        let s = Slots::new(16000, 2.0);
        let now = Duration::ZERO;
        assert!(matches!(s.latest_vision(now, Duration::from_secs(1)), Err(RequestError::MissingInput("vision"))));
        assert!(matches!(s.latest_audio(now, Duration::from_secs(1), 1.0), Err(RequestError::MissingInput("audio"))));
        let mut s = s;
        let img = Image { width: 1, height: 1, encoding: "rgb8".into(), step: 3, data: vec![1, 2, 3], ..Default::default() };
        s.set_touch(1, Stamped { at: now, value: img.clone() });
        assert!(s.latest_touch(now, Duration::from_secs(1)).is_ok());
        let later = now + Duration::from_secs(3);
        assert!(matches!(s.latest_touch(later, Duration::from_secs(1)), Err(RequestError::MissingInput("touch"))));
        // Of several tactile topics, the newest frame is the latest touch sample.
        s.set_touch(0, Stamped { at: now + Duration::from_millis(10), value: img.clone() });
        assert_eq!(s.latest_touch_topic(now + Duration::from_millis(20), Duration::from_secs(1)), Some(0));
        s.set_touch(1, Stamped { at: now + Duration::from_millis(30), value: img });
        assert_eq!(s.latest_touch_topic(now + Duration::from_millis(40), Duration::from_secs(1)), Some(1));
    }

    #[test]
    fn audio_window_is_in_seconds_at_the_clips_own_rate() {
        // /audio is configured for 16 kHz but a 44.1 kHz clip arrives on /audio_clip:
        // the query is 0.5 s of the clip, not 0.5 s worth of 16 kHz samples.
        let mut s = Slots::new(16000, 2.0);
        let now = Duration::ZERO;
        let samples: Vec<f32> = (0..88_200).map(|i| if i < 100 { 0.0 } else { ((i as f32) * 0.05).sin() * 0.5 }).collect();
        s.clip = Some(Stamped { at: now, value: AudioSamples { sample_rate_hz: 44_100, samples } });
        let a = s.latest_audio(now, Duration::from_secs(1), 0.5).unwrap();
        assert_eq!(a.sample_rate_hz, 44_100);
        assert_eq!(a.samples.len(), 22_050);
    }
}
