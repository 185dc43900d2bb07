//! The `vat-cmr` command line: parses arguments, dispatches to the library,
//! and reports errors (with their context chain) in one place.

mod cli;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    if let Err(err) = cli::run(args) {
        eprintln!("error: {err:#}");
        std::process::exit(1);
    }
}
