//! `vat-cmr eval` (tract embeddings, Rust metrics) against an independent
//! Python evaluation of the same bundle files (onnxruntime, PIL/scipy
//! preprocessing, `vatcmr.metrics`): MAP@5 and mAP of all twelve
//! configurations within 0.005 on a small generated split.

use std::process::Command;

#[test]
fn rust_eval_matches_the_python_evaluation_within_0_005() {
    let Some(python) = crate::util::venv_python() else {
        eprintln!("SKIP: no Python venv (scripts/setup.sh makes it)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let run = |c: &mut Command| drop(crate::util::run_ok(c));
    // 10 train and 5 test samples of each of the 20 objects.
    run(crate::util::vat_cmr().args(["dataset", "generate", "--out"]).arg(&data).args(["--train", "200", "--val", "0", "--test", "100", "--seed", "7"]));
    let models = concat!(env!("CARGO_MANIFEST_DIR"), "/onnx/models");
    let (rs, py) = (dir.path().join("rs.json"), dir.path().join("py.json"));
    run(crate::util::vat_cmr().args(["eval", "--data"]).arg(&data).args(["--models", models, "--out"]).arg(&rs));
    run(Command::new(&python).args(["-m", "vatcmr_train.eval_bundles", "--data"]).arg(&data).args(["--models", models, "--out"]).arg(&py).current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/onnx")));
    let read = |p: &std::path::Path| -> serde_json::Map<String, serde_json::Value> { serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap() };
    let (rs, py) = (read(&rs), read(&py));
    assert_eq!(rs.len(), 12, "{rs:?}");
    assert_eq!(rs.keys().collect::<Vec<_>>(), py.keys().collect::<Vec<_>>());
    let mut worst = 0.0f64;
    for (c, r) in &rs {
        for key in ["map_at_5", "map"] {
            let (a, b) = (r[key].as_f64().unwrap(), py[c][key].as_f64().unwrap());
            assert!((a - b).abs() <= 0.005, "{c} {key}: Rust {a:.4}, Python {b:.4}");
            assert!(a > 0.5, "{c} {key} = {a}: the shipped models should retrieve");
            worst = worst.max((a - b).abs());
        }
    }
    eprintln!("worst |Rust - Python| = {worst:.4}");
}
