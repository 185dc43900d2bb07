//! The stored gallery: an SQLite file (schema in `schema`) with one row per
//! entry (object id, label, the raw PNG/PNG/WAV samples) and its embedding
//! on every retrieval side the served configurations use, plus the sha256
//! of the bundle files and of the dataset manifest it was built from.
//! Opening it loads every side into an in-memory `EmbeddingMatrix` for
//! exact search; enrolment adds entries and removal deletes them, each in one
//! transaction, and memory follows only after the commit. Entry ids are never
//! reused: the highest id ever given is kept in `meta` across removals.

pub mod default;
pub mod schema;

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use rusqlite::{params, Connection, OpenFlags, OptionalExtension};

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

/// A summary of what a gallery file holds (`vat-cmr gallery info`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct GalleryInfo {
    pub path: PathBuf,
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

pub struct Gallery {
    path: PathBuf,
    conn: Connection,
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

/// Checks the SQLite header against the file size: a file cut short (a
/// copy that stopped, a full disk) is reported as truncated rather than
/// failing later on a page read.
fn check_header(path: &Path) -> Result<(), GalleryError> {
    let io = |source| GalleryError::Io { path: path.to_path_buf(), source };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let actual = f.metadata().map_err(io)?.len();
    let mut h = [0u8; 100];
    if actual < 100 {
        return Err(GalleryError::NotAGallery { path: path.to_path_buf(), reason: format!("only {actual} bytes") });
    }
    f.read_exact(&mut h).map_err(io)?;
    if &h[..16] != b"SQLite format 3\0" {
        return Err(GalleryError::NotAGallery { path: path.to_path_buf(), reason: "not an SQLite database".into() });
    }
    let raw_page = u16::from_be_bytes([h[16], h[17]]) as u64;
    let page_size = if raw_page == 1 { 65536 } else { raw_page };
    let pages = u32::from_be_bytes([h[28], h[29], h[30], h[31]]) as u64;
    // the in-header size is valid only when these two counters agree
    let valid = h[24..28] == h[92..96];
    if valid && pages * page_size > actual {
        return Err(GalleryError::Truncated { path: path.to_path_buf(), expected_bytes: pages * page_size, actual_bytes: actual });
    }
    Ok(())
}

impl Gallery {
    fn sql(&self) -> impl Fn(rusqlite::Error) -> GalleryError + '_ {
        move |source| sql_err(&self.path, source)
    }

    /// A new, empty gallery for these configurations (each served by its
    /// bundle in `bundles`).
    pub fn create(
        path: &Path,
        bundles: &BundleSet,
        configurations: &[Configuration],
        meta: &BTreeMap<String, String>,
    ) -> Result<Gallery, GalleryError> {
        if path.exists() {
            return Err(GalleryError::Exists { path: path.to_path_buf() });
        }
        let mut conn = Connection::open(path).map_err(|e| sql_err(path, e))?;
        let sql = |e| sql_err(path, e);
        let tx = conn.transaction().map_err(sql)?;
        tx.execute_batch(schema::CREATE).map_err(sql)?;
        tx.execute("INSERT INTO schema_version (version) VALUES (?1)", [schema::SCHEMA_VERSION]).map_err(sql)?;
        for (k, v) in meta {
            tx.execute("INSERT INTO meta (key, value) VALUES (?1, ?2)", [k, v]).map_err(sql)?;
        }
        let mut side_ids: BTreeMap<SideKey, i64> = BTreeMap::new();
        for &c in configurations {
            let b = bundles.for_configuration(c).map_err(PipelineError::from)?;
            tx.execute(
                "INSERT OR IGNORE INTO bundles (name, embedding_dim, files_sha256) VALUES (?1, ?2, ?3)",
                params![b.name(), b.embedding_dim() as i64, serde_json::to_string(b.files_sha256()).expect("map of strings")],
            )
            .map_err(sql)?;
            let key = SideKey { bundle: b.name().to_string(), side: c.retrieval };
            let id = match side_ids.get(&key) {
                Some(&id) => id,
                None => {
                    tx.execute(
                        "INSERT INTO sides (bundle, side, dim) VALUES (?1, ?2, ?3)",
                        params![key.bundle, key.side.to_string(), b.embedding_dim() as i64],
                    )
                    .map_err(sql)?;
                    let id = tx.last_insert_rowid();
                    side_ids.insert(key, id);
                    id
                }
            };
            tx.execute("INSERT INTO configurations (name, side_id) VALUES (?1, ?2)", params![c.name(), id]).map_err(sql)?;
        }
        tx.commit().map_err(sql)?;
        drop(conn);
        Gallery::open(path)
    }

    /// Opens and loads a gallery file.
    pub fn open(path: &Path) -> Result<Gallery, GalleryError> {
        check_header(path)?;
        let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX)
            .map_err(|e| sql_err(path, e))?;
        let mut g = Gallery {
            path: path.to_path_buf(),
            conn,
            schema_version: 0,
            meta: BTreeMap::new(),
            bundles: BTreeMap::new(),
            entries: Vec::new(),
            sides: Vec::new(),
            configurations: BTreeMap::new(),
        };
        g.load()?;
        Ok(g)
    }

    /// Opens a gallery and refuses it unless it was built with exactly the
    /// bundle files loaded now.
    pub fn open_for(path: &Path, bundles: &BundleSet) -> Result<Gallery, GalleryError> {
        let g = Gallery::open(path)?;
        g.check_models(bundles)?;
        Ok(g)
    }

    fn corrupt(&self, reason: impl Into<String>) -> GalleryError {
        GalleryError::Corrupt { path: self.path.clone(), reason: reason.into() }
    }

    /// Reads the whole gallery: schema version, meta, bundles, entries, the
    /// embedding matrix of each side, and the configurations.
    fn load(&mut self) -> Result<(), GalleryError> {
        self.schema_version = self.read_schema_version()?;
        let sql = self.sql();
        self.meta = self
            .conn
            .prepare("SELECT key, value FROM meta")
            .and_then(|mut s| s.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?.collect())
            .map_err(sql)?;
        self.load_bundles()?;
        self.load_entries()?;
        self.load_sides()?;
        self.load_configurations()
    }

    fn read_schema_version(&self) -> Result<i64, GalleryError> {
        let has_version: Option<String> = self
            .conn
            .query_row("SELECT name FROM sqlite_master WHERE type = 'table' AND name = 'schema_version'", [], |r| r.get(0))
            .optional()
            .map_err(self.sql())?;
        if has_version.is_none() {
            return Err(GalleryError::NotAGallery { path: self.path.clone(), reason: "no schema_version table".into() });
        }
        let version: i64 = self
            .conn
            .query_row("SELECT version FROM schema_version", [], |r| r.get(0))
            .map_err(self.sql())?;
        if version > schema::SCHEMA_VERSION {
            return Err(GalleryError::NewerSchema { path: self.path.clone(), found: version, supported: schema::SCHEMA_VERSION });
        }
        if version < 1 {
            return Err(self.corrupt(format!("schema version {version}")));
        }
        Ok(version)
    }

    fn load_bundles(&mut self) -> Result<(), GalleryError> {
        let rows: Vec<(String, i64, String)> = self
            .conn
            .prepare("SELECT name, embedding_dim, files_sha256 FROM bundles")
            .and_then(|mut s| s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?.collect())
            .map_err(self.sql())?;
        for (name, dim, files) in rows {
            let files: BTreeMap<String, String> = serde_json::from_str(&files).map_err(|e| self.corrupt(format!("bundle {name}: {e}")))?;
            self.bundles.insert(name, (dim as usize, files));
        }
        Ok(())
    }

    fn load_entries(&mut self) -> Result<(), GalleryError> {
        self.entries = self
            .conn
            .prepare("SELECT id, object_id, label, sample_index FROM entries ORDER BY id")
            .and_then(|mut s| {
                s.query_map([], |r| {
                    Ok(EntryMeta {
                        id: r.get(0)?,
                        object_id: r.get(1)?,
                        label: r.get::<_, i64>(2)? as u32,
                        sample_index: r.get::<_, Option<i64>>(3)?.map(|v| v as u32),
                    })
                })?
                .collect()
            })
            .map_err(self.sql())?;
        Ok(())
    }

    fn load_sides(&mut self) -> Result<(), GalleryError> {
        let sides: Vec<(i64, String, String, i64)> = self
            .conn
            .prepare("SELECT id, bundle, side, dim FROM sides ORDER BY id")
            .and_then(|mut s| s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?.collect())
            .map_err(self.sql())?;
        for (id, bundle, side, dim) in sides {
            let side: Side = side.parse().map_err(|e| self.corrupt(format!("side {side:?}: {e}")))?;
            let matrix = self.read_side_matrix(id, side, dim as usize)?;
            self.sides.push(SideData { id, key: SideKey { bundle, side }, matrix });
        }
        Ok(())
    }

    /// The embeddings of side `id`, one row per entry in entry order; every entry must have one.
    fn read_side_matrix(&self, id: i64, side: Side, dim: usize) -> Result<EmbeddingMatrix, GalleryError> {
        let sql = self.sql();
        let row_of: BTreeMap<i64, usize> = self.entries.iter().enumerate().map(|(i, e)| (e.id, i)).collect();
        let n = self.entries.len();
        let mut data = vec![0f32; n * dim];
        let mut seen = vec![false; n];
        let mut stmt = self.conn.prepare("SELECT entry_id, vector FROM embeddings WHERE side_id = ?1").map_err(&sql)?;
        let mut rows = stmt.query([id]).map_err(&sql)?;
        while let Some(r) = rows.next().map_err(&sql)? {
            let entry: i64 = r.get(0).map_err(&sql)?;
            let blob = r.get_ref(1).map_err(&sql)?.as_blob().map_err(|e| sql(e.into()))?;
            let row = *row_of.get(&entry).ok_or_else(|| self.corrupt(format!("embedding for missing entry {entry}")))?;
            if blob.len() != dim * 4 {
                return Err(self.corrupt(format!("entry {entry} side {side}: {} bytes, expected {}", blob.len(), dim * 4)));
            }
            for (dst, b) in data[row * dim..(row + 1) * dim].iter_mut().zip(blob.chunks_exact(4)) {
                *dst = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
            seen[row] = true;
        }
        if let Some(row) = seen.iter().position(|s| !s) {
            return Err(self.corrupt(format!("entry {} has no {side} embedding", self.entries[row].id)));
        }
        EmbeddingMatrix::from_rows(dim, data).map_err(|e| self.corrupt(format!("side {side}: {e}")))
    }

    fn load_configurations(&mut self) -> Result<(), GalleryError> {
        let configs: Vec<(String, i64)> = self
            .conn
            .prepare("SELECT name, side_id FROM configurations")
            .and_then(|mut s| s.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?.collect())
            .map_err(self.sql())?;
        for (name, side_id) in configs {
            let c: Configuration = name.parse().map_err(|e| self.corrupt(format!("configuration {name:?}: {e}")))?;
            let ix = self
                .sides
                .iter()
                .position(|s| s.id == side_id)
                .ok_or_else(|| self.corrupt(format!("{name} names missing side {side_id}")))?;
            self.configurations.insert(c, ix);
        }
        Ok(())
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
        self.conn
            .query_row(
                "SELECT object_id, label, sample_index, vision_png, touch_png, audio_wav FROM entries WHERE id = ?1",
                [id],
                |r| {
                    Ok(SampleBytes {
                        object_id: r.get(0)?,
                        label: r.get::<_, i64>(1)? as u32,
                        index: r.get::<_, Option<i64>>(2)?.map(|v| v as u32),
                        vision_png: r.get(3)?,
                        touch_png: r.get(4)?,
                        audio_wav: r.get(5)?,
                    })
                },
            )
            .optional()
            .map_err(self.sql())?
            .ok_or(GalleryError::NoEntry { id })
    }

    /// The sides to embed for each new entry.
    pub fn side_keys(&self) -> Vec<SideKey> {
        self.sides.iter().map(|s| s.key.clone()).collect()
    }

    /// Adds already-embedded entries (embeddings in `side_keys()` order) in
    /// one transaction: all of them are stored, or none.
    pub fn insert(&mut self, items: &[(SampleBytes, Vec<Vec<f32>>)]) -> Result<Vec<i64>, GalleryError> {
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
        let path = self.path.clone();
        let sql = |e| sql_err(&path, e);
        let mut next_id = self.id_high_water() + 1;
        let tx = self.conn.transaction().map_err(sql)?;
        let mut ids = Vec::with_capacity(items.len());
        {
            let mut ins_entry = tx
                .prepare_cached(
                    "INSERT INTO entries (id, object_id, label, sample_index, vision_png, touch_png, audio_wav) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                )
                .map_err(sql)?;
            let mut ins_emb = tx
                .prepare_cached("INSERT INTO embeddings (entry_id, side_id, vector) VALUES (?1, ?2, ?3)")
                .map_err(sql)?;
            for (s, embs) in items {
                let id = next_id;
                next_id += 1;
                ins_entry
                    .execute(params![id, s.object_id, s.label as i64, s.index.map(|v| v as i64), s.vision_png, s.touch_png, s.audio_wav])
                    .map_err(sql)?;
                for (e, side) in embs.iter().zip(&self.sides) {
                    ins_emb.execute(params![id, side.id, f32_blob(e)]).map_err(sql)?;
                }
                ids.push(id);
            }
        }
        tx.commit().map_err(sql)?;
        // only after the commit: memory mirrors what is durable
        for ((s, embs), &id) in items.iter().zip(&ids) {
            for (e, side) in embs.iter().zip(self.sides.iter_mut()) {
                side.matrix.push(e)?;
            }
            self.entries.push(EntryMeta { id, object_id: s.object_id.clone(), label: s.label, sample_index: s.index });
        }
        Ok(ids)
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
        let ids: std::collections::BTreeSet<i64> = ids.iter().copied().collect();
        let present: std::collections::BTreeSet<i64> = self.entries.iter().map(|e| e.id).collect();
        if let Some(&id) = ids.iter().find(|id| !present.contains(id)) {
            return Err(GalleryError::NoEntry { id });
        }
        if ids.is_empty() {
            return Ok(0);
        }
        let high = self.id_high_water().to_string();
        let path = self.path.clone();
        let sql = |e| sql_err(&path, e);
        let tx = self.conn.transaction().map_err(sql)?;
        {
            let mut del_emb = tx.prepare_cached("DELETE FROM embeddings WHERE entry_id = ?1").map_err(sql)?;
            let mut del_entry = tx.prepare_cached("DELETE FROM entries WHERE id = ?1").map_err(sql)?;
            for id in &ids {
                del_emb.execute([id]).map_err(sql)?;
                del_entry.execute([id]).map_err(sql)?;
            }
            tx.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?1, ?2)", params![ID_HIGH_WATER_KEY, high]).map_err(sql)?;
        }
        tx.commit().map_err(sql)?;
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
            schema_version: self.schema_version,
            meta: self.meta.clone(),
            bundles: self.bundles.iter().map(|(k, (_, f))| (k.clone(), f.clone())).collect(),
            sides: self.sides.iter().map(|s| format!("{} ({} x {})", s.key, s.matrix.len(), s.matrix.dim())).collect(),
            configurations: self.configurations.keys().map(|c| c.name()).collect(),
            entries: self.entries.len(),
            objects: objects.len(),
            labels: labels.len(),
            file_bytes: std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0),
        }
    }
}

fn sql_err(path: &Path, source: rusqlite::Error) -> GalleryError {
    use rusqlite::ffi::ErrorCode;
    match &source {
        rusqlite::Error::SqliteFailure(e, msg) if matches!(e.code, ErrorCode::DatabaseCorrupt | ErrorCode::NotADatabase) => {
            GalleryError::Corrupt { path: path.to_path_buf(), reason: msg.clone().unwrap_or_else(|| e.to_string()) }
        }
        _ => GalleryError::Sqlite { path: path.to_path_buf(), source },
    }
}
