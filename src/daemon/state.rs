//! Persistence of the Monitor state: one file in the state directory, replaced
//! atomically (write a temp file, fsync, rename over the old one, fsync the directory)
//! so a crash at any instant leaves either the previous or the new state, never half.
//! The layout (`state_format`: a header with the length and a CRC-32, then CBOR) keeps
//! every f64 bit-for-bit (a restarted daemon must continue exactly where the killed
//! one stopped) and refuses a damaged file instead of restoring something else; its
//! size is checked from the metadata before it is read ([`MAX_STATE_BYTES`]).
//!
//! The shell never writes under the Monitor's lock: it takes a snapshot there and hands
//! it to a [`StateWriter`], whose own thread serialises it and writes it through a
//! [`StateStore`] (the state directory, or what a test injects), the newest snapshot
//! first (a snapshot superseded while a write is in progress is skipped: only the
//! latest state matters). Once a snapshot with a journal mark is durable, the journal
//! segments it covers are deleted (super::journal).

use std::collections::HashMap;
use std::fs;
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use super::journal::{self, JournalMark};
use super::state_format::{self, Body, EncodeError, FormatError};
pub use super::state_format::{MAX_STATE_BYTES, VERSION};
use super::transport::ShellCounters;

use crate::monitor::MonitorSnapshot;

/// Name of the state file inside the state directory.
pub const STATE_FILE: &str = "monitor-state.cbor";

/// The state file of a state directory.
pub fn state_path(dir: &Path) -> PathBuf {
    dir.join(STATE_FILE)
}

/// Why the state could not be written or read: one sentence naming the file; the IO
/// or format error is the [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    /// The state directory cannot be created.
    #[error("cannot create state directory {}: {source}.", dir.display())]
    CreateDir {
        /// The directory.
        dir: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// The snapshot cannot be serialised, or is over the size limit.
    #[error("{0}.")]
    Serialise(#[source] EncodeError),
    /// The state file cannot be written (the previous one stays).
    #[error("cannot write state file {}: {source}.", path.display())]
    Write {
        /// The state file.
        path: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// The state file exists but cannot be read.
    #[error("cannot read state file {}: {source}.", path.display())]
    Read {
        /// The state file.
        path: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// The state file is larger than any this build writes (checked before reading).
    #[error("state file {} is not usable: it is {bytes} bytes, more than the limit of {MAX_STATE_BYTES}.", path.display())]
    TooLarge {
        /// The state file.
        path: PathBuf,
        /// Its size.
        bytes: u64,
    },
    /// The state file is not a readable snapshot (damaged, truncated, foreign).
    #[error("state file {} is not usable: {source}.", path.display())]
    Unusable {
        /// The state file.
        path: PathBuf,
        /// What is wrong with it.
        source: FormatError,
    },
    /// The state file was written by a build with another format.
    #[error("state file {} has format version {found}, this build reads {VERSION}.", path.display())]
    Version {
        /// The state file.
        path: PathBuf,
        /// Its format version.
        found: u32,
    },
    /// A store other than the state directory failed (one sentence).
    #[error("{0}")]
    Store(String),
    /// The state lock file cannot be opened, locked or written.
    #[error("cannot {action} the state lock {}: {source}.", path.display())]
    Lock {
        /// What failed: `open`, `lock` or `write`.
        action: &'static str,
        /// The lock file.
        path: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
    /// Another process holds the lock of the state directory.
    #[error(
        "state directory {} is in use by {holder} (lock {}); two daemons must not share one state directory.",
        dir.display(),
        path.display()
    )]
    InUse {
        /// The state directory.
        dir: PathBuf,
        /// The lock file.
        path: PathBuf,
        /// Who holds it ("the daemon with pid N" or "another process").
        holder: String,
    },
    /// The state directory (or its nearest existing ancestor) is not a directory.
    #[error("state directory {}: {} is not a directory.", dir.display(), at.display())]
    NotADirectory {
        /// The state directory.
        dir: PathBuf,
        /// The path that exists and is not a directory.
        at: PathBuf,
    },
    /// No file can be created in the state directory.
    #[error("state directory {} is not writable ({}: {source}).", dir.display(), at.display())]
    NotWritable {
        /// The state directory.
        dir: PathBuf,
        /// Where the test file was to be created.
        at: PathBuf,
        /// The IO error.
        source: std::io::Error,
    },
}

/// Writes the snapshot atomically, with the journal mark it covers up to. Err: one
/// sentence naming the file.
pub fn save(dir: &Path, snap: MonitorSnapshot) -> Result<(), StateError> {
    save_marked(dir, snap, None)
}

/// [`save`] with the journal mark written beside the snapshot.
pub fn save_marked(
    dir: &Path,
    snap: MonitorSnapshot,
    journal: Option<JournalMark>,
) -> Result<(), StateError> {
    fs::create_dir_all(dir).map_err(|source| StateError::CreateDir {
        dir: dir.to_path_buf(),
        source,
    })?;
    let path = state_path(dir);
    let tmp = dir.join(format!("{STATE_FILE}.tmp"));
    let body = state_format::encode(&Body {
        written_unix_ns: chrono::Utc::now().timestamp_nanos_opt().unwrap_or(0),
        journal,
        monitor: snap,
    })
    .map_err(StateError::Serialise)?;
    let write = || -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(&body)?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, &path)?;
        // The rename is durable only once the directory entry is.
        fs::File::open(dir)?.sync_all()
    };
    write().map_err(|source| {
        let _ = fs::remove_file(&tmp);
        StateError::Write {
            path: path.clone(),
            source,
        }
    })
}

/// A state file as read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded {
    /// The Monitor's state.
    pub monitor: MonitorSnapshot,
    /// When it was written, ns since the Unix epoch (wall clock of the writer).
    pub written_unix_ns: i64,
    /// The journal segments that hold what came after it.
    pub journal: Option<JournalMark>,
}

/// Reads the state file. Ok(None): no state yet. Err: the file exists but cannot be
/// used (one sentence); the caller sets it aside and starts fresh.
pub fn load(dir: &Path) -> Result<Option<MonitorSnapshot>, StateError> {
    Ok(load_full(dir)?.map(|l| l.monitor))
}

/// [`load`] with the write time and the journal mark. The size is checked from the
/// metadata first: a file over [`MAX_STATE_BYTES`] is refused unread.
pub fn load_full(dir: &Path) -> Result<Option<Loaded>, StateError> {
    let path = state_path(dir);
    let file = match fs::File::open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(StateError::Read { path, source }),
    };
    let meta = file.metadata().map_err(|source| StateError::Read {
        path: path.clone(),
        source,
    })?;
    if !meta.is_file() {
        return Err(StateError::Read {
            path,
            source: std::io::Error::other("not a regular file"),
        });
    }
    if meta.len() > MAX_STATE_BYTES {
        return Err(StateError::TooLarge {
            path,
            bytes: meta.len(),
        });
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // Read at most one byte past the limit, whatever the file grows to meanwhile.
    file.take(MAX_STATE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|source| StateError::Read {
            path: path.clone(),
            source,
        })?;
    match state_format::decode(&bytes) {
        Ok(b) => Ok(Some(Loaded {
            monitor: b.monitor,
            written_unix_ns: b.written_unix_ns,
            journal: b.journal,
        })),
        Err(FormatError::Version(found)) => Err(StateError::Version { path, found }),
        Err(source) => Err(StateError::Unusable { path, source }),
    }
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
pub fn lock(dir: &Path) -> Result<(), StateError> {
    let mut held = HELD.lock().unwrap_or_else(|p| p.into_inner());
    let held = held.get_or_insert_with(HashMap::new);
    fs::create_dir_all(dir).map_err(|source| StateError::CreateDir {
        dir: dir.to_path_buf(),
        source,
    })?;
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
        .map_err(|source| StateError::Lock {
            action: "open",
            path: path.clone(),
            source,
        })?;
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
            return Err(StateError::InUse {
                dir: dir.to_path_buf(),
                path,
                holder,
            });
        }
        return Err(StateError::Lock {
            action: "lock",
            path,
            source: e,
        });
    }
    let write = |f: &mut fs::File| -> std::io::Result<()> {
        f.set_len(0)?;
        f.rewind()?;
        writeln!(f, "{}", std::process::id())?;
        f.sync_all()
    };
    write(&mut f).map_err(|source| StateError::Lock {
        action: "write",
        path: path.clone(),
        source,
    })?;
    held.insert(key, f);
    Ok(())
}

/// Checks that the state directory can be used: it is a directory (or can be created
/// where it is missing) and a file can be created in it. Run by `--check`, at start and
/// on reload, so an unwritable directory is found before the first snapshot fails.
/// Err: one sentence naming the directory.
pub fn check_writable(dir: &Path) -> Result<(), StateError> {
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
        return Err(StateError::NotADirectory {
            dir: dir.to_path_buf(),
            at: at.to_path_buf(),
        });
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
        Err(source) => Err(StateError::NotWritable {
            dir: dir.to_path_buf(),
            at: at.to_path_buf(),
            source,
        }),
    }
}

/// Where snapshots go. The daemon writes to its state directory ([`DirStore`]); a test
/// may inject a store that is slow or fails, to show that ingestion does not wait.
pub trait StateStore: Send + Sync {
    /// Persists the snapshot durably. Err: one sentence naming what failed.
    fn save(&self, snap: MonitorSnapshot) -> Result<(), StateError>;

    /// Persists the snapshot with the journal mark it covers up to; once durable, the
    /// journal segments it covers may go. The default ignores the mark.
    fn save_marked(
        &self,
        snap: MonitorSnapshot,
        journal: Option<JournalMark>,
    ) -> Result<(), StateError> {
        let _ = journal;
        self.save(snap)
    }
}

/// The state directory: [`save`] into it; after a durable save, the journal segments
/// the snapshot covers are deleted.
#[derive(Debug, Clone)]
pub struct DirStore(pub PathBuf);

impl StateStore for DirStore {
    fn save(&self, snap: MonitorSnapshot) -> Result<(), StateError> {
        save(&self.0, snap)
    }

    fn save_marked(
        &self,
        snap: MonitorSnapshot,
        mark: Option<JournalMark>,
    ) -> Result<(), StateError> {
        save_marked(&self.0, snap, mark)?;
        if let Some(m) = mark {
            journal::prune(&self.0, m);
        }
        Ok(())
    }
}

#[derive(Default)]
struct Slot {
    /// The newest snapshot not yet taken by the writer thread, with its journal mark.
    next: Option<(MonitorSnapshot, Option<JournalMark>)>,
    /// Snapshots submitted, and how many of them are written (or superseded).
    submitted: u64,
    done: u64,
    /// The error of the latest write (None: it succeeded, or none was made).
    last_error: Option<String>,
    closed: bool,
}

/// Writes snapshots on a thread of its own, newest first (see the module docs).
pub struct StateWriter {
    slot: Arc<(Mutex<Slot>, Condvar)>,
    thread: Option<JoinHandle<()>>,
}

impl StateWriter {
    /// Starts the writer thread; `counters` count written and failed snapshots.
    pub fn start(store: Arc<dyn StateStore>, counters: Arc<ShellCounters>) -> StateWriter {
        let slot = Arc::new((Mutex::new(Slot::default()), Condvar::new()));
        let s = slot.clone();
        let thread = std::thread::Builder::new()
            .name("spiralwatch-state".into())
            .spawn(move || {
                let (m, cv) = &*s;
                loop {
                    let ((snap, mark), upto) = {
                        let mut g = m.lock().unwrap_or_else(|p| p.into_inner());
                        while g.next.is_none() && !g.closed {
                            g = cv.wait(g).unwrap_or_else(|p| p.into_inner());
                        }
                        match g.next.take() {
                            Some(next) => (next, g.submitted),
                            None => return,
                        }
                    };
                    let last_error = match store.save_marked(snap, mark) {
                        Ok(()) => {
                            ShellCounters::add(&counters.snapshots_written, 1);
                            None
                        }
                        Err(e) => {
                            ShellCounters::add(&counters.snapshot_errors, 1);
                            tracing::error!("{e}");
                            Some(e.to_string())
                        }
                    };
                    let mut g = m.lock().unwrap_or_else(|p| p.into_inner());
                    g.done = upto;
                    g.last_error = last_error;
                    cv.notify_all();
                }
            })
            .expect("the state writer thread starts");
        StateWriter {
            slot,
            thread: Some(thread),
        }
    }

    /// Queues `snap` for writing, replacing a queued older one; returns at once.
    pub fn submit(&self, snap: MonitorSnapshot) {
        self.submit_marked(snap, None);
    }

    /// [`submit`](Self::submit) with the journal mark the snapshot covers up to.
    pub fn submit_marked(&self, snap: MonitorSnapshot, mark: Option<JournalMark>) {
        let (m, cv) = &*self.slot;
        let mut g = m.lock().unwrap_or_else(|p| p.into_inner());
        g.next = Some((snap, mark));
        g.submitted += 1;
        cv.notify_all();
    }

    /// Blocks until everything submitted so far is written (or has failed, counted).
    pub fn flush(&self) {
        let (m, cv) = &*self.slot;
        let mut g = m.lock().unwrap_or_else(|p| p.into_inner());
        let want = g.submitted;
        while g.done < want {
            g = cv.wait(g).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// Writes what is queued, then stops the thread. Err: the last write (the final
    /// state, at shutdown) failed, with its sentence: the state on disk is older than
    /// the daemon's.
    pub fn finish(mut self) -> Result<(), String> {
        self.close();
        let (m, _) = &*self.slot;
        let g = m.lock().unwrap_or_else(|p| p.into_inner());
        match &g.last_error {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }

    fn close(&mut self) {
        {
            let (m, cv) = &*self.slot;
            let mut g = m.lock().unwrap_or_else(|p| p.into_inner());
            g.closed = true;
            cv.notify_all();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for StateWriter {
    fn drop(&mut self) {
        self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Serialize;

    /// A state file written by a build before format version 3 (the Monitor state as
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
        let e = load(dir.path()).unwrap_err().to_string();
        assert!(e.contains("format version 1, this build reads 3"), "{e}");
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

#[cfg(test)]
mod more_tests {
    use super::*;

    fn snap() -> MonitorSnapshot {
        MonitorSnapshot {
            version: crate::monitor::snapshot::SNAPSHOT_VERSION,
            state: vec![7; 1000],
        }
    }

    /// A state file over the limit (here a sparse 1.5 GB one, which used to be read
    /// whole) is refused from its metadata, unread, with one sentence.
    #[test]
    fn an_oversized_state_file_is_refused_unread() {
        let dir = tempfile::tempdir().unwrap();
        let f = fs::File::create(state_path(dir.path())).unwrap();
        f.set_len(1_500_000_000).unwrap();
        let e = load(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("is 1500000000 bytes, more than the limit of 268435456"),
            "{e}"
        );
    }

    /// A bit flipped in the body is refused by its checksum, named in one sentence.
    #[test]
    fn a_flipped_bit_is_refused_by_the_checksum() {
        let dir = tempfile::tempdir().unwrap();
        save_marked(dir.path(), snap(), Some(JournalMark { id: 1, seq: 2 })).unwrap();
        let l = load_full(dir.path()).unwrap().unwrap();
        assert_eq!(l.journal, Some(JournalMark { id: 1, seq: 2 }));
        let p = state_path(dir.path());
        let mut b = fs::read(&p).unwrap();
        let n = b.len();
        b[n - 100] ^= 0x20;
        fs::write(&p, b).unwrap();
        let e = load(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("is not usable: its checksum does not match"),
            "{e}"
        );
    }

    /// The final write's failure is what `finish` returns.
    #[test]
    fn finish_reports_a_failed_final_write() {
        let dir = tempfile::tempdir().unwrap();
        let w = StateWriter::start(Arc::new(DirStore(dir.path().to_path_buf())), Arc::default());
        w.submit(snap());
        w.flush();
        // The temp file's name taken by a directory: the next write fails (even as root).
        fs::create_dir(dir.path().join(format!("{STATE_FILE}.tmp"))).unwrap();
        w.submit(snap());
        let e = w.finish().unwrap_err();
        assert!(e.starts_with("cannot write state file"), "{e}");
    }
}
