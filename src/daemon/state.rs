//! Persistence of the Monitor state: one CBOR file in the state directory, replaced
//! atomically (write a temp file, fsync, rename over the old one, fsync the directory)
//! so a crash at any instant leaves either the previous or the new state, never half.
//! CBOR rather than JSON because it keeps every f64 bit-for-bit: a restarted daemon
//! must continue exactly where the killed one stopped.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::monitor::MonitorSnapshot;

/// Name of the state file inside the state directory.
pub const STATE_FILE: &str = "monitor-state.cbor";

/// Format version of the state file; bumped when the layout changes incompatibly.
const VERSION: u32 = 1;

#[derive(Serialize, Deserialize)]
struct StateFile {
    version: u32,
    /// Wall-clock time of the write, ns since the Unix epoch (for operators only).
    written_unix_ns: i64,
    monitor: MonitorSnapshot,
}

/// The state file of a state directory.
pub fn state_path(dir: &Path) -> PathBuf {
    dir.join(STATE_FILE)
}

/// Writes the snapshot atomically. Err: one sentence naming the file.
pub fn save(dir: &Path, snap: MonitorSnapshot) -> Result<(), String> {
    fs::create_dir_all(dir)
        .map_err(|e| format!("cannot create state directory {}: {e}.", dir.display()))?;
    let path = state_path(dir);
    let tmp = dir.join(format!("{STATE_FILE}.tmp"));
    let mut body = Vec::new();
    ciborium::into_writer(
        &StateFile {
            version: VERSION,
            written_unix_ns: chrono::Utc::now().timestamp_nanos_opt().unwrap_or(0),
            monitor: snap,
        },
        &mut body,
    )
    .map_err(|e| format!("cannot serialise the monitor state: {e}."))?;
    let write = || -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(&body)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, &path)?;
        // The rename is durable only once the directory entry is.
        fs::File::open(dir)?.sync_all()
    };
    write().map_err(|e| {
        let _ = fs::remove_file(&tmp);
        format!("cannot write state file {}: {e}.", path.display())
    })
}

/// Reads the state file. Ok(None): no state yet. Err: the file exists but cannot be
/// used (one sentence); the caller sets it aside and starts fresh.
pub fn load(dir: &Path) -> Result<Option<MonitorSnapshot>, String> {
    let path = state_path(dir);
    let body = match fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(format!("cannot read state file {}: {e}.", path.display())),
    };
    let f: StateFile = ciborium::from_reader(body.as_slice())
        .map_err(|e| format!("state file {} is not usable: {e}.", path.display()))?;
    if f.version != VERSION {
        return Err(format!(
            "state file {} has format version {}, this build reads {VERSION}.",
            path.display(),
            f.version
        ));
    }
    Ok(Some(f.monitor))
}

/// Moves an unusable state file aside (kept for inspection) so the daemon can start.
pub fn set_aside(dir: &Path) -> Option<PathBuf> {
    let path = state_path(dir);
    let stamp = chrono::Utc::now().format("%Y%m%dT%H%M%SZ");
    let to = dir.join(format!("{STATE_FILE}.rejected-{stamp}"));
    fs::rename(&path, &to).ok().map(|_| to)
}
