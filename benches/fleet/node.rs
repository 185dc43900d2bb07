//! A whole node's start-up on a big gallery, SQLite against PostgreSQL in
//! one run (`cargo bench --bench fleet -- node`): galleries of N entries
//! (`VAT_CMR_FLEET_NODE_SIZES`, default 100000,1000000) on every side the
//! default bundles (`onnx/models`) serve, random unit embeddings and empty
//! stored samples; then, `VAT_CMR_FLEET_NODE_REPEATS` times (default 3)
//! and alternating the stores, a fresh `vat-cmr node` (in a private network
//! namespace, as every DDS participant here) is started on each, timed from
//! spawn to its ready file (models, DDS, gallery: everything a node does
//! before it serves), and its resident memory read at that moment (`VmRSS`,
//! peak `VmHWM`). The same for an empty gallery of each store, to show what
//! the gallery adds. Medians, and PostgreSQL / SQLite ratios.
//!
//! A size whose embeddings would not fit in the memory available now (with
//! a margin for the node's models and the page cache) is skipped with a
//! line saying so, not run into the OOM killer. The PostgreSQL gallery is
//! filled by binary COPY (the rows a node's enrolments would leave, without
//! the change log, which a start-up does not read).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use postgres::binary_copy::BinaryCopyInWriter;
use postgres::types::Type;
use vat_cmr::bundle::BundleSet;
use vat_cmr::gallery::{Gallery, Layout};

use super::pg::PgServer;

/// A pool of random unit vectors per dimension (the values do not change
/// what a load costs; the pool keeps the fill's CPU small).
fn pool(dim: usize) -> Vec<Vec<f32>> {
    let mut seed = 11u64 + dim as u64;
    (0..512).map(|_| super::unit(dim, &mut seed)).collect()
}

/// Entry `i`: five entries per object, as enrolments of 5 samples leave them.
fn sample(i: usize) -> vat_cmr::codec::SampleBytes {
    vat_cmr::codec::SampleBytes { object_id: format!("obj_{:07}", i / 5), label: (i / 5) as u32, index: None, vision_png: vec![], touch_png: vec![], audio_wav: vec![] }
}

fn fill_sqlite(path: &Path, layout: &Layout, n: usize) {
    let mut g = Gallery::create_at(path.to_str().unwrap(), layout).unwrap();
    let pools: Vec<Vec<Vec<f32>>> = layout.sides.iter().map(|s| pool(s.2)).collect();
    let mut done = 0;
    while done < n {
        let items: Vec<_> = (done..(done + 5_000).min(n)).map(|i| (sample(i), pools.iter().map(|p| p[i % p.len()].clone()).collect())).collect();
        done += g.insert(&items).unwrap().len();
    }
}

fn fill_postgres(url: &str, layout: &Layout, n: usize) {
    Gallery::create_at(url, layout).unwrap();
    let mut c = postgres::Client::connect(url, postgres::NoTls).unwrap();
    let mut tx = c.transaction().unwrap();
    let w = tx.copy_in("COPY entries (id, object_id, label, sample_index, vision_png, touch_png, audio_wav) FROM STDIN BINARY").unwrap();
    let mut w = BinaryCopyInWriter::new(w, &[Type::INT8, Type::TEXT, Type::INT8, Type::INT8, Type::BYTEA, Type::BYTEA, Type::BYTEA]);
    let empty: &[u8] = &[];
    for i in 0..n {
        let s = sample(i);
        w.write(&[&(i as i64 + 1), &s.object_id, &(s.label as i64), &None::<i64>, &empty, &empty, &empty]).unwrap();
    }
    w.finish().unwrap();
    for (side_id, _, dim) in &layout.sides {
        let blobs: Vec<Vec<u8>> = pool(*dim).iter().map(|v| v.iter().flat_map(|x| x.to_le_bytes()).collect()).collect();
        let w = tx.copy_in("COPY embeddings (entry_id, side_id, vector) FROM STDIN BINARY").unwrap();
        let mut w = BinaryCopyInWriter::new(w, &[Type::INT8, Type::INT8, Type::BYTEA]);
        for i in 0..n {
            w.write(&[&(i as i64 + 1), side_id, &blobs[i % blobs.len()]]).unwrap();
        }
        w.finish().unwrap();
    }
    tx.execute("SELECT setval('entry_ids', $1)", &[&(n as i64)]).unwrap();
    tx.commit().unwrap();
    for t in ["entries", "embeddings"] {
        c.batch_execute(&format!("VACUUM ANALYZE {t}")).unwrap();
    }
}

/// One node start: seconds to ready, and its VmRSS and VmHWM then (MiB).
fn start_node(models: &Path, gallery: &str, work: &Path) -> (f64, f64, f64) {
    let ready = work.join("ready");
    let _ = std::fs::remove_file(&ready);
    let args: Vec<String> = ["node", "--ros-args", "-p", &format!("models:={}", models.display()), "-p", &format!("gallery:={gallery}")].iter().map(|s| s.to_string()).collect();
    let t0 = Instant::now();
    let mut child = vat_cmr::ros::netns::command(Path::new(env!("CARGO_BIN_EXE_vat-cmr")), &args)
        .env("VAT_CMR_READY_FILE", &ready)
        .env("VAT_CMR_CACHE", work.join("cache"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start vat-cmr node");
    // the ready file holds the node's pid (read once it is written, not merely created)
    let pid = loop {
        if let Some(pid) = std::fs::read_to_string(&ready).ok().and_then(|s| s.trim().parse::<u32>().ok()) {
            break pid;
        }
        if let Ok(Some(status)) = child.try_wait() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).ok();
            panic!("the node exited ({status}) before ready:\n{err}");
        }
        assert!(t0.elapsed() < Duration::from_secs(600), "no ready file after 600 s");
        std::thread::sleep(Duration::from_millis(5));
    };
    let secs = t0.elapsed().as_secs_f64();
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let kb = |key: &str| status.lines().find(|l| l.starts_with(key)).and_then(|l| l.split_whitespace().nth(1)).and_then(|v| v.parse::<f64>().ok()).unwrap_or(f64::NAN);
    let (rss, hwm) = (kb("VmRSS:") / 1024.0, kb("VmHWM:") / 1024.0);
    child.kill().ok();
    child.wait().ok();
    (secs, rss, hwm)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn mem_available_mib() -> f64 {
    let s = std::fs::read_to_string("/proc/meminfo").unwrap_or_default();
    s.lines().find(|l| l.starts_with("MemAvailable:")).and_then(|l| l.split_whitespace().nth(1)).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0) / 1024.0
}

/// Starts a node on each of `galleries` (name, location) `repeats` times,
/// alternating; prints each start and the medians. Returns the medians per name.
fn compare(models: &Path, galleries: &[(&str, String)], repeats: usize, work: &Path, label: &str) -> Vec<(f64, f64, f64)> {
    let mut runs: Vec<Vec<(f64, f64, f64)>> = vec![Vec::new(); galleries.len()];
    for r in 0..repeats {
        for (i, (name, location)) in galleries.iter().enumerate() {
            let (s, rss, hwm) = start_node(models, location, work);
            println!("  {label} {name} run {}: ready in {s:.2} s, VmRSS {rss:.0} MiB, VmHWM {hwm:.0} MiB", r + 1);
            runs[i].push((s, rss, hwm));
        }
    }
    let med: Vec<(f64, f64, f64)> = runs
        .iter()
        .map(|v| (median(v.iter().map(|x| x.0).collect()), median(v.iter().map(|x| x.1).collect()), median(v.iter().map(|x| x.2).collect())))
        .collect();
    for ((name, _), m) in galleries.iter().zip(&med) {
        println!("{label} {name}: median of {repeats}: ready {:.2} s, VmRSS {:.0} MiB, VmHWM {:.0} MiB", m.0, m.1, m.2);
    }
    if let [a, b] = med[..] {
        println!("{label} ratio {} / {}: ready {:.2}x, VmRSS {:.2}x, VmHWM {:.2}x", galleries[1].0, galleries[0].0, b.0 / a.0, b.1 / a.1, b.2 / a.2);
    }
    med
}

pub fn run(server: &PgServer) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let models = root.join("onnx/models");
    let bundles = BundleSet::load(&models).unwrap();
    let layout = Layout::for_bundles(&bundles, &bundles.configurations(), &BTreeMap::new()).unwrap();
    let dims: usize = layout.sides.iter().map(|s| s.2).sum();
    println!("default bundles: {} configurations, {} sides, {dims} floats of embeddings per entry", layout.configurations.len(), layout.sides.len());
    let sizes: Vec<usize> = std::env::var("VAT_CMR_FLEET_NODE_SIZES").unwrap_or("100000,1000000".into()).split(',').filter(|s| !s.is_empty()).map(|s| s.parse().unwrap()).collect();
    let repeats: usize = std::env::var("VAT_CMR_FLEET_NODE_REPEATS").ok().and_then(|s| s.parse().ok()).unwrap_or(3);
    let work = tempfile::tempdir().unwrap();
    let empty = vec![("sqlite", work.path().join("empty.db").display().to_string()), ("postgresql", server.database("node_empty"))];
    for (_, location) in &empty {
        Gallery::create_at(location, &layout).unwrap();
    }
    compare(&models, &empty, repeats, work.path(), "empty gallery");
    for n in sizes {
        let need_mib = (n * dims * 4) as f64 / (1024.0 * 1024.0);
        let avail = mem_available_mib();
        // the node's embeddings, its models and runtime (~0.5 GiB), and room for the page cache and everyone else
        if need_mib * 2.0 + 2048.0 > avail {
            println!("{n} entries: skipped: a node would hold {:.1} GiB of embeddings and {:.1} GiB are available now", need_mib / 1024.0, avail / 1024.0);
            continue;
        }
        let file = work.path().join(format!("n{n}.db"));
        let url = server.database(&format!("node_{n}"));
        let t0 = Instant::now();
        fill_sqlite(&file, &layout, n);
        let t1 = Instant::now();
        fill_postgres(&url, &layout, n);
        println!("{n} entries x {} sides ({:.2} GiB of embeddings): filled sqlite in {:.0} s, postgresql in {:.0} s", layout.sides.len(), need_mib / 1024.0, (t1 - t0).as_secs_f64(), t1.elapsed().as_secs_f64());
        let galleries = [("sqlite", file.display().to_string()), ("postgresql", url)];
        compare(&models, &galleries, repeats, work.path(), &format!("{n} entries"));
        std::fs::remove_file(&file).unwrap();
        server.admin().batch_execute(&format!("DROP DATABASE node_{n}")).unwrap();
    }
}
