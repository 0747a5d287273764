//! `spiralwatch import-csv LOG.csv -o TRACE.mcap`: a historical CSV log to a trace.
//! Bad rows are reported on stderr with their line number and reason and counted; the
//! valid rows are converted. Exit status 2 if nothing could be converted.

use std::path::PathBuf;

use clap::Args;

use super::{CliError, CliResult};
use crate::io::csv_log::{self, ImportError};
use crate::io::payload::Encoding;

/// Arguments of `import-csv`.
#[derive(Debug, Args)]
pub struct ImportCsvArgs {
    /// CSV log: columns timestamp,machine,probe,speed_rpm,amplitude_um_pp,phase_lag_deg
    /// (timestamp RFC 3339 or Unix seconds).
    pub log: PathBuf,
    /// Trace to write (MCAP).
    #[arg(short = 'o', long = "out")]
    pub out: PathBuf,
    /// Encoding of the trace: `cdr` (ROS 2 topics, the default) or `json` (Zenoh keys).
    #[arg(long, default_value = "cdr", value_parser = parse_encoding)]
    pub encoding: Encoding,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// An `--encoding` value that is neither `cdr` nor `json` (clap prints the sentence).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("encoding {0:?} is not cdr or json")]
pub struct UnknownEncoding(pub String);

/// Parses `cdr` / `json` for `--encoding`.
pub fn parse_encoding(s: &str) -> Result<Encoding, UnknownEncoding> {
    Encoding::parse(s).ok_or_else(|| UnknownEncoding(s.to_string()))
}

/// Runs `import-csv`.
pub fn run(args: &ImportCsvArgs) -> CliResult {
    let sum = csv_log::import(&args.log, &args.out, args.encoding).map_err(|e| match e {
        ImportError::Input(m) => CliError::input(m),
        ImportError::Trace(t) => t.into(),
    })?;
    let name = args.log.display();
    for b in &sum.bad_rows {
        eprintln!("{name} line {}: {}", b.line, b.reason);
    }
    if sum.skipped > sum.bad_rows.len() as u64 {
        eprintln!(
            "{name}: {} more bad rows not listed",
            sum.skipped - sum.bad_rows.len() as u64
        );
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&sum).map_err(|e| CliError::failure(e.to_string()))?
        );
    }
    let by: Vec<String> = sum
        .skipped_by_reason
        .iter()
        .map(|(k, n)| format!("{n} {k}"))
        .collect();
    eprintln!(
        "{name}: {} of {} rows written to {}{}{}.",
        sum.written,
        sum.rows,
        args.out.display(),
        if sum.skipped > 0 {
            format!("; {} rows skipped ({})", sum.skipped, by.join(", "))
        } else {
            String::new()
        },
        if sum.out_of_order > 0 {
            format!("; {} rows earlier than the row before", sum.out_of_order)
        } else {
            String::new()
        }
    );
    if sum.written == 0 && sum.rows > 0 {
        return Err(CliError::input(format!(
            "CSV log {name} has no valid row ({} rows, all skipped)",
            sum.rows
        )));
    }
    Ok(())
}
