//! A per-modality probe of a procedural catalogue's confusable groups: for
//! each object and the object it copies (and, as a reference, pairs of
//! independently drawn objects), how well nearest-neighbour identification on
//! raw per-modality features tells the two apart.
//!
//! Features are deliberately raw: a colour histogram for vision, a radial
//! spatial-frequency spectrum for touch, where the strongest spectral peaks
//! lie for audio. An accuracy near 0.5 means the modality alone cannot
//! tell the pair apart; near 1.0, it can.

use super::audio::spectrum;
use super::procedural::{self, Varies};
use super::{render_sample, Object, RenderOptions, Split};
use rayon::prelude::*;

/// Probe results: rows are pair groups, columns the three modalities.
#[derive(Clone, Debug)]
pub struct ProbeTable {
    /// (group name, pairs, [vision, touch, audio] mean 1-NN accuracy).
    pub rows: Vec<(String, usize, [f32; 3])>,
}

impl ProbeTable {
    pub fn row(&self, group: &str) -> Option<[f32; 3]> {
        self.rows.iter().find(|r| r.0 == group).map(|r| r.2)
    }

    /// The table as Markdown.
    pub fn markdown(&self) -> String {
        let mut out = String::from("| pairs differing in | pairs | vision | touch | audio |\n|---|---|---|---|---|\n");
        for (group, n, acc) in &self.rows {
            out.push_str(&format!("| {group} | {n} | {:.2} | {:.2} | {:.2} |\n", acc[0], acc[1], acc[2]));
        }
        out
    }
}

/// Raw features of one sample, per modality.
fn features(object: &Object, index: u64, options: &RenderOptions) -> [Vec<f32>; 3] {
    let s = render_sample(object, 0, Split::Train, index, options);
    [colour_histogram(&s.vision), texture_spectrum(&s.touch), band_spectrum(&s.audio, options.sample_rate_hz)]
}

/// Share of pixels in each of 4x4x4 colour bins.
fn colour_histogram(img: &image::RgbImage) -> Vec<f32> {
    let mut h = vec![0.0f32; 64];
    for p in img.pixels() {
        h[(p.0[0] as usize / 64) * 16 + (p.0[1] as usize / 64) * 4 + p.0[2] as usize / 64] += 1.0;
    }
    let n = (img.width() * img.height()) as f32;
    h.iter().map(|x| x / n).collect()
}

/// Log power of the grey tactile image in 12 radial spatial-frequency bands
/// (translation invariant: texture and relief pitch, not where the contact is).
fn texture_spectrum(img: &image::RgbImage) -> Vec<f32> {
    // The FFT needs a power of two: the largest that fits the image.
    let side = img.width().min(img.height());
    let n = 1usize << (31 - side.leading_zeros());
    let grey: Vec<f32> = img.pixels().map(|p| (p.0[0] as f32 + p.0[1] as f32 + p.0[2] as f32) / 765.0).collect();
    let w = img.width() as usize;
    let mean = grey.iter().sum::<f32>() / grey.len() as f32;
    let (mut re, mut im) = (vec![0.0f32; n * n], vec![0.0f32; n * n]);
    for j in 0..n {
        for i in 0..n {
            re[j * n + i] = grey[j * w + i] - mean;
        }
    }
    for j in 0..n {
        spectrum::fft(&mut re[j * n..(j + 1) * n], &mut im[j * n..(j + 1) * n]);
    }
    let (mut col_re, mut col_im) = (vec![0.0f32; n], vec![0.0f32; n]);
    let bands = 12;
    let mut power = vec![0.0f32; bands];
    for i in 0..n {
        for j in 0..n {
            col_re[j] = re[j * n + i];
            col_im[j] = im[j * n + i];
        }
        spectrum::fft(&mut col_re, &mut col_im);
        for j in 0..n {
            let (fx, fy) = (i.min(n - i) as f32, j.min(n - j) as f32);
            let r = (fx * fx + fy * fy).sqrt() / (n as f32 / 2.0);
            if r > 0.0 && r < 1.0 {
                power[(r * bands as f32) as usize] += col_re[j] * col_re[j] + col_im[j] * col_im[j];
            }
        }
    }
    power.iter().map(|p| (p + 1e-3).ln()).collect()
}

/// Where the clip's partials are: its 12 strongest spectral peaks between
/// 100 Hz and 0.45 fs, each a unit bump on a log-frequency axis of 48 bands
/// (so how hard each mode was excited, which depends on where the strike
/// landed, does not matter; which frequencies ring does).
fn band_spectrum(audio: &[f32], sample_rate_hz: u32) -> Vec<f32> {
    let mag = spectrum::magnitude(audio);
    let rate = sample_rate_hz as f32;
    let bin_hz = rate / (2.0 * mag.len() as f32);
    let bands = 48usize;
    let (lo, hi) = (100.0f32.ln(), (0.45 * rate).ln());
    let floor = mag.iter().cloned().fold(0.0f32, f32::max) * 0.01;
    let mut peaks: Vec<(f32, f32)> = (2..mag.len() - 1)
        .filter(|&k| mag[k] > floor && mag[k] >= mag[k - 1] && mag[k] > mag[k + 1])
        .map(|k| ((k as f32 * bin_hz).ln(), mag[k]))
        .filter(|&(f, _)| f >= lo && f < hi)
        .collect();
    peaks.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut out = vec![0.0f32; bands];
    for &(f, _) in peaks.iter().take(12) {
        let x = (f - lo) / (hi - lo) * bands as f32;
        for (b, o) in out.iter_mut().enumerate() {
            let d = b as f32 + 0.5 - x;
            *o += (-0.5 * d * d).exp();
        }
    }
    out
}

fn distance(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// Leave-one-out 1-NN accuracy between two objects' samples, per modality.
fn pair_accuracy(a: &[[Vec<f32>; 3]], b: &[[Vec<f32>; 3]]) -> [f32; 3] {
    let all: Vec<(&[Vec<f32>; 3], usize)> = a.iter().map(|f| (f, 0)).chain(b.iter().map(|f| (f, 1))).collect();
    std::array::from_fn(|m| {
        let correct = (0..all.len())
            .filter(|&i| {
                let nearest = (0..all.len())
                    .filter(|&j| j != i)
                    .min_by(|&x, &y| distance(&all[i].0[m], &all[x].0[m]).total_cmp(&distance(&all[i].0[m], &all[y].0[m])))
                    .expect("two samples at least");
                all[nearest].1 == all[i].1
            })
            .count();
        correct as f32 / all.len() as f32
    })
}

/// Probes the first `objects` objects of procedural seed `object_seed` with
/// `samples` samples per object, rendered with `options`.
pub fn probe(object_seed: u64, objects: usize, samples: u64, options: &RenderOptions) -> ProbeTable {
    let catalogue: Vec<Object> = (0..objects).map(|i| procedural::object(object_seed, i)).collect();
    let feats: Vec<Vec<[Vec<f32>; 3]>> =
        catalogue.par_iter().map(|o| (0..samples).map(|i| features(o, i, options)).collect()).collect();
    let mut groups: Vec<(String, Vec<(usize, usize)>)> =
        ["material", "colour", "size", "wall", "independent objects"].iter().map(|g| (g.to_string(), Vec::new())).collect();
    let independents: Vec<usize> = catalogue.iter().filter(|o| o.spec.as_ref().is_some_and(|s| s.sibling.is_none())).map(|o| o.label).collect();
    for o in &catalogue {
        if let Some(sib) = o.spec.as_ref().and_then(|s| s.sibling) {
            let g = match sib.varies {
                Varies::Material => 0,
                Varies::Colour => 1,
                Varies::Size => 2,
                Varies::Wall => 3,
            };
            groups[g].1.push((sib.of, o.label));
        }
    }
    groups[4].1 = independents.windows(2).map(|w| (w[0], w[1])).collect();
    let rows = groups
        .into_iter()
        .filter(|(_, pairs)| !pairs.is_empty())
        .map(|(name, pairs)| {
            let accs: Vec<[f32; 3]> = pairs.par_iter().map(|&(a, b)| pair_accuracy(&feats[a], &feats[b])).collect();
            let mean = std::array::from_fn(|m| accs.iter().map(|a| a[m]).sum::<f32>() / accs.len() as f32);
            (name, pairs.len(), mean)
        })
        .collect();
    ProbeTable { rows }
}
