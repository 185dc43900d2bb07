//! The shared gallery's store, PostgreSQL against SQLite in one run
//! (benches/README.md, "Fleet gallery"), on a throwaway PostgreSQL server
//! (`tests/integration/util/pg.rs`):
//! - start-up load time, peak resident memory and query latency of a
//!   gallery of N entries (`VAT_CMR_FLEET_SIZES`, default 100000,1000000;
//!   one side, `audio->vision`, 200-d, empty stored samples), each loaded
//!   in a fresh child process (`--load LOCATION`);
//! - enrolments per second, one client and eight, each enrolment one
//!   transaction of one entry with real samples and all 12 sides (SQLite:
//!   eight threads on one gallery behind its lock, as in a node; PostgreSQL:
//!   eight galleries, as eight nodes).
//!
//!     cargo bench --bench fleet
//!
//! `cargo bench --bench fleet -- node` measures a whole node's start-up
//! instead (`fleet/node.rs`): time to ready and resident memory of
//! `vat-cmr node` on galleries of every side the default bundles serve.

#[path = "../tests/integration/util/pg.rs"]
#[allow(dead_code)]
mod pg;

#[path = "fleet/node.rs"]
mod node;

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use vat_cmr::bundle::BundleSet;
use vat_cmr::codec::SampleBytes;
use vat_cmr::gallery::{Gallery, Layout};
use vat_cmr::modality::Configuration;

fn rng(seed: &mut u64) -> f32 {
    *seed ^= *seed << 13;
    *seed ^= *seed >> 7;
    *seed ^= *seed << 17;
    (*seed >> 40) as f32 / (1u64 << 24) as f32 - 0.5
}

fn unit(dim: usize, seed: &mut u64) -> Vec<f32> {
    let v: Vec<f32> = (0..dim).map(|_| rng(seed)).collect();
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    v.into_iter().map(|x| x / n).collect()
}

fn empty_sample(i: usize) -> SampleBytes {
    SampleBytes { object_id: format!("obj_{i:07}"), label: i as u32, index: None, vision_png: vec![], touch_png: vec![], audio_wav: vec![] }
}

fn vm(key: &str) -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    let kb: f64 = s.lines().find(|l| l.starts_with(key)).and_then(|l| l.split_whitespace().nth(1)).and_then(|v| v.parse().ok()).unwrap_or(0.0);
    kb / 1024.0
}

/// In a child: load, then time 200 searches; prints one JSON line.
fn load_child(location: &str) {
    let rss0 = vm("VmRSS:");
    let t0 = Instant::now();
    let g = Gallery::open_at(location, false).unwrap();
    let load_s = t0.elapsed().as_secs_f64();
    let c = g.configurations()[0];
    let dim = g.side(c).unwrap().dim();
    let mut seed = 99u64;
    let mut ms: Vec<f64> = (0..200)
        .map(|_| {
            let q = unit(dim, &mut seed);
            let t = Instant::now();
            std::hint::black_box(g.search(c, &q, 5).unwrap());
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    let j = serde_json::json!({ "entries": g.len(), "load_s": load_s, "rss_mb_before": rss0, "peak_rss_mb": vm("VmHWM:"), "rss_mb": vm("VmRSS:"), "query_ms_p50": ms[100], "query_ms_p99": ms[198] });
    println!("{j}");
}

fn fill(location: &str, layout: &Layout, n: usize) -> f64 {
    let mut g = Gallery::create_at(location, layout).unwrap();
    let dim = layout.sides[0].2;
    let mut seed = 7u64;
    let t0 = Instant::now();
    let mut done = 0;
    while done < n {
        let items: Vec<_> = (done..(done + 10_000).min(n)).map(|i| (empty_sample(i), vec![unit(dim, &mut seed)])).collect();
        done += g.insert(&items).unwrap().len();
    }
    t0.elapsed().as_secs_f64()
}

fn measure_load(location: &str, shown: &str) -> serde_json::Value {
    let out = std::process::Command::new(std::env::current_exe().unwrap()).args(["--load", location]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(out.stdout.split(|&b| b == b'\n').next().unwrap()).unwrap();
    println!("load {shown}: {v}");
    v
}

/// Enrolments per second with `clients` writers for `secs`.
fn enrol_rate(location: &str, clients: usize, shared_lock: bool, sample: &SampleBytes, dims: &[usize], secs: f64) -> f64 {
    let embs: Vec<Vec<f32>> = dims.iter().map(|&d| unit(d, &mut 5u64.clone())).collect();
    let one = Arc::new(Mutex::new(Gallery::open_at(location, false).unwrap()));
    let t0 = Instant::now();
    let threads: Vec<_> = (0..clients)
        .map(|_| {
            let g = if shared_lock { one.clone() } else { Arc::new(Mutex::new(Gallery::open_at(location, false).unwrap())) };
            let (s, e) = (sample.clone(), embs.clone());
            std::thread::spawn(move || {
                let mut n = 0usize;
                while t0.elapsed() < Duration::from_secs_f64(secs) {
                    g.lock().unwrap().insert(&[(s.clone(), e.clone())]).unwrap();
                    n += 1;
                }
                n
            })
        })
        .collect();
    let n: usize = threads.into_iter().map(|t| t.join().unwrap()).sum();
    n as f64 / t0.elapsed().as_secs_f64()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--load") {
        return load_child(&args[i + 1]);
    }
    let server = pg::PgServer::start();
    if args.iter().any(|a| a == "node") {
        return node::run(&server);
    }
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("onnx/models/paper");
    let bundles = BundleSet::load(&models).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let one: Configuration = "audio->vision".parse().unwrap();
    let small = Layout::for_bundles(&bundles, &[one], &BTreeMap::new()).unwrap();
    let sizes: Vec<usize> = std::env::var("VAT_CMR_FLEET_SIZES").unwrap_or("100000,1000000".into()).split(',').filter(|s| !s.is_empty()).map(|s| s.parse().unwrap()).collect();
    for n in sizes {
        let file = dir.path().join(format!("g{n}.db"));
        let url = server.database(&format!("bench_{n}"));
        let (f, p) = (file.to_str().unwrap(), url.as_str());
        println!("fill {n}: sqlite {:.1} s, postgresql {:.1} s", fill(f, &small, n), fill(p, &small, n));
        measure_load(f, &format!("sqlite {n}"));
        measure_load(p, &format!("postgresql {n}"));
        std::fs::remove_file(&file).unwrap();
        server.admin().batch_execute(&format!("DROP DATABASE bench_{n}")).unwrap();
    }
    // enrolment: real samples, every side of the paper models
    let full = Layout::for_bundles(&bundles, &bundles.configurations(), &BTreeMap::new()).unwrap();
    let dims: Vec<usize> = full.sides.iter().map(|s| s.2).collect();
    let src = dir.path().join("src.db");
    vat_cmr::enrol::build::synthetic(&vat_cmr::enrol::build::SyntheticSpec { per_object: 1, ..Default::default() }, &bundles, &src, &|_, _| {}).unwrap();
    let sample = Gallery::open(&src).unwrap().sample(1).unwrap();
    let bytes = sample.vision_png.len() + sample.touch_png.len() + sample.audio_wav.len();
    for clients in [1, 8] {
        let file = dir.path().join(format!("enrol{clients}.db"));
        let url = server.database(&format!("enrol_{clients}"));
        Gallery::create_at(file.to_str().unwrap(), &full).unwrap();
        Gallery::create_at(&url, &full).unwrap();
        let s = enrol_rate(file.to_str().unwrap(), clients, true, &sample, &dims, 10.0);
        let p = enrol_rate(&url, clients, false, &sample, &dims, 10.0);
        println!("enrolments/s, {clients} client(s), {bytes} sample bytes and {} sides each: sqlite {s:.0}, postgresql {p:.0}", dims.len());
    }
}
