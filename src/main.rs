//! The `spiralwatch` binary: argument parsing and dispatch; the work lives in
//! `spiralwatch::cli::*`.

use clap::{Parser, Subcommand};
use spiralwatch::cli;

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
    ImportCsv(cli::import_csv::ImportCsvArgs),
    /// Run the Monitor over MCAP traces as fast as possible: events as JSON lines.
    Replay(cli::replay::ReplayArgs),
    /// Natural frequencies, damping and dominant direction (the paper's Fig. 12 table).
    Modes(cli::modes::Args),
    /// Campbell diagram: damped frequencies and damping against speed, critical speeds.
    Campbell(cli::campbell::Args),
    /// The thermal eigenvalue: alpha, nu, spiral period and direction.
    Eigen(cli::eigen::Args),
    /// Stability chart: threshold p/q (p*/q) against speed, as CSV and SVG.
    Chart(cli::chart::Args),
    /// p, p* and q from a heat-up history (paper section 6).
    Estimate(cli::estimate::Args),
    /// A physically consistent trace from a machine, its model and a scenario.
    Simulate(cli::simulate::Args),
    /// Reproduce the paper's Table 1 beside its values and a reference.
    Verify(cli::verify::Args),
    /// The daemon: live monitoring over Zenoh (embedded default without --config).
    Run(cli::run::RunArgs),
    /// Publish traces over Zenoh in time order, to feed a running daemon.
    Play(cli::play::PlayArgs),
    /// Fetch a machine's live report (HTML with the polar plots) from a running daemon.
    Report(cli::report::ReportArgs),
    /// Print the status of the machines a running daemon watches (JSON lines).
    Status(cli::report::StatusArgs),
    /// Acknowledge a machine's alarm on a running daemon.
    Ack(cli::report::AckArgs),
    /// Shelve a machine's spiral alarm on a running daemon for a stated time.
    Shelve(cli::alarm::ShelveArgs),
    /// Lift a machine's shelf before it expires.
    Unshelve(cli::alarm::UnshelveArgs),
    /// Take a machine, or one probe, out of service.
    OutOfService(cli::alarm::ServiceArgs),
    /// Return a machine, or one probe, to service.
    InService(cli::alarm::ServiceArgs),
    /// Print the alarm journal of a running daemon (who, what, when, why).
    Journal(cli::alarm::JournalArgs),
    /// A minimal Zenoh router for tests and small sites (zenohd for real sites).
    Router(cli::router::RouterArgs),
}

fn main() {
    // A panic prints one line without the build machine's source paths.
    cli::panic::install_hook();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::ImportCsv(a) => cli::import_csv::run(&a),
        Command::Replay(a) => cli::replay::run(&a),
        Command::Modes(a) => cli::modes::run(a),
        Command::Campbell(a) => cli::campbell::run(a),
        Command::Eigen(a) => cli::eigen::run(a),
        Command::Chart(a) => cli::chart::run(a),
        Command::Estimate(a) => cli::estimate::run(a),
        Command::Verify(a) => cli::verify::run(a),
        Command::Simulate(a) => cli::simulate::run(a),
        Command::Run(a) => cli::run::run(a),
        Command::Play(a) => cli::play::run(a),
        Command::Report(a) => cli::report::run(a),
        Command::Status(a) => cli::report::run_status(a),
        Command::Ack(a) => cli::report::run_ack(a),
        Command::Shelve(a) => cli::alarm::run_shelve(a),
        Command::Unshelve(a) => cli::alarm::run_unshelve(a),
        Command::OutOfService(a) => cli::alarm::run_service(a, false),
        Command::InService(a) => cli::alarm::run_service(a, true),
        Command::Journal(a) => cli::alarm::run_journal(a),
        Command::Router(a) => cli::router::run(a),
    };
    if let Err(e) = result {
        eprintln!("spiralwatch: {e}");
        std::process::exit(e.status);
    }
}
