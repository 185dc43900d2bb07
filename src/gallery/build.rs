//! `gallery build`: encodes every sample of a dataset split on the
//! retrieval sides of every configuration the bundles serve, into a new
//! gallery file. Written under a temporary name and renamed at the end, so
//! an interrupted build never leaves a file that looks complete.

use std::collections::BTreeMap;
use std::path::Path;

use rayon::prelude::*;

use super::{Gallery, GalleryError};
use crate::bundle::BundleSet;
use crate::preprocess::audio::WindowStart;
use crate::retrieval::pipeline::{embed_sides, SensorData};
use crate::split::DatasetSplit;

/// Samples embedded and stored per transaction.
const CHUNK: usize = 64;

/// Builds `out` from `data_dir`'s `split`; `progress(done, total)` after each chunk.
pub fn build(
    data_dir: &Path,
    split: &str,
    bundles: &BundleSet,
    out: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Gallery, GalleryError> {
    if out.exists() {
        return Err(GalleryError::Exists { path: out.to_path_buf() });
    }
    let ds = DatasetSplit::open(data_dir, split)?;
    let mut tmp_name = out.as_os_str().to_owned();
    tmp_name.push(".partial");
    let tmp = std::path::PathBuf::from(tmp_name);
    let _ = std::fs::remove_file(&tmp);
    let mut meta = BTreeMap::new();
    meta.insert("split".to_string(), split.to_string());
    meta.insert("dataset_manifest_sha256".to_string(), ds.manifest_sha256.clone());
    meta.insert("dataset_dir".to_string(), data_dir.display().to_string());
    meta.insert("built_by".to_string(), format!("vat-cmr {}", env!("CARGO_PKG_VERSION")));
    let configurations = bundles.configurations();
    let mut g = Gallery::create(&tmp, bundles, &configurations, &meta)?;
    let keys = g.side_keys();
    let total = ds.samples.len();
    for (i, chunk) in ds.samples.chunks(CHUNK).enumerate() {
        let items = chunk
            .par_iter()
            .map(|s| -> Result<_, GalleryError> {
                let bytes = s.read()?;
                let data = SensorData::from_bytes(&bytes)?;
                let embs = embed_sides(bundles, &keys, &data, WindowStart::Beginning)?;
                Ok((bytes, embs))
            })
            .collect::<Result<Vec<_>, _>>()?;
        g.insert(&items)?;
        progress((i * CHUNK + chunk.len()).min(total), total);
    }
    drop(g);
    std::fs::rename(&tmp, out).map_err(|source| GalleryError::Io { path: out.to_path_buf(), source })?;
    Gallery::open(out)
}
