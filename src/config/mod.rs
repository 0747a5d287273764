//! The configuration files: the daemon config (`config/spiralwatch.toml`: machines,
//! transports, state directory, recorder, logging), read by `run` and by `replay`, and
//! the machine files with their rotor models ([`machine`]).
//!
//! The daemon config is Parsed strictly (unknown fields are errors naming the
//! field), validated as a whole before anything starts, and reloaded the same way on
//! SIGHUP so a bad file is rejected before it can replace the running one.
//!
//! Relative paths (machine files, the Zenoh json5 file, state and recorder directories)
//! are relative to the directory of the file that names them.

pub mod fleet;
pub mod machine;

use std::path::{Path, PathBuf};

use serde::Deserialize;

pub use fleet::{FleetSettings, Role};
pub use machine::{Files, Machine, load_machine, load_predictors};

use crate::io::payload::MessageKind;
use crate::monitor::config::{MachineConfig, MonitorConfig};

/// The embedded default daemon config (`config/demo.toml` compiled into the binary):
/// Zenoh peer on loopback, the tg9 demo machine, unconfigured machines accepted
/// model-free.
pub const EMBEDDED_PATH: &str = "demo.toml";

/// The origin string of the embedded default.
pub const EMBEDDED_ORIGIN: &str = "embedded default";

/// Why a configuration file (daemon config, machine file or the model it names) was
/// refused: one sentence naming the file, the field and the value; the underlying error
/// (IO, machine config, model file) is the [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum ConfigFileError {
    /// A field or value of the daemon config is wrong (the sentence says which).
    #[error("{0}")]
    Invalid(String),
    /// A machine's probe or oil bearing is not in its rotor model.
    #[error("machine {machine:?}: field `{field}` {detail}")]
    NotInModel {
        /// The machine.
        machine: String,
        /// The field, e.g. `probes[2].bearing`.
        field: String,
        /// What is wrong, naming the model file and what it has.
        detail: String,
    },
    /// A file cannot be read.
    #[error("cannot read {what} {path}: {source}.")]
    Read {
        /// What the file is (`config`, `machine config`).
        what: &'static str,
        /// The file, as named in messages.
        path: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// A file the config lists cannot be read.
    #[error("{origin}: machines[{index}].file {path}: {source}.")]
    MachineFile {
        /// The daemon config.
        origin: String,
        /// Index in `machines`.
        index: usize,
        /// The machine file.
        path: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// A machine config is invalid.
    #[error(transparent)]
    Machine(#[from] crate::monitor::config::ConfigError),
    /// The rotor model a machine names is invalid or unreadable.
    #[error("machine {machine:?}: {source}")]
    Model {
        /// Machine id.
        machine: String,
        /// What is wrong with the model file.
        source: crate::model::ModelError,
    },
    /// The model cannot predict for the machine's hot-spot candidates.
    #[error("machine {machine:?}, model {model}: {source}.")]
    Predictor {
        /// Machine id.
        machine: String,
        /// The model file, as named in messages.
        model: String,
        /// What is wrong (unknown hot spot, no hot spots).
        source: crate::solve::predictor::PredictorError,
    },
}

/// The file as written (serde); turned into a [`DaemonConfig`] by [`DaemonConfig::parse`].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    #[serde(default = "default_log_level")]
    log_level: String,
    #[serde(default)]
    state_dir: Option<PathBuf>,
    #[serde(default)]
    accept_unconfigured: bool,
    #[serde(default)]
    allow_no_machines: bool,
    #[serde(default = "default_snapshot_period")]
    snapshot_period_s: f64,
    #[serde(default = "default_status_period")]
    status_period_s: f64,
    #[serde(default = "default_tick_period")]
    tick_period_s: f64,
    #[serde(default = "default_output_queue")]
    output_queue: usize,
    #[serde(default = "default_max_payload")]
    max_payload_bytes: usize,
    #[serde(default)]
    data_quality_interval_s: Option<f64>,
    #[serde(default = "default_future_tolerance")]
    future_stamp_tolerance_s: f64,
    #[serde(default)]
    partition: Option<Vec<String>>,
    #[serde(default)]
    daemon_id: Option<String>,
    #[serde(default)]
    role: Option<String>,
    #[serde(default)]
    group: Option<String>,
    #[serde(default)]
    takeover_s: Option<f64>,
    #[serde(default)]
    machines: Vec<RawMachine>,
    #[serde(default)]
    zenoh: RawZenoh,
    #[serde(default)]
    recorder: RawRecorder,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMachine {
    /// A machine file (config/machines/*.toml).
    file: Option<PathBuf>,
    /// The machine config inline, same fields as a machine file.
    inline: Option<toml::Table>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawZenoh {
    #[serde(default = "yes")]
    enabled: bool,
    mode: Option<String>,
    #[serde(default)]
    listen: Vec<String>,
    #[serde(default)]
    connect: Vec<String>,
    multicast_scouting: Option<bool>,
    gossip_scouting: Option<bool>,
    config_file: Option<PathBuf>,
    key_prefix: Option<String>,
    #[serde(default = "default_max_sessions")]
    max_sessions: u64,
}

impl Default for RawZenoh {
    // A config without a [zenoh] table gets the same as an empty one: enabled.
    fn default() -> Self {
        toml::from_str("").expect("empty zenoh table")
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecorder {
    #[serde(default)]
    enabled: bool,
    dir: Option<PathBuf>,
    #[serde(default = "default_rec_encoding")]
    encoding: String,
    #[serde(default = "default_rotate_mib")]
    rotate_mib: u64,
    #[serde(default = "default_rotate_s")]
    rotate_s: f64,
    #[serde(default = "yes")]
    inputs: bool,
    #[serde(default = "yes")]
    events: bool,
    #[serde(default = "default_queue")]
    queue: usize,
}

impl Default for RawRecorder {
    fn default() -> Self {
        toml::from_str("").expect("empty recorder table")
    }
}

fn yes() -> bool {
    true
}
fn default_log_level() -> String {
    "info".into()
}
fn default_snapshot_period() -> f64 {
    10.0
}
fn default_status_period() -> f64 {
    10.0
}
fn default_tick_period() -> f64 {
    1.0
}
fn default_output_queue() -> usize {
    4_096
}
fn default_queue() -> usize {
    65_536
}
fn default_future_tolerance() -> f64 {
    300.0
}
fn default_max_sessions() -> u64 {
    DEFAULT_MAX_SESSIONS
}
fn default_max_payload() -> usize {
    1 << 20
}
fn default_rec_encoding() -> String {
    "json".into()
}
fn default_rotate_mib() -> u64 {
    256
}
fn default_rotate_s() -> f64 {
    3600.0
}

/// Zenoh mode of the daemon's session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZenohMode {
    /// Embedded peer: no router needed (the default).
    Peer,
    /// Client of one or more routers (`connect` endpoints).
    Client,
    /// The daemon is itself a router.
    Router,
}

impl ZenohMode {
    /// The zenoh config spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// Zenoh transport settings. Fields left unset keep what the json5 passthrough file
/// (or zenoh's defaults) say; set fields override it.
#[derive(Debug, Clone, PartialEq)]
pub struct ZenohSettings {
    /// Whether the Zenoh transport runs at all.
    pub enabled: bool,
    /// Session mode; None keeps the json5 file's (zenoh's default is peer).
    pub mode: Option<ZenohMode>,
    /// Listen endpoints, e.g. `tcp/127.0.0.1:7447`; empty keeps the file's.
    pub listen: Vec<String>,
    /// Connect endpoints (peers or routers); empty keeps the file's.
    pub connect: Vec<String>,
    /// Multicast scouting on/off; None keeps the file's.
    pub multicast_scouting: Option<bool>,
    /// Gossip scouting (peers learn of each other through the peers they reach) on/off;
    /// None keeps the file's (zenoh's default is on).
    pub gossip_scouting: Option<bool>,
    /// A zenoh json5 config file for everything else (TLS, auth, ACL, ...).
    pub config_file: Option<PathBuf>,
    /// Key prefix of every key (INTERFACES.md: `spiral`).
    pub key_prefix: String,
    /// Most zenoh sessions (peers, routers, clients) connected to the daemon at once
    /// (zenoh's `transport/unicast/max_sessions`); bounds the memory peers can hold.
    pub max_sessions: u64,
}

/// MCAP recorder settings (inputs and events, rotated by size and time).
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderSettings {
    /// Directory of the recordings.
    pub dir: PathBuf,
    /// Message encoding of the recorded samples.
    pub encoding: crate::io::payload::Encoding,
    /// Start a new file when the current one exceeds this size, bytes.
    pub rotate_bytes: u64,
    /// Start a new file when the current one is older than this, s.
    pub rotate_s: f64,
    /// Record the accepted input samples.
    pub inputs: bool,
    /// Record the events.
    pub events: bool,
    /// Items queued for the recorder before it drops (counted), items.
    pub queue: usize,
}

/// The validated daemon configuration.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// Where the config came from (a path, or `embedded default`), for messages.
    pub origin: String,
    /// Where the files it names are read from (the embedded default's are compiled in).
    pub files: Files,
    /// tracing filter (`info`, `spiralwatch=debug,zenoh=warn`, ...).
    pub log_level: String,
    /// Directory of the persisted Monitor state; None: no persistence.
    pub state_dir: Option<PathBuf>,
    /// The Monitor's machines and policy.
    pub monitor: MonitorConfig,
    /// The operator allows a config without machines (`allow_no_machines = true`):
    /// without it such a config (an empty file, a truncated one) is refused at `--check`,
    /// at start and on reload, so a bad SIGHUP cannot drop every machine and its latched
    /// alarms.
    pub allow_no_machines: bool,
    /// Directory each machine's file lives in (models are relative to it), by machine
    /// index in `monitor.machines`.
    pub machine_dirs: Vec<PathBuf>,
    /// Write the state at least this often while it changes, s.
    pub snapshot_period_s: f64,
    /// Publish each machine's status this often, s.
    pub status_period_s: f64,
    /// Advance the Monitor's clock (stale-probe detection) this often, s.
    pub tick_period_s: f64,
    /// Capacity of the output ring per sink (a slow sink loses the oldest, counted), items.
    pub output_queue: usize,
    /// Payloads larger than this are rejected before decoding, bytes.
    pub max_payload_bytes: usize,
    /// A live sample stamped more than this ahead of the daemon's wall clock is
    /// rejected (`future_stamp`) and never moves the Monitor's time, s.
    pub future_stamp_tolerance_s: f64,
    /// Zenoh transport.
    pub zenoh: ZenohSettings,
    /// Partition, daemon id and standby role ([`fleet`]).
    pub fleet: FleetSettings,
    /// MCAP recorder; None when disabled.
    pub recorder: Option<RecorderSettings>,
}

/// Overrides from the command line; they win over the file (with or without one).
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--listen`: replaces the listen endpoints.
    pub listen: Vec<String>,
    /// `--connect`: replaces the connect endpoints.
    pub connect: Vec<String>,
    /// `--state-dir`.
    pub state_dir: Option<PathBuf>,
    /// `--zenoh-config`: the json5 passthrough.
    pub zenoh_config: Option<PathBuf>,
    /// `--log-level`.
    pub log_level: Option<String>,
}

/// Bounds of the periods, s: long enough that the loop is not a busy spin, short enough
/// that the daemon still does the job (and far from any `Duration` overflow).
pub const TICK_PERIOD_S: (f64, f64) = (0.01, 3600.0);
/// Bounds of `status_period_s`, s.
pub const STATUS_PERIOD_S: (f64, f64) = (0.05, 86_400.0);
/// Bounds of `snapshot_period_s`, s.
pub const SNAPSHOT_PERIOD_S: (f64, f64) = (0.05, 86_400.0);
/// Bounds of `data_quality_interval_s`, s.
pub const DATA_QUALITY_INTERVAL_S: (f64, f64) = (0.0, 86_400.0);
/// Bounds of `future_stamp_tolerance_s`, s.
pub const FUTURE_STAMP_TOLERANCE_S: (f64, f64) = (1.0, 86_400.0);
/// Bounds of `recorder.rotate_s`, s (at most 30 days).
pub const ROTATE_S: (f64, f64) = (1.0, 2_592_000.0);
/// Bounds of `output_queue`, items: each slot of the per-sink ring is allocated at
/// start (about 64 B each, plus the items it holds).
pub const OUTPUT_QUEUE: (u64, u64) = (1, 65_536);
/// Bounds of `recorder.queue`, items (a queued sample is about 200 B).
pub const RECORDER_QUEUE: (u64, u64) = (1, 1 << 20);
/// Bounds of `recorder.rotate_mib`, MiB (at most 64 GiB per file).
pub const ROTATE_MIB: (u64, u64) = (1, 65_536);
/// Bounds of `max_payload_bytes`, bytes. Zenoh reassembles at most this (plus
/// the daemon's 64 KiB of message overhead) per message and peer link.
pub const MAX_PAYLOAD_BYTES: (u64, u64) = (64, 16 << 20);
/// Default of `zenoh.max_sessions`.
pub const DEFAULT_MAX_SESSIONS: u64 = 64;
/// Bounds of `zenoh.max_sessions`, sessions.
pub const MAX_SESSIONS: (u64, u64) = (1, 1000);
/// Most endpoints in `zenoh.listen` or `zenoh.connect`.
pub const MAX_ENDPOINTS: usize = 64;
/// Most machines in one config.
pub const MACHINES: (u64, u64) = (0, 1024);
/// Most probes over all configured machines (each is a declared Zenoh key).
pub const PROBES: (u64, u64) = (0, 4096);

/// A number of seconds (or other unit) within `[lo, hi]`; the error states the bound.
fn within(
    origin: &str,
    field: &str,
    v: f64,
    (lo, hi): (f64, f64),
    unit: &str,
) -> Result<(), ConfigFileError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigFileError::Invalid(format!(
            "{origin}: field `{field}` must be between {lo} and {hi} {unit}, got {v}."
        )))
    }
}

/// A count within `[lo, hi]`; the error states the bound.
fn within_int(
    origin: &str,
    field: &str,
    v: u64,
    (lo, hi): (u64, u64),
) -> Result<(), ConfigFileError> {
    if (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(ConfigFileError::Invalid(format!(
            "{origin}: field `{field}` must be between {lo} and {hi}, got {v}."
        )))
    }
}

impl DaemonConfig {
    /// Reads and validates a daemon config file.
    pub fn load(path: &Path, ov: &Overrides) -> Result<Self, ConfigFileError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
            what: "config",
            path: origin.clone(),
            source,
        })?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::parse(&text, &origin, &base, ov)
    }

    /// The embedded default (no config file given).
    pub fn embedded(ov: &Overrides) -> Result<Self, ConfigFileError> {
        let text = Files::Embedded
            .read(Path::new(EMBEDDED_PATH))
            .map_err(|source| ConfigFileError::Read {
                what: "config",
                path: EMBEDDED_ORIGIN.to_string(),
                source,
            })?;
        Self::parse_from(Files::Embedded, &text, EMBEDDED_ORIGIN, Path::new("."), ov)
    }

    /// Parses and validates config text; `base` resolves relative paths.
    pub fn parse(
        text: &str,
        origin: &str,
        base: &Path,
        ov: &Overrides,
    ) -> Result<Self, ConfigFileError> {
        Self::parse_from(Files::Disk, text, origin, base, ov)
    }

    /// [`DaemonConfig::parse`], reading the machine files it names from `files`.
    pub fn parse_from(
        files: Files,
        text: &str,
        origin: &str,
        base: &Path,
        ov: &Overrides,
    ) -> Result<Self, ConfigFileError> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| toml_error(origin, text, &e))?;
        for (field, v, b) in [
            (
                "snapshot_period_s",
                raw.snapshot_period_s,
                SNAPSHOT_PERIOD_S,
            ),
            ("status_period_s", raw.status_period_s, STATUS_PERIOD_S),
            ("tick_period_s", raw.tick_period_s, TICK_PERIOD_S),
        ] {
            within(origin, field, v, b, "s")?;
        }
        for (field, v, b) in [
            ("output_queue", raw.output_queue, OUTPUT_QUEUE),
            (
                "max_payload_bytes",
                raw.max_payload_bytes,
                MAX_PAYLOAD_BYTES,
            ),
        ] {
            within_int(origin, field, v as u64, b)?;
        }
        within(
            origin,
            "future_stamp_tolerance_s",
            raw.future_stamp_tolerance_s,
            FUTURE_STAMP_TOLERANCE_S,
            "s",
        )?;
        if let Some(v) = raw.data_quality_interval_s {
            within(
                origin,
                "data_quality_interval_s",
                v,
                DATA_QUALITY_INTERVAL_S,
                "s",
            )?;
        }
        if raw.machines.len() as u64 > MACHINES.1 {
            return Err(ConfigFileError::Invalid(format!(
                "{origin}: field `machines` lists {} machines, at most {} are allowed.",
                raw.machines.len(),
                MACHINES.1
            )));
        }
        let resolve = |p: &Path| {
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            }
        };

        let mut machines = Vec::new();
        let mut machine_dirs = Vec::new();
        for (i, m) in raw.machines.iter().enumerate() {
            let (mc, dir) = match (&m.file, &m.inline) {
                (Some(_), Some(_)) | (None, None) => {
                    return Err(ConfigFileError::Invalid(format!(
                        "{origin}: machines[{i}] needs exactly one of `file` or `inline`."
                    )));
                }
                (Some(f), None) => {
                    let p = resolve(f);
                    let mc = match machine::machine_config(files, &p) {
                        Err(ConfigFileError::Read { source, .. }) => {
                            return Err(ConfigFileError::MachineFile {
                                origin: origin.to_string(),
                                index: i,
                                path: files.origin(&p),
                                source,
                            });
                        }
                        other => other?,
                    };
                    (mc, p.parent().unwrap_or(Path::new(".")).to_path_buf())
                }
                (None, Some(t)) => {
                    let text = toml::to_string(t).map_err(|e| {
                        ConfigFileError::Invalid(format!("{origin}: machines[{i}].inline: {e}."))
                    })?;
                    let mc = MachineConfig::from_toml_str(
                        &text,
                        &format!("{origin} machines[{i}].inline"),
                    )?;
                    (mc, base.to_path_buf())
                }
            };
            machines.push(mc);
            machine_dirs.push(dir);
        }

        let mode = match raw.zenoh.mode.as_deref() {
            None => None,
            Some("peer") => Some(ZenohMode::Peer),
            Some("client") => Some(ZenohMode::Client),
            Some("router") => Some(ZenohMode::Router),
            Some(other) => {
                return Err(ConfigFileError::Invalid(format!(
                    "{origin}: field `zenoh.mode` must be \"peer\", \"client\" or \"router\", got {other:?}."
                )));
            }
        };
        let key_prefix = raw.zenoh.key_prefix.unwrap_or_else(|| "spiral".into());
        if key_prefix.is_empty()
            || key_prefix.starts_with('/')
            || key_prefix.ends_with('/')
            || key_prefix.contains(['*', '$', '?', '#'])
        {
            return Err(ConfigFileError::Invalid(format!(
                "{origin}: field `zenoh.key_prefix` must be a plain key without wildcards or leading/trailing '/', got {key_prefix:?}."
            )));
        }
        let mut zenoh = ZenohSettings {
            enabled: raw.zenoh.enabled,
            mode,
            listen: raw.zenoh.listen,
            connect: raw.zenoh.connect,
            multicast_scouting: raw.zenoh.multicast_scouting,
            gossip_scouting: raw.zenoh.gossip_scouting,
            config_file: raw.zenoh.config_file.as_deref().map(resolve),
            key_prefix,
            max_sessions: raw.zenoh.max_sessions,
        };
        within_int(
            origin,
            "zenoh.max_sessions",
            zenoh.max_sessions,
            MAX_SESSIONS,
        )?;
        if !ov.listen.is_empty() {
            zenoh.listen = ov.listen.clone();
        }
        if !ov.connect.is_empty() {
            zenoh.connect = ov.connect.clone();
        }
        if let Some(f) = &ov.zenoh_config {
            zenoh.config_file = Some(f.clone());
        }
        for (field, eps) in [
            ("zenoh.listen", &zenoh.listen),
            ("zenoh.connect", &zenoh.connect),
        ] {
            if eps.len() > MAX_ENDPOINTS {
                return Err(ConfigFileError::Invalid(format!(
                    "{origin}: `{field}` lists {} endpoints, at most {MAX_ENDPOINTS} are allowed.",
                    eps.len()
                )));
            }
            for ep in eps {
                if !ep.contains('/') {
                    return Err(ConfigFileError::Invalid(format!(
                        "{origin}: `{field}` endpoint {ep:?} is not of the form PROTOCOL/ADDRESS (e.g. tcp/127.0.0.1:7447)."
                    )));
                }
            }
        }

        let recorder = if raw.recorder.enabled {
            let r = raw.recorder;
            let encoding = match r.encoding.as_str() {
                "json" => crate::io::payload::Encoding::Json,
                "cdr" => crate::io::payload::Encoding::Cdr,
                other => {
                    return Err(ConfigFileError::Invalid(format!(
                        "{origin}: field `recorder.encoding` must be \"json\" or \"cdr\", got {other:?}."
                    )));
                }
            };
            within(origin, "recorder.rotate_s", r.rotate_s, ROTATE_S, "s")?;
            within_int(origin, "recorder.rotate_mib", r.rotate_mib, ROTATE_MIB)?;
            within_int(origin, "recorder.queue", r.queue as u64, RECORDER_QUEUE)?;
            let dir = r.dir.as_deref().map(resolve).ok_or_else(|| {
                ConfigFileError::Invalid(format!(
                    "{origin}: field `recorder.dir` is required when the recorder is enabled."
                ))
            })?;
            Some(RecorderSettings {
                dir,
                encoding,
                rotate_bytes: r.rotate_mib * 1024 * 1024,
                rotate_s: r.rotate_s,
                inputs: r.inputs,
                events: r.events,
                queue: r.queue,
            })
        } else {
            None
        };

        let state_dir = ov
            .state_dir
            .clone()
            .or_else(|| raw.state_dir.as_deref().map(resolve));
        let defaults = MonitorConfig::default();
        let monitor = MonitorConfig {
            machines,
            accept_unconfigured: raw.accept_unconfigured,
            data_quality_interval_s: raw
                .data_quality_interval_s
                .unwrap_or(defaults.data_quality_interval_s),
            ..defaults
        };
        let mut ids = std::collections::BTreeSet::new();
        for m in &monitor.machines {
            if !ids.insert(machine_id(m).to_string()) {
                return Err(ConfigFileError::Invalid(format!(
                    "{origin}: machine {:?} is configured twice.",
                    machine_id(m)
                )));
            }
        }
        let probes: usize = monitor.machines.iter().map(|m| m.probes.len()).sum();
        if probes as u64 > PROBES.1 {
            return Err(ConfigFileError::Invalid(format!(
                "{origin}: the machines list {probes} probes in all, at most {} are allowed.",
                PROBES.1
            )));
        }
        if monitor.machines.is_empty() && !raw.allow_no_machines {
            return Err(ConfigFileError::Invalid(format!(
                "{origin}: no machine is configured (an empty or truncated file?); list them under [[machines]], or set `allow_no_machines = true` to run without any (with `accept_unconfigured = true` to learn them from the data)."
            )));
        }
        let machine_ids: Vec<String> = monitor
            .machines
            .iter()
            .map(|m| machine_id(m).to_string())
            .collect();
        let fleet = fleet::validate(
            origin,
            fleet::RawFleet {
                partition: raw.partition,
                daemon_id: raw.daemon_id,
                role: raw.role,
                group: raw.group,
                takeover_s: raw.takeover_s,
            },
            &machine_ids,
        )?;
        Ok(DaemonConfig {
            origin: origin.to_string(),
            files,
            log_level: ov.log_level.clone().unwrap_or(raw.log_level),
            state_dir,
            monitor,
            allow_no_machines: raw.allow_no_machines,
            machine_dirs,
            snapshot_period_s: raw.snapshot_period_s,
            status_period_s: raw.status_period_s,
            tick_period_s: raw.tick_period_s,
            output_queue: raw.output_queue,
            max_payload_bytes: raw.max_payload_bytes,
            future_stamp_tolerance_s: raw.future_stamp_tolerance_s,
            zenoh,
            fleet,
            recorder,
        })
    }

    /// Ids of the configured machines, in config order.
    pub fn machine_ids(&self) -> Vec<String> {
        self.monitor
            .machines
            .iter()
            .map(|m| machine_id(m).to_string())
            .collect()
    }

    /// The inputs the configured machines are expected to send: (kind, machine, probe
    /// or bearing id). Transports may prepare for them (Zenoh declares their keys so
    /// its routes to the daemon are computed once, not per sample).
    pub fn expected_inputs(&self) -> Vec<(MessageKind, String, String)> {
        let mut v = Vec::new();
        for m in &self.monitor.machines {
            for p in &m.probes {
                v.push((MessageKind::Vector1X, m.machine.clone(), p.id.clone()));
            }
            if let Some(b) = &m.oil_bearing {
                v.push((MessageKind::OilState, m.machine.clone(), b.clone()));
            }
        }
        v
    }
}

/// One sentence for a TOML error: file, line, the key on that line, what is wrong.
fn toml_error(origin: &str, text: &str, e: &toml::de::Error) -> ConfigFileError {
    let msg = e.message().trim().replace('\n', " ");
    let Some(span) = e.span() else {
        return ConfigFileError::Invalid(format!("{origin}: {msg}."));
    };
    let start = span.start.min(text.len());
    let line_no = text[..start].matches('\n').count() + 1;
    let line = text.lines().nth(line_no - 1).unwrap_or("");
    let key = line
        .split_once('=')
        .map(|(k, _)| k.trim())
        .filter(|k| !k.is_empty() && !k.starts_with('['));
    match key {
        Some(k) => {
            ConfigFileError::Invalid(format!("{origin}, line {line_no}: field `{k}`: {msg}."))
        }
        None => ConfigFileError::Invalid(format!("{origin}, line {line_no}: {msg}.")),
    }
}

/// The id of a machine config.
pub fn machine_id(m: &MachineConfig) -> &str {
    &m.machine
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_field_is_named() {
        let e = DaemonConfig::parse(
            "snapshot_perod_s = 3\n",
            "x.toml",
            Path::new("."),
            &Overrides::default(),
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("x.toml") && e.to_string().contains("snapshot_perod_s"),
            "{e}"
        );
    }

    #[test]
    fn wrong_type_names_line_and_field() {
        let e = DaemonConfig::parse(
            "log_level = \"info\"\nsnapshot_period_s = \"x\"\n",
            "x.toml",
            Path::new("."),
            &Overrides::default(),
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("x.toml, line 2: field `snapshot_period_s`:")
                && !e.to_string().contains('\n'),
            "{e}"
        );
    }

    #[test]
    fn bad_period_and_mode_are_named() {
        let e = DaemonConfig::parse(
            "status_period_s = -1\n",
            "x.toml",
            Path::new("."),
            &Overrides::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("status_period_s"), "{e}");
        let e = DaemonConfig::parse(
            "[zenoh]\nmode = \"mesh\"\n",
            "x.toml",
            Path::new("."),
            &Overrides::default(),
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("zenoh.mode") && e.to_string().contains("mesh"),
            "{e}"
        );
    }

    #[test]
    fn overrides_win_and_accept_unconfigured_defaults_false() {
        let ov = Overrides {
            listen: vec!["tcp/127.0.0.1:9999".into()],
            state_dir: Some("/tmp/s".into()),
            ..Default::default()
        };
        let c = DaemonConfig::parse(
            "allow_no_machines = true\nstate_dir = \"st\"\n[zenoh]\nlisten = [\"tcp/0.0.0.0:7447\"]\n",
            "x.toml",
            Path::new("/etc/spiralwatch"),
            &ov,
        )
        .unwrap();
        assert_eq!(c.zenoh.listen, vec!["tcp/127.0.0.1:9999".to_string()]);
        assert_eq!(c.state_dir, Some(PathBuf::from("/tmp/s")));
        assert!(!c.monitor.accept_unconfigured);
        assert_eq!(c.zenoh.key_prefix, "spiral");
        assert!(c.zenoh.enabled, "zenoh is on without a [zenoh] table");
    }

    fn parse(text: &str) -> Result<DaemonConfig, ConfigFileError> {
        DaemonConfig::parse(
            &format!("allow_no_machines = true\n{text}"),
            "x.toml",
            Path::new("."),
            &Overrides::default(),
        )
    }

    #[test]
    fn every_period_queue_and_size_is_bounded_and_the_error_states_the_bound() {
        let cases = [
            (
                "tick_period_s = 1e-300",
                "tick_period_s",
                "between 0.01 and 3600 s",
            ),
            (
                "status_period_s = 1e300",
                "status_period_s",
                "between 0.05 and 86400 s",
            ),
            (
                "snapshot_period_s = 1e20",
                "snapshot_period_s",
                "and 86400 s",
            ),
            ("snapshot_period_s = nan", "snapshot_period_s", "got NaN"),
            (
                "output_queue = 1000000000000",
                "output_queue",
                "between 1 and 65536",
            ),
            (
                "max_payload_bytes = 0",
                "max_payload_bytes",
                "between 64 and 16777216",
            ),
            (
                "data_quality_interval_s = -1",
                "data_quality_interval_s",
                "between 0 and 86400 s",
            ),
            (
                "[zenoh]\nmax_sessions = 0",
                "zenoh.max_sessions",
                "between 1 and 1000",
            ),
            (
                "[recorder]\nenabled = true\ndir = \"r\"\nrotate_s = 1e300",
                "recorder.rotate_s",
                "between 1 and 2592000 s",
            ),
            (
                "[recorder]\nenabled = true\ndir = \"r\"\nqueue = 10000000000",
                "recorder.queue",
                "between 1 and 1048576",
            ),
            (
                "[recorder]\nenabled = true\ndir = \"r\"\nrotate_mib = 18446744073709551",
                "recorder.rotate_mib",
                "between 1 and 65536",
            ),
        ];
        for (text, field, bound) in cases {
            let e = parse(text).unwrap_err();
            assert!(
                e.to_string().contains(&format!("`{field}`"))
                    && e.to_string().contains(bound)
                    && !e.to_string().contains('\n'),
                "{text}: {e}"
            );
        }
        // The bounds themselves are accepted.
        parse("tick_period_s = 0.01\nstatus_period_s = 86400\noutput_queue = 65536\n").unwrap();
    }

    #[test]
    fn a_config_without_machines_needs_allow_no_machines() {
        for text in ["", "\n# nothing\n", "accept_unconfigured = true\n"] {
            let e = DaemonConfig::parse(text, "x.toml", Path::new("."), &Overrides::default())
                .unwrap_err();
            assert!(e.to_string().contains("allow_no_machines = true"), "{e}");
        }
        let c = parse("accept_unconfigured = true\n").unwrap();
        assert!(c.allow_no_machines && c.monitor.machines.is_empty());
    }

    #[test]
    fn embedded_default_is_valid_and_accepts_unconfigured() {
        let c = DaemonConfig::embedded(&Overrides::default()).unwrap();
        assert!(c.monitor.accept_unconfigured);
        assert_eq!(c.zenoh.listen, vec!["tcp/127.0.0.1:7447".to_string()]);
        assert_eq!(c.zenoh.multicast_scouting, Some(false));
        assert_eq!(c.monitor.machines.len(), 1);
    }

    #[test]
    fn shipped_configs_are_valid() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let c = DaemonConfig::load(&dir.join("spiralwatch.toml"), &Overrides::default())
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(!c.monitor.accept_unconfigured);
        assert_eq!(c.machine_ids(), vec!["tg1".to_string()]);
        DaemonConfig::load(&dir.join("demo.toml"), &Overrides::default())
            .unwrap_or_else(|e| panic!("{e}"));
        for f in ["tls", "usrpwd", "acl", "router-client"] {
            let z = ZenohSettings {
                config_file: Some(dir.join("zenoh").join(format!("{f}.json5"))),
                ..c.zenoh.clone()
            };
            assert!(z.config_file.as_ref().is_some_and(|p| p.is_file()), "{f}");
        }
    }
}
