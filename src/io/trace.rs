//! MCAP traces (INTERFACES.md "Traces"): reading one or several files merged in sample
//! time order, tolerating what foreign and damaged files contain, and writing both the
//! ROS 2 (CDR) and the JSON form.
//!
//! Reading is streamed (bounded memory whatever the file size) with the `mcap` crate's
//! sans-IO reader. Chunks are taken whole and checked (CRC, decompression) before any of
//! their messages is used, so a damaged chunk is skipped as a unit and reading goes on
//! with the next one. A file that ends inside a chunk (a recorder killed mid-write) is
//! salvaged: the complete messages of the unfinished chunk are still read. Everything
//! skipped is counted in a [`SkipReport`].

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::fmt;
use std::fs::File;
use std::io::{BufWriter, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::payload::{self, DecodeErrorKind, Encoding, MessageKind};
use super::schema;
use super::warning;
use crate::monitor::event::Event;
use crate::sample::{Sample, StampNs};

/// Samples held back per file to put slightly out-of-order stamps (jitter, several
/// channels, several chunks) back in order. Beyond it a late sample is passed on late
/// (the Monitor counts it) and [`FileReport::late`] counts it here.
pub const REORDER_WINDOW: usize = 4096;

/// Largest single MCAP record accepted, bytes (a chunk counts with its compressed
/// size): bounds memory against a corrupted length. A longer record stops the reading
/// of its file (reported in [`FileReport::damage`]).
pub const MAX_RECORD_BYTES: usize = 64 << 20;

/// Largest uncompressed chunk decompressed, bytes. A chunk that says it is larger is
/// reported and skipped without decompressing it; a chunk that expands beyond what it
/// says is cut off at its stated size and skipped (a zstd bomb costs at most this much
/// memory). Recorders write chunks of a few MiB (ours 1 MiB, rosbag2 and the MCAP CLI
/// 4 MiB by default).
pub const MAX_CHUNK_BYTES: usize = 64 << 20;

/// Largest schema kept, bytes (ROS 2 message definitions are a few KiB); a larger one
/// makes its channels skipped.
pub const MAX_SCHEMA_BYTES: usize = 1 << 20;

/// Damage notes kept per file; beyond them one last note says how many more were found.
pub const MAX_DAMAGE_NOTES: usize = 100;

/// A trace could not be opened, read at all, or written.
#[derive(Debug, thiserror::Error)]
#[error("trace {} {what}", path.display())]
pub struct TraceError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong (completes "trace `<path>` ...").
    pub what: String,
    /// True when the user's input is at fault (missing or non-MCAP file), false for IO
    /// failures while writing (CLI exit status 2 vs 1).
    pub bad_input: bool,
}

/// A message of an input channel that did not give a valid sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejected {
    /// The sample's stamp if readable, else the message's log time, ns.
    pub stamp_ns: StampNs,
    /// Machine id, if readable.
    pub machine: Option<String>,
    /// Probe or bearing id, if readable.
    pub source_id: Option<String>,
    /// Category, for counters.
    pub kind: DecodeErrorKind,
    /// The reason without the file context ("Vector1X of tg1/B8X field ... is ...").
    pub reason: String,
    /// Where: file and topic.
    pub location: String,
}

impl fmt::Display for Rejected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.location, self.reason)
    }
}

/// A channel whose messages were not used, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SkippedChannel {
    /// Topic (ROS 2 topic or Zenoh key).
    pub topic: String,
    /// Message encoding of the channel.
    pub message_encoding: String,
    /// Schema name, empty when none.
    pub schema: String,
    /// Why it was skipped.
    pub reason: String,
    /// Messages seen on it.
    pub messages: u64,
}

/// What happened to one file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FileReport {
    /// The file.
    pub path: PathBuf,
    /// File size, bytes.
    pub bytes: u64,
    /// Messages on input channels.
    pub messages: u64,
    /// Valid samples produced (a JSON batch gives several per message).
    pub samples: u64,
    /// Rejected samples or messages, by category.
    pub rejected: BTreeMap<&'static str, u64>,
    /// Channels not used.
    pub skipped_channels: Vec<SkippedChannel>,
    /// Messages on channel ids that no channel record defines.
    pub undefined_channel_messages: u64,
    /// Damage found: skipped chunks or records, truncation, where reading stopped.
    pub damage: Vec<String>,
    /// Chunks skipped because they were damaged.
    pub chunks_skipped: u64,
    /// Messages recovered from an incomplete chunk at the end of a truncated file.
    pub salvaged_messages: u64,
    /// Whether the file was read to its end magic.
    pub complete: bool,
    /// Samples that came later than [`REORDER_WINDOW`] could put back in order.
    pub late: u64,
}

impl FileReport {
    /// Total rejected.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.values().sum()
    }
}

/// What was read and what was skipped, per file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SkipReport {
    /// One per file, in the order given.
    pub files: Vec<FileReport>,
}

impl SkipReport {
    /// Valid samples over all files.
    pub fn samples(&self) -> u64 {
        self.files.iter().map(|f| f.samples).sum()
    }
    /// Rejected items over all files.
    pub fn rejected(&self) -> u64 {
        self.files.iter().map(|f| f.rejected_total()).sum()
    }
    /// True when nothing was skipped, rejected or damaged.
    pub fn is_clean(&self) -> bool {
        self.files.iter().all(|f| {
            f.complete
                && f.rejected.is_empty()
                && f.skipped_channels.is_empty()
                && f.undefined_channel_messages == 0
                && f.damage.is_empty()
        })
    }
}

impl fmt::Display for SkipReport {
    /// One sentence per file: what was used and everything that was not.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, r) in self.files.iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(
                f,
                "{}: {} samples from {} messages",
                r.path.display(),
                r.samples,
                r.messages
            )?;
            if !r.rejected.is_empty() {
                let by: Vec<String> = r.rejected.iter().map(|(k, n)| format!("{n} {k}")).collect();
                write!(f, ", {} rejected ({})", r.rejected_total(), by.join(", "))?;
            }
            for c in &r.skipped_channels {
                write!(
                    f,
                    ", {} messages on {} skipped ({})",
                    c.messages, c.topic, c.reason
                )?;
            }
            if r.undefined_channel_messages > 0 {
                write!(
                    f,
                    ", {} messages on undefined channels skipped",
                    r.undefined_channel_messages
                )?;
            }
            for d in &r.damage {
                write!(f, "; {d}")?;
            }
            if r.late > 0 {
                write!(
                    f,
                    "; {} samples out of time order beyond the reorder window",
                    r.late
                )?;
            }
            f.write_str(".")?;
        }
        Ok(())
    }
}

/// How an input channel is decoded.
#[derive(Debug, Clone)]
struct InputChannel {
    kind: MessageKind,
    enc: Encoding,
    /// Machine and probe/bearing named by a Zenoh key, checked against the payload.
    key: Option<(String, String)>,
    topic: String,
}

#[derive(Debug, Clone)]
enum ChannelUse {
    Input(InputChannel),
    /// Index into `FileReport::skipped_channels`.
    Skip(usize),
}

#[derive(Debug, Clone)]
struct SchemaInfo {
    name: String,
    encoding: String,
    data: Vec<u8>,
    /// The schema was larger than [`MAX_SCHEMA_BYTES`] (its text was not kept).
    too_large: bool,
}

/// One item of the merge, with its sort key.
struct Item {
    stamp: StampNs,
    seq: u64,
    item: Result<Sample, Rejected>,
}

/// One MCAP file being read.
struct FileSource {
    file: File,
    /// Top-level records, chunks emitted whole.
    outer: LinearReader,
    /// The decompressed records of one chunk (reused across chunks).
    chunk_buf: Vec<u8>,
    /// Damage notes not listed (beyond [`MAX_DAMAGE_NOTES`]).
    damage_unlisted: u64,
    /// Reused per message: the samples of one payload.
    scratch: Vec<Result<Sample, Rejected>>,
    /// File offset of the next top-level record.
    offset: u64,
    bytes_read: u64,
    schemas: HashMap<u16, SchemaInfo>,
    /// Indexed by channel id (ids are u16; a Vec lookup is cheaper than hashing on
    /// the per-message path).
    channels: Vec<Option<ChannelUse>>,
    pending: VecDeque<Item>,
    /// Items of the chunk being read, committed when the whole chunk is good.
    staged: Vec<Item>,
    seq: u64,
    last_emitted: Option<StampNs>,
    done: bool,
    report: FileReport,
    name: String,
}

/// A chunk record's header and where its records are (MCAP spec "Chunk").
struct ChunkHeader<'a> {
    uncompressed_size: u64,
    uncompressed_crc: u32,
    compression: &'a str,
    records: &'a [u8],
}

fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// Parses the body of a chunk record: start and end time (skipped), uncompressed size
/// and CRC, compression, compressed size, records.
fn chunk_header(data: &[u8]) -> Result<ChunkHeader<'_>, String> {
    let short = || "the chunk header is cut short".to_string();
    let uncompressed_size = le_u64(data, 16).ok_or_else(short)?;
    let uncompressed_crc = le_u32(data, 24).ok_or_else(short)?;
    let clen = le_u32(data, 28).ok_or_else(short)? as usize;
    let cstart = 32usize;
    let cend = cstart
        .checked_add(clen)
        .filter(|&e| e <= data.len())
        .ok_or_else(short)?;
    let compression = std::str::from_utf8(&data[cstart..cend])
        .map_err(|_| "the chunk's compression name is not UTF-8".to_string())?;
    let csize = le_u64(data, cend).ok_or_else(short)?;
    let rstart = cend + 8;
    let rend = usize::try_from(csize)
        .ok()
        .and_then(|n| rstart.checked_add(n))
        .filter(|&e| e <= data.len())
        .ok_or_else(|| {
            format!("the chunk says it holds {csize} compressed bytes, more than its record has")
        })?;
    Ok(ChunkHeader {
        uncompressed_size,
        uncompressed_crc,
        compression,
        records: &data[rstart..rend],
    })
}

/// Decompresses `input` into `out` (cleared first), streaming, never past `expect`
/// bytes: memory follows what the data really expands to, not what the header claims,
/// and a chunk expanding beyond its stated size is cut off there and refused.
fn inflate(mut r: impl Read, expect: usize, out: &mut Vec<u8>) -> Result<(), String> {
    out.clear();
    let got = (&mut r)
        .take(expect as u64 + 1)
        .read_to_end(out)
        .map_err(|e| format!("it does not decompress: {e}"))?;
    match got.cmp(&expect) {
        std::cmp::Ordering::Equal => Ok(()),
        std::cmp::Ordering::Less => Err(format!(
            "it decompresses to {got} bytes, not the {expect} its header states"
        )),
        std::cmp::Ordering::Greater => Err(format!(
            "it decompresses to more than the {expect} bytes its header states"
        )),
    }
}

/// Parses the fixed 22-byte message header: channel id, sequence, log time, publish time.
fn message_header(data: &[u8]) -> Option<(u16, u64, &[u8])> {
    if data.len() < 22 {
        return None;
    }
    let channel = u16::from_le_bytes([data[0], data[1]]);
    let log_time = u64::from_le_bytes(data[6..14].try_into().ok()?);
    Some((channel, log_time, &data[22..]))
}

impl FileSource {
    fn open(path: &Path) -> Result<Self, TraceError> {
        let err = |what: String| TraceError {
            path: path.to_path_buf(),
            what,
            bad_input: true,
        };
        // Checked before opening: opening a FIFO would wait for a writer, and reading
        // a directory or a device is not reading a trace.
        let meta = std::fs::metadata(path).map_err(|e| err(format!("cannot be opened: {e}")))?;
        if !meta.is_file() {
            let what = if meta.is_dir() {
                "a directory"
            } else {
                use std::os::unix::fs::FileTypeExt;
                let t = meta.file_type();
                if t.is_fifo() {
                    "a FIFO"
                } else if t.is_socket() {
                    "a socket"
                } else if t.is_block_device() || t.is_char_device() {
                    "a device"
                } else {
                    "not a regular file"
                }
            };
            return Err(err(format!(
                "is {what}: a trace must be a regular MCAP file"
            )));
        }
        let mut file = File::open(path).map_err(|e| err(format!("cannot be opened: {e}")))?;
        let bytes = file
            .metadata()
            .map_err(|e| err(format!("cannot be read: {e}")))?
            .len();
        let mut magic = [0u8; 8];
        let n =
            read_full(&mut file, &mut magic).map_err(|e| err(format!("cannot be read: {e}")))?;
        if n < 8 || magic != mcap::MAGIC {
            return Err(err(
                "is not an MCAP file (it does not start with the MCAP magic bytes)".into(),
            ));
        }
        file.seek(SeekFrom::Start(0))
            .map_err(|e| err(format!("cannot be read: {e}")))?;
        Ok(FileSource {
            file,
            outer: LinearReader::new_with_options(
                LinearReaderOptions::default()
                    .with_emit_chunks(true)
                    .with_record_length_limit(MAX_RECORD_BYTES),
            ),
            chunk_buf: Vec::new(),
            damage_unlisted: 0,
            scratch: Vec::new(),
            offset: 8,
            bytes_read: 0,
            schemas: HashMap::new(),
            channels: Vec::new(),
            pending: VecDeque::new(),
            staged: Vec::new(),
            seq: 0,
            last_emitted: None,
            done: false,
            report: FileReport {
                path: path.to_path_buf(),
                bytes,
                ..Default::default()
            },
            name: path.display().to_string(),
        })
    }

    /// Reads until the reorder buffer is full or the file is done.
    fn fill(&mut self) {
        while !self.done && self.pending.len() <= REORDER_WINDOW {
            self.step();
        }
    }

    /// Processes one top-level record (or the end of the file).
    fn step(&mut self) {
        let event = match self.outer.next_event() {
            None => {
                self.report.complete = true;
                self.done = true;
                return;
            }
            Some(e) => e,
        };
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let want = need.max(256 * 1024);
                let buf = self.outer.insert(want);
                match self.file.read(buf) {
                    Ok(n) => {
                        self.bytes_read += n as u64;
                        self.outer.notify_read(n);
                    }
                    Err(e) => {
                        self.outer.notify_read(0);
                        self.damage(format!("reading stopped at byte {}: {e}", self.bytes_read));
                        self.done = true;
                    }
                }
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                let len = data.len() as u64;
                let start = self.offset;
                self.offset += 9 + len;
                // The record borrows the reader's buffer: copied out so self can be
                // updated while it is read (chunks are at most MAX_RECORD_BYTES).
                let data = data.to_vec();
                if opcode == op::CHUNK {
                    self.read_chunk(&data, start);
                } else if let Err(what) = self.on_record(opcode, &data, false) {
                    self.damage(format!("record at byte {start} skipped: {what}"));
                }
            }
            Err(mcap::McapError::UnexpectedEof) => {
                self.done = true;
                self.salvage_tail();
            }
            Err(e) => {
                self.done = true;
                self.damage(format!(
                    "reading stopped at byte {} of {}: {e}",
                    self.offset, self.report.bytes
                ));
            }
        }
    }

    /// Notes damage in the report (at most [`MAX_DAMAGE_NOTES`] notes per file).
    fn damage(&mut self, note: String) {
        let d = &mut self.report.damage;
        if d.len() + 1 < MAX_DAMAGE_NOTES {
            d.push(note);
            return;
        }
        self.damage_unlisted += 1;
        let summary = format!("{} more damage notes not listed", self.damage_unlisted);
        if d.len() + 1 == MAX_DAMAGE_NOTES {
            d.push(summary);
        } else if let Some(last) = d.last_mut() {
            *last = summary;
        }
    }

    /// One chunk record (its body `data`, at file offset `start`): decompressed under
    /// [`MAX_CHUNK_BYTES`], checked (size, CRC), then its records; a chunk that fails
    /// any check is skipped whole.
    fn read_chunk(&mut self, data: &[u8], start: u64) {
        self.staged.clear();
        let mut buf = std::mem::take(&mut self.chunk_buf);
        let failure = self.read_chunk_records(data, &mut buf).err();
        // Keep the buffer for the next chunk, unless an unusually large chunk grew it.
        if buf.capacity() <= 8 << 20 {
            self.chunk_buf = buf;
        }
        match failure {
            None => {
                let staged = std::mem::take(&mut self.staged);
                for it in staged {
                    self.push(it);
                }
            }
            Some(what) => {
                // The whole chunk goes (its messages may be garbage even where they
                // parse).
                self.report.chunks_skipped += 1;
                let lost = self.staged.len();
                self.staged.clear();
                self.damage(format!(
                    "damaged chunk at byte {start} skipped ({what}){}",
                    if lost > 0 {
                        format!(", {lost} of its samples discarded")
                    } else {
                        String::new()
                    }
                ));
            }
        }
    }

    fn read_chunk_records(&mut self, data: &[u8], buf: &mut Vec<u8>) -> Result<(), String> {
        let h = chunk_header(data)?;
        let size = h.uncompressed_size;
        if size > MAX_CHUNK_BYTES as u64 {
            return Err(format!(
                "its uncompressed size of {size} bytes is over the limit of {MAX_CHUNK_BYTES} bytes"
            ));
        }
        let size = size as usize;
        let records: &[u8] = match h.compression {
            "" => {
                if h.records.len() != size {
                    return Err(format!(
                        "it holds {} bytes, not the {size} its header states",
                        h.records.len()
                    ));
                }
                h.records
            }
            "zstd" => {
                let d = zstd::stream::read::Decoder::with_buffer(h.records)
                    .map_err(|e| format!("it does not decompress: {e}"))?;
                inflate(d, size, buf)?;
                buf
            }
            "lz4" => {
                let d = lz4::Decoder::new(h.records)
                    .map_err(|e| format!("it does not decompress: {e}"))?;
                inflate(d, size, buf)?;
                buf
            }
            other => return Err(format!("compression {other:?} is not supported")),
        };
        if h.uncompressed_crc != 0 {
            let crc = crc32fast::hash(records);
            if crc != h.uncompressed_crc {
                return Err(format!(
                    "CRC mismatch: the chunk says {:#010x}, its records give {crc:#010x}",
                    h.uncompressed_crc
                ));
            }
        }
        let mut at = 0usize;
        while at < records.len() {
            let opcode = records[at];
            let len =
                le_u64(records, at + 1).ok_or("a record header inside the chunk is cut short")?;
            let body = at + 9;
            let end = usize::try_from(len)
                .ok()
                .and_then(|n| body.checked_add(n))
                .filter(|&e| e <= records.len())
                .ok_or("a record inside the chunk runs past its end")?;
            self.on_record(opcode, &records[body..end], true)?;
            at = end;
        }
        Ok(())
    }

    /// The file ended inside a record: read what is complete in it.
    fn salvage_tail(&mut self) {
        let start = self.offset;
        let total = self.report.bytes;
        let mut tail = Vec::new();
        let read = self.file.seek(SeekFrom::Start(start)).and_then(|_| {
            (&mut self.file)
                .take(MAX_RECORD_BYTES as u64)
                .read_to_end(&mut tail)
        });
        if let Err(e) = read {
            self.report.damage.push(format!(
                "file is truncated at byte {total}; its tail could not be read: {e}"
            ));
            return;
        }
        if tail.is_empty() {
            self.report.damage.push(format!(
                "file is truncated at byte {total} (no footer: the writer did not finish)"
            ));
            return;
        }
        // Streamed, unvalidated: the CRC of an unfinished chunk cannot be checked.
        let mut r = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_record_length_limit(MAX_RECORD_BYTES),
        );
        r.insert(tail.len()).copy_from_slice(&tail);
        r.notify_read(tail.len());
        // No end-of-file notice: the reader would refuse buffered data. It stops by
        // asking for bytes that do not exist, or by an error at the cut.
        let mut salvaged = 0u64;
        let mut records = Vec::new();
        while let Some(Ok(LinearReadEvent::Record { data, opcode })) = r.next_event() {
            records.push((opcode, data.to_vec()));
        }
        for (opcode, data) in records {
            if opcode == op::MESSAGE {
                if let Some((ch, log_time, payload)) = message_header(&data) {
                    self.on_message(ch, log_time, payload, false);
                    salvaged += 1;
                }
            } else {
                let _ = self.on_record(opcode, &data, false);
            }
        }
        self.report.salvaged_messages += salvaged;
        self.report.damage.push(format!(
            "file is truncated at byte {total} inside a record starting at byte {start}; {salvaged} messages recovered from it"
        ));
    }

    /// A schema, channel or message record (others are not needed for replay).
    fn on_record(&mut self, opcode: u8, data: &[u8], staged: bool) -> Result<(), String> {
        match opcode {
            op::MESSAGE => {
                let (ch, log_time, payload) =
                    message_header(data).ok_or("a message record is shorter than its header")?;
                self.on_message(ch, log_time, payload, staged);
            }
            op::SCHEMA => {
                if let mcap::records::Record::Schema { header, data } =
                    mcap::parse_record(opcode, data)
                        .map_err(|e| format!("bad schema record: {e}"))?
                {
                    // An oversized schema is kept without its text (its channels are
                    // then skipped): memory stays bounded per schema id.
                    let (data, too_large) = if data.len() > MAX_SCHEMA_BYTES {
                        (Vec::new(), true)
                    } else {
                        (data.into_owned(), false)
                    };
                    self.schemas.entry(header.id).or_insert(SchemaInfo {
                        name: header.name,
                        encoding: header.encoding,
                        data,
                        too_large,
                    });
                }
            }
            op::CHANNEL => {
                if let mcap::records::Record::Channel(c) = mcap::parse_record(opcode, data)
                    .map_err(|e| format!("bad channel record: {e}"))?
                {
                    let i = usize::from(c.id);
                    if self.channels.get(i).is_none_or(|u| u.is_none()) {
                        let u = self.classify(&c);
                        if self.channels.len() <= i {
                            self.channels.resize(i + 1, None);
                        }
                        self.channels[i] = Some(u);
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn skip(&mut self, c: &mcap::records::Channel, schema: &str, reason: String) -> ChannelUse {
        self.report.skipped_channels.push(SkippedChannel {
            topic: c.topic.clone(),
            message_encoding: c.message_encoding.clone(),
            schema: schema.to_string(),
            reason,
            messages: 0,
        });
        ChannelUse::Skip(self.report.skipped_channels.len() - 1)
    }

    /// Decides what a channel is: an input we decode, or skipped with a reason.
    fn classify(&mut self, c: &mcap::records::Channel) -> ChannelUse {
        let schema = if c.schema_id == 0 {
            None
        } else {
            self.schemas.get(&c.schema_id).cloned()
        };
        let schema_name = schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
        let topic = c.topic.as_str();
        let is_output = topic == schema::TOPIC_WARNINGS
            || topic.ends_with("/warning")
            || topic.ends_with("/status")
            || schema_name.ends_with("SpiralWarning");
        if is_output {
            return self.skip(c, &schema_name, "monitor output, not an input".into());
        }
        let input = |kind, enc, key: Option<(&str, &str)>| {
            ChannelUse::Input(InputChannel {
                kind,
                enc,
                key: key.map(|(m, p)| (m.to_string(), p.to_string())),
                topic: topic.to_string(),
            })
        };
        match c.message_encoding.as_str() {
            "cdr" => {
                let kind = match &schema {
                    Some(s) => schema::kind_of_type(&s.name),
                    None => match topic {
                        schema::TOPIC_VECTOR1X => Some(MessageKind::Vector1X),
                        schema::TOPIC_OIL_STATE => Some(MessageKind::OilState),
                        _ => None,
                    },
                };
                let Some(kind) = kind else {
                    let reason = if schema_name.is_empty() {
                        "CDR channel without a schema on an unknown topic".to_string()
                    } else {
                        format!("type {schema_name} is not a spiralwatch input")
                    };
                    return self.skip(c, &schema_name, reason);
                };
                if let Some(s) = &schema {
                    if s.too_large {
                        return self.skip(
                            c,
                            &schema_name,
                            format!("its schema is larger than {MAX_SCHEMA_BYTES} bytes"),
                        );
                    }
                    if s.encoding == "ros2msg" {
                        let text = String::from_utf8_lossy(&s.data);
                        if let Err(why) = schema::check_ros2msg(kind, &text) {
                            return self.skip(c, &schema_name, why.to_string());
                        }
                    } else if s.encoding != "ros2idl" {
                        return self.skip(
                            c,
                            &schema_name,
                            format!("schema encoding {} is not ros2msg or ros2idl", s.encoding),
                        );
                    }
                }
                input(kind, Encoding::Cdr, None)
            }
            "json" => {
                if let Some((kind, m, p)) = schema::parse_key(topic) {
                    return input(kind, Encoding::Json, Some((m, p)));
                }
                let kind = match topic {
                    schema::TOPIC_VECTOR1X => Some(MessageKind::Vector1X),
                    schema::TOPIC_OIL_STATE => Some(MessageKind::OilState),
                    _ => schema::kind_of_type(&schema_name),
                };
                match kind {
                    Some(k) => input(k, Encoding::Json, None),
                    None => self.skip(
                        c,
                        &schema_name,
                        "JSON channel whose key is neither <prefix>/<machine>/vector1x/<probe> nor <prefix>/<machine>/oil/<bearing>".into(),
                    ),
                }
            }
            other => self.skip(
                c,
                &schema_name,
                format!("message encoding {other:?} is not read (only cdr and json)"),
            ),
        }
    }

    fn on_message(&mut self, ch: u16, log_time: u64, payload: &[u8], staged: bool) {
        let input = match self.channels.get(usize::from(ch)).and_then(Option::as_ref) {
            None => {
                self.report.undefined_channel_messages += 1;
                return;
            }
            Some(ChannelUse::Skip(i)) => {
                self.report.skipped_channels[*i].messages += 1;
                return;
            }
            Some(ChannelUse::Input(c)) => c,
        };
        self.report.messages += 1;
        let log_stamp = i64::try_from(log_time).unwrap_or(i64::MAX);
        let mut produced = std::mem::take(&mut self.scratch);
        let name = &self.name;
        payload::decode_each(input.kind, input.enc, payload, |r| {
            let r = match r {
                Ok(s) => match &input.key {
                    Some((m, p)) if !key_matches(&s, m, p) => Err(Rejected {
                        stamp_ns: s.stamp_ns(),
                        machine: Some(s.machine().to_string()),
                        source_id: None,
                        kind: DecodeErrorKind::KeyMismatch,
                        reason: format!(
                            "{} names {}/{} but its key names {m}/{p}",
                            input.kind.name(),
                            s.machine(),
                            source_id(&s)
                        ),
                        location: format!("{name} {}", input.topic),
                    }),
                    _ => Ok(s),
                },
                Err(e) => Err(Rejected {
                    stamp_ns: e.stamp_ns.unwrap_or(log_stamp),
                    machine: e
                        .machine
                        .clone()
                        .or_else(|| input.key.as_ref().map(|k| k.0.clone())),
                    source_id: e
                        .source_id
                        .clone()
                        .or_else(|| input.key.as_ref().map(|k| k.1.clone())),
                    kind: e.kind,
                    reason: e.to_string(),
                    location: format!("{name} {}", input.topic),
                }),
            };
            produced.push(r);
        });
        for r in produced.drain(..) {
            let stamp = match &r {
                Ok(s) => s.stamp_ns(),
                Err(rej) => rej.stamp_ns,
            };
            self.seq += 1;
            let it = Item {
                stamp,
                seq: self.seq,
                item: r,
            };
            if staged {
                self.staged.push(it);
            } else {
                self.push(it);
            }
        }
        self.scratch = produced;
    }

    /// Into the reorder buffer, kept sorted by (stamp, seq).
    fn push(&mut self, it: Item) {
        match &it.item {
            Ok(_) => self.report.samples += 1,
            Err(r) => *self.report.rejected.entry(r.kind.as_str()).or_insert(0) += 1,
        }
        if self.pending.back().is_none_or(|b| b.stamp <= it.stamp) {
            self.pending.push_back(it);
        } else {
            let i = self.pending.partition_point(|x| x.stamp <= it.stamp);
            self.pending.insert(i, it);
        }
    }

    fn pop(&mut self) -> Option<Item> {
        let it = self.pending.pop_front()?;
        if it.item.is_ok() {
            if self.last_emitted.is_some_and(|l| it.stamp < l) {
                self.report.late += 1;
            }
            self.last_emitted = Some(self.last_emitted.map_or(it.stamp, |l| l.max(it.stamp)));
        }
        Some(it)
    }
}

fn source_id(s: &Sample) -> &str {
    match s {
        Sample::Vector(v) => &v.probe,
        Sample::Oil(o) => &o.bearing,
    }
}

fn key_matches(s: &Sample, machine: &str, id: &str) -> bool {
    s.machine() == machine && source_id(s) == id
}

fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// One input file of a [`TraceReader`]: waiting to be read (its first stamp known),
/// being read, or finished (its report kept).
struct Input {
    path: PathBuf,
    /// The file's first stamp in the merge (the head of its reorder buffer after the
    /// first fill); None: no item at all.
    first: Option<StampNs>,
    /// The open reader while the merge takes items from the file.
    src: Option<Box<FileSource>>,
    /// The report: initial (path, size) while waiting, final once finished.
    report: FileReport,
    /// Bytes read from the file (final once finished).
    bytes_read: u64,
    finished: bool,
}

/// One or several MCAP traces, read as one stream of samples in time order of the
/// samples' own stamps (ties: file order, then order in the file).
///
/// Files are opened lazily: [`TraceReader::open`] reads the beginning of each (to check
/// it and learn its first stamp) and closes it again; a file is reopened when the merge
/// reaches its first stamp and closed when it is used up. Memory follows the number of
/// files that overlap in time (one or two for consecutive recordings), not the number of
/// files given.
pub struct TraceReader {
    inputs: Vec<Input>,
    /// Indices of the inputs being read.
    open: Vec<usize>,
    /// Indices of the inputs still waiting, by (first stamp, index), next first.
    waiting: VecDeque<usize>,
}

impl TraceReader {
    /// Opens the files; fails only if one cannot be opened, is not a regular file, or is
    /// not MCAP at all.
    pub fn open(paths: &[PathBuf]) -> Result<Self, TraceError> {
        if paths.is_empty() {
            return Err(TraceError {
                path: PathBuf::new(),
                what: "list is empty: give at least one MCAP file".into(),
                bad_input: true,
            });
        }
        let mut inputs = Vec::with_capacity(paths.len());
        let mut open = Vec::new();
        for (i, p) in paths.iter().enumerate() {
            let mut s = FileSource::open(p)?;
            let initial = s.report.clone();
            s.fill();
            let first = s.pending.front().map(|it| it.stamp);
            let mut input = Input {
                path: p.clone(),
                first,
                src: None,
                report: initial,
                bytes_read: 0,
                finished: false,
            };
            if first.is_none() {
                // Nothing in it: its report is already complete.
                input.report = s.report.clone();
                input.bytes_read = s.bytes_read;
                input.finished = true;
            } else if paths.len() == 1 {
                input.src = Some(Box::new(s));
                open.push(i);
            }
            inputs.push(input);
        }
        let mut waiting: Vec<usize> = (0..inputs.len())
            .filter(|&i| !inputs[i].finished && inputs[i].src.is_none())
            .collect();
        waiting.sort_by_key(|&i| (inputs[i].first, i));
        Ok(TraceReader {
            inputs,
            open,
            waiting: waiting.into(),
        })
    }

    /// Starts reading a waiting input again from its beginning.
    fn reopen(&mut self, i: usize) {
        let inp = &mut self.inputs[i];
        match FileSource::open(&inp.path) {
            Ok(mut s) => {
                s.fill();
                inp.src = Some(Box::new(s));
                self.open.push(i);
            }
            Err(e) => {
                inp.report
                    .damage
                    .push(format!("could not be opened again: {e}"));
                inp.finished = true;
            }
        }
    }

    /// The next item in time order: `Ok(sample)`, or `Err` for a message of an input
    /// channel that gave no valid sample (counted; reading continues). `None` at the end
    /// of all files.
    pub fn next_item(&mut self) -> Option<Result<Sample, Rejected>> {
        loop {
            let mut best: Option<(StampNs, usize)> = None;
            let mut k = 0;
            while k < self.open.len() {
                let i = self.open[k];
                let inp = &mut self.inputs[i];
                let s = inp.src.as_mut().expect("an open input has a reader");
                if s.pending.len() <= REORDER_WINDOW && !s.done {
                    s.fill();
                }
                match s.pending.front() {
                    Some(h) => {
                        if best.is_none_or(|(b, bi)| h.stamp < b || (h.stamp == b && i < bi)) {
                            best = Some((h.stamp, i));
                        }
                        k += 1;
                    }
                    None => {
                        // Used up: keep its report, free its buffers.
                        let s = inp.src.take().expect("an open input has a reader");
                        inp.report = s.report;
                        inp.bytes_read = s.bytes_read;
                        inp.finished = true;
                        self.open.swap_remove(k);
                    }
                }
            }
            // A waiting file whose first item would come before (or, earlier in the
            // list, with) the best open one is opened first.
            if let Some(&j) = self.waiting.front() {
                let first = self.inputs[j].first.unwrap_or(StampNs::MIN);
                if best.is_none_or(|(b, bi)| first < b || (first == b && j < bi)) {
                    self.waiting.pop_front();
                    self.reopen(j);
                    continue;
                }
            }
            let (_, i) = best?;
            let s = self.inputs[i].src.as_mut().expect("the best input is open");
            return s.pop().map(|it| {
                debug_assert!(it.seq > 0);
                it.item
            });
        }
    }

    /// Bytes of the files read so far, for progress.
    pub fn bytes_read(&self) -> u64 {
        self.inputs
            .iter()
            .map(|i| i.src.as_ref().map_or(i.bytes_read, |s| s.bytes_read))
            .sum()
    }

    /// Total size of the files, bytes.
    pub fn total_bytes(&self) -> u64 {
        self.inputs.iter().map(|i| i.report.bytes).sum()
    }

    /// Files being read at the moment (the rest wait or are finished): what memory
    /// follows.
    pub fn files_open(&self) -> usize {
        self.open.len()
    }

    /// What was read and skipped so far (complete once `next_item` returned `None`).
    pub fn report(&self) -> SkipReport {
        SkipReport {
            files: self
                .inputs
                .iter()
                .map(|i| {
                    i.src
                        .as_ref()
                        .map_or_else(|| i.report.clone(), |s| s.report.clone())
                })
                .collect(),
        }
    }
}

impl Iterator for TraceReader {
    type Item = Result<Sample, Rejected>;
    fn next(&mut self) -> Option<Self::Item> {
        self.next_item()
    }
}

/// Writes a trace in one encoding: ROS 2 (`ros2` profile, CDR, `ros2msg` schemas, topics
/// `/spiral/vector1x`, `/spiral/oil_state`, `/spiral/warnings`) or JSON (Zenoh keys,
/// `jsonschema`). Log and publish time of each message are the sample's stamp. The
/// output is a deterministic function of the calls (no wall clock, one thread).
pub struct TraceWriter {
    path: PathBuf,
    enc: Encoding,
    w: mcap::Writer<BufWriter<File>>,
    schemas: HashMap<&'static str, u16>,
    channels: HashMap<String, u16>,
    sequence: u32,
}

/// rosbag2's default QoS, so `ros2 bag play` replays our traces without complaint.
const OFFERED_QOS: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false\n";

impl TraceWriter {
    /// Creates (truncates) the file, with 1 MiB chunks.
    pub fn create(path: &Path, enc: Encoding) -> Result<Self, TraceError> {
        Self::with_chunk_size(path, enc, 1 << 20)
    }

    /// Creates the file with chunks of about `chunk_bytes` uncompressed bytes. Smaller
    /// chunks lose less when a recorder is killed (only the unfinished chunk's CRC
    /// cannot be checked) and are skipped in smaller pieces when damaged.
    pub fn with_chunk_size(
        path: &Path,
        enc: Encoding,
        chunk_bytes: u64,
    ) -> Result<Self, TraceError> {
        let file = File::create(path).map_err(|e| TraceError {
            path: path.to_path_buf(),
            what: format!("cannot be created: {e}"),
            bad_input: true,
        })?;
        let opts = mcap::WriteOptions::new()
            .profile(match enc {
                Encoding::Cdr => "ros2",
                Encoding::Json => "",
            })
            .library(concat!("spiralwatch/", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .chunk_size(Some(chunk_bytes.max(1)));
        let w = opts.create(BufWriter::new(file)).map_err(|e| TraceError {
            path: path.to_path_buf(),
            what: format!("cannot be written: {e}"),
            bad_input: false,
        })?;
        Ok(TraceWriter {
            path: path.to_path_buf(),
            enc,
            w,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: 0,
        })
    }

    fn fail(&self, e: impl fmt::Display) -> TraceError {
        TraceError {
            path: self.path.clone(),
            what: format!("cannot be written: {e}"),
            bad_input: false,
        }
    }

    fn channel(
        &mut self,
        topic: &str,
        schema_name: &'static str,
        schema_encoding: &str,
        schema_text: impl FnOnce() -> String,
    ) -> Result<u16, TraceError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let schema_id = match self.schemas.get(schema_name) {
            _ if schema_name.is_empty() => 0,
            Some(&id) => id,
            None => {
                let id = self
                    .w
                    .add_schema(schema_name, schema_encoding, schema_text().as_bytes())
                    .map_err(|e| self.fail(e))?;
                self.schemas.insert(schema_name, id);
                id
            }
        };
        let mut meta = BTreeMap::new();
        if self.enc == Encoding::Cdr {
            meta.insert("offered_qos_profiles".to_string(), OFFERED_QOS.to_string());
        }
        let id = self
            .w
            .add_channel(schema_id, topic, self.enc.mcap_name(), &meta)
            .map_err(|e| self.fail(e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn log_time(&self, stamp_ns: StampNs) -> Result<u64, TraceError> {
        if stamp_ns < 0 || (self.enc == Encoding::Cdr && !payload::stamp_fits_ros_time(stamp_ns)) {
            return Err(TraceError {
                path: self.path.clone(),
                what: format!(
                    "cannot store stamp {stamp_ns} ns: traces need stamps from 1970 to 2038"
                ),
                bad_input: true,
            });
        }
        Ok(stamp_ns as u64)
    }

    fn put(&mut self, channel_id: u16, log_time: u64, data: &[u8]) -> Result<(), TraceError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.w
            .write_to_known_channel(&header, data)
            .map_err(|e| self.fail(e))
    }

    /// Appends one sample (values are written as given, even invalid ones, so that
    /// dirty-data traces can be made; the reader validates).
    pub fn write(&mut self, s: &Sample) -> Result<(), TraceError> {
        let log_time = self.log_time(s.stamp_ns())?;
        let kind = match s {
            Sample::Vector(_) => MessageKind::Vector1X,
            Sample::Oil(_) => MessageKind::OilState,
        };
        let bytes = payload::encode(s, self.enc);
        let id = self.input_channel(kind, s.machine(), source_id(s))?;
        self.put(id, log_time, &bytes)
    }

    fn input_channel(
        &mut self,
        kind: MessageKind,
        machine: &str,
        id: &str,
    ) -> Result<u16, TraceError> {
        match self.enc {
            Encoding::Cdr => self.channel(
                schema::ros2_topic(kind),
                schema::ros2_type(kind),
                "ros2msg",
                || schema::ros2msg_schema(kind),
            ),
            Encoding::Json => {
                let topic = match kind {
                    MessageKind::Vector1X => {
                        format!("{}/{machine}/vector1x/{id}", schema::DEFAULT_KEY_PREFIX)
                    }
                    MessageKind::OilState => {
                        format!("{}/{machine}/oil/{id}", schema::DEFAULT_KEY_PREFIX)
                    }
                };
                let name = match kind {
                    MessageKind::Vector1X => "spiral_msgs/Vector1X",
                    MessageKind::OilState => "spiral_msgs/OilState",
                };
                self.channel(&topic, name, "jsonschema", || schema::json_schema(kind))
            }
        }
    }

    /// Appends an arbitrary payload on the input channel of `kind` for `machine`/`id`
    /// (tests and dirty-data traces: malformed JSON or CDR as a faulty publisher sends).
    pub fn write_raw(
        &mut self,
        kind: MessageKind,
        machine: &str,
        id: &str,
        log_time_ns: StampNs,
        payload: &[u8],
    ) -> Result<(), TraceError> {
        let log_time = self.log_time(log_time_ns)?;
        let ch = self.input_channel(kind, machine, id)?;
        self.put(ch, log_time, payload)
    }

    /// Appends one monitor event (the daemon's recorder): `/spiral/warnings`
    /// (`spiral_msgs/msg/SpiralWarning`) in CDR traces, `spiral/<machine>/warning` in JSON.
    pub fn write_event(&mut self, e: &Event) -> Result<(), TraceError> {
        let log_time = self.log_time(e.stamp_ns)?;
        let ch = match self.enc {
            Encoding::Cdr => self.channel(
                schema::TOPIC_WARNINGS,
                "spiral_msgs/msg/SpiralWarning",
                "ros2msg",
                schema::warning_schema,
            )?,
            Encoding::Json => {
                let topic = format!("{}/{}/warning", schema::DEFAULT_KEY_PREFIX, e.machine);
                self.channel(&topic, "", "", String::new)?
            }
        };
        let bytes = warning::encode_event(e, self.enc);
        self.put(ch, log_time, &bytes)
    }

    /// Writes the summary and footer and flushes. A trace not finished is still readable
    /// up to its last complete chunk (see the module docs).
    pub fn finish(mut self) -> Result<(), TraceError> {
        self.w.finish().map_err(|e| self.fail(e))?;
        let path = self.path.clone();
        let buf = self.w.into_inner();
        buf.into_inner()
            .map_err(|e| TraceError {
                path: path.clone(),
                what: format!("cannot be written: {}", e.error()),
                bad_input: false,
            })?
            .sync_all()
            .map_err(|e| TraceError {
                path,
                what: format!("cannot be written: {e}"),
                bad_input: false,
            })
    }
}
