//! `vat-cmr dataset ...`

use clap::Subcommand;

#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Generate the dataset (work in progress).
    Generate {},
}

pub fn run(cmd: DatasetCommand) -> anyhow::Result<()> {
    match cmd {
        DatasetCommand::Generate {} => anyhow::bail!("not implemented yet"),
    }
}
