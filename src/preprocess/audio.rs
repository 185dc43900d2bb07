//! Audio: S16LE / F32LE PCM, mono or interleaved multi-channel, at any rate,
//! to the mono window an audio encoder takes: checked (finite, not silent),
//! resampled (see `resample`), cut at the start or at the detected impact
//! onset, zero-padded to the window.

use std::str::FromStr;

use super::resample::resample;
use super::PreprocessError;
use crate::bundle::AudioSpec;

/// Below this peak amplitude (-100 dBFS) a clip counts as silent.
pub const SILENCE_PEAK: f32 = 1e-5;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleFormat {
    S16Le,
    F32Le,
}

impl SampleFormat {
    pub fn bytes(self) -> usize {
        match self {
            SampleFormat::S16Le => 2,
            SampleFormat::F32Le => 4,
        }
    }
}

impl FromStr for SampleFormat {
    type Err = PreprocessError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_uppercase().as_str() {
            "S16LE" | "S16" => Ok(SampleFormat::S16Le),
            "F32LE" | "F32" => Ok(SampleFormat::F32Le),
            _ => Err(PreprocessError::UnknownSampleFormat(s.to_string())),
        }
    }
}

/// PCM bytes as an audio message carries them.
#[derive(Debug, Clone, Copy)]
pub struct RawAudio<'a> {
    pub format: SampleFormat,
    pub channels: u16,
    pub sample_rate_hz: u32,
    pub data: &'a [u8],
}

/// Where the window starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WindowStart {
    /// At sample 0 (dataset clips, which start at the impact).
    #[default]
    Beginning,
    /// At the detected impact onset (live input).
    Onset,
}

/// Mono samples in [-1, 1] (S16 / 32768; channels averaged), checked.
pub fn decode(raw: &RawAudio) -> Result<Vec<f32>, PreprocessError> {
    if raw.channels == 0 || raw.sample_rate_hz == 0 {
        return Err(PreprocessError::AudioHeader { channels: raw.channels, sample_rate_hz: raw.sample_rate_hz });
    }
    let frame_bytes = raw.format.bytes() * raw.channels as usize;
    if raw.data.is_empty() {
        return Err(PreprocessError::EmptyAudio);
    }
    if raw.data.len() % frame_bytes != 0 {
        return Err(PreprocessError::AudioLength { got: raw.data.len(), frame_bytes });
    }
    let samples: Vec<f32> = match raw.format {
        SampleFormat::S16Le => raw
            .data
            .chunks_exact(2)
            .map(|b| i16::from_le_bytes([b[0], b[1]]) as f32 / 32768.0)
            .collect(),
        SampleFormat::F32Le => raw.data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect(),
    };
    let ch = raw.channels as usize;
    let mono: Vec<f32> = if ch == 1 {
        samples
    } else {
        samples.chunks_exact(ch).map(|f| f.iter().sum::<f32>() / ch as f32).collect()
    };
    check(&mono)?;
    Ok(mono)
}

/// Rejects empty, non-finite and silent clips.
pub fn check(mono: &[f32]) -> Result<(), PreprocessError> {
    if mono.is_empty() {
        return Err(PreprocessError::EmptyAudio);
    }
    if let Some(index) = mono.iter().position(|v| !v.is_finite()) {
        return Err(PreprocessError::NonFinite { index });
    }
    let peak = mono.iter().fold(0f32, |m, v| m.max(v.abs()));
    if peak < SILENCE_PEAK {
        return Err(PreprocessError::Silent { peak });
    }
    Ok(())
}

/// First sample of the impact: frames of 2 ms; the onset is the first frame
/// whose energy reaches max(1 % of the loudest frame, 10 x the noise floor
/// (20th percentile of frame energies)), moved back by 5 ms of pre-roll.
pub fn detect_onset(mono: &[f32], sample_rate_hz: u32) -> usize {
    let frame = ((sample_rate_hz as usize) / 500).max(1);
    let energies: Vec<f32> = mono.chunks(frame).map(|c| c.iter().map(|v| v * v).sum::<f32>() / c.len() as f32).collect();
    if energies.is_empty() {
        return 0;
    }
    let mut sorted = energies.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let floor = sorted[sorted.len() / 5];
    let peak = sorted[sorted.len() - 1];
    let threshold = (0.01 * peak).max(10.0 * floor);
    let first = energies.iter().position(|&e| e >= threshold).unwrap_or(0);
    let preroll = sample_rate_hz as usize / 200;
    (first * frame).saturating_sub(preroll)
}

/// The encoder input `[1, 1, N]` from checked mono samples at `rate_hz`.
pub fn to_tensor(mono: &[f32], rate_hz: u32, spec: &AudioSpec, start: WindowStart) -> Result<Vec<f32>, PreprocessError> {
    if rate_hz == 0 {
        return Err(PreprocessError::AudioHeader { channels: 1, sample_rate_hz: 0 });
    }
    check(mono)?;
    let x = resample(mono, rate_hz, spec.sample_rate_hz);
    let from = match start {
        WindowStart::Beginning => 0,
        WindowStart::Onset => detect_onset(&x, spec.sample_rate_hz),
    };
    let mut out = vec![0f32; spec.window_samples];
    let avail = x.len().saturating_sub(from).min(spec.window_samples);
    out[..avail].copy_from_slice(&x[from..from + avail]);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn impact(rate: u32, n: usize, at: usize) -> Vec<f32> {
        // low noise, then a decaying 800 Hz ring from `at`
        let mut s = 12345u32;
        (0..n)
            .map(|i| {
                s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                let noise = ((s >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * 2e-3;
                let ring = if i >= at {
                    let t = (i - at) as f32 / rate as f32;
                    0.8 * (-t * 20.0).exp() * (2.0 * std::f32::consts::PI * 800.0 * t).sin()
                } else {
                    0.0
                };
                noise + ring
            })
            .collect()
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
        let a = decode(&RawAudio { format: SampleFormat::S16Le, channels: 2, sample_rate_hz: 8000, data: &s16 }).unwrap();
        let b = decode(&RawAudio { format: SampleFormat::F32Le, channels: 2, sample_rate_hz: 8000, data: &f32b }).unwrap();
        assert_eq!(a.len(), 100);
        for ((x, y), z) in a.iter().zip(&b).zip(&mono) {
            assert!((x - z).abs() < 1e-4 && (y - z).abs() < 1e-6);
        }
    }

    #[test]
    fn bad_audio_is_a_typed_error() {
        let raw = |format, channels, sample_rate_hz, data: &'static [u8]| RawAudio { format, channels, sample_rate_hz, data };
        use SampleFormat::*;
        assert_eq!(decode(&raw(S16Le, 1, 8000, &[])), Err(PreprocessError::EmptyAudio));
        assert!(matches!(decode(&raw(S16Le, 0, 8000, &[0, 0])), Err(PreprocessError::AudioHeader { .. })));
        assert!(matches!(decode(&raw(S16Le, 1, 0, &[0, 0])), Err(PreprocessError::AudioHeader { .. })));
        assert!(matches!(decode(&raw(S16Le, 2, 8000, &[1, 2, 3, 4, 5, 6])), Err(PreprocessError::AudioLength { got: 6, frame_bytes: 4 })));
        assert!(matches!(decode(&raw(S16Le, 1, 8000, &[0; 64])), Err(PreprocessError::Silent { .. })));
        let nan: &'static [u8] = Box::leak([1.0f32, f32::NAN].iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<_>>().into_boxed_slice());
        assert_eq!(decode(&raw(F32Le, 1, 8000, nan)), Err(PreprocessError::NonFinite { index: 1 }));
        assert!(matches!("U8".parse::<SampleFormat>(), Err(PreprocessError::UnknownSampleFormat(_))));
        let spec = AudioSpec { sample_rate_hz: 8000, window_samples: 16 };
        assert!(matches!(to_tensor(&[0.0; 32], 8000, &spec, WindowStart::Beginning), Err(PreprocessError::Silent { .. })));
        assert!(matches!(to_tensor(&[], 8000, &spec, WindowStart::Beginning), Err(PreprocessError::EmptyAudio)));
    }

    #[test]
    fn onset_is_found_near_the_impact() {
        for (rate, at) in [(44100u32, 13000usize), (16000, 300), (48000, 0)] {
            let x = impact(rate, rate as usize, at);
            let on = detect_onset(&x, rate);
            let tol = rate as usize / 100; // 10 ms
            assert!(on <= at && at - on <= tol, "rate {rate}: onset {on}, impact {at}");
        }
    }

    #[test]
    fn window_is_resampled_cut_and_padded() {
        let rate = 44100;
        let x = impact(rate, rate as usize / 2, 11025);
        let spec = AudioSpec { sample_rate_hz: 16000, window_samples: 16000 };
        let from_start = to_tensor(&x, rate, &spec, WindowStart::Beginning).unwrap();
        assert_eq!(from_start.len(), 16000);
        // 0.5 s at 16 kHz is 8000 samples, the rest is padding
        assert!(from_start[8000..].iter().all(|&v| v == 0.0));
        assert!(from_start[..4000].iter().all(|v| v.abs() < 0.01));
        let at_onset = to_tensor(&x, rate, &spec, WindowStart::Onset).unwrap();
        // the ring starts within the first 10 ms of the window
        let first_loud = at_onset.iter().position(|v| v.abs() > 0.1).unwrap();
        assert!(first_loud < 160, "{first_loud}");
    }
}
