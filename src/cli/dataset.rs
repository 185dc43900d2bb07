//! `vat-cmr dataset generate|preview`.

use anyhow::Context;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use vat_cmr::dataset::{self, catalogue::RuleArgs, preview::SheetOptions, Catalogue, GenerateOptions, RenderOptions};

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
        /// How many objects to show.
        #[arg(long, default_value_t = 20)]
        objects: usize,
        /// Start at this object: a position in the manifest (0-based) or an object id.
        #[arg(long, default_value = "0")]
        objects_from: String,
    },
    /// Probe a procedural catalogue's confusable groups: per modality, how well
    /// 1-NN on raw features tells each object from the one it copies.
    Probe {
        #[arg(long, default_value_t = 0)]
        object_seed: u64,
        #[arg(long, default_value_t = 80)]
        objects: usize,
        /// Samples rendered per object (64 px, 22.05 kHz, 0.5 s).
        #[arg(long, default_value_t = 12)]
        samples: u64,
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
    /// Which objects: `paper` (the paper's 20 hand-written objects) or
    /// `procedural` (as many as --objects asks, drawn from --object-seed).
    #[arg(long, default_value = "paper")]
    catalogue: String,
    /// Seed of the procedural catalogue: another seed gives other, novel objects.
    #[arg(long)]
    object_seed: Option<u64>,
    /// Use the first N objects of the catalogue.
    #[arg(long, default_value_t = 20)]
    objects: usize,
    /// Procedural catalogue only: the share (0-1, steps of 0.01) of independently
    /// drawn objects whose colour, finish and relief follow their material, so
    /// that sight and touch carry what sound carries (0: catalogue 1.0.0).
    #[arg(long, default_value_t = 0.0)]
    coupling: f32,
    /// Procedural catalogue only: the chance (0-1, steps of 0.01) that an object
    /// is a copy of an earlier one varying one thing (material, colour, size or
    /// wall), the designed confusable pairs (0.5: catalogue 1.0.0).
    #[arg(long, default_value_t = 0.5)]
    siblings: f32,
    /// Procedural catalogue only, with --coupling: inside its material's ranges a
    /// coupled object's colour, relief and elastic constants follow one grade and
    /// its wall follows its size, so objects of one material differ in what is
    /// seen, felt and heard alike (catalogue 1.2.0).
    #[arg(long)]
    graded: bool,
    /// Procedural catalogue only, with --graded: the radius, height and the
    /// kind's proportion follow the grade too, so inside one material and kind
    /// the grade is all that tells objects apart (catalogue 1.3.0).
    #[arg(long)]
    graded_size: bool,
    /// A named world instead of the catalogue flags: `graded` is the default
    /// models' (`--catalogue procedural --coupling 1 --siblings 0 --graded
    /// --graded-size --condition touch.contact_elevation_deg=20 --condition
    /// camera.elevation_deg=20:40`); recorded in the manifest. --object-seed,
    /// --objects and --condition (over the world's) still apply.
    #[arg(long, conflicts_with_all = ["catalogue", "coupling", "siblings", "graded", "graded_size"])]
    world: Option<String>,
    #[command(flatten)]
    sensing: super::SensingArgs,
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
        DatasetCommand::Preview { data, out, objects, objects_from } => {
            let from = match objects_from.parse::<usize>() {
                Ok(position) => position,
                Err(_) => dataset::preview::object_position(&data, &objects_from).with_context(|| format!("previewing {}", data.display()))?,
            };
            let options = SheetOptions::default().from(from).count(objects);
            dataset::preview::write_sheet(&data, &out, &options).with_context(|| format!("previewing {}", data.display()))?;
            eprintln!("wrote {}", out.display());
            Ok(())
        }
        DatasetCommand::Probe { object_seed, objects, samples } => {
            Catalogue::procedural(object_seed).check(objects)?;
            anyhow::ensure!(samples >= 2, "--samples must be at least 2");
            let options = RenderOptions { image_size: 64, sample_rate_hz: 22_050, duration_s: 0.5, ..Default::default() };
            let table = dataset::probe::probe(object_seed, objects, samples, &options);
            print!("{}", table.markdown());
            Ok(())
        }
    }
}

/// The catalogue, sensing conditions and world name of the arguments.
fn catalogue_of(args: &GenerateArgs) -> anyhow::Result<(Catalogue, dataset::Conditions, Option<&'static str>)> {
    let mut conditions = args.sensing.conditions()?;
    let Some(name) = &args.world else {
        let rules = RuleArgs { coupling: args.coupling, siblings: args.siblings, graded: args.graded, graded_size: args.graded_size };
        return Ok((Catalogue::parse_with(&args.catalogue, args.object_seed, &rules)?, conditions, None));
    };
    let known = dataset::world::WORLDS.map(|w| w.name).join(", ");
    let world = dataset::world::World::by_name(name).with_context(|| format!("--world {name}: expected one of {known}"))?;
    let key = |c: &str| c.split('=').next().unwrap_or_default().to_string();
    for c in world.conditions.iter().filter(|w| !args.sensing.condition.iter().any(|u| key(u) == key(w))) {
        conditions.set(c)?;
    }
    Ok((world.catalogue(args.object_seed.unwrap_or(0)), conditions, Some(world.name)))
}

fn generate(args: GenerateArgs) -> anyhow::Result<()> {
    let (catalogue, conditions, world) = catalogue_of(&args)?;
    let opts = GenerateOptions {
        seed: args.seed,
        train: args.train,
        val: args.val,
        test: args.test,
        catalogue,
        objects: args.objects,
        render: RenderOptions { image_size: args.image_size, sample_rate_hz: args.sample_rate, duration_s: args.duration, conditions, ..Default::default() },
        force: args.force,
        world,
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
