//! The default gallery the node serves when the user names none: the
//! generator's catalogue, encoded with the loaded models on first use and
//! cached under `gallery::default::cache_dir`, one file per model set and
//! generator version.

use std::path::PathBuf;

use super::build::{synthetic, SyntheticSpec};
use super::EnrolError;
use crate::bundle::BundleSet;
use crate::gallery::default::{cache_dir, models_fingerprint};
use crate::gallery::{Gallery, GalleryError};

/// The default gallery's file for these models: one per model set and
/// generator version, so new models never meet a gallery encoded by old ones
/// and a new generator's samples never meet a gallery rendered by an old one.
pub fn default_path(bundles: &BundleSet) -> PathBuf {
    let name = format!("default-{}-gen{}.db", models_fingerprint(bundles), crate::dataset::GENERATOR_VERSION);
    cache_dir().join("galleries").join(name)
}

/// Opens the default gallery, building it from the generator first when it
/// is missing (`progress(done, total)` while it builds).
pub fn open_default(bundles: &BundleSet, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<Gallery, EnrolError> {
    let path = default_path(bundles);
    if !path.exists() {
        let dir = path.parent().expect("a file under the cache directory");
        std::fs::create_dir_all(dir).map_err(|source| GalleryError::Io { path: dir.to_path_buf(), source })?;
        match synthetic(&SyntheticSpec::default(), bundles, &path, progress) {
            // another process built it meanwhile
            Err(EnrolError::Gallery(GalleryError::Exists { .. })) => {}
            other => drop(other?),
        }
    }
    Ok(Gallery::open_for(&path, bundles)?)
}
