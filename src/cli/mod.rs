//! The `spiralwatch` subcommands, one file each. Every command returns a [`CliError`]
//! whose kind decides the exit status (INTERFACES.md: 2 for bad input, 1 otherwise).

use std::fmt;

pub mod play;
pub mod run;

/// Why a command failed; the message is one sentence for the user.
#[derive(Debug)]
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

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for CliError {}

/// Result of a subcommand.
pub type CliResult = Result<(), CliError>;
