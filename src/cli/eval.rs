//! `vat-cmr eval`: the paper's protocol (test queries, train gallery) for
//! every configuration the bundles serve, computed in Rust from tract
//! embeddings; prints a table and writes JSON keyed by configuration name.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use vat_cmr::bundle::BundleSet;
use vat_cmr::eval::evaluate;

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
    /// Write JSON results here.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(a: EvalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.k > 0, "--k must be positive");
    let bundles = BundleSet::load(&a.models).with_context(|| format!("loading bundles from {}", a.models.display()))?;
    let scores = evaluate(&bundles, &a.data, &a.gallery_split, &a.query_split, a.k, &|split, done, total| {
        eprint!("\rencoding {split}: {done}/{total}   ");
        if done == total {
            eprintln!();
        }
    })
    .with_context(|| format!("evaluating on {}", a.data.display()))?;
    let key = format!("map_at_{}", a.k);
    let mut json = serde_json::Map::new();
    println!("{:<24} {:>9} {:>9}", "configuration", format!("MAP@{}", a.k), "mAP");
    for (c, s) in &scores {
        println!("{:<24} {:>9.4} {:>9.4}", c.name(), s.map_at_k, s.map);
        json.insert(c.name(), serde_json::json!({ key.clone(): s.map_at_k, "map": s.map }));
    }
    if let Some(out) = a.out {
        let text = serde_json::to_string_pretty(&serde_json::Value::Object(json))?;
        std::fs::write(&out, text + "\n").with_context(|| format!("writing {}", out.display()))?;
    }
    Ok(())
}
