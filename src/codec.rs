//! The stored form of one paired sample, below everything that produces or
//! keeps samples: `SampleBytes` (PNG, PNG, WAV bytes) and the one PNG and WAV
//! encoder and decoder. The generator writes datasets with these encoders,
//! the gallery stores their bytes, enrolment encodes live frames with them,
//! and `dataset preview` reads them back; so every stored sample has the
//! same bytes whoever wrote it (the committed fixtures and galleries depend
//! on them). Nothing here knows the generator, the models or ROS.

use std::path::{Path, PathBuf};

use image::RgbImage;

#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    #[error("cannot encode {}: {message}", path.display())]
    Encode { path: PathBuf, message: String },
    #[error("{0}")]
    Png(String),
    #[error("{0}")]
    Wav(String),
    #[error("WAV header: {channels} channels at {sample_rate_hz} Hz")]
    WavHeader { channels: u16, sample_rate_hz: u32 },
}

/// One paired sample as stored bytes.
#[derive(Debug, Clone)]
pub struct SampleBytes {
    pub object_id: String,
    pub label: u32,
    pub index: Option<u32>,
    pub vision_png: Vec<u8>,
    pub touch_png: Vec<u8>,
    pub audio_wav: Vec<u8>,
}

/// PNG bytes of `img` (fast compression, adaptive filter); `path` names the
/// image in the error only.
pub fn encode_png(img: &RgbImage, path: &Path) -> Result<Vec<u8>, CodecError> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut buf = Vec::new();
    PngEncoder::new_with_quality(&mut buf, CompressionType::Fast, FilterType::Adaptive)
        .write_image(img.as_raw(), img.width(), img.height(), image::ExtendedColorType::Rgb8)
        .map_err(|e| CodecError::Encode { path: path.to_path_buf(), message: e.to_string() })?;
    Ok(buf)
}

/// RGB8 pixels of PNG bytes.
pub fn decode_png(bytes: &[u8]) -> Result<RgbImage, CodecError> {
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png).map_err(|e| CodecError::Png(e.to_string()))?;
    Ok(img.to_rgb8())
}

/// 16-bit PCM mono WAV bytes.
pub fn encode_wav(samples: &[f32], sample_rate_hz: u32) -> Vec<u8> {
    let spec = hound::WavSpec { channels: 1, sample_rate: sample_rate_hz, bits_per_sample: 16, sample_format: hound::SampleFormat::Int };
    let mut cursor = std::io::Cursor::new(Vec::with_capacity(44 + samples.len() * 2));
    {
        let mut w = hound::WavWriter::new(&mut cursor, spec).expect("in-memory wav header");
        for &s in samples {
            w.write_sample((s.clamp(-1.0, 1.0) * 32767.0).round() as i16).expect("in-memory wav write");
        }
        w.finalize().expect("in-memory wav finalize");
    }
    cursor.into_inner()
}

/// Mono samples in [-1, 1] and the sample rate of WAV bytes: integer PCM
/// divided by 2^(bits-1), float as is, channels averaged.
pub fn decode_wav(bytes: &[u8]) -> Result<(Vec<f32>, u32), CodecError> {
    let reader = hound::WavReader::new(std::io::Cursor::new(bytes)).map_err(|e| CodecError::Wav(e.to_string()))?;
    let spec = reader.spec();
    if spec.channels == 0 || spec.sample_rate == 0 {
        return Err(CodecError::WavHeader { channels: spec.channels, sample_rate_hz: spec.sample_rate });
    }
    let samples: Vec<f32> = match spec.sample_format {
        hound::SampleFormat::Int => {
            let scale = 1.0 / (1u64 << (spec.bits_per_sample.clamp(1, 32) - 1)) as f32;
            reader.into_samples::<i32>().map(|s| s.map(|v| v as f32 * scale)).collect::<Result<_, _>>().map_err(|e| CodecError::Wav(e.to_string()))?
        }
        hound::SampleFormat::Float => reader.into_samples::<f32>().collect::<Result<_, _>>().map_err(|e| CodecError::Wav(e.to_string()))?,
    };
    let ch = spec.channels as usize;
    let mono = if ch == 1 { samples } else { samples.chunks_exact(ch).map(|f| f.iter().sum::<f32>() / ch as f32).collect() };
    Ok((mono, spec.sample_rate))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wav_round_trips_at_16_bit_precision() {
        let x: Vec<f32> = (0..500).map(|i| (i as f32 * 0.05).sin() * 0.8).collect();
        let (y, rate) = decode_wav(&encode_wav(&x, 8000)).unwrap();
        assert_eq!(rate, 8000);
        assert_eq!(y.len(), x.len());
        assert!(x.iter().zip(&y).all(|(a, b)| (a - b).abs() < 1.0 / 16000.0));
    }

    #[test]
    fn png_round_trips_exactly() {
        let img = RgbImage::from_fn(7, 5, |x, y| image::Rgb([x as u8 * 30, y as u8 * 40, 200]));
        assert_eq!(decode_png(&encode_png(&img, Path::new("t")).unwrap()).unwrap(), img);
    }
}
