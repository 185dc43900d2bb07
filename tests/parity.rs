//! Parity: tract's outputs equal onnxruntime's on the same ONNX files and
//! inputs (max abs difference 1e-4), for every encoder, the fusion and the
//! projector of every bundle. Inputs are the Rust-preprocessed samples of
//! the generated dataset when /root/.cache/vat-cmr/data/small (or
//! $VAT_CMR_DATA) exists, else synthetic sensor data. Bundles are the
//! committed tiny ones plus those in $VAT_CMR_MODELS when set. Needs the
//! project venv with onnxruntime ($VAT_CMR_PYTHON); skips, saying so, without it.

mod util;

use std::path::{Path, PathBuf};
use std::process::Command;

use vat_cmr::bundle::{BundleSet, InputSpec};
use vat_cmr::preprocess::audio::WindowStart;
use vat_cmr::retrieval::config::Modality;
use vat_cmr::retrieval::pipeline::SensorData;
use vat_cmr::split::DatasetSplit;

const TOLERANCE: f32 = 1e-4;

fn samples() -> Vec<SensorData> {
    let dir = std::env::var_os("VAT_CMR_DATA").map(PathBuf::from).unwrap_or_else(|| "/root/.cache/vat-cmr/data/small".into());
    if let Ok(split) = DatasetSplit::open(&dir, "test") {
        eprintln!("parity on generated samples from {}", dir.display());
        let step = (split.samples.len() / 4).max(1);
        return split.samples.iter().step_by(step).take(4).map(|s| SensorData::from_bytes(&s.read().unwrap()).unwrap()).collect();
    }
    eprintln!("parity on synthetic samples ({} has no dataset)", dir.display());
    (0..4)
        .map(|i| SensorData {
            vision: Some(util::image(i, i as u64, 64)),
            touch: Some(util::image(i + 3, i as u64 + 9, 64)),
            audio: Some((util::audio(i, i as u64, 44100, 1.0), 44100)),
        })
        .collect()
}

fn write_f32(path: &Path, v: &[f32]) {
    std::fs::write(path, v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>()).unwrap();
}

fn read_f32(path: &Path) -> Vec<f32> {
    std::fs::read(path).unwrap().chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect()
}

struct Case {
    label: String,
    tract: Vec<f32>,
    out: PathBuf,
}

#[test]
fn tract_matches_onnxruntime_on_every_model() {
    let Some(python) = util::python() else {
        eprintln!("SKIPPED tract_matches_onnxruntime_on_every_model: no Python venv (set VAT_CMR_PYTHON or create /root/.cache/vat-cmr/venv)");
        return;
    };
    let mut sets = vec![BundleSet::load(&util::bundles_dir()).unwrap()];
    if let Some(m) = std::env::var_os("VAT_CMR_MODELS") {
        sets.push(BundleSet::load(Path::new(&m)).unwrap());
    }
    let data = samples();
    let tmp = tempfile::tempdir().unwrap();
    let mut runs = Vec::new();
    let mut cases = Vec::new();
    let mut n = 0;
    let mut file = |v: &[f32]| {
        n += 1;
        let p = tmp.path().join(format!("{n}.f32"));
        write_f32(&p, v);
        p
    };
    for set in &sets {
        for b in &set.bundles {
            for (si, s) in data.iter().enumerate() {
                let mut feats = std::collections::BTreeMap::new();
                for m in Modality::ALL {
                    let Some(spec) = b.input_spec(m) else { continue };
                    let x = s.tensor(m, spec, WindowStart::Beginning).unwrap();
                    let shape = match spec {
                        InputSpec::Image(i) => vec![1, 3, i.height, i.width],
                        InputSpec::Audio(a) => vec![1, 1, a.window_samples],
                    };
                    let f = b.encode(m, &x).unwrap();
                    let out = file(&[]);
                    runs.push(serde_json::json!({"model": b.dir.join(&b.manifest.encoders[&m].file),
                        "inputs": {"x": {"shape": shape, "file": file(&x)}}, "out": out}));
                    cases.push(Case { label: format!("{} {m} sample {si}", b.name()), tract: f.clone(), out });
                    feats.insert(m, f);
                }
                let dim = b.manifest.feature_dim;
                if let Some(fu) = &b.manifest.fusion {
                    let (fa, fb) = (&feats[&fu.pair[0].min(fu.pair[1])], &feats[&fu.pair[0].max(fu.pair[1])]);
                    let y = b.fuse(fa, fb).unwrap();
                    let out = file(&[]);
                    runs.push(serde_json::json!({"model": b.dir.join(&fu.file),
                        "inputs": {"a": {"shape": [1, dim], "file": file(fa)}, "b": {"shape": [1, dim], "file": file(fb)}}, "out": out}));
                    cases.push(Case { label: format!("{} fusion sample {si}", b.name()), tract: y, out });
                }
                for (m, f) in &feats {
                    let y = b.project(f).unwrap();
                    let out = file(&[]);
                    runs.push(serde_json::json!({"model": b.dir.join(&b.manifest.projector.file),
                        "inputs": {"x": {"shape": [1, dim], "file": file(f)}}, "out": out}));
                    cases.push(Case { label: format!("{} projector({m}) sample {si}", b.name()), tract: y, out });
                }
            }
        }
    }
    let spec = tmp.path().join("spec.json");
    std::fs::write(&spec, serde_json::to_vec(&serde_json::json!({ "runs": runs })).unwrap()).unwrap();
    let out = Command::new(&python).arg(util::fixtures().join("ort_run.py")).arg(&spec).output().unwrap();
    assert!(out.status.success(), "onnxruntime helper failed: {}", String::from_utf8_lossy(&out.stderr));
    let mut worst = 0f32;
    for c in &cases {
        let ort = read_f32(&c.out);
        assert_eq!(ort.len(), c.tract.len(), "{}", c.label);
        let d = ort.iter().zip(&c.tract).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
        assert!(d <= TOLERANCE, "{}: max abs difference {d}", c.label);
        worst = worst.max(d);
    }
    eprintln!("parity: {} model runs, worst max abs difference {worst:e}", cases.len());
    assert!(!cases.is_empty());
}
