//! Persistence of the Monitor state: one CBOR file in the state directory, replaced
//! atomically (write a temp file, fsync, rename over the old one, fsync the directory)
//! so a crash at any instant leaves either the previous or the new state, never half.
//! CBOR rather than JSON because it keeps every f64 bit-for-bit: a restarted daemon
//! must continue exactly where the killed one stopped.

use std::collections::HashMap;
use std::fs;
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use crate::monitor::MonitorSnapshot;

/// Name of the state file inside the state directory.
pub const STATE_FILE: &str = "monitor-state.cbor";

/// Format version of the state file; bumped when the layout changes incompatibly.
/// Version 2: the Monitor state is CBOR of its state structs (version 1 held a JSON
/// tree with hex-encoded floats).
const VERSION: u32 = 2;

/// The version field alone, read before the rest so that a file of another version
/// is named as such rather than as undecodable.
#[derive(Deserialize)]
struct VersionOnly {
    version: u32,
}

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
    let unusable = |e: ciborium::de::Error<std::io::Error>| {
        format!("state file {} is not usable: {e}.", path.display())
    };
    let v: VersionOnly = ciborium::from_reader(body.as_slice()).map_err(unusable)?;
    if v.version != VERSION {
        return Err(format!(
            "state file {} has format version {}, this build reads {VERSION}.",
            path.display(),
            v.version
        ));
    }
    let f: StateFile = ciborium::from_reader(body.as_slice()).map_err(unusable)?;
    Ok(Some(f.monitor))
}

/// Moves an unusable state file aside (kept for inspection) so the daemon can start.
pub fn set_aside(dir: &Path) -> Option<PathBuf> {
    let path = state_path(dir);
    let stamp = chrono::Utc::now().format("%Y%m%dT%H%M%SZ");
    let to = dir.join(format!("{STATE_FILE}.rejected-{stamp}"));
    fs::rename(&path, &to).ok().map(|_| to)
}

/// Name of the lock file inside the state directory: held (flock, exclusive) by the
/// daemon that uses the directory, and holding its pid as text.
pub const LOCK_FILE: &str = "spiralwatch.lock";

/// Lock files this process holds, by state directory: the lock lives as long as the
/// process (the kernel releases it when the process ends, however it ends).
static HELD: Mutex<Option<HashMap<PathBuf, fs::File>>> = Mutex::new(None);

/// Takes the exclusive lock of a state directory (creating the directory), so that two
/// daemons never share one state file (the last writer would win and the other's
/// alarms would be lost). Taking it again in the same process is a no-op. Err: one
/// sentence naming the directory and the pid of the daemon that holds it.
pub fn lock(dir: &Path) -> Result<(), String> {
    let mut held = HELD.lock().unwrap_or_else(|p| p.into_inner());
    let held = held.get_or_insert_with(HashMap::new);
    fs::create_dir_all(dir)
        .map_err(|e| format!("cannot create state directory {}: {e}.", dir.display()))?;
    let key = fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
    if held.contains_key(&key) {
        return Ok(());
    }
    let path = dir.join(LOCK_FILE);
    let mut f = fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| format!("cannot open the state lock {}: {e}.", path.display()))?;
    // SAFETY: flock on a file descriptor this function owns; no memory is shared.
    let r = unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
    if r != 0 {
        let e = std::io::Error::last_os_error();
        if e.raw_os_error() == Some(libc::EWOULDBLOCK) {
            let mut text = String::new();
            let _ = (&f).take(32).read_to_string(&mut text);
            let holder = text.trim();
            let holder = if holder.is_empty() || !holder.bytes().all(|b| b.is_ascii_digit()) {
                "another process".to_string()
            } else {
                format!("the daemon with pid {holder}")
            };
            return Err(format!(
                "state directory {} is in use by {holder} (lock {}); two daemons must not share one state directory.",
                dir.display(),
                path.display()
            ));
        }
        return Err(format!("cannot lock {}: {e}.", path.display()));
    }
    let write = |f: &mut fs::File| -> std::io::Result<()> {
        f.set_len(0)?;
        f.rewind()?;
        writeln!(f, "{}", std::process::id())?;
        f.sync_all()
    };
    write(&mut f).map_err(|e| format!("cannot write the state lock {}: {e}.", path.display()))?;
    held.insert(key, f);
    Ok(())
}

/// Checks that the state directory can be used: it is a directory (or can be created
/// where it is missing) and a file can be created in it. Run by `--check`, at start and
/// on reload, so an unwritable directory is found before the first snapshot fails.
/// Err: one sentence naming the directory.
pub fn check_writable(dir: &Path) -> Result<(), String> {
    // The nearest existing ancestor is where a file (or the missing directories) would
    // be created.
    let mut at = dir;
    while !at.exists() {
        match at.parent() {
            Some(p) if !p.as_os_str().is_empty() => at = p,
            _ => {
                at = Path::new(".");
                break;
            }
        }
    }
    if !at.is_dir() {
        return Err(format!(
            "state directory {}: {} is not a directory.",
            dir.display(),
            at.display()
        ));
    }
    let probe = at.join(format!(".spiralwatch-check-{}", std::process::id()));
    match fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(format!(
            "state directory {} is not writable ({}: {e}).",
            dir.display(),
            at.display()
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A state file written by a build before format version 2 (the Monitor state as
    /// a JSON tree with hex floats) is refused with a sentence naming its version, so
    /// the daemon sets it aside and starts fresh instead of failing.
    #[test]
    fn an_old_format_state_file_is_refused_by_version() {
        #[derive(Serialize)]
        struct OldSnapshot {
            version: u32,
            state: serde_json::Value,
        }
        #[derive(Serialize)]
        struct OldFile {
            version: u32,
            written_unix_ns: i64,
            monitor: OldSnapshot,
        }
        let dir = tempfile::tempdir().unwrap();
        let mut body = Vec::new();
        let old = OldFile {
            version: 1,
            written_unix_ns: 0,
            monitor: OldSnapshot {
                version: 1,
                state: serde_json::json!({"machines": [], "counters": {"accepted": {"$f64": "3ff0000000000000"}}}),
            },
        };
        ciborium::into_writer(&old, &mut body).unwrap();
        fs::write(state_path(dir.path()), body).unwrap();
        let e = load(dir.path()).unwrap_err();
        assert!(e.contains("format version 1, this build reads 2"), "{e}");
        assert!(set_aside(dir.path()).is_some());
        assert!(load(dir.path()).unwrap().is_none());
    }

    #[test]
    fn a_saved_snapshot_loads_back_unchanged() {
        let dir = tempfile::tempdir().unwrap();
        let snap = MonitorSnapshot {
            version: crate::monitor::snapshot::SNAPSHOT_VERSION,
            state: vec![0xa0, 1, 2, 255],
        };
        save(dir.path(), snap.clone()).unwrap();
        assert_eq!(load(dir.path()).unwrap(), Some(snap));
    }
}
