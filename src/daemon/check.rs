//! One validation of a daemon configuration for every entry: `run --check`, the start of
//! the daemon and SIGHUP all call [`validate`], so whatever the checker accepts starts
//! (and reloads) without surprises. [`crate::config::DaemonConfig::parse`] has already
//! checked every field on its own (types, bounds stated in the message); this adds what
//! needs more than the file: the log filter, the Zenoh config the daemon would open
//! (with its message-size limits), the rotor models and whether the machines fit them,
//! and the state directory (writable).

use std::collections::HashMap;

use super::{logging, state, zenoh};
use crate::config::{ConfigFileError, DaemonConfig};
use crate::monitor::predict::Predictor;

/// The predictors of the machines with a model, built while validating (so the caller
/// does not load the models twice).
pub type Predictors = HashMap<String, Box<dyn Predictor>>;

/// Why a configuration cannot run: one sentence naming the file and the field; the
/// underlying error is the [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// `log_level` is not a filter.
    #[error("{origin}: {source}")]
    Log {
        /// The config file.
        origin: String,
        /// The filter's error.
        source: logging::LogError,
    },
    /// The Zenoh settings (or the json5 file they name) are refused by zenoh.
    #[error("{origin}: {source}")]
    Zenoh {
        /// The config file, or the json5 passthrough file when there is one.
        origin: String,
        /// Zenoh's error.
        source: zenoh::ZenohError,
    },
    /// The state directory is unusable.
    #[error(transparent)]
    State(#[from] state::StateError),
    /// A machine file or rotor model is refused.
    #[error(transparent)]
    Config(#[from] ConfigFileError),
}

/// Validates everything the daemon needs from `cfg` before it starts (or before a reload
/// replaces the running configuration).
pub fn validate(cfg: &DaemonConfig) -> Result<Predictors, CheckError> {
    logging::check(&cfg.log_level).map_err(|source| CheckError::Log {
        origin: cfg.origin.clone(),
        source,
    })?;
    if cfg.zenoh.enabled {
        zenoh::session_config(&cfg.zenoh, cfg.max_payload_bytes).map_err(|source| {
            CheckError::Zenoh {
                origin: match &cfg.zenoh.config_file {
                    Some(f) => f.display().to_string(),
                    None => cfg.origin.clone(),
                },
                source,
            }
        })?;
    }
    if let Some(dir) = &cfg.state_dir {
        state::check_writable(dir)?;
    }
    Ok(crate::config::load_predictors(cfg)?)
}
