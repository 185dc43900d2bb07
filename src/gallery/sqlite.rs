//! The SQLite store of a gallery (the embedded default): the file's header
//! check, creating the schema (`schema::CREATE`), reading a whole gallery
//! into a `Raw`, the stored samples of one entry, and enrolment and removal,
//! each one transaction. What is done with the rows lives in `gallery`.

use std::collections::BTreeSet;
use std::io::Read;
use std::path::{Path, PathBuf};

use rusqlite::{params, Connection, OpenFlags, OptionalExtension};

use super::{f32_blob, schema, EntryMeta, GalleryError, Layout, Raw, SidesFill, ID_HIGH_WATER_KEY};
use crate::codec::SampleBytes;

pub struct SqliteStore {
    path: PathBuf,
    conn: Connection,
}

pub fn sql_err(path: &Path, source: rusqlite::Error) -> GalleryError {
    use rusqlite::ffi::ErrorCode;
    match &source {
        rusqlite::Error::SqliteFailure(e, msg) if matches!(e.code, ErrorCode::DatabaseCorrupt | ErrorCode::NotADatabase) => {
            GalleryError::Corrupt { path: path.to_path_buf(), reason: msg.clone().unwrap_or_else(|| e.to_string()) }
        }
        _ => GalleryError::Sqlite { path: path.to_path_buf(), source },
    }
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

impl SqliteStore {
    fn sql(&self) -> impl Fn(rusqlite::Error) -> GalleryError + '_ {
        move |source| sql_err(&self.path, source)
    }

    /// A new file with the schema and `layout` (bundles, sides, configurations, meta).
    pub fn create(path: &Path, layout: &Layout) -> Result<SqliteStore, GalleryError> {
        if path.exists() {
            return Err(GalleryError::Exists { path: path.to_path_buf() });
        }
        let mut conn = Connection::open(path).map_err(|e| sql_err(path, e))?;
        let sql = |e| sql_err(path, e);
        let tx = conn.transaction().map_err(sql)?;
        tx.execute_batch(schema::CREATE).map_err(sql)?;
        tx.execute("INSERT INTO schema_version (version) VALUES (?1)", [schema::SCHEMA_VERSION]).map_err(sql)?;
        for (k, v) in &layout.meta {
            tx.execute("INSERT INTO meta (key, value) VALUES (?1, ?2)", [k, v]).map_err(sql)?;
        }
        for (name, dim, files) in &layout.bundles {
            tx.execute("INSERT INTO bundles (name, embedding_dim, files_sha256) VALUES (?1, ?2, ?3)", params![name, *dim as i64, files]).map_err(sql)?;
        }
        for (id, key, dim) in &layout.sides {
            tx.execute("INSERT INTO sides (id, bundle, side, dim) VALUES (?1, ?2, ?3, ?4)", params![id, key.bundle, key.side.to_string(), *dim as i64])
                .map_err(sql)?;
        }
        for (c, side_id) in &layout.configurations {
            tx.execute("INSERT INTO configurations (name, side_id) VALUES (?1, ?2)", params![c.name(), side_id]).map_err(sql)?;
        }
        tx.commit().map_err(sql)?;
        drop(conn);
        SqliteStore::open(path)
    }

    pub fn open(path: &Path) -> Result<SqliteStore, GalleryError> {
        check_header(path)?;
        let conn = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX)
            .map_err(|e| sql_err(path, e))?;
        Ok(SqliteStore { path: path.to_path_buf(), conn })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    fn corrupt(&self, reason: impl Into<String>) -> GalleryError {
        GalleryError::Corrupt { path: self.path.clone(), reason: reason.into() }
    }

    /// Reads the whole gallery: schema version, meta, bundles, entries, the
    /// embedding matrix of each side, and the configurations.
    pub(crate) fn load(&self) -> Result<Raw, GalleryError> {
        let schema_version = self.read_schema_version()?;
        let sql = self.sql();
        let q2 = |q: &str| -> Result<Vec<(String, i64)>, GalleryError> {
            self.conn.prepare(q).and_then(|mut s| s.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?.collect()).map_err(&sql)
        };
        let meta = self
            .conn
            .prepare("SELECT key, value FROM meta")
            .and_then(|mut s| s.query_map([], |r| Ok((r.get(0)?, r.get(1)?)))?.collect())
            .map_err(&sql)?;
        let bundles = self
            .conn
            .prepare("SELECT name, embedding_dim, files_sha256 FROM bundles")
            .and_then(|mut s| s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)))?.collect())
            .map_err(&sql)?;
        let entries = self.load_entries()?;
        let sides = self.load_sides(&entries)?;
        let configurations = q2("SELECT name, side_id FROM configurations")?;
        Ok(Raw { schema_version, meta, bundles, entries, sides, configurations, seq: 0 })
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
        self.conn.query_row("SELECT version FROM schema_version", [], |r| r.get(0)).map_err(self.sql())
    }

    fn load_entries(&self) -> Result<Vec<EntryMeta>, GalleryError> {
        self.conn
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
            .map_err(self.sql())
    }

    fn load_sides(&self, entries: &[EntryMeta]) -> Result<Vec<(i64, String, String, crate::search::EmbeddingMatrix)>, GalleryError> {
        let sql = self.sql();
        let sides: Vec<super::SideRow> = self
            .conn
            .prepare("SELECT id, bundle, side, dim FROM sides ORDER BY id")
            .and_then(|mut s| s.query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))?.collect())
            .map_err(&sql)?;
        let mut fill = SidesFill::new(entries, sides).map_err(|e| self.corrupt(e))?;
        // the whole table in key order, once
        let mut stmt = self.conn.prepare("SELECT entry_id, side_id, vector FROM embeddings").map_err(&sql)?;
        let mut rows = stmt.query([]).map_err(&sql)?;
        while let Some(r) = rows.next().map_err(&sql)? {
            let (entry, side_id): (i64, i64) = (r.get(0).map_err(&sql)?, r.get(1).map_err(&sql)?);
            let blob = r.get_ref(2).map_err(&sql)?.as_blob().map_err(|e| sql(e.into()))?;
            fill.put(entry, side_id, blob).map_err(|e| self.corrupt(e))?;
        }
        fill.finish().map_err(|e| self.corrupt(e))
    }

    /// The stored samples of one entry.
    pub fn sample(&self, id: i64) -> Result<Option<SampleBytes>, GalleryError> {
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
            .map_err(self.sql())
    }

    /// Stores entries `ids` (embeddings in `side_ids` order) in one transaction.
    pub fn insert(&mut self, items: &[(SampleBytes, Vec<Vec<f32>>)], ids: &[i64], side_ids: &[i64]) -> Result<(), GalleryError> {
        let path = self.path.clone();
        let sql = |e| sql_err(&path, e);
        let tx = self.conn.transaction().map_err(sql)?;
        {
            let mut ins_entry = tx
                .prepare_cached(
                    "INSERT INTO entries (id, object_id, label, sample_index, vision_png, touch_png, audio_wav) VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                )
                .map_err(sql)?;
            let mut ins_emb = tx.prepare_cached("INSERT INTO embeddings (entry_id, side_id, vector) VALUES (?1, ?2, ?3)").map_err(sql)?;
            for ((s, embs), id) in items.iter().zip(ids) {
                ins_entry
                    .execute(params![id, s.object_id, s.label as i64, s.index.map(|v| v as i64), s.vision_png, s.touch_png, s.audio_wav])
                    .map_err(sql)?;
                for (e, side_id) in embs.iter().zip(side_ids) {
                    ins_emb.execute(params![id, side_id, f32_blob(e)]).map_err(sql)?;
                }
            }
        }
        tx.commit().map_err(sql)
    }

    /// Deletes `ids` and records the id high-water mark, in one transaction.
    pub fn remove(&mut self, ids: &BTreeSet<i64>, high: &str) -> Result<(), GalleryError> {
        let path = self.path.clone();
        let sql = |e| sql_err(&path, e);
        let tx = self.conn.transaction().map_err(sql)?;
        {
            let mut del_emb = tx.prepare_cached("DELETE FROM embeddings WHERE entry_id = ?1").map_err(sql)?;
            let mut del_entry = tx.prepare_cached("DELETE FROM entries WHERE id = ?1").map_err(sql)?;
            for id in ids {
                del_emb.execute([id]).map_err(sql)?;
                del_entry.execute([id]).map_err(sql)?;
            }
            tx.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?1, ?2)", params![ID_HIGH_WATER_KEY, high]).map_err(sql)?;
        }
        tx.commit().map_err(sql)
    }

    pub fn bytes(&self) -> u64 {
        std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0)
    }
}
