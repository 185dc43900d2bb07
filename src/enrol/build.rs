//! Building a gallery file: every sample embedded on the retrieval sides of
//! every configuration the bundles serve. Two sources: a dataset split on disk
//! (`gallery build --data`) and the generator itself (`synthetic`, the
//! default gallery the node serves out of the box), both producers above the
//! gallery, which only stores what it is given. Written under a
//! temporary name and renamed at the end, so an interrupted build never
//! leaves a file that looks complete.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::EnrolError;
use crate::bundle::BundleSet;
use crate::codec::{encode_png, encode_wav, SampleBytes};
use crate::dataset::split::DatasetSplit;
use crate::dataset::{self, RenderOptions, Split};
use crate::gallery::{Gallery, GalleryError};
use crate::pipeline::{embed_sides, SensorData};
use crate::preprocess::audio::WindowStart;

/// Samples embedded and stored per transaction.
const CHUNK: usize = 64;

/// Builds `out` from `data_dir`'s `split`; `progress(done, total)` after each chunk.
pub fn build(
    data_dir: &Path,
    split: &str,
    bundles: &BundleSet,
    out: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Gallery, EnrolError> {
    if out.exists() {
        return Err(GalleryError::Exists { path: out.to_path_buf() }.into());
    }
    let ds = DatasetSplit::open(data_dir, split)?;
    let mut meta = BTreeMap::new();
    meta.insert("split".to_string(), split.to_string());
    meta.insert("dataset_manifest_sha256".to_string(), ds.manifest_sha256.clone());
    meta.insert("dataset_dir".to_string(), data_dir.display().to_string());
    build_from(bundles, out, meta, ds.samples.len(), &|i| Ok(ds.samples[i].read()?), progress)
}

/// What `synthetic` renders: `per_object` train-split samples of every
/// object of `objects` (default: the paper's catalogue), keyed by `seed`
/// exactly as `dataset generate --seed` keys them (index `i` here is sample
/// `i` of that object there); `catalogue` names them in the gallery's meta.
#[derive(Clone, Debug)]
pub struct SyntheticSpec {
    pub seed: u64,
    pub per_object: u32,
    pub render: RenderOptions,
    pub objects: Vec<dataset::Object>,
    pub catalogue: String,
}

impl Default for SyntheticSpec {
    fn default() -> Self {
        SyntheticSpec { seed: 0, per_object: 5, render: RenderOptions::default(), objects: dataset::catalogue(), catalogue: "paper (20 objects)".into() }
    }
}

impl SyntheticSpec {
    /// `n` objects of `world` drawn with `object_seed`, rendered under its conditions.
    pub fn of_world(world: &dataset::world::World, object_seed: u64, n: usize) -> Result<SyntheticSpec, EnrolError> {
        let objects = world.catalogue(object_seed).objects(n).map_err(|e| EnrolError::World(e.to_string()))?;
        let render = world.render_options().map_err(|e| EnrolError::World(e.to_string()))?;
        let catalogue = format!("world {} object seed {object_seed} ({n} objects)", world.name);
        Ok(SyntheticSpec { objects, render, catalogue, ..Default::default() })
    }
}

/// One generator sample as the stored bytes (PNG images, 16-bit WAV).
pub fn synthetic_sample(object: &dataset::Object, seed: u64, split: Split, index: u32, render: &RenderOptions) -> Result<SampleBytes, EnrolError> {
    let s = dataset::render_sample(object, seed, split, index as u64, render);
    let png = |img: &image::RgbImage, what: &str| {
        encode_png(img, Path::new(what)).map_err(EnrolError::Sample)
    };
    Ok(SampleBytes {
        object_id: object.id.to_string(),
        label: object.label as u32,
        index: Some(index),
        vision_png: png(&s.vision, "vision")?,
        touch_png: png(&s.touch, "touch")?,
        audio_wav: encode_wav(&s.audio, render.sample_rate_hz),
    })
}

/// Builds `out` from the generator (no dataset on disk needed).
pub fn synthetic(spec: &SyntheticSpec, bundles: &BundleSet, out: &Path, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<Gallery, EnrolError> {
    if out.exists() {
        return Err(GalleryError::Exists { path: out.to_path_buf() }.into());
    }
    let cat = &spec.objects;
    let per = spec.per_object as usize;
    let mut meta = BTreeMap::new();
    meta.insert("split".to_string(), "train".to_string());
    meta.insert("catalogue".to_string(), spec.catalogue.clone());
    meta.insert("source".to_string(), format!("generator {} seed {} ({} per object)", dataset::GENERATOR_VERSION, spec.seed, per));
    build_from(bundles, out, meta, cat.len() * per, &|i| synthetic_sample(&cat[i / per], spec.seed, Split::Train, (i % per) as u32, &spec.render), progress)
}

fn build_from(
    bundles: &BundleSet,
    out: &Path,
    mut meta: BTreeMap<String, String>,
    total: usize,
    sample: &(dyn Fn(usize) -> Result<SampleBytes, EnrolError> + Sync),
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Gallery, EnrolError> {
    let mut tmp_name = out.as_os_str().to_owned();
    tmp_name.push(".partial");
    let tmp = PathBuf::from(tmp_name);
    let _ = std::fs::remove_file(&tmp);
    meta.insert("built_by".to_string(), format!("vat-cmr {}", env!("CARGO_PKG_VERSION")));
    let configurations = bundles.configurations();
    let mut g = Gallery::create(&tmp, bundles, &configurations, &meta)?;
    let keys = g.side_keys();
    let indices: Vec<usize> = (0..total).collect();
    for chunk in indices.chunks(CHUNK) {
        let items = chunk
            .par_iter()
            .map(|&i| -> Result<_, EnrolError> {
                let bytes = sample(i)?;
                let data = SensorData::from_bytes(&bytes).map_err(GalleryError::from)?;
                let embs = embed_sides(bundles, &keys, &data, WindowStart::Beginning).map_err(GalleryError::from)?;
                Ok((bytes, embs))
            })
            .collect::<Result<Vec<_>, _>>()?;
        g.insert(&items)?;
        progress(chunk[chunk.len() - 1] + 1, total);
    }
    drop(g);
    std::fs::rename(&tmp, out).map_err(|source| GalleryError::Io { path: out.to_path_buf(), source })?;
    Ok(Gallery::open(out)?)
}
