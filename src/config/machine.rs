//! One loader for a machine: its file (`config/machines/*.toml`), the rotor model the
//! file names (relative to the machine file) and the Monitor's predictor on that model.
//! `replay`, `simulate` and the daemon all go through [`load_machine`] (or, for machines
//! a daemon config lists, through [`Machine::with_model`] on the parsed machine), so a
//! machine means the same thing to every command.
//!
//! Files are read through [`Files`]: the file system, or the files compiled into the
//! binary for the embedded default (`config/demo.toml` and what it names), looked up by
//! their path relative to `config/`. No file name is special: the embedded default goes
//! through the same code as a file on disk.

use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use super::ConfigFileError;
use crate::model::RotorModel;
use crate::monitor::config::{MachineConfig, ProbeConfig, Rotation};
use crate::solve::ModelPredictor;
use crate::solve::slow::ProbeLocation;

/// The configuration files compiled into the binary, by path relative to `config/`.
const EMBEDDED_FILES: &[(&str, &str)] = &[
    ("demo.toml", include_str!("../../config/demo.toml")),
    (
        "machines/tg9.toml",
        include_str!("../../config/machines/tg9.toml"),
    ),
    (
        "models/tg9.toml",
        include_str!("../../config/models/tg9.toml"),
    ),
];

/// Where configuration files are read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Files {
    /// The file system.
    Disk,
    /// The files compiled into the binary (the embedded default and what it names),
    /// found by their path relative to `config/`.
    Embedded,
}

impl Files {
    /// The text of `path`, or `Err` with the IO error (for the embedded files:
    /// `NotFound` when the binary does not carry that path).
    pub fn read(self, path: &Path) -> std::io::Result<String> {
        match self {
            Files::Disk => std::fs::read_to_string(path),
            Files::Embedded => {
                let key = normalize(path);
                EMBEDDED_FILES
                    .iter()
                    .find(|(name, _)| Path::new(name) == key)
                    .map(|(_, text)| text.to_string())
                    .ok_or_else(|| {
                        std::io::Error::new(
                            std::io::ErrorKind::NotFound,
                            "not among the files compiled into the binary",
                        )
                    })
            }
        }
    }

    /// How `path` is named in messages: the path itself, or `embedded config/<path>`.
    pub fn origin(self, path: &Path) -> String {
        match self {
            Files::Disk => path.display().to_string(),
            Files::Embedded => format!("embedded config/{}", normalize(path).display()),
        }
    }
}

/// `path` with `.` dropped and `dir/..` folded, lexically (embedded files have no
/// directory to ask).
fn normalize(path: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    out.push("..");
                }
            }
            other => out.push(other),
        }
    }
    out
}

/// `rel` relative to `dir`, unless it is absolute.
pub fn resolve(dir: &Path, rel: &Path) -> PathBuf {
    if rel.is_absolute() {
        rel.to_path_buf()
    } else {
        dir.join(rel)
    }
}

/// A machine ready to monitor: its config, its rotor model and the predictor on it
/// (both None for a model-free machine).
pub struct Machine {
    /// The machine config.
    pub config: MachineConfig,
    /// The rotor model the config names.
    pub model: Option<Arc<RotorModel>>,
    /// Where the model was read from.
    pub model_path: Option<PathBuf>,
    /// The Monitor's predictor for the machine's hot-spot candidates.
    pub predictor: Option<ModelPredictor>,
}

/// Reads the machine config at `path` (validated; errors name file, field and value).
pub fn machine_config(files: Files, path: &Path) -> Result<MachineConfig, ConfigFileError> {
    let text = files.read(path).map_err(|source| ConfigFileError::Read {
        what: "machine config",
        path: files.origin(path),
        source,
    })?;
    Ok(MachineConfig::from_toml_str(&text, &files.origin(path))?)
}

/// Loads a machine file, the rotor model it names and the predictor on it.
pub fn load_machine(files: Files, path: &Path) -> Result<Machine, ConfigFileError> {
    let config = machine_config(files, path)?;
    Machine::with_model(files, config, path.parent().unwrap_or(Path::new(".")))
}

impl Machine {
    /// Completes a parsed machine config with its model (read relative to `dir`, the
    /// directory of the file that holds the config) and predictor.
    pub fn with_model(
        files: Files,
        config: MachineConfig,
        dir: &Path,
    ) -> Result<Machine, ConfigFileError> {
        let Some(rel) = &config.model else {
            return Ok(Machine {
                config,
                model: None,
                model_path: None,
                predictor: None,
            });
        };
        let path = resolve(dir, rel);
        let origin = files.origin(&path);
        let model = files
            .read(&path)
            .map_err(|e| crate::model::ModelError {
                origin: origin.clone(),
                field: String::new(),
                message: format!("cannot read the model file ({e})"),
            })
            .and_then(|text| {
                let base = (files == Files::Disk).then(|| path.parent()).flatten();
                RotorModel::from_toml_str(&text, &origin, base)
            })
            .map_err(|source| ConfigFileError::Model {
                machine: config.machine.clone(),
                source,
            })?;
        machine_fits_model(&config, &model, &path)?;
        let model = Arc::new(model);
        // Every probe resolves: machine_fits_model checked its bearing or node.
        let probes = config
            .probes
            .iter()
            .filter_map(|p| probe_location(p, config.rotation, &model).map(|l| (p.id.clone(), l)))
            .collect();
        let predictor = ModelPredictor::new(Arc::clone(&model), &config.hot_spots)
            .map_err(|source| ConfigFileError::Predictor {
                machine: config.machine.clone(),
                model: origin,
                source,
            })?
            .with_probes(probes);
        Ok(Machine {
            config,
            model: Some(model),
            model_path: Some(path),
            predictor: Some(predictor),
        })
    }
}

/// Where probe `p` reads the shaft of `model`: the node of its bearing tag (or the
/// node it gives), and its angle, mirrored for a machine turning from +v toward +h
/// (`rotation`), as the simulator (`sim`) reads it and the predictor's bow patterns
/// ([`ModelPredictor::with_probes`]) expect. None when the bearing is not
/// in the model or the node is off the shaft.
pub fn probe_location(
    p: &ProbeConfig,
    rotation: Rotation,
    model: &RotorModel,
) -> Option<ProbeLocation> {
    let mirror = if rotation == Rotation::VToH {
        -1.0
    } else {
        1.0
    };
    let node = match (&p.bearing, p.node) {
        (Some(tag), _) => model.bearings.iter().find(|b| &b.tag == tag)?.node,
        (None, Some(n)) if n < model.node_count() => n,
        _ => return None,
    };
    Some(ProbeLocation {
        node,
        angle_deg: mirror * p.angle_deg,
    })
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
) -> Result<(), ConfigFileError> {
    let not_in_model = |field: String, detail: String| ConfigFileError::NotInModel {
        machine: m.machine.clone(),
        field,
        detail,
    };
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
            return Err(not_in_model(
                format!("probes[{i}].bearing"),
                format!(
                    "names bearing {b:?}, which model {} does not have (it has {}).",
                    model_path.display(),
                    tags()
                ),
            ));
        }
        if let Some(n) = p.node
            && n >= model.node_count()
        {
            return Err(not_in_model(
                format!("probes[{i}].node"),
                format!(
                    "is {n}, but model {} has nodes 0 to {}.",
                    model_path.display(),
                    model.node_count().saturating_sub(1)
                ),
            ));
        }
    }
    if let Some(b) = &m.oil_bearing
        && model.bearing_index(b).is_none()
    {
        return Err(not_in_model(
            "oil_bearing".to_string(),
            format!(
                "names bearing {b:?}, which model {} does not have (it has {}).",
                model_path.display(),
                tags()
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_paths_fold_dot_and_dot_dot() {
        assert_eq!(
            normalize(Path::new("./machines/../models/tg9.toml")),
            PathBuf::from("models/tg9.toml")
        );
        assert!(
            Files::Embedded
                .read(Path::new("./machines/../models/tg9.toml"))
                .is_ok()
        );
        let e = Files::Embedded
            .read(Path::new("models/other.toml"))
            .unwrap_err();
        assert_eq!(e.kind(), std::io::ErrorKind::NotFound);
    }

    #[test]
    fn embedded_files_are_the_shipped_ones() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        for (name, text) in EMBEDDED_FILES {
            assert_eq!(
                std::fs::read_to_string(dir.join(name)).unwrap(),
                *text,
                "{name}"
            );
        }
    }

    #[test]
    fn machine_file_loads_model_and_predictor() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let m = load_machine(Files::Disk, &dir.join("machines/tg9.toml")).unwrap();
        assert_eq!(m.config.machine, "tg1");
        assert!(m.model.is_some() && m.predictor.is_some());
        let e = load_machine(Files::Disk, &dir.join("machines/missing.toml"))
            .err()
            .unwrap();
        assert!(e.to_string().contains("missing.toml"), "{e}");
        assert!(std::error::Error::source(&e).is_some());
    }
}
