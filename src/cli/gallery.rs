//! `vat-cmr gallery build|info|list|remove|copy`: encode a dataset split (or
//! samples straight from the generator) into a gallery file, print what a
//! gallery holds (a file or a `postgresql://` URL), list its objects, remove
//! entries from it, or copy it to the other store, checking counts and
//! model fingerprints.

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
        /// A gallery file or a postgresql:// URL.
        gallery: String,
        /// Check it against these bundles too.
        #[arg(long)]
        models: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// List a gallery file's objects and their entry ids (as /gallery/list answers).
    List {
        /// A gallery file or a postgresql:// URL.
        gallery: String,
        /// One object (default: all).
        #[arg(long, default_value = "")]
        object_id: String,
    },
    /// Remove entries from a gallery file (as /gallery/remove does; not while a node has it open).
    Remove {
        /// A gallery file or a postgresql:// URL.
        gallery: String,
        /// Every entry of this object (or, with --gallery-ids, the object they must belong to).
        #[arg(long, default_value = "")]
        object_id: String,
        /// Entry ids, comma-separated.
        #[arg(long, value_delimiter = ',')]
        gallery_ids: Vec<u32>,
    },
    /// Copy a gallery to another store (SQLite file <-> postgresql:// URL),
    /// entry ids kept; checks the entry counts and model fingerprints after.
    Copy {
        /// The gallery to copy (a file or a URL).
        from: String,
        /// Where to copy it: a file that does not exist, or a database without a gallery.
        to: String,
        /// Entries per transaction.
        #[arg(long, default_value_t = 500)]
        batch: usize,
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
            let g = open(&gallery)?;
            if let Some(models) = models {
                let bundles = BundleSet::load(&models).with_context(|| format!("loading bundles from {}", models.display()))?;
                g.check_models(&bundles)?;
            }
            print_info(&g, json);
        }
        GalleryCommand::List { gallery, object_id } => {
            let g = open(&gallery)?;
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
            let mut g = open(&gallery)?;
            if !object_id.is_empty() {
                check_object_id(&object_id)?;
            }
            let n = g.remove_selected(&object_id, &gallery_ids)?;
            println!("removed {n} entries; {} left", g.len());
        }
        GalleryCommand::Copy { from, to, batch } => copy(&from, &to, batch)?,
    }
    Ok(())
}

/// Opens a gallery file or URL (the error names it, never a password).
fn open(location: &str) -> anyhow::Result<Gallery> {
    let shown = vat_cmr::gallery::location::redact(location);
    Gallery::open_at(location, false).with_context(|| format!("opening gallery {shown}"))
}

/// `gallery copy`: the layout, then the entries in batches (each one
/// transaction), then the copy opened afresh and compared with the source.
fn copy(from: &str, to: &str, batch: usize) -> anyhow::Result<()> {
    anyhow::ensure!(batch > 0, "--batch must be at least 1");
    let src = open(from)?;
    let shown = vat_cmr::gallery::location::redact(to);
    let mut dst = Gallery::create_at(to, &src.layout()).with_context(|| format!("creating gallery {shown}"))?;
    let t0 = std::time::Instant::now();
    let mut done = 0;
    while done < src.len() {
        let end = (done + batch).min(src.len());
        done += dst.copy_entries(&src, done..end).with_context(|| format!("copying entries to {shown}"))?;
    }
    drop(dst);
    let copy = open(to)?;
    let (a, b) = (src.info(), copy.info());
    anyhow::ensure!(a.entries == b.entries && a.objects == b.objects, "{shown}: {} entries of {} objects after the copy, the source has {} of {}", b.entries, b.objects, a.entries, a.objects);
    anyhow::ensure!(a.bundles == b.bundles, "{shown}: the copy's model fingerprints differ from the source's");
    anyhow::ensure!(a.configurations == b.configurations, "{shown}: the copy serves other configurations than the source");
    let ids = |g: &Gallery| g.entries().iter().map(|e| (e.id, e.object_id.clone())).collect::<Vec<_>>();
    anyhow::ensure!(ids(&src) == ids(&copy), "{shown}: the copy's entries differ from the source's");
    println!("copied {} entries ({} objects) from {} to {shown} in {:.1} s; counts and model fingerprints match", b.entries, b.objects, src.path().display(), t0.elapsed().as_secs_f64());
    Ok(())
}

fn print_info(g: &Gallery, json: bool) {
    let info = g.info();
    if json {
        println!("{}", serde_json::to_string_pretty(&info).expect("plain data"));
        return;
    }
    println!("gallery {} ({}, {} bytes, schema v{})", info.path.display(), info.store, info.file_bytes, info.schema_version);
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
