//! Command-line surface: one clap subcommand per area, each in its own file.
//! Arguments are parsed and validated here; the work is done by the library.

mod dataset;
mod eval;
mod gallery;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "vat-cmr", version, about = "Visual-audio-tactile cross-modal retrieval for robots")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Generate or inspect the synthetic visual-audio-tactile dataset.
    #[command(subcommand)]
    Dataset(dataset::DatasetCommand),
    /// Build a gallery file from a dataset split, or show one.
    #[command(subcommand)]
    Gallery(gallery::GalleryCommand),
    /// Evaluate MAP@k and mAP (test queries, train gallery) for every served configuration.
    Eval(eval::EvalArgs),
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Dataset(cmd) => dataset::run(cmd),
        Command::Gallery(cmd) => gallery::run(cmd),
        Command::Eval(args) => eval::run(args),
    }
}
