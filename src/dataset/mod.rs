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
pub mod world;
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
    let params = SampleParams::draw(object, &variation_under(options), &mut rng);
    render_under(object, &params, conditions, options, &mut rng)
}

/// The render options' pose ranges, with the condition knobs that are ranges
/// of the pose (camera, contact and press, strike) in place of their own.
fn variation_under(options: &RenderOptions) -> Variation {
    let (camera, touch, audio) = (&options.conditions.camera, &options.conditions.touch, &options.conditions.audio);
    let mut variation = options.variation.clone();
    variation.camera_elevation_deg = camera.elevation_deg.unwrap_or(variation.camera_elevation_deg);
    variation.camera_distance = camera.distance.unwrap_or(variation.camera_distance);
    variation.touch_contact_elevation_deg = touch.contact_elevation_deg.or(variation.touch_contact_elevation_deg);
    variation.gel_depth_mm = touch.depth_mm.unwrap_or(variation.gel_depth_mm);
    variation.audio_strike_elevation_deg = audio.strike_elevation_deg.or(variation.audio_strike_elevation_deg);
    variation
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_press_depth_knob_sets_the_depth_and_no_other_draw() {
        let object = procedural::object(0, 3);
        let mut options = RenderOptions::default();
        options.conditions.set("touch.depth_mm=1.0:1.5").unwrap();
        assert_eq!(options.conditions.touch.depth_mm, Some((1.0, 1.5)));
        let pressed = variation_under(&options);
        assert_eq!(pressed.gel_depth_mm, (1.0, 1.5));
        assert_eq!(Variation { gel_depth_mm: options.variation.gel_depth_mm, ..pressed.clone() }, options.variation);
        for i in 0..50 {
            let (free, held) = (SampleParams::draw(&object, &options.variation, &mut Rng::new(i)), SampleParams::draw(&object, &pressed, &mut Rng::new(i)));
            assert!((1.0..=1.5).contains(&held.gel_depth_mm), "{}", held.gel_depth_mm);
            assert_eq!((free.camera, free.light, free.audio_point, free.touch_point, free.gel_theta_deg), (held.camera, held.light, held.audio_point, held.touch_point, held.gel_theta_deg));
        }
        let e = options.conditions.set("touch.depth_mm=0.5:4").unwrap_err().to_string();
        assert!(e.contains("0.1 <= LO <= HI <= 3"), "{e}");
    }
}
