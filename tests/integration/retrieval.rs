//! Integration tests of the retrieval core on the committed tiny bundles and
//! a synthetic dataset: bundle loading and its errors, the query pipeline,
//! the stored gallery (build, reopen, enrol, refusals) and evaluation.

use std::collections::BTreeMap;
use std::path::Path;

use vat_cmr::bundle::{Bundle, BundleError, BundleSet};
use vat_cmr::eval::{self, ap_at_k, average_precision};
use vat_cmr::enrol::{build::build, EnrolError};
use vat_cmr::gallery::{Gallery, GalleryError};
use vat_cmr::preprocess::audio::{AudioSamples, WindowStart};
use vat_cmr::modality::{Configuration, Modality, Side};
use vat_cmr::pipeline::{embed_query, embed_sides, query, side_keys, SensorData};
use vat_cmr::search::EmbeddingMatrix;
use vat_cmr::dataset::split::DatasetSplit;

fn load_all() -> BundleSet {
    BundleSet::load(&crate::util::bundles_dir()).unwrap()
}

fn sensor(object: usize, seed: u64) -> SensorData {
    SensorData {
        vision: Some(crate::util::image(object, seed, 48)),
        touch: Some(crate::util::image(object + 7, seed + 1, 48)),
        audio: Some(AudioSamples { samples: crate::util::audio(object, seed + 2, 22050, 0.3), sample_rate_hz: 22050 }),
        touch_more: Vec::new(),
    }
}

// ---------- bundles ----------

#[test]
fn the_three_tiny_bundles_serve_all_twelve_configurations() {
    let set = load_all();
    assert_eq!(set.bundles.iter().map(|b| b.name()).collect::<Vec<_>>(), ["tiny_ta", "tiny_va", "tiny_vt"]);
    assert_eq!(set.configurations(), Configuration::all());
    let c: Configuration = "audio->vision+touch".parse().unwrap();
    assert_eq!(set.for_configuration(c).unwrap().name(), "tiny_vt");
    // single-modality configurations go to the first bundle in name order
    let c: Configuration = "vision->touch".parse().unwrap();
    assert_eq!(set.for_configuration(c).unwrap().name(), "tiny_ta");
}

#[test]
fn embeddings_are_unit_length_and_depend_on_the_input() {
    let set = load_all();
    for c in Configuration::all() {
        let a = embed_query(&set, c, &sensor(1, 1), WindowStart::Beginning).unwrap();
        let b = embed_query(&set, c, &sensor(2, 5), WindowStart::Beginning).unwrap();
        assert_eq!(a.len(), 200);
        let norm = a.iter().map(|v| v * v).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-4, "{c}: norm {norm}");
        let diff = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
        assert!(diff > 1e-4, "{c}: the embedding ignores the input");
        // the same input twice gives the same embedding (plans are reused)
        let again = embed_query(&set, c, &sensor(1, 1), WindowStart::Beginning).unwrap();
        assert_eq!(a, again);
    }
}

/// Several fingers' frames (issue 31): the query is the mean of the
/// queries with each frame alone, back at unit length; a query without touch
/// ignores them.
#[test]
fn a_query_with_several_touch_frames_is_the_mean_of_each_frames_query() {
    let set = load_all();
    let (one, other) = (sensor(1, 1), sensor(3, 9));
    let both = SensorData { touch_more: vec![other.touch.clone().unwrap()], ..one.clone() };
    for c in Configuration::all() {
        let got = embed_query(&set, c, &both, WindowStart::Beginning).unwrap();
        if !c.query.contains(vat_cmr::modality::Modality::Touch) {
            assert_eq!(got, embed_query(&set, c, &one, WindowStart::Beginning).unwrap(), "{c}");
            continue;
        }
        let a = embed_query(&set, c, &one, WindowStart::Beginning).unwrap();
        let b = embed_query(&set, c, &SensorData { touch: other.touch.clone(), ..one.clone() }, WindowStart::Beginning).unwrap();
        let mean: Vec<f32> = a.iter().zip(&b).map(|(x, y)| (x + y) / 2.0).collect();
        let n = mean.iter().map(|v| v * v).sum::<f32>().sqrt();
        let diff = got.iter().zip(&mean).map(|(g, m)| (g - m / n).abs()).fold(0f32, f32::max);
        assert!(diff < 1e-5, "{c}: {diff}");
    }
}

#[test]
fn a_query_without_its_modality_is_a_typed_error() {
    let set = load_all();
    let c: Configuration = "audio->vision".parse().unwrap();
    let data = SensorData { audio: None, ..sensor(0, 0) };
    let err = embed_query(&set, c, &data, WindowStart::Onset).unwrap_err();
    assert!(err.to_string().contains("audio"), "{err}");
}

fn tmp_bundle(name: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let t = tempfile::tempdir().unwrap();
    let d = t.path().join(name);
    crate::util::copy_dir(&crate::util::bundles_dir().join(name), &d);
    (t, d)
}

#[test]
fn a_missing_model_file_is_named() {
    let (_t, d) = tmp_bundle("tiny_vt");
    std::fs::remove_file(d.join("fusion.onnx")).unwrap();
    match Bundle::load(&d) {
        Err(BundleError::Missing { file }) => assert!(file.ends_with("fusion.onnx")),
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_file_that_differs_from_its_manifest_hash_is_refused() {
    let (_t, d) = tmp_bundle("tiny_vt");
    let mut bytes = std::fs::read(d.join("audio.onnx")).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(d.join("audio.onnx"), bytes).unwrap();
    let err = Bundle::load(&d).unwrap_err();
    assert!(matches!(&err, BundleError::HashMismatch { file, .. } if file.ends_with("audio.onnx")), "{err:?}");
    assert!(err.to_string().contains("audio.onnx"));
}

#[test]
fn a_corrupt_model_is_a_model_error_naming_the_file() {
    let (_t, d) = tmp_bundle("tiny_vt");
    std::fs::write(d.join("touch.onnx"), b"this is not protobuf at all \xff\xff\xff").unwrap();
    crate::util::rehash(&d, "touch.onnx");
    let err = Bundle::load(&d).unwrap_err();
    assert!(matches!(&err, BundleError::Model { file, .. } if file.ends_with("touch.onnx")), "{err:?}");
}

#[test]
fn a_model_whose_shapes_do_not_match_the_manifest_is_refused() {
    // the projector outputs 200 values; the manifest claims 128
    let (_t, d) = tmp_bundle("tiny_vt");
    crate::util::edit_manifest(&d, |v| v["embedding_dim"] = 128.into());
    let err = Bundle::load(&d).unwrap_err();
    assert!(matches!(&err, BundleError::OutputShape { file, .. } if file.ends_with("projector.onnx")), "{err:?}");
    // a vision input of the wrong size
    let (_t2, d2) = tmp_bundle("tiny_vt");
    crate::util::edit_manifest(&d2, |v| v["encoders"]["vision"]["input_shape"] = serde_json::json!([1, 3, 20, 24]));
    let err = Bundle::load(&d2).unwrap_err();
    assert!(matches!(&err, BundleError::Inputs { file, .. } if file.ends_with("vision.onnx")), "{err:?}");
    // the fusion file as the projector: two inputs where one is expected
    let (_t3, d3) = tmp_bundle("tiny_vt");
    crate::util::edit_manifest(&d3, |v| v["projector"]["file"] = "fusion.onnx".into());
    assert!(matches!(Bundle::load(&d3), Err(BundleError::Inputs { file, .. }) if file.ends_with("fusion.onnx")));
}

#[test]
fn manifest_errors_are_typed() {
    let (_t, d) = tmp_bundle("tiny_vt");
    crate::util::edit_manifest(&d, |v| v["format_version"] = 2.into());
    assert!(matches!(Bundle::load(&d), Err(BundleError::FormatVersion { found: 2, .. })));
    let (_t, d) = tmp_bundle("tiny_vt");
    crate::util::edit_manifest(&d, |v| v["configurations"] = serde_json::json!(["touch->vision+audio"]));
    assert!(matches!(Bundle::load(&d), Err(BundleError::Invalid { .. })));
    let (_t, d) = tmp_bundle("tiny_vt");
    std::fs::write(d.join("bundle.json"), b"{\"format_version\": 1,").unwrap();
    assert!(matches!(Bundle::load(&d), Err(BundleError::Manifest { .. })));
    let t = tempfile::tempdir().unwrap();
    assert!(matches!(BundleSet::load(t.path()), Err(BundleError::NoBundles { .. })));
}

#[test]
fn sensing_profiles_are_checked_at_load() {
    let bad = [
        (serde_json::json!({"nominal": {"evidence_threshold": {"vision->touch": 0.5}}}), "not a profile of its own"),
        (serde_json::json!({"robot arm": {}}), "bad sensing profile name"),
        (serde_json::json!({"robot": {"evidence_threshold": {"touch->vision+audio": 0.5}}}), "does not serve"),
        (serde_json::json!({"robot": {"evidence_threshold": {"vision->touch": -1.0}}}), "finite and >= 0"),
    ];
    for (profiles, why) in bad {
        let (_t, d) = tmp_bundle("tiny_vt");
        crate::util::edit_manifest(&d, |v| v["sensing_profiles"] = profiles.clone());
        let err = Bundle::load(&d).unwrap_err();
        assert!(matches!(&err, BundleError::Invalid { reason, .. } if reason.contains(why)), "{profiles}: {err:?}");
    }
}

// ---------- pipeline ----------

#[test]
fn pipeline_ranking_matches_brute_force_over_independent_embeddings() {
    let set = load_all();
    for c in Configuration::all() {
        let (_, r) = side_keys(&set, c).unwrap();
        let mut rows = Vec::new();
        for i in 0..30 {
            rows.extend(embed_sides(&set, &[r.clone()], &sensor(i % 5, i as u64 * 3), WindowStart::Beginning).unwrap().remove(0));
        }
        let g = EmbeddingMatrix::from_rows(200, rows.clone()).unwrap();
        let data = sensor(3, 777);
        let hits = query(&set, c, &data, WindowStart::Beginning, &g, 7).unwrap();
        let q = embed_query(&set, c, &data, WindowStart::Beginning).unwrap();
        let mut want: Vec<(usize, f32)> = rows
            .chunks(200)
            .enumerate()
            .map(|(i, g)| (i, g.iter().zip(&q).map(|(a, b)| (a - b) * (a - b)).sum::<f32>().sqrt()))
            .collect();
        want.sort_by(|a, b| a.1.total_cmp(&b.1));
        assert_eq!(hits.len(), 7);
        for (h, w) in hits.iter().zip(&want) {
            assert!((h.distance - w.1).abs() < 1e-4, "{c}: {h:?} {w:?}");
        }
        assert!(hits.windows(2).all(|w| w[0].distance <= w[1].distance));
    }
}

// ---------- gallery ----------

fn built_gallery(dir: &Path) -> (BundleSet, std::path::PathBuf, std::path::PathBuf) {
    let data = dir.join("data");
    crate::util::write_dataset(&data, 4, 3);
    let set = load_all();
    let out = dir.join("gallery.db");
    build(&data, "train", &set, &out, &|_, _| {}).unwrap();
    (set, data, out)
}

#[test]
fn gallery_build_stores_every_entry_side_and_configuration() {
    let t = tempfile::tempdir().unwrap();
    let (set, data, out) = built_gallery(t.path());
    let g = Gallery::open_for(&out, &set).unwrap();
    assert_eq!(g.len(), 12);
    assert_eq!(g.configurations().len(), 12);
    let info = g.info();
    assert_eq!(info.objects, 4);
    assert_eq!(info.meta["split"], "train");
    let ds = DatasetSplit::open(&data, "train").unwrap();
    assert_eq!(info.meta["dataset_manifest_sha256"], ds.manifest_sha256);
    assert_eq!(info.bundles.len(), 3);
    // the stored embedding of an entry equals embedding its stored samples again
    let c: Configuration = "audio->vision+touch".parse().unwrap();
    let (_, r) = side_keys(&set, c).unwrap();
    let sample = g.sample(g.entries()[5].id).unwrap();
    let again = embed_sides(&set, &[r], &SensorData::from_bytes(&sample).unwrap(), WindowStart::Beginning).unwrap().remove(0);
    assert_eq!(g.side(c).unwrap().row(5), &again[..]);
    // and searching with it finds that entry first, at distance ~0
    let hits = g.search(c, &again, 3).unwrap();
    assert_eq!(hits[0].entry.id, g.entries()[5].id);
    assert!(hits[0].distance < 1e-3);
    // the samples are the dataset's bytes
    assert_eq!(sample.vision_png, std::fs::read(&ds.samples[5].vision).unwrap());
    assert!(!out.with_extension("db.partial").exists());
    // building over an existing file is refused
    assert!(matches!(build(&data, "train", &set, &out, &|_, _| {}), Err(EnrolError::Gallery(GalleryError::Exists { .. }))));
}

#[test]
fn enrolment_is_durable_and_searchable() {
    let t = tempfile::tempdir().unwrap();
    let (set, data, out) = built_gallery(t.path());
    let mut g = Gallery::open_for(&out, &set).unwrap();
    let test = DatasetSplit::open(&data, "test").unwrap();
    let mut sample = test.samples[0].read().unwrap();
    sample.object_id = "new_object".into();
    sample.label = 42;
    let id = g.enrol(&set, sample.clone(), WindowStart::Beginning).unwrap();
    assert_eq!(g.len(), 13);
    let c: Configuration = "vision->touch".parse().unwrap();
    let row = g.side(c).unwrap().row(12).to_vec();
    drop(g);
    let g = Gallery::open_for(&out, &set).unwrap();
    assert_eq!(g.len(), 13);
    assert_eq!(g.entries()[12].object_id, "new_object");
    assert_eq!(g.side(c).unwrap().row(12), &row[..]);
    assert_eq!(g.search(c, &row, 1).unwrap()[0].entry.id, id);
    // a failed enrolment stores nothing
    let mut g = g;
    let mut bad = sample.clone();
    bad.audio_wav = b"RIFF....WAVEjunk".to_vec();
    assert!(g.enrol(&set, bad, WindowStart::Beginning).is_err());
    let wrong_dims = vec![vec![0.5f32; 200]; 2];
    assert!(g.insert(&[(sample, wrong_dims)]).is_err());
    drop(g);
    assert_eq!(Gallery::open(&out).unwrap().len(), 13);
}

#[test]
fn removal_is_durable_all_or_nothing_and_never_reuses_an_id() {
    let t = tempfile::tempdir().unwrap();
    let (set, data, out) = built_gallery(t.path());
    let mut g = Gallery::open_for(&out, &set).unwrap();
    let c: Configuration = "vision->touch".parse().unwrap();
    let last = g.entries().last().unwrap().clone();
    let survivor = g.entries()[0].clone();
    let survivor_row = g.side(c).unwrap().row(0).to_vec();
    // an unknown id among known ones removes nothing
    assert!(matches!(g.remove(&[survivor.id + 1, 9999]), Err(GalleryError::NoEntry { id: 9999 })));
    assert_eq!(g.len(), 12);
    // the last entry and one in the middle (given twice): memory and file agree
    assert_eq!(g.remove(&[last.id, 5, 5]).unwrap(), 2);
    assert_eq!(g.len(), 10);
    assert_eq!(g.side(c).unwrap().len(), 10);
    assert!(g.entries().iter().all(|e| e.id != last.id && e.id != 5));
    assert_eq!(g.search(c, &survivor_row, 1).unwrap()[0].entry, survivor);
    // a new entry gets a new id, not the removed last one
    let test = DatasetSplit::open(&data, "test").unwrap();
    let id = g.enrol(&set, test.samples[0].read().unwrap(), WindowStart::Beginning).unwrap();
    assert_eq!(id, last.id + 1);
    drop(g);
    let mut g = Gallery::open_for(&out, &set).unwrap();
    assert_eq!(g.len(), 11);
    assert!(g.entries().iter().all(|e| e.id != 5));
    assert_eq!(g.side(c).unwrap().len(), 11);
    assert!(matches!(g.sample(5), Err(GalleryError::NoEntry { id: 5 })));
    let all: Vec<i64> = g.entries().iter().map(|e| e.id).collect();
    assert_eq!(g.remove(&all).unwrap(), 11);
    assert!(g.is_empty());
    let id2 = g.enrol(&set, test.samples[1].read().unwrap(), WindowStart::Beginning).unwrap();
    assert_eq!(id2, id + 1, "ids stay unique after the gallery was emptied");
}

#[test]
fn a_truncated_gallery_file_is_reported_as_truncated() {
    let t = tempfile::tempdir().unwrap();
    let (_set, _data, out) = built_gallery(t.path());
    let len = std::fs::metadata(&out).unwrap().len();
    let cut = t.path().join("cut.db");
    std::fs::copy(&out, &cut).unwrap();
    std::fs::OpenOptions::new().write(true).open(&cut).unwrap().set_len(len / 2).unwrap();
    match Gallery::open(&cut) {
        Err(GalleryError::Truncated { expected_bytes, actual_bytes, .. }) => {
            assert_eq!(expected_bytes, len);
            assert_eq!(actual_bytes, len / 2);
        }
        other => panic!("{other:?}"),
    }
    std::fs::OpenOptions::new().write(true).open(&cut).unwrap().set_len(50).unwrap();
    assert!(matches!(Gallery::open(&cut), Err(GalleryError::NotAGallery { .. })));
    std::fs::write(&cut, vec![7u8; 4096]).unwrap();
    assert!(matches!(Gallery::open(&cut), Err(GalleryError::NotAGallery { .. })));
}

#[test]
fn a_gallery_from_a_newer_schema_is_refused() {
    let t = tempfile::tempdir().unwrap();
    let (_set, _data, out) = built_gallery(t.path());
    let conn = rusqlite::Connection::open(&out).unwrap();
    conn.execute("UPDATE schema_version SET version = 99", []).unwrap();
    drop(conn);
    let err = Gallery::open(&out).unwrap_err();
    assert!(matches!(err, GalleryError::NewerSchema { found: 99, supported: 1, .. }), "{err:?}");
    assert!(err.to_string().contains("newer"));
}

#[test]
fn a_gallery_built_with_other_models_is_refused_with_a_message() {
    let t = tempfile::tempdir().unwrap();
    let (_set, _data, out) = built_gallery(t.path());
    // same bundle names, but tiny_vt's projector replaced by tiny_va's
    let models = t.path().join("models");
    crate::util::copy_dir(&crate::util::bundles_dir(), &models);
    std::fs::copy(models.join("tiny_va/projector.onnx"), models.join("tiny_vt/projector.onnx")).unwrap();
    crate::util::rehash(&models.join("tiny_vt"), "projector.onnx");
    let other = BundleSet::load(&models).unwrap();
    let err = Gallery::open_for(&out, &other).unwrap_err();
    assert!(matches!(&err, GalleryError::ModelMismatch { bundle, .. } if bundle == "tiny_vt"), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains("other models") && msg.contains("projector.onnx"), "{msg}");
    // and with a bundle missing altogether
    std::fs::remove_dir_all(models.join("tiny_ta")).unwrap();
    let fewer = BundleSet::load(&models).unwrap();
    assert!(matches!(Gallery::open_for(&out, &fewer), Err(GalleryError::ModelMismatch { .. })));
}

// ---------- eval ----------

/// Naive metrics straight from the definitions, on full distance lists.
fn naive_scores(q: &[Vec<f32>], ql: &[u32], g: &[Vec<f32>], gl: &[u32], k: usize) -> (f64, f64) {
    let mut mapk = 0.0;
    let mut map = 0.0;
    for (qv, &l) in q.iter().zip(ql) {
        let mut d: Vec<(f64, usize)> = g
            .iter()
            .enumerate()
            .map(|(i, gv)| (gv.iter().zip(qv).map(|(a, b)| ((a - b) as f64).powi(2)).sum::<f64>().sqrt(), i))
            .collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let rel: Vec<bool> = d.iter().map(|&(_, i)| gl[i] == l).collect();
        let precision = |i: usize| rel[..=i].iter().filter(|&&r| r).count() as f64 / (i + 1) as f64;
        let total = gl.iter().filter(|&&x| x == l).count();
        let sk: f64 = (0..k.min(rel.len())).filter(|&i| rel[i]).map(precision).sum();
        mapk += if total == 0 { 0.0 } else { sk / k.min(total) as f64 };
        let s: f64 = (0..rel.len()).filter(|&i| rel[i]).map(precision).sum();
        map += s / total as f64;
    }
    (mapk / q.len() as f64, map / q.len() as f64)
}

#[test]
fn fast_scores_equal_a_naive_reimplementation() {
    let mut r = crate::util::Rng::new(3);
    let (n, m, d, labels) = (300, 40, 16, 6u32);
    let centre: Vec<Vec<f32>> = (0..labels).map(|_| (0..d).map(|_| r.next_f32()).collect()).collect();
    let mut make = |count: usize| -> (Vec<Vec<f32>>, Vec<u32>) {
        (0..count)
            .map(|i| {
                let l = (i as u32 * 7) % labels;
                (centre[l as usize].iter().map(|c| c + (r.next_f32() - 0.5) * 0.9).collect(), l)
            })
            .unzip()
    };
    let (g, gl) = make(n);
    let (q, ql) = make(m);
    let gm = EmbeddingMatrix::from_rows(d, g.concat()).unwrap();
    for k in [1, 5, 10] {
        let fast = eval::score(&q.concat(), &ql, &gm, &gl, k);
        let (mapk, map) = naive_scores(&q, &ql, &g, &gl, k);
        assert!((fast.map_at_k - mapk).abs() < 1e-9, "k={k}: {} vs {mapk}", fast.map_at_k);
        assert!((fast.map - map).abs() < 1e-9, "{} vs {map}", fast.map);
        // neither trivial: the clusters overlap
        assert!(map > 0.2 && map < 0.999, "{map}");
    }
    // rankings with known answers
    assert!((ap_at_k(&[true, true, false], 5, 50) - 0.4).abs() < 1e-12);
    assert_eq!(ap_at_k(&[true, true, false], 5, 2), 1.0);
    assert!((average_precision(&[false, true], 1) - 0.5).abs() < 1e-12);
}

#[test]
fn evaluate_covers_every_served_configuration() {
    let t = tempfile::tempdir().unwrap();
    let data = t.path().join("data");
    crate::util::write_dataset(&data, 4, 3);
    let set = load_all();
    let scores = eval::evaluate(&set, &data, ("train", "test"), 5, 0, Default::default(), &|_, _, _| {}).unwrap().scores;
    let mut all = Configuration::all();
    all.sort();
    assert_eq!(scores.keys().copied().collect::<Vec<_>>(), all);
    for (c, s) in &scores {
        assert!((0.0..=1.0).contains(&s.map_at_k) && (0.0..=1.0).contains(&s.map), "{c}: {s:?}");
        // R = 3 relevant among 12: a random ranking has mAP well above 0
        assert!(s.map > 0.1, "{c}: {s:?}");
    }
    let _ = (Modality::Vision, Side::Single(Modality::Vision), BTreeMap::<u8, u8>::new());
}

// ---------- command line ----------

fn vat_cmr(args: &[&std::ffi::OsStr]) -> std::process::Output {
    crate::util::vat_cmr().args(args).output().unwrap()
}

/// `vat-cmr eval --data DATA --models MODELS` and `extra` (paths or flags).
fn eval_cli(data: &std::path::Path, models: &std::path::Path, extra: &[&std::ffi::OsStr]) -> std::process::Output {
    let mut args: Vec<&std::ffi::OsStr> = vec!["eval".as_ref(), "--data".as_ref(), data.as_os_str(), "--models".as_ref(), models.as_os_str()];
    args.extend(extra);
    vat_cmr(&args)
}

#[test]
fn cli_eval_writes_json_keyed_by_canonical_configuration() {
    let t = tempfile::tempdir().unwrap();
    let data = t.path().join("data");
    crate::util::write_dataset(&data, 3, 2);
    let out = t.path().join("results.json");
    let models = crate::util::bundles_dir();
    let o = eval_cli(&data, &models, &["--out".as_ref(), out.as_os_str()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let obj = v.as_object().unwrap();
    let want: Vec<String> = Configuration::all().iter().map(|c| c.name()).collect();
    let mut want_sorted = want.clone();
    want_sorted.sort();
    assert_eq!(obj.keys().cloned().collect::<Vec<_>>(), want_sorted);
    for (k, s) in obj {
        let (a, m) = (s["map_at_5"].as_f64().unwrap(), s["map"].as_f64().unwrap());
        assert!((0.0..=1.0).contains(&a) && (0.0..=1.0).contains(&m), "{k}");
    }
}

/// The test bundles copied into `models` (calibration writes into them): each
/// bundle directory and its bundle.json as copied.
fn copied_bundles(models: &std::path::Path) -> BTreeMap<std::path::PathBuf, String> {
    let mut before = BTreeMap::new();
    for e in std::fs::read_dir(crate::util::bundles_dir()).unwrap().map(|e| e.unwrap().path()) {
        let dir = models.join(e.file_name().unwrap());
        std::fs::create_dir_all(&dir).unwrap();
        for f in std::fs::read_dir(&e).unwrap().map(|f| f.unwrap().path()) {
            std::fs::copy(&f, dir.join(f.file_name().unwrap())).unwrap();
        }
        before.insert(dir.clone(), std::fs::read_to_string(dir.join("bundle.json")).unwrap());
    }
    before
}

/// Two catalogues under `dir` (5 and 4 objects, 3 samples each: the one to
/// calibrate on and a second view) and a copy of the test bundles: (first,
/// second, models, each copied bundle's bundle.json text).
fn two_catalogues_and_copied_bundles(dir: &std::path::Path, second: &str) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf, BTreeMap<std::path::PathBuf, String>) {
    let (data, other) = (dir.join("data"), dir.join(second));
    crate::util::write_dataset(&data, 5, 3);
    crate::util::write_dataset(&other, 4, 3);
    let models = dir.join("models");
    let copied = copied_bundles(&models);
    (data, other, models, copied)
}

#[test]
fn cli_eval_calibrate_also_fits_the_weights_on_both_catalogues_and_pools_the_threshold_when_asked() {
    let t = tempfile::tempdir().unwrap();
    let (data, other, models, _) = two_catalogues_and_copied_bundles(t.path(), "other");
    let out = t.path().join("results.json");
    let run = |extra: &[&str]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["--unknown-objects".as_ref(), "1".as_ref(), "--calibrate-also".as_ref(), other.as_os_str(), "--out".as_ref(), out.as_os_str()];
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        eval_cli(&data, &models, &args)
    };
    // without a fit of the every-sense weights it has nothing to do: refused, nothing written
    for extra in [&["--evidence", "all"][..], &["--calibrate"][..]] {
        let o = run(extra);
        assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--calibrate-also needs"), "{extra:?}: {o:?}");
    }
    let o = eval_cli(&data, &models, &["--unknown-objects", "1", "--calibrate", "--evidence", "all", "--pooled-threshold"].map(std::ffi::OsStr::new));
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--pooled-threshold needs --calibrate-also"), "{o:?}");
    assert!(std::fs::read_dir(&models).unwrap().all(|d| !std::fs::read_to_string(d.unwrap().path().join("bundle.json")).unwrap().contains("\"evidence\"")));
    // by default the threshold is --data's own; the results say what the pooled one would decide
    let o = run(&["--calibrate", "--evidence", "all"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let results: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let bundles = vat_cmr::bundle::BundleSet::load(&models).unwrap();
    for c in bundles.configurations() {
        let (_, threshold) = bundles.fusion_rule(c).unwrap_or_else(|| panic!("{c}: no rule"));
        let own = results[c.name()]["open_set"]["distance_at_95_tpr"].as_f64().map(|t| t as f32 as f64);
        assert_eq!(threshold.map(f64::from), own, "{c}");
        assert!(results[c.name()]["open_set"]["pooled"]["distance_at_95_tpr"].is_number(), "{c}");
    }
    assert!(std::fs::read_dir(&models).unwrap().all(|d| !std::fs::read_to_string(d.unwrap().path().join("bundle.json")).unwrap().contains("threshold_read_on")));
    let o = run(&["--calibrate", "--evidence", "all", "--pooled-threshold"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let sha = vat_cmr::bundle::sha256_hex(&std::fs::read(other.join("manifest.json")).unwrap());
    for d in std::fs::read_dir(&models).unwrap().map(|d| d.unwrap().path()) {
        let b: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(d.join("bundle.json")).unwrap()).unwrap();
        let also = &b["evidence_calibration"]["weights_also_fitted_on"];
        assert_eq!(also, &serde_json::json!([{"dataset_manifest_sha256": sha, "directory": "other"}]), "{}", d.display());
        // --data stays the calibration's first catalogue; the threshold reads both catalogues' known queries
        let own = vat_cmr::bundle::sha256_hex(&std::fs::read(data.join("manifest.json")).unwrap());
        assert_eq!(b["evidence_calibration"]["dataset_manifest_sha256"], serde_json::json!(own));
        let known = b["evidence_calibration"]["known_queries"].as_u64().unwrap();
        let pooled = b["evidence_calibration"]["threshold_read_on"]["known_queries"].as_u64().unwrap();
        assert!(known > 0 && pooled > known, "{}: {known} known queries of --data, {pooled} pooled", d.display());
    }
    // each written threshold is the pooled one the results report, and it accepts at least 95% of the pooled known queries
    let results: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let bundles = vat_cmr::bundle::BundleSet::load(&models).unwrap();
    for c in bundles.configurations() {
        let (_, threshold) = bundles.fusion_rule(c).unwrap_or_else(|| panic!("{c}: no rule"));
        let pooled = &results[c.name()]["open_set"]["pooled"];
        assert_eq!(threshold.map(f64::from), pooled["distance_at_95_tpr"].as_f64().map(|t| t as f32 as f64), "{c}");
        let views = pooled["views"].as_array().unwrap();
        assert_eq!(views.len(), 2, "{c}");
        let accepted: f64 = views.iter().map(|v| v["pooled"]["known_accepted"].as_f64().unwrap()).sum::<f64>() / 2.0;
        assert!(accepted >= 0.95, "{c}: {accepted}");
    }
}

#[test]
fn cli_eval_calibrate_writes_each_threshold_and_keeps_the_rest_of_bundle_json() {
    let t = tempfile::tempdir().unwrap();
    let data = t.path().join("data");
    crate::util::write_dataset(&data, 5, 3);
    let models = t.path().join("models");
    let before = copied_bundles(&models);
    let out = t.path().join("results.json");
    let run = |extra: &[&str]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["--out".as_ref(), out.as_os_str()];
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        eval_cli(&data, &models, &args)
    };
    let refused = run(&["--calibrate"]);
    assert!(!refused.status.success() && String::from_utf8_lossy(&refused.stderr).contains("--unknown-objects"));
    for _ in 0..2 {
        // twice: a second calibration replaces the keys, it does not append them again
        let o = run(&["--unknown-objects", "1", "--calibrate"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let results: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    for (dir, old) in &before {
        let new = std::fs::read_to_string(dir.join("bundle.json")).unwrap();
        let kept = old.trim_end().strip_suffix('}').unwrap().trim_end();
        let indent: String = old[1..].trim_start_matches('\n').chars().take_while(|c| *c == ' ').collect();
        assert!(new.starts_with(kept) && new[kept.len()..].starts_with(&format!(",\n{indent}\"unknown_rejection\": {{")), "{}", dir.display());
        assert_eq!(new.matches("\"unknown_rejection\"").count(), 1);
    }
    let bundles = vat_cmr::bundle::BundleSet::load(&models).unwrap();
    for c in bundles.configurations() {
        let rule = bundles.unknown_rejection(c).unwrap_or_else(|| panic!("{c}: no rule"));
        let want = results[c.name()]["open_set"]["distance_at_95_tpr"].as_f64().unwrap();
        assert_eq!(rule.threshold as f64, want as f32 as f64, "{c}");
        assert!(rule.threshold > 0.0 && rule.tpr == 0.95, "{c}: {rule:?}");
    }
    // scored again on the same data, the stored thresholds decide as calibrated: 95% of the known accepted,
    // the unknowns the calibration let through (its FPR) accepted too
    let o = run(&["--unknown-objects", "1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let again: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    for c in bundles.configurations() {
        let (open, cal) = (&again[c.name()]["open_set"], &results[c.name()]["open_set"]);
        let at = &open["at_bundle_threshold"];
        assert_eq!(at["threshold"].as_f64(), Some(bundles.unknown_rejection(c).unwrap().threshold as f64), "{c}");
        assert!(at["known_accepted"].as_f64().unwrap() >= 0.95, "{c}: {at}");
        let (rejected, fpr) = (at["unknown_rejected"].as_f64().unwrap(), cal["fpr_at_95_tpr"].as_f64().unwrap());
        assert!((rejected - (1.0 - fpr)).abs() < 1e-12, "{c}: {rejected} rejected, FPR {fpr}");
    }
}

/// Every top-level key of a bundle.json but `sensing_profiles`.
fn without_profiles(text: &str) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(text).unwrap();
    v.as_object_mut().unwrap().remove("sensing_profiles");
    v
}

#[test]
fn cli_eval_profile_writes_only_its_thresholds_and_eval_judges_by_them() {
    let t = tempfile::tempdir().unwrap();
    let (data, robot, models, copied) = two_catalogues_and_copied_bundles(t.path(), "robot");
    let out = t.path().join("results.json");
    let run = |on: &std::path::Path, extra: &[&str]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["--unknown-objects".as_ref(), "1".as_ref(), "--evidence".as_ref(), "both".as_ref(), "--out".as_ref(), out.as_os_str()];
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        eval_cli(on, &models, &args)
    };
    // refused before anything runs, and nothing written
    let refusals: [(&[&str], &str); 4] = [
        (&["--profile", "robot"], "no bundle calibrates sensing profile \"robot\""),
        (&["--calibrate", "--profile", "robot arm"], "bad sensing profile name"),
        (&["--calibrate", "--profile", "robot"], "has none fitted"),
        (&["--calibrate", "--profile", "robot", "--calibrate-also", data.to_str().unwrap()], "drop --calibrate-also"),
    ];
    for (extra, why) in refusals {
        let o = run(&robot, extra);
        assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains(why), "{extra:?}: {}", String::from_utf8_lossy(&o.stderr));
    }
    assert!(copied.iter().all(|(d, old)| std::fs::read_to_string(d.join("bundle.json")).unwrap() == *old));
    // the nominal calibration, then the robot profile on the other catalogue
    assert!(run(&data, &["--calibrate"]).status.success());
    let nominal: BTreeMap<_, _> = copied.keys().map(|d| (d.clone(), std::fs::read_to_string(d.join("bundle.json")).unwrap())).collect();
    let o = run(&robot, &["--calibrate", "--profile", "robot"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let results: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    let robot_sha = vat_cmr::bundle::sha256_hex(&std::fs::read(robot.join("manifest.json")).unwrap());
    for (d, old) in &nominal {
        let new = std::fs::read_to_string(d.join("bundle.json")).unwrap();
        // every other key as it was (weights, nominal thresholds), the profile appended
        assert_eq!(without_profiles(&new), without_profiles(old), "{}", d.display());
        assert!(new.starts_with(old.trim_end().strip_suffix('}').unwrap().trim_end()), "{}", d.display());
        let v: serde_json::Value = serde_json::from_str(&new).unwrap();
        for key in ["unknown_rejection_calibration", "evidence_calibration"] {
            assert_eq!(v["sensing_profiles"]["robot"][key]["dataset_manifest_sha256"], serde_json::json!(robot_sha), "{}: {key}", d.display());
        }
    }
    let bundles = BundleSet::load(&models).unwrap();
    assert_eq!(bundles.sensing_profiles(), vec!["robot".to_string()]);
    use vat_cmr::bundle::StoredThreshold::{Nominal, Profiled};
    use vat_cmr::evidence::Evidence;
    for c in bundles.configurations() {
        for evidence in [Evidence::CrossModal, Evidence::All] {
            let read = results[evidence.name()][c.name()]["open_set"]["distance_at_95_tpr"].as_f64().unwrap() as f32;
            assert_eq!(bundles.stored_threshold(c, evidence, Some("robot")), Some(Profiled(read)), "{c} {evidence}");
            let kept = bundles.stored_threshold(c, evidence, None).unwrap();
            assert!(matches!(kept, Nominal(_)) && bundles.stored_threshold(c, evidence, Some("nominal")) == Some(kept), "{c} {evidence}");
        }
        // the weights were the stored ones, not fitted again on the robot catalogue
        assert_eq!(results["all"][c.name()]["fusion"], serde_json::to_value(bundles.fusion_rule(c).unwrap().0.to_stored()).unwrap(), "{c}");
    }
    // scored under the profile, its thresholds judge: 95% of the known queries accepted, as calibrated
    assert!(run(&robot, &["--profile", "robot"]).status.success());
    let again: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    for c in bundles.configurations() {
        for evidence in [Evidence::CrossModal, Evidence::All] {
            let at = &again[evidence.name()][c.name()]["open_set"]["at_bundle_threshold"];
            let want = bundles.stored_threshold(c, evidence, Some("robot")).unwrap().value();
            assert_eq!(at["threshold"].as_f64().map(|t| t as f32), Some(want), "{c} {evidence}");
            assert!(at["known_accepted"].as_f64().unwrap() >= 0.95, "{c} {evidence}: {at}");
        }
    }
    // a configuration the profile lacks is judged by its nominal threshold, and eval says so
    let lacking = bundles.configurations()[0];
    let serving = models.join(bundles.for_configuration(lacking).unwrap().name());
    crate::util::edit_manifest(&serving, |v| v["sensing_profiles"]["robot"]["evidence_threshold"].as_object_mut().unwrap().remove(&lacking.name()).map(|_| ()).unwrap());
    let o = run(&robot, &["--profile", "robot"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains(&format!("no all threshold for {}: at_bundle_threshold uses their nominal ones", lacking.name())), "{o:?}");
}

#[test]
fn a_nominal_calibration_that_changes_weights_removes_the_profile_thresholds_read_under_them() {
    let t = tempfile::tempdir().unwrap();
    let (data, robot, models, _) = two_catalogues_and_copied_bundles(t.path(), "robot");
    let run = |on: &std::path::Path, extra: &[&str]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["--unknown-objects".as_ref(), "1".as_ref(), "--evidence".as_ref(), "both".as_ref()];
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        let o = eval_cli(on, &models, &args);
        assert!(o.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    run(&data, &["--calibrate"]);
    run(&robot, &["--calibrate", "--profile", "robot"]);
    let bundles = BundleSet::load(&models).unwrap();
    let edited = bundles.configurations()[0];
    let serving = models.join(bundles.for_configuration(edited).unwrap().name());
    let before = std::fs::read_to_string(serving.join("bundle.json")).unwrap();
    // the same fit again changes no weight: every byte stays, and nothing is said
    let same = run(&data, &["--calibrate"]);
    assert_eq!(std::fs::read_to_string(serving.join("bundle.json")).unwrap(), before);
    assert!(!same.contains("sensing profile"), "{same}");
    // weights the fit will replace (as if fitted on other data): that configuration's profile threshold goes, and eval says so
    crate::util::edit_manifest(&serving, |v| v["evidence"][edited.name()]["weights"] = serde_json::json!({edited.name(): 3.0}));
    let said = run(&data, &["--calibrate"]);
    assert!(said.contains(&format!("sensing profile robot's every-sense thresholds of {} were read under the weights", edited.name())), "{said}");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(serving.join("bundle.json")).unwrap()).unwrap();
    let old: serde_json::Value = serde_json::from_str(&before).unwrap();
    let profile = &v["sensing_profiles"]["robot"];
    assert!(profile["evidence_threshold"].get(edited.name()).is_none(), "{profile}");
    let mut kept = old["sensing_profiles"]["robot"]["evidence_threshold"].clone();
    kept.as_object_mut().unwrap().remove(&edited.name());
    assert_eq!(profile["evidence_threshold"], kept, "the bundle's other configurations keep theirs");
    // the cross-modal profile (no weights in it) and the refitted weights as the first fit wrote them
    assert_eq!(profile["unknown_rejection"], old["sensing_profiles"]["robot"]["unknown_rejection"]);
    assert_eq!(v["evidence"], old["evidence"]);
    let reloaded = BundleSet::load(&models).unwrap();
    assert_eq!(reloaded.lacking_profile("robot", vat_cmr::evidence::Evidence::All), vec![edited.name()]);
}

#[test]
fn the_engine_judges_by_the_sensing_profile_the_parameter_names() {
    let t = tempfile::tempdir().unwrap();
    let models = t.path().join("models");
    copied_bundles(&models);
    let c = vat_cmr::live::engine::parse_config("vision", "touch").unwrap();
    let other = vat_cmr::live::engine::parse_config("touch", "vision").unwrap();
    let serving = load_all().for_configuration(c).unwrap().name().to_string();
    assert_eq!(load_all().for_configuration(other).unwrap().name(), serving);
    crate::util::edit_manifest(&models.join(&serving), |v| {
        v["evidence"] = serde_json::json!({
            c.name(): {"weights": {"vision->touch": 1.0}, "aggregate": "mean", "threshold": 0.75},
            other.name(): {"weights": {"touch->vision": 1.0}, "aggregate": "mean", "threshold": 0.5},
        });
        v["sensing_profiles"] = serde_json::json!({"robot": {"evidence_threshold": {c.name(): 0.125}}});
    });
    let engine = vat_cmr::live::engine::Engine::open(&models, t.path().join("g.db").to_str().unwrap()).unwrap();
    engine.enroll("obj_a", &[sensor(1, 1)], 0).unwrap();
    use vat_cmr::live::params::{NodeParams, ParamValue};
    let p = NodeParams::default();
    let threshold = |params: &NodeParams, config| {
        let opts = vat_cmr::live::engine::QueryOptions::from_params(params, 1, false);
        engine.retrieve(&sensor(1, 9), &config, &opts).unwrap().threshold
    };
    assert_eq!(threshold(&p, c), Some(0.75), "nominal: the top-level threshold");
    let robot = p.with("sensing_profile", ParamValue::Str("robot".into())).unwrap();
    assert_eq!(threshold(&robot, c), Some(0.125), "the profile's");
    // the scale still applies; a configuration the profile lacks keeps its nominal threshold
    assert_eq!(threshold(&robot.with("unknown_threshold_scale", ParamValue::Double(2.0)).unwrap(), c), Some(0.25));
    assert_eq!((threshold(&p, other), threshold(&robot, other)), (Some(0.5), Some(0.5)));
    assert!(engine.bundles().check_sensing_profile("robot").is_ok() && engine.bundles().check_sensing_profile("nominal").is_ok());
    let unknown = engine.bundles().check_sensing_profile("harsh").unwrap_err();
    assert!(unknown.contains("these do: nominal, robot"), "{unknown}");
}

#[test]
fn cli_gallery_build_then_info_and_refusals() {
    let t = tempfile::tempdir().unwrap();
    let data = t.path().join("data");
    crate::util::write_dataset(&data, 2, 2);
    let db = t.path().join("g.db");
    let models = crate::util::bundles_dir();
    let o = vat_cmr(&["gallery".as_ref(), "build".as_ref(), "--data".as_ref(), data.as_os_str(), "--split".as_ref(), "train".as_ref(),
        "--models".as_ref(), models.as_os_str(), "--out".as_ref(), db.as_os_str()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = vat_cmr(&["gallery".as_ref(), "info".as_ref(), db.as_os_str()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && text.contains("entries: 4 (2 objects, 2 labels)"), "{text}");
    assert!(text.contains("audio->vision+touch"), "{text}");
    // a second build onto the same file fails with a message, exit code 1
    let o = vat_cmr(&["gallery".as_ref(), "build".as_ref(), "--data".as_ref(), data.as_os_str(), "--models".as_ref(), models.as_os_str(),
        "--out".as_ref(), db.as_os_str()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("already exists"));
}

#[test]
fn cli_gallery_list_then_remove_offline() {
    let t = tempfile::tempdir().unwrap();
    let (_, _, db) = built_gallery(t.path());
    let o = vat_cmr(&["gallery".as_ref(), "list".as_ref(), db.as_os_str()]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(o.status.success() && text.starts_with("4 objects, 12 entries\n"), "{text}");
    let first = text.lines().nth(1).unwrap().split_whitespace().collect::<Vec<_>>();
    assert_eq!(first[1..3], ["3", "entries:"], "{text}");
    let (object, ids) = (first[0], &first[3..]);
    let o = vat_cmr(&["gallery".as_ref(), "remove".as_ref(), db.as_os_str(), "--gallery-ids".as_ref(), ids[0].as_ref()]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("removed 1 entries; 11 left"), "{o:?}");
    let o = vat_cmr(&["gallery".as_ref(), "remove".as_ref(), db.as_os_str(), "--object-id".as_ref(), object.as_ref()]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("removed 2 entries; 9 left"), "{o:?}");
    // what is not there: exit code 1 with the reason, and nothing removed
    for args in [["--object-id", object], ["--gallery-ids", ids[1]], ["--object-id", "bad id\u{7}"]] {
        let mut a: Vec<&std::ffi::OsStr> = vec!["gallery".as_ref(), "remove".as_ref(), db.as_os_str()];
        a.extend(args.iter().map(|s| s.as_ref() as &std::ffi::OsStr));
        let o = vat_cmr(&a);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.code() == Some(1) && (err.contains("no object") || err.contains("no gallery entries") || err.contains("bad object id")), "{err}");
    }
    let o = vat_cmr(&["gallery".as_ref(), "list".as_ref(), db.as_os_str(), "--object-id".as_ref(), object.as_ref()]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(Gallery::open(&db).unwrap().len(), 9);
}

#[test]
fn the_shipped_and_robot_sensing_model_sets_are_one_world_and_calibrated_for_every_configuration() {
    // onnx/models (the default) and onnx/models/robust (trained on half-robot samples): each serves
    // the twelve configurations from bundles of world `graded`, each configuration with an
    // unknown-object threshold and a fitted `evidence: all` rule with its threshold
    for dir in ["onnx/models", "onnx/models/robust"] {
        let set = BundleSet::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join(dir)).unwrap();
        assert_eq!(set.world(), Some("graded"), "{dir}");
        assert_eq!(set.configurations().len(), 12, "{dir}");
        for c in Configuration::all() {
            let r = set.unknown_rejection(c).unwrap_or_else(|| panic!("{dir}: {} not calibrated", c.name()));
            assert!(r.threshold > 0.0 && r.threshold < 2.0, "{dir} {}: threshold {}", c.name(), r.threshold);
            let (_, t) = set.fusion_rule(c).unwrap_or_else(|| panic!("{dir}: {} has no evidence rule", c.name()));
            assert!(t.is_some_and(|t| t > 0.0), "{dir} {}: no evidence threshold", c.name());
        }
    }
    // onnx/models' robot sensing profile (amendment 18) covers every configuration and both rankings, each threshold
    // read on robot-sensed objects: farther than the nominal one
    let set = BundleSet::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("onnx/models")).unwrap();
    assert_eq!(set.sensing_profiles(), vec!["robot".to_string()]);
    use vat_cmr::bundle::StoredThreshold::{Nominal, Profiled};
    for c in Configuration::all() {
        for evidence in [vat_cmr::evidence::Evidence::CrossModal, vat_cmr::evidence::Evidence::All] {
            let (Some(Profiled(robot)), Some(Nominal(nominal))) = (set.stored_threshold(c, evidence, Some("robot")), set.stored_threshold(c, evidence, None)) else {
                panic!("{c} {evidence}: no robot profile threshold beside the nominal one");
            };
            assert!(robot > nominal, "{c} {evidence}: robot {robot}, nominal {nominal}");
        }
    }
}
