//! The synthetic visual-audio-tactile dataset, following the VAT-CMR paper's
//! data protocol: one paired (vision, touch, audio) triple per sample, each
//! rendered from the paper's parameter arrays, over the paper's twenty objects
//! or a procedural catalogue of any size (`catalogue`, `procedural`), under
//! nominal or robot-like sensing conditions (`conditions`).
//!
//! Renderers are pure (object + parameters + seed -> buffer); `writer` is the
//! thin layer that puts a dataset on disk and `preview` draws a contact sheet.

pub mod audio;
pub mod catalogue;
pub mod conditions;
mod font;
pub mod material;
pub mod params;
pub mod preview;
pub mod probe;
pub mod procedural;
pub mod rng;
pub mod shape;
pub mod split;
pub mod surface;
pub mod touch;
pub mod vision;
pub mod writer;

pub use catalogue::{catalogue, Catalogue, Object};
pub use conditions::{Conditions, Modality, SampleConditions};
pub use params::{SampleParams, Variation};
pub use writer::{generate, GenerateOptions, GenerateSummary};

use rng::Rng;

/// Version of the generator, recorded in every manifest; bump it whenever the
/// output for the same arguments changes. The paper catalogue under nominal
/// conditions is still byte for byte what 1.1.0 wrote; procedural catalogues
/// and sensing conditions are new arguments and carry their own versions
/// (`procedural::PROCEDURAL_VERSION`, `conditions::CONDITIONS_VERSION`).
pub const GENERATOR_VERSION: &str = "1.1.0";

/// The three splits, in their canonical order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];

    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }

    pub fn parse(s: &str) -> Option<Split> {
        Split::ALL.into_iter().find(|x| x.name() == s)
    }
}

/// Rendering settings shared by every sample of a dataset.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub image_size: u32,
    pub sample_rate_hz: u32,
    pub duration_s: f32,
    pub variation: Variation,
    pub conditions: Conditions,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self { image_size: 128, sample_rate_hz: 44_100, duration_s: 1.0, variation: Variation::default(), conditions: Conditions::default() }
    }
}

/// One rendered sample: a paired vision image, tactile image and impact sound.
pub struct Sample {
    pub params: SampleParams,
    pub conditions: SampleConditions,
    pub vision: image::RgbImage,
    pub touch: image::RgbImage,
    pub audio: Vec<f32>,
}

/// Renders the sample of `object` keyed by (seed, split, index): deterministic
/// in those inputs alone. Its sensing conditions come from a stream of their
/// own, so the pose, contact and strike are the same under every preset.
pub fn render_sample(object: &Object, seed: u64, split: Split, index: u64, options: &RenderOptions) -> Sample {
    let key = [seed, split as u64, object.label as u64, index];
    let mut rng = Rng::keyed(&key);
    let conditions = options.conditions.draw(&key);
    // the knobs that are ranges of the pose (camera, contact, strike) override the render options'
    let (camera, touch, audio) = (&options.conditions.camera, &options.conditions.touch, &options.conditions.audio);
    let mut variation = options.variation.clone();
    variation.camera_elevation_deg = camera.elevation_deg.unwrap_or(variation.camera_elevation_deg);
    variation.camera_distance = camera.distance.unwrap_or(variation.camera_distance);
    variation.touch_contact_elevation_deg = touch.contact_elevation_deg.or(variation.touch_contact_elevation_deg);
    variation.audio_strike_elevation_deg = audio.strike_elevation_deg.or(variation.audio_strike_elevation_deg);
    let params = SampleParams::draw(object, &variation, &mut rng);
    render_under(object, &params, conditions, options, &mut rng)
}

/// Renders all three modalities from explicit parameters (nominal conditions).
pub fn render_with(object: &Object, params: &SampleParams, options: &RenderOptions, rng: &mut Rng) -> Sample {
    render_under(object, params, SampleConditions::NOMINAL, options, rng)
}

/// Renders all three modalities from explicit parameters and conditions. A
/// left-out modality is still rendered (so the others' noise draws stay the
/// same) and then blanked: a black image or silence.
pub fn render_under(object: &Object, params: &SampleParams, conditions: SampleConditions, options: &RenderOptions, rng: &mut Rng) -> Sample {
    let size = options.image_size;
    let mut vision = vision::render_under(object, params, &conditions.camera, size, rng);
    let mut touch = touch::render_under(object, params, &conditions.touch, size, rng);
    let mut audio = audio::render_under(object, params, &conditions.audio, options.sample_rate_hz, options.duration_s, rng);
    match conditions.missing {
        Some(Modality::Vision) => vision = image::RgbImage::new(size, size),
        Some(Modality::Touch) => touch = image::RgbImage::new(size, size),
        Some(Modality::Audio) => audio.iter_mut().for_each(|s| *s = 0.0),
        None => {}
    }
    Sample { params: *params, conditions, vision, touch, audio }
}
