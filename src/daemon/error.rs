//! Why the daemon could not start: one sentence naming the file, setting or transport;
//! the underlying error is the [`source`](std::error::Error::source).

use super::check::CheckError;
use super::state::StateError;
use super::transport::StartError;
use crate::config::ConfigFileError;

/// Why [`super::serve`] stopped before serving, or could not drain: one sentence.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The configuration does not pass [`super::check::validate`].
    #[error(transparent)]
    Check(#[from] CheckError),
    /// The state directory cannot be locked or used.
    #[error(transparent)]
    State(#[from] StateError),
    /// The machines or models cannot be loaded again after a discarded snapshot.
    #[error(transparent)]
    Config(#[from] ConfigFileError),
    /// No transport is enabled, so nothing could arrive.
    #[error("{origin}: no transport is enabled (set [zenoh] enabled = true).")]
    NoTransport {
        /// The config file.
        origin: String,
    },
    /// A transport did not start (session, endpoints, ...).
    #[error("{name} transport: {source}")]
    Transport {
        /// The transport (`zenoh`, ...).
        name: &'static str,
        /// Its error.
        source: StartError,
    },
    /// The final state could not be written at shutdown (the daemon drained; the state
    /// on disk is older than its own): the exit is a failure, so systemd and the
    /// operator see it.
    #[error("the final state was not written: {0}")]
    FinalSave(String),
    /// SIGTERM/SIGINT/SIGHUP handlers cannot be installed.
    #[error("cannot install a signal handler: {0}.")]
    Signals(#[source] std::io::Error),
}
