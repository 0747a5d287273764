//! The daemon config as a whole (`config/spiralwatch.toml`): the top-level fields
//! (machines, state directory, periods, queues, logging, fleet), the command-line
//! [`Overrides`], and [`DaemonConfig::parse_from`], which validates every section
//! (each in its own file) before anything starts, so a bad file is rejected at
//! `--check`, at start and on SIGHUP alike.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::alarms::{AlarmSettings, RawAlarms};
use super::error::{ConfigFileError, toml_error, within, within_int};
use super::fleet::{self, FleetSettings};
use super::machine::{self, Files, Machine};
use super::recorder::{RawRecorder, RecorderSettings};
use super::zenoh::{RawZenoh, ZenohSettings};
use super::{EMBEDDED_ORIGIN, EMBEDDED_PATH, ros2};
use crate::io::payload::MessageKind;
use crate::monitor::config::{MachineConfig, MonitorConfig};
use crate::physics::Predictor;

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
    #[serde(default)]
    ros2: ros2::RawRos2,
    #[serde(default)]
    alarms: RawAlarms,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMachine {
    /// A machine file (config/machines/*.toml).
    file: Option<PathBuf>,
    /// The machine config inline, same fields as a machine file.
    inline: Option<toml::Table>,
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
fn default_future_tolerance() -> f64 {
    300.0
}
fn default_max_payload() -> usize {
    1 << 20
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
    /// ROS 2 transport (`[ros2]`, `run --ros2`).
    pub ros2: ros2::Ros2Settings,
    /// Alarm management: the longest shelf, the journal's bounds (`[alarms]`).
    pub alarms: AlarmSettings,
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
    /// `--ros2`, `--ros2-domain`, `--ros2-backend`.
    pub ros2: ros2::Ros2Overrides,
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
/// Bounds of `output_queue`, items: each slot of the per-sink ring is allocated at
/// start (about 64 B each, plus the items it holds).
pub const OUTPUT_QUEUE: (u64, u64) = (1, 65_536);
/// Bounds of `max_payload_bytes`, bytes. Zenoh reassembles at most this (plus
/// the daemon's 64 KiB of message overhead) per message and peer link.
pub const MAX_PAYLOAD_BYTES: (u64, u64) = (64, 16 << 20);
/// Most machines in one config.
pub const MACHINES: (u64, u64) = (0, 1024);
/// Most probes over all configured machines (each is a declared Zenoh key).
pub const PROBES: (u64, u64) = (0, 4096);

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

        let zenoh = raw.zenoh.settings(
            origin,
            resolve,
            &ov.listen,
            &ov.connect,
            ov.zenoh_config.as_ref(),
        )?;
        let recorder = raw.recorder.settings(origin, resolve)?;
        let alarms = raw.alarms.settings(origin)?;

        let ros2 = raw.ros2.settings(
            origin,
            &ov.ros2,
            std::env::var("ROS_DOMAIN_ID").ok().as_deref(),
        )?;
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
            ros2,
            alarms,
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

/// One predictor per machine of a daemon config that names a model, by machine id.
pub fn load_predictors(
    cfg: &DaemonConfig,
) -> Result<HashMap<String, Box<dyn Predictor>>, ConfigFileError> {
    let mut map: HashMap<String, Box<dyn Predictor>> = HashMap::new();
    for (m, dir) in cfg.monitor.machines.iter().zip(&cfg.machine_dirs) {
        let machine = Machine::with_model(cfg.files, m.clone(), dir)?;
        if let Some(p) = machine.predictor {
            map.insert(machine.config.machine, Box::new(p));
        }
    }
    Ok(map)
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

    #[test]
    fn the_shipped_standby_pair_is_one_group() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/site");
        let load = |f: &str| {
            DaemonConfig::load(&dir.join(f), &Default::default())
                .unwrap_or_else(|e| panic!("{e}"))
                .fleet
        };
        let (a, b) = (load("tg1-a.toml"), load("tg1-b.toml"));
        assert_eq!(
            (a.role, b.role),
            (fleet::Role::ActiveStandby, fleet::Role::ActiveStandby)
        );
        assert_eq!(a.group, b.group);
        assert_eq!(a.partition, b.partition);
        assert!(a.daemon_id < b.daemon_id);
    }
}
