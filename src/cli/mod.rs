//! The `spiralwatch` subcommands, one file each. Every command returns a [`CliError`]
//! whose kind decides the exit status (INTERFACES.md: 2 for bad input, 1 otherwise).

pub mod import_csv;
pub mod replay;

/// Why a command failed; the message is one sentence for the user.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct CliError {
    /// Exit status: 2 for bad input (files, fields, values), 1 for other failures.
    pub status: i32,
    /// One sentence naming the file, field or value at fault.
    pub message: String,
}

impl CliError {
    /// Bad input: a file, field or value the user supplied is wrong (exit status 2).
    pub fn input(message: impl Into<String>) -> Self {
        CliError {
            status: 2,
            message: message.into(),
        }
    }
    /// Any other failure (exit status 1).
    pub fn failure(message: impl Into<String>) -> Self {
        CliError {
            status: 1,
            message: message.into(),
        }
    }
}

impl From<crate::io::trace::TraceError> for CliError {
    fn from(e: crate::io::trace::TraceError) -> Self {
        if e.bad_input {
            CliError::input(e.to_string())
        } else {
            CliError::failure(e.to_string())
        }
    }
}

/// Result of a subcommand.
pub type CliResult = Result<(), CliError>;

pub mod alarm;
pub mod campbell;
pub mod chart;
pub mod console;
pub mod eigen;
pub mod estimate;
pub mod modes;
pub mod panic;
pub mod play;
pub mod progress;
pub mod report;
pub mod ros2_flags;
pub mod router;
pub mod run;
pub mod simulate;
pub mod verify;

use std::path::{Path, PathBuf};

use crate::model::RotorModel;

/// Load a rotor model for a command; a bad file is bad input (exit status 2).
pub fn load_model(path: &Path) -> Result<RotorModel, CliError> {
    RotorModel::load(path).map_err(|e| CliError::input(e.to_string()))
}

/// Print a JSON value on one line of stdout.
pub fn print_json(v: &serde_json::Value) {
    println!(
        "{}",
        serde_json::to_string(v).expect("JSON values serialise")
    );
}

/// Check a user-supplied speed in rpm.
pub fn speed_arg(rpm: f64, flag: &str) -> Result<f64, CliError> {
    if rpm.is_finite() && rpm > 0.0 {
        Ok(rpm)
    } else {
        Err(CliError::input(format!(
            "{flag} must be a positive speed in rpm, got {rpm}"
        )))
    }
}

/// The operating point `eigen` and `modes` are asked at: `--model`, `--speed-rpm`,
/// `--oil-c`, flattened into both (`modes` puts its own help on `--speed-rpm`).
#[derive(Debug, clap::Args)]
pub struct PointArgs {
    /// Rotor model file (TOML).
    #[arg(long)]
    pub model: PathBuf,
    /// Shaft speed, rpm.
    #[arg(long)]
    pub speed_rpm: f64,
    /// Oil inlet temperature, degC (default: each table's reference state).
    #[arg(long)]
    pub oil_c: Option<f64>,
}
