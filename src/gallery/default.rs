//! Where galleries live: the cache directory (the default gallery's home,
//! built by `enrol::default`), the fingerprint of the loaded models that
//! names it, and an empty gallery created for a path that does not exist
//! yet, ready for enrolment (or a PostgreSQL database without a gallery
//! schema yet). No ROS here; the node and the CLI share it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use sha2::Digest;

use super::location::Location;
use super::{Gallery, GalleryError};
use crate::bundle::BundleSet;

/// The cache directory: `$VAT_CMR_CACHE`, else `$XDG_CACHE_HOME/vat-cmr`,
/// else `~/.cache/vat-cmr`, else `./.vat-cmr-cache`.
pub fn cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("VAT_CMR_CACHE").filter(|d| !d.is_empty()) {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty()) {
        return PathBuf::from(d).join("vat-cmr");
    }
    match std::env::var_os("HOME").filter(|d| !d.is_empty()) {
        Some(h) => PathBuf::from(h).join(".cache/vat-cmr"),
        None => PathBuf::from(".vat-cmr-cache"),
    }
}

/// A short fingerprint of the loaded models (every bundle's name and file hashes).
pub fn models_fingerprint(bundles: &BundleSet) -> String {
    let mut h = sha2::Sha256::new();
    for b in &bundles.bundles {
        h.update(b.name().as_bytes());
        for (f, sha) in b.files_sha256() {
            h.update(f.as_bytes());
            h.update(sha.as_bytes());
        }
    }
    crate::hash::hex(&h.finalize()[..6])
}

/// Opens `path` for these models, or creates an empty gallery there (serving
/// every configuration the models serve) when no file exists yet.
pub fn open_or_create(path: &Path, bundles: &BundleSet) -> Result<(Gallery, bool), GalleryError> {
    if path.exists() {
        return Ok((Gallery::open_for(path, bundles)?, false));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| GalleryError::Io { path: dir.to_path_buf(), source })?;
    }
    Ok((Gallery::create(path, bundles, &bundles.configurations(), &enrolment_meta())?, true))
}

/// The meta of a gallery created empty for enrolment.
fn enrolment_meta() -> BTreeMap<String, String> {
    let mut meta = BTreeMap::new();
    meta.insert("source".to_string(), "enrolment".to_string());
    meta.insert("built_by".to_string(), format!("vat-cmr {}", env!("CARGO_PKG_VERSION")));
    meta
}

/// `open_or_create` for a `gallery` parameter: a path, or a PostgreSQL URL
/// (its schema created when the database has none; the gallery follows the
/// other nodes' changes).
pub fn open_or_create_at(location: &str, bundles: &BundleSet) -> Result<(Gallery, bool), GalleryError> {
    match Location::parse(location)? {
        Location::Sqlite(path) => open_or_create(&path, bundles),
        Location::Postgres(url) => Gallery::open_or_create_shared(&url, bundles, &enrolment_meta()),
    }
}
