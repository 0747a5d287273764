//! The alarm journal: every operator action and every level change of the alarm
//! management (who, what, when, why), bounded in entries and bytes (the oldest are
//! dropped and counted), as JSON lines. Pure: it says what to write
//! ([`JournalWrite`]: lines to append, or the whole file when it has grown past its
//! bounds) and reads back what was written ([`Journal::restore`]); the daemon's shell
//! does the file IO.
//!
//! The file starts with a header line `{"spiralwatch_alarm_journal":1,"dropped":N}`
//! (entries dropped before the oldest one kept), then one [`Entry`] per line, oldest
//! first. Entries are appended as they come; once the file holds a quarter more than
//! the bounds it is rewritten from the entries kept, so it stays bounded too.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::monitor::run_state::RunState;
use crate::physics::{Annunciation, Level};
use crate::sample::StampNs;

/// The time of a call into the alarm management: the daemon's time (the Monitor's
/// clock: the newest sample's stamp, running on in real time between samples; shelves
/// expire in it) and the wall clock, both ns since the Unix epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct At {
    /// The daemon's time, ns.
    pub stamp_ns: StampNs,
    /// The wall clock, ns.
    pub wall_ns: StampNs,
}

/// What a journal entry records (JSON `action`, snake_case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// The machine's level changed (`level`, `previous_level`, `annunciation`).
    Level,
    /// An operator acknowledged the alarm (`operator`, `comment`).
    Acknowledged,
    /// An operator shelved the machine's alarm until `until_ns` (`reason`).
    Shelved,
    /// An operator lifted the shelf.
    Unshelved,
    /// The shelf ran out (`operator` is `daemon`).
    ShelfExpired,
    /// An operator took the machine, or `probe`, out of service (`reason`).
    OutOfService,
    /// An operator returned the machine, or `probe`, to service.
    InService,
    /// The machine state began to suppress the machine's alarm (`machine_state`).
    Suppressed,
    /// The machine state no longer suppresses it.
    Unsuppressed,
    /// A still-active alarm was announced again (`reason` says why).
    Reannounced,
    /// A command was refused (`requested`, `refusal`).
    Refused,
}

impl Action {
    /// The JSON spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Action::Level => "level",
            Action::Acknowledged => "acknowledged",
            Action::Shelved => "shelved",
            Action::Unshelved => "unshelved",
            Action::ShelfExpired => "shelf_expired",
            Action::OutOfService => "out_of_service",
            Action::InService => "in_service",
            Action::Suppressed => "suppressed",
            Action::Unsuppressed => "unsuppressed",
            Action::Reannounced => "reannounced",
            Action::Refused => "refused",
        }
    }
}

/// A time in the daemon's time as an operator reads it (`2026-03-01 08:30:00 UTC`).
pub fn stamp_text(ns: StampNs) -> String {
    chrono::DateTime::from_timestamp_nanos(ns)
        .format("%Y-%m-%d %H:%M:%S UTC")
        .to_string()
}

/// Who did what the daemon did by itself (expiry, suppression, level changes).
pub const DAEMON: &str = "daemon";

/// One line of the journal: who did what, when and why. Absent fields are left out of
/// the JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Sequence number, from 1, never reused (also across restarts).
    pub seq: u64,
    /// When, in the daemon's time ([`At::stamp_ns`]; for a level change the event's
    /// stamp), ns since the Unix epoch.
    pub stamp_ns: StampNs,
    /// When, on the daemon's wall clock, ns since the Unix epoch.
    pub wall_ns: StampNs,
    /// The machine.
    pub machine: String,
    /// The probe (probe out of service / in service only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub probe: Option<String>,
    /// What.
    pub action: Action,
    /// Who: the operator, or `daemon`.
    pub operator: String,
    /// Why: the operator's reason, or the daemon's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// The operator's comment (acknowledgements).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub comment: Option<String>,
    /// End of a shelf, in the daemon's time, ns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub until_ns: Option<StampNs>,
    /// The level after the change (level changes, re-announcements).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<Level>,
    /// The level before it (level changes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub previous_level: Option<Level>,
    /// Why the event was not annunciated (absent: it was).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub annunciation: Option<Annunciation>,
    /// The machine state (suppression).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub machine_state: Option<RunState>,
    /// The command that was refused (`shelve`, ...).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub requested: Option<String>,
    /// Why it was refused: one sentence.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refusal: Option<String>,
}

impl Entry {
    /// An entry with only the common fields (the sequence number is set when pushed).
    pub fn new(at: At, machine: &str, action: Action, operator: &str) -> Entry {
        Entry {
            seq: 0,
            stamp_ns: at.stamp_ns,
            wall_ns: at.wall_ns,
            machine: machine.to_string(),
            probe: None,
            action,
            operator: operator.to_string(),
            reason: None,
            comment: None,
            until_ns: None,
            level: None,
            previous_level: None,
            annunciation: None,
            machine_state: None,
            requested: None,
            refusal: None,
        }
    }
}

/// The header line's key.
const HEADER_KEY: &str = "spiralwatch_alarm_journal";

/// What a journal query asks for (the `since` and `limit` of the journal queryable).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct JournalQuery {
    /// Entries from this time on (the daemon's time), ns; None: all.
    pub since_ns: Option<StampNs>,
    /// At most this many per machine, the newest; None: the daemon's bound.
    pub limit: Option<usize>,
}

/// What the shell writes to the journal file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JournalWrite {
    /// Append these lines (each ends with a newline).
    Append(String),
    /// Replace the file with this text (header and every entry kept), atomically.
    Rewrite(String),
}

/// What [`Journal::restore`] found in a journal file.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Restored {
    /// Entries kept.
    pub kept: usize,
    /// Entries dropped in all (by the header, and beyond the bounds now).
    pub dropped: u64,
    /// Lines that were not an entry (cut short by a crash, damaged): skipped.
    pub unreadable: usize,
}

/// The bounded journal (see the module docs).
#[derive(Debug, Clone)]
pub struct Journal {
    /// Entries kept, oldest first, with the length of their line (newline included).
    entries: VecDeque<(Entry, usize)>,
    bytes: usize,
    dropped: u64,
    next_seq: u64,
    max_entries: usize,
    max_bytes: usize,
    /// Entry lines and their bytes in the file now (after the header).
    file_lines: usize,
    file_bytes: usize,
    /// The file has a header (it was written whole at least once, or restored).
    file_ok: bool,
    /// Lines to append at the next write.
    pending: String,
    /// The next write replaces the file.
    rewrite: bool,
}

impl Journal {
    /// An empty journal keeping at most `max_entries` entries and `max_bytes` bytes.
    pub fn new(max_entries: usize, max_bytes: usize) -> Journal {
        Journal {
            entries: VecDeque::new(),
            bytes: 0,
            dropped: 0,
            next_seq: 1,
            max_entries: max_entries.max(1),
            max_bytes: max_bytes.max(1),
            file_lines: 0,
            file_bytes: 0,
            file_ok: false,
            pending: String::new(),
            rewrite: false,
        }
    }

    /// Reads a journal file back: its entries within the bounds (the oldest beyond are
    /// dropped and counted), skipping lines that are not entries (counted).
    pub fn restore(text: &str, max_entries: usize, max_bytes: usize) -> (Journal, Restored) {
        let mut j = Journal::new(max_entries, max_bytes);
        let mut unreadable = 0;
        let mut header_dropped = 0u64;
        for line in text.lines() {
            if line.trim().is_empty() {
                continue;
            }
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(line) {
                if v.get(HEADER_KEY).is_some() {
                    header_dropped = v["dropped"].as_u64().unwrap_or(0);
                    continue;
                }
                if let Ok(e) = serde_json::from_value::<Entry>(v) {
                    j.next_seq = j.next_seq.max(e.seq.saturating_add(1));
                    let len = line.len() + 1;
                    j.bytes += len;
                    j.entries.push_back((e, len));
                    continue;
                }
            }
            unreadable += 1;
        }
        j.dropped = header_dropped;
        let in_file = j.entries.len();
        j.trim();
        j.file_lines = in_file;
        j.file_bytes = j.bytes;
        j.file_ok = !text.is_empty();
        // A file with damaged lines, or more than the bounds, is written clean.
        j.rewrite = unreadable > 0 || j.entries.len() < in_file;
        let r = Restored {
            kept: j.entries.len(),
            dropped: j.dropped,
            unreadable,
        };
        (j, r)
    }

    /// New bounds (a reload); they apply from the next entry on.
    pub fn set_bounds(&mut self, max_entries: usize, max_bytes: usize) {
        self.max_entries = max_entries.max(1);
        self.max_bytes = max_bytes.max(1);
    }

    /// Adds an entry, numbering it; the oldest entries beyond the bounds are dropped
    /// (counted). Returns the entry as kept.
    pub fn push(&mut self, mut e: Entry) -> Entry {
        e.seq = self.next_seq;
        self.next_seq += 1;
        let line = serde_json::to_string(&e).expect("journal entries serialise");
        let len = line.len() + 1;
        self.pending.push_str(&line);
        self.pending.push('\n');
        self.file_lines += 1;
        self.file_bytes += len;
        self.bytes += len;
        self.entries.push_back((e.clone(), len));
        self.trim();
        let over = |n: usize, max: usize| n > max.saturating_add(max / 4);
        if over(self.file_lines, self.max_entries) || over(self.file_bytes, self.max_bytes) {
            self.rewrite = true;
        }
        e
    }

    /// Drops the oldest entries beyond the bounds (the newest one is always kept).
    fn trim(&mut self) {
        while self.entries.len() > 1
            && (self.entries.len() > self.max_entries || self.bytes > self.max_bytes)
        {
            if let Some((_, len)) = self.entries.pop_front() {
                self.bytes -= len;
                self.dropped += 1;
            }
        }
    }

    /// What to write to the file since the last call (None: nothing).
    pub fn take_write(&mut self) -> Option<JournalWrite> {
        if self.rewrite || (!self.file_ok && !self.pending.is_empty()) {
            self.rewrite = false;
            self.file_ok = true;
            self.pending.clear();
            self.file_lines = self.entries.len();
            self.file_bytes = self.bytes;
            return Some(JournalWrite::Rewrite(self.text()));
        }
        if self.pending.is_empty() {
            return None;
        }
        Some(JournalWrite::Append(std::mem::take(&mut self.pending)))
    }

    /// The whole file: the header and every entry kept.
    pub fn text(&self) -> String {
        let mut s = serde_json::json!({ HEADER_KEY: 1, "dropped": self.dropped }).to_string();
        s.push('\n');
        for (e, _) in &self.entries {
            s.push_str(&serde_json::to_string(e).expect("journal entries serialise"));
            s.push('\n');
        }
        s
    }

    /// The newest `limit` entries about `machine` (every machine when None) from
    /// `since_ns` on (the daemon's time), oldest first.
    pub fn query(
        &self,
        machine: Option<&str>,
        since_ns: Option<StampNs>,
        limit: usize,
    ) -> Vec<&Entry> {
        let mut v: Vec<&Entry> = self
            .entries
            .iter()
            .rev()
            .map(|(e, _)| e)
            .filter(|e| machine.is_none_or(|m| e.machine == m))
            .filter(|e| since_ns.is_none_or(|t| e.stamp_ns >= t))
            .take(limit)
            .collect();
        v.reverse();
        v
    }

    /// The machines that have entries, in id order.
    pub fn machines(&self) -> Vec<String> {
        let set: std::collections::BTreeSet<&str> = self
            .entries
            .iter()
            .map(|(e, _)| e.machine.as_str())
            .collect();
        set.into_iter().map(str::to_string).collect()
    }

    /// Entries kept.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether no entry is kept.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Entries dropped beyond the bounds since the journal began.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Bytes of the entries kept (their JSON lines).
    pub fn bytes(&self) -> usize {
        self.bytes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(s: i64) -> At {
        At {
            stamp_ns: s * 1_000_000_000,
            wall_ns: s * 1_000_000_000 + 7,
        }
    }

    fn entry(s: i64) -> Entry {
        let mut e = Entry::new(at(s), "tg1", Action::Shelved, "alice");
        e.reason = Some("sensor work".into());
        e.until_ns = Some((s + 3600) * 1_000_000_000);
        e
    }

    /// Applies the writes to a string standing for the file.
    fn apply(file: &mut String, w: Option<JournalWrite>) {
        match w {
            Some(JournalWrite::Append(s)) => file.push_str(&s),
            Some(JournalWrite::Rewrite(s)) => *file = s,
            None => {}
        }
    }

    #[test]
    fn bounded_by_count_oldest_dropped_and_counted_and_the_file_follows() {
        let mut j = Journal::new(10, 1 << 20);
        let mut file = String::new();
        for s in 0..37 {
            j.push(entry(s));
            apply(&mut file, j.take_write());
        }
        assert_eq!(j.len(), 10);
        assert_eq!(j.dropped(), 27);
        let seqs: Vec<u64> = j.query(None, None, 100).iter().map(|e| e.seq).collect();
        assert_eq!(seqs, (28..=37).collect::<Vec<_>>());
        // The file never holds much more than the bound.
        assert!(file.lines().count() <= 1 + 10 + 10 / 4 + 1, "{file}");
        let (back, r) = Journal::restore(&file, 10, 1 << 20);
        assert_eq!(r.kept, 10);
        assert_eq!(r.dropped, 27, "the header and the trim count the same");
        assert_eq!(r.unreadable, 0);
        assert_eq!(
            back.query(None, None, 100),
            j.query(None, None, 100),
            "restored as kept"
        );
        // Numbering goes on after a restart.
        let mut back = back;
        assert_eq!(back.push(entry(99)).seq, 38);
    }

    #[test]
    fn bounded_by_bytes_and_damaged_lines_are_skipped() {
        // The entries kept (numbers 16 to 20, stamps 25 to 29 s) are all this long.
        let mut last = entry(29);
        last.seq = 20;
        let one = serde_json::to_string(&last).unwrap().len() + 1;
        let mut j = Journal::new(1000, 5 * one);
        for s in 10..30 {
            j.push(entry(s));
        }
        assert_eq!(j.len(), 5);
        assert!(j.bytes() <= 5 * one);
        let mut text = j.text();
        text.push_str("{\"seq\": 3, \"stamp_ns\": 1, \"ma"); // cut by a crash
        let (back, r) = Journal::restore(&text, 1000, 5 * one);
        assert_eq!((r.kept, r.unreadable, r.dropped), (5, 1, 15));
        let mut back = back;
        assert!(
            matches!(back.take_write(), Some(JournalWrite::Rewrite(_))),
            "a damaged file is written clean"
        );
    }

    #[test]
    fn queries_filter_by_machine_and_time_newest_kept() {
        let mut j = Journal::new(100, 1 << 20);
        for s in 0..10 {
            let mut e = entry(s);
            if s % 2 == 1 {
                e.machine = "tg2".into();
            }
            j.push(e);
        }
        let q = j.query(Some("tg1"), Some(3_000_000_000), 2);
        assert_eq!(
            q.iter()
                .map(|e| e.stamp_ns / 1_000_000_000)
                .collect::<Vec<_>>(),
            vec![6, 8]
        );
        assert_eq!(j.machines(), vec!["tg1".to_string(), "tg2".into()]);
        // An entry's JSON leaves the absent fields out.
        let line = serde_json::to_string(&j.query(None, None, 1)[0]).unwrap();
        assert!(
            line.contains("\"action\":\"shelved\"") && !line.contains("probe"),
            "{line}"
        );
    }
}
