//! The query pipeline: decoded sensor data -> per-bundle input tensors ->
//! encoder features (once per bundle and modality) -> fusion for a pair ->
//! projection -> Euclidean ranking of a gallery side.

use std::collections::BTreeMap;
use std::time::Instant;

use image::RgbImage;

use crate::modality::{Configuration, Modality, Side};
use crate::search::{EmbeddingMatrix, Neighbour, SearchError};
use crate::bundle::{BundleError, BundleSet};
use crate::preprocess::InputSpec;
use crate::preprocess::audio::{AudioSamples, WindowStart};
use crate::preprocess::{self, PreprocessError};
use crate::codec::SampleBytes;

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("{modality}: {source}")]
    Preprocess { modality: Modality, source: PreprocessError },
    #[error("the query needs {0} data, which was not given")]
    MissingInput(Modality),
    #[error(transparent)]
    Bundle(#[from] BundleError),
    #[error(transparent)]
    Search(#[from] SearchError),
}

/// A side in one bundle's embedding space (each bundle has its own space).
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SideKey {
    pub bundle: String,
    pub side: Side,
}

impl std::fmt::Display for SideKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.bundle, self.side)
    }
}

/// The query and retrieval sides of a configuration, in the bundle that serves it.
pub fn side_keys(bundles: &BundleSet, c: Configuration) -> Result<(SideKey, SideKey), BundleError> {
    let b = bundles.for_configuration(c)?;
    let key = |side| SideKey { bundle: b.name().to_string(), side };
    Ok((key(c.query), key(c.retrieval)))
}

/// Decoded sensor data of one sample or query (a stored sample, a request,
/// the latest topic samples); any modality may be absent. The one
/// decoded-samples type from the live layer down to the encoders.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SensorData {
    pub vision: Option<RgbImage>,
    pub touch: Option<RgbImage>,
    /// Further touch frames of the same query (the other fingers or pads in
    /// contact): the query embedding is then the mean of the embeddings with
    /// each touch frame (`embed_query`). Stored samples and requests have none.
    pub touch_more: Vec<RgbImage>,
    /// Mono audio (a live query's starts at the impact onset).
    pub audio: Option<AudioSamples>,
}

impl SensorData {
    pub fn has(&self, m: Modality) -> bool {
        match m {
            Modality::Vision => self.vision.is_some(),
            Modality::Touch => self.touch.is_some(),
            Modality::Audio => self.audio.is_some(),
        }
    }

    /// Decodes a stored sample (PNG, PNG, WAV).
    pub fn from_bytes(s: &SampleBytes) -> Result<SensorData, PipelineError> {
        let img = |m, b: &[u8]| preprocess::image::decode_compressed(b).map_err(|source| PipelineError::Preprocess { modality: m, source });
        Ok(SensorData {
            touch_more: Vec::new(),
            vision: Some(img(Modality::Vision, &s.vision_png)?),
            touch: Some(img(Modality::Touch, &s.touch_png)?),
            audio: Some(
                preprocess::wav::decode_wav(&s.audio_wav)
                    .map(|(samples, sample_rate_hz)| AudioSamples { sample_rate_hz, samples })
                    .map_err(|source| PipelineError::Preprocess { modality: Modality::Audio, source })?,
            ),
        })
    }

    /// The input tensor an encoder with this spec takes.
    pub fn tensor(&self, m: Modality, spec: &InputSpec, start: WindowStart) -> Result<Vec<f32>, PipelineError> {
        match (m, spec) {
            (Modality::Vision | Modality::Touch, InputSpec::Image(s)) => {
                let img = if m == Modality::Vision { &self.vision } else { &self.touch };
                let img = img.as_ref().ok_or(PipelineError::MissingInput(m))?;
                Ok(preprocess::image::to_tensor(img, s))
            }
            (Modality::Audio, InputSpec::Audio(s)) => {
                let a = self.audio.as_ref().ok_or(PipelineError::MissingInput(m))?;
                preprocess::audio::to_tensor(&a.samples, a.sample_rate_hz, s, start).map_err(|source| PipelineError::Preprocess { modality: m, source })
            }
            _ => Err(PipelineError::MissingInput(m)),
        }
    }
}

/// Embeds several sides of one sample. Encoder features are computed once
/// per (bundle, modality) however many sides share them.
pub fn embed_sides(bundles: &BundleSet, keys: &[SideKey], data: &SensorData, start: WindowStart) -> Result<Vec<Vec<f32>>, PipelineError> {
    let mut features: BTreeMap<&str, BTreeMap<Modality, Vec<f32>>> = BTreeMap::new();
    let mut out = Vec::with_capacity(keys.len());
    for key in keys {
        let bundle = bundles.get(&key.bundle).ok_or_else(|| BundleError::Unserved(Configuration {
            query: key.side,
            retrieval: key.side,
        }))?;
        let feats = features.entry(bundle.name()).or_default();
        for m in key.side.modalities() {
            if !feats.contains_key(&m) {
                let spec = bundle.input_spec(m).ok_or_else(|| BundleError::CannotEmbed { bundle: bundle.name().into(), side: key.side })?;
                let x = data.tensor(m, spec, start)?;
                feats.insert(m, bundle.encode(m, &x)?);
            }
        }
        out.push(bundle.embed_from_features(key.side, feats)?);
    }
    Ok(out)
}

/// Wall time of the stages of one query, in milliseconds: input tensors,
/// encoders (a pair's concurrently), fusion with projection, and the
/// gallery search (filled in by whoever searches).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageMs {
    pub preprocess: f32,
    pub encode: f32,
    pub fuse: f32,
    pub search: f32,
}

/// Milliseconds since `t0`.
pub fn ms_since(t0: Instant) -> f32 {
    t0.elapsed().as_secs_f32() * 1e3
}

/// Embeds the query side of a configuration; the encoders of a pair run
/// concurrently.
pub fn embed_query(bundles: &BundleSet, c: Configuration, data: &SensorData, start: WindowStart) -> Result<Vec<f32>, PipelineError> {
    embed_query_timed(bundles, c, data, start).map(|(q, _)| q)
}

/// [`embed_query`], with the time each stage took (`search` left at 0).
/// With several touch frames (`touch_more`) the query is the mean of the
/// embeddings with each one.
pub fn embed_query_timed(bundles: &BundleSet, c: Configuration, data: &SensorData, start: WindowStart) -> Result<(Vec<f32>, StageMs), PipelineError> {
    if data.touch_more.is_empty() || !c.query.contains(Modality::Touch) {
        return embed_one_timed(bundles, c, data, start);
    }
    embed_touches_timed(bundles, c, data, start)
}

/// The query with each of several touch frames, averaged: the other query
/// modality is encoded once, the touch encoder once per frame.
fn embed_touches_timed(bundles: &BundleSet, c: Configuration, data: &SensorData, start: WindowStart) -> Result<(Vec<f32>, StageMs), PipelineError> {
    let b = bundles.for_configuration(c)?;
    let spec = |m| b.input_spec(m).ok_or_else(|| BundleError::CannotEmbed { bundle: b.name().into(), side: c.query });
    let mut ms = StageMs::default();
    let mut features = BTreeMap::new();
    for m in c.query.modalities().into_iter().filter(|m| *m != Modality::Touch) {
        let t0 = Instant::now();
        let x = data.tensor(m, spec(m)?, start)?;
        ms.preprocess += ms_since(t0);
        let t0 = Instant::now();
        features.insert(m, b.encode(m, &x)?);
        ms.encode += ms_since(t0);
    }
    let InputSpec::Image(touch_spec) = spec(Modality::Touch)? else { return Err(PipelineError::MissingInput(Modality::Touch)) };
    let mut embeddings = Vec::new();
    for frame in data.touch.iter().chain(&data.touch_more) {
        let t0 = Instant::now();
        let x = preprocess::image::to_tensor(frame, touch_spec);
        ms.preprocess += ms_since(t0);
        let t0 = Instant::now();
        features.insert(Modality::Touch, b.encode(Modality::Touch, &x)?);
        ms.encode += ms_since(t0);
        let t0 = Instant::now();
        embeddings.push(b.embed_from_features(c.query, &features)?);
        ms.fuse += ms_since(t0);
    }
    Ok((mean_embedding(&embeddings), ms))
}

/// The mean of several embeddings, scaled to their mean length (the
/// projectors' outputs are unit vectors: the mean goes back on the sphere).
pub fn mean_embedding(es: &[Vec<f32>]) -> Vec<f32> {
    let Some(first) = es.first() else { return Vec::new() };
    let norm = |v: &[f32]| v.iter().map(|x| x * x).sum::<f32>().sqrt();
    let mut mean = vec![0f32; first.len()];
    for e in es {
        for (m, x) in mean.iter_mut().zip(e) {
            *m += x / es.len() as f32;
        }
    }
    let (want, got) = (es.iter().map(|e| norm(e)).sum::<f32>() / es.len() as f32, norm(&mean));
    if got > 0.0 {
        mean.iter_mut().for_each(|m| *m *= want / got);
    }
    mean
}

/// The query of one set of samples (one touch frame at most).
fn embed_one_timed(bundles: &BundleSet, c: Configuration, data: &SensorData, start: WindowStart) -> Result<(Vec<f32>, StageMs), PipelineError> {
    let b = bundles.for_configuration(c)?;
    let t0 = Instant::now();
    let mut inputs = BTreeMap::new();
    for m in c.query.modalities() {
        let spec = b.input_spec(m).ok_or_else(|| BundleError::CannotEmbed { bundle: b.name().into(), side: c.query })?;
        inputs.insert(m, data.tensor(m, spec, start)?);
    }
    let preprocess = ms_since(t0);
    let t0 = Instant::now();
    let features = b.encode_side(c.query, &inputs)?;
    let encode = ms_since(t0);
    let t0 = Instant::now();
    let q = b.embed_from_features(c.query, &features)?;
    Ok((q, StageMs { preprocess, encode, fuse: ms_since(t0), search: 0.0 }))
}

/// Encode, fuse, project, rank: the `k` nearest gallery rows with distances.
pub fn query(
    bundles: &BundleSet,
    c: Configuration,
    data: &SensorData,
    start: WindowStart,
    gallery_side: &EmbeddingMatrix,
    k: usize,
) -> Result<Vec<Neighbour>, PipelineError> {
    let q = embed_query(bundles, c, data, start)?;
    Ok(gallery_side.search(&q, k)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mean_of_unit_embeddings_is_a_unit_vector_between_them() {
        let m = mean_embedding(&[vec![1.0, 0.0], vec![0.0, 1.0]]);
        let h = std::f32::consts::FRAC_1_SQRT_2;
        assert!((m[0] - h).abs() < 1e-6 && (m[1] - h).abs() < 1e-6, "{m:?}");
        assert_eq!(mean_embedding(&[vec![0.6, 0.8]]), vec![0.6, 0.8]);
        assert!(mean_embedding(&[]).is_empty());
    }
}
