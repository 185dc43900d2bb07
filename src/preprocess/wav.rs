//! WAV bytes (as the dataset stores them and the gallery keeps them) to mono
//! f32 in [-1, 1]: integer PCM divided by 2^(bits-1), float as is, channels
//! averaged. The one WAV writer is the dataset's (`dataset::writer::encode_wav`).

use super::PreprocessError;

/// Mono samples and the sample rate of a WAV file's bytes.
pub fn decode_wav(bytes: &[u8]) -> Result<(Vec<f32>, u32), PreprocessError> {
    let reader = hound::WavReader::new(std::io::Cursor::new(bytes)).map_err(|e| PreprocessError::Wav(e.to_string()))?;
    let spec = reader.spec();
    if spec.channels == 0 || spec.sample_rate == 0 {
        return Err(PreprocessError::AudioHeader { channels: spec.channels, sample_rate_hz: spec.sample_rate });
    }
    let samples: Vec<f32> = match spec.sample_format {
        hound::SampleFormat::Int => {
            let scale = 1.0 / (1u64 << (spec.bits_per_sample.clamp(1, 32) - 1)) as f32;
            reader
                .into_samples::<i32>()
                .map(|s| s.map(|v| v as f32 * scale))
                .collect::<Result<_, _>>()
                .map_err(|e| PreprocessError::Wav(e.to_string()))?
        }
        hound::SampleFormat::Float => reader
            .into_samples::<f32>()
            .collect::<Result<_, _>>()
            .map_err(|e| PreprocessError::Wav(e.to_string()))?,
    };
    let ch = spec.channels as usize;
    let mono = if ch == 1 {
        samples
    } else {
        samples.chunks_exact(ch).map(|f| f.iter().sum::<f32>() / ch as f32).collect()
    };
    super::audio::check(&mono)?;
    Ok((mono, spec.sample_rate))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::writer::encode_wav as encode_wav_s16;

    #[test]
    fn wav_round_trip_and_bad_bytes() {
        let x: Vec<f32> = (0..800).map(|i| ((i as f32) * 0.05).sin() * 0.5).collect();
        let bytes = encode_wav_s16(&x, 8000);
        let (y, sr) = decode_wav(&bytes).unwrap();
        assert_eq!(sr, 8000);
        assert_eq!(y.len(), 800);
        assert!(x.iter().zip(&y).all(|(a, b)| (a - b).abs() < 1e-4));
        assert!(matches!(decode_wav(b"RIFFxxxxWAVE"), Err(PreprocessError::Wav(_))));
        assert!(matches!(decode_wav(&encode_wav_s16(&[0.0; 100], 8000)), Err(PreprocessError::Silent { .. })));
    }
}
