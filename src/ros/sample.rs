//! Sensor messages -> validated samples, and back: raw `sensor_msgs/Image`
//! (rgb8, bgr8, rgba8, bgra8, mono8, passthrough as bgr8), compressed JPEG/PNG,
//! and PCM audio (S16LE/F32LE, interleaved channels). Every malformed input is
//! a `SampleError`, never a panic. No DDS here.

use crate::wire::{AudioClip, CompressedImage, Header, Image};

/// A decoded RGB8 image, row-major, no padding.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbFrame {
    pub width: u32,
    pub height: u32,
    pub rgb: Vec<u8>,
}

/// Mono audio in [-1, 1].
#[derive(Clone, Debug, PartialEq)]
pub struct AudioSamples {
    pub sample_rate_hz: u32,
    pub samples: Vec<f32>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SampleError {
    #[error("image is {width}x{height}: zero size")]
    ZeroSize { width: u32, height: u32 },
    #[error("unsupported image encoding `{0}` (rgb8, bgr8, rgba8, bgra8, mono8, passthrough)")]
    Encoding(String),
    #[error("image data is {got} bytes, expected step {step} x height {height} = {expected} (with step >= width x {channels})")]
    Length { got: usize, expected: usize, step: u32, height: u32, channels: usize },
    #[error("cannot decode compressed image ({format}): {message}")]
    Compressed { format: String, message: String },
    #[error("audio is empty")]
    EmptyAudio,
    #[error("audio contains NaN or infinite samples")]
    NonFiniteAudio,
    #[error("unsupported audio encoding `{0}` (S16LE or F32LE)")]
    AudioEncoding(String),
    #[error("audio data of {bytes} bytes is not a whole number of {frame}-byte frames")]
    AudioLength { bytes: usize, frame: usize },
    #[error("audio has {channels} channels at {sample_rate} Hz: both must be at least 1")]
    AudioFormat { channels: u8, sample_rate: u32 },
}

/// The layout of a raw image message: (channels, RGB order, row bytes, step), checked.
fn layout(img: &Image) -> Result<(usize, [usize; 3], usize, usize), SampleError> {
    let (w, h) = (img.width, img.height);
    if w == 0 || h == 0 {
        return Err(SampleError::ZeroSize { width: w, height: h });
    }
    let (channels, order): (usize, [usize; 3]) = match img.encoding.to_ascii_lowercase().as_str() {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" | "8uc3" | "passthrough" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" | "8uc4" => (4, [2, 1, 0]),
        "mono8" | "8uc1" => (1, [0, 0, 0]),
        other => return Err(SampleError::Encoding(other.to_string())),
    };
    let row = w as usize * channels;
    let step = img.step as usize;
    let expected = step.checked_mul(h as usize).unwrap_or(usize::MAX);
    if step < row || img.data.len() != expected {
        return Err(SampleError::Length { got: img.data.len(), expected, step: img.step, height: h, channels });
    }
    Ok((channels, order, row, step))
}

/// Checks a raw image message without decoding it (what `image_from_msg` would refuse).
pub fn check_image(img: &Image) -> Result<(), SampleError> {
    layout(img).map(|_| ())
}

/// Decodes a raw image message to RGB8.
pub fn image_from_msg(img: &Image) -> Result<RgbFrame, SampleError> {
    let (channels, order, row, step) = layout(img)?;
    let (w, h) = (img.width, img.height);
    let mut rgb = Vec::with_capacity(w as usize * h as usize * 3);
    for y in 0..h as usize {
        let line = &img.data[y * step..y * step + row];
        if channels == 3 && order == [0, 1, 2] {
            rgb.extend_from_slice(line);
            continue;
        }
        for px in line.chunks_exact(channels) {
            rgb.extend_from_slice(&[px[order[0]], px[order[1]], px[order[2]]]);
        }
    }
    Ok(RgbFrame { width: w, height: h, rgb })
}

/// Decodes a JPEG or PNG `CompressedImage` to RGB8.
pub fn image_from_compressed(img: &CompressedImage) -> Result<RgbFrame, SampleError> {
    let err = |message: String| SampleError::Compressed { format: img.format.clone(), message };
    if img.data.is_empty() {
        return Err(err("no data".into()));
    }
    let decoded = image::load_from_memory(&img.data).map_err(|e| err(e.to_string()))?.to_rgb8();
    let (width, height) = decoded.dimensions();
    if width == 0 || height == 0 {
        return Err(SampleError::ZeroSize { width, height });
    }
    Ok(RgbFrame { width, height, rgb: decoded.into_raw() })
}

/// Decodes interleaved PCM to mono (channel average) and checks it.
pub fn audio_from_pcm(data: &[u8], encoding: &str, channels: u8, sample_rate: u32) -> Result<AudioSamples, SampleError> {
    if channels == 0 || sample_rate == 0 {
        return Err(SampleError::AudioFormat { channels, sample_rate });
    }
    let bytes_per_sample = match encoding.to_ascii_uppercase().as_str() {
        "S16LE" | "S16" => 2,
        "F32LE" | "F32" => 4,
        other => return Err(SampleError::AudioEncoding(other.to_string())),
    };
    if data.is_empty() {
        return Err(SampleError::EmptyAudio);
    }
    let frame = bytes_per_sample * channels as usize;
    if data.len() % frame != 0 {
        return Err(SampleError::AudioLength { bytes: data.len(), frame });
    }
    let value = |b: &[u8]| -> f32 {
        if bytes_per_sample == 2 {
            i16::from_le_bytes([b[0], b[1]]) as f32 / 32768.0
        } else {
            f32::from_le_bytes([b[0], b[1], b[2], b[3]])
        }
    };
    let mut samples = Vec::with_capacity(data.len() / frame);
    for f in data.chunks_exact(frame) {
        let sum: f32 = f.chunks_exact(bytes_per_sample).map(value).sum();
        let v = sum / channels as f32;
        if !v.is_finite() {
            return Err(SampleError::NonFiniteAudio);
        }
        samples.push(v);
    }
    Ok(AudioSamples { sample_rate_hz: sample_rate, samples })
}

/// The PCM format an audio_info announces: (channels, rate, `S16LE`|`F32LE`),
/// or None for a format the node cannot decode.
pub fn audio_format_from_info(info: &crate::wire::AudioInfo) -> Option<(u8, u32, String)> {
    let enc = match info.sample_format.to_ascii_uppercase().as_str() {
        "S16LE" | "S16" => "S16LE",
        "F32LE" | "F32" => "F32LE",
        _ => return None,
    };
    let coding = info.coding_format.to_ascii_lowercase();
    if info.channels == 0 || info.sample_rate == 0 || !(coding.is_empty() || coding == "pcm" || coding == "wave") {
        return None;
    }
    Some((info.channels, info.sample_rate, enc.to_string()))
}

pub fn audio_from_clip(clip: &AudioClip) -> Result<AudioSamples, SampleError> {
    audio_from_pcm(&clip.data, &clip.encoding, clip.channels, clip.sample_rate)
}

/// RGB8 frame -> `sensor_msgs/Image` (rgb8).
pub fn image_to_msg(f: &RgbFrame, header: Header) -> Image {
    Image { header, height: f.height, width: f.width, encoding: "rgb8".into(), is_bigendian: 0, step: f.width * 3, data: f.rgb.clone() }
}

/// Mono audio -> S16LE `AudioClip`.
pub fn audio_to_clip(a: &AudioSamples, header: Header) -> AudioClip {
    AudioClip { header, sample_rate: a.sample_rate_hz, channels: 1, encoding: "S16LE".into(), data: pcm_s16le(&a.samples) }
}

/// Float samples -> S16LE bytes (clamped).
pub fn pcm_s16le(samples: &[f32]) -> Vec<u8> {
    samples.iter().flat_map(|s| ((s.clamp(-1.0, 1.0) * 32767.0).round() as i16).to_le_bytes()).collect()
}

/// Bilinear-free box resize to `w x h` (area average), used for thumbnails and upscaling.
pub fn resize(f: &RgbFrame, w: u32, h: u32) -> RgbFrame {
    let src = image::RgbImage::from_raw(f.width, f.height, f.rgb.clone()).expect("frame size is consistent");
    let out = image::imageops::resize(&src, w, h, image::imageops::FilterType::Triangle);
    RgbFrame { width: w, height: h, rgb: out.into_raw() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(w: u32, h: u32, enc: &str, ch: u32) -> Image {
        Image { width: w, height: h, encoding: enc.into(), step: w * ch, data: (0..w * h * ch).map(|i| i as u8).collect(), ..Default::default() }
    }

    #[test]
    fn encodings_map_to_rgb() {
        let bgr = image_from_msg(&img(2, 1, "bgr8", 3)).unwrap();
        assert_eq!(bgr.rgb, vec![2, 1, 0, 5, 4, 3]);
        let rgba = image_from_msg(&img(2, 1, "rgba8", 4)).unwrap();
        assert_eq!(rgba.rgb, vec![0, 1, 2, 4, 5, 6]);
        let mono = image_from_msg(&img(2, 1, "mono8", 1)).unwrap();
        assert_eq!(mono.rgb, vec![0, 0, 0, 1, 1, 1]);
        // Padded rows (step > width x channels) are accepted and the padding dropped.
        let mut padded = img(1, 2, "rgb8", 4);
        padded.step = 4;
        assert_eq!(image_from_msg(&padded).unwrap().rgb, vec![0, 1, 2, 4, 5, 6]);
    }

    #[test]
    fn bad_images_are_typed_errors() {
        assert!(matches!(image_from_msg(&img(0, 0, "rgb8", 3)), Err(SampleError::ZeroSize { .. })));
        assert!(matches!(image_from_msg(&img(2, 2, "yuv422", 2)), Err(SampleError::Encoding(_))));
        let mut short = img(4, 4, "rgb8", 3);
        short.data.truncate(10);
        assert!(matches!(image_from_msg(&short), Err(SampleError::Length { got: 10, .. })));
        let mut step_small = img(4, 4, "rgb8", 3);
        step_small.step = 2;
        step_small.data.truncate(8);
        assert!(matches!(image_from_msg(&step_small), Err(SampleError::Length { .. })));
        let junk = CompressedImage { format: "jpeg".into(), data: vec![1, 2, 3], ..Default::default() };
        assert!(matches!(image_from_compressed(&junk), Err(SampleError::Compressed { .. })));
    }

    #[test]
    fn pcm_decodes_and_rejects_bad_audio() {
        let a = audio_from_pcm(&pcm_s16le(&[0.5, -0.5, 0.25, 0.25]), "S16LE", 2, 16000).unwrap();
        assert_eq!(a.samples.len(), 2);
        assert!(a.samples[0].abs() < 1e-3 && (a.samples[1] - 0.25).abs() < 1e-3);
        let nan: Vec<u8> = f32::NAN.to_le_bytes().to_vec();
        assert_eq!(audio_from_pcm(&nan, "F32LE", 1, 16000), Err(SampleError::NonFiniteAudio));
        assert_eq!(audio_from_pcm(&[], "S16LE", 1, 16000), Err(SampleError::EmptyAudio));
        assert!(matches!(audio_from_pcm(&[0, 0, 0], "S16LE", 1, 16000), Err(SampleError::AudioLength { .. })));
        assert!(matches!(audio_from_pcm(&[0, 0], "MP3", 1, 16000), Err(SampleError::AudioEncoding(_))));
        assert!(matches!(audio_from_pcm(&[0, 0], "S16LE", 0, 16000), Err(SampleError::AudioFormat { .. })));
    }

    #[test]
    fn compressed_png_round_trips() {
        let f = RgbFrame { width: 3, height: 2, rgb: (0..18).collect() };
        let mut png = Vec::new();
        image::RgbImage::from_raw(3, 2, f.rgb.clone()).unwrap().write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
        let msg = CompressedImage { format: "png".into(), data: png, ..Default::default() };
        assert_eq!(image_from_compressed(&msg).unwrap(), f);
    }
}
