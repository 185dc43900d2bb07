//! Simulated sensors of one object at a time, from the dataset generator: a
//! 640x480 rgb8 camera, a tactile sensor that rests, touches and releases, and
//! a 44.1 kHz microphone (S16LE AudioData chunks, format on /audio_info) with an impact every cycle and
//! near-silence between. Used by `vat-cmr sim`, `demo`, the tests and the bench.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use ros2_client::Publisher;

use super::node::NodeError;
use super::peer::Peer;
use super::qos::sensor_qos;
use super::engine::QueryInputs;
use super::sample::{pcm_s16le, resize, AudioSamples, RgbFrame};
use super::services::now_stamp;
use super::topics;
use crate::dataset::{self, RenderOptions, Split};
use crate::wire::{AudioData, AudioInfo, Header, Image, Time};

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
        }
    }
}

/// What was shown when: (stamp, object id), for ground truth.
pub type Truth = Arc<Mutex<Vec<(i64, String)>>>;

struct Cycle {
    object: String,
    vision: Image,
    contact: Image,
    rest: Image,
    audio: Vec<f32>,
}

fn from_rgb(i: image::RgbImage) -> RgbFrame {
    RgbFrame { width: i.width(), height: i.height(), rgb: i.into_raw() }
}

/// One generator sample as query inputs (what the sim publishes, before resizing).
pub fn generator_sample(object: &dataset::Object, seed: u64, split: Split, index: u64, options: &RenderOptions) -> QueryInputs {
    let s = dataset::render_sample(object, seed, split, index, options);
    QueryInputs {
        vision: Some(from_rgb(s.vision)),
        touch: Some(from_rgb(s.touch)),
        audio: Some(AudioSamples { sample_rate_hz: options.sample_rate_hz, samples: s.audio }),
    }
}

fn image(f: &RgbFrame, header: Header) -> Image {
    super::sample::image_to_msg(f, header)
}

fn render(object: &dataset::Object, o: &SimOptions, index: u64) -> Cycle {
    let opts = RenderOptions { image_size: 128, sample_rate_hz: o.sample_rate_hz, ..Default::default() };
    let s = dataset::render_sample(object, o.seed, o.split, index, &opts);
    let (v, t) = (from_rgb(s.vision), from_rgb(s.touch));
    // The resting gel: the tactile image's border colour everywhere.
    let (w, h) = (t.width as usize, t.height as usize);
    let mut border = [0f32; 3];
    let mut n = 0.0;
    for y in [0, h - 1] {
        for x in 0..w {
            for c in 0..3 {
                border[c] += t.rgb[(y * w + x) * 3 + c] as f32;
            }
            n += 1.0;
        }
    }
    let rest = RgbFrame { width: o.tactile_size.0, height: o.tactile_size.1, rgb: (0..o.tactile_size.0 * o.tactile_size.1).flat_map(|_| border.map(|b| (b / n) as u8)).collect() };
    Cycle {
        object: object.id.to_string(),
        vision: image(&resize(&v, o.camera_size.0, o.camera_size.1), Header::default()),
        contact: image(&resize(&t, o.tactile_size.0, o.tactile_size.1), Header::default()),
        rest: image(&rest, Header::default()),
        audio: s.audio,
    }
}

pub struct SimPublishers {
    camera: Publisher<Image>,
    tactile: Publisher<Image>,
    audio: Publisher<AudioData>,
    info: Publisher<AudioInfo>,
}

impl SimPublishers {
    pub fn new(peer: &mut Peer) -> Result<SimPublishers, NodeError> {
        Ok(SimPublishers {
            camera: peer.publisher(topics::CAMERA, topics::image_type(), sensor_qos())?,
            tactile: peer.publisher(topics::TACTILE, topics::image_type(), sensor_qos())?,
            audio: peer.publisher(topics::AUDIO, topics::audio_type(), sensor_qos())?,
            info: peer.publisher(topics::AUDIO_INFO, topics::audio_info_type(), sensor_qos())?,
        })
    }

    /// Waits until the node's camera reader is matched (or `timeout`).
    pub fn wait_for_node(&self, peer: &Peer, timeout: Duration) -> bool {
        peer.wait_for_reader(&self.camera, timeout) && peer.wait_for_reader(&self.audio, timeout)
    }
}

fn stamped(img: &Image, stamp: Time) -> Image {
    let mut i = img.clone();
    i.header = Header { stamp, frame_id: "sim".into() };
    i
}

/// Publishes until `stop` or the duration; records the truth per stamp.
pub fn run(pubs: &SimPublishers, o: &SimOptions, stop: &AtomicBool, truth: Option<&Truth>) -> Result<(), NodeError> {
    let cat = dataset::catalogue();
    let objects: Vec<&dataset::Object> = o
        .objects
        .iter()
        .map(|id| cat.iter().find(|c| c.id == id).ok_or_else(|| NodeError::Config { name: "object", message: format!("unknown object `{id}`") }))
        .collect::<Result<_, _>>()?;
    let start = Instant::now();
    let mut cycle_no = 0u64;
    let mut next_cam = 0.0f64;
    let mut next_tac = 0.0f64;
    let mut next_audio = 0.0f64;
    let mut next_info = 0.0f64;
    let mut audio_pos = 0usize; // sample position within the cycle
    let mut noise = crate::dataset::rng::Rng::keyed(&[o.seed, 99]);
    let chunk = (o.chunk_s * o.sample_rate_hz as f64) as usize;
    let impact_at = (0.45 * o.period_s * o.sample_rate_hz as f64) as usize;
    let mut cur = render(objects[0], o, 0);
    if let Some(t) = truth {
        t.lock().unwrap().push((now_stamp().as_nanos(), cur.object.clone()));
    }
    loop {
        let t = start.elapsed().as_secs_f64();
        if stop.load(Ordering::Relaxed) || o.duration_s.is_some_and(|d| t >= d) {
            return Ok(());
        }
        let c = (t / o.period_s) as u64;
        if c != cycle_no {
            cycle_no = c;
            let obj = objects[(c as usize) % objects.len()];
            cur = render(obj, o, c / objects.len() as u64);
            audio_pos = 0;
            if let Some(tr) = truth {
                tr.lock().unwrap().push((now_stamp().as_nanos(), cur.object.clone()));
            }
        }
        let in_cycle = t - c as f64 * o.period_s;
        if t >= next_cam {
            next_cam += 1.0 / o.camera_hz;
            if let Err(e) = pubs.camera.publish(stamped(&cur.vision, now_stamp())) {
                log::warn!("camera publish: {e:?}");
            }
        }
        if t >= next_tac {
            next_tac += 1.0 / o.tactile_hz;
            let touching = in_cycle >= 0.25 * o.period_s && in_cycle < 0.6 * o.period_s;
            let img = if touching { &cur.contact } else { &cur.rest };
            if let Err(e) = pubs.tactile.publish(stamped(img, now_stamp())) {
                log::warn!("tactile publish: {e:?}");
            }
        }
        if t >= next_info {
            next_info += 1.0;
            let info = AudioInfo { channels: 1, sample_rate: o.sample_rate_hz, sample_format: "S16LE".into(), bitrate: 0, coding_format: "pcm".into() };
            let _ = pubs.info.publish(info);
        }
        if t >= next_audio {
            next_audio += o.chunk_s;
            let samples: Vec<f32> = (audio_pos..audio_pos + chunk)
                .map(|i| {
                    let imp = if i >= impact_at { cur.audio.get(i - impact_at).copied().unwrap_or(0.0) } else { 0.0 };
                    imp + 0.0005 * noise.noise()
                })
                .collect();
            audio_pos += chunk;
            if let Err(e) = pubs.audio.publish(AudioData { data: pcm_s16le(&samples) }) {
                log::warn!("audio publish: {e:?}");
            }
        }
        let next = next_cam.min(next_tac).min(next_audio);
        let wait = next - start.elapsed().as_secs_f64();
        if wait > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(wait.min(0.05)));
        }
    }
}

/// The object shown at `stamp_ns`.
pub fn truth_at(truth: &Truth, stamp_ns: i64) -> Option<String> {
    let t = truth.lock().ok()?;
    t.iter().rev().find(|(s, _)| *s <= stamp_ns).map(|(_, o)| o.clone())
}
