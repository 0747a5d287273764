//! The `[recorder]` section of the daemon config: where and how the MCAP recorder
//! writes the inputs and events (encoding, rotation by size and age, queue), validated
//! into [`RecorderSettings`]; a disabled recorder has no settings at all.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::error::{ConfigFileError, within, within_int};

/// Bounds of `recorder.rotate_s`, s (at most 30 days).
pub const ROTATE_S: (f64, f64) = (1.0, 2_592_000.0);
/// Bounds of `recorder.queue`, items (a queued sample is about 200 B).
pub const RECORDER_QUEUE: (u64, u64) = (1, 1 << 20);
/// Bounds of `recorder.rotate_mib`, MiB (at most 64 GiB per file).
pub const ROTATE_MIB: (u64, u64) = (1, 65_536);

/// `[recorder]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRecorder {
    #[serde(default)]
    enabled: bool,
    dir: Option<PathBuf>,
    #[serde(default = "default_rec_encoding")]
    encoding: String,
    #[serde(default = "default_rotate_mib")]
    rotate_mib: u64,
    #[serde(default = "default_rotate_s")]
    rotate_s: f64,
    #[serde(default = "super::yes")]
    inputs: bool,
    #[serde(default = "super::yes")]
    events: bool,
    #[serde(default = "default_queue")]
    queue: usize,
}

impl Default for RawRecorder {
    fn default() -> Self {
        toml::from_str("").expect("empty recorder table")
    }
}

fn default_queue() -> usize {
    65_536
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

impl RawRecorder {
    /// Validates the section (None: the recorder is disabled); `resolve` makes the
    /// directory absolute. Err: one sentence naming the field and the value.
    pub(super) fn settings(
        self,
        origin: &str,
        resolve: impl Fn(&Path) -> PathBuf,
    ) -> Result<Option<RecorderSettings>, ConfigFileError> {
        if !self.enabled {
            return Ok(None);
        }
        let r = self;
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
        Ok(Some(RecorderSettings {
            dir,
            encoding,
            rotate_bytes: r.rotate_mib * 1024 * 1024,
            rotate_s: r.rotate_s,
            inputs: r.inputs,
            events: r.events,
            queue: r.queue,
        }))
    }
}
