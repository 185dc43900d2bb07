//! `vat-cmr bag record-sim | eval` end to end, on bags this project writes and
//! on the same recording re-written by an independent implementation (Python
//! `rosbags`: its own CDR serializer and its own MCAP and sqlite3 writers).

use std::path::{Path, PathBuf};

use crate::util::{paper_models, run_ok, vat_cmr};

/// A synthetic gallery (2 train samples of each catalogue object) with the paper-catalogue models.
fn gallery(dir: &Path) -> PathBuf {
    let g = dir.join("gallery.db");
    run_ok(vat_cmr().args(["gallery", "build", "--per-object", "2", "--models"]).arg(paper_models()).arg("--out").arg(&g));
    g
}

fn record(dir: &Path) -> PathBuf {
    let bag = dir.join("sim_bag");
    run_ok(vat_cmr().args(["bag", "record-sim"]).arg(&bag).args([
        "--objects", "steel_pan", "ceramic_mug", "glass_bottle", "wood_bowl", "--duration-s", "12", "--camera-hz", "10", "--camera-size", "320x240",
    ]));
    bag
}

fn eval(bag: &Path, g: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let stdout = run_ok(vat_cmr().args(["bag", "eval"]).arg(bag).arg("--models").arg(paper_models()).arg("--gallery").arg(g).arg("--out").arg(out).arg("--json").args(extra));
    serde_json::from_str(&stdout).expect("--json summary")
}

fn score(s: &serde_json::Value, config: &str, field: &str) -> f64 {
    s["summary"]["scores"][config][field].as_f64().unwrap_or_else(|| panic!("no {field} for {config} in {s}"))
}

/// The JSON lines without their timings.
fn results(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("inference_ms");
            v
        })
        .collect()
}

#[test]
fn recorded_streams_are_retrieved_alike_from_our_bag_and_from_rosbags_rewrites() {
    let dir = tempfile::tempdir().unwrap();
    let g = gallery(dir.path());
    let ours = record(dir.path());
    let jsonl = |name: &str| dir.path().join(format!("{name}.jsonl"));
    let s = eval(&ours, &g, &jsonl("ours"), &["--trigger", "onset"]);
    // 4 objects x 3 s: one contact and one impact each, vision at 1 Hz of log
    // time (12 s of frames, 12 or 13 by float rounding of the last frame's time).
    for (c, n) in [("touch->vision+audio", 4..=4), ("audio->vision+touch", 4..=4), ("vision->touch+audio", 12..=13)] {
        assert!(n.contains(&(score(&s, c, "queries") as usize)), "{c}: {s}");
        assert_eq!(score(&s, c, "with_truth"), score(&s, c, "queries"), "{c}: {s}");
        assert!(score(&s, c, "accuracy") >= 0.75, "{c}: {s}");
        assert!(score(&s, c, "map_at_k") >= 0.7, "{c}: {s}");
    }
    let lines: Vec<String> = std::fs::read_to_string(jsonl("ours")).unwrap().lines().map(String::from).collect();
    assert_eq!(lines.len() as f64, ["touch->vision+audio", "audio->vision+touch", "vision->touch+audio"].iter().map(|c| score(&s, c, "queries")).sum::<f64>());
    let first: serde_json::Value = serde_json::from_str(&lines[0]).unwrap();
    assert_eq!(first["object_ids"].as_array().unwrap().len(), 5);
    assert!(first["truth"].is_string() && first["stamp_ns"].as_i64().unwrap() > 0);

    // The same recording, re-serialized and re-written by rosbags: the same retrievals.
    for storage in ["mcap-zstd", "sqlite3"] {
        let theirs = dir.path().join(format!("rosbags_{storage}"));
        if crate::util::run_fixture(&["rewrite", ours.to_str().unwrap(), theirs.to_str().unwrap(), storage]).is_none() {
            return;
        }
        let t = eval(&theirs, &g, &jsonl(storage), &["--trigger", "onset"]);
        assert_eq!(t["summary"]["scores"], s["summary"]["scores"], "{storage}");
        assert_eq!(results(&jsonl(storage)), results(&jsonl("ours")), "{storage}: per-query results differ");
    }
}

#[test]
fn every_message_mode_truth_file_and_results_bag() {
    let dir = tempfile::tempdir().unwrap();
    let g = gallery(dir.path());
    let bag = dir.path().join("one");
    run_ok(vat_cmr().args(["bag", "record-sim"]).arg(&bag).args(["--objects", "iron_pot", "--duration-s", "3", "--camera-hz", "5", "--tactile-hz", "5", "--camera-size", "160x120"]));
    // Truth from a file overrides the topic: a wrong truth makes every answer wrong.
    let truth = dir.path().join("truth.csv");
    std::fs::write(&truth, "time_ns,object_id\n0,steel_pan\n").unwrap();
    let rec = dir.path().join("results_bag");
    let s = eval(&bag, &g, &dir.path().join("a.jsonl"), &["--config", "vision->touch", "--truth", truth.to_str().unwrap(), "--record", rec.to_str().unwrap()]);
    assert_eq!(score(&s, "vision->touch", "queries") as usize, 15, "every camera frame is a query: {s}");
    assert_eq!(score(&s, "vision->touch", "accuracy"), 0.0, "{s}");
    let s = eval(&bag, &g, &dir.path().join("b.jsonl"), &["--config", "vision->touch"]);
    assert_eq!(score(&s, "vision->touch", "accuracy"), 1.0, "{s}");
    // The results bag opens in our reader and in rosbags.
    let b = vat_cmr::bag::Bag::open(&rec).unwrap();
    let msgs: Vec<_> = b.messages().collect::<Result<_, _>>().unwrap();
    assert_eq!(msgs.len(), 15);
    assert!(msgs.iter().all(|m| &*m.type_name == "vat_cmr_msgs/msg/RetrievalResult"));
    let read = dir.path().join("read.json");
    if crate::util::run_fixture(&["read", rec.to_str().unwrap(), read.to_str().unwrap()]).is_some() {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(read).unwrap()).unwrap();
        assert_eq!(v["message_count"], 15);
        assert_eq!(v["messages"][0]["matches"][0][0], "iron_pot");
    }
}

#[test]
fn a_corrupt_chunk_is_an_error_on_the_fast_path_too() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("c");
    run_ok(vat_cmr().args(["bag", "record-sim"]).arg(&bag).args(["--objects", "iron_pot", "--duration-s", "2", "--camera-size", "160x120"]));
    let ok = run_ok(vat_cmr().args(["bag", "eval"]).arg(&bag).arg("--decode-only"));
    assert!(ok.contains("decoded"), "{ok}");
    let file = std::fs::read_dir(&bag).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "mcap")).unwrap();
    let mut bytes = std::fs::read(&file).unwrap();
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0x5a;
    }
    std::fs::write(&file, bytes).unwrap();
    for args in [&["--decode-only"][..], &["--gallery", "/nonexistent-is-never-opened"][..]] {
        let out = vat_cmr().args(["bag", "eval"]).arg(&bag).args(args).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && !err.contains("panicked"), "{args:?}: {err}");
        if args[0] == "--decode-only" {
            assert!(err.contains("MCAP") || err.contains("mcap"), "{err}");
        }
    }
}

#[test]
fn bad_arguments_and_bags_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let missing = vat_cmr().args(["bag", "eval"]).arg(dir.path().join("nope")).output().unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("nope"), "{}", String::from_utf8_lossy(&missing.stderr));
    let bad_truth = dir.path().join("t.csv");
    std::fs::write(&bad_truth, "12,steel_pan\nnot a line\n").unwrap();
    let out = vat_cmr().args(["bag", "eval", "x", "--truth"]).arg(&bad_truth).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains(":2: expected `time_ns,object_id`"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = vat_cmr().args(["bag", "eval", "x", "--trigger", "sometimes"]).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("expected every or onset"));
    let out = vat_cmr().args(["bag", "record-sim"]).arg(dir.path().join("r")).args(["--objects", "unicorn"]).output().unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("unknown object `unicorn`"), "{}", String::from_utf8_lossy(&out.stderr));
}

/// Every file of a bag directory, by name, with its bytes.
fn bag_files(bag: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(bag).unwrap().flatten().map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).unwrap())).collect();
    v.sort();
    v
}

#[test]
fn simulated_sensors_sense_under_condition_knobs_and_refuse_a_bad_one() {
    let dir = tempfile::tempdir().unwrap();
    let record = |name: &str, extra: &[&str]| {
        std::fs::create_dir(dir.path().join(name)).unwrap();
        let bag = dir.path().join(name).join("bag");
        run_ok(vat_cmr().args(["bag", "record-sim"]).arg(&bag).args(["--objects", "steel_pan", "--duration-s", "3", "--camera-hz", "2", "--tactile-hz", "2", "--camera-size", "64x48"]).args(extra));
        bag_files(&bag)
    };
    let (a, again) = (record("a", &[]), record("b", &[]));
    let side = record("c", &["--condition", "touch.contact_elevation_deg=20"]);
    assert_eq!(a, again, "the same arguments give the same bag");
    assert_ne!(a, side, "a grasp on the side is another recording");
    let out = dir.path().join("bad").to_str().unwrap().to_string();
    for cmd in [vec!["bag", "record-sim", out.as_str()], vec!["sim"], vec!["demo"]] {
        let o = vat_cmr().args(&cmd).args(["--condition", "camera.zoom=2"]).output().unwrap();
        assert!(!o.status.success(), "{cmd:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("unknown condition knob `camera.zoom`"), "{cmd:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
    assert!(!Path::new(&out).exists(), "nothing is recorded for a bad knob");
}

/// `demo --object-seed/--first` (amendment 20's demo gate shows disjoint
/// groups of one seed's objects): objects past the catalogue's end, or
/// counts that overflow, are refused with a clear error before the node starts.
#[test]
fn the_demo_refuses_objects_past_the_catalogues_end() {
    for (args, want) in [
        (vec!["--first", "18446744073709551615"], "add up to more objects than there are"),
        (vec!["--first", "100000000", "--object-seed", "11"], "--first 100000000 and 10 objects after it"),
        (vec!["--enrol", "0"], "must be positive"),
    ] {
        let o = vat_cmr().arg("demo").args(&args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked") && !String::from_utf8_lossy(&o.stdout).contains("enrolling"), "{args:?}: {err}");
    }
}

/// `bag record-sim --world`: objects of the default models' world, sensed
/// under its conditions; `bag eval` of it on the default models and their
/// default gallery (the same world's object seed 9) queries each press and its
/// sound once with `query_window_s` (issue 30), and apart without it.
#[test]
fn a_recording_of_world_objects_is_queried_one_event_at_a_time_with_query_window_s() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("world_bag");
    run_ok(vat_cmr().args(["bag", "record-sim"]).arg(&bag).args(["--world", "graded", "--world-objects", "3", "--duration-s", "9", "--camera-hz", "5", "--camera-size", "320x240"]));
    let count = |window: &str| -> std::collections::BTreeMap<String, Vec<String>> {
        let params = dir.path().join(format!("window_{window}.yaml"));
        std::fs::write(&params, format!("/**:\n  ros__parameters:\n    query_window_s: {window}\n    vision_configuration: ''\n")).unwrap();
        let out = dir.path().join(format!("window_{window}.jsonl"));
        run_ok(vat_cmr().args(["bag", "eval"]).arg(&bag).args(["--trigger", "onset", "--params-file"]).arg(&params).arg("--out").arg(&out).env("VAT_CMR_CACHE", dir.path()));
        let mut by: std::collections::BTreeMap<String, Vec<String>> = Default::default();
        for r in results(&out) {
            let config = r["configuration"].as_str().unwrap().to_string();
            by.entry(config).or_default().push(r["truth"].as_str().unwrap_or_default().to_string());
        }
        by
    };
    let apart = count("0.0");
    let names: Vec<&String> = apart.keys().collect();
    assert_eq!(names, ["audio->vision+touch", "touch->vision+audio"], "{apart:?}");
    assert!(apart.values().all(|t| t.len() == 3), "one contact and one impact per object: {apart:?}");
    let together = count("1.0");
    assert_eq!(together.keys().collect::<Vec<_>>(), ["touch+audio->vision"], "{together:?}");
    let truth = &together["touch+audio->vision"];
    assert_eq!(truth.len(), 3);
    assert!(truth.iter().all(|t| t.starts_with("s9_")), "the world's objects of seed 9: {truth:?}");
}
