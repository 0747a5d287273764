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
enum Command {}

fn main() {
    let cli = Cli::parse();
    let result: spiralwatch::cli::CliResult = match cli.command {};
    if let Err(e) = result {
        eprintln!("spiralwatch: {e}");
        std::process::exit(e.status);
    }
}
