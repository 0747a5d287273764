//! Rotor models for the machines that name one: each machine's `model` file (relative
//! to the machine file) is loaded with [`RotorModel`] and wrapped as the Monitor's
//! `Predictor` ([`ModelPredictor`]). Machines without a model run model-free. The
//! embedded default carries its demo model inside the binary, so `run` with no config
//! works from any directory.

use std::collections::HashMap;
use std::path::Path;

use super::config::{DaemonConfig, machine_id};
use crate::model::RotorModel;
use crate::monitor::predict::Predictor;
use crate::solve::ModelPredictor;

/// The demo model the embedded default's tg9 machine names.
const EMBEDDED_TG9_MODEL: &str = include_str!("../../config/models/tg9.toml");

/// One predictor per machine with a model. Err: one sentence naming the model file.
pub fn load_predictors(cfg: &DaemonConfig) -> Result<HashMap<String, Box<dyn Predictor>>, String> {
    let mut map: HashMap<String, Box<dyn Predictor>> = HashMap::new();
    let embedded = cfg.origin == super::config::EMBEDDED_ORIGIN;
    for (m, dir) in cfg.monitor.machines.iter().zip(&cfg.machine_dirs) {
        let Some(rel) = &m.model else { continue };
        let path = if rel.is_absolute() {
            rel.clone()
        } else {
            dir.join(rel)
        };
        let model = if embedded && rel.file_name() == Some(std::ffi::OsStr::new("tg9.toml")) {
            RotorModel::from_toml_str(EMBEDDED_TG9_MODEL, "embedded config/models/tg9.toml", None)
        } else {
            RotorModel::load(&path)
        }
        .map_err(|e| format!("machine {:?}: {e}", machine_id(m)))?;
        super::check::machine_fits_model(m, &model, &path)?;
        let p = ModelPredictor::new(model, &candidates(m)).map_err(|e| {
            format!(
                "machine {:?}, model {}: {e}.",
                machine_id(m),
                display(&path)
            )
        })?;
        map.insert(machine_id(m).to_string(), Box::new(p));
    }
    Ok(map)
}

fn display(p: &Path) -> String {
    p.display().to_string()
}

/// Hot-spot candidates the machine config names (empty: all of the model's).
fn candidates(m: &crate::monitor::config::MachineConfig) -> Vec<String> {
    m.hot_spots.clone()
}
