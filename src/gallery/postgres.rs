//! The PostgreSQL store of a gallery (a fleet's shared gallery): the same
//! tables as SQLite (`schema::PG_CREATE`) plus the change log every node
//! follows (`changes`: one row per enrolment and removal, `seq` in commit
//! order because every write takes one advisory lock before it appends to
//! `changes` and holds it to its commit) and the entry id sequence. An
//! enrolment also locks each of its objects first and counts them in the
//! database, so the per-object cap holds across nodes. Each write is one
//! transaction ending in `NOTIFY vat_cmr_gallery`; a read-only role's
//! refusal comes back as `GalleryError::Refused`. A lost connection is
//! reopened on the next call (reads are retried once; a write is never
//! retried, its caller decides).

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Mutex;
use std::time::Duration;

use postgres::fallible_iterator::FallibleIterator;
use postgres::{Client, IsolationLevel};

use super::location::PgUrl;
use super::{f32_blob, schema, EntryMeta, GalleryError, Layout, Raw, SidesFill, ID_HIGH_WATER_KEY};
use crate::codec::SampleBytes;

/// The NOTIFY channel of gallery changes.
pub const CHANNEL: &str = "vat_cmr_gallery";
/// The advisory lock every write takes (so `changes.seq` is in commit order).
const WRITE_LOCK: i64 = 0x7661_745f_636d_72;
/// The class of the per-object advisory locks (`pg_advisory_xact_lock(class, hashtext(object_id))`:
/// the two-key lock space, apart from `WRITE_LOCK`'s).
const OBJECT_LOCK_CLASS: i32 = 0x7661_7463;

pub struct PgStore {
    url: PgUrl,
    client: Mutex<Option<Client>>,
}

/// The reason of a client error: the server's message (with its SQLSTATE), or the connection's.
pub fn pg_reason(url: &PgUrl, e: &postgres::Error) -> String {
    let text = match e.as_db_error() {
        Some(db) => format!("{} (SQLSTATE {})", db.message(), db.code().code()),
        None => {
            let mut s = e.to_string();
            let mut src = std::error::Error::source(e);
            while let Some(c) = src {
                s = format!("{s}: {c}");
                src = c.source();
            }
            s
        }
    };
    url.scrub(&text)
}

/// The error of a failed statement: a refusal (permissions, a read-only
/// transaction or server) or anything else.
pub fn pg_err(url: &PgUrl, e: postgres::Error) -> GalleryError {
    use postgres::error::SqlState;
    let refused = e.code().is_some_and(|c| *c == SqlState::INSUFFICIENT_PRIVILEGE || *c == SqlState::READ_ONLY_SQL_TRANSACTION);
    let reason = pg_reason(url, &e);
    match refused {
        true => GalleryError::Refused { url: url.redacted().to_string(), reason },
        false => GalleryError::Postgres { url: url.redacted().to_string(), reason },
    }
}

/// Opens a connection, or says which host could not be reached and why.
pub fn connect(url: &PgUrl) -> Result<Client, GalleryError> {
    url.config().connect(url.tls().connector()).map_err(|e| GalleryError::Connect { url: url.redacted().to_string(), host: url.host(), reason: url.tls().explain(&pg_reason(url, &e)) })
}

impl PgStore {
    /// Connects; creates the schema with `layout` when the database has none
    /// (`None`: refuse a database without one). Returns whether it created it.
    pub fn open(url: &PgUrl, layout: Option<&Layout>) -> Result<(PgStore, bool), GalleryError> {
        let mut c = connect(url)?;
        let created = match layout {
            Some(layout) => create_if_missing(url, &mut c, layout)?,
            None => false,
        };
        Ok((PgStore { url: url.clone(), client: Mutex::new(Some(c)) }, created))
    }

    pub fn url(&self) -> &PgUrl {
        &self.url
    }

    /// Runs `f` on the connection, reopening it first when it was lost;
    /// `retry`: run once more on a fresh connection if the first one broke.
    fn with<T>(&self, retry: bool, mut f: impl FnMut(&mut Client) -> Result<T, GalleryError>) -> Result<T, GalleryError> {
        let mut slot = self.client.lock().unwrap_or_else(|p| p.into_inner());
        for attempt in 0..2 {
            let broken = slot.as_mut().is_none_or(|c| c.is_closed() || (!retry && c.is_valid(Duration::from_secs(2)).is_err()));
            if broken {
                *slot = None;
                *slot = Some(connect(&self.url)?);
            }
            let c = slot.as_mut().expect("connected above");
            match f(c) {
                Err(e) if c.is_closed() => {
                    *slot = None;
                    if !retry || attempt == 1 {
                        return Err(e);
                    }
                }
                r => return r,
            }
        }
        unreachable!("the loop returns")
    }

    /// Reads the whole gallery in one snapshot, with the change sequence it reflects.
    pub(crate) fn load(&self) -> Result<Raw, GalleryError> {
        let url = self.url.clone();
        self.with(true, |c| load_snapshot(&url, c))
    }

    pub fn sample(&self, id: i64) -> Result<Option<SampleBytes>, GalleryError> {
        let e = |e| pg_err(&self.url, e);
        self.with(true, |c| {
            let row = c
                .query_opt("SELECT object_id, label, sample_index, vision_png, touch_png, audio_wav FROM entries WHERE id = $1", &[&id])
                .map_err(e)?;
            Ok(row.map(|r| SampleBytes {
                object_id: r.get(0),
                label: r.get::<_, i64>(1) as u32,
                index: r.get::<_, Option<i64>>(2).map(|v| v as u32),
                vision_png: r.get(3),
                touch_png: r.get(4),
                audio_wav: r.get(5),
            }))
        })
    }

    /// Stores entries in one transaction: ids from the sequence, or `ids`
    /// (a copy) with the sequence moved past them. An enrolment (no `ids`)
    /// first locks each of its objects (`lock_objects`): an object the
    /// database holds keeps its label, and one that would pass `cap`
    /// entries (0 = no cap) is refused, whichever node enrolled the others.
    /// Returns each entry's id and stored label.
    pub fn insert(&self, items: &[(SampleBytes, Vec<Vec<f32>>)], ids: Option<&[i64]>, side_ids: &[i64], cap: u32) -> Result<Vec<(i64, u32)>, GalleryError> {
        let e = |e| pg_err(&self.url, e);
        self.with(false, |c| {
            let mut tx = c.transaction().map_err(e)?;
            let labels = match ids {
                None => lock_objects(&mut tx, items, cap).map_err(|err| err.into_gallery(&self.url))?,
                Some(_) => BTreeMap::new(),
            };
            let ins_entry = tx
                .prepare(
                    "INSERT INTO entries (id, object_id, label, sample_index, vision_png, touch_png, audio_wav) \
                     VALUES (COALESCE($1, nextval('entry_ids')), $2, $3, $4, $5, $6, $7) RETURNING id",
                )
                .map_err(e)?;
            let ins_emb = tx.prepare("INSERT INTO embeddings (entry_id, side_id, vector) VALUES ($1, $2, $3)").map_err(e)?;
            let ins_change = tx.prepare("INSERT INTO changes (kind, entry_id) VALUES ('enrol', $1)").map_err(e)?;
            let mut out = Vec::with_capacity(items.len());
            for (i, (s, embs)) in items.iter().enumerate() {
                let given: Option<i64> = ids.map(|ids| ids[i]);
                let label = labels.get(s.object_id.as_str()).copied().unwrap_or(s.label);
                let index = s.index.map(|v| v as i64);
                let row = tx.query_one(&ins_entry, &[&given, &s.object_id, &(label as i64), &index, &s.vision_png, &s.touch_png, &s.audio_wav]).map_err(e)?;
                let id: i64 = row.get(0);
                for (emb, side_id) in embs.iter().zip(side_ids) {
                    tx.execute(&ins_emb, &[&id, side_id, &f32_blob(emb)]).map_err(e)?;
                }
                out.push((id, label));
            }
            // the rows are in; only the change log and the commit wait for the lock
            tx.execute("SELECT pg_advisory_xact_lock($1)", &[&WRITE_LOCK]).map_err(e)?;
            for (id, _) in &out {
                tx.execute(&ins_change, &[id]).map_err(e)?;
            }
            if let Some(high) = out.iter().map(|(id, _)| *id).max().filter(|_| ids.is_some()) {
                raise_id_sequence(&mut tx, high).map_err(e)?;
            }
            tx.execute("SELECT pg_notify($1, '')", &[&CHANNEL]).map_err(e)?;
            tx.commit().map_err(e)?;
            Ok(out)
        })
    }

    /// Deletes `ids` in one transaction; an id another node removed first
    /// removes nothing and is an error.
    pub fn remove(&self, ids: &BTreeSet<i64>) -> Result<(), GalleryError> {
        let e = |e| pg_err(&self.url, e);
        self.with(false, |c| {
            let mut tx = c.transaction().map_err(e)?;
            tx.execute("SELECT pg_advisory_xact_lock($1)", &[&WRITE_LOCK]).map_err(e)?;
            for id in ids {
                tx.execute("DELETE FROM embeddings WHERE entry_id = $1", &[id]).map_err(e)?;
                if tx.execute("DELETE FROM entries WHERE id = $1", &[id]).map_err(e)? == 0 {
                    return Err(GalleryError::NoEntry { id: *id });
                }
                tx.execute("INSERT INTO changes (kind, entry_id) VALUES ('remove', $1)", &[id]).map_err(e)?;
            }
            tx.execute("SELECT pg_notify($1, '')", &[&CHANNEL]).map_err(e)?;
            tx.commit().map_err(e)
        })
    }

    /// The database's size on disk.
    pub fn bytes(&self) -> u64 {
        self.with(true, |c| c.query_one("SELECT pg_database_size(current_database())", &[]).map_err(|e| pg_err(&self.url, e)))
            .map(|r| r.get::<_, i64>(0) as u64)
            .unwrap_or(0)
    }
}

/// Why `lock_objects` refused: the database's error, or the cap.
enum LockError {
    Db(postgres::Error),
    OverCap { object_id: String, have: usize, adding: usize, cap: u32 },
}

impl LockError {
    fn into_gallery(self, url: &PgUrl) -> GalleryError {
        match self {
            LockError::Db(e) => pg_err(url, e),
            LockError::OverCap { object_id, have, adding, cap } => GalleryError::OverCap { object_id, have, adding, cap },
        }
    }
}

/// Locks each object `items` enrol to (a transaction advisory lock on the
/// id's hash, in id order, so two enrolments of one object are one after the
/// other on every node), then counts what the database holds of it: more
/// than `cap` (0 = no cap) after adding is refused. Returns the label of
/// each object the database already holds.
fn lock_objects(tx: &mut postgres::Transaction, items: &[(SampleBytes, Vec<Vec<f32>>)], cap: u32) -> Result<BTreeMap<String, u32>, LockError> {
    let mut adding: BTreeMap<&str, usize> = BTreeMap::new();
    for (s, _) in items {
        *adding.entry(s.object_id.as_str()).or_default() += 1;
    }
    let mut labels = BTreeMap::new();
    for (object_id, n) in adding {
        tx.execute("SELECT pg_advisory_xact_lock($1, hashtext($2))", &[&OBJECT_LOCK_CLASS, &object_id]).map_err(LockError::Db)?;
        // read committed: this statement sees every enrolment committed before the lock was ours
        let row = tx.query_one("SELECT count(*), min(label) FROM entries WHERE object_id = $1", &[&object_id]).map_err(LockError::Db)?;
        let (have, label): (i64, Option<i64>) = (row.get(0), row.get(1));
        if cap > 0 && have as usize + n > cap as usize {
            return Err(LockError::OverCap { object_id: object_id.to_string(), have: have as usize, adding: n, cap });
        }
        if let Some(l) = label {
            labels.insert(object_id.to_string(), l as u32);
        }
    }
    Ok(labels)
}

/// Moves the entry id sequence to at least `high` (after a copy with given ids).
fn raise_id_sequence(tx: &mut postgres::Transaction, high: i64) -> Result<(), postgres::Error> {
    tx.execute(
        "SELECT setval('entry_ids', GREATEST($1, (SELECT CASE WHEN is_called THEN last_value ELSE 0 END FROM entry_ids)), true)",
        &[&high],
    )?;
    Ok(())
}

/// Creates the schema and `layout` when `schema_version` is missing, under
/// the write lock so two nodes starting together create it once.
fn create_if_missing(url: &PgUrl, c: &mut Client, layout: &Layout) -> Result<bool, GalleryError> {
    let e = |e| pg_err(url, e);
    if has_schema(c).map_err(e)? {
        // a version-1 database from before the index: the cap's count works
        // without it, only slower (a role that may not create it goes on)
        if !c.query_one("SELECT to_regclass('entries_object_id') IS NOT NULL", &[]).map_err(e)?.get::<_, bool>(0) {
            let _ = c.batch_execute("CREATE INDEX IF NOT EXISTS entries_object_id ON entries (object_id)");
        }
        return Ok(false);
    }
    let mut tx = c.transaction().map_err(e)?;
    tx.execute("SELECT pg_advisory_xact_lock($1)", &[&WRITE_LOCK]).map_err(e)?;
    if tx.query_one("SELECT to_regclass('schema_version') IS NOT NULL", &[]).map_err(e)?.get::<_, bool>(0) {
        return Ok(false);
    }
    tx.batch_execute(schema::PG_CREATE).map_err(e)?;
    tx.execute("INSERT INTO schema_version (version) VALUES ($1)", &[&schema::SCHEMA_VERSION]).map_err(e)?;
    for (k, v) in layout.meta.iter().filter(|(k, _)| k.as_str() != ID_HIGH_WATER_KEY) {
        tx.execute("INSERT INTO meta (key, value) VALUES ($1, $2)", &[k, v]).map_err(e)?;
    }
    for (name, dim, files) in &layout.bundles {
        tx.execute("INSERT INTO bundles (name, embedding_dim, files_sha256) VALUES ($1, $2, $3)", &[name, &(*dim as i64), files]).map_err(e)?;
    }
    for (id, key, dim) in &layout.sides {
        tx.execute("INSERT INTO sides (id, bundle, side, dim) VALUES ($1, $2, $3, $4)", &[id, &key.bundle, &key.side.to_string(), &(*dim as i64)]).map_err(e)?;
    }
    for (cfg, side_id) in &layout.configurations {
        tx.execute("INSERT INTO configurations (name, side_id) VALUES ($1, $2)", &[&cfg.name(), side_id]).map_err(e)?;
    }
    if let Some(high) = layout.meta.get(ID_HIGH_WATER_KEY).and_then(|v| v.parse::<i64>().ok()).filter(|&h| h > 0) {
        raise_id_sequence(&mut tx, high).map_err(e)?;
    }
    tx.commit().map_err(e)?;
    Ok(true)
}

fn has_schema(c: &mut Client) -> Result<bool, postgres::Error> {
    Ok(c.query_one("SELECT to_regclass('schema_version') IS NOT NULL", &[])?.get(0))
}

/// The whole gallery in one repeatable-read snapshot: every entry and the
/// change sequence number it includes, so following the log from `seq` misses nothing.
fn load_snapshot(url: &PgUrl, c: &mut Client) -> Result<Raw, GalleryError> {
    let e = |e| pg_err(url, e);
    let corrupt = |reason: String| GalleryError::Corrupt { path: url.redacted().into(), reason };
    let mut tx = c.build_transaction().isolation_level(IsolationLevel::RepeatableRead).read_only(true).start().map_err(e)?;
    if !tx.query_one("SELECT to_regclass('schema_version') IS NOT NULL", &[]).map_err(e)?.get::<_, bool>(0) {
        return Err(GalleryError::NotAGallery { path: url.redacted().into(), reason: "no schema_version table".into() });
    }
    let schema_version: i64 = tx.query_one("SELECT version FROM schema_version", &[]).map_err(e)?.get(0);
    let mut meta: std::collections::BTreeMap<String, String> =
        tx.query("SELECT key, value FROM meta", &[]).map_err(e)?.iter().map(|r| (r.get(0), r.get(1))).collect();
    let high: i64 = tx.query_one("SELECT CASE WHEN is_called THEN last_value ELSE 0 END FROM entry_ids", &[]).map_err(e)?.get(0);
    meta.insert(ID_HIGH_WATER_KEY.to_string(), high.to_string());
    let bundles = tx.query("SELECT name, embedding_dim, files_sha256 FROM bundles", &[]).map_err(e)?.iter().map(|r| (r.get(0), r.get(1), r.get(2))).collect();
    // streamed, as the embeddings below: a million rows never sit in the client at once
    let mut entries: Vec<EntryMeta> = Vec::new();
    let mut rows = tx.query_raw("SELECT id, object_id, label, sample_index FROM entries ORDER BY id", std::iter::empty::<i64>()).map_err(e)?;
    while let Some(r) = FallibleIterator::next(&mut rows).map_err(e)? {
        entries.push(EntryMeta { id: r.get(0), object_id: r.get(1), label: r.get::<_, i64>(2) as u32, sample_index: r.get::<_, Option<i64>>(3).map(|v| v as u32) });
    }
    drop(rows);
    let side_rows: Vec<super::SideRow> =
        tx.query("SELECT id, bundle, side, dim FROM sides ORDER BY id", &[]).map_err(e)?.iter().map(|r| (r.get(0), r.get(1), r.get(2), r.get(3))).collect();
    let mut fill = SidesFill::new(&entries, side_rows).map_err(corrupt)?;
    let mut rows = tx.query_raw("SELECT entry_id, side_id, vector FROM embeddings", std::iter::empty::<i64>()).map_err(e)?;
    while let Some(r) = FallibleIterator::next(&mut rows).map_err(e)? {
        fill.put(r.get(0), r.get(1), r.get(2)).map_err(corrupt)?;
    }
    drop(rows);
    let sides = fill.finish().map_err(corrupt)?;
    let configurations = tx.query("SELECT name, side_id FROM configurations", &[]).map_err(e)?.iter().map(|r| (r.get(0), r.get(1))).collect();
    let seq: i64 = tx.query_one("SELECT COALESCE(max(seq), 0) FROM changes", &[]).map_err(e)?.get(0);
    tx.commit().map_err(e)?;
    Ok(Raw { schema_version, meta, bundles, entries, sides, configurations, seq })
}
