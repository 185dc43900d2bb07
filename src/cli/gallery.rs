//! `vat-cmr gallery build|info|list|remove`: encode a dataset split (or
//! samples straight from the generator) into a gallery file, print what one
//! holds, list its objects, or remove entries from it (offline, on the file).

use std::path::PathBuf;

use anyhow::Context;
use clap::Subcommand;

use vat_cmr::bundle::BundleSet;
use vat_cmr::enrol::build::{build, synthetic, SyntheticSpec};
use vat_cmr::gallery::Gallery;
use vat_cmr::live::engine::check_object_id;
use vat_cmr::wire::GalleryListResponse;

#[derive(Debug, Subcommand)]
pub enum GalleryCommand {
    /// Encode a dataset split with the model bundles into a new gallery file.
    Build {
        /// Dataset directory (with manifest.json). Without it the samples come
        /// straight from the generator (--per-object train samples of each of
        /// the 20 catalogue objects, as `dataset generate --seed` renders them).
        #[arg(long)]
        data: Option<PathBuf>,
        /// Generator samples per object (without --data).
        #[arg(long, default_value_t = 5)]
        per_object: u32,
        /// Generator seed (without --data).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Split to encode.
        #[arg(long, default_value = "train")]
        split: String,
        /// A bundle directory or a directory of bundles.
        #[arg(long, default_value = "onnx/models")]
        models: PathBuf,
        /// Output file (must not exist).
        #[arg(long, default_value = "gallery.db")]
        out: PathBuf,
    },
    /// Print what a gallery file holds.
    Info {
        gallery: PathBuf,
        /// Check it against these bundles too.
        #[arg(long)]
        models: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// List a gallery file's objects and their entry ids (as /gallery/list answers).
    List {
        gallery: PathBuf,
        /// One object (default: all).
        #[arg(long, default_value = "")]
        object_id: String,
    },
    /// Remove entries from a gallery file (as /gallery/remove does; not while a node has it open).
    Remove {
        gallery: PathBuf,
        /// Every entry of this object (or, with --gallery-ids, the object they must belong to).
        #[arg(long, default_value = "")]
        object_id: String,
        /// Entry ids, comma-separated.
        #[arg(long, value_delimiter = ',')]
        gallery_ids: Vec<u32>,
    },
}

pub fn run(cmd: GalleryCommand) -> anyhow::Result<()> {
    match cmd {
        GalleryCommand::Build { data, per_object, seed, split, models, out } => {
            let bundles = BundleSet::load(&models).with_context(|| format!("loading bundles from {}", models.display()))?;
            let bar = indicatif::ProgressBar::new(0);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({eta})")
                    .expect("static template")
                    .progress_chars("=> "),
            );
            bar.set_message(format!("encoding {split}"));
            let progress = |done: usize, total: usize| {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            };
            let g = match data {
                Some(data) => build(&data, &split, &bundles, &out, &progress),
                None => {
                    anyhow::ensure!(per_object > 0, "--per-object must be at least 1");
                    anyhow::ensure!(split == "train", "--split applies to --data; generator samples are train samples");
                    synthetic(&SyntheticSpec { seed, per_object, ..Default::default() }, &bundles, &out, &progress)
                }
            }
            .with_context(|| format!("building gallery {}", out.display()))?;
            bar.finish_and_clear();
            print_info(&g, false);
        }
        GalleryCommand::Info { gallery, models, json } => {
            let g = Gallery::open(&gallery).with_context(|| format!("opening gallery {}", gallery.display()))?;
            if let Some(models) = models {
                let bundles = BundleSet::load(&models).with_context(|| format!("loading bundles from {}", models.display()))?;
                g.check_models(&bundles)?;
            }
            print_info(&g, json);
        }
        GalleryCommand::List { gallery, object_id } => {
            let g = Gallery::open(&gallery).with_context(|| format!("opening gallery {}", gallery.display()))?;
            if !object_id.is_empty() {
                check_object_id(&object_id)?;
            }
            let mut r = GalleryListResponse { success: true, ..Default::default() };
            for o in g.objects(&object_id)? {
                r.object_ids.push(o.object_id);
                r.entry_counts.push(o.gallery_ids.len() as u32);
                r.gallery_ids.extend(o.gallery_ids);
            }
            println!("{} objects, {} entries", r.object_ids.len(), r.gallery_ids.len());
            super::call::print_list(&r);
        }
        GalleryCommand::Remove { gallery, object_id, gallery_ids } => {
            let mut g = Gallery::open(&gallery).with_context(|| format!("opening gallery {}", gallery.display()))?;
            if !object_id.is_empty() {
                check_object_id(&object_id)?;
            }
            let n = g.remove_selected(&object_id, &gallery_ids)?;
            println!("removed {n} entries; {} left", g.len());
        }
    }
    Ok(())
}

fn print_info(g: &Gallery, json: bool) {
    let info = g.info();
    if json {
        println!("{}", serde_json::to_string_pretty(&info).expect("plain data"));
        return;
    }
    println!("gallery {} ({} bytes, schema v{})", info.path.display(), info.file_bytes, info.schema_version);
    println!("entries: {} ({} objects, {} labels)", info.entries, info.objects, info.labels);
    for (k, v) in &info.meta {
        println!("{k}: {v}");
    }
    for (name, files) in &info.bundles {
        println!("bundle {name}:");
        for (f, h) in files {
            println!("  {f} sha256 {h}");
        }
    }
    println!("sides:");
    for s in &info.sides {
        println!("  {s}");
    }
    println!("configurations: {}", info.configurations.join(", "));
}
