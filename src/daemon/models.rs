//! Rotor models for the machines that name one: each machine's `model` file (relative
//! to the machine file) is loaded and wrapped as the Monitor's `Predictor`. Machines
//! without a model run model-free.

use std::collections::HashMap;

use tracing::warn;

use super::config::{DaemonConfig, machine_id};
use crate::monitor::predict::Predictor;

/// One predictor per machine with a model. Err: one sentence naming the model file.
pub fn load_predictors(cfg: &DaemonConfig) -> Result<HashMap<String, Box<dyn Predictor>>, String> {
    let map: HashMap<String, Box<dyn Predictor>> = HashMap::new();
    for (m, dir) in cfg.monitor.machines.iter().zip(&cfg.machine_dirs) {
        if let Some(model) = &m.model {
            warn!(
                machine = machine_id(m),
                model = %dir.join(model).display(),
                "rotor models are not available in this build yet; the machine runs model-free"
            );
        }
    }
    Ok(map)
}
