//! The `[alarms]` section of the daemon config: the bounds of the daemon's alarm
//! management (`crate::alarm`): the longest an operator may shelve a machine's
//! alarm, and the bounds of the alarm journal (entries and bytes; the oldest entries
//! are dropped, and counted, beyond them). Every field has a default, so the section may
//! be left out.

use serde::Deserialize;

use super::error::{ConfigFileError, within, within_int};

/// Bounds of `alarms.max_shelve_h`, h (a shelf is meant for a shift, not for ever:
/// at most a week).
pub const MAX_SHELVE_H: (f64, f64) = (0.01, 168.0);
/// Bounds of `alarms.journal_max_entries`, entries.
pub const JOURNAL_MAX_ENTRIES: (u64, u64) = (10, 1_000_000);
/// Bounds of `alarms.journal_max_bytes`, bytes (an entry is about 300 B).
pub const JOURNAL_MAX_BYTES: (u64, u64) = (4096, 256 << 20);

/// `[alarms]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAlarms {
    #[serde(default = "default_max_shelve_h")]
    max_shelve_h: f64,
    #[serde(default = "default_journal_entries")]
    journal_max_entries: u64,
    #[serde(default = "default_journal_bytes")]
    journal_max_bytes: u64,
}

impl Default for RawAlarms {
    fn default() -> Self {
        toml::from_str("").expect("empty alarms table")
    }
}

fn default_max_shelve_h() -> f64 {
    12.0
}
fn default_journal_entries() -> u64 {
    10_000
}
fn default_journal_bytes() -> u64 {
    4 << 20
}

/// The bounds of the alarm management (`[alarms]`).
#[derive(Debug, Clone, PartialEq)]
pub struct AlarmSettings {
    /// Longest shelf an operator may ask for, s (`max_shelve_h`, 12 h by default: one
    /// shift). A longer one is refused with one sentence.
    pub max_shelve_s: f64,
    /// Most entries the alarm journal keeps; the oldest beyond are dropped and counted.
    pub journal_max_entries: usize,
    /// Most bytes (of JSON lines) the alarm journal keeps; the oldest beyond are dropped
    /// and counted, bytes.
    pub journal_max_bytes: usize,
}

impl Default for AlarmSettings {
    fn default() -> Self {
        RawAlarms::default()
            .settings("defaults")
            .expect("the defaults are within their bounds")
    }
}

impl RawAlarms {
    /// Validates the section. Err: one sentence naming the field and the value.
    pub(super) fn settings(&self, origin: &str) -> Result<AlarmSettings, ConfigFileError> {
        within(
            origin,
            "alarms.max_shelve_h",
            self.max_shelve_h,
            MAX_SHELVE_H,
            "h",
        )?;
        within_int(
            origin,
            "alarms.journal_max_entries",
            self.journal_max_entries,
            JOURNAL_MAX_ENTRIES,
        )?;
        within_int(
            origin,
            "alarms.journal_max_bytes",
            self.journal_max_bytes,
            JOURNAL_MAX_BYTES,
        )?;
        Ok(AlarmSettings {
            max_shelve_s: self.max_shelve_h * 3600.0,
            journal_max_entries: self.journal_max_entries as usize,
            journal_max_bytes: self.journal_max_bytes as usize,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_and_bounds() {
        let d = AlarmSettings::default();
        assert_eq!(d.max_shelve_s, 12.0 * 3600.0);
        assert_eq!(d.journal_max_entries, 10_000);
        let raw: RawAlarms = toml::from_str("max_shelve_h = 200").unwrap();
        let e = raw.settings("x.toml").unwrap_err().to_string();
        assert!(
            e.contains("alarms.max_shelve_h") && e.contains("168"),
            "{e}"
        );
        let raw: RawAlarms = toml::from_str("journal_max_entries = 3").unwrap();
        assert!(raw.settings("x.toml").is_err());
        assert!(toml::from_str::<RawAlarms>("max_shelve = 2").is_err());
    }
}
