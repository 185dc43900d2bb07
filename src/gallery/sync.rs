//! Following a PostgreSQL gallery's change log: one thread per gallery with
//! its own connection `LISTEN`s on `vat_cmr_gallery`, and after each
//! wake-up (or every `POLL`, the fallback that also serves read replicas,
//! where NOTIFY never arrives) reads the changes after the last sequence
//! number it has, with the entries and embeddings they add, in one
//! snapshot, and hands them to the gallery, which applies them under its
//! lock. A lost connection is reopened with backoff (100 ms doubling to
//! 5 s) and the log read on from the last sequence number, so nothing is
//! missed; meanwhile `SyncStatus` says how stale the copy in memory is.
//! The thread ends (closing its connection) once its gallery is dropped.
//! Propagation time is the database's clock at the read minus its clock at
//! the write (no clock skew between robots), plus the wait until applied.

use std::collections::{BTreeMap, VecDeque};
use std::sync::mpsc::Sender;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use postgres::fallible_iterator::FallibleIterator;
use postgres::{Client, IsolationLevel};

use super::location::PgUrl;
use super::postgres::{connect, pg_reason, CHANNEL};
use super::EntryMeta;

/// The fallback poll of the change log.
pub const POLL: Duration = Duration::from_millis(500);
const BACKOFF_MIN: Duration = Duration::from_millis(100);
const BACKOFF_MAX: Duration = Duration::from_secs(5);
/// Changes read per query (a long catch-up is read in pages).
const PAGE: i64 = 5000;
/// Propagation samples kept for the percentiles.
const SAMPLES: usize = 1000;

/// One enrolment or removal from the log.
#[derive(Debug, Clone)]
pub struct Change {
    pub seq: i64,
    pub entry_id: i64,
    /// The entry and its embedding per side id, for an enrolment whose entry
    /// still existed when read (None: a removal, or an entry removed since).
    pub added: Option<(EntryMeta, BTreeMap<i64, Vec<f32>>)>,
    pub removal: bool,
    /// Seconds from the write's commit to this read, on the database's clock.
    pub age_s: f64,
    pub read_at: Instant,
}

/// What a node's copy of a shared gallery looks like from outside.
#[derive(Debug, Clone, Default)]
pub struct SyncStatus {
    /// The store (URL without its password).
    pub store: String,
    pub connected: bool,
    /// The last change sequence number read.
    pub seq: i64,
    /// Seconds since the change log was last read successfully.
    pub lag_s: f64,
    pub last_error: String,
    pub reconnects: u64,
    /// Propagation (write commit to applied here), milliseconds: p50, p99, max, samples.
    pub propagation_ms: Option<(f64, f64, f64, usize)>,
}

/// State shared by the follower thread, the gallery and /diagnostics.
#[derive(Debug)]
pub struct SyncShared {
    inner: Mutex<Inner>,
}

#[derive(Debug)]
struct Inner {
    store: String,
    connected: bool,
    seq: i64,
    last_ok: Instant,
    last_error: String,
    reconnects: u64,
    propagation_ms: VecDeque<f64>,
}

impl SyncShared {
    pub fn new(store: &str, seq: i64) -> Arc<SyncShared> {
        let inner = Inner { store: store.to_string(), connected: true, seq, last_ok: Instant::now(), last_error: String::new(), reconnects: 0, propagation_ms: VecDeque::new() };
        Arc::new(SyncShared { inner: Mutex::new(inner) })
    }

    fn with<T>(&self, f: impl FnOnce(&mut Inner) -> T) -> T {
        f(&mut self.inner.lock().unwrap_or_else(|p| p.into_inner()))
    }

    fn read_ok(&self, seq: i64) {
        self.with(|s| {
            s.connected = true;
            s.seq = seq;
            s.last_ok = Instant::now();
        })
    }

    fn lost(&self, error: String) {
        self.with(|s| {
            if s.connected {
                log::warn!("gallery {}: lost the change log ({error}); serving from memory, reconnecting", s.store);
            }
            s.connected = false;
            s.last_error = error;
        })
    }

    fn reconnected(&self) {
        self.with(|s| {
            s.reconnects += 1;
            log::info!("gallery {}: reconnected; catching up from change {}", s.store, s.seq);
        })
    }

    /// Records one applied change's propagation time.
    pub fn propagated(&self, ms: f64) {
        self.with(|s| {
            if s.propagation_ms.len() == SAMPLES {
                s.propagation_ms.pop_front();
            }
            s.propagation_ms.push_back(ms);
        })
    }

    pub fn status(&self) -> SyncStatus {
        self.with(|s| {
            let mut v: Vec<f64> = s.propagation_ms.iter().copied().collect();
            v.sort_by(f64::total_cmp);
            let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
            SyncStatus {
                store: s.store.clone(),
                connected: s.connected,
                seq: s.seq,
                lag_s: s.last_ok.elapsed().as_secs_f64(),
                last_error: s.last_error.clone(),
                reconnects: s.reconnects,
                propagation_ms: (!v.is_empty()).then(|| (q(0.5), q(0.99), v[v.len() - 1], v.len())),
            }
        })
    }
}

/// Starts the follower of `url`'s change log from `seq`; it ends when the
/// receiving gallery is dropped.
pub fn spawn(url: PgUrl, seq: i64, tx: Sender<Vec<Change>>, shared: Arc<SyncShared>) {
    let name = "gallery-sync".to_string();
    std::thread::Builder::new().name(name).spawn(move || follow(&url, seq, &tx, &shared)).expect("spawn the gallery sync thread");
}

/// Whether the gallery that reads these changes is gone (it holds the other `Arc`).
fn orphaned(shared: &Arc<SyncShared>) -> bool {
    Arc::strong_count(shared) == 1
}

fn follow(url: &PgUrl, mut seq: i64, tx: &Sender<Vec<Change>>, shared: &Arc<SyncShared>) {
    let mut backoff = BACKOFF_MIN;
    let mut first = true;
    loop {
        let mut c = match connect(url).and_then(|mut c| c.batch_execute(&format!("LISTEN {CHANNEL}")).map(|_| c).map_err(|e| super::postgres::pg_err(url, e))) {
            Ok(c) => c,
            Err(_) if orphaned(shared) => return,
            Err(e) => {
                shared.lost(e.to_string());
                std::thread::sleep(backoff);
                backoff = (backoff * 2).min(BACKOFF_MAX);
                continue;
            }
        };
        if !first {
            shared.reconnected();
        }
        first = false;
        backoff = BACKOFF_MIN;
        match read_until_lost(url, &mut c, &mut seq, tx, shared) {
            Some(reason) => shared.lost(reason),
            None => return,
        }
    }
}

/// Reads the log after every wake-up or poll; returns why the connection
/// was lost, or None when the gallery is gone.
fn read_until_lost(url: &PgUrl, c: &mut Client, seq: &mut i64, tx: &Sender<Vec<Change>>, shared: &Arc<SyncShared>) -> Option<String> {
    loop {
        if orphaned(shared) {
            return None;
        }
        loop {
            let changes = match read_changes(c, *seq) {
                Ok(ch) => ch,
                Err(e) => return Some(pg_reason(url, &e)),
            };
            let full = changes.len() as i64 == PAGE;
            if let Some(last) = changes.last() {
                *seq = last.seq;
                if tx.send(changes).is_err() {
                    return None;
                }
            }
            shared.read_ok(*seq);
            if !full {
                break;
            }
        }
        let mut n = c.notifications();
        if let Err(e) = n.timeout_iter(POLL).next() {
            return Some(pg_reason(url, &e));
        }
        // every pending wake-up is answered by the one read that follows
        while let Ok(Some(_)) = n.iter().next() {}
    }
}

/// The changes after `seq` (one page), with what the enrolments added, in one snapshot.
fn read_changes(c: &mut Client, seq: i64) -> Result<Vec<Change>, postgres::Error> {
    let mut tx = c.build_transaction().isolation_level(IsolationLevel::RepeatableRead).read_only(true).start()?;
    let rows = tx.query(
        "SELECT c.seq, c.kind, c.entry_id, e.object_id, e.label, e.sample_index, \
         extract(epoch FROM clock_timestamp() - c.at)::float8 \
         FROM changes c LEFT JOIN entries e ON e.id = c.entry_id AND c.kind = 'enrol' \
         WHERE c.seq > $1 ORDER BY c.seq LIMIT $2",
        &[&seq, &PAGE],
    )?;
    let read_at = Instant::now();
    let added: Vec<i64> = rows.iter().filter(|r| r.get::<_, Option<String>>(3).is_some()).map(|r| r.get(2)).collect();
    let mut embs: BTreeMap<i64, BTreeMap<i64, Vec<f32>>> = BTreeMap::new();
    if !added.is_empty() {
        for r in tx.query("SELECT entry_id, side_id, vector FROM embeddings WHERE entry_id = ANY($1)", &[&added])? {
            let v: &[u8] = r.get(2);
            let v = v.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
            embs.entry(r.get(0)).or_default().insert(r.get(1), v);
        }
    }
    tx.commit()?;
    Ok(rows
        .iter()
        .map(|r| {
            let entry_id: i64 = r.get(2);
            let added = r.get::<_, Option<String>>(3).map(|object_id| {
                let meta = EntryMeta { id: entry_id, object_id, label: r.get::<_, i64>(4) as u32, sample_index: r.get::<_, Option<i64>>(5).map(|v| v as u32) };
                (meta, embs.remove(&entry_id).unwrap_or_default())
            });
            Change { seq: r.get(0), entry_id, added, removal: r.get::<_, String>(1) == "remove", age_s: r.get(6), read_at }
        })
        .collect())
}
