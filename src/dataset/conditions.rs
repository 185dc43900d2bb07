//! Robot-like sensing conditions: how a real camera, gel sensor and microphone
//! degrade what the studio renderers produce. `Conditions` holds the ranges
//! (the knobs, with named presets `nominal`, `robot`, `harsh`);
//! `SampleConditions` is one sample's draw from them.
//!
//! The draw comes from its own generator keyed by the sample's key and a
//! stream id, so conditions never change any other draw: a sample under
//! `robot` has the same pose, contact and strike as under `nominal`, and
//! `nominal` output is byte-identical to a generator without conditions.

use super::rng::Rng;
use serde::Serialize;

/// Version of the conditions' rendering rules, recorded in manifests.
pub const CONDITIONS_VERSION: &str = "1.0.0";
const CONDITIONS_STREAM: u64 = 0xC0_4D17;
const SHARE_STREAM: u64 = 0x5_4A4E;

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CameraKnobs {
    /// Exposure gain, log-uniform between the two.
    pub exposure: (f32, f32),
    /// Red and blue white-balance gains relative to green: 1 +- this.
    pub white_balance: f32,
    /// Sensor noise standard deviation (fraction of full scale).
    pub noise_sigma: (f32, f32),
    /// Camera roll about the optical axis: +- this (deg).
    pub roll_deg: f32,
    /// Look-at point off the object's centre: +- this many bounding radii per image axis.
    pub aim_offset: f32,
    /// Backdrop brightness relative to the studio's, and per-channel tint 1 +- the second.
    pub backdrop_level: (f32, f32),
    pub backdrop_tint: f32,
    /// Motion blur length, up to this many pixels of a 128 px image.
    pub motion_blur_px: f32,
    /// Probability that something (a gripper finger, another object) is in
    /// front of the object, and the largest share of the object's width it hides.
    pub occlusion_prob: f32,
    pub occlusion_max: f32,
    /// Up to this many other things in the background.
    pub clutter: u32,
    /// Viewpoint range, elevation (deg) and distance (bounding radii); `None`
    /// keeps the render options' own `Variation` ranges.
    pub elevation_deg: Option<(f32, f32)>,
    pub distance: Option<(f32, f32)>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TouchKnobs {
    /// Probability that the pad hangs over an edge of the object (partial
    /// contact), and the largest share of the pad left out.
    pub edge_prob: f32,
    pub edge_max: f32,
    /// Slip: the imprint smeared along the surface by up to this much (mm).
    pub shear_mm: f32,
    /// Gel-to-gel variation between sensors: colour and light gain 1 +- this.
    pub gel_variation: f32,
    /// Sensor resolution as a share of the image size (1 = full).
    pub resolution: f32,
    /// Where the pad lands: the contact normal within this many degrees of
    /// horizontal, a grasp on the side of the object; `None`: anywhere on it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact_elevation_deg: Option<f32>,
    /// How deep the gel is pressed into the object (mm), drawn between the
    /// two (a gripper's force controller holding the press); `None`: the
    /// render options' own range.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth_mm: Option<(f32, f32)>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AudioKnobs {
    /// Background noise (motor hum and babble-like noise mixed) at an SNR
    /// drawn between the two (dB); `None`: only the microphone's own noise.
    pub snr_db: Option<(f32, f32)>,
    /// Room reverberation time RT60 (s); (0, 0): an anechoic room.
    pub rt60_s: (f32, f32),
    /// Probability the preamp clips, and the drive range when it does.
    pub clip_prob: f32,
    pub clip_drive: (f32, f32),
    /// The strike lands up to this much later than usual (s).
    pub onset_jitter_s: f32,
    /// Where the strike lands: its surface normal within this many degrees of
    /// horizontal, a tap on the side of the object; `None`: anywhere on it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strike_elevation_deg: Option<f32>,
}

/// Probability of each modality being left out of a sample (the file holds a
/// black image or silence, and `samples.csv` names it in `missing`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MissingKnobs {
    pub vision: f32,
    pub touch: f32,
    pub audio: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Conditions {
    /// The preset the knobs started from (`custom` once one was changed).
    pub preset: String,
    pub camera: CameraKnobs,
    pub touch: TouchKnobs,
    pub audio: AudioKnobs,
    pub missing: MissingKnobs,
    /// The share of samples drawn under these knobs; the others are nominal
    /// (training augmentation: `share=0.5` mixes the studio and the robot).
    /// Not written to manifests at 1, so earlier manifests are unchanged.
    #[serde(skip_serializing_if = "is_one")]
    pub share: f32,
}

fn is_one(x: &f32) -> bool {
    *x == 1.0
}

#[derive(Debug, thiserror::Error)]
pub enum ConditionsError {
    #[error("unknown condition preset `{0}`: expected nominal, robot or harsh")]
    UnknownPreset(String),
    #[error("unknown condition knob `{0}`; the knobs are: {1}")]
    UnknownKnob(String, String),
    #[error("condition {key}={value}: {reason}")]
    BadValue { key: String, value: String, reason: String },
    #[error("--condition expects KEY=VALUE, got `{0}`")]
    Syntax(String),
}

impl Default for Conditions {
    fn default() -> Self {
        nominal().clone()
    }
}

/// The nominal preset, built once (`draw` compares against it for every sample).
fn nominal() -> &'static Conditions {
    static NOMINAL: std::sync::OnceLock<Conditions> = std::sync::OnceLock::new();
    NOMINAL.get_or_init(|| Conditions::preset("nominal").expect("nominal exists"))
}

impl Conditions {
    pub const PRESETS: [&'static str; 3] = ["nominal", "robot", "harsh"];

    /// A named preset: `nominal` is the studio (today's look), `robot` what a
    /// robot's sensors meet in a lab, `harsh` a bad day on a shop floor.
    pub fn preset(name: &str) -> Result<Conditions, ConditionsError> {
        let (camera, touch, audio) = match name {
            "nominal" => (
                CameraKnobs {
                    exposure: (1.0, 1.0),
                    white_balance: 0.0,
                    noise_sigma: (1.5 / 255.0, 1.5 / 255.0),
                    roll_deg: 0.0,
                    aim_offset: 0.0,
                    backdrop_level: (1.0, 1.0),
                    backdrop_tint: 0.0,
                    motion_blur_px: 0.0,
                    occlusion_prob: 0.0,
                    occlusion_max: 0.0,
                    clutter: 0,
                    elevation_deg: None,
                    distance: None,
                },
                TouchKnobs { edge_prob: 0.0, edge_max: 0.0, shear_mm: 0.0, gel_variation: 0.0, resolution: 1.0, contact_elevation_deg: None, depth_mm: None },
                AudioKnobs { snr_db: None, rt60_s: (0.0, 0.0), clip_prob: 0.0, clip_drive: (1.0, 1.0), onset_jitter_s: 0.0, strike_elevation_deg: None },
            ),
            // The camera ranges of the generator-1.2.0 experiment
            // (onnx/results/experiments/camera_conditions), plus blur, occlusion and clutter.
            "robot" => (
                CameraKnobs {
                    exposure: (0.75, 1.5),
                    white_balance: 0.1,
                    noise_sigma: (1.0 / 255.0, 5.0 / 255.0),
                    roll_deg: 12.0,
                    aim_offset: 0.18,
                    backdrop_level: (0.6, 1.33),
                    backdrop_tint: 0.08,
                    motion_blur_px: 3.0,
                    occlusion_prob: 0.2,
                    occlusion_max: 0.25,
                    clutter: 2,
                    elevation_deg: None,
                    distance: None,
                },
                TouchKnobs { edge_prob: 0.2, edge_max: 0.4, shear_mm: 0.4, gel_variation: 0.08, resolution: 1.0, contact_elevation_deg: None, depth_mm: None },
                AudioKnobs { snr_db: Some((20.0, 35.0)), rt60_s: (0.1, 0.4), clip_prob: 0.05, clip_drive: (1.5, 3.0), onset_jitter_s: 0.03, strike_elevation_deg: None },
            ),
            "harsh" => (
                CameraKnobs {
                    exposure: (0.5, 2.0),
                    white_balance: 0.2,
                    noise_sigma: (3.0 / 255.0, 10.0 / 255.0),
                    roll_deg: 25.0,
                    aim_offset: 0.3,
                    backdrop_level: (0.4, 1.6),
                    backdrop_tint: 0.15,
                    motion_blur_px: 8.0,
                    occlusion_prob: 0.5,
                    occlusion_max: 0.45,
                    clutter: 4,
                    elevation_deg: Some((-25.0, 85.0)),
                    distance: Some((2.0, 4.5)),
                },
                TouchKnobs { edge_prob: 0.45, edge_max: 0.6, shear_mm: 1.0, gel_variation: 0.2, resolution: 0.5, contact_elevation_deg: None, depth_mm: None },
                AudioKnobs { snr_db: Some((5.0, 20.0)), rt60_s: (0.3, 0.9), clip_prob: 0.25, clip_drive: (2.0, 6.0), onset_jitter_s: 0.1, strike_elevation_deg: None },
            ),
            other => return Err(ConditionsError::UnknownPreset(other.to_string())),
        };
        Ok(Conditions { preset: name.to_string(), camera, touch, audio, missing: MissingKnobs { vision: 0.0, touch: 0.0, audio: 0.0 }, share: 1.0 })
    }

    /// Whether every knob is the studio's (whatever the preset is called).
    pub fn is_nominal(&self) -> bool {
        let n = nominal();
        self.camera == n.camera && self.touch == n.touch && self.audio == n.audio && self.missing == n.missing
    }

    /// The knob names `set` accepts.
    pub const KNOBS: [&'static str; 30] = [
        "camera.exposure", "camera.white_balance", "camera.noise_sigma", "camera.roll_deg", "camera.aim_offset",
        "camera.backdrop_level", "camera.backdrop_tint", "camera.motion_blur_px", "camera.occlusion_prob",
        "camera.occlusion_max", "camera.clutter", "camera.elevation_deg", "camera.distance", "touch.edge_prob",
        "touch.edge_max", "touch.shear_mm", "touch.gel_variation", "touch.resolution", "touch.contact_elevation_deg", "touch.depth_mm", "audio.snr_db", "audio.rt60_s",
        "audio.clip_prob", "audio.clip_drive", "audio.onset_jitter_s", "audio.strike_elevation_deg", "missing.vision", "missing.touch",
        "missing.audio", "share",
    ];

    /// Sets one knob from `KEY=VALUE`: a number, or `LO:HI` for a range
    /// (`audio.snr_db=off` turns the background noise off).
    pub fn set(&mut self, assignment: &str) -> Result<(), ConditionsError> {
        let (key, value) = assignment.split_once('=').ok_or_else(|| ConditionsError::Syntax(assignment.to_string()))?;
        let bad = |reason: &str| ConditionsError::BadValue { key: key.to_string(), value: value.to_string(), reason: reason.to_string() };
        let num = |lo: f32, hi: f32| -> Result<f32, ConditionsError> {
            let x: f32 = value.trim().parse().map_err(|_| bad("expected a number"))?;
            if x.is_finite() && (lo..=hi).contains(&x) {
                Ok(x)
            } else {
                Err(bad(&format!("expected a number within {lo}..={hi}")))
            }
        };
        let range = |lo: f32, hi: f32| -> Result<(f32, f32), ConditionsError> {
            let parse = |s: &str| s.trim().parse::<f32>().ok().filter(|x| x.is_finite() && (lo..=hi).contains(x));
            let pair = match value.split_once(':') {
                Some((a, b)) => parse(a).zip(parse(b)),
                None => parse(value).map(|x| (x, x)),
            };
            match pair {
                Some((a, b)) if a <= b => Ok((a, b)),
                _ => Err(bad(&format!("expected LO:HI (or one number) with {lo} <= LO <= HI <= {hi}"))),
            }
        };
        let (c, t, a, m) = (&mut self.camera, &mut self.touch, &mut self.audio, &mut self.missing);
        match key {
            "camera.exposure" => c.exposure = range(0.05, 20.0)?,
            "camera.white_balance" => c.white_balance = num(0.0, 0.9)?,
            "camera.noise_sigma" => c.noise_sigma = range(0.0, 0.5)?,
            "camera.roll_deg" => c.roll_deg = num(0.0, 180.0)?,
            "camera.aim_offset" => c.aim_offset = num(0.0, 1.0)?,
            "camera.backdrop_level" => c.backdrop_level = range(0.0, 3.0)?,
            "camera.backdrop_tint" => c.backdrop_tint = num(0.0, 0.9)?,
            "camera.motion_blur_px" => c.motion_blur_px = num(0.0, 32.0)?,
            "camera.occlusion_prob" => c.occlusion_prob = num(0.0, 1.0)?,
            "camera.occlusion_max" => c.occlusion_max = num(0.0, 0.9)?,
            "camera.clutter" => c.clutter = num(0.0, 8.0)? as u32,
            "camera.elevation_deg" => c.elevation_deg = Some(range(-89.0, 89.0)?),
            "camera.distance" => c.distance = Some(range(1.5, 10.0)?),
            "touch.edge_prob" => t.edge_prob = num(0.0, 1.0)?,
            "touch.edge_max" => t.edge_max = num(0.0, 0.9)?,
            "touch.shear_mm" => t.shear_mm = num(0.0, 5.0)?,
            "touch.gel_variation" => t.gel_variation = num(0.0, 0.5)?,
            "touch.resolution" => t.resolution = num(0.1, 1.0)?,
            "touch.contact_elevation_deg" => t.contact_elevation_deg = Some(num(5.0, 90.0)?),
            // the gel is 3 mm thick: the imprint saturates there
            "touch.depth_mm" => t.depth_mm = Some(range(0.1, 3.0)?),
            "audio.snr_db" if value.trim() == "off" => a.snr_db = None,
            "audio.snr_db" => a.snr_db = Some(range(-20.0, 80.0)?),
            "audio.rt60_s" => a.rt60_s = range(0.0, 3.0)?,
            "audio.strike_elevation_deg" => a.strike_elevation_deg = Some(num(5.0, 90.0)?),
            "audio.clip_prob" => a.clip_prob = num(0.0, 1.0)?,
            "audio.clip_drive" => a.clip_drive = range(1.0, 50.0)?,
            "audio.onset_jitter_s" => a.onset_jitter_s = num(0.0, 0.5)?,
            "missing.vision" => m.vision = num(0.0, 1.0)?,
            "missing.touch" => m.touch = num(0.0, 1.0)?,
            "missing.audio" => m.audio = num(0.0, 1.0)?,
            "share" => {
                self.share = num(0.0, 1.0)?;
                return Ok(()); // the knobs stay the preset's: its name does too
            }
            other => return Err(ConditionsError::UnknownKnob(other.to_string(), Self::KNOBS.join(", "))),
        }
        self.preset = "custom".to_string();
        Ok(())
    }

    /// One sample's conditions, drawn from the sample's own conditions stream.
    /// Under `share` < 1 a coin from a stream of its own first decides which
    /// knobs the sample is drawn under: these (what `share` 1 gives it) or the
    /// studio's with these viewpoints (`studio`).
    pub fn draw(&self, sample_key: &[u64]) -> SampleConditions {
        if self.share < 1.0 {
            let mut key = sample_key.to_vec();
            key.push(SHARE_STREAM);
            if Rng::keyed(&key).unit() >= self.share {
                return self.studio().draw_all(sample_key);
            }
        }
        self.draw_all(sample_key)
    }

    /// The nominal knobs with these viewpoints and contact geometry (camera
    /// elevation and distance, contact and strike elevation, imprint depth):
    /// the conditions of `share`'s other samples, as a world's nominal
    /// catalogue renders them.
    pub fn studio(&self) -> Conditions {
        let mut c = nominal().clone();
        c.camera.elevation_deg = self.camera.elevation_deg;
        c.camera.distance = self.camera.distance;
        c.touch.contact_elevation_deg = self.touch.contact_elevation_deg;
        c.touch.depth_mm = self.touch.depth_mm;
        c.audio.strike_elevation_deg = self.audio.strike_elevation_deg;
        c
    }

    fn draw_all(&self, sample_key: &[u64]) -> SampleConditions {
        if self.is_nominal() {
            return SampleConditions::NOMINAL;
        }
        let mut key = sample_key.to_vec();
        key.push(CONDITIONS_STREAM);
        let mut rng = Rng::keyed(&key);
        SampleConditions { camera: self.draw_camera(&mut rng), touch: self.draw_touch(&mut rng), audio: self.draw_audio(&mut rng), missing: self.draw_missing(&mut rng) }
    }

    fn draw_camera(&self, rng: &mut Rng) -> CameraDraw {
        let c = &self.camera;
        let log_range = |rng: &mut Rng, (lo, hi): (f32, f32)| rng.range(lo.ln(), hi.ln()).exp();
        let wb = |rng: &mut Rng| 1.0 + rng.range(-c.white_balance, c.white_balance);
        let white_balance = [wb(rng), 1.0, wb(rng)];
        let level = rng.range(c.backdrop_level.0, c.backdrop_level.1);
        let backdrop = std::array::from_fn(|_| level * (1.0 + rng.range(-c.backdrop_tint, c.backdrop_tint)));
        let occluder = (rng.unit() < c.occlusion_prob).then(|| Occluder {
            share: rng.range(0.3, 1.0) * c.occlusion_max,
            angle_rad: rng.range(0.0, std::f32::consts::TAU),
            grey: rng.range(0.05, 0.3),
        });
        let clutter = if c.clutter == 0 { 0 } else { (rng.next_u64() % (c.clutter as u64 + 1)) as u32 };
        let blobs = (0..clutter).map(|_| Blob::draw(rng)).collect();
        CameraDraw {
            exposure: log_range(rng, c.exposure),
            white_balance,
            noise_sigma: rng.range(c.noise_sigma.0, c.noise_sigma.1),
            roll_deg: rng.range(-c.roll_deg, c.roll_deg),
            aim: (rng.range(-c.aim_offset, c.aim_offset), rng.range(-c.aim_offset, c.aim_offset)),
            backdrop,
            blur_px: rng.range(0.0, c.motion_blur_px),
            blur_angle_rad: rng.range(0.0, std::f32::consts::PI),
            occluder,
            clutter: blobs,
        }
    }

    fn draw_touch(&self, rng: &mut Rng) -> TouchDraw {
        let t = &self.touch;
        let edge = (rng.unit() < t.edge_prob).then(|| (rng.range(0.0, std::f32::consts::TAU), rng.range(0.1, 1.0) * t.edge_max));
        let vary = |rng: &mut Rng| 1.0 + rng.range(-t.gel_variation, t.gel_variation);
        TouchDraw {
            edge,
            shear_mm: rng.range(0.0, t.shear_mm),
            shear_angle_rad: rng.range(0.0, std::f32::consts::TAU),
            gel_tint: [vary(rng), vary(rng), vary(rng)],
            light_gain: vary(rng),
            light_turn_deg: 30.0 * (vary(rng) - 1.0),
            resolution: t.resolution,
        }
    }

    fn draw_audio(&self, rng: &mut Rng) -> AudioDraw {
        let a = &self.audio;
        let snr_db = a.snr_db.map(|(lo, hi)| rng.range(lo, hi));
        let hum_share = rng.unit();
        let mains_hz = if rng.unit() < 0.5 { 50.0 } else { 60.0 };
        let rt60 = rng.range(a.rt60_s.0, a.rt60_s.1);
        let clip = rng.unit() < a.clip_prob;
        let drive = rng.range(a.clip_drive.0, a.clip_drive.1);
        AudioDraw {
            snr_db,
            hum_share,
            mains_hz,
            rt60_s: if a.rt60_s.1 > 0.0 { rt60 } else { 0.0 },
            wet: rng.range(0.15, 0.4),
            clip_drive: if clip { drive } else { 1.0 },
            onset_delay_s: rng.range(0.0, a.onset_jitter_s),
            noise_seed: rng.next_u64(),
        }
    }

    fn draw_missing(&self, rng: &mut Rng) -> Option<Modality> {
        let m = &self.missing;
        let u = rng.unit();
        // At most one modality is left out of a sample.
        if u < m.vision {
            Some(Modality::Vision)
        } else if u < m.vision + m.touch {
            Some(Modality::Touch)
        } else if u < m.vision + m.touch + m.audio {
            Some(Modality::Audio)
        } else {
            None
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Modality {
    Vision,
    Touch,
    Audio,
}

impl Modality {
    pub fn name(self) -> &'static str {
        match self {
            Modality::Vision => "vision",
            Modality::Touch => "touch",
            Modality::Audio => "audio",
        }
    }
}

/// Something in front of the object: a half-plane (a finger, a box edge)
/// hiding `share` of the object's projected width from direction `angle_rad`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Occluder {
    pub share: f32,
    pub angle_rad: f32,
    pub grey: f32,
}

/// A thing in the background: an ellipse in image coordinates (-1..1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blob {
    pub centre: (f32, f32),
    pub radii: (f32, f32),
    pub colour: [f32; 3],
}

impl Blob {
    fn draw(rng: &mut Rng) -> Blob {
        Blob {
            centre: (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)),
            radii: (rng.range(0.1, 0.4), rng.range(0.1, 0.4)),
            colour: [rng.range(0.05, 0.7), rng.range(0.05, 0.7), rng.range(0.05, 0.7)],
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct CameraDraw {
    pub exposure: f32,
    pub white_balance: [f32; 3],
    pub noise_sigma: f32,
    pub roll_deg: f32,
    /// Look-at offset along the image's right and up axes, in bounding radii.
    pub aim: (f32, f32),
    /// Backdrop gain per channel, relative to the studio backdrop.
    pub backdrop: [f32; 3],
    pub blur_px: f32,
    pub blur_angle_rad: f32,
    pub occluder: Option<Occluder>,
    pub clutter: Vec<Blob>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct TouchDraw {
    /// Partial contact: direction of the edge and share of the pad beyond it.
    pub edge: Option<(f32, f32)>,
    pub shear_mm: f32,
    pub shear_angle_rad: f32,
    pub gel_tint: [f32; 3],
    pub light_gain: f32,
    pub light_turn_deg: f32,
    pub resolution: f32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AudioDraw {
    pub snr_db: Option<f32>,
    /// Share of motor hum in the background noise (the rest is babble).
    pub hum_share: f32,
    pub mains_hz: f32,
    pub rt60_s: f32,
    /// Reverberant share of the mix.
    pub wet: f32,
    /// Preamp gain before the ADC clips at full scale; 1: no clipping.
    pub clip_drive: f32,
    pub onset_delay_s: f32,
    pub noise_seed: u64,
}

/// One sample's drawn conditions.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleConditions {
    pub camera: CameraDraw,
    pub touch: TouchDraw,
    pub audio: AudioDraw,
    pub missing: Option<Modality>,
}

impl SampleConditions {
    pub const NOMINAL: SampleConditions = SampleConditions {
        camera: CameraDraw {
            exposure: 1.0,
            white_balance: [1.0; 3],
            noise_sigma: 1.5 / 255.0,
            roll_deg: 0.0,
            aim: (0.0, 0.0),
            backdrop: [1.0; 3],
            blur_px: 0.0,
            blur_angle_rad: 0.0,
            occluder: None,
            clutter: Vec::new(),
        },
        touch: TouchDraw { edge: None, shear_mm: 0.0, shear_angle_rad: 0.0, gel_tint: [1.0; 3], light_gain: 1.0, light_turn_deg: 0.0, resolution: 1.0 },
        audio: AudioDraw { snr_db: None, hum_share: 0.0, mains_hz: 50.0, rt60_s: 0.0, wet: 0.0, clip_drive: 1.0, onset_delay_s: 0.0, noise_seed: 0 },
        missing: None,
    };

    /// The `samples.csv` columns of a dataset with conditions.
    pub const CSV_COLUMNS: &'static str = "exposure,wb_r,wb_b,noise_sigma,roll_deg,aim_right,aim_up,blur_px,occluded_share,clutter,\
edge_share,shear_mm,gel_gain,touch_resolution,snr_db,hum_share,rt60_s,clip_drive,onset_delay_s,missing";

    pub fn csv_fields(&self) -> String {
        let (c, t, a) = (&self.camera, &self.touch, &self.audio);
        format!(
            "{:.4},{:.4},{:.4},{:.5},{:.3},{:.4},{:.4},{:.3},{:.4},{},{:.4},{:.4},{:.4},{:.3},{},{:.3},{:.4},{:.3},{:.5},{}",
            c.exposure,
            c.white_balance[0],
            c.white_balance[2],
            c.noise_sigma,
            c.roll_deg,
            c.aim.0,
            c.aim.1,
            c.blur_px,
            c.occluder.map_or(0.0, |o| o.share),
            c.clutter.len(),
            t.edge.map_or(0.0, |e| e.1),
            t.shear_mm,
            t.light_gain,
            t.resolution,
            a.snr_db.map_or("inf".to_string(), |s| format!("{s:.2}")),
            a.hum_share,
            a.rt60_s,
            a.clip_drive,
            a.onset_delay_s,
            self.missing.map_or("none", |m| m.name())
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_and_knobs_are_checked() {
        assert!(Conditions::default().is_nominal());
        for name in Conditions::PRESETS {
            assert_eq!(Conditions::preset(name).unwrap().is_nominal(), name == "nominal");
        }
        let e = Conditions::preset("foggy").unwrap_err().to_string();
        assert!(e.contains("unknown condition preset `foggy`"), "{e}");
        let mut c = Conditions::default();
        c.set("audio.snr_db=10:20").unwrap();
        assert_eq!(c.audio.snr_db, Some((10.0, 20.0)));
        assert_eq!(c.preset, "custom");
        assert!(!c.is_nominal());
        c.set("audio.snr_db=off").unwrap();
        c.set("camera.clutter=3").unwrap();
        assert_eq!(c.camera.clutter, 3);
        for (bad, message) in [
            ("camera.exposure=2:1", "LO:HI"),
            ("camera.exposure=NaN", "LO:HI"),
            ("touch.resolution=0", "within 0.1..=1"),
            ("camera.zoom=2", "unknown condition knob `camera.zoom`"),
            ("camera.roll_deg", "expects KEY=VALUE"),
            ("missing.audio=x", "expected a number"),
        ] {
            let e = c.set(bad).unwrap_err().to_string();
            assert!(e.contains(message), "{bad}: {e}");
        }
    }

    #[test]
    fn draws_are_keyed_and_nominal_draws_nothing() {
        let robot = Conditions::preset("robot").unwrap();
        assert_eq!(robot.draw(&[1, 2, 3]), robot.draw(&[1, 2, 3]));
        assert_ne!(robot.draw(&[1, 2, 3]), robot.draw(&[1, 2, 4]));
        assert_eq!(Conditions::default().draw(&[1, 2, 3]), SampleConditions::NOMINAL);
        let mut all_audio = Conditions::default();
        all_audio.set("missing.audio=1").unwrap();
        assert_eq!(all_audio.draw(&[5]).missing, Some(Modality::Audio));
        // share: a keyed half of the samples as under share 1, the others as the
        // studio with the same viewpoints draws them
        let mut half = robot.clone();
        half.set("share=0.5").unwrap();
        assert_eq!(half.preset, "robot");
        let draws: Vec<_> = (0..400u64).map(|i| (half.draw(&[i]), robot.draw(&[i]))).collect();
        let nominal = draws.iter().filter(|(h, _)| *h == SampleConditions::NOMINAL).count();
        assert!((160..=240).contains(&nominal), "{nominal} of 400 nominal");
        assert!(draws.iter().all(|(h, r)| *h == SampleConditions::NOMINAL || h == r));
        let mut world = robot.clone();
        world.set("camera.elevation_deg=20:40").unwrap();
        world.set("share=0.5").unwrap();
        let mut world_nominal = Conditions::default();
        world_nominal.set("camera.elevation_deg=20:40").unwrap();
        let mut full = world.clone();
        full.share = 1.0;
        for i in 0..100u64 {
            let d = world.draw(&[i]);
            assert!(d == full.draw(&[i]) || d == world_nominal.draw(&[i]), "sample {i}");
        }
        assert!((0..100u64).any(|i| world.draw(&[i]) == world_nominal.draw(&[i]) && world_nominal.draw(&[i]) != SampleConditions::NOMINAL));
        assert!(!serde_json::to_string(&robot).unwrap().contains("share"));
        assert!(serde_json::to_string(&half).unwrap().contains("\"share\":0.5"));
        assert!(half.set("share=1.5").unwrap_err().to_string().contains("within 0..=1"));
        let fields = robot.draw(&[9]).csv_fields();
        assert_eq!(fields.split(',').count(), SampleConditions::CSV_COLUMNS.split(',').count());
    }
}
