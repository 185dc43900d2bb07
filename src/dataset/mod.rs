//! The synthetic visual-audio-tactile dataset, following the VAT-CMR paper's
//! data protocol: twenty objects, one paired (vision, touch, audio) triple per
//! sample, each rendered from the paper's parameter arrays.
//!
//! Renderers are pure (object + parameters + seed -> buffer); `writer` is the
//! thin layer that puts a dataset on disk and `preview` draws a contact sheet.

pub mod audio;
pub mod catalogue;
mod font;
pub mod material;
pub mod params;
pub mod preview;
pub mod rng;
pub mod shape;
pub mod split;
pub mod touch;
pub mod vision;
pub mod writer;

pub use catalogue::{catalogue, Object};
pub use params::{SampleParams, Variation};
pub use writer::{generate, GenerateOptions, GenerateSummary};

use rng::Rng;

/// Version of the generator, recorded in every manifest; bump it whenever the
/// output for the same arguments changes.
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
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self { image_size: 128, sample_rate_hz: 44_100, duration_s: 1.0, variation: Variation::default() }
    }
}

/// One rendered sample: a paired vision image, tactile image and impact sound.
pub struct Sample {
    pub params: SampleParams,
    pub vision: image::RgbImage,
    pub touch: image::RgbImage,
    pub audio: Vec<f32>,
}

/// Renders the sample of `object` keyed by (seed, split, index): deterministic
/// in those inputs alone.
pub fn render_sample(object: &Object, seed: u64, split: Split, index: u64, options: &RenderOptions) -> Sample {
    let mut rng = Rng::keyed(&[seed, split as u64, object.label as u64, index]);
    let params = SampleParams::draw(object, &options.variation, &mut rng);
    render_with(object, &params, options, &mut rng)
}

/// Renders all three modalities from explicit parameters.
pub fn render_with(object: &Object, params: &SampleParams, options: &RenderOptions, rng: &mut Rng) -> Sample {
    let vision = vision::render(object, params, options.image_size, rng);
    let touch = touch::render(object, params, options.image_size, rng);
    let audio = audio::render(object, params, options.sample_rate_hz, options.duration_s, rng);
    Sample { params: *params, vision, touch, audio }
}
