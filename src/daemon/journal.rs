//! The write-ahead journal of the samples delivered between two state snapshots, so
//! that a daemon killed without warning (SIGKILL, power loss, OOM) loses at most
//! [`SYNC_PERIOD`] of input instead of everything since the last snapshot
//! (`snapshot_period_s`).
//!
//! Files: `journal-<id>-<seq>.log` in the state directory; `<id>` is drawn at each start
//! (a state file copied from another daemon never replays this one's journal), `<seq>`
//! counts the segments of one run. Each segment is a sequence of records: the body's
//! length (u32, little endian), its CRC-32 (u32 LE, ISO-HDLC as in zlib), the body (CBOR
//! of at most [`RECORD_SAMPLES`] samples). The shell appends every batch a source
//! delivers (under the core's lock: its samples encoded into a buffer kept between
//! batches, then copied onto the record being built; no IO, no allocation once the
//! buffers have grown); the journal's thread writes what is pending once
//! [`WAKE_BYTES`] are waiting or [`SYNC_PERIOD`] after the last fsync, and fsyncs the
//! segment every [`SYNC_PERIOD`].
//!
//! At each snapshot the shell starts a new segment ([`Journal::rotate`]) and writes the
//! snapshot with the returned [`JournalMark`]; once that snapshot is durable the older
//! segments are deleted ([`prune`]). At start the segments at or after the state file's
//! mark are replayed ([`replay`]) in order, before any source starts. A record that is
//! torn (the process died while writing it) or damaged ends the replay of its segment,
//! counted and said.
//!
//! Bounds: at most [`MAX_PENDING_BYTES`] of encoded samples wait for the thread, a
//! segment holds at most [`MAX_SEGMENT_BYTES`]; beyond either, samples are not
//! journalled (counted in `journal_dropped`; the Monitor still takes them, only a crash
//! would lose them). The pending bytes are one buffer swapped with the thread's: their
//! memory is reused, not allocated per batch (a clone of every batch, allocated on the
//! sources' threads and freed on the journal's, grew the daemon's RSS by 100 MiB over
//! the 24 h bench stream).

use std::fs;
use std::io::{BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::transport::ShellCounters;
use crate::sample::{OilState, Sample, Vector1X};

/// How often the journal's thread writes and fsyncs what was delivered: the most input
/// a SIGKILL can lose (plus the time of one write).
pub const SYNC_PERIOD: Duration = Duration::from_secs(1);

/// Most bytes of encoded samples waiting for the journal's thread (about 100 000
/// samples of the 18-probe bench), 16 MiB.
pub const MAX_PENDING_BYTES: usize = 16 << 20;

/// Pending bytes at which the journal's thread is woken to write them (fsync still
/// every [`SYNC_PERIOD`]), 1 MiB.
pub const WAKE_BYTES: usize = 1 << 20;

/// Most bytes of one segment (one snapshot period of input), 64 MiB.
pub const MAX_SEGMENT_BYTES: u64 = 64 << 20;

/// Most samples in one record.
pub const RECORD_SAMPLES: usize = 4096;

/// Most bytes of one record's body (4096 samples of 64-byte ids and more).
const MAX_RECORD_BYTES: u32 = 4 << 20;

/// Which journal a snapshot covers up to: the segments of run `id` from `seq` on hold
/// what came after it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct JournalMark {
    /// The run's journal id (drawn at start).
    pub id: u64,
    /// The first segment the snapshot does not cover.
    pub seq: u64,
}

/// A journalled sample: tagged (the wire form of [`Sample`] is untagged).
#[derive(Serialize, Deserialize)]
enum Entry {
    V(Vector1X),
    O(OilState),
}

/// A sample to journal, borrowed: encoded as [`Entry`] is.
#[derive(Serialize)]
enum EntryRef<'a> {
    V(&'a Vector1X),
    O(&'a OilState),
}

/// The samples of one batch encoded for the journal (CBOR entries and where each ends),
/// kept between batches so that their memory is reused.
#[derive(Default)]
pub struct Encoded {
    bytes: Vec<u8>,
    ends: Vec<usize>,
}

impl Encoded {
    /// Encodes `samples` (replacing what was there).
    pub fn encode(&mut self, samples: &[Sample]) {
        self.bytes.clear();
        self.ends.clear();
        for s in samples {
            let e = match s {
                Sample::Vector(v) => EntryRef::V(v),
                Sample::Oil(o) => EntryRef::O(o),
            };
            // Plain data into a Vec: cannot fail.
            let _ = ciborium::into_writer(&e, &mut self.bytes);
            self.ends.push(self.bytes.len());
        }
    }

    /// How many samples.
    pub fn len(&self) -> usize {
        self.ends.len()
    }

    /// No samples.
    pub fn is_empty(&self) -> bool {
        self.ends.is_empty()
    }
}

/// The head of a CBOR array of `n` items.
fn array_head(n: usize, out: &mut Vec<u8>) {
    if n < 24 {
        out.push(0x80 | n as u8);
    } else if n < 256 {
        out.extend_from_slice(&[0x98, n as u8]);
    } else if n < 65536 {
        out.push(0x99);
        out.extend_from_slice(&(n as u16).to_be_bytes());
    } else {
        out.push(0x9a);
        out.extend_from_slice(&(n as u32).to_be_bytes());
    }
}

/// Encoded records waiting to be written: their bytes and, per record, where it ends
/// and how many samples it holds.
#[derive(Default)]
struct Records {
    bytes: Vec<u8>,
    recs: Vec<(usize, u64)>,
}

impl Records {
    fn clear(&mut self) {
        self.bytes.clear();
        self.recs.clear();
    }

    fn samples(&self) -> u64 {
        self.recs.iter().map(|r| r.1).sum()
    }
}

fn segment_name(id: u64, seq: u64) -> String {
    format!("journal-{id:016x}-{seq:08}.log")
}

/// The (id, seq) of a segment file name.
fn parse_name(name: &str) -> Option<(u64, u64)> {
    let rest = name.strip_prefix("journal-")?.strip_suffix(".log")?;
    let (id, seq) = rest.split_once('-')?;
    Some((u64::from_str_radix(id, 16).ok()?, seq.parse().ok()?))
}

/// The segments in `dir`: (id, seq, path), sorted by id then seq.
fn segments(dir: &Path) -> Vec<(u64, u64, PathBuf)> {
    let mut v: Vec<(u64, u64, PathBuf)> = fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let (id, seq) = parse_name(e.file_name().to_str()?)?;
            Some((id, seq, e.path()))
        })
        .collect();
    v.sort();
    v
}

/// Deletes the segments a durable snapshot with mark `keep` covers (older segments of
/// its run) and those of other runs. Returns how many were deleted.
pub fn prune(dir: &Path, keep: JournalMark) -> usize {
    segments(dir)
        .into_iter()
        .filter(|(id, seq, _)| *id != keep.id || *seq < keep.seq)
        .filter(|(_, _, p)| fs::remove_file(p).is_ok())
        .count()
}

/// The encoded record of `samples`: length, CRC-32, CBOR body.
pub fn encode_record(samples: &[Sample]) -> Vec<u8> {
    let entries: Vec<Entry> = samples
        .iter()
        .map(|s| match s {
            Sample::Vector(v) => Entry::V(v.clone()),
            Sample::Oil(o) => Entry::O(o.clone()),
        })
        .collect();
    let mut body = Vec::new();
    // Plain data into a Vec: cannot fail.
    let _ = ciborium::into_writer(&entries, &mut body);
    let mut out = Vec::with_capacity(body.len() + 8);
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// Why a record could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    /// The file ends inside the record (the process died while writing it).
    #[error("the record is torn (the file ends inside it)")]
    Torn,
    /// The stated length is beyond any record this build writes.
    #[error("the record states {0} bytes, more than {MAX_RECORD_BYTES}")]
    TooLong(u32),
    /// The body's CRC-32 does not match.
    #[error("the record's checksum does not match (the file is damaged)")]
    Checksum,
    /// The body is not a list of samples.
    #[error("the record is not a list of samples: {0}")]
    Body(String),
}

/// Reads one record from `r`. Ok(None): clean end of file.
pub fn read_record(r: &mut impl Read) -> Result<Option<Vec<Sample>>, RecordError> {
    let mut head = [0u8; 8];
    let mut got = 0;
    while got < head.len() {
        match r.read(&mut head[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => return Err(RecordError::Torn),
        }
    }
    if got == 0 {
        return Ok(None);
    }
    if got < head.len() {
        return Err(RecordError::Torn);
    }
    let len = u32::from_le_bytes(head[..4].try_into().unwrap_or_default());
    let crc = u32::from_le_bytes(head[4..].try_into().unwrap_or_default());
    if len > MAX_RECORD_BYTES {
        return Err(RecordError::TooLong(len));
    }
    let mut body = vec![0u8; len as usize];
    r.read_exact(&mut body).map_err(|_| RecordError::Torn)?;
    if crc32fast::hash(&body) != crc {
        return Err(RecordError::Checksum);
    }
    let entries: Vec<Entry> =
        ciborium::from_reader(body.as_slice()).map_err(|e| RecordError::Body(e.to_string()))?;
    Ok(Some(
        entries
            .into_iter()
            .map(|e| match e {
                Entry::V(v) => Sample::Vector(v),
                Entry::O(o) => Sample::Oil(o),
            })
            .collect(),
    ))
}

/// What a replay found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Replayed {
    /// Segments read.
    pub segments: usize,
    /// Samples handed back.
    pub samples: u64,
    /// Newest stamp among them, ns.
    pub newest_ns: Option<i64>,
    /// Records that could not be read (torn or damaged): what was behind them in their
    /// segment is lost. Each as one sentence naming the file.
    pub damaged: Vec<String>,
}

/// Hands the samples journalled after `mark` to `f`, in the order they were delivered
/// (segments of `mark.id` from `mark.seq` on).
pub fn replay(dir: &Path, mark: JournalMark, mut f: impl FnMut(Vec<Sample>)) -> Replayed {
    let mut out = Replayed::default();
    for (id, seq, path) in segments(dir) {
        if id != mark.id || seq < mark.seq {
            continue;
        }
        let Ok(file) = fs::File::open(&path) else {
            out.damaged.push(format!(
                "journal segment {} cannot be opened",
                path.display()
            ));
            continue;
        };
        out.segments += 1;
        let mut r = BufReader::new(file.take(MAX_SEGMENT_BYTES + u64::from(MAX_RECORD_BYTES)));
        let mut at = 0usize;
        loop {
            match read_record(&mut r) {
                Ok(Some(batch)) => {
                    at += 1;
                    out.samples += batch.len() as u64;
                    if let Some(n) = batch.iter().map(Sample::stamp_ns).max() {
                        out.newest_ns = Some(out.newest_ns.map_or(n, |o| o.max(n)));
                    }
                    f(batch);
                }
                Ok(None) => break,
                Err(e) => {
                    out.damaged.push(format!(
                        "journal segment {}: record {} and what follows it are lost: {e}",
                        path.display(),
                        at + 1
                    ));
                    break;
                }
            }
        }
    }
    out
}

enum Pending {
    /// Records of a segment before a rotation.
    Records(Records),
    Rotate(u64),
}

#[derive(Default)]
struct Queue {
    /// What came before the rotations not yet carried out, in order.
    items: Vec<Pending>,
    /// Records of the segment open now.
    done: Records,
    /// The entries of the record being built, and how many.
    open: Vec<u8>,
    open_n: usize,
    /// Bytes pending in all of the above.
    bytes: usize,
    /// The thread was woken for [`WAKE_BYTES`] and has not yet taken them.
    woken: bool,
    /// The segment new samples go to.
    seq: u64,
    closed: bool,
}

impl Queue {
    /// Frames the record being built (if any) onto `done`.
    fn close_open(&mut self) {
        if self.open_n == 0 {
            return;
        }
        let mut head = Vec::with_capacity(5);
        array_head(self.open_n, &mut head);
        let len = head.len() + self.open.len();
        let mut h = crc32fast::Hasher::new();
        h.update(&head);
        h.update(&self.open);
        let d = &mut self.done;
        d.bytes.extend_from_slice(&(len as u32).to_le_bytes());
        d.bytes.extend_from_slice(&h.finalize().to_le_bytes());
        d.bytes.extend_from_slice(&head);
        d.bytes.extend_from_slice(&self.open);
        d.recs.push((d.bytes.len(), self.open_n as u64));
        self.bytes += 8 + head.len();
        self.open.clear();
        self.open_n = 0;
    }

    /// Adds entries `e` (`n` samples) to the record being built, closing it first when
    /// they would take it beyond [`RECORD_SAMPLES`] or [`MAX_RECORD_BYTES`].
    fn push(&mut self, e: &[u8], n: usize) {
        if self.open_n + n > RECORD_SAMPLES
            || self.open.len() + e.len() + 8 > MAX_RECORD_BYTES as usize
        {
            self.close_open();
        }
        self.open.extend_from_slice(e);
        self.open_n += n;
        self.bytes += e.len();
    }
}

struct Inner {
    q: Mutex<Queue>,
    cv: Condvar,
}

/// The journal of one run: appends from the core's lock, a thread that writes and
/// fsyncs every [`SYNC_PERIOD`].
pub struct Journal {
    id: u64,
    counters: Arc<ShellCounters>,
    inner: Arc<Inner>,
    thread: Option<JoinHandle<()>>,
}

impl Journal {
    /// Starts the journal of this run in `dir` (an existing, locked state directory),
    /// with segment 0 open. Err: the segment cannot be created (one sentence).
    pub fn start(dir: &Path, counters: Arc<ShellCounters>) -> Result<Journal, String> {
        let id = rand::random::<u64>();
        let path = dir.join(segment_name(id, 0));
        let file = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| format!("cannot create journal segment {}: {e}.", path.display()))?;
        let inner = Arc::new(Inner {
            q: Mutex::new(Queue::default()),
            cv: Condvar::new(),
        });
        let i = inner.clone();
        let dir = dir.to_path_buf();
        let c = counters.clone();
        let thread = std::thread::Builder::new()
            .name("spiralwatch-journal".into())
            .spawn(move || writer(&i, &dir, id, file, path, &c))
            .map_err(|e| format!("cannot start the journal thread: {e}."))?;
        Ok(Journal {
            id,
            counters,
            inner,
            thread: Some(thread),
        })
    }

    /// Queues an encoded batch for the journal (no IO). False when the bound was
    /// reached and the batch is not journalled.
    pub fn append(&self, enc: &Encoded) -> bool {
        if enc.is_empty() {
            return true;
        }
        let mut q = self.inner.q.lock().unwrap_or_else(|p| p.into_inner());
        if q.bytes + enc.bytes.len() > MAX_PENDING_BYTES {
            return false;
        }
        if q.open_n + enc.len() <= RECORD_SAMPLES
            && q.open.len() + enc.bytes.len() + 8 <= MAX_RECORD_BYTES as usize
        {
            q.push(&enc.bytes, enc.len());
        } else {
            // Entry by entry, across records.
            let mut from = 0;
            for &end in &enc.ends {
                let e = &enc.bytes[from..end];
                from = end;
                if e.len() + 8 > MAX_RECORD_BYTES as usize {
                    // Beyond any record (ids are far shorter): not journalled.
                    ShellCounters::add(&self.counters.journal_dropped, 1);
                    continue;
                }
                q.push(e, 1);
            }
        }
        if q.bytes >= WAKE_BYTES && !q.woken {
            q.woken = true;
            self.inner.cv.notify_all();
        }
        true
    }

    /// Encodes and queues `samples` (tests; the shell reuses one [`Encoded`]).
    pub fn append_samples(&self, samples: &[Sample]) -> bool {
        let mut e = Encoded::default();
        e.encode(samples);
        self.append(&e)
    }

    /// Starts a new segment for what comes after a snapshot taken now; the mark to write
    /// with that snapshot.
    pub fn rotate(&self) -> JournalMark {
        let mut q = self.inner.q.lock().unwrap_or_else(|p| p.into_inner());
        q.seq += 1;
        let seq = q.seq;
        q.close_open();
        let done = std::mem::take(&mut q.done);
        if !done.recs.is_empty() {
            q.items.push(Pending::Records(done));
        }
        q.items.push(Pending::Rotate(seq));
        JournalMark { id: self.id, seq }
    }

    /// The mark of the segment open now (what a snapshot taken now would not cover
    /// without a rotation).
    pub fn mark(&self) -> JournalMark {
        let q = self.inner.q.lock().unwrap_or_else(|p| p.into_inner());
        JournalMark {
            id: self.id,
            seq: q.seq,
        }
    }

    /// Writes and fsyncs what is pending, then stops the thread.
    pub fn finish(mut self) {
        self.close();
    }

    fn close(&mut self) {
        {
            let mut q = self.inner.q.lock().unwrap_or_else(|p| p.into_inner());
            q.closed = true;
            self.inner.cv.notify_all();
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Journal {
    fn drop(&mut self) {
        self.close();
    }
}

/// The writer's open segment and its state.
struct Segment {
    file: fs::File,
    path: PathBuf,
    /// Bytes in the segment.
    size: u64,
    /// The last write failed (said once until one works again).
    failing: bool,
    /// Written since the last fsync.
    dirty: bool,
}

impl Segment {
    /// Writes `recs` (those that fit in the segment; the rest counted as dropped).
    fn write(&mut self, recs: &Records, counters: &ShellCounters) {
        if recs.recs.is_empty() {
            return;
        }
        if self.size + recs.bytes.len() as u64 <= MAX_SEGMENT_BYTES {
            let n = recs.samples();
            match self.file.write_all(&recs.bytes) {
                Ok(()) => {
                    self.size += recs.bytes.len() as u64;
                    self.dirty = true;
                    ShellCounters::add(&counters.journal_written, n);
                    self.failing = false;
                }
                Err(e) => {
                    ShellCounters::add(&counters.journal_dropped, n);
                    if !self.failing {
                        tracing::error!(
                            "cannot write journal segment {}: {e}; samples are not journalled until it works again (a crash would lose them).",
                            self.path.display()
                        );
                    }
                    self.failing = true;
                }
            }
            return;
        }
        // The segment is full: the records that still fit, the rest counted.
        let mut from = 0;
        for &(end, n) in &recs.recs {
            let rec = &recs.bytes[from..end];
            from = end;
            if self.size + rec.len() as u64 > MAX_SEGMENT_BYTES || self.file.write_all(rec).is_err()
            {
                ShellCounters::add(&counters.journal_dropped, n);
                continue;
            }
            self.size += rec.len() as u64;
            self.dirty = true;
            ShellCounters::add(&counters.journal_written, n);
        }
    }
}

/// The journal's thread: writes what is pending when woken ([`WAKE_BYTES`]) and at
/// the latest [`SYNC_PERIOD`] after the last fsync, fsyncs the segment every
/// [`SYNC_PERIOD`] (and at a rotation and at the end).
fn writer(
    inner: &Inner,
    dir: &Path,
    id: u64,
    file: fs::File,
    path: PathBuf,
    counters: &ShellCounters,
) {
    let mut seg = Segment {
        size: file.metadata().map(|m| m.len()).unwrap_or(0),
        file,
        path,
        failing: false,
        dirty: false,
    };
    let mut synced = Instant::now();
    // The buffer swapped with the queue's: its memory goes back and forth.
    let mut spare = Records::default();
    loop {
        let (items, closed) = {
            let mut q = inner.q.lock().unwrap_or_else(|p| p.into_inner());
            if !q.closed && !q.woken {
                let wait = if seg.dirty {
                    SYNC_PERIOD.saturating_sub(synced.elapsed())
                } else {
                    SYNC_PERIOD
                };
                if !wait.is_zero() {
                    q = inner
                        .cv
                        .wait_timeout(q, wait)
                        .unwrap_or_else(|p| p.into_inner())
                        .0;
                }
            }
            q.woken = false;
            q.close_open();
            q.bytes = 0;
            spare.clear();
            std::mem::swap(&mut q.done, &mut spare);
            (std::mem::take(&mut q.items), q.closed)
        };
        for item in items {
            match item {
                Pending::Records(recs) => seg.write(&recs, counters),
                Pending::Rotate(seq) => {
                    if seg.dirty {
                        let _ = seg.file.sync_data();
                        seg.dirty = false;
                        synced = Instant::now();
                    }
                    let next = dir.join(segment_name(id, seq));
                    match fs::OpenOptions::new().create(true).append(true).open(&next) {
                        Ok(f) => {
                            seg.file = f;
                            seg.path = next;
                            seg.size = 0;
                            // The new name is durable once the directory entry is.
                            if let Ok(d) = fs::File::open(dir) {
                                let _ = d.sync_all();
                            }
                        }
                        Err(e) => tracing::error!(
                            "cannot create journal segment {}: {e}; appending to {} instead.",
                            next.display(),
                            seg.path.display()
                        ),
                    }
                }
            }
        }
        seg.write(&spare, counters);
        if seg.dirty && (closed || synced.elapsed() >= SYNC_PERIOD) {
            if let Err(e) = seg.file.sync_data() {
                tracing::error!("cannot fsync journal segment {}: {e}.", seg.path.display());
            }
            seg.dirty = false;
            synced = Instant::now();
        }
        if closed {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(t: i64) -> Sample {
        Sample::Vector(Vector1X {
            stamp_ns: t,
            machine: "tg1".into(),
            probe: "B8X".into(),
            speed_rpm: 3000.0,
            amplitude_um_pp: 40.0 + t as f64,
            phase_lag_deg: 30.0,
        })
    }

    fn oil(t: i64) -> Sample {
        Sample::Oil(OilState {
            stamp_ns: t,
            machine: "tg1".into(),
            bearing: "B8".into(),
            inlet_temperature_c: 45.0,
            flow_l_min: f64::NAN,
        })
    }

    #[test]
    fn the_crc_is_crc32_iso_hdlc() {
        // The check value of CRC-32/ISO-HDLC (zlib, PNG, gzip).
        assert_eq!(crc32fast::hash(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn journalled_batches_replay_in_order_across_rotations_and_prune_keeps_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        let counters = Arc::new(ShellCounters::default());
        let j = Journal::start(dir.path(), counters.clone()).unwrap();
        let start = j.mark();
        assert!(j.append_samples(&[v(1), oil(2)]));
        let mark = j.rotate();
        assert!(j.append_samples(&[v(3)]));
        assert!(j.append_samples(&[v(4), v(5)]));
        j.finish();
        let g = |c: &std::sync::atomic::AtomicU64| c.load(std::sync::atomic::Ordering::Relaxed);
        assert_eq!(g(&counters.journal_written), 5);
        let mut got = Vec::new();
        let r = replay(dir.path(), start, |b| got.extend(b));
        assert_eq!((r.segments, r.samples, r.newest_ns), (2, 5, Some(5)));
        assert!(r.damaged.is_empty());
        let stamps: Vec<i64> = got.iter().map(Sample::stamp_ns).collect();
        assert_eq!(stamps, [1, 2, 3, 4, 5]);
        assert!(matches!(&got[1], Sample::Oil(o) if o.flow_l_min.is_nan()));
        // After the snapshot with `mark` is durable, only its later segment stays.
        assert_eq!(prune(dir.path(), mark), 1);
        let mut got = Vec::new();
        replay(dir.path(), start, |b| got.extend(b));
        assert_eq!(got.len(), 3);
        // Another run's journal is not replayed.
        let other = JournalMark {
            id: mark.id ^ 1,
            seq: 0,
        };
        assert_eq!(replay(dir.path(), other, |_| panic!()).segments, 0);
    }

    #[test]
    fn a_torn_or_damaged_record_ends_its_segment_and_is_said() {
        let dir = tempfile::tempdir().unwrap();
        let mut body = encode_record(&[v(1)]);
        let second = encode_record(&[v(2)]);
        body.extend_from_slice(&second[..second.len() - 3]);
        let mark = JournalMark { id: 7, seq: 0 };
        fs::write(dir.path().join(segment_name(7, 0)), &body).unwrap();
        let mut got = Vec::new();
        let r = replay(dir.path(), mark, |b| got.extend(b));
        assert_eq!(got.len(), 1);
        assert_eq!(r.damaged.len(), 1);
        assert!(r.damaged[0].contains("record 2") && r.damaged[0].contains("torn"));
        // A flipped bit in a body: refused by its checksum.
        let mut one = encode_record(&[v(1)]);
        let last = one.len() - 1;
        one[last] ^= 0x10;
        assert_eq!(read_record(&mut one.as_slice()), Err(RecordError::Checksum));
        assert_eq!(read_record(&mut [0u8; 0].as_slice()), Ok(None));
        let huge = [0xffu8, 0xff, 0xff, 0xff, 0, 0, 0, 0];
        assert!(matches!(
            read_record(&mut huge.as_slice()),
            Err(RecordError::TooLong(_))
        ));
    }

    #[test]
    fn names_parse_back() {
        assert_eq!(parse_name(&segment_name(0xabc, 12)), Some((0xabc, 12)));
        assert_eq!(parse_name("journal-x-1.log"), None);
        assert_eq!(parse_name("monitor-state.cbor"), None);
    }
}
