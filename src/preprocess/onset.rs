//! Onset detection, in one place. Which detector is used where:
//!
//! - `TouchOnset` (contact against the gel's resting background) and
//!   `AudioOnset` (impact from short-term energy over a running background)
//!   are streaming state machines fed sample by sample: they decide *when* a
//!   live retrieval is due (`live::triggers`, for the node and `bag eval`).
//! - `detect_onset` finds the impact inside one complete clip (2 ms frames
//!   against the clip's own loudest frame and noise floor): it decides *where*
//!   a query window starts in an `/audio_clip`, a request's clip or the ring
//!   when no streaming onset is known (`live::slots::crop_at_onset`), and for
//!   `WindowStart::Onset` in `preprocess::audio::to_tensor`.

use image::RgbImage;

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

/// Side of the grey thumbnail the tactile detector compares (cheap at 30 Hz).
const THUMB: u32 = 32;

fn thumbnail(f: &RgbImage) -> Vec<f32> {
    let mut out = vec![0.0f32; (THUMB * THUMB) as usize];
    let mut n = vec![0u32; out.len()];
    let (w, h) = (f.width() as usize, f.height() as usize);
    let rgb = f.as_raw();
    // Subsample (every few pixels) into THUMB x THUMB cells.
    let sx = (w / (THUMB as usize * 2)).max(1);
    let sy = (h / (THUMB as usize * 2)).max(1);
    for y in (0..h).step_by(sy) {
        let cy = y * THUMB as usize / h;
        for x in (0..w).step_by(sx) {
            let cx = x * THUMB as usize / w;
            let p = (y * w + x) * 3;
            let g = (rgb[p] as f32 + rgb[p + 1] as f32 + rgb[p + 2] as f32) / (3.0 * 255.0);
            out[cy * THUMB as usize + cx] += g;
            n[cy * THUMB as usize + cx] += 1;
        }
    }
    for (o, c) in out.iter_mut().zip(n) {
        *o /= c.max(1) as f32;
    }
    out
}

/// Contact onset: the frame departs from the resting background by more than
/// `threshold` (mean absolute difference, 0..1); released below half of it.
/// The background adapts (rate `alpha`) only while not in contact.
pub struct TouchOnset {
    pub threshold: f32,
    pub alpha: f32,
    pub refractory_s: f64,
    background: Option<Vec<f32>>,
    in_contact: bool,
    last_onset_s: f64,
    /// The last frame's difference from the background (for logs and tests).
    pub last_difference: f32,
}

impl TouchOnset {
    pub fn new(threshold: f32, alpha: f32, refractory_s: f64) -> Self {
        TouchOnset { threshold, alpha, refractory_s, background: None, in_contact: false, last_onset_s: f64::NEG_INFINITY, last_difference: 0.0 }
    }

    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Feeds one frame at time `t_s`; true on a contact onset.
    pub fn update(&mut self, frame: &RgbImage, t_s: f64) -> bool {
        let thumb = thumbnail(frame);
        let Some(bg) = self.background.as_mut() else {
            // The first frame is taken as the resting gel.
            self.background = Some(thumb);
            return false;
        };
        let diff = bg.iter().zip(&thumb).map(|(a, b)| (a - b).abs()).sum::<f32>() / thumb.len() as f32;
        self.last_difference = diff;
        if self.in_contact {
            if diff < self.threshold * 0.5 {
                self.in_contact = false;
            }
            return false;
        }
        if diff > self.threshold {
            self.in_contact = true;
            if t_s - self.last_onset_s >= self.refractory_s {
                self.last_onset_s = t_s;
                return true;
            }
            return false;
        }
        for (b, x) in bg.iter_mut().zip(&thumb) {
            *b += self.alpha * (x - *b);
        }
        false
    }
}

/// Impact onset: a 10 ms frame whose energy exceeds `ratio` x the background
/// energy and whose RMS exceeds `min_rms`. Positions are absolute sample counts
/// since the stream started.
pub struct AudioOnset {
    pub ratio: f32,
    pub min_rms: f32,
    pub refractory_s: f64,
    sample_rate_hz: u32,
    hop: usize,
    acc: f64,
    acc_n: usize,
    position: u64,
    background: Option<f64>,
    last_onset: Option<u64>,
}

impl AudioOnset {
    pub fn new(sample_rate_hz: u32, ratio: f32, min_rms: f32, refractory_s: f64) -> Self {
        let hop = (sample_rate_hz as usize / 100).max(1);
        AudioOnset { ratio, min_rms, refractory_s, sample_rate_hz, hop, acc: 0.0, acc_n: 0, position: 0, background: None, last_onset: None }
    }

    pub fn sample_rate_hz(&self) -> u32 {
        self.sample_rate_hz
    }

    /// Feeds samples; returns the absolute positions (start of the onset frame) of onsets found.
    pub fn update(&mut self, samples: &[f32]) -> Vec<u64> {
        let mut onsets = Vec::new();
        for &s in samples {
            self.acc += (s as f64) * (s as f64);
            self.acc_n += 1;
            self.position += 1;
            if self.acc_n < self.hop {
                continue;
            }
            let energy = self.acc / self.acc_n as f64;
            let frame_start = self.position - self.acc_n as u64;
            self.acc = 0.0;
            self.acc_n = 0;
            let bg = *self.background.get_or_insert(energy.max(1e-10));
            let refractory = (self.refractory_s * self.sample_rate_hz as f64) as u64;
            let free = self.last_onset.is_none_or(|l| frame_start >= l + refractory);
            if free && energy.sqrt() > self.min_rms as f64 && energy > self.ratio as f64 * bg {
                self.last_onset = Some(frame_start);
                onsets.push(frame_start);
            }
            // The background follows quiet frames fast and loud ones slowly, so a
            // ringing impact does not become the new background at once.
            let a = if energy > bg { 0.002 } else { 0.05 };
            self.background = Some((bg + a * (energy - bg)).max(1e-10));
        }
        onsets
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(v: u8) -> RgbImage {
        RgbImage::from_raw(64, 48, vec![v; 64 * 48 * 3]).unwrap()
    }

    #[test]
    fn touch_onset_fires_once_per_contact_and_not_on_slow_drift() {
        let mut d = TouchOnset::new(0.03, 0.1, 0.0);
        let mut t = 0.0;
        let mut fired = 0;
        // Slow illumination drift of the resting gel: never an onset.
        for i in 0..100 {
            fired += d.update(&flat(120 + (i / 20) as u8), t) as u32;
            t += 0.033;
        }
        assert_eq!(fired, 0);
        // A press: a patch much brighter than the background.
        let mut press = flat(124);
        for y in 10..40 {
            for x in 10..50 {
                let p = (y * 64 + x) * 3;
                (*press)[p..p + 3].copy_from_slice(&[220, 220, 220]);
            }
        }
        for _ in 0..10 {
            fired += d.update(&press, t) as u32;
            t += 0.033;
        }
        assert_eq!(fired, 1, "one onset for one contact");
        for _ in 0..5 {
            d.update(&flat(124), t);
            t += 0.033;
        }
        assert!(!d.in_contact());
        assert!(d.update(&press, t), "a second contact after release is a new onset");
    }

    #[test]
    fn audio_onset_finds_the_impact_position() {
        let sr = 16000;
        let mut d = AudioOnset::new(sr, 6.0, 0.01, 0.5);
        let mut noise = crate::dataset::rng::Rng::keyed(&[1]);
        let mut x: Vec<f32> = (0..sr as usize * 2).map(|_| 0.001 * (noise.unit() - 0.5)).collect();
        let at = 14_321usize;
        for i in at..at + 8000 {
            let t = (i - at) as f32 / sr as f32;
            x[i] += 0.5 * (-t * 8.0).exp() * (2.0 * std::f32::consts::PI * 440.0 * t).sin();
        }
        // Fed in odd-sized chunks, as from a topic.
        let mut found = Vec::new();
        for c in x.chunks(333) {
            found.extend(d.update(c));
        }
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((found[0] as i64 - at as i64).abs() <= 160, "{found:?} vs {at}");
        // Silence (and all-zero input) never triggers.
        let mut d = AudioOnset::new(sr, 6.0, 0.01, 0.5);
        assert!(d.update(&vec![0.0; 32000]).is_empty());
    }
}
