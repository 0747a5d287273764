//! One validation of a daemon configuration for every entry: `run --check`, the start of
//! the daemon and SIGHUP all call [`validate`], so whatever the checker accepts starts
//! (and reloads) without surprises. [`crate::config::DaemonConfig::parse`] has already
//! checked every field on its own (types, bounds stated in the message); this adds what
//! needs more than the file: the log filter, the Zenoh config the daemon would open
//! (with its message-size limits), the ROS 2 transport's (the interfaces of `[ros2]
//! interfaces` exist on this host, or the rmw_zenoh session config builds), the rotor
//! models and whether the machines fit them, the files the Zenoh config names (TLS
//! keys and certificates, the user/password dictionary, public keys: each must be
//! readable), and the state and recorder directories (writable). Endpoints and the key
//! prefix are checked by the config parser (`crate::config::zenoh`).

use std::collections::HashMap;

use super::ros2::{Ros2Backend, dds as ros2_dds, rmw_zenoh};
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
    /// An entry of `[ros2] interfaces` names no usable interface of this host.
    #[error("{origin}: {source}")]
    Ros2Interfaces {
        /// The config file.
        origin: String,
        /// What is wrong with the entry.
        source: super::ros2::dds::InterfaceError,
    },
    /// A file the Zenoh config names cannot be read.
    #[error(
        "{origin}: zenoh setting `{key}` names {}, which cannot be read ({source}); provide that file or remove the setting (docs/hardening.md).",
        path.display()
    )]
    ZenohFile {
        /// The json5 passthrough file (or the daemon config).
        origin: String,
        /// The zenoh setting, e.g. `transport/auth/usrpwd/dictionary_file`.
        key: &'static str,
        /// The path it names.
        path: std::path::PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// The recorder directory cannot be created or written.
    #[error("{origin}: `recorder.dir` {}: {why}", dir.display())]
    RecorderDir {
        /// The config file.
        origin: String,
        /// The directory.
        dir: std::path::PathBuf,
        /// What is wrong (the state directory's check, reworded).
        why: String,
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
        let origin = match &cfg.zenoh.config_file {
            Some(f) => f.display().to_string(),
            None => cfg.origin.clone(),
        };
        let z = zenoh::session_config(&cfg.zenoh, cfg.max_payload_bytes).map_err(|source| {
            CheckError::Zenoh {
                origin: origin.clone(),
                source,
            }
        })?;
        zenoh_files(&z, &origin)?;
    }
    if cfg.ros2.enabled {
        match cfg.ros2.backend {
            // An interface named in the config that this host lacks would make RustDDS
            // listen nowhere (or everywhere): refuse it here, not at the first sample.
            Ros2Backend::Dds => {
                ros2_dds::interface_addresses(&cfg.ros2.interfaces).map_err(|source| {
                    CheckError::Ros2Interfaces {
                        origin: cfg.origin.clone(),
                        source,
                    }
                })?;
            }
            Ros2Backend::Zenoh => {
                rmw_zenoh::session_config(&cfg.ros2, cfg.max_payload_bytes).map_err(|source| {
                    CheckError::Zenoh {
                        origin: format!("{} [ros2]", cfg.origin),
                        source,
                    }
                })?;
            }
        }
    }
    if let Some(dir) = &cfg.state_dir {
        state::check_writable(dir)?;
    }
    if let Some(r) = &cfg.recorder {
        // The same test as the state directory's: the nearest existing ancestor is a
        // directory where a file can be created.
        state::check_writable(&r.dir).map_err(|e| CheckError::RecorderDir {
            origin: cfg.origin.clone(),
            dir: r.dir.clone(),
            why: e.to_string().replace("state directory", "directory"),
        })?;
    }
    Ok(crate::config::load_predictors(cfg)?)
}

/// The zenoh settings that name a file zenoh reads when the session opens.
pub const ZENOH_FILES: [&str; 9] = [
    "transport/auth/usrpwd/dictionary_file",
    "transport/auth/pubkey/public_key_file",
    "transport/auth/pubkey/private_key_file",
    "transport/auth/pubkey/known_keys_file",
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/connect_private_key",
    "transport/link/tls/connect_certificate",
];

/// Every file the zenoh config names can be opened for reading (zenoh would fail at
/// start, or, for the dictionary, with a message naming none of this).
fn zenoh_files(z: &::zenoh::Config, origin: &str) -> Result<(), CheckError> {
    for key in ZENOH_FILES {
        let Ok(json) = z.get_json(key) else {
            continue;
        };
        let Ok(Some(path)) = serde_json::from_str::<Option<String>>(&json) else {
            continue;
        };
        let path = std::path::PathBuf::from(path);
        if let Err(source) = std::fs::File::open(&path).and_then(|f| {
            if f.metadata()?.is_dir() {
                Err(std::io::Error::other("it is a directory"))
            } else {
                Ok(())
            }
        }) {
            return Err(CheckError::ZenohFile {
                origin: origin.to_string(),
                key,
                path,
                source,
            });
        }
    }
    Ok(())
}
