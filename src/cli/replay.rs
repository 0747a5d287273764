//! `spiralwatch replay TRACE... [--config FILE] [--out F.jsonl] [--report DIR] [--json]`:
//! parses the arguments, runs the replay engine ([`crate::replay`]) and prints. Events go
//! out as JSON lines (stdout or `--out`); a progress bar is drawn only when stderr is a
//! terminal; a one-paragraph summary ends the run.
//!
//! Without `--config` the Monitor runs model-free and accepts every machine it sees.
//! `--config` takes a daemon config (`config/spiralwatch.toml`) or a single machine file
//! (`config/machines/*.toml`, with the rotor model it names).

use std::io::{BufWriter, IsTerminal, Write};
use std::path::PathBuf;

use clap::Args;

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
    /// Print the summary as JSON (on stdout when --out is given, else on stderr).
    #[arg(long)]
    pub json: bool,
    /// Never draw a progress bar.
    #[arg(long)]
    pub no_progress: bool,
    /// Threads: 1 does everything on one core; N >= 2 reads and decodes on one thread
    /// and spreads the machines over N Monitors, each on a thread of its own (for
    /// traces of many machines; the events are byte for byte those of one thread).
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
        None => Box::new(BufWriter::with_capacity(1 << 16, std::io::stdout().lock())),
    };
    let mut report = args.report.as_ref().map(|_| ReportData::new());
    let bar = (!args.no_progress && std::io::stderr().is_terminal()).then(|| {
        let b = indicatif::ProgressBar::new(reader.total_bytes());
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {bytes}/{total_bytes} {msg} ({eta} left)",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let threads = if args.threads == 1 {
        Threads::One
    } else {
        Threads::Machines(usize::from(args.threads))
    };
    let (sum, _monitor) = replay_with(
        setup,
        &mut reader,
        &mut out,
        report.as_mut(),
        |r, n| {
            if let Some(b) = &bar {
                b.set_position(r.bytes_read());
                b.set_message(format!("{n} items"));
            }
        },
        threads,
    )?;
    drop(out);
    if let Some(b) = bar {
        b.finish_and_clear();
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
