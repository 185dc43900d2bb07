//! Command-line surface: one clap subcommand per area, each in its own file.
//! Arguments are parsed and validated here; the work is done by the library.

mod dataset;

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
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Dataset(cmd) => dataset::run(cmd),
    }
}
