//! Parity: tract's outputs equal onnxruntime's on the same ONNX files and
//! inputs (max abs difference 1e-4), for every encoder, the fusion and the
//! projector of every bundle. Inputs are Rust-preprocessed samples rendered
//! by the dataset generator. Bundles are the committed tiny test ones, the
//! shipped models in onnx/models and onnx/models/paper, and those in $VAT_CMR_MODELS when set. Needs the
//! project venv with onnxruntime ($VAT_CMR_VENV); skips, saying so, without it
//! (fails instead under scripts/test.sh).

use std::path::{Path, PathBuf};
use std::process::Command;

use vat_cmr::bundle::BundleSet;
use vat_cmr::preprocess::InputSpec;
use vat_cmr::preprocess::audio::{AudioSamples, WindowStart};
use vat_cmr::modality::Modality;
use vat_cmr::pipeline::SensorData;

const TOLERANCE: f32 = 1e-4;

/// Real generated samples: four objects of the default catalogue rendered by
/// the dataset generator at its default settings.
fn samples() -> Vec<SensorData> {
    let objects = vat_cmr::dataset::catalogue();
    let opts = vat_cmr::dataset::RenderOptions::default();
    [0usize, 6, 13, 17]
        .iter()
        .map(|&i| {
            let s = vat_cmr::dataset::render_sample(&objects[i], 0, vat_cmr::dataset::Split::Test, i as u64, &opts);
            SensorData { vision: Some(s.vision), touch: Some(s.touch), audio: Some(AudioSamples { samples: s.audio, sample_rate_hz: opts.sample_rate_hz }), touch_more: Vec::new() }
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
    let Some(python) = crate::util::venv_python() else {
        eprintln!("SKIPPED tract_matches_onnxruntime_on_every_model: no Python venv (set VAT_CMR_VENV or run onnx/install.sh)");
        return;
    };
    let mut sets = vec![BundleSet::load(&crate::util::bundles_dir()).unwrap()];
    // the open-world default, the paper-catalogue and the robot-sensing bundles
    for shipped in ["onnx/models", "onnx/models/paper", "onnx/models/robust"].map(|d| Path::new(env!("CARGO_MANIFEST_DIR")).join(d)) {
        let has_bundles = std::fs::read_dir(&shipped).map(|d| d.flatten().any(|e| e.path().join("bundle.json").exists())).unwrap_or(false);
        if has_bundles {
            sets.push(BundleSet::load(&shipped).expect("the shipped models load"));
        }
    }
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
    let out = Command::new(&python).arg(crate::util::fixtures().join("ort_run.py")).arg(&spec).output().unwrap();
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
