//! Band-limited resampling by windowed sinc (Kaiser window, beta 8.6, 16
//! zero crossings each side, cutoff 0.95 of the lower Nyquist rate). The
//! kernel is tabulated finely once per call and linearly interpolated, so
//! any pair of integer rates works, not only rational ratios with small terms.

use std::f64::consts::PI;

const ZERO_CROSSINGS: f64 = 16.0;
const ROLLOFF: f64 = 0.95;
const BETA: f64 = 8.6;
const TABLE_PER_UNIT: usize = 512;

/// Modified Bessel function of the first kind, order 0 (series).
fn bessel_i0(x: f64) -> f64 {
    let mut sum = 1.0;
    let mut term = 1.0;
    let half = x / 2.0;
    for k in 1..64 {
        term *= (half / k as f64) * (half / k as f64);
        sum += term;
        if term < 1e-12 * sum {
            break;
        }
    }
    sum
}

/// Resamples `x` from `from_hz` to `to_hz`. Output length is
/// `round(len * to / from)`. Equal rates return a copy.
pub fn resample(x: &[f32], from_hz: u32, to_hz: u32) -> Vec<f32> {
    if from_hz == to_hz || x.is_empty() || from_hz == 0 || to_hz == 0 {
        return x.to_vec();
    }
    let ratio = to_hz as f64 / from_hz as f64;
    // cutoff in cycles per input sample
    let fc = 0.5 * ratio.min(1.0) * ROLLOFF;
    // kernel half-width in input samples
    let half = ZERO_CROSSINGS / (2.0 * fc);
    let n_table = (half * TABLE_PER_UNIT as f64).ceil() as usize + 2;
    let i0_beta = bessel_i0(BETA);
    let table: Vec<f64> = (0..n_table)
        .map(|i| {
            let t = i as f64 / TABLE_PER_UNIT as f64;
            if t >= half {
                return 0.0;
            }
            let arg = 2.0 * fc * t;
            let sinc = if arg == 0.0 { 1.0 } else { (PI * arg).sin() / (PI * arg) };
            let r = t / half;
            let w = bessel_i0(BETA * (1.0 - r * r).max(0.0).sqrt()) / i0_beta;
            2.0 * fc * sinc * w
        })
        .collect();
    let kernel = |t: f64| -> f64 {
        let p = t.abs() * TABLE_PER_UNIT as f64;
        let i = p as usize;
        if i + 1 >= table.len() {
            return 0.0;
        }
        let f = p - i as f64;
        table[i] * (1.0 - f) + table[i + 1] * f
    };
    let n_out = ((x.len() as f64) * ratio).round() as usize;
    let step = 1.0 / ratio;
    (0..n_out)
        .map(|n| {
            let t = n as f64 * step;
            let lo = (t - half).ceil().max(0.0) as usize;
            let hi = ((t + half).floor() as usize).min(x.len() - 1);
            let mut acc = 0.0f64;
            for (k, &v) in x.iter().enumerate().take(hi + 1).skip(lo) {
                acc += v as f64 * kernel(t - k as f64);
            }
            acc as f32
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sine(freq: f64, rate: u32, n: usize) -> Vec<f32> {
        (0..n).map(|i| (2.0 * PI * freq * i as f64 / rate as f64).sin() as f32).collect()
    }

    fn rms(x: &[f32]) -> f64 {
        (x.iter().map(|&v| (v as f64).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
    }

    #[test]
    fn a_tone_below_both_nyquists_is_preserved() {
        for (from, to) in [(44100, 16000), (16000, 44100), (48000, 44100), (8000, 22050)] {
            let x = sine(1000.0, from, from as usize / 2);
            let y = resample(&x, from, to);
            assert_eq!(y.len(), to as usize / 2);
            let want = sine(1000.0, to, y.len());
            // skip the edges, where the kernel runs off the signal
            let m = y.len() / 10;
            let err = y[m..y.len() - m].iter().zip(&want[m..]).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
            assert!(err < 2e-3, "{from}->{to}: max err {err}");
        }
    }

    #[test]
    fn a_tone_above_the_new_nyquist_is_removed_not_aliased() {
        // 12 kHz at 44.1 kHz -> 16 kHz (Nyquist 8 kHz): would alias to 4 kHz
        let x = sine(12000.0, 44100, 44100);
        let y = resample(&x, 44100, 16000);
        let m = y.len() / 10;
        assert!(rms(&y[m..y.len() - m]) < 1e-3, "rms {}", rms(&y[m..y.len() - m]));
    }
}
