//! Audio: decoded mono samples at any rate (PCM messages are decoded by
//! `live::sample`, WAV files by `wav`) to the mono window an audio encoder
//! takes: checked (finite, not silent),
//! resampled (see `resample`), cut at the start or at the detected impact
//! onset, zero-padded to the window.

pub use super::onset::detect_onset;
use super::resample::resample;
use super::PreprocessError;
use super::AudioSpec;

/// Below this peak amplitude (-100 dBFS) a clip counts as silent.
pub const SILENCE_PEAK: f32 = 1e-5;

/// Mono audio in [-1, 1] at its own rate: the one decoded-audio type, from
/// a topic, a clip, a WAV file or the generator.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AudioSamples {
    pub sample_rate_hz: u32,
    pub samples: Vec<f32>,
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
    fn silent_or_empty_audio_is_a_typed_error() {
        let spec = AudioSpec { sample_rate_hz: 8000, window_samples: 16 };
        assert!(matches!(check(&[0.0; 32]), Err(PreprocessError::Silent { .. })));
        assert_eq!(check(&[1.0, f32::NAN]), Err(PreprocessError::NonFinite { index: 1 }));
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
