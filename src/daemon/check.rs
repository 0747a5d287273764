//! One validation of a daemon configuration for every entry: `run --check`, the start of
//! the daemon and SIGHUP all call [`validate`], so whatever the checker accepts starts
//! (and reloads) without surprises. [`crate::config::DaemonConfig::parse`] has already
//! checked every field on its own (types, bounds stated in the message); this adds what
//! needs more than the file: the log filter, the Zenoh config the daemon would open
//! (with its message-size limits), the rotor models and whether the machines fit them,
//! and the state directory (writable).

use std::collections::HashMap;

use super::{logging, state, zenoh};
use crate::config::DaemonConfig;
use crate::monitor::predict::Predictor;

/// The predictors of the machines with a model, built while validating (so the caller
/// does not load the models twice).
pub type Predictors = HashMap<String, Box<dyn Predictor>>;

/// Validates everything the daemon needs from `cfg` before it starts (or before a reload
/// replaces the running configuration). Err: one sentence naming the file and the field.
pub fn validate(cfg: &DaemonConfig) -> Result<Predictors, String> {
    logging::check(&cfg.log_level).map_err(|e| format!("{}: {e}", cfg.origin))?;
    if cfg.zenoh.enabled {
        zenoh::session_config(&cfg.zenoh, cfg.max_payload_bytes).map_err(|e| {
            match &cfg.zenoh.config_file {
                Some(f) => format!("{}: {e}", f.display()),
                None => format!("{}: {e}", cfg.origin),
            }
        })?;
    }
    if let Some(dir) = &cfg.state_dir {
        state::check_writable(dir)?;
    }
    crate::config::load_predictors(cfg).map_err(|e| e.to_string())
}
