//! The configuration files: the daemon config (`config/spiralwatch.toml`: machines,
//! transports, state directory, recorder, logging), read by `run` and by `replay`, and
//! the machine files with their rotor models. One file per section: the top level and
//! the whole-file validation ([`daemon`]), `[zenoh]` ([`zenoh`]), `[recorder]`
//! ([`recorder`]), `[ros2]` ([`ros2`]), `[alarms]` ([`alarms`]), the partition, id and standby role ([`fleet`]),
//! machine files ([`machine`]), and the error every one of them refuses a file with
//! ([`error`]). The public items are re-exported here (`crate::config::DaemonConfig`).
//!
//! The daemon config is Parsed strictly (unknown fields are errors naming the
//! field), validated as a whole before anything starts, and reloaded the same way on
//! SIGHUP so a bad file is rejected before it can replace the running one.
//!
//! Relative paths (machine files, the Zenoh json5 file, state and recorder directories)
//! are relative to the directory of the file that names them.

pub mod alarms;
pub mod daemon;
pub mod error;
pub mod fleet;
pub mod machine;
pub mod recorder;
pub mod ros2;
pub mod zenoh;

pub use alarms::{AlarmSettings, JOURNAL_MAX_BYTES, JOURNAL_MAX_ENTRIES, MAX_SHELVE_H};
pub use daemon::{
    DATA_QUALITY_INTERVAL_S, DaemonConfig, FUTURE_STAMP_TOLERANCE_S, MACHINES, MAX_PAYLOAD_BYTES,
    OUTPUT_QUEUE, Overrides, PROBES, SNAPSHOT_PERIOD_S, STATUS_PERIOD_S, TICK_PERIOD_S,
    load_predictors, machine_id,
};
pub use error::ConfigFileError;
pub use fleet::{FleetSettings, Role};
pub use machine::{Files, Machine, load_machine};
pub use recorder::{RECORDER_QUEUE, ROTATE_MIB, ROTATE_S, RecorderSettings};
pub use zenoh::{DEFAULT_MAX_SESSIONS, MAX_ENDPOINTS, MAX_SESSIONS, ZenohMode, ZenohSettings};

/// The embedded default daemon config (`config/demo.toml` compiled into the binary):
/// Zenoh peer on loopback, the tg9 demo machine, unconfigured machines accepted
/// model-free.
pub const EMBEDDED_PATH: &str = "demo.toml";

/// The origin string of the embedded default.
pub const EMBEDDED_ORIGIN: &str = "embedded default";

/// serde's default of the switches that are on unless written off.
fn yes() -> bool {
    true
}
