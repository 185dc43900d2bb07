//! The default gallery the node serves when the user names none, drawn from
//! the world its models know: for bundles that name a world (the default
//! open-world models), `SHOWCASE_OBJECTS` objects of that world from
//! `SHOWCASE_OBJECT_SEED`, which no protocol split uses; for the others (the
//! paper's bundles), the paper's 20 objects. Encoded with the loaded models
//! on first use and cached under `gallery::default::cache_dir`, one file per
//! model set, generator version and catalogue.

use std::path::PathBuf;

use super::build::{synthetic, SyntheticSpec};
use super::EnrolError;
use crate::bundle::BundleSet;
use crate::dataset::world::{World, SHOWCASE_OBJECT_SEED};
use crate::gallery::default::{cache_dir, models_fingerprint};
use crate::gallery::{Gallery, GalleryError};

/// The default gallery's file for these models: one per model set and
/// generator version, so new models never meet a gallery encoded by old ones
/// and a new generator's samples never meet a gallery rendered by an old one.
pub fn default_path(bundles: &BundleSet) -> PathBuf {
    let catalogue = match bundles.world() {
        Some(w) => format!("-{w}{SHOWCASE_OBJECT_SEED}"),
        None => String::new(),
    };
    let name = format!("default-{}-gen{}{catalogue}.db", models_fingerprint(bundles), crate::dataset::GENERATOR_VERSION);
    cache_dir().join("galleries").join(name)
}

/// Objects in the default gallery of bundles that name a world (5 samples each).
pub const SHOWCASE_OBJECTS: usize = 20;

/// What the default gallery of `bundles` renders.
pub fn default_spec(bundles: &BundleSet) -> Result<SyntheticSpec, EnrolError> {
    match bundles.world() {
        None => Ok(SyntheticSpec::default()),
        Some(name) => {
            let w = World::by_name(name).ok_or_else(|| EnrolError::World(format!("the bundles name world `{name}`, which this generator does not know")))?;
            SyntheticSpec::of_world(&w, SHOWCASE_OBJECT_SEED, SHOWCASE_OBJECTS)
        }
    }
}

/// Opens the default gallery, building it from the generator first when it
/// is missing (`progress(done, total)` while it builds).
pub fn open_default(bundles: &BundleSet, progress: &(dyn Fn(usize, usize) + Sync)) -> Result<Gallery, EnrolError> {
    let path = default_path(bundles);
    if !path.exists() {
        let dir = path.parent().expect("a file under the cache directory");
        std::fs::create_dir_all(dir).map_err(|source| GalleryError::Io { path: dir.to_path_buf(), source })?;
        match synthetic(&default_spec(bundles)?, bundles, &path, progress) {
            // another process built it meanwhile
            Err(EnrolError::Gallery(GalleryError::Exists { .. })) => {}
            other => drop(other?),
        }
    }
    Ok(Gallery::open_for(&path, bundles)?)
}
