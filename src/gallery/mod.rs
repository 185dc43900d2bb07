//! The stored gallery: one row per entry (object id, label, the raw
//! PNG/PNG/WAV samples) and its embedding on every retrieval side the served
//! configurations use, plus the sha256 of the bundle files and of the
//! dataset manifest it was built from, in either store (`Store`): an SQLite
//! file (`sqlite`, the embedded default) or a PostgreSQL database shared by
//! a fleet (`postgres`, with `sync` following the other nodes' changes).
//! Opening it loads every side into an in-memory `EmbeddingMatrix` for
//! exact search; enrolment adds entries and removal deletes them, each in one
//! transaction, and memory follows only after the commit. Entry ids are never
//! reused: the highest id ever given is kept (SQLite: in `meta`; PostgreSQL:
//! a sequence) across removals.

pub mod default;
pub mod location;
pub mod postgres;
pub mod schema;
pub mod sqlite;
pub mod sync;
pub mod tls;

use std::collections::{BTreeMap, BTreeSet, HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::mpsc::Receiver;
use std::sync::Arc;

use crate::bundle::BundleSet;
use crate::preprocess::audio::WindowStart;
use crate::modality::{Configuration, Side};
use crate::pipeline::{embed_sides, PipelineError, SensorData, SideKey};
use crate::search::{EmbeddingMatrix, Neighbour};
use crate::search::SearchError;
use crate::codec::SampleBytes;

#[derive(Debug, thiserror::Error)]
pub enum GalleryError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: {source}", path.display())]
    Sqlite { path: PathBuf, source: rusqlite::Error },
    #[error("{}: not a gallery: {reason}", path.display())]
    NotAGallery { path: PathBuf, reason: String },
    #[error("{}: truncated: the database header says {expected_bytes} bytes, the file has {actual_bytes}", path.display())]
    Truncated { path: PathBuf, expected_bytes: u64, actual_bytes: u64 },
    #[error("{}: corrupt: {reason}", path.display())]
    Corrupt { path: PathBuf, reason: String },
    #[error("{}: schema version {found} is newer than this build reads ({supported}); rebuild the gallery or upgrade vat-cmr", path.display())]
    NewerSchema { path: PathBuf, found: i64, supported: i64 },
    #[error("{}: the gallery was built with other models than those loaded: bundle {bundle}: {reason}; rebuild it with `vat-cmr gallery build`", path.display())]
    ModelMismatch { path: PathBuf, bundle: String, reason: String },
    #[error("{}: the gallery does not serve configuration {configuration}", path.display())]
    Unserved { path: PathBuf, configuration: Configuration },
    #[error("{}: already exists", path.display())]
    Exists { path: PathBuf },
    #[error("{url}: not a PostgreSQL URL: {reason}")]
    BadUrl { url: String, reason: String },
    #[error("{url}: TLS: {reason}")]
    Tls { url: String, reason: String },
    #[error("{url}: cannot connect to the gallery database at {host}: {reason}")]
    Connect { url: String, host: String, reason: String },
    #[error("{url}: {reason}")]
    Postgres { url: String, reason: String },
    #[error("{url}: the database refused the change: {reason}")]
    Refused { url: String, reason: String },
    #[error("object `{object_id}` has {have} entries; {adding} more would pass the cap of {cap} per object (parameter max_entries_per_object); remove some with /gallery/remove first")]
    OverCap { object_id: String, have: usize, adding: usize, cap: u32 },
    #[error("no entry {id} in the gallery")]
    NoEntry { id: i64 },
    #[error("no object `{0}` in the gallery")]
    UnknownObject(String),
    #[error("no gallery entries {ids} (nothing removed)")]
    UnknownEntries { ids: String },
    #[error("gallery entry {id} is of object `{found}`, not `{asked}` (nothing removed)")]
    EntryOfOtherObject { id: u32, found: String, asked: String },
    #[error("nothing to remove: give an object_id, gallery_ids, or both")]
    NothingToRemove,
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error(transparent)]
    Search(#[from] SearchError),
}

/// What one entry is, without its samples.
#[derive(Debug, Clone, PartialEq)]
pub struct EntryMeta {
    pub id: i64,
    pub object_id: String,
    pub label: u32,
    pub sample_index: Option<u32>,
}

/// The entries of one object (`Gallery::objects`).
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectEntries {
    pub object_id: String,
    /// Ascending.
    pub gallery_ids: Vec<u32>,
}

/// At most ten ids, then how many more (a message stays short for any request).
fn id_list(ids: &[u32]) -> String {
    let head: Vec<String> = ids.iter().take(10).map(|i| i.to_string()).collect();
    match ids.len() {
        n if n > 10 => format!("{} and {} more", head.join(", "), n - 10),
        _ => head.join(", "),
    }
}

/// A search result.
#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    pub entry: EntryMeta,
    pub distance: f32,
}

/// A summary of what a gallery holds (`vat-cmr gallery info`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct GalleryInfo {
    /// The file, or the database URL without its password.
    pub path: PathBuf,
    /// `sqlite` or `postgresql`.
    pub store: &'static str,
    pub schema_version: i64,
    pub meta: BTreeMap<String, String>,
    pub bundles: BTreeMap<String, BTreeMap<String, String>>,
    pub sides: Vec<String>,
    pub configurations: Vec<String>,
    pub entries: usize,
    pub objects: usize,
    pub labels: usize,
    pub file_bytes: u64,
}

struct SideData {
    id: i64,
    key: SideKey,
    matrix: EmbeddingMatrix,
}

/// Where the rows live.
enum Store {
    Sqlite(sqlite::SqliteStore),
    Postgres(postgres::PgStore),
}

/// A shared gallery's link to the other nodes: the changes its follower
/// thread read, and the status /diagnostics shows.
struct Follow {
    changes: Receiver<Vec<sync::Change>>,
    shared: Arc<sync::SyncShared>,
    /// Every id removed since loading (ids are never reused, so an
    /// enrolment read before its removal is never applied after it).
    removed: HashSet<i64>,
}

/// What a store reads: every table, the embeddings as matrices in entry order.
pub(crate) struct Raw {
    pub schema_version: i64,
    pub meta: BTreeMap<String, String>,
    pub bundles: Vec<(String, i64, String)>,
    pub entries: Vec<EntryMeta>,
    /// (side id, bundle, side name, embeddings)
    pub sides: Vec<(i64, String, String, EmbeddingMatrix)>,
    pub configurations: Vec<(String, i64)>,
    /// The last change sequence number the rows include (PostgreSQL; 0 for SQLite).
    pub seq: i64,
}

/// What a new gallery is made of before its entries: meta, bundles (name,
/// dim, JSON of file hashes), sides (id, key, dim) and configurations.
#[derive(Debug, Clone, Default)]
pub struct Layout {
    pub meta: BTreeMap<String, String>,
    pub bundles: Vec<(String, usize, String)>,
    pub sides: Vec<(i64, SideKey, usize)>,
    pub configurations: Vec<(Configuration, i64)>,
}

impl Layout {
    /// The layout serving `configurations`, each by its bundle in `bundles`.
    pub fn for_bundles(bundles: &BundleSet, configurations: &[Configuration], meta: &BTreeMap<String, String>) -> Result<Layout, GalleryError> {
        let mut l = Layout { meta: meta.clone(), ..Default::default() };
        for &c in configurations {
            let b = bundles.for_configuration(c).map_err(PipelineError::from)?;
            if !l.bundles.iter().any(|(n, _, _)| n == b.name()) {
                l.bundles.push((b.name().to_string(), b.embedding_dim(), serde_json::to_string(b.files_sha256()).expect("map of strings")));
            }
            let key = SideKey { bundle: b.name().to_string(), side: c.retrieval };
            let id = match l.sides.iter().find(|(_, k, _)| *k == key) {
                Some((id, _, _)) => *id,
                None => {
                    let id = l.sides.len() as i64 + 1;
                    l.sides.push((id, key, b.embedding_dim()));
                    id
                }
            };
            l.configurations.push((c, id));
        }
        Ok(l)
    }
}

/// Fills every side's matrix from (entry id, side id, little-endian f32
/// blob) rows in any order, in one pass over the embeddings: a query per
/// side would read the whole table once per side (its key is entry, side),
/// 12 times for the default bundles. Every entry must get exactly one row
/// per side.
pub(crate) struct SidesFill<'a> {
    entries: &'a [EntryMeta],
    row_of: HashMap<i64, usize>,
    slot_of: HashMap<i64, usize>,
    sides: Vec<SideFill>,
}

struct SideFill {
    id: i64,
    bundle: String,
    side: String,
    dim: usize,
    data: Vec<f32>,
    seen: Vec<bool>,
}

/// A side as a store lists it: id, bundle, side name, dimension.
pub(crate) type SideRow = (i64, String, String, i64);

impl<'a> SidesFill<'a> {
    pub fn new(entries: &'a [EntryMeta], sides: Vec<SideRow>) -> Result<SidesFill<'a>, String> {
        let row_of = entries.iter().enumerate().map(|(i, e)| (e.id, i)).collect();
        let slot_of = sides.iter().enumerate().map(|(i, s)| (s.0, i)).collect();
        let n = entries.len();
        let sides = sides
            .into_iter()
            .map(|(id, bundle, side, dim)| match usize::try_from(dim) {
                Ok(dim) if dim > 0 => Ok(SideFill { id, bundle, side, dim, data: vec![0f32; n * dim], seen: vec![false; n] }),
                _ => Err(format!("side {side}: dimension {dim}")),
            })
            .collect::<Result<_, _>>()?;
        Ok(SidesFill { entries, row_of, slot_of, sides })
    }

    pub fn put(&mut self, entry: i64, side_id: i64, blob: &[u8]) -> Result<(), String> {
        let row = *self.row_of.get(&entry).ok_or_else(|| format!("embedding for missing entry {entry}"))?;
        let slot = *self.slot_of.get(&side_id).ok_or_else(|| format!("entry {entry}: embedding of unknown side {side_id}"))?;
        let s = &mut self.sides[slot];
        if blob.len() != s.dim * 4 {
            return Err(format!("entry {entry} side {}: {} bytes, expected {}", s.side, blob.len(), s.dim * 4));
        }
        for (dst, b) in s.data[row * s.dim..(row + 1) * s.dim].iter_mut().zip(blob.chunks_exact(4)) {
            *dst = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
        s.seen[row] = true;
        Ok(())
    }

    /// The sides in the order given: (id, bundle, side, matrix).
    pub fn finish(self) -> Result<Vec<(i64, String, String, EmbeddingMatrix)>, String> {
        let mut out = Vec::with_capacity(self.sides.len());
        for s in self.sides {
            if let Some(row) = s.seen.iter().position(|seen| !seen) {
                return Err(format!("entry {} has no {} embedding", self.entries[row].id, s.side));
            }
            let matrix = EmbeddingMatrix::from_rows(s.dim, s.data).map_err(|e| format!("side {}: {e}", s.side))?;
            out.push((s.id, s.bundle, s.side, matrix));
        }
        Ok(out)
    }
}

pub struct Gallery {
    path: PathBuf,
    store: Store,
    follow: Option<Follow>,
    schema_version: i64,
    meta: BTreeMap<String, String>,
    bundles: BTreeMap<String, (usize, BTreeMap<String, String>)>,
    entries: Vec<EntryMeta>,
    sides: Vec<SideData>,
    configurations: BTreeMap<Configuration, usize>,
}

impl std::fmt::Debug for Gallery {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Gallery").field("path", &self.path).field("entries", &self.entries.len()).finish()
    }
}

/// The `meta` key holding the highest entry id ever given (so a removed id is
/// never given again to another object).
pub const ID_HIGH_WATER_KEY: &str = "entry_id_high_water";

fn f32_blob(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}
impl Gallery {
    /// A new, empty SQLite gallery for these configurations (each served by
    /// its bundle in `bundles`).
    pub fn create(
        path: &Path,
        bundles: &BundleSet,
        configurations: &[Configuration],
        meta: &BTreeMap<String, String>,
    ) -> Result<Gallery, GalleryError> {
        let layout = Layout::for_bundles(bundles, configurations, meta)?;
        Gallery::from_store(Store::Sqlite(sqlite::SqliteStore::create(path, &layout)?), false)
    }

    /// A new, empty gallery at `location` (a path or a URL) with `layout`;
    /// a database that already holds a gallery is refused.
    pub fn create_at(location: &str, layout: &Layout) -> Result<Gallery, GalleryError> {
        match location::Location::parse(location)? {
            location::Location::Sqlite(path) => Gallery::from_store(Store::Sqlite(sqlite::SqliteStore::create(&path, layout)?), false),
            location::Location::Postgres(url) => match postgres::PgStore::open(&url, Some(layout))? {
                (store, true) => Gallery::from_store(Store::Postgres(store), false),
                (_, false) => Err(GalleryError::Exists { path: url.redacted().into() }),
            },
        }
    }

    /// Opens and loads a gallery file.
    pub fn open(path: &Path) -> Result<Gallery, GalleryError> {
        Gallery::from_store(Store::Sqlite(sqlite::SqliteStore::open(path)?), false)
    }

    /// Opens and loads the gallery at `location`: a file path, or a
    /// PostgreSQL URL (`follow`: keep up with the other nodes' changes).
    pub fn open_at(location: &str, follow: bool) -> Result<Gallery, GalleryError> {
        match location::Location::parse(location)? {
            location::Location::Sqlite(path) => Gallery::open(&path),
            location::Location::Postgres(url) => Gallery::from_store(Store::Postgres(postgres::PgStore::open(&url, None)?.0), follow),
        }
    }

    /// Opens the PostgreSQL gallery at `url` for these models, creating its
    /// schema (serving every configuration they serve) when the database has
    /// none, and follows the other nodes' changes. Returns whether it created it.
    pub fn open_or_create_shared(url: &location::PgUrl, bundles: &BundleSet, meta: &BTreeMap<String, String>) -> Result<(Gallery, bool), GalleryError> {
        let layout = Layout::for_bundles(bundles, &bundles.configurations(), meta)?;
        let (store, created) = postgres::PgStore::open(url, Some(&layout))?;
        let g = Gallery::from_store(Store::Postgres(store), true)?;
        g.check_models(bundles)?;
        Ok((g, created))
    }

    /// Opens a gallery and refuses it unless it was built with exactly the
    /// bundle files loaded now.
    pub fn open_for(path: &Path, bundles: &BundleSet) -> Result<Gallery, GalleryError> {
        let g = Gallery::open(path)?;
        g.check_models(bundles)?;
        Ok(g)
    }

    fn from_store(store: Store, follow: bool) -> Result<Gallery, GalleryError> {
        let (path, raw) = match &store {
            Store::Sqlite(s) => (s.path().to_path_buf(), s.load()?),
            Store::Postgres(s) => (PathBuf::from(s.url().redacted()), s.load()?),
        };
        let follow = match (&store, follow) {
            (Store::Postgres(s), true) => {
                let (tx, rx) = std::sync::mpsc::channel();
                let shared = sync::SyncShared::new(s.url().redacted(), raw.seq);
                sync::spawn(s.url().clone(), raw.seq, tx, shared.clone());
                Some(Follow { changes: rx, shared, removed: HashSet::new() })
            }
            _ => None,
        };
        let mut g = Gallery {
            path,
            store,
            follow,
            schema_version: 0,
            meta: BTreeMap::new(),
            bundles: BTreeMap::new(),
            entries: Vec::new(),
            sides: Vec::new(),
            configurations: BTreeMap::new(),
        };
        g.assemble(raw)?;
        Ok(g)
    }

    fn corrupt(&self, reason: impl Into<String>) -> GalleryError {
        GalleryError::Corrupt { path: self.path.clone(), reason: reason.into() }
    }

    /// Checks what a store read and keeps it: the schema version, bundles,
    /// sides and configurations.
    fn assemble(&mut self, raw: Raw) -> Result<(), GalleryError> {
        if raw.schema_version > schema::SCHEMA_VERSION {
            return Err(GalleryError::NewerSchema { path: self.path.clone(), found: raw.schema_version, supported: schema::SCHEMA_VERSION });
        }
        if raw.schema_version < 1 {
            return Err(self.corrupt(format!("schema version {}", raw.schema_version)));
        }
        self.schema_version = raw.schema_version;
        self.meta = raw.meta;
        for (name, dim, files) in raw.bundles {
            let files: BTreeMap<String, String> = serde_json::from_str(&files).map_err(|e| self.corrupt(format!("bundle {name}: {e}")))?;
            self.bundles.insert(name, (dim as usize, files));
        }
        self.entries = raw.entries;
        for (id, bundle, side, matrix) in raw.sides {
            let side: Side = side.parse().map_err(|e| self.corrupt(format!("side {side:?}: {e}")))?;
            self.sides.push(SideData { id, key: SideKey { bundle, side }, matrix });
        }
        for (name, side_id) in raw.configurations {
            let c: Configuration = name.parse().map_err(|e| self.corrupt(format!("configuration {name:?}: {e}")))?;
            let ix = self.sides.iter().position(|s| s.id == side_id).ok_or_else(|| self.corrupt(format!("{name} names missing side {side_id}")))?;
            self.configurations.insert(c, ix);
        }
        Ok(())
    }

    /// This gallery's layout (for a copy in another store), its id
    /// high-water mark in `meta`.
    pub fn layout(&self) -> Layout {
        let mut meta = self.meta.clone();
        meta.insert(ID_HIGH_WATER_KEY.to_string(), self.id_high_water().to_string());
        Layout {
            meta,
            bundles: self.bundles.iter().map(|(n, (d, f))| (n.clone(), *d, serde_json::to_string(f).expect("map of strings"))).collect(),
            sides: self.sides.iter().map(|s| (s.id, s.key.clone(), s.matrix.dim())).collect(),
            configurations: self.configurations.iter().map(|(c, &ix)| (*c, self.sides[ix].id)).collect(),
        }
    }

    /// The embeddings of entry row `row`, one per side in `side_keys()` order.
    pub fn embeddings_of(&self, row: usize) -> Vec<Vec<f32>> {
        self.sides.iter().map(|s| s.matrix.row(row).to_vec()).collect()
    }

    /// Copies `entries` (rows of `from`, with their stored samples) under
    /// their own ids, in one transaction.
    pub fn copy_entries(&mut self, from: &Gallery, rows: std::ops::Range<usize>) -> Result<usize, GalleryError> {
        let mut items = Vec::with_capacity(rows.len());
        let mut ids = Vec::with_capacity(rows.len());
        for row in rows {
            let e = &from.entries[row];
            items.push((from.sample(e.id)?, from.embeddings_of(row)));
            ids.push(e.id);
        }
        self.insert_as(&items, Some(&ids), 0)?;
        Ok(ids.len())
    }

    /// The store's name: `sqlite` or `postgresql`.
    pub fn store_kind(&self) -> &'static str {
        match self.store {
            Store::Sqlite(_) => "sqlite",
            Store::Postgres(_) => "postgresql",
        }
    }

    /// How a shared gallery keeps up with the other nodes (None: not shared).
    pub fn sync_status(&self) -> Option<sync::SyncStatus> {
        self.follow.as_ref().map(|f| f.shared.status())
    }

    /// Applies the other nodes' changes read so far (a no-op for a gallery
    /// that is not shared). Callers holding the gallery call it first.
    pub fn sync(&mut self) {
        let Some(f) = self.follow.as_mut() else { return };
        let batches: Vec<Vec<sync::Change>> = f.changes.try_iter().collect();
        for batch in batches {
            self.apply(batch);
        }
    }

    fn apply(&mut self, batch: Vec<sync::Change>) {
        let mut present: HashSet<i64> = self.entries.iter().map(|e| e.id).collect();
        let mut gone: HashSet<i64> = HashSet::new();
        let side_ids: Vec<i64> = self.sides.iter().map(|s| s.id).collect();
        let mut applied = Vec::new();
        for ch in batch {
            let f = self.follow.as_mut().expect("only a shared gallery syncs");
            if ch.removal {
                if present.remove(&ch.entry_id) {
                    gone.insert(ch.entry_id);
                    applied.push(ch.age_s * 1e3 + ch.read_at.elapsed().as_secs_f64() * 1e3);
                }
                f.removed.insert(ch.entry_id);
                continue;
            }
            let Some((meta, embs)) = ch.added else { continue };
            if present.contains(&meta.id) || f.removed.contains(&meta.id) {
                continue;
            }
            let Some(rows) = side_ids.iter().map(|id| embs.get(id)).collect::<Option<Vec<_>>>() else {
                log::warn!("gallery {}: entry {} lacks a side's embedding; skipped", self.path.display(), meta.id);
                continue;
            };
            if rows.iter().zip(&self.sides).any(|(r, s)| r.len() != s.matrix.dim()) {
                log::warn!("gallery {}: entry {} has an embedding of the wrong size; skipped", self.path.display(), meta.id);
                continue;
            }
            for (r, side) in rows.into_iter().zip(self.sides.iter_mut()) {
                side.matrix.push(r).expect("dimension checked");
            }
            present.insert(meta.id);
            self.entries.push(meta);
            applied.push(ch.age_s * 1e3 + ch.read_at.elapsed().as_secs_f64() * 1e3);
        }
        if !gone.is_empty() {
            self.forget(&gone);
        }
        if let Some(f) = &self.follow {
            applied.into_iter().for_each(|ms| f.shared.propagated(ms));
        }
    }

    /// Drops entries from memory (after their removal committed).
    fn forget(&mut self, ids: &HashSet<i64>) {
        let keep: Vec<bool> = self.entries.iter().map(|e| !ids.contains(&e.id)).collect();
        for side in &mut self.sides {
            side.matrix.retain_rows(|i| keep[i]);
        }
        self.entries.retain(|e| !ids.contains(&e.id));
    }

    /// Refuses the gallery unless every bundle it was built with is loaded
    /// with the same file hashes and still serves its configurations.
    pub fn check_models(&self, bundles: &BundleSet) -> Result<(), GalleryError> {
        let mismatch = |bundle: &str, reason: String| GalleryError::ModelMismatch { path: self.path.clone(), bundle: bundle.to_string(), reason };
        for (name, (_, files)) in &self.bundles {
            let b = bundles.get(name).ok_or_else(|| mismatch(name, "not among the loaded bundles".into()))?;
            if b.files_sha256() != files {
                let differing: Vec<&str> = files
                    .iter()
                    .filter(|(f, h)| b.files_sha256().get(*f) != Some(*h))
                    .map(|(f, _)| f.as_str())
                    .chain(b.files_sha256().keys().filter(|f| !files.contains_key(*f)).map(|f| f.as_str()))
                    .collect();
                return Err(mismatch(name, format!("files differ: {}", differing.join(", "))));
            }
        }
        for (&c, &ix) in &self.configurations {
            let side = &self.sides[ix].key;
            match bundles.for_configuration(c) {
                Ok(b) if b.name() == side.bundle => {}
                Ok(b) => return Err(mismatch(&side.bundle, format!("{c} is now served by bundle {}", b.name()))),
                Err(_) => return Err(mismatch(&side.bundle, format!("no loaded bundle serves {c}"))),
            }
        }
        Ok(())
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn entries(&self) -> &[EntryMeta] {
        &self.entries
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    pub fn configurations(&self) -> Vec<Configuration> {
        self.configurations.keys().copied().collect()
    }

    pub fn meta(&self) -> &BTreeMap<String, String> {
        &self.meta
    }

    /// The retrieval-side embeddings a configuration searches.
    pub fn side(&self, c: Configuration) -> Result<&EmbeddingMatrix, GalleryError> {
        self.configurations
            .get(&c)
            .map(|&ix| &self.sides[ix].matrix)
            .ok_or(GalleryError::Unserved { path: self.path.clone(), configuration: c })
    }

    /// The embeddings of one side, if the gallery holds it.
    pub fn side_matrix(&self, key: &SideKey) -> Option<&EmbeddingMatrix> {
        self.sides.iter().find(|s| s.key == *key).map(|s| &s.matrix)
    }

    /// The `k` nearest entries to a query embedding.
    pub fn search(&self, c: Configuration, query: &[f32], k: usize) -> Result<Vec<Hit>, GalleryError> {
        let hits = self.side(c)?.search(query, k)?;
        Ok(self.hits(hits))
    }

    pub fn hits(&self, ns: Vec<Neighbour>) -> Vec<Hit> {
        ns.into_iter().map(|n| Hit { entry: self.entries[n.index].clone(), distance: n.distance }).collect()
    }

    /// The stored samples of one entry (to send back with a result).
    pub fn sample(&self, id: i64) -> Result<SampleBytes, GalleryError> {
        let s = match &self.store {
            Store::Sqlite(s) => s.sample(id)?,
            Store::Postgres(s) => s.sample(id)?,
        };
        s.ok_or(GalleryError::NoEntry { id })
    }

    /// The sides to embed for each new entry.
    pub fn side_keys(&self) -> Vec<SideKey> {
        self.sides.iter().map(|s| s.key.clone()).collect()
    }

    /// Adds already-embedded entries (embeddings in `side_keys()` order) in
    /// one transaction: all of them are stored, or none.
    pub fn insert(&mut self, items: &[(SampleBytes, Vec<Vec<f32>>)]) -> Result<Vec<i64>, GalleryError> {
        self.insert_capped(items, 0)
    }

    /// `insert`, refused (`GalleryError::OverCap`) when an object would hold
    /// more than `cap` entries (0 = no cap). On PostgreSQL the count is the
    /// database's, taken under a lock on the object inside the transaction,
    /// so nodes enrolling one object at once cannot pass it together (and an
    /// object another node enrolled keeps its label); on SQLite, which one
    /// node writes, it is the gallery's own.
    pub fn insert_capped(&mut self, items: &[(SampleBytes, Vec<Vec<f32>>)], cap: u32) -> Result<Vec<i64>, GalleryError> {
        self.sync();
        if cap > 0 && matches!(self.store, Store::Sqlite(_)) {
            let mut adding: BTreeMap<&str, usize> = BTreeMap::new();
            for (s, _) in items {
                *adding.entry(s.object_id.as_str()).or_default() += 1;
            }
            for (object_id, n) in adding {
                let have = self.entries.iter().filter(|e| e.object_id == object_id).count();
                if have + n > cap as usize {
                    return Err(GalleryError::OverCap { object_id: object_id.to_string(), have, adding: n, cap });
                }
            }
        }
        self.insert_as(items, None, cap)
    }

    /// `insert` under the ids `given` (a copy), or new ones.
    fn insert_as(&mut self, items: &[(SampleBytes, Vec<Vec<f32>>)], given: Option<&[i64]>, cap: u32) -> Result<Vec<i64>, GalleryError> {
        for (_, embs) in items {
            if embs.len() != self.sides.len() {
                return Err(self.corrupt(format!("{} embeddings given for {} sides", embs.len(), self.sides.len())));
            }
            for (e, s) in embs.iter().zip(&self.sides) {
                if e.len() != s.matrix.dim() || e.iter().any(|v| !v.is_finite()) {
                    return Err(GalleryError::Search(SearchError::Dimension { expected: s.matrix.dim(), got: e.len() }));
                }
            }
        }
        let ids: Vec<i64> = match given {
            Some(ids) => ids.to_vec(),
            None => (self.id_high_water() + 1..).take(items.len()).collect(),
        };
        let side_ids: Vec<i64> = self.sides.iter().map(|s| s.id).collect();
        let stored: Vec<(i64, u32)> = match &mut self.store {
            Store::Sqlite(s) => s.insert(items, &ids, &side_ids).map(|_| ids.iter().zip(items).map(|(&id, (s, _))| (id, s.label)).collect())?,
            Store::Postgres(s) => s.insert(items, given, &side_ids, cap)?,
        };
        // only after the commit: memory mirrors what is durable
        for ((s, embs), &(id, label)) in items.iter().zip(&stored) {
            for (e, side) in embs.iter().zip(self.sides.iter_mut()) {
                side.matrix.push(e)?;
            }
            self.entries.push(EntryMeta { id, object_id: s.object_id.clone(), label, sample_index: s.index });
        }
        Ok(stored.into_iter().map(|(id, _)| id).collect())
    }

    /// The highest entry id ever given: the largest present, or a larger one
    /// that was removed.
    fn id_high_water(&self) -> i64 {
        let present = self.entries.iter().map(|e| e.id).max().unwrap_or(0);
        let removed = self.meta.get(ID_HIGH_WATER_KEY).and_then(|v| v.parse().ok()).unwrap_or(0);
        present.max(removed)
    }

    /// Removes the entries `ids` (duplicates ignored) in one transaction: an
    /// id that is not in the gallery removes nothing and is an error. The
    /// in-memory entries and matrices change only after the commit, so a
    /// caller holding the gallery sees all of the removal or none of it.
    pub fn remove(&mut self, ids: &[i64]) -> Result<usize, GalleryError> {
        let ids: BTreeSet<i64> = ids.iter().copied().collect();
        let present: BTreeSet<i64> = self.entries.iter().map(|e| e.id).collect();
        if let Some(&id) = ids.iter().find(|id| !present.contains(id)) {
            return Err(GalleryError::NoEntry { id });
        }
        if ids.is_empty() {
            return Ok(0);
        }
        let high = self.id_high_water().to_string();
        match &mut self.store {
            Store::Sqlite(s) => s.remove(&ids, &high)?,
            Store::Postgres(s) => s.remove(&ids)?,
        }
        if let Some(f) = self.follow.as_mut() {
            f.removed.extend(ids.iter().copied());
        }
        // only after the commit: memory mirrors what is durable
        let keep: Vec<bool> = self.entries.iter().map(|e| !ids.contains(&e.id)).collect();
        for side in &mut self.sides {
            side.matrix.retain_rows(|i| keep[i]);
        }
        self.entries.retain(|e| !ids.contains(&e.id));
        self.meta.insert(ID_HIGH_WATER_KEY.to_string(), high);
        Ok(ids.len())
    }

    /// The entries of `object_id` (`""` = every object), objects in id order;
    /// an object that is not there is an error.
    pub fn objects(&self, object_id: &str) -> Result<Vec<ObjectEntries>, GalleryError> {
        let mut by_object: BTreeMap<&str, Vec<u32>> = BTreeMap::new();
        for e in self.entries.iter().filter(|e| object_id.is_empty() || e.object_id == object_id) {
            by_object.entry(&e.object_id).or_default().push(e.id as u32);
        }
        if !object_id.is_empty() && by_object.is_empty() {
            return Err(GalleryError::UnknownObject(object_id.to_string()));
        }
        Ok(by_object
            .into_iter()
            .map(|(o, mut ids)| {
                ids.sort_unstable();
                ObjectEntries { object_id: o.to_string(), gallery_ids: ids }
            })
            .collect())
    }

    /// Removes `gallery_ids`, or every entry of `object_id`, or (both given)
    /// those ids once each is checked to be an entry of that object. All or
    /// nothing: an unknown object or id removes nothing and is an error.
    pub fn remove_selected(&mut self, object_id: &str, gallery_ids: &[u32]) -> Result<usize, GalleryError> {
        if object_id.is_empty() && gallery_ids.is_empty() {
            return Err(GalleryError::NothingToRemove);
        }
        let ids: Vec<i64> = if gallery_ids.is_empty() {
            let ids: Vec<i64> = self.entries.iter().filter(|e| e.object_id == object_id).map(|e| e.id).collect();
            if ids.is_empty() {
                return Err(GalleryError::UnknownObject(object_id.to_string()));
            }
            ids
        } else {
            let of_id: BTreeMap<i64, &str> = self.entries.iter().map(|e| (e.id, e.object_id.as_str())).collect();
            let mut unknown: Vec<u32> = gallery_ids.iter().copied().filter(|&id| !of_id.contains_key(&(id as i64))).collect();
            unknown.sort_unstable();
            unknown.dedup();
            if !unknown.is_empty() {
                return Err(GalleryError::UnknownEntries { ids: id_list(&unknown) });
            }
            if !object_id.is_empty() {
                if let Some(&id) = gallery_ids.iter().find(|&&id| of_id[&(id as i64)] != object_id) {
                    return Err(GalleryError::EntryOfOtherObject { id, found: of_id[&(id as i64)].to_string(), asked: object_id.to_string() });
                }
            }
            gallery_ids.iter().map(|&id| id as i64).collect()
        };
        self.remove(&ids)
    }

    /// Enrols one sample: embeds it on every side with `bundles` (which must
    /// be the gallery's models) and stores it in one transaction.
    pub fn enrol(&mut self, bundles: &BundleSet, sample: SampleBytes, start: WindowStart) -> Result<i64, GalleryError> {
        self.check_models(bundles)?;
        let data = SensorData::from_bytes(&sample)?;
        let embs = embed_sides(bundles, &self.side_keys(), &data, start)?;
        Ok(self.insert(&[(sample, embs)])?[0])
    }

    pub fn info(&self) -> GalleryInfo {
        let objects: std::collections::BTreeSet<&str> = self.entries.iter().map(|e| e.object_id.as_str()).collect();
        let labels: std::collections::BTreeSet<u32> = self.entries.iter().map(|e| e.label).collect();
        GalleryInfo {
            path: self.path.clone(),
            store: self.store_kind(),
            schema_version: self.schema_version,
            meta: self.meta.clone(),
            bundles: self.bundles.iter().map(|(k, (_, f))| (k.clone(), f.clone())).collect(),
            sides: self.sides.iter().map(|s| format!("{} ({} x {})", s.key, s.matrix.len(), s.matrix.dim())).collect(),
            configurations: self.configurations.keys().map(|c| c.name()).collect(),
            entries: self.entries.len(),
            objects: objects.len(),
            labels: labels.len(),
            file_bytes: match &self.store {
                Store::Sqlite(s) => s.bytes(),
                Store::Postgres(s) => s.bytes(),
            },
        }
    }
}


#[cfg(test)]
mod tests {
    use super::*;

    fn entry(id: i64) -> EntryMeta {
        EntryMeta { id, object_id: format!("o{id}"), label: 0, sample_index: None }
    }

    fn blob(v: &[f32]) -> Vec<u8> {
        v.iter().flat_map(|x| x.to_le_bytes()).collect()
    }

    #[test]
    fn every_side_fills_in_one_pass_from_rows_in_any_order() {
        let entries = [entry(10), entry(3)];
        let sides = vec![(1, "b".into(), "vision".into(), 2), (7, "b".into(), "touch".into(), 1)];
        let mut f = SidesFill::new(&entries, sides.clone()).unwrap();
        for (e, s, v) in [(3, 7, vec![4.0]), (10, 1, vec![1.0, 2.0]), (10, 7, vec![3.0]), (3, 1, vec![5.0, 6.0])] {
            f.put(e, s, &blob(&v)).unwrap();
        }
        let out = f.finish().unwrap();
        assert_eq!(out.iter().map(|s| (s.0, s.2.as_str())).collect::<Vec<_>>(), [(1, "vision"), (7, "touch")]);
        // rows follow the entries' order, not the rows'
        assert_eq!((out[0].3.row(0), out[0].3.row(1)), (&[1.0, 2.0][..], &[5.0, 6.0][..]));
        assert_eq!((out[1].3.row(0), out[1].3.row(1)), (&[3.0][..], &[4.0][..]));
        // what is wrong is named
        let mut f = SidesFill::new(&entries, sides.clone()).unwrap();
        assert!(f.put(99, 1, &blob(&[0.0, 0.0])).unwrap_err().contains("missing entry 99"));
        assert!(f.put(3, 5, &blob(&[0.0])).unwrap_err().contains("unknown side 5"));
        assert!(f.put(3, 1, &blob(&[0.0])).unwrap_err().contains("4 bytes, expected 8"));
        f.put(3, 1, &blob(&[0.0, 0.0])).unwrap();
        assert!(f.finish().unwrap_err().contains("entry 10 has no vision embedding"));
        assert!(SidesFill::new(&entries, vec![(1, "b".into(), "vision".into(), 0)]).err().unwrap().contains("dimension 0"));
    }
}
