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
    /// The daemon: live monitoring over Zenoh (embedded default without --config).
    Run(spiralwatch::cli::run::RunArgs),
    /// Publish traces over Zenoh in time order, to feed a running daemon.
    Play(spiralwatch::cli::play::PlayArgs),
}

fn main() {
    let cli = Cli::parse();
    let result: spiralwatch::cli::CliResult = match cli.command {
        Command::Run(a) => spiralwatch::cli::run::run(a),
        Command::Play(a) => spiralwatch::cli::play::run(a),
    };
    if let Err(e) = result {
        eprintln!("spiralwatch: {e}");
        std::process::exit(e.status);
    }
}
