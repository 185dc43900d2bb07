//! From what sensors send to what encoders take: images (raw ROS encodings
//! or compressed) and PCM audio, validated, resized or resampled, and
//! normalised per a bundle's manifest. Bad input is a typed error.

pub mod audio;
pub mod image;
pub mod resample;
pub mod wav;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PreprocessError {
    #[error("image has zero size ({width} x {height})")]
    ZeroSize { width: u32, height: u32 },
    #[error("image data has {got} bytes, {expected} expected (step {step} x height {height})")]
    DataLength { expected: usize, got: usize, step: usize, height: u32 },
    #[error("row step {step} is less than width x channels = {min}")]
    StepTooSmall { step: usize, min: usize },
    #[error("unknown image encoding {0:?} (rgb8, bgr8, rgba8, bgra8, mono8, passthrough)")]
    UnknownEncoding(String),
    #[error("cannot decode compressed image: {0}")]
    Decode(String),
    #[error("unknown audio sample format {0:?} (S16LE, F32LE)")]
    UnknownSampleFormat(String),
    #[error("audio has {channels} channels and sample rate {sample_rate_hz} Hz; both must be positive")]
    AudioHeader { channels: u16, sample_rate_hz: u32 },
    #[error("audio data has {got} bytes, not a whole number of {frame_bytes}-byte frames")]
    AudioLength { got: usize, frame_bytes: usize },
    #[error("audio is empty")]
    EmptyAudio,
    #[error("audio has a NaN or infinite sample at {index}")]
    NonFinite { index: usize },
    #[error("cannot read WAV: {0}")]
    Wav(String),
    #[error("audio is silent (peak {peak:e})")]
    Silent { peak: f32 },
}
