//! The paper's evaluation protocol: every test sample queries the train
//! split as the gallery, ranked by Euclidean distance of tract embeddings;
//! an item is relevant when it has the query's object label.
//!
//! Definitions (shared with the Python evaluation in onnx/):
//! - `P(i)` is the precision of the top `i`, `rel(i)` is 1 if rank `i` is relevant.
//! - AP@k = sum_{i<=k} P(i) rel(i) / min(k, R), with R all relevant items in the
//!   gallery (0 when R = 0), as the VAT-CMR reference evaluation computes it: a
//!   top 5 whose only relevant items sit at ranks 1 and 2 scores 2/5, not 1.
//!   MAP@k is its mean over queries. (DSCMR's `fx_calc_map_label` divides by the
//!   hits inside the top k instead, which scores that list 1; we follow the
//!   reference implementation and onnx/vatcmr/metrics.py.)
//! - AP (full ranking) = sum_{i<=n} P(i) rel(i) / R, with R all relevant items in
//!   the gallery (0 when R = 0); mAP is its mean over queries.
//! Ties in distance are broken by gallery order (stable sort).

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;

use crate::bundle::BundleSet;
use crate::gallery::GalleryError;
use crate::preprocess::audio::WindowStart;
use crate::modality::Configuration;
use crate::pipeline::{embed_sides, side_keys, SensorData, SideKey};
use crate::search::EmbeddingMatrix;
use crate::dataset::split::DatasetSplit;

/// AP@k of one ranking (`relevant[i]` for rank i+1) with `total_relevant`
/// relevant items in the whole gallery.
pub fn ap_at_k(relevant: &[bool], k: usize, total_relevant: usize) -> f64 {
    if total_relevant == 0 || k == 0 {
        return 0.0;
    }
    let mut hits = 0usize;
    let mut sum = 0.0;
    for (i, &r) in relevant.iter().take(k).enumerate() {
        if r {
            hits += 1;
            sum += hits as f64 / (i + 1) as f64;
        }
    }
    sum / k.min(total_relevant) as f64
}

/// AP over the full ranking, normalised by all `total_relevant` items.
pub fn average_precision(relevant: &[bool], total_relevant: usize) -> f64 {
    if total_relevant == 0 {
        return 0.0;
    }
    let mut hits = 0usize;
    let mut sum = 0.0;
    for (i, &r) in relevant.iter().enumerate() {
        if r {
            hits += 1;
            sum += hits as f64 / (i + 1) as f64;
        }
    }
    sum / total_relevant as f64
}

/// MAP@k and mAP of one configuration.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scores {
    pub map_at_k: f64,
    pub map: f64,
}

/// Scores from query and gallery embeddings and labels.
pub fn score(queries: &[f32], query_labels: &[u32], gallery: &EmbeddingMatrix, gallery_labels: &[u32], k: usize) -> Scores {
    let d = gallery.dim();
    let n = gallery.len();
    let mut counts: BTreeMap<u32, usize> = BTreeMap::new();
    for &l in gallery_labels {
        *counts.entry(l).or_default() += 1;
    }
    // 64 queries at a time keeps the distance block small
    let per_query: Vec<(f64, f64)> = queries
        .par_chunks(64 * d)
        .zip(query_labels.par_chunks(64))
        .flat_map_iter(|(qb, labels)| {
            let dist = gallery.distances_batch(qb).expect("queries of gallery dimension");
            let counts = &counts;
            labels.iter().enumerate().map(move |(qi, &label)| {
                let row = &dist[qi * n..(qi + 1) * n];
                let mut order: Vec<usize> = (0..n).collect();
                order.sort_by(|&a, &b| row[a].total_cmp(&row[b]));
                let rel: Vec<bool> = order.iter().map(|&i| gallery_labels[i] == label).collect();
                let total = counts.get(&label).copied().unwrap_or(0);
                (ap_at_k(&rel, k, total), average_precision(&rel, total))
            }).collect::<Vec<_>>()
        })
        .collect();
    let m = per_query.len().max(1) as f64;
    Scores {
        map_at_k: per_query.iter().map(|p| p.0).sum::<f64>() / m,
        map: per_query.iter().map(|p| p.1).sum::<f64>() / m,
    }
}

/// Embeds every sample of a split on `keys`; rows in sample order.
pub fn embed_split(
    bundles: &BundleSet,
    split: &DatasetSplit,
    keys: &[SideKey],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Vec<Vec<f32>>>, GalleryError> {
    let total = split.samples.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    split
        .samples
        .par_iter()
        .map(|s| {
            let bytes = s.read()?;
            let data = SensorData::from_bytes(&bytes)?;
            let e = embed_sides(bundles, keys, &data, WindowStart::Beginning)?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if n % 64 == 0 || n == total {
                progress(n, total);
            }
            Ok(e)
        })
        .collect()
}

/// Runs the protocol for every configuration the bundles serve.
pub fn evaluate(
    bundles: &BundleSet,
    data_dir: &Path,
    gallery_split: &str,
    query_split: &str,
    k: usize,
    progress: &(dyn Fn(&str, usize, usize) + Sync),
) -> Result<BTreeMap<Configuration, Scores>, GalleryError> {
    let configs = bundles.configurations();
    let mut q_keys: Vec<SideKey> = Vec::new();
    let mut g_keys: Vec<SideKey> = Vec::new();
    let mut pairs = Vec::new();
    for &c in &configs {
        let (q, r) = side_keys(bundles, c).map_err(crate::pipeline::PipelineError::from)?;
        for (key, list) in [(&q, &mut q_keys), (&r, &mut g_keys)] {
            if !list.contains(key) {
                list.push(key.clone());
            }
        }
        pairs.push((c, q, r));
    }
    let gs = DatasetSplit::open(data_dir, gallery_split)?;
    let qs = DatasetSplit::open(data_dir, query_split)?;
    let g_emb = embed_split(bundles, &gs, &g_keys, &|d, t| progress(gallery_split, d, t))?;
    let q_emb = embed_split(bundles, &qs, &q_keys, &|d, t| progress(query_split, d, t))?;
    let g_labels: Vec<u32> = gs.samples.iter().map(|s| s.label).collect();
    let q_labels: Vec<u32> = qs.samples.iter().map(|s| s.label).collect();
    let mut out = BTreeMap::new();
    for (c, q, r) in pairs {
        let gi = g_keys.iter().position(|k| *k == r).expect("key listed above");
        let qi = q_keys.iter().position(|k| *k == q).expect("key listed above");
        let dim = g_emb.first().map_or(0, |e| e[gi].len());
        let gm = EmbeddingMatrix::from_rows(dim, g_emb.iter().flat_map(|e| e[gi].iter().copied()).collect())?;
        let qm: Vec<f32> = q_emb.iter().flat_map(|e| e[qi].iter().copied()).collect();
        out.insert(c, score(&qm, &q_labels, &gm, &g_labels, k));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ap_definitions_on_hand_worked_rankings() {
        // relevant at ranks 1, 3: P(1)=1, P(3)=2/3
        let r = [true, false, true, false, false, false];
        assert!((ap_at_k(&r, 5, 4) - (1.0 + 2.0 / 3.0) / 4.0).abs() < 1e-12);
        assert!((ap_at_k(&r, 5, 40) - (1.0 + 2.0 / 3.0) / 5.0).abs() < 1e-12);
        assert!((ap_at_k(&r, 5, 2) - (1.0 + 2.0 / 3.0) / 2.0).abs() < 1e-12);
        assert!((average_precision(&r, 4) - (1.0 + 2.0 / 3.0) / 4.0).abs() < 1e-12);
        assert_eq!(ap_at_k(&[false; 5], 5, 9), 0.0);
        assert_eq!(ap_at_k(&[true; 10], 5, 10), 1.0);
        assert_eq!(average_precision(&[false; 3], 0), 0.0);
        // only the top k count
        assert_eq!(ap_at_k(&[false, false, false, false, false, true], 5, 1), 0.0);
    }
}
