//! Benchmarks of the retrieval core, each against its reference in the same run:
//! - encoder latency through tract vs onnxruntime on the same ONNX file
//!   (bundles from $VAT_CMR_BENCH_MODELS, else the `bench` preset of
//!   tests/fixtures/make_bundle.py exported into the target directory);
//! - exact search over 1k / 100k / 1M x 200 f32 (sizes from
//!   $VAT_CMR_BENCH_SIZES), single query and batches of 64, vs faiss
//!   IndexFlatL2 and vs the memory-bandwidth floor (a read loop over the
//!   same bytes, measured here).
//! Run: `cargo bench --bench retrieval` (VAT_CMR_BENCH_ENCODERS=0 skips the encoders); a summary table is printed at the
//! end and written to target/retrieval-bench.json.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use criterion::{black_box, Criterion};
use rayon::prelude::*;
use vat_cmr::bundle::BundleSet;
use vat_cmr::preprocess::InputSpec;
use vat_cmr::modality::Modality;
use vat_cmr::search::EmbeddingMatrix;

const DIM: usize = 200;
const K: usize = 5;
const BATCH: usize = 64;

fn python() -> Option<PathBuf> {
    // $VAT_CMR_VENV, else the venv in the project cache (as scripts/test.sh has it).
    let venv = std::env::var_os("VAT_CMR_VENV").map(PathBuf::from).unwrap_or_else(|| vat_cmr::gallery::default::cache_dir().join("venv"));
    let p = venv.join("bin/python");
    p.is_file().then_some(p)
}

fn median(mut f: impl FnMut(), iters: usize) -> f64 {
    f();
    let mut t: Vec<f64> = (0..iters)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(|a, b| a.total_cmp(b));
    t[t.len() / 2]
}

fn random_rows(n: usize, seed: u64) -> Vec<f32> {
    let mut s = seed;
    (0..n * DIM)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((s >> 40) as f32 / (1u64 << 24) as f32) - 0.5
        })
        .collect()
}

/// One pass of a parallel read loop over `data` (the bandwidth floor).
fn read_pass(data: &[f32]) {
    let s: f32 = data
        .par_chunks(1 << 16)
        .map(|c| {
            // four independent 8-lane chains: no add-latency bound, only memory
            let mut acc = [0f32; 32];
            for x in c.chunks_exact(32) {
                let x: &[f32; 32] = x.try_into().unwrap();
                for i in 0..32 {
                    acc[i] += x[i];
                }
            }
            acc.iter().sum::<f32>()
        })
        .sum();
    black_box(s);
}

/// Medians of `a` and `b` timed alternately, so both see the same load
/// from whatever else runs on the machine.
fn interleaved(mut a: impl FnMut(), mut b: impl FnMut(), iters: usize) -> (f64, f64) {
    a();
    b();
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    for _ in 0..iters {
        let s = Instant::now();
        a();
        ta.push(s.elapsed().as_secs_f64());
        let s = Instant::now();
        b();
        tb.push(s.elapsed().as_secs_f64());
    }
    ta.sort_by(|x, y| x.total_cmp(y));
    tb.sort_by(|x, y| x.total_cmp(y));
    (ta[iters / 2], tb[iters / 2])
}

fn bench_models() -> Option<PathBuf> {
    if let Some(d) = std::env::var_os("VAT_CMR_BENCH_MODELS") {
        return Some(d.into());
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-models");
    if !dir.join("bench_vt/bundle.json").is_file() {
        let py = python()?;
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/make_bundle.py");
        let ok = Command::new(py).arg(&script).arg(&dir).args(["--preset", "bench", "--pairs", "vt"]).status().ok()?.success();
        if !ok {
            return None;
        }
    }
    Some(dir)
}

/// The encoders of the bench bundle: tract (criterion and medians, sequential
/// and concurrent) against onnxruntime in the same run.
fn bench_encoders(c: &mut Criterion, summary: &mut serde_json::Map<String, serde_json::Value>, threads: usize) {
    let encoders = std::env::var("VAT_CMR_BENCH_ENCODERS").map_or(true, |v| v != "0");
    if let Some(models) = bench_models().filter(|_| encoders) {
        let set = BundleSet::load(&models).expect("bench bundles load");
        let b = &set.bundles[0];
        let mut paths = Vec::new();
        let mut inputs = Vec::new();
        for m in Modality::ALL {
            let Some(spec) = b.input_spec(m) else { continue };
            let n = match spec {
                InputSpec::Image(i) => 3 * i.height * i.width,
                InputSpec::Audio(a) => a.window_samples,
            };
            let x: Vec<f32> = random_rows(n.div_ceil(DIM), 3)[..n].to_vec();
            c.bench_function(&format!("tract/{}/{m}", b.name()), |bch| bch.iter(|| b.encode(m, black_box(&x)).unwrap()));
            paths.push(b.dir.join(&b.manifest.encoders[&m].file));
            inputs.push((m, x));
        }
        let tract: Vec<f64> = inputs.iter().map(|(m, x)| median(|| drop(b.encode(*m, x).unwrap()), 30)).collect();
        let concurrent = median(
            || {
                inputs.par_iter().for_each(|(m, x)| drop(b.encode(*m, x).unwrap()));
            },
            30,
        );
        let ort = python().and_then(|py| {
            let mut cmd = Command::new(py);
            cmd.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/ort_bench.py")).args(["1", "30"]).args(&paths);
            let out = cmd.output().ok()?;
            serde_json::from_slice::<serde_json::Value>(&out.stdout).ok()
        });
        println!("\nencoder latency (median, batch 1, one thread each), bundle {}:", b.name());
        println!("{:<8} {:>12} {:>14} {:>8}", "encoder", "tract ms", "onnxruntime ms", "ratio");
        let mut ort_sum = 0.0;
        for ((m, _), (t, p)) in inputs.iter().zip(tract.iter().zip(&paths)) {
            let o = ort.as_ref().and_then(|v| v[p.to_str().unwrap()].as_f64());
            ort_sum += o.unwrap_or(f64::NAN);
            let ratio = o.map(|o| t / o);
            println!("{:<8} {:>12.3} {:>14} {:>8}", m.name(), t * 1e3, o.map_or("n/a".into(), |o| format!("{:.3}", o * 1e3)),
                ratio.map_or("n/a".into(), |r| format!("{r:.2}")));
            summary.insert(format!("encoder/{m}"), serde_json::json!({"tract_s": t, "onnxruntime_s": o, "ratio": ratio}));
        }
        let seq: f64 = tract.iter().sum();
        println!("all three: tract sequential {:.3} ms, tract concurrent ({threads} threads) {:.3} ms, onnxruntime sequential {:.3} ms",
            seq * 1e3, concurrent * 1e3, ort_sum * 1e3);
        summary.insert("encoders/all".into(), serde_json::json!({"tract_sequential_s": seq, "tract_concurrent_s": concurrent, "onnxruntime_sequential_s": ort_sum}));
    } else {
        println!("encoder benchmark skipped (VAT_CMR_BENCH_ENCODERS=0, or no VAT_CMR_BENCH_MODELS and no Python venv to export one)");
    }

}

fn main() {
    let mut c = Criterion::default().sample_size(10).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3)).configure_from_args();
    let mut summary = serde_json::Map::new();
    let threads = rayon::current_num_threads();
    println!("rayon threads: {threads}");

    bench_encoders(&mut c, &mut summary, threads);

    // ---- search ----
    let sizes: Vec<usize> = std::env::var("VAT_CMR_BENCH_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![1_000, 100_000, 1_000_000]);
    let faiss = python().and_then(|py| {
        let out = Command::new(py)
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/faiss_bench.py"))
            .args([DIM, K, BATCH, 20].map(|v| v.to_string()))
            .args(sizes.iter().map(|n| n.to_string()))
            .output()
            .ok()?;
        serde_json::from_slice::<serde_json::Value>(&out.stdout).ok()
    });
    println!("\nexact search, {DIM}-d f32, k = {K} (medians):");
    println!("{:>9} {:>11} {:>11} {:>8} {:>11} {:>9} | {:>11} {:>11} {:>8}", "entries", "single ms", "faiss ms", "ratio", "floor ms", "/floor", "batch64 ms", "faiss ms", "ratio");
    for &n in &sizes {
        let g = EmbeddingMatrix::from_rows(DIM, random_rows(n, n as u64)).unwrap();
        let q = random_rows(1, 7);
        let qb = random_rows(BATCH, 8);
        let mut group = c.benchmark_group(format!("search/{n}"));
        group.bench_function("single", |bch| bch.iter(|| g.search(black_box(&q), K).unwrap()));
        group.bench_function("batch64", |bch| bch.iter(|| g.search_batch(black_box(&qb), K).unwrap()));
        group.finish();
        let iters = if n >= 1_000_000 { 15 } else { 50 };
        let (single, floor) = interleaved(|| drop(g.search(&q, K).unwrap()), || read_pass(g.as_slice()), iters);
        let batch = median(|| drop(g.search_batch(&qb, K).unwrap()), iters.min(15));
        let bw = (n * DIM * 4) as f64 / floor;
        let f = faiss.as_ref().map(|v| (v[n.to_string()]["single"].as_f64(), v[n.to_string()]["batch"].as_f64()));
        let (fs, fb) = f.unwrap_or((None, None));
        let fmt = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{:.3}", v * 1e3));
        let rat = |a: f64, b: Option<f64>| b.map_or("n/a".to_string(), |b| format!("{:.2}", a / b));
        println!("{:>9} {:>11.3} {:>11} {:>8} {:>11.3} {:>9.2} | {:>11.3} {:>11} {:>8}", n, single * 1e3, fmt(fs), rat(single, fs),
            floor * 1e3, single / floor, batch * 1e3, fmt(fb), rat(batch, fb));
        summary.insert(format!("search/{n}"), serde_json::json!({"single_s": single, "faiss_single_s": fs, "batch64_s": batch,
            "faiss_batch64_s": fb, "bandwidth_bytes_per_s": bw, "floor_s": floor, "single_over_floor": single / floor}));
    }
    if let Some(f) = &faiss {
        println!("faiss threads: {}", f["threads"]);
    }
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/retrieval-bench.json");
    let _ = std::fs::create_dir_all(out.parent().unwrap());
    let _ = std::fs::write(&out, serde_json::to_vec_pretty(&serde_json::Value::Object(summary)).unwrap());
    c.final_summary();
}
