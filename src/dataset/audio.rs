//! Audio: the impact sound of a strike at a surface point, by modal synthesis
//! s(t) = sum_k g_k exp(-d_k t) sin(2 pi f_k t).
//!
//! Frequencies follow thin-shell/plate bending scaling,
//! f_k = kappa * ratio_k * sqrt(E / (rho (1 - nu^2))) * thickness / size^2,
//! with mode ratios from the shape family; damping is Rayleigh,
//! d_k = (alpha + beta omega_k^2) / 2; gains are the force projected on the
//! surface normal times the mode shape at the contact point. A short contact
//! transient and microphone noise are added. Under sensing conditions the
//! room reverberates, background noise (motor hum, babble) is mixed in at a
//! given SNR, the preamp may clip, and the strike may land later.

use super::catalogue::Object;
use super::conditions::{AudioDraw, SampleConditions};
use super::params::SampleParams;
use super::rng::Rng;
use super::shape::{Family, Shape};
use std::f64::consts::TAU;

/// One vibration mode of an object.
#[derive(Clone, Copy, Debug)]
pub struct Mode {
    pub frequency_hz: f32,
    pub damping_per_s: f32,
    /// Circumferential (or first in-plane) and axial (second) mode orders.
    pub order: (u32, u32),
    /// Angular phase of the mode shape (rad).
    pub phase: f32,
}

const MAX_MODES: usize = 24;
const MIN_FREQUENCY_HZ: f32 = 60.0;
/// Output loudness per newton of normal force.
const LOUDNESS_PER_N: f32 = 0.07;
const MIC_NOISE: f32 = 0.0015;
/// The strike's power for the SNR of background noise is taken over this long from its peak (s).
pub const SNR_WINDOW_S: f64 = 0.02;
/// Relative spread of the per-strike detuning of all partials.
const DETUNE_SIGMA: f32 = 0.04;

/// The object's modes, below `nyquist_hz`.
pub fn modes(object: &Object, nyquist_hz: f32) -> Vec<Mode> {
    let shape = &object.shape;
    let phys = &object.physical;
    let size = shape.height.max(2.0 * shape.radius);
    let (kappa, orders) = family_modes(shape);
    let f0 = kappa * phys.plate_wave_speed() * shape.thickness / (size * size);
    // The paper catalogue detunes each object's modes by a few percent, keyed
    // by its id; procedural objects ring at exactly their parameters' modes.
    let mut jitter = object.seeds.modes.map(|seed| Rng::keyed(&[seed, 0xa0d10]));
    let mut out: Vec<Mode> = orders
        .into_iter()
        .enumerate()
        .map(|(k, (ratio, order))| {
            let (detune, phase) = match jitter.as_mut() {
                Some(j) => (1.0 + 0.03 * j.normal(), j.range(0.0, std::f32::consts::TAU)),
                None => (1.0, (k as f32 * 0.618_034).fract() * std::f32::consts::TAU),
            };
            let frequency_hz = f0 * ratio * detune;
            let omega = std::f32::consts::TAU * frequency_hz;
            Mode { frequency_hz, damping_per_s: phys.modal_damping(omega), order, phase }
        })
        .filter(|m| m.frequency_hz >= MIN_FREQUENCY_HZ && m.frequency_hz < 0.95 * nyquist_hz)
        .collect();
    out.truncate(MAX_MODES);
    out
}

/// Frequency scale kappa and (ratio, orders) of the lowest modes per family.
fn family_modes(shape: &Shape) -> (f32, Vec<(f32, (u32, u32))>) {
    let aspect = shape.height / (2.0 * shape.radius);
    let mut modes = Vec::new();
    match shape.family {
        Family::Vessel | Family::Bowl | Family::Bottle | Family::Pan => {
            // Ring bending modes n = 2, 3, ... (ratio n (n^2 - 1) / sqrt(n^2 + 1)),
            // each with axial overtones m = 0, 1, 2 that rise with slenderness.
            let ring = |n: f32| n * (n * n - 1.0) / (n * n + 1.0).sqrt();
            for n in 2..=8u32 {
                for m in 0..3u32 {
                    let ratio = ring(n as f32) / ring(2.0) * (1.0 + 0.55 * m as f32 * aspect.sqrt());
                    modes.push((ratio, (n, m)));
                }
            }
        }
        Family::Plate => {
            // Free circular plate (Chladni / Bessel zero ratios), (nodal diameters, circles).
            let table = [
                (1.0, (2, 0)), (1.73, (0, 1)), (2.33, (3, 0)), (3.91, (1, 1)), (4.11, (4, 0)),
                (6.2, (5, 0)), (6.6, (2, 1)), (7.3, (0, 2)), (8.7, (6, 0)), (9.9, (3, 1)),
                (11.5, (7, 0)), (12.4, (1, 2)), (13.5, (4, 1)), (14.8, (8, 0)), (16.7, (2, 2)),
            ];
            modes.extend(table.iter().map(|&(r, o)| (r, o)));
        }
        Family::Box => {
            // Rectangular panel modes f_mn ~ (m/a)^2 + (n/b)^2 of the largest face.
            let (a, b) = (2.0 * shape.radius, shape.height.max(1e-3));
            let base = (1.0 / a).powi(2) + (1.0 / b).powi(2);
            for m in 1..=5u32 {
                for n in 1..=5u32 {
                    let r = ((m as f32 / a).powi(2) + (n as f32 / b).powi(2)) / base;
                    modes.push((r, (m, n)));
                }
            }
        }
    }
    modes.sort_by(|x, y| x.0.total_cmp(&y.0));
    let kappa = match shape.family {
        Family::Vessel | Family::Bottle => 0.55,
        Family::Bowl => 0.5,
        Family::Pan => 0.45,
        Family::Plate => 0.4,
        Family::Box => 0.35,
    };
    (kappa, modes)
}

/// Mode shape value at a contact point, in [0, 1].
fn mode_shape(shape: &Shape, mode: &Mode, p: &super::shape::Vec3) -> f32 {
    let theta = p.z.atan2(p.x);
    let (n, m) = mode.order;
    let axial = match shape.family {
        Family::Plate | Family::Pan | Family::Bowl => (p.x * p.x + p.z * p.z).sqrt() / shape.radius,
        _ => (p.y / shape.height + 0.5).clamp(0.0, 1.0),
    };
    let value = match shape.family {
        Family::Box => {
            let (a, b) = (2.0 * shape.radius, shape.height);
            let u = (p.x.max(p.z) / a + 0.5).clamp(0.0, 1.0);
            let v = (p.y / b + 0.5).clamp(0.0, 1.0);
            (std::f32::consts::PI * n as f32 * u + mode.phase).cos() * (std::f32::consts::PI * m as f32 * v).cos()
        }
        _ => (n as f32 * theta + mode.phase).cos() * (std::f32::consts::PI * (m as f32 + 0.5) * axial).cos(),
    };
    0.08 + 0.92 * value.abs()
}

/// Renders the impact sound as mono samples in [-1, 1] (nominal conditions).
pub fn render(object: &Object, params: &SampleParams, sample_rate_hz: u32, duration_s: f32, rng: &mut Rng) -> Vec<f32> {
    render_under(object, params, &SampleConditions::NOMINAL.audio, sample_rate_hz, duration_s, rng)
}

/// The impact sound under one sample's audio conditions.
pub fn render_under(object: &Object, params: &SampleParams, cond: &AudioDraw, sample_rate_hz: u32, duration_s: f32, rng: &mut Rng) -> Vec<f32> {
    let shape = &object.shape;
    let fs = sample_rate_hz as f64;
    let n_samples = (duration_s as f64 * fs).round() as usize;
    // Per strike, how the object rests, what it holds and its temperature shift
    // all partials together by a few percent; the microphone's distance and the
    // room's noise vary too.
    let detune = 1.0 + DETUNE_SIGMA * rng.normal();
    let mic_gain = rng.range(0.6, 1.4);
    let mic_noise = MIC_NOISE * rng.range(0.5, 4.0);
    let modes: Vec<Mode> = modes(object, sample_rate_hz as f32 / 2.0)
        .into_iter()
        .map(|m| Mode { frequency_hz: m.frequency_hz * detune, ..m })
        .filter(|m| m.frequency_hz < 0.95 * sample_rate_hz as f32 / 2.0)
        .collect();
    let normal = shape.normal(&params.audio_point);
    let normal_force = params.force.dot(&-normal).abs();
    let gains: Vec<f32> = modes
        .iter()
        .map(|m| mode_shape(shape, m, &params.audio_point) / (m.frequency_hz / modes[0].frequency_hz).sqrt())
        .collect();
    let gain_sum: f32 = gains.iter().sum::<f32>().max(1e-6);
    let amplitude = LOUDNESS_PER_N * normal_force * mic_gain;
    // The strike lands a few milliseconds into the clip.
    let onset = ((rng.range(0.002, 0.02) + cond.onset_delay_s) as f64 * fs) as usize;
    let mut out = vec![0.0f64; n_samples];
    for (mode, g) in modes.iter().zip(&gains) {
        // Damped sinusoid by a stable two-pole recurrence, stopped at -100 dB.
        let omega = TAU * mode.frequency_hz as f64 / fs;
        let r = (-(mode.damping_per_s as f64) / fs).exp();
        let c = 2.0 * r * omega.cos();
        let (mut y1, mut y2) = ((amplitude * g / gain_sum) as f64 * omega.sin() * r, 0.0f64);
        let stop = ((11.5 / mode.damping_per_s.max(1e-3) as f64) * fs) as usize;
        let end = n_samples.min(onset + stop + 1);
        if onset < n_samples {
            out[onset] += y2;
        }
        for sample in out.iter_mut().take(end).skip(onset + 1) {
            *sample += y1;
            let y = c * y1 - r * r * y2;
            y2 = y1;
            y1 = y;
        }
    }
    // Contact transient: a short burst, sharper for stiffer materials.
    let stiffness = (object.physical.youngs_modulus_pa / 1e9).sqrt();
    let click_len = ((0.004 / (1.0 + 0.2 * stiffness)) as f64 * fs).max(4.0) as usize;
    for k in 0..click_len.min(n_samples.saturating_sub(onset)) {
        let env = (-(k as f64) / (click_len as f64 / 4.0)).exp();
        out[onset + k] += 0.15 * amplitude as f64 * env * rng.normal() as f64;
    }
    if cond.rt60_s > 0.0 {
        reverberate(&mut out, fs, cond.rt60_s as f64, cond.wet as f64);
    }
    if let Some(snr_db) = cond.snr_db {
        add_background(&mut out, fs, snr_db, cond);
    }
    out.iter()
        .map(|&s| {
            let s = s as f32 + mic_noise * rng.noise();
            // Soft limiter: linear below 0.8, never beyond 1.
            let s = if s.abs() <= 0.8 { s } else { s.signum() * (0.8 + 0.2 * ((s.abs() - 0.8) / 0.2).tanh()) };
            // A preamp driven too hard clips at the converter's full scale.
            if cond.clip_drive > 1.0 { (s * cond.clip_drive).clamp(-1.0, 1.0) } else { s }
        })
        .collect()
}

/// Room reverberation (Schroeder: four parallel feedback combs with decay
/// RT60, then two all-passes), mixed in at `wet`.
fn reverberate(signal: &mut [f64], fs: f64, rt60_s: f64, wet: f64) {
    let comb_s = [0.0297, 0.0371, 0.0411, 0.0437];
    let mut reverb = vec![0.0f64; signal.len()];
    for d in comb_s {
        let delay = (d * fs) as usize;
        let g = 10f64.powf(-3.0 * d / rt60_s);
        let mut line = vec![0.0f64; signal.len()];
        for i in 0..signal.len() {
            line[i] = signal[i] + if i >= delay { g * line[i - delay] } else { 0.0 };
            reverb[i] += 0.25 * line[i];
        }
    }
    for (d, g) in [(0.005, 0.7), (0.0017, 0.7)] {
        let delay = ((d * fs) as usize).max(1);
        let input = reverb.clone();
        for i in 0..reverb.len() {
            let x_old = if i >= delay { input[i - delay] } else { 0.0 };
            let y_old = if i >= delay { reverb[i - delay] } else { 0.0 };
            reverb[i] = -g * input[i] + x_old + g * y_old;
        }
    }
    for (s, r) in signal.iter_mut().zip(&reverb) {
        *s = (1.0 - wet) * *s + wet * r;
    }
}

/// Background noise at `snr_db` below the strike's power (over the 20 ms
/// from its loudest sample, so the SNR does not depend on the clip's length
/// or on how fast the object dies away): motor hum (mains harmonics and a
/// broadband whir) mixed with babble-like noise (band-passed noise voices with
/// syllable-rate envelopes).
fn add_background(signal: &mut [f64], fs: f64, snr_db: f32, cond: &AudioDraw) {
    let n = signal.len();
    let peak = signal.iter().enumerate().fold((0, 0.0f64), |best, (i, x)| if x.abs() > best.1 { (i, x.abs()) } else { best }).0;
    let window = &signal[peak..n.min(peak + (SNR_WINDOW_S * fs) as usize)];
    let power = window.iter().map(|x| x * x).sum::<f64>() / window.len().max(1) as f64;
    if power <= 0.0 {
        return;
    }
    let mut rng = Rng::new(cond.noise_seed);
    let mut hum = vec![0.0f64; n];
    let phases: Vec<f64> = (0..8).map(|_| rng.range(0.0, std::f32::consts::TAU) as f64).collect();
    let mut whir = 0.0f64;
    for (i, h) in hum.iter_mut().enumerate() {
        let t = i as f64 / fs;
        *h = (1..=8).map(|k| (TAU * cond.mains_hz as f64 * k as f64 * t + phases[k - 1]).sin() / k as f64).sum::<f64>();
        whir = 0.97 * whir + 0.03 * rng.noise() as f64;
        *h += 4.0 * whir;
    }
    let mut babble = vec![0.0f64; n];
    for _ in 0..5 {
        // A two-pole resonator around a formant-like frequency, on white noise.
        let f = rng.range(250.0, 2500.0) as f64;
        let (r, w) = (0.98f64, TAU * f / fs);
        let (a1, a2) = (2.0 * r * w.cos(), -r * r);
        let (rate, phase) = (rng.range(3.0, 6.0) as f64, rng.range(0.0, std::f32::consts::TAU) as f64);
        let (mut y1, mut y2) = (0.0f64, 0.0f64);
        for (i, b) in babble.iter_mut().enumerate() {
            let y = rng.noise() as f64 + a1 * y1 + a2 * y2;
            y2 = y1;
            y1 = y;
            let envelope = (TAU * rate * i as f64 / fs + phase).sin().max(0.0).powi(2);
            *b += y * envelope;
        }
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt().max(1e-12);
    let (hum_rms, babble_rms) = (rms(&hum), rms(&babble));
    let share = cond.hum_share as f64;
    let level = (power / 10f64.powf(snr_db as f64 / 10.0)).sqrt();
    for i in 0..n {
        let mix = share.sqrt() * hum[i] / hum_rms + (1.0 - share).sqrt() * babble[i] / babble_rms;
        signal[i] += level * mix;
    }
}

/// Spectrum helpers shared by the preview sheet and the physics tests.
pub mod spectrum {
    /// In-place iterative radix-2 FFT of (re, im); the length must be a power of two.
    pub fn fft(re: &mut [f32], im: &mut [f32]) {
        let n = re.len();
        let mut j = 0;
        for i in 1..n {
            let mut bit = n >> 1;
            while j & bit != 0 {
                j ^= bit;
                bit >>= 1;
            }
            j |= bit;
            if i < j {
                re.swap(i, j);
                im.swap(i, j);
            }
        }
        let mut len = 2;
        while len <= n {
            let ang = -std::f32::consts::TAU / len as f32;
            for start in (0..n).step_by(len) {
                for k in 0..len / 2 {
                    let (w_re, w_im) = ((ang * k as f32).cos(), (ang * k as f32).sin());
                    let (a, b) = (start + k, start + k + len / 2);
                    let t_re = re[b] * w_re - im[b] * w_im;
                    let t_im = re[b] * w_im + im[b] * w_re;
                    re[b] = re[a] - t_re;
                    im[b] = im[a] - t_im;
                    re[a] += t_re;
                    im[a] += t_im;
                }
            }
            len <<= 1;
        }
    }

    /// Magnitude spectrum of a Hann-windowed frame (zero-padded to a power of two).
    pub fn magnitude(frame: &[f32]) -> Vec<f32> {
        let n = frame.len().next_power_of_two();
        let mut re = vec![0.0f32; n];
        let mut im = vec![0.0f32; n];
        for (i, &x) in frame.iter().enumerate() {
            let w = 0.5 - 0.5 * (std::f32::consts::TAU * i as f32 / frame.len() as f32).cos();
            re[i] = x * w;
        }
        fft(&mut re, &mut im);
        (0..n / 2).map(|k| (re[k] * re[k] + im[k] * im[k]).sqrt()).collect()
    }

    /// Frequency (Hz) of the strongest spectral peak of a clip.
    pub fn dominant_frequency(samples: &[f32], sample_rate_hz: u32) -> f32 {
        let mag = magnitude(samples);
        let n = 2 * mag.len();
        let (k, _) = mag.iter().enumerate().skip(1).fold((0, 0.0f32), |best, (k, &m)| if m > best.1 { (k, m) } else { best });
        k as f32 * sample_rate_hz as f32 / n as f32
    }

    /// Time (s) after the peak at which the RMS envelope (10 ms frames) first
    /// drops 30 dB below its peak.
    pub fn decay_time(samples: &[f32], sample_rate_hz: u32) -> f32 {
        let frame = (sample_rate_hz as usize / 100).max(1);
        let rms: Vec<f32> = samples.chunks(frame).map(|c| (c.iter().map(|x| x * x).sum::<f32>() / c.len() as f32).sqrt()).collect();
        let (peak_at, peak) = rms.iter().enumerate().fold((0, 0.0f32), |b, (i, &r)| if r > b.1 { (i, r) } else { b });
        let below = rms.iter().enumerate().skip(peak_at).find(|(_, &r)| r < peak * 0.0316).map(|(i, _)| i).unwrap_or(rms.len());
        (below - peak_at) as f32 * frame as f32 / sample_rate_hz as f32
    }
}
