//! `vat-cmr eval` (tract embeddings, Rust metrics) against an independent
//! Python evaluation of the same bundle files (onnxruntime, PIL/scipy
//! preprocessing, `vatcmr.metrics`): MAP@5 (both normalisers), Recall@1 and
//! mAP of all twelve configurations within 0.005 on a small generated split,
//! and with four objects held out as unknowns, the open-set AUROC within 0.01
//! and FPR at 95% TPR within one unknown query.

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
    let models = crate::util::paper_models();   // trained on these 20 objects
    let read = |p: &std::path::Path| -> serde_json::Map<String, serde_json::Value> { serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap() };
    let evaluate = |unknown: &str| {
        let (rs, py) = (dir.path().join(format!("rs{unknown}.json")), dir.path().join(format!("py{unknown}.json")));
        run(crate::util::vat_cmr().args(["eval", "--data"]).arg(&data).arg("--models").arg(&models).args(["--unknown-objects", unknown, "--out"]).arg(&rs));
        run(Command::new(&python)
            .args(["-m", "vatcmr_train", "eval_bundles", "--data"])
            .arg(&data)
            .arg("--models").arg(&models).args(["--unknown-objects", unknown, "--out"])
            .arg(&py)
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/onnx")));
        (read(&rs), read(&py))
    };
    let (rs, py) = evaluate("0");
    assert_eq!(rs.len(), 12, "{rs:?}");
    assert_eq!(rs.keys().collect::<Vec<_>>(), py.keys().collect::<Vec<_>>());
    let mut worst = 0.0f64;
    for (c, r) in &rs {
        for key in ["map_at_5", "map_at_5_ref", "recall_at_1", "map"] {
            let (a, b) = (r[key].as_f64().unwrap(), py[c][key].as_f64().unwrap());
            assert!((a - b).abs() <= 0.005, "{c} {key}: Rust {a:.4}, Python {b:.4}");
            assert!(a > 0.5, "{c} {key} = {a}: the paper-catalogue models should retrieve");
            worst = worst.max((a - b).abs());
        }
        assert!(r.get("open_set").is_none(), "no unknowns asked for");
    }
    eprintln!("worst |Rust - Python| = {worst:.4}");

    // The last four objects by id (wood_*, steel_mug) as unknowns: 16 x 5 known and 4 x 5 unknown queries.
    let (rs, py) = evaluate("4");
    for (c, r) in &rs {
        let (ro, po) = (&r["open_set"], &py[c]["open_set"]);
        assert_eq!((ro["known_queries"].as_u64(), ro["unknown_queries"].as_u64()), (Some(80), Some(20)), "{c}");
        for (score, rust, python) in [("nearest_distance", ro, &po["nearest_distance"]), ("margin", &ro["margin"], &po["margin"])] {
            let (a, b) = (rust["auroc"].as_f64().unwrap(), python["auroc"].as_f64().unwrap());
            assert!((a - b).abs() <= 0.01, "{c} {score} AUROC: Rust {a:.4}, Python {b:.4}");
            assert!((0.0..=1.0).contains(&a));
            let (a, b) = (rust["fpr_at_95_tpr"].as_f64().unwrap(), python["fpr_at_95_tpr"].as_f64().unwrap());
            assert!((a - b).abs() <= 0.051, "{c} {score} FPR@95: Rust {a:.4}, Python {b:.4}");
        }
        let (a, b) = (r["map_at_5"].as_f64().unwrap(), py[c]["map_at_5"].as_f64().unwrap());
        assert!((a - b).abs() <= 0.005, "{c} map_at_5 over known queries: Rust {a:.4}, Python {b:.4}");
    }
}
