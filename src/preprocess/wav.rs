//! WAV bytes (as the dataset stores them and the gallery keeps them) to mono
//! f32 in [-1, 1]: integer PCM divided by 2^(bits-1), float as is, channels
//! averaged. The one WAV reader and writer are `codec`'s.

use super::PreprocessError;
use crate::codec::{self, CodecError};

/// Mono samples and the sample rate of a WAV file's bytes (the codec's
/// decoder), refused when silent or not finite.
pub fn decode_wav(bytes: &[u8]) -> Result<(Vec<f32>, u32), PreprocessError> {
    let (mono, rate) = codec::decode_wav(bytes).map_err(|e| match e {
        CodecError::WavHeader { channels, sample_rate_hz } => PreprocessError::AudioHeader { channels, sample_rate_hz },
        other => PreprocessError::Wav(other.to_string()),
    })?;
    super::audio::check(&mono)?;
    Ok((mono, rate))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::encode_wav as encode_wav_s16;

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
