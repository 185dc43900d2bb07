//! Sensor messages -> validated samples, and back: raw `sensor_msgs/Image`
//! (rgb8, bgr8, rgba8, bgra8, mono8, passthrough as bgr8), compressed JPEG/PNG,
//! and PCM audio (S16LE/F32LE, interleaved channels). The one decoder of each
//! ROS encoding; every malformed input is a `SampleError`, never a panic. No
//! DDS here.

use image::RgbImage;

use crate::preprocess::resize::{resize_view, PixelView};

pub use crate::preprocess::audio::AudioSamples;
use crate::wire::{AudioClip, CompressedImage, Header, Image};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SampleError {
    #[error("image is {width}x{height}: zero size")]
    ZeroSize { width: u32, height: u32 },
    #[error("unsupported image encoding `{0}` (rgb8, bgr8, rgba8, bgra8, mono8, passthrough)")]
    Encoding(String),
    #[error("image data is {got} bytes, expected step {step} x height {height} = {expected} (with step >= width x {channels})")]
    Length { got: usize, expected: usize, step: u32, height: u32, channels: usize },
    #[error("compressed image ({format}): {source}")]
    Compressed { format: String, source: crate::preprocess::PreprocessError },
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
pub fn image_from_msg(img: &Image) -> Result<RgbImage, SampleError> {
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
    Ok(RgbImage::from_raw(w, h, rgb).expect("w x h x 3 bytes by construction"))
}

/// Decodes a raw image message straight to `w x h` RGB8, what the encoders'
/// preprocessing resizes to: the same pixels as `image_from_msg` then that
/// resize (bit for bit), from the message's buffer, with no full-size copy.
pub fn image_from_msg_at(img: &Image, w: u32, h: u32) -> Result<RgbImage, SampleError> {
    let (channels, order, _, step) = layout(img)?;
    let v = PixelView { data: &img.data, width: img.width, height: img.height, step, channels, order };
    resize_view(&v, w, h).ok_or(SampleError::ZeroSize { width: w, height: h })
}

/// Decodes a JPEG or PNG `CompressedImage` straight to `w x h` RGB8
/// (`preprocess::image::decode_compressed_at`: a JPEG at a DCT scale).
pub fn image_from_compressed_at(img: &CompressedImage, w: u32, h: u32) -> Result<RgbImage, SampleError> {
    crate::preprocess::image::decode_compressed_at(&img.data, w, h).map_err(|source| SampleError::Compressed { format: img.format.clone(), source })
}

/// Decodes a JPEG or PNG `CompressedImage` to RGB8 (with the one JPEG/PNG
/// decoder, `preprocess::image::decode_compressed`).
pub fn image_from_compressed(img: &CompressedImage) -> Result<RgbImage, SampleError> {
    crate::preprocess::image::decode_compressed(&img.data).map_err(|source| SampleError::Compressed { format: img.format.clone(), source })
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

/// The PCM format of an audio stream: /audio's from the parameters, or what
/// an /audio_info announces.
#[derive(Clone, Debug, PartialEq)]
pub struct AudioFormat {
    pub channels: u8,
    pub sample_rate_hz: u32,
    /// `S16LE` or `F32LE`.
    pub encoding: String,
}

impl AudioFormat {
    /// The format an audio_info announces, or None for one the node cannot decode.
    pub fn from_info(info: &crate::wire::AudioInfo) -> Option<AudioFormat> {
        let enc = match info.sample_format.to_ascii_uppercase().as_str() {
            "S16LE" | "S16" => "S16LE",
            "F32LE" | "F32" => "F32LE",
            _ => return None,
        };
        let coding = info.coding_format.to_ascii_lowercase();
        if info.channels == 0 || info.sample_rate == 0 || !(coding.is_empty() || coding == "pcm" || coding == "wave") {
            return None;
        }
        Some(AudioFormat { channels: info.channels, sample_rate_hz: info.sample_rate, encoding: enc.to_string() })
    }

    /// Decodes interleaved PCM in this format to mono.
    pub fn decode(&self, data: &[u8]) -> Result<AudioSamples, SampleError> {
        audio_from_pcm(data, &self.encoding, self.channels, self.sample_rate_hz)
    }
}

pub fn audio_from_clip(clip: &AudioClip) -> Result<AudioSamples, SampleError> {
    audio_from_pcm(&clip.data, &clip.encoding, clip.channels, clip.sample_rate)
}

/// RGB8 image -> `sensor_msgs/Image` (rgb8).
pub fn image_to_msg(f: &RgbImage, header: Header) -> Image {
    Image { header, height: f.height(), width: f.width(), encoding: "rgb8".into(), is_bigendian: 0, step: f.width() * 3, data: f.as_raw().clone() }
}

/// Mono audio -> S16LE `AudioClip`.
pub fn audio_to_clip(a: &AudioSamples, header: Header) -> AudioClip {
    AudioClip { header, sample_rate: a.sample_rate_hz, channels: 1, encoding: "S16LE".into(), data: pcm_s16le(&a.samples) }
}

/// Float samples -> S16LE bytes (clamped).
pub fn pcm_s16le(samples: &[f32]) -> Vec<u8> {
    samples.iter().flat_map(|s| ((s.clamp(-1.0, 1.0) * 32767.0).round() as i16).to_le_bytes()).collect()
}

/// Bilinear resize to `w x h`, used for thumbnails and upscaling.
pub fn resize(f: &RgbImage, w: u32, h: u32) -> RgbImage {
    image::imageops::resize(f, w, h, image::imageops::FilterType::Triangle)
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
        assert_eq!(bgr.as_raw(), &vec![2, 1, 0, 5, 4, 3]);
        let rgba = image_from_msg(&img(2, 1, "rgba8", 4)).unwrap();
        assert_eq!(rgba.as_raw(), &vec![0, 1, 2, 4, 5, 6]);
        let mono = image_from_msg(&img(2, 1, "mono8", 1)).unwrap();
        assert_eq!(mono.as_raw(), &vec![0, 0, 0, 1, 1, 1]);
        // Padded rows (step > width x channels) are accepted and the padding dropped.
        let mut padded = img(1, 2, "rgb8", 4);
        padded.step = 4;
        assert_eq!(image_from_msg(&padded).unwrap().as_raw(), &vec![0, 1, 2, 4, 5, 6]);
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
    fn every_encoding_gives_the_same_rgb_with_padded_rows() {
        let (w, h) = (3u32, 2u32);
        let rgb: Vec<[u8; 3]> = (0..6).map(|i| [10 * i as u8, 100 + i as u8, 200 + i as u8]).collect();
        let pad = 5;
        let build = |enc: &str, channels: u32, f: &dyn Fn([u8; 3]) -> Vec<u8>| {
            let step = w * channels + pad;
            let mut data = Vec::new();
            for y in 0..h as usize {
                for x in 0..w as usize {
                    data.extend(f(rgb[y * w as usize + x]));
                }
                data.extend(std::iter::repeat(0xEE).take(pad as usize));
            }
            Image { width: w, height: h, encoding: enc.into(), step, data, ..Default::default() }
        };
        let want: Vec<u8> = rgb.iter().flatten().copied().collect();
        let cases: Vec<(&str, u32, Box<dyn Fn([u8; 3]) -> Vec<u8>>)> = vec![
            ("rgb8", 3, Box::new(|p: [u8; 3]| p.to_vec())),
            ("bgr8", 3, Box::new(|p: [u8; 3]| vec![p[2], p[1], p[0]])),
            ("passthrough", 3, Box::new(|p: [u8; 3]| vec![p[2], p[1], p[0]])),
            ("rgba8", 4, Box::new(|p: [u8; 3]| vec![p[0], p[1], p[2], 9])),
            ("bgra8", 4, Box::new(|p: [u8; 3]| vec![p[2], p[1], p[0], 9])),
        ];
        for (enc, channels, f) in cases {
            let img = image_from_msg(&build(enc, channels, &*f)).unwrap();
            assert_eq!(img.as_raw(), &want, "{enc}");
        }
        let mono = Image { width: 3, height: 2, encoding: "mono8".into(), step: 4, data: vec![1, 2, 3, 0, 4, 5, 6, 0], ..Default::default() };
        assert_eq!(image_from_msg(&mono).unwrap().get_pixel(2, 1).0, [6, 6, 6]);
    }

    #[test]
    fn decoding_at_the_input_size_is_the_full_decode_then_the_resize() {
        let (w, h) = (97u32, 61u32);
        let rgb: Vec<u8> = (0..w * h * 3).map(|i| ((i * 7919) % 251) as u8).collect();
        let want = resize(&RgbImage::from_raw(w, h, rgb.clone()).unwrap(), 16, 12);
        // bgr8 with padded rows, and rgb8.
        let step = w as usize * 3 + 4;
        let mut bgr = vec![0u8; step * h as usize];
        for (i, px) in rgb.chunks_exact(3).enumerate() {
            let o = (i / w as usize) * step + (i % w as usize) * 3;
            bgr[o..o + 3].copy_from_slice(&[px[2], px[1], px[0]]);
        }
        let msg = Image { width: w, height: h, encoding: "bgr8".into(), step: step as u32, data: bgr, ..Default::default() };
        assert_eq!(image_from_msg_at(&msg, 16, 12).unwrap(), want);
        let msg = Image { width: w, height: h, encoding: "rgb8".into(), step: w * 3, data: rgb, ..Default::default() };
        assert_eq!(image_from_msg_at(&msg, 16, 12).unwrap(), want);
        // A frame whose data is not width x height x 3: the typed error, no panic.
        let mut short = msg.clone();
        short.data.truncate(100);
        assert!(matches!(image_from_msg_at(&short, 16, 12), Err(SampleError::Length { got: 100, .. })));
    }

    #[test]
    fn bad_raw_image_sizes_are_typed_errors() {
        let raw = |w, h, step| Image { width: w, height: h, encoding: "rgb8".into(), step, data: vec![0; 12], ..Default::default() };
        assert!(matches!(image_from_msg(&raw(0, 2, 6)), Err(SampleError::ZeroSize { .. })));
        assert!(matches!(image_from_msg(&raw(2, 0, 6)), Err(SampleError::ZeroSize { .. })));
        assert!(matches!(image_from_msg(&raw(2, 2, 5)), Err(SampleError::Length { step: 5, .. })));
        assert!(matches!(image_from_msg(&raw(2, 3, 6)), Err(SampleError::Length { expected: 18, got: 12, .. })));
        assert!(image_from_msg(&raw(u32::MAX, u32::MAX, u32::MAX)).is_err());
    }

    #[test]
    fn s16_and_f32_stereo_decode_to_the_same_mono() {
        let mono: Vec<f32> = (0..100).map(|i| (i as f32 / 100.0) - 0.5).collect();
        let mut s16 = Vec::new();
        let mut f32b = Vec::new();
        for &v in &mono {
            let q = (v * 32768.0).round() as i16;
            for ch in [q, q] {
                s16.extend_from_slice(&ch.to_le_bytes());
            }
            for ch in [v + 0.1, v - 0.1] {
                f32b.extend_from_slice(&ch.to_le_bytes());
            }
        }
        let a = audio_from_pcm(&s16, "S16LE", 2, 8000).unwrap().samples;
        let b = audio_from_pcm(&f32b, "F32LE", 2, 8000).unwrap().samples;
        assert_eq!(a.len(), 100);
        for ((x, y), z) in a.iter().zip(&b).zip(&mono) {
            assert!((x - z).abs() < 1e-4 && (y - z).abs() < 1e-6);
        }
        assert!(matches!(audio_from_pcm(&[1, 2, 3, 4, 5, 6], "S16LE", 2, 8000), Err(SampleError::AudioLength { bytes: 6, frame: 4 })));
        assert!(matches!(audio_from_pcm(&[0, 0], "S16LE", 1, 0), Err(SampleError::AudioFormat { .. })));
        assert!(matches!(audio_from_pcm(&[0, 0], "U8", 1, 8000), Err(SampleError::AudioEncoding(_))));
    }

    #[test]
    fn compressed_png_round_trips() {
        let f = RgbImage::from_raw(3, 2, (0..18).collect()).unwrap();
        let mut png = Vec::new();
        f.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
        let msg = CompressedImage { format: "png".into(), data: png, ..Default::default() };
        assert_eq!(image_from_compressed(&msg).unwrap(), f);
    }
}
