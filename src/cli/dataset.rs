//! `vat-cmr dataset generate|preview`.

use anyhow::Context;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use vat_cmr::dataset::{self, GenerateOptions, RenderOptions};

#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Generate the synthetic dataset (defaults: the paper's 34,500 samples, 25,500/4,500/4,500).
    Generate(GenerateArgs),
    /// Draw a contact sheet: one row per object with its vision, touch and audio spectrogram.
    Preview {
        /// Dataset directory.
        #[arg(long)]
        data: PathBuf,
        /// Output PNG.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Output directory (created; must be empty unless --force).
    #[arg(long)]
    out: PathBuf,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[arg(long, default_value_t = 25_500)]
    train: usize,
    #[arg(long, default_value_t = 4_500)]
    val: usize,
    #[arg(long, default_value_t = 4_500)]
    test: usize,
    /// Side of the square vision and touch images (px).
    #[arg(long, default_value_t = 128)]
    image_size: u32,
    /// Audio sample rate (Hz).
    #[arg(long, default_value_t = 44_100)]
    sample_rate: u32,
    /// Audio clip length (s).
    #[arg(long, default_value_t = 1.0)]
    duration: f32,
    /// Use the first N objects of the catalogue.
    #[arg(long, default_value_t = 20)]
    objects: usize,
    /// Overwrite the dataset files in a non-empty output directory.
    #[arg(long)]
    force: bool,
    /// Worker threads (default: all cores). The output does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

pub fn run(cmd: DatasetCommand) -> anyhow::Result<()> {
    match cmd {
        DatasetCommand::Generate(args) => generate(args),
        DatasetCommand::Preview { data, out } => {
            dataset::preview::write_sheet(&data, &out).with_context(|| format!("previewing {}", data.display()))?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
    }
}

fn generate(args: GenerateArgs) -> anyhow::Result<()> {
    let opts = GenerateOptions {
        seed: args.seed,
        train: args.train,
        val: args.val,
        test: args.test,
        objects: args.objects,
        render: RenderOptions { image_size: args.image_size, sample_rate_hz: args.sample_rate, duration_s: args.duration, ..Default::default() },
        force: args.force,
    };
    opts.validate()?;
    let total = (opts.train + opts.val + opts.test) as u64;
    let bar = indicatif::ProgressBar::new(total).with_style(
        indicatif::ProgressStyle::with_template("{msg} [{elapsed_precise}] {wide_bar} {pos}/{len} samples ({per_sec}, eta {eta})")
            .expect("static template"),
    );
    bar.set_message("generating");
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads.unwrap_or(0)).build().context("starting worker threads")?;
    let start = std::time::Instant::now();
    let summary = pool
        .install(|| dataset::generate(&opts, &args.out, &|| bar.inc(1)))
        .with_context(|| format!("generating the dataset into {} (nothing was left behind)", args.out.display()))?;
    bar.finish_and_clear();
    eprintln!(
        "wrote {} samples to {} in {:.1} s (manifest sha256 {})",
        summary.samples,
        summary.out.display(),
        start.elapsed().as_secs_f64(),
        summary.manifest_sha256
    );
    Ok(())
}
