//! The `spiralwatch` binary: argument parsing and dispatch; the work lives in
//! `spiralwatch::cli::*`.

use clap::{Parser, Subcommand};

/// Early warning of thermal spiral vibrations on turbine-generators.
#[derive(Parser)]
#[command(name = "spiralwatch", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Convert a historical CSV log of 1X samples to an MCAP trace.
    ImportCsv(spiralwatch::cli::import_csv::ImportCsvArgs),
}

fn main() {
    let cli = Cli::parse();
    let result: spiralwatch::cli::CliResult = match cli.command {
        Command::ImportCsv(a) => spiralwatch::cli::import_csv::run(&a),
    };
    if let Err(e) = result {
        eprintln!("spiralwatch: {e}");
        std::process::exit(e.status);
    }
}
