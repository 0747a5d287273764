//! Reload diffing: what a new configuration changes in a running daemon. The machines,
//! the Monitor's settings, the periods and the partition apply at once; the sections
//! bound to what the daemon opened at start (its sessions, files, lock, queues and
//! identity) keep their running values until a restart, each one said in the log.

use std::path::Path;

use crate::config::{DaemonConfig, FleetSettings};

/// A setting a reload cannot apply to a running daemon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestartOnly {
    /// `[zenoh]` (the session is open).
    Zenoh,
    /// `[recorder]` (the file is open).
    Recorder,
    /// `[ros2]` (the node is up).
    Ros2,
    /// `state_dir` (this daemon holds the lock of the running one).
    StateDir,
    /// `max_payload_bytes`, `output_queue` (the transports and the ring are sized).
    Limits,
    /// `daemon_id`, `role`, `group`, `takeover_s` (who the daemon is in its fleet).
    Identity,
}

impl RestartOnly {
    /// The log line saying so, naming the file.
    pub fn message(self, path: &Path) -> String {
        let p = path.display();
        match self {
            RestartOnly::Zenoh => {
                format!("zenoh settings changed in {p}; they take effect at the next restart")
            }
            RestartOnly::Recorder => {
                format!("recorder settings changed in {p}; they take effect at the next restart")
            }
            RestartOnly::Ros2 => {
                format!("ros2 settings changed in {p}; they take effect at the next restart")
            }
            RestartOnly::StateDir => format!(
                "state_dir changed in {p}; it takes effect at the next restart (this daemon holds the lock of the running one)"
            ),
            RestartOnly::Limits => format!(
                "max_payload_bytes or output_queue changed in {p}; they take effect at the next restart"
            ),
            RestartOnly::Identity => format!(
                "daemon_id, role, group or takeover_s changed in {p}; they take effect at the next restart"
            ),
        }
    }
}

/// One consequence of a reload, in the order the log tells them.
#[derive(Debug, Clone, PartialEq)]
pub enum Change {
    /// A setting that waits for a restart.
    RestartOnly(RestartOnly),
    /// The log level changed (applied at once).
    LogLevel(String),
    /// The input scope changed (subscriptions re-declared at once).
    Scope(Vec<String>),
}

/// What reloading `new` over `old` changes; `new_scope` and `old_scope` are the input
/// scopes of the two ([`super::super::fleet::input_scope`]).
pub fn diff(
    old: &DaemonConfig,
    new: &DaemonConfig,
    new_scope: &[String],
    old_scope: &[String],
) -> Vec<Change> {
    let mut v = Vec::new();
    if new.zenoh != old.zenoh {
        v.push(Change::RestartOnly(RestartOnly::Zenoh));
    }
    if new.recorder != old.recorder {
        v.push(Change::RestartOnly(RestartOnly::Recorder));
    }
    if new.log_level != old.log_level {
        v.push(Change::LogLevel(new.log_level.clone()));
    }
    if new.ros2 != old.ros2 {
        v.push(Change::RestartOnly(RestartOnly::Ros2));
    }
    if new.state_dir != old.state_dir {
        v.push(Change::RestartOnly(RestartOnly::StateDir));
    }
    if new.max_payload_bytes != old.max_payload_bytes || new.output_queue != old.output_queue {
        v.push(Change::RestartOnly(RestartOnly::Limits));
    }
    // The partition is re-declared at once; who the daemon is stays until restart.
    if new_scope != old_scope {
        v.push(Change::Scope(new_scope.to_vec()));
    }
    if kept_fleet(old, new) != new.fleet {
        v.push(Change::RestartOnly(RestartOnly::Identity));
    }
    v
}

/// The fleet settings after a reload: the new partition, the running identity.
fn kept_fleet(old: &DaemonConfig, new: &DaemonConfig) -> FleetSettings {
    FleetSettings {
        partition: new.fleet.partition.clone(),
        ..old.fleet.clone()
    }
}

/// The configuration in force after reloading `new` over `old`: `new`, with the
/// settings only a restart applies kept from `old`.
pub fn merged(old: &DaemonConfig, new: DaemonConfig) -> DaemonConfig {
    DaemonConfig {
        zenoh: old.zenoh.clone(),
        fleet: kept_fleet(old, &new),
        recorder: old.recorder.clone(),
        ros2: old.ros2.clone(),
        state_dir: old.state_dir.clone(),
        max_payload_bytes: old.max_payload_bytes,
        output_queue: old.output_queue,
        ..new
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Overrides;

    fn cfg() -> DaemonConfig {
        DaemonConfig::embedded(&Overrides::default()).unwrap()
    }

    #[test]
    fn an_unchanged_config_changes_nothing() {
        let c = cfg();
        assert_eq!(diff(&c, &cfg(), &[], &[]), vec![]);
        assert_eq!(merged(&c, cfg()).machine_ids(), c.machine_ids());
    }

    #[test]
    fn restart_only_settings_are_named_and_kept() {
        let old = cfg();
        let mut new = cfg();
        new.zenoh.key_prefix = "other".into();
        new.max_payload_bytes += 1;
        new.fleet.daemon_id = "someone-else".into();
        new.log_level = "debug".into();
        new.status_period_s = old.status_period_s * 2.0;
        let d = diff(&old, &new, &["tg*".into()], &["*".into()]);
        assert_eq!(
            d,
            vec![
                Change::RestartOnly(RestartOnly::Zenoh),
                Change::LogLevel("debug".into()),
                Change::RestartOnly(RestartOnly::Limits),
                Change::Scope(vec!["tg*".into()]),
                Change::RestartOnly(RestartOnly::Identity),
            ]
        );
        let m = merged(&old, new.clone());
        assert_eq!(m.zenoh, old.zenoh);
        assert_eq!(m.max_payload_bytes, old.max_payload_bytes);
        assert_eq!(m.fleet.daemon_id, old.fleet.daemon_id);
        // What applies at once is the new value.
        assert_eq!(m.status_period_s, new.status_period_s);
        assert_eq!(m.log_level, "debug");
        assert!(
            RestartOnly::StateDir
                .message(Path::new("/etc/x.toml"))
                .contains("/etc/x.toml; it takes effect at the next restart")
        );
    }

    #[test]
    fn a_new_partition_applies_at_once_without_an_identity_change() {
        let old = cfg();
        let mut new = cfg();
        new.fleet.partition = Some(vec!["unit3-*".into()]);
        let d = diff(&old, &new, &["unit3-*".into()], &["*".into()]);
        assert_eq!(d, vec![Change::Scope(vec!["unit3-*".into()])]);
        assert_eq!(
            merged(&old, new).fleet.partition,
            Some(vec!["unit3-*".into()])
        );
    }
}
