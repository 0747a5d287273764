//! `spiralwatch replay TRACE... [--config FILE] [--out F.jsonl] [--report DIR] [--json]`:
//! parses the arguments, runs the replay engine ([`crate::replay`]) and prints. Events go
//! out as JSON lines (stdout or `--out`), byte for byte what the engine writes; only
//! when stdout is a terminal (and neither `--out` nor `--json` is given) they are
//! printed for people instead, one line each (time, machine, level, kind, message),
//! followed by a status table of every machine. A progress bar (bytes, samples, trace
//! time, rate) is drawn only when stderr is a terminal; a one-paragraph summary ends
//! the run.
//!
//! Without `--config` the Monitor runs model-free and accepts every machine it sees.
//! `--config` takes a daemon config (`config/spiralwatch.toml`) or a single machine file
//! (`config/machines/*.toml`, with the rotor model it names).

use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;

use super::console::{EventLines, status_table, utc};
use super::progress::{Progress, Unit, stdout_is_terminal, wrote};
use super::{CliError, CliResult};
use crate::io::trace::TraceReader;
use crate::replay::{ReplayError, Threads, load_setup, model_free, replay_with};
use crate::report::ReportData;

/// Arguments of `replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// MCAP traces (ROS 2/CDR or JSON); several are merged in time order.
    #[arg(required = true)]
    pub traces: Vec<PathBuf>,
    /// Daemon config (spiralwatch.toml) or machine file (config/machines/*.toml).
    /// Without it: model-free, every machine accepted.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Write the events (JSON lines) here instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the report (SVG polar, APHT and level plots, index.html) into this directory.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// JSON lines even on a terminal, and the summary as JSON (on stdout when --out is
    /// given, else on stderr).
    #[arg(long)]
    pub json: bool,
    /// Never draw a progress bar.
    #[arg(long)]
    pub no_progress: bool,
    /// Threads: 1 does everything on one core; N >= 2 spreads the machines over N
    /// Monitors, each on a thread of its own, with several files each decoded on a
    /// thread of its own (for traces of many machines; the events are byte for byte
    /// those of one thread).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=64))]
    pub threads: u8,
}

impl From<ReplayError> for CliError {
    fn from(e: ReplayError) -> Self {
        if e.is_bad_input() {
            CliError::input(e.to_string())
        } else {
            CliError::failure(e.to_string())
        }
    }
}

/// Runs `replay`.
pub fn run(args: &ReplayArgs) -> CliResult {
    let setup = match &args.config {
        Some(p) => load_setup(p)?,
        None => model_free(),
    };
    let mut reader = TraceReader::open(&args.traces)?;
    // For people only when stdout is a terminal and no JSON is asked for: piped output
    // is the engine's JSON lines unchanged.
    let people = args.out.is_none() && !args.json && stdout_is_terminal();
    let progress = Progress::new(
        reader.total_bytes(),
        Unit::Bytes,
        "replay",
        !args.no_progress,
    );
    let mut out: Box<dyn Write> = match &args.out {
        Some(p) => Box::new(BufWriter::with_capacity(
            1 << 16,
            std::fs::File::create(p).map_err(|e| {
                CliError::input(format!(
                    "events file {} cannot be created: {e}",
                    p.display()
                ))
            })?,
        )),
        None if people => Box::new(EventLines::new(std::io::stdout().lock(), progress.clone())),
        None => Box::new(BufWriter::with_capacity(1 << 16, std::io::stdout().lock())),
    };
    let mut report = args.report.as_ref().map(|_| ReportData::new());
    let threads = if args.threads == 1 {
        Threads::One
    } else {
        Threads::Machines(usize::from(args.threads))
    };
    let started = Instant::now();
    let (sum, monitor) = replay_with(
        setup,
        &mut reader,
        &mut out,
        report.as_mut(),
        |r, n| {
            progress.set(r.bytes_read());
            progress.message(|| {
                let rate = n as f64 / started.elapsed().as_secs_f64().max(1e-9);
                match r.last_stamp_ns() {
                    Some(t) => format!("{n} items, trace at {}, {rate:.0} items/s", utc(t)),
                    None => format!("{n} items, {rate:.0} items/s"),
                }
            });
        },
        threads,
    )?;
    drop(out);
    progress.finish();
    if people {
        let statuses: Vec<serde_json::Value> = monitor
            .statuses()
            .iter()
            .filter_map(|st| serde_json::to_value(st).ok())
            .collect();
        if !statuses.is_empty() {
            println!();
            print!("{}", status_table(&statuses));
        }
    }
    if let Some(p) = &args.out {
        wrote("replay", p, &format!("{} events as JSON lines", sum.events));
    }
    if let (Some(dir), Some(r)) = (&args.report, &report) {
        let files = r.write(dir).map_err(|e| {
            CliError::failure(format!(
                "report cannot be written to {}: {e}",
                dir.display()
            ))
        })?;
        eprintln!(
            "Report: {} ({} files).",
            dir.join("index.html").display(),
            files.len()
        );
    }
    if args.json {
        let j = serde_json::to_string(&sum).map_err(|e| CliError::failure(e.to_string()))?;
        if args.out.is_some() {
            println!("{j}");
        } else {
            eprintln!("{j}");
        }
    } else {
        eprintln!("{}", sum.paragraph());
    }
    Ok(())
}
