//! `vat-cmr eval`: the paper's protocol (test queries, train gallery) for
//! every configuration the bundles serve, computed in Rust from tract
//! embeddings, on any catalogue (labels from the manifest); with
//! `--unknown-objects U` also the open set (the last U objects by id held out
//! as unknowns). Prints a table and writes JSON keyed by configuration name.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use vat_cmr::bundle::BundleSet;
use vat_cmr::bundle::manifest::{check_profile_name, RejectionScore, UnknownRejection, NOMINAL_PROFILE};
use vat_cmr::eval::{evaluate, EvalReport, Ranking};
use vat_cmr::evidence::{Evidence, StoredFusion};

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Dataset directory (with manifest.json).
    #[arg(long)]
    data: PathBuf,
    /// A bundle directory or a directory of bundles.
    #[arg(long, default_value = "onnx/models")]
    models: PathBuf,
    /// Cut-off of MAP@k.
    #[arg(long, default_value_t = 5)]
    k: usize,
    /// Split used as the gallery.
    #[arg(long, default_value = "train")]
    gallery_split: String,
    /// Split the queries come from.
    #[arg(long, default_value = "test")]
    query_split: String,
    /// Leave the last U objects (sorted by id) out of the gallery and score
    /// their queries as unknown objects (AUROC, FPR at 95% TPR).
    #[arg(long, default_value_t = 0)]
    unknown_objects: usize,
    /// Write JSON results here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Calibrate the node's unknown-object rejection on these data (validation
    /// objects only, never test objects): write each configuration's nearest
    /// distance at 95% TPR of the known queries into its bundle's bundle.json
    /// (`unknown_rejection`), with where it came from. Needs --unknown-objects.
    #[arg(long)]
    calibrate: bool,
    /// Which enrolled senses a query is compared with: `cross_modal` (the
    /// paper's ranking: the retrieval side only; the paper's tables), `all`
    /// (every pair of a query sense and an enrolled sense, fused by the
    /// bundles' fitted weights, equal weights where none; the node's default),
    /// or `both`. With --calibrate, `all` fits each configuration's weights and
    /// aggregation on these data (validation objects only) and its threshold.
    #[arg(long, default_value = "cross_modal", value_parser = ["cross_modal", "all", "both"])]
    evidence: String,
    /// With --calibrate and `all`: a further catalogue (validation objects
    /// only, for example the same objects under robot-like sensing) whose
    /// known queries join the fit of the weights and aggregation; the rule
    /// maximises the mean MAP@k over --data and these. The threshold and the
    /// printed scores stay --data's; the results JSON also gives what a
    /// threshold on every catalogue's known queries would decide
    /// (`open_set.pooled`). Repeatable.
    #[arg(long, value_name = "DIR")]
    calibrate_also: Vec<PathBuf>,
    /// With --calibrate-also: write the threshold that accepts 95% of the
    /// known queries of --data and those catalogues together (for a robot
    /// that senses in all those ways), not --data's.
    #[arg(long)]
    pooled_threshold: bool,
    /// The sensing profile of the thresholds (default `nominal`: bundle.json's
    /// top-level ones). Without --calibrate, `at_bundle_threshold` judges by
    /// that profile's stored thresholds (the nominal one where it has none).
    /// With --calibrate, the thresholds read on --data (validation objects
    /// sensed that way, e.g. under robot-like sensing) are written as that
    /// profile (bundle.json `sensing_profiles`), for the node's parameter
    /// `sensing_profile`; the encoders, weights and nominal thresholds stay
    /// as they are, so fit the every-sense weights first (--calibrate without
    /// --profile).
    #[arg(long, value_name = "NAME", default_value = NOMINAL_PROFILE)]
    profile: String,
}

impl EvalArgs {
    /// The sensing profile asked for, None for `nominal`.
    fn sensing_profile(&self) -> Option<&str> {
        Some(self.profile.as_str()).filter(|p| *p != NOMINAL_PROFILE)
    }
}

/// Refuses a --profile that cannot be read or written as asked, before anything runs.
fn check_profile(a: &EvalArgs, bundles: &BundleSet, evidences: &[Evidence]) -> anyhow::Result<()> {
    let Some(profile) = a.sensing_profile() else { return Ok(()) };
    if !a.calibrate {
        bundles.check_sensing_profile(profile).map_err(anyhow::Error::msg)?;
        for &evidence in evidences {
            let nominal = bundles.lacking_profile(profile, evidence);
            if !nominal.is_empty() {
                eprintln!("sensing profile {profile}: no {evidence} threshold for {}: at_bundle_threshold uses their nominal ones", nominal.join(", "));
            }
        }
        return Ok(());
    }
    check_profile_name(profile).map_err(anyhow::Error::msg)?;
    anyhow::ensure!(a.calibrate_also.is_empty(), "--profile reads one sensing's thresholds on --data alone: drop --calibrate-also (it fits the weights, which a profile keeps)");
    if evidences.contains(&Evidence::All) {
        let unfitted = bundles.unfitted();
        anyhow::ensure!(unfitted.is_empty(), "--profile keeps the every-sense weights, and {} has none fitted: run --calibrate --evidence all without --profile first", unfitted.join(", "));
    }
    Ok(())
}

pub fn run(a: EvalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.k > 0, "--k must be positive");
    anyhow::ensure!(!a.calibrate || a.unknown_objects > 0, "--calibrate needs --unknown-objects U > 0 (the unknowns measure what the threshold lets through)");
    anyhow::ensure!(a.calibrate_also.is_empty() || (a.calibrate && a.evidence != "cross_modal"), "--calibrate-also needs --calibrate and --evidence all or both (it fits the every-sense weights)");
    anyhow::ensure!(!a.pooled_threshold || !a.calibrate_also.is_empty(), "--pooled-threshold needs --calibrate-also (the catalogues whose known queries it pools)");
    let bundles = BundleSet::load(&a.models).with_context(|| format!("loading bundles from {}", a.models.display()))?;
    for data in std::iter::once(&a.data).chain(&a.calibrate_also) {
        warn_world(&bundles, data);
    }
    let evidences = match a.evidence.as_str() {
        "both" => vec![Evidence::CrossModal, Evidence::All],
        one => vec![one.parse::<Evidence>()?],
    };
    check_profile(&a, &bundles, &evidences)?;
    let mut by_evidence = serde_json::Map::new();
    for evidence in evidences.iter().copied() {
        if evidence == Evidence::All && !a.calibrate {
            let unfitted = bundles.unfitted();
            if !unfitted.is_empty() {
                eprintln!("evidence all: no fitted weights for {} (equal weights)", unfitted.join(", "));
            }
        }
        let fit = a.calibrate && evidence == Evidence::All && a.sensing_profile().is_none();
        let ranking = Ranking { evidence, fit, fit_also: &a.calibrate_also, profile: a.sensing_profile() };
        let report = evaluate(&bundles, &a.data, (&a.gallery_split, &a.query_split), a.k, a.unknown_objects, ranking, &|split, done, total| {
            eprint!("\rencoding {split}: {done}/{total}   ");
            if done == total {
                eprintln!();
            }
        })
        .with_context(|| format!("evaluating on {}", a.data.display()))?;
        by_evidence.insert(evidence.name().into(), print_report(&report, a.k));
        if a.calibrate {
            write_calibration(&bundles, &report, &a)?;
        }
    }
    if let Some(out) = &a.out {
        // one evidence: keyed by configuration, as before; both: by evidence, then configuration
        let json = match by_evidence.len() {
            1 => by_evidence.into_iter().next().map(|(_, v)| v).unwrap_or_default(),
            _ => serde_json::Value::Object(by_evidence),
        };
        let text = serde_json::to_string_pretty(&json)?;
        std::fs::write(out, text + "\n").with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}

/// Says when the dataset comes from another world than the bundles were trained in.
fn warn_world(bundles: &BundleSet, data: &std::path::Path) {
    let dataset: Option<serde_json::Value> = std::fs::read(data.join("manifest.json")).ok().and_then(|b| serde_json::from_slice(&b).ok());
    let data_world = dataset.as_ref().and_then(|d| d.get("world")).and_then(|w| w.as_str()).map(str::to_string);
    let paper = dataset.as_ref().is_some_and(|d| d.get("catalogue").is_none());
    let models = bundles.world();
    let named = |w: Option<&str>, paper: bool| w.map(|w| format!("world {w}")).unwrap_or_else(|| if paper { "the paper's catalogue".into() } else { "no named world".into() });
    if data_world.as_deref() != models && !(models.is_none() && paper) {
        eprintln!("warning: {} comes from {}, the bundles were trained in {}", data.display(), named(data_world.as_deref(), paper), named(models, true));
    }
}

/// Prints one evidence's table (and the open set's) and returns its JSON,
/// keyed by configuration; every entry names its evidence.
fn print_report(report: &EvalReport, k: usize) -> serde_json::Value {
    let mut json = serde_json::Map::new();
    println!("evidence: {}", report.evidence);
    println!("{:<24} {:>9} {:>9} {:>9} {:>9}", "configuration", format!("MAP@{k}"), format!("ref@{k}"), "R@1", "mAP");
    for (c, s) in &report.scores {
        println!("{:<24} {:>9.4} {:>9.4} {:>9.4} {:>9.4}", c.name(), s.map_at_k, s.map_at_k_ref, s.recall_at_1, s.map);
        let mut entry = serde_json::json!({
            format!("map_at_{k}"): s.map_at_k,
            format!("map_at_{k}_ref"): s.map_at_k_ref,
            "recall_at_1": s.recall_at_1,
            "map": s.map,
            "evidence": report.evidence.name(),
        });
        if let Some(o) = report.open_set.get(c) {
            entry["open_set"] = serde_json::json!({
                "auroc": o.nearest_distance.auroc,
                "fpr_at_95_tpr": o.nearest_distance.fpr_at_95_tpr,
                "score": "nearest_distance",
                "distance_at_95_tpr": o.distance_at_95_tpr,
                "margin": { "auroc": o.margin.auroc, "fpr_at_95_tpr": o.margin.fpr_at_95_tpr },
                "known_queries": o.known_queries,
                "unknown_queries": o.unknown_queries,
            });
        }
        if let (Some(p), Some(open)) = (report.pooled.get(c), entry.get_mut("open_set")) {
            open["pooled"] = serde_json::to_value(p).unwrap_or_default();
        }
        if let (Some((t, v)), Some(open)) = (report.at_bundle_threshold.get(c), entry.get_mut("open_set")) {
            open["at_bundle_threshold"] = serde_json::json!({"threshold": t, "known_accepted": v.known_accepted, "unknown_rejected": v.unknown_rejected});
        }
        if let Some(r) = report.rules.get(c) {
            entry["fusion"] = serde_json::to_value(r.to_stored()).unwrap_or_default();
        }
        json.insert(c.name(), entry);
    }
    let n = report.scores.len().max(1) as f64;
    let mean = |f: &dyn Fn(&vat_cmr::eval::Scores) -> f64| report.scores.values().map(f).sum::<f64>() / n;
    println!("{:<24} {:>9.4} {:>9.4} {:>9.4} {:>9.4}", "mean", mean(&|s| s.map_at_k), mean(&|s| s.map_at_k_ref), mean(&|s| s.recall_at_1), mean(&|s| s.map));
    if !report.open_set.is_empty() {
        println!("unknown objects ({}): {}", report.unknown_objects.len(), report.unknown_objects.join(", "));
        println!("{:<24} {:>14} {:>14} {:>14} {:>14}", "configuration", "AUROC (dist)", "FPR95 (dist)", "AUROC (margin)", "FPR95 (margin)");
        for (c, o) in &report.open_set {
            let (d, m) = (o.nearest_distance, o.margin);
            println!("{:<24} {:>14.4} {:>14.4} {:>14.4} {:>14.4}", c.name(), d.auroc, d.fpr_at_95_tpr, m.auroc, m.fpr_at_95_tpr);
        }
        let au = report.open_set.values().map(|o| o.nearest_distance.auroc).sum::<f64>() / report.open_set.len() as f64;
        println!("{:<24} {:>14.4}", "mean", au);
    }
    print_pooled(report);
    print_at_bundle_threshold(report);
    serde_json::Value::Object(json)
}

/// Without --calibrate: what each configuration's stored threshold decides on these data.
fn print_at_bundle_threshold(report: &EvalReport) {
    if report.at_bundle_threshold.is_empty() {
        return;
    }
    println!("{:<24} {:>14} {:>14} {:>16}", "configuration", "bundle thresh.", "known ok", "unknown rejected");
    for (c, (t, v)) in &report.at_bundle_threshold {
        println!("{:<24} {:>14.4} {:>14.3} {:>16.3}", c.name(), t, v.known_accepted, v.unknown_rejected);
    }
    let n = report.at_bundle_threshold.len() as f64;
    let mean = |f: &dyn Fn(&vat_cmr::eval::Verdicts) -> f64| report.at_bundle_threshold.values().map(|(_, v)| f(v)).sum::<f64>() / n;
    println!("{:<24} {:>14} {:>14.3} {:>16.3}", "mean", "", mean(&|v| v.known_accepted), mean(&|v| v.unknown_rejected));
}

/// Under a fit on several catalogues: each view's share of known queries
/// accepted and unknown ones rejected, under the pooled threshold and under
/// --data's own.
fn print_pooled(report: &EvalReport) {
    if report.pooled.is_empty() {
        return;
    }
    println!("threshold on the known queries of every catalogue (view 0: --data, then --calibrate-also in order)");
    println!("{:<24} {:>5} {:>16} {:>16} {:>16} {:>16}", "configuration", "view", "known ok (pool)", "unknown (pool)", "known ok (data)", "unknown (data)");
    for (c, p) in &report.pooled {
        for (i, v) in p.views.iter().enumerate() {
            let (a, b) = (v.pooled, v.first_view);
            println!("{:<24} {:>5} {:>16.3} {:>16.3} {:>16.3} {:>16.3}", c.name(), i, a.known_accepted, a.unknown_rejected, b.known_accepted, b.unknown_rejected);
        }
    }
}

/// Writes each configuration's rejection rule into the bundle.json of the
/// bundle serving it: `unknown_rejection` and `unknown_rejection_calibration`
/// (or `evidence` and `evidence_calibration`; under --profile, those of
/// `sensing_profiles.NAME`, with `evidence_threshold` for the thresholds
/// alone) are replaced or appended, every other key is kept byte for byte.
fn write_calibration(bundles: &BundleSet, report: &EvalReport, a: &EvalArgs) -> anyhow::Result<()> {
    let provenance = provenance(report, a)?;
    let profile = a.sensing_profile();
    let (rules_key, provenance_key) = match (report.evidence, profile) {
        (Evidence::CrossModal, _) => ("unknown_rejection", "unknown_rejection_calibration"),
        (Evidence::All, None) => ("evidence", "evidence_calibration"),
        (Evidence::All, Some(_)) => ("evidence_threshold", "evidence_calibration"),
    };
    for b in &bundles.bundles {
        let rules = bundle_rules(bundles, b, report, a)?;
        if rules.is_empty() {
            continue;
        }
        let path = vat_cmr::bundle::manifest::manifest_path(&b.dir);
        let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
        // a nominal every-sense fit that changes a configuration's weights voids the profiles' thresholds read under them
        let stale = if (report.evidence, profile) == (Evidence::All, None) { stale_profile_thresholds(b, &rules) } else { BTreeMap::new() };
        let set = [(rules_key, serde_json::Value::Object(rules)), (provenance_key, provenance.clone())];
        let out = match profile {
            None => with_keys(&text, &set).and_then(|t| without_profile_thresholds(&t, &stale)),
            Some(p) => with_profile_keys(&text, p, &set),
        };
        let out = out.with_context(|| format!("{} is not a JSON object", path.display()))?;
        for (p, configs) in &stale {
            eprintln!(
                "warning: {}: sensing profile {p}'s every-sense thresholds of {} were read under the weights this calibration replaced; \
                 removed, so these configurations judge by their nominal thresholds under that profile until it is read again \
                 (vat-cmr eval --calibrate --evidence all --profile {p} --data DIR_SENSED_THAT_WAY)",
                b.name(),
                configs.join(", ")
            );
        }
        std::fs::write(&path, out).with_context(|| format!("writing {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// Where a calibration came from: --data's manifest, splits, k, the unknown
/// objects and query counts; for a fit on further catalogues, those.
fn provenance(report: &EvalReport, a: &EvalArgs) -> anyhow::Result<serde_json::Value> {
    let data_manifest = std::fs::read(a.data.join("manifest.json")).with_context(|| format!("reading {}/manifest.json", a.data.display()))?;
    let dataset: serde_json::Value = serde_json::from_slice(&data_manifest)?;
    let open = report.open_set.values().next().expect("checked non-empty");
    let mut provenance = serde_json::json!({
        "dataset_manifest_sha256": vat_cmr::bundle::sha256_hex(&data_manifest),
        "catalogue": dataset.get("catalogue").cloned().unwrap_or_else(|| serde_json::json!({"kind": "paper"})),
        "splits": {"gallery": a.gallery_split, "queries": a.query_split},
        "k": a.k,
        "unknown_objects": report.unknown_objects,
        "known_queries": open.known_queries,
        "unknown_queries": open.unknown_queries,
    });
    // a profile's sensing: the conditions its data were rendered under
    if let (Some(conditions), Some(_)) = (dataset.get("conditions"), a.sensing_profile()) {
        provenance["conditions"] = conditions.clone();
    }
    if report.evidence == Evidence::All && !a.calibrate_also.is_empty() {
        // the further catalogues the weights were fitted on (and with --pooled-threshold, the threshold read on)
        let also = a.calibrate_also.iter().map(|d| {
            let m = std::fs::read(d.join("manifest.json")).with_context(|| format!("reading {}/manifest.json", d.display()))?;
            let name = d.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            Ok(serde_json::json!({"dataset_manifest_sha256": vat_cmr::bundle::sha256_hex(&m), "directory": name}))
        });
        provenance["weights_also_fitted_on"] = serde_json::Value::Array(also.collect::<anyhow::Result<_>>()?);
        if a.pooled_threshold {
            let pooled = report.pooled.values().next().map_or(0, |p| p.known_queries);
            provenance["threshold_read_on"] = serde_json::json!({"known_queries": pooled, "catalogues": "--data and weights_also_fitted_on, pooled"});
        }
    }
    Ok(provenance)
}

/// The rules (or, under --profile with `evidence: all`, the thresholds) of
/// the configurations bundle `b` serves, by configuration name.
fn bundle_rules(bundles: &BundleSet, b: &vat_cmr::bundle::Bundle, report: &EvalReport, a: &EvalArgs) -> anyhow::Result<serde_json::Map<String, serde_json::Value>> {
    let mut rules = serde_json::Map::new();
    let profile = a.sensing_profile().map(|p| format!(", sensing profile {p}")).unwrap_or_default();
    for (c, o) in report.open_set.iter().filter(|(c, _)| bundles.for_configuration(**c).is_ok_and(|s| s.name() == b.name())) {
        let value = match report.rules.get(c) {
            Some(_) if a.sensing_profile().is_some() => {
                println!("{}: {} (evidence all{profile}) unknown above fused score {:.4}", b.name(), c.name(), o.distance_at_95_tpr);
                serde_json::json!(o.distance_at_95_tpr)
            }
            Some(fusion) => {
                let mut stored = fusion.to_stored();
                let pooled = report.pooled.get(c).filter(|_| a.pooled_threshold);
                let threshold = pooled.map_or(o.distance_at_95_tpr, |p| p.distance_at_95_tpr);
                stored.threshold = Some(threshold);
                println!("{}: {} (evidence all, {:?}) unknown above fused score {:.4}", b.name(), c.name(), fusion.aggregate, threshold);
                serde_json::to_value(stored)?
            }
            None => {
                println!("{}: {}{profile} unknown above distance {:.4}", b.name(), c.name(), o.distance_at_95_tpr);
                serde_json::to_value(UnknownRejection {
                    score: RejectionScore::NearestDistance,
                    threshold: o.distance_at_95_tpr,
                    tpr: 0.95,
                    fpr: Some(o.nearest_distance.fpr_at_95_tpr),
                    auroc: Some(o.nearest_distance.auroc),
                })?
            }
        };
        rules.insert(c.name(), value);
    }
    Ok(rules)
}

/// The every-sense thresholds of bundle `b`'s sensing profiles, by profile,
/// that were read under other weights than `rules` (the `evidence` entries
/// about to be written): a threshold on a fused score holds only for the
/// weights and aggregation it was read under. A configuration `rules` does
/// not hold is not written, so its thresholds stay.
fn stale_profile_thresholds(b: &vat_cmr::bundle::Bundle, rules: &serde_json::Map<String, serde_json::Value>) -> BTreeMap<String, Vec<String>> {
    let replaced = |c: &String| {
        let new = rules.get(c).and_then(|v| serde_json::from_value::<StoredFusion>(v.clone()).ok());
        match (b.manifest.evidence.get(c), new) {
            (_, None) => false,
            (None, Some(_)) => true,
            (Some(old), Some(new)) => old.weights != new.weights || old.aggregate != new.aggregate,
        }
    };
    let stale = b.manifest.sensing_profiles.iter().map(|(p, prof)| (p.clone(), prof.evidence_threshold.keys().filter(|c| replaced(c)).cloned().collect::<Vec<_>>()));
    stale.filter(|(_, configs)| !configs.is_empty()).collect()
}

/// `text` without the profiles' every-sense thresholds named in `stale`; a
/// profile left with none loses its `evidence_calibration`, and one left
/// with nothing at all is removed (as is `sensing_profiles` when empty).
fn without_profile_thresholds(text: &str, stale: &BTreeMap<String, Vec<String>>) -> anyhow::Result<String> {
    if stale.is_empty() {
        return Ok(text.to_string());
    }
    let manifest: serde_json::Value = serde_json::from_str(text)?;
    let mut profiles = manifest.get("sensing_profiles").cloned().context("no sensing_profiles")?;
    let all = profiles.as_object_mut().context("sensing_profiles is not a JSON object")?;
    for (p, configs) in stale {
        let Some(entry) = all.get_mut(p).and_then(|e| e.as_object_mut()) else { continue };
        if let Some(thresholds) = entry.get_mut("evidence_threshold").and_then(|t| t.as_object_mut()) {
            configs.iter().for_each(|c| drop(thresholds.remove(c)));
            if thresholds.is_empty() {
                entry.remove("evidence_threshold");
                entry.remove("evidence_calibration");
            }
        }
        if entry.is_empty() {
            all.remove(p);
        }
    }
    let profiles = if all.is_empty() { serde_json::Value::Null } else { profiles };
    with_keys(text, &[("sensing_profiles", profiles)])
}

/// `text` with the keys of `set` replaced or appended inside
/// `sensing_profiles.<profile>` (both made where absent), the profile's other
/// keys, the other profiles and every top-level key kept.
fn with_profile_keys(text: &str, profile: &str, set: &[(&str, serde_json::Value)]) -> anyhow::Result<String> {
    let manifest: serde_json::Value = serde_json::from_str(text)?;
    let mut profiles = manifest.get("sensing_profiles").cloned().unwrap_or_else(|| serde_json::json!({}));
    let entry = profiles.as_object_mut().context("sensing_profiles is not a JSON object")?.entry(profile).or_insert_with(|| serde_json::json!({}));
    let entry = entry.as_object_mut().with_context(|| format!("sensing_profiles.{profile} is not a JSON object"))?;
    for (key, value) in set {
        entry.insert(key.to_string(), value.clone());
    }
    with_keys(text, &[("sensing_profiles", profiles)])
}

/// A JSON object's keys in file order, each value as its original text.
struct OrderedObject(Vec<(String, Box<serde_json::value::RawValue>)>);

impl<'de> serde::Deserialize<'de> for OrderedObject {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Entries;
        impl<'de> serde::de::Visitor<'de> for Entries {
            type Value = OrderedObject;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a JSON object")
            }
            fn visit_map<M: serde::de::MapAccess<'de>>(self, mut m: M) -> Result<OrderedObject, M::Error> {
                let mut v = Vec::new();
                while let Some(entry) = m.next_entry()? {
                    v.push(entry);
                }
                Ok(OrderedObject(v))
            }
        }
        d.deserialize_map(Entries)
    }
}

/// `text` (a pretty-printed JSON object, as bundle.json is) with the keys of
/// `set` replaced in place or appended, in the file's indentation; a null
/// value removes its key.
fn with_keys(text: &str, set: &[(&str, serde_json::Value)]) -> anyhow::Result<String> {
    let OrderedObject(mut entries) = serde_json::from_str(text)?;
    entries.retain(|(k, _)| !set.iter().any(|(key, v)| key == k && v.is_null()));
    let set: Vec<_> = set.iter().filter(|(_, v)| !v.is_null()).collect();
    // the indentation of the first key's line (json.dump(indent=1) writes one space)
    let after_brace = text.trim_start().strip_prefix('{').unwrap_or_default();
    let indent: String = after_brace.trim_start_matches(['\n', '\r']).chars().take_while(|c| *c == ' ').collect();
    let indent = if indent.is_empty() { " ".to_string() } else { indent };
    for (key, value) in set {
        let mut pretty = Vec::new();
        let mut ser = serde_json::Serializer::with_formatter(&mut pretty, serde_json::ser::PrettyFormatter::with_indent(indent.as_bytes()));
        serde::Serialize::serialize(value, &mut ser)?;
        // one level deeper than the top-level object
        let raw = serde_json::value::RawValue::from_string(String::from_utf8(pretty)?.replace('\n', &format!("\n{indent}")))?;
        match entries.iter_mut().find(|(k, _)| k == key) {
            Some(e) => e.1 = raw,
            None => entries.push((key.to_string(), raw)),
        }
    }
    let body: Vec<String> = entries.iter().map(|(k, v)| format!("{indent}{}: {}", serde_json::Value::from(k.as_str()), v.get())).collect();
    let end = if text.ends_with('\n') { "\n" } else { "" };
    Ok(format!("{{\n{}\n}}{end}", body.join(",\n")))
}

#[cfg(test)]
mod tests {
    use super::*;

    const BUNDLE: &str = "{\n \"name\": \"robot_vt\",\n \"sensing_profiles\": {\"robot\": {\"evidence_threshold\": {\"vision->touch\": 0.5, \"touch->vision\": 0.25}, \
                          \"evidence_calibration\": {\"k\": 5}}, \"dark\": {\"evidence_threshold\": {\"vision->touch\": 0.125}}},\n \"opset\": 17\n}\n";

    fn profiles(text: &str) -> serde_json::Value {
        serde_json::from_str::<serde_json::Value>(text).unwrap()["sensing_profiles"].clone()
    }

    #[test]
    fn stale_profile_thresholds_are_removed_and_what_is_left_empty_goes_with_them() {
        let stale = |pairs: &[(&str, &[&str])]| pairs.iter().map(|(p, c)| (p.to_string(), c.iter().map(|s| s.to_string()).collect())).collect();
        // nothing stale: the text as it was, byte for byte
        assert_eq!(without_profile_thresholds(BUNDLE, &BTreeMap::new()).unwrap(), BUNDLE);
        // one threshold of one profile: the rest kept, the calibration kept while a threshold is left
        let one = without_profile_thresholds(BUNDLE, &stale(&[("robot", &["vision->touch"])])).unwrap();
        assert_eq!(profiles(&one)["robot"], serde_json::json!({"evidence_threshold": {"touch->vision": 0.25}, "evidence_calibration": {"k": 5}}));
        assert_eq!(profiles(&one)["dark"], profiles(BUNDLE)["dark"]);
        // a profile left with nothing is removed; with no profile left, so is the key, and the other keys stay in order
        let all = without_profile_thresholds(BUNDLE, &stale(&[("robot", &["vision->touch", "touch->vision"]), ("dark", &["vision->touch"])])).unwrap();
        assert_eq!(all, "{\n \"name\": \"robot_vt\",\n \"opset\": 17\n}\n");
        let robot = without_profile_thresholds(BUNDLE, &stale(&[("robot", &["vision->touch", "touch->vision"])])).unwrap();
        assert_eq!(profiles(&robot), serde_json::json!({"dark": {"evidence_threshold": {"vision->touch": 0.125}}}));
    }
}
