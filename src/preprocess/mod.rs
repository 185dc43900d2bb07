//! From decoded samples to what encoders take: images (and the JPEG/PNG
//! decoder) and mono audio (and the WAV reader and writer), validated,
//! resized or resampled, and normalised per a bundle's manifest. Bad input is
//! a typed error. Sensor messages are decoded to samples by `live::sample`,
//! the one decoder of each ROS encoding.

pub mod audio;
pub mod image;
pub mod onset;
pub mod resample;
pub mod resize;
pub mod wav;

/// How an image encoder wants its input: NCHW of this size, normalised.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageSpec {
    pub height: usize,
    pub width: usize,
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

/// How the audio encoder wants its input: mono at this rate, this window.
#[derive(Debug, Clone, PartialEq)]
pub struct AudioSpec {
    pub sample_rate_hz: u32,
    pub window_samples: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub enum InputSpec {
    Image(ImageSpec),
    Audio(AudioSpec),
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PreprocessError {
    #[error("image has zero size ({width} x {height})")]
    ZeroSize { width: u32, height: u32 },
    #[error("cannot decode compressed image: {0}")]
    Decode(String),
    #[error("audio has {channels} channels and sample rate {sample_rate_hz} Hz; both must be positive")]
    AudioHeader { channels: u16, sample_rate_hz: u32 },
    #[error("audio is empty")]
    EmptyAudio,
    #[error("audio has a NaN or infinite sample at {index}")]
    NonFinite { index: usize },
    #[error("cannot read WAV: {0}")]
    Wav(String),
    #[error("audio is silent (peak {peak:e})")]
    Silent { peak: f32 },
}
