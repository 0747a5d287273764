//! Persistence of the alarm management ([`crate::alarm`]) in the state directory: the
//! alarm journal `alarm-journal.jsonl` (JSON lines, appended; rewritten atomically when
//! it has grown past its bounds) and the alarm state `alarm-state.json` (shelves,
//! out-of-service holds, the latest acknowledgement and level event per machine;
//! replaced atomically). Written on a thread of its own ([`AlarmStore`]), in the order
//! the core produced them, never under the core's lock; read back at start
//! ([`load`]), so shelves, holds and the journal survive a restart.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc;
use std::thread::JoinHandle;

use tracing::{error, info, warn};

use super::transport::ShellCounters;
use crate::alarm::{AlarmBook, JournalWrite, Persist};
use crate::config::AlarmSettings;

/// The journal file in the state directory.
pub const JOURNAL_FILE: &str = "alarm-journal.jsonl";
/// The alarm state file in the state directory.
pub const ALARM_STATE_FILE: &str = "alarm-state.json";

/// Reads a file; None when there is none. Err: one sentence naming it.
fn read(path: &Path) -> Result<Option<String>, String> {
    match fs::read(path) {
        Ok(b) => Ok(Some(String::from_utf8_lossy(&b).into_owned())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(format!("cannot read {}: {e}.", path.display())),
    }
}

/// The alarm book read back from `dir` (fresh when there is nothing, or nothing
/// usable: each problem logged in one sentence).
pub fn load(dir: &Path, s: &AlarmSettings) -> AlarmBook {
    let jp = dir.join(JOURNAL_FILE);
    let sp = dir.join(ALARM_STATE_FILE);
    let journal = read(&jp).unwrap_or_else(|e| {
        error!("{e} The alarm journal starts empty.");
        None
    });
    let state = read(&sp).unwrap_or_else(|e| {
        error!("{e} Shelves and out-of-service holds start cleared.");
        None
    });
    let (book, r) = AlarmBook::restore(s, journal.as_deref(), state.as_deref());
    if journal.is_some() {
        info!(
            file = %jp.display(), entries = r.journal.kept, dropped = r.journal.dropped,
            "alarm journal restored"
        );
    }
    if r.journal.unreadable > 0 {
        warn!(
            file = %jp.display(),
            "{} line(s) of the alarm journal are not entries (cut short by a crash?); skipped",
            r.journal.unreadable
        );
    }
    if let Some(why) = &r.state_error {
        error!(file = %sp.display(), "{why} Shelves and out-of-service holds start cleared.");
    } else if state.is_some() {
        info!(file = %sp.display(), machines = r.machines, "alarm state restored");
    }
    book
}

/// Replaces `dir/name` with `text` atomically (temp file, fsync, rename, fsync of the
/// directory).
fn replace(dir: &Path, name: &str, text: &str) -> std::io::Result<()> {
    fs::create_dir_all(dir)?;
    let tmp = dir.join(format!("{name}.tmp"));
    let write = || -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        drop(f);
        fs::rename(&tmp, dir.join(name))?;
        fs::File::open(dir)?.sync_all()
    };
    write().inspect_err(|_| {
        let _ = fs::remove_file(&tmp);
    })
}

/// Appends `text` to `dir/name` and syncs it.
fn append(dir: &Path, name: &str, text: &str) -> std::io::Result<()> {
    let mut f = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(dir.join(name))?;
    f.write_all(text.as_bytes())?;
    f.sync_data()
}

/// Writes one [`Persist`] into `dir`. Err: one sentence naming the file.
pub fn write(dir: &Path, p: &Persist) -> Result<(), String> {
    let named =
        |name: &str, e: std::io::Error| format!("cannot write {}: {e}.", dir.join(name).display());
    match &p.journal {
        Some(JournalWrite::Append(s)) => {
            append(dir, JOURNAL_FILE, s).map_err(|e| named(JOURNAL_FILE, e))?
        }
        Some(JournalWrite::Rewrite(s)) => {
            replace(dir, JOURNAL_FILE, s).map_err(|e| named(JOURNAL_FILE, e))?
        }
        None => {}
    }
    if let Some(s) = &p.state {
        replace(dir, ALARM_STATE_FILE, s).map_err(|e| named(ALARM_STATE_FILE, e))?;
    }
    Ok(())
}

/// The writer thread of the alarm files.
pub struct AlarmStore {
    tx: Option<mpsc::Sender<Persist>>,
    thread: Option<JoinHandle<()>>,
}

impl AlarmStore {
    /// Starts the writer of the alarm files in `dir`; failed writes are logged and
    /// counted in `snapshot_errors`.
    pub fn start(dir: PathBuf, counters: Arc<ShellCounters>) -> AlarmStore {
        let (tx, rx) = mpsc::channel::<Persist>();
        let thread = std::thread::Builder::new()
            .name("spiralwatch-alarms".into())
            .spawn(move || {
                for p in rx {
                    if let Err(e) = write(&dir, &p) {
                        ShellCounters::add(&counters.snapshot_errors, 1);
                        error!("{e}");
                    }
                }
            })
            .expect("the alarm writer thread starts");
        AlarmStore {
            tx: Some(tx),
            thread: Some(thread),
        }
    }

    /// Queues a write; returns at once.
    pub fn submit(&self, p: Persist) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(p);
        }
    }

    /// Writes what is queued, then stops the thread.
    pub fn finish(mut self) {
        self.tx.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::alarm::{At, Request};
    use crate::physics::Level;

    #[test]
    fn the_journal_and_the_state_survive_a_restart_bounded() {
        let dir = tempfile::tempdir().unwrap();
        let s = AlarmSettings {
            max_shelve_s: 7200.0,
            journal_max_entries: 20,
            journal_max_bytes: 1 << 20,
        };
        let mut b = AlarmBook::new(&s);
        let probes = vec!["B8X".to_string()];
        for i in 0..60 {
            let at = At {
                stamp_ns: i * 1_000_000_000,
                wall_ns: i,
            };
            let req = if i % 2 == 0 {
                Request::Shelve {
                    for_s: 600.0,
                    operator: "alice".into(),
                    reason: format!("work {i}"),
                }
            } else {
                Request::Unshelve {
                    operator: "alice".into(),
                    reason: None,
                }
            };
            b.command("tg1", req, &probes, Level::Alarm, false, at)
                .unwrap();
            if let Some(p) = b.take_persist() {
                write(dir.path(), &p).unwrap();
            }
        }
        let text = fs::read_to_string(dir.path().join(JOURNAL_FILE)).unwrap();
        assert!(text.lines().count() <= 1 + 25, "bounded on disk too");
        let back = load(dir.path(), &s);
        assert_eq!(back.journal().len(), 20);
        // Each unshelve of the active alarm also journals its re-announcement.
        let last = b.journal().query(None, None, 1)[0].seq;
        assert_eq!(last, 90);
        assert_eq!(back.journal().dropped(), 70);
        assert_eq!(
            back.journal().query(None, None, 100),
            b.journal().query(None, None, 100)
        );
        let store = AlarmStore::start(dir.path().to_path_buf(), Arc::default());
        store.submit(Persist {
            journal: None,
            state: Some(b.state_text()),
        });
        store.finish();
        assert!(dir.path().join(ALARM_STATE_FILE).exists());
    }
}
