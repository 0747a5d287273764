//! `spiralwatch simulate`: a physically consistent trace from a machine config, its rotor
//! model and a scenario file.

use std::path::PathBuf;

use clap::Args as ClapArgs;
use serde_json::json;

use super::progress::wrote;
use super::{CliError, CliResult, print_json};
use crate::config::{Files, load_machine};
use crate::io::payload::Encoding;
use crate::io::trace::TraceWriter;
use crate::sim::{Scenario, simulate};

/// Message encoding of the written trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TraceEncoding {
    /// ROS 2 channels, CDR messages (as `ros2 bag record -s mcap` writes them).
    Cdr,
    /// Zenoh-key channels, JSON messages.
    Json,
}

/// Arguments of `simulate`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Machine config (TOML, `config/machines/`); its model is read relative to it.
    #[arg(long)]
    pub machine: PathBuf,
    /// Scenario file (TOML, `config/scenarios/`).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Output trace (MCAP).
    #[arg(short = 'o', long = "out")]
    pub out: PathBuf,
    /// Message encoding.
    #[arg(long, value_enum, default_value = "cdr")]
    pub encoding: TraceEncoding,
    /// Machine-readable summary.
    #[arg(long)]
    pub json: bool,
}

/// Run `simulate`.
pub fn run(a: Args) -> CliResult {
    let machine =
        load_machine(Files::Disk, &a.machine).map_err(|e| CliError::input(e.to_string()))?;
    let model = machine.model.ok_or_else(|| {
        CliError::input(format!(
            "machine config '{}' names no rotor model, which simulate needs",
            a.machine.display()
        ))
    })?;
    let text = std::fs::read_to_string(&a.scenario).map_err(|e| {
        CliError::input(format!(
            "cannot read scenario '{}' ({e})",
            a.scenario.display()
        ))
    })?;
    let scenario = Scenario::from_toml_str(&text, &a.scenario.display().to_string())
        .map_err(|e| CliError::input(e.to_string()))?;
    let enc = match a.encoding {
        TraceEncoding::Cdr => Encoding::Cdr,
        TraceEncoding::Json => Encoding::Json,
    };
    let mut w = TraceWriter::create(&a.out, enc).map_err(|e| CliError::failure(e.to_string()))?;
    let summary = simulate(&machine.config, model, &scenario, |s| w.write(&s)).map_err(|e| {
        if e.is_bad_input() {
            CliError::input(e.to_string())
        } else {
            CliError::failure(e.to_string())
        }
    })?;
    w.finish().map_err(|e| CliError::failure(e.to_string()))?;
    if a.json {
        wrote(
            "simulate",
            &a.out,
            &format!(
                "{} 1X samples, {} oil samples",
                summary.vectors, summary.oil_states
            ),
        );
        print_json(
            &json!({"trace": a.out, "vectors": summary.vectors, "oil_states": summary.oil_states, "operating_points": summary.operating_points,
            "first_exponents": summary.first_exponents.iter().map(|s| json!({"alpha_per_s": s.re, "spiral_rate_rad_s": s.im})).collect::<Vec<_>>()}),
        );
    } else {
        eprintln!(
            "simulate: wrote {} ({} 1X samples, {} oil samples, {} operating points){}",
            a.out.display(),
            summary.vectors,
            summary.oil_states,
            summary.operating_points,
            summary
                .first_exponents
                .first()
                .map(|s| format!(
                    "; thermal exponent at the start: alpha = {:.3e} 1/s, period {:.0} s",
                    s.re,
                    2.0 * std::f64::consts::PI / s.im.abs()
                ))
                .unwrap_or_default()
        );
    }
    Ok(())
}
