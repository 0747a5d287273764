//! One validation of a daemon configuration for every entry: `run --check`, the start of
//! the daemon and SIGHUP all call [`validate`], so whatever the checker accepts starts
//! (and reloads) without surprises. [`super::config::DaemonConfig::parse`] has already
//! checked every field on its own (types, bounds stated in the message); this adds what
//! needs more than the file: the log filter, the Zenoh config the daemon would open
//! (with its message-size limits), the rotor models and whether the machines fit them,
//! and the state directory (writable).

use std::collections::HashMap;
use std::path::Path;

use super::config::DaemonConfig;
use super::{logging, models, state, zenoh};
use crate::model::RotorModel;
use crate::monitor::config::MachineConfig;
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
    models::load_predictors(cfg)
}

/// Checks that a machine's probes and oil bearing exist in its rotor model: a probe at a
/// bearing the model does not have (a typo, "B10" for "B1") would otherwise be monitored
/// at no node, and an unknown `oil_bearing` would silently drive predictions with the
/// wrong bearing's oil state. Err: one sentence naming the machine, the field and the
/// model.
pub fn machine_fits_model(
    m: &MachineConfig,
    model: &RotorModel,
    model_path: &Path,
) -> Result<(), String> {
    let tags = || {
        model
            .bearings
            .iter()
            .map(|b| b.tag.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    };
    for (i, p) in m.probes.iter().enumerate() {
        if let Some(b) = &p.bearing
            && model.bearing_index(b).is_none()
        {
            return Err(format!(
                "machine {:?}: field `probes[{i}].bearing` names bearing {b:?}, which model {} does not have (it has {}).",
                m.machine,
                model_path.display(),
                tags()
            ));
        }
        if let Some(n) = p.node
            && n >= model.node_count()
        {
            return Err(format!(
                "machine {:?}: field `probes[{i}].node` is {n}, but model {} has nodes 0 to {}.",
                m.machine,
                model_path.display(),
                model.node_count().saturating_sub(1)
            ));
        }
    }
    if let Some(b) = &m.oil_bearing
        && model.bearing_index(b).is_none()
    {
        return Err(format!(
            "machine {:?}: field `oil_bearing` names bearing {b:?}, which model {} does not have (it has {}).",
            m.machine,
            model_path.display(),
            tags()
        ));
    }
    Ok(())
}
