//! Simulated sensors of one object at a time, from the dataset generator: a
//! 640x480 rgb8 camera, a tactile sensor that rests, touches and releases, and
//! a 44.1 kHz microphone (S16LE AudioData chunks, format on /audio_info) with
//! an impact every cycle and near-silence between. A time-ordered stream of
//! wire messages (no clock, no DDS): `ros::simulate` publishes it in real
//! time (`vat-cmr sim`, `demo`, the tests and the bench), `bag record-sim`
//! writes it to a bag.

use crate::live::engine::SensorData;
use image::RgbImage;

use crate::live::sample::{pcm_s16le, resize, AudioSamples};
use crate::dataset::{self, RenderOptions, Split};
use crate::wire::{AudioData, AudioInfo, Header, Image, Time};

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("configuration parameter object: unknown object `{0}`")]
    UnknownObject(String),
    #[error("configuration parameter object: no objects to simulate")]
    NoObjects,
}

#[derive(Clone, Debug)]
pub struct SimOptions {
    pub objects: Vec<String>,
    pub seed: u64,
    pub split: Split,
    pub camera_hz: f64,
    pub tactile_hz: f64,
    /// Seconds per object (one contact and one impact each).
    pub period_s: f64,
    pub camera_size: (u32, u32),
    pub tactile_size: (u32, u32),
    pub sample_rate_hz: u32,
    pub chunk_s: f64,
    /// Stop after this long (None: until stopped).
    pub duration_s: Option<f64>,
    /// How the sensors sense (default: nominal).
    pub conditions: dataset::Conditions,
    /// The objects `objects` names (empty: the paper's catalogue).
    pub catalogue: Vec<dataset::Object>,
}

impl Default for SimOptions {
    fn default() -> Self {
        SimOptions {
            objects: vec!["steel_pan".into()],
            seed: 2026,
            split: Split::Test,
            camera_hz: 30.0,
            tactile_hz: 30.0,
            period_s: 4.0,
            camera_size: (640, 480),
            tactile_size: (320, 240),
            sample_rate_hz: 44_100,
            chunk_s: 0.05,
            duration_s: None,
            conditions: dataset::Conditions::default(),
            catalogue: Vec::new(),
        }
    }
}

struct Cycle {
    object: String,
    vision: Image,
    contact: Image,
    rest: Image,
    audio: Vec<f32>,
}

/// An /enroll request carrying `samples` (each with all three modalities; the
/// first in the single fields, the rest in `more_*`), as a client sends them.
pub fn enroll_request(object_id: &str, samples: &[SensorData]) -> crate::wire::EnrollRequest {
    let img = |f: &Option<RgbImage>| f.as_ref().map(|f| crate::live::sample::image_to_msg(f, Header::default())).unwrap_or_default();
    let clip = |d: &SensorData| d.audio.as_ref().map(|a| crate::live::sample::audio_to_clip(a, Header::default())).unwrap_or_default();
    let (first, rest) = samples.split_first().map_or((None, &[][..]), |(f, r)| (Some(f), r));
    crate::wire::EnrollRequest {
        object_id: object_id.into(),
        vision: first.map(|d| img(&d.vision)).unwrap_or_default(),
        touch: first.map(|d| img(&d.touch)).unwrap_or_default(),
        audio: first.map(clip).unwrap_or_default(),
        more_vision: rest.iter().map(|d| img(&d.vision)).collect(),
        more_touch: rest.iter().map(|d| img(&d.touch)).collect(),
        more_audio: rest.iter().map(clip).collect(),
    }
}

/// One generator sample as query inputs (what the sim publishes, before resizing).
pub fn generator_sample(object: &dataset::Object, seed: u64, split: Split, index: u64, options: &RenderOptions) -> SensorData {
    let s = dataset::render_sample(object, seed, split, index, options);
    SensorData {
        vision: Some(s.vision),
        touch: Some(s.touch),
        audio: Some(AudioSamples { sample_rate_hz: options.sample_rate_hz, samples: s.audio }),
        touch_more: Vec::new(),
    }
}

fn image(f: &RgbImage, header: Header) -> Image {
    crate::live::sample::image_to_msg(f, header)
}

fn render(object: &dataset::Object, o: &SimOptions, index: u64) -> Cycle {
    let opts = RenderOptions { image_size: 128, sample_rate_hz: o.sample_rate_hz, conditions: o.conditions.clone(), ..Default::default() };
    let s = dataset::render_sample(object, o.seed, o.split, index, &opts);
    let (v, t) = (s.vision, s.touch);
    // The resting gel: the tactile image's border colour everywhere.
    let (w, h) = (t.width() as usize, t.height() as usize);
    let mut border = [0f32; 3];
    let mut n = 0.0;
    for y in [0, h - 1] {
        for x in 0..w {
            for c in 0..3 {
                border[c] += t.as_raw()[(y * w + x) * 3 + c] as f32;
            }
            n += 1.0;
        }
    }
    let rest = RgbImage::from_pixel(o.tactile_size.0, o.tactile_size.1, image::Rgb(border.map(|b| (b / n) as u8)));
    Cycle {
        object: object.id.to_string(),
        vision: image(&resize(&v, o.camera_size.0, o.camera_size.1), Header::default()),
        contact: image(&resize(&t, o.tactile_size.0, o.tactile_size.1), Header::default()),
        rest: image(&rest, Header::default()),
        audio: s.audio,
    }
}

fn stamped(img: &Image, stamp: Time) -> Image {
    let mut i = img.clone();
    i.header = Header { stamp, frame_id: "sim".into() };
    i
}

/// One message of the simulated streams, `t_s` seconds after the start.
#[derive(Clone, Debug)]
pub enum SimMessage {
    Camera(Image),
    Tactile(Image),
    Audio(AudioData),
    AudioInfo(AudioInfo),
    /// The object shown from now on (ground truth).
    Truth(String),
}

/// The simulated streams as a time-ordered sequence (no clock, no DDS):
/// `sim` publishes it in real time, `bag record-sim` writes it to a bag.
/// Image header stamps are `start_ns + t`.
pub struct SimStream {
    catalogue: Vec<dataset::Object>,
    /// Catalogue indices of the objects shown, in turn.
    objects: Vec<usize>,
    o: SimOptions,
    start_ns: i64,
    cycle_no: u64,
    next_cam: f64,
    next_tac: f64,
    next_audio: f64,
    next_info: f64,
    audio_pos: usize,
    noise: crate::dataset::rng::Rng,
    chunk: usize,
    impact_at: usize,
    cur: Cycle,
    pending: std::collections::VecDeque<(f64, SimMessage)>,
}

impl SimStream {
    pub fn new(o: &SimOptions, start_ns: i64) -> Result<SimStream, SimError> {
        let catalogue = if o.catalogue.is_empty() { dataset::catalogue() } else { o.catalogue.clone() };
        let objects: Vec<usize> = o
            .objects
            .iter()
            .map(|id| catalogue.iter().position(|c| &*c.id == id.as_str()).ok_or_else(|| SimError::UnknownObject(id.clone())))
            .collect::<Result<_, _>>()?;
        if objects.is_empty() {
            return Err(SimError::NoObjects);
        }
        let cur = render(&catalogue[objects[0]], o, 0);
        let mut pending = std::collections::VecDeque::new();
        pending.push_back((0.0, SimMessage::Truth(cur.object.clone())));
        Ok(SimStream {
            catalogue,
            objects,
            o: o.clone(),
            start_ns,
            cycle_no: 0,
            next_cam: 0.0,
            next_tac: 0.0,
            next_audio: 0.0,
            next_info: 0.0,
            audio_pos: 0,
            noise: crate::dataset::rng::Rng::keyed(&[o.seed, 99]),
            chunk: (o.chunk_s * o.sample_rate_hz as f64) as usize,
            impact_at: (0.45 * o.period_s * o.sample_rate_hz as f64) as usize,
            cur,
            pending,
        })
    }

    fn stamp(&self, t: f64) -> Time {
        Time::from_nanos(self.start_ns + (t * 1e9) as i64)
    }
}

impl Iterator for SimStream {
    type Item = (f64, SimMessage);

    fn next(&mut self) -> Option<(f64, SimMessage)> {
        if let Some(m) = self.pending.pop_front() {
            return Some(m);
        }
        let o = &self.o;
        // the earliest due stream, in a fixed order on ties
        let t = self.next_cam.min(self.next_tac).min(self.next_audio).min(self.next_info);
        if o.duration_s.is_some_and(|d| t >= d) {
            return None;
        }
        let c = (t / o.period_s) as u64;
        if c != self.cycle_no {
            self.cycle_no = c;
            let obj = &self.catalogue[self.objects[(c as usize) % self.objects.len()]];
            self.cur = render(obj, o, c / self.objects.len() as u64);
            self.audio_pos = 0;
            self.pending.push_back((t, SimMessage::Truth(self.cur.object.clone())));
        }
        let in_cycle = t - c as f64 * o.period_s;
        let msg = if t == self.next_cam {
            self.next_cam += 1.0 / o.camera_hz;
            SimMessage::Camera(stamped(&self.cur.vision, self.stamp(t)))
        } else if t == self.next_tac {
            self.next_tac += 1.0 / o.tactile_hz;
            let touching = in_cycle >= 0.25 * o.period_s && in_cycle < 0.6 * o.period_s;
            let img = if touching { &self.cur.contact } else { &self.cur.rest };
            SimMessage::Tactile(stamped(img, self.stamp(t)))
        } else if t == self.next_info {
            self.next_info += 1.0;
            SimMessage::AudioInfo(AudioInfo { channels: 1, sample_rate: o.sample_rate_hz, sample_format: "S16LE".into(), bitrate: 0, coding_format: "pcm".into() })
        } else {
            self.next_audio += o.chunk_s;
            let (cur, impact_at, noise) = (&self.cur, self.impact_at, &mut self.noise);
            let samples: Vec<f32> = (self.audio_pos..self.audio_pos + self.chunk)
                .map(|i| {
                    let imp = if i >= impact_at { cur.audio.get(i - impact_at).copied().unwrap_or(0.0) } else { 0.0 };
                    imp + 0.0005 * noise.noise()
                })
                .collect();
            self.audio_pos += self.chunk;
            SimMessage::Audio(AudioData { data: pcm_s16le(&samples) })
        };
        self.pending.push_back((t, msg));
        self.pending.pop_front()
    }
}

