//! One MCAP file of a trace, read as a stream: its records and chunks, its channels
//! classified (inputs, skipped with the reason), its messages decoded into samples in a
//! bounded reorder buffer.

use std::collections::{HashMap, VecDeque};
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::io::key::MachineKey;
use crate::io::payload::{self, DecodeErrorKind, Encoding, MessageKind};
use crate::io::schema;
use crate::sample::{Sample, StampNs};

use super::*;

/// How an input channel is decoded.
#[derive(Debug, Clone)]
pub(super) struct InputChannel {
    pub(super) kind: MessageKind,
    pub(super) enc: Encoding,
    /// Machine and probe/bearing named by a Zenoh key, checked against the payload.
    pub(super) key: Option<(String, String)>,
    pub(super) topic: String,
}

#[derive(Debug, Clone)]
pub(super) enum ChannelUse {
    Input(InputChannel),
    /// Index into `FileReport::skipped_channels`.
    Skip(usize),
}

#[derive(Debug, Clone)]
pub(super) struct SchemaInfo {
    pub(super) name: String,
    pub(super) encoding: String,
    pub(super) data: Vec<u8>,
    /// The schema was larger than [`MAX_SCHEMA_BYTES`] (its text was not kept).
    pub(super) too_large: bool,
}

/// One item of the merge, with its sort key.
pub(super) struct Item {
    pub(super) stamp: StampNs,
    pub(super) seq: u64,
    pub(super) item: Result<Sample, Rejected>,
}

/// One MCAP file being read.
pub(super) struct FileSource {
    pub(super) file: File,
    /// Top-level records, chunks emitted whole.
    pub(super) outer: LinearReader,
    /// The decompressed records of one chunk (reused across chunks).
    pub(super) chunk_buf: Vec<u8>,
    /// A copy of the record being read (a chunk, compressed), kept between records.
    pub(super) record_buf: Vec<u8>,
    /// Damage notes not listed (beyond [`MAX_DAMAGE_NOTES`]).
    pub(super) damage_unlisted: u64,
    /// Reused per message: the samples of one payload.
    pub(super) scratch: Vec<Result<Sample, Rejected>>,
    /// File offset of the next top-level record.
    pub(super) offset: u64,
    pub(super) bytes_read: u64,
    pub(super) schemas: HashMap<u16, SchemaInfo>,
    /// Indexed by channel id (ids are u16; a Vec lookup is cheaper than hashing on
    /// the per-message path).
    pub(super) channels: Vec<Option<ChannelUse>>,
    pub(super) pending: VecDeque<Item>,
    /// Items of the chunk being read, committed when the whole chunk is good.
    pub(super) staged: Vec<Item>,
    pub(super) seq: u64,
    pub(super) last_emitted: Option<StampNs>,
    pub(super) done: bool,
    pub(super) report: FileReport,
    pub(super) name: String,
}

/// A chunk record's header and where its records are (MCAP spec "Chunk").
pub(super) struct ChunkHeader<'a> {
    pub(super) uncompressed_size: u64,
    pub(super) uncompressed_crc: u32,
    pub(super) compression: &'a str,
    pub(super) records: &'a [u8],
}

pub(super) fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
}

pub(super) fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
}

/// Parses the body of a chunk record: start and end time (skipped), uncompressed size
/// and CRC, compression, compressed size, records.
pub(super) fn chunk_header(data: &[u8]) -> Result<ChunkHeader<'_>, String> {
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
pub(super) fn inflate(mut r: impl Read, expect: usize, out: &mut Vec<u8>) -> Result<(), String> {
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
pub(super) fn message_header(data: &[u8]) -> Option<(u16, u64, &[u8])> {
    if data.len() < 22 {
        return None;
    }
    let channel = u16::from_le_bytes([data[0], data[1]]);
    let log_time = u64::from_le_bytes(data[6..14].try_into().ok()?);
    Some((channel, log_time, &data[22..]))
}

impl FileSource {
    pub(super) fn open(path: &Path) -> Result<Self, TraceError> {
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
            record_buf: Vec::new(),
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
    pub(super) fn fill(&mut self) {
        while !self.done && self.pending.len() <= REORDER_WINDOW {
            self.step();
        }
    }

    /// Processes one top-level record (or the end of the file).
    pub(super) fn step(&mut self) {
        let event = match self.outer.next_event() {
            None => {
                self.report.complete = true;
                self.done = true;
                // The reader stops at the footer's end magic: whatever follows it (an
                // appended recording, a copy gone wrong) is not read, and is said.
                let end = self.offset + 8;
                if self.report.bytes > end {
                    self.damage(format!(
                        "{} bytes after the MCAP footer (from byte {end}) were ignored",
                        self.report.bytes - end
                    ));
                }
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
                // updated while it is read (chunks are at most MAX_RECORD_BYTES), into
                // a buffer kept from record to record.
                let mut copy = std::mem::take(&mut self.record_buf);
                copy.clear();
                copy.extend_from_slice(data);
                if opcode == op::CHUNK {
                    self.read_chunk(&copy, start);
                } else if let Err(what) = self.on_record(opcode, &copy, false) {
                    self.damage(format!("record at byte {start} skipped: {what}"));
                }
                // Kept for the next record, unless an unusually large one grew it.
                if copy.capacity() <= 8 << 20 {
                    self.record_buf = copy;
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
    pub(super) fn damage(&mut self, note: String) {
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
    pub(super) fn read_chunk(&mut self, data: &[u8], start: u64) {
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

    pub(super) fn read_chunk_records(
        &mut self,
        data: &[u8],
        buf: &mut Vec<u8>,
    ) -> Result<(), String> {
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
    pub(super) fn salvage_tail(&mut self) {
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
    pub(super) fn on_record(
        &mut self,
        opcode: u8,
        data: &[u8],
        staged: bool,
    ) -> Result<(), String> {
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

    pub(super) fn skip(
        &mut self,
        c: &mcap::records::Channel,
        schema: &str,
        reason: String,
    ) -> ChannelUse {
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
    pub(super) fn classify(&mut self, c: &mcap::records::Channel) -> ChannelUse {
        let schema = if c.schema_id == 0 {
            None
        } else {
            self.schemas.get(&c.schema_id).cloned()
        };
        let schema_name = schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
        let topic = c.topic.as_str();
        let is_output = topic == schema::TOPIC_WARNINGS
            || crate::io::key::is_output_any_prefix(topic)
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
                if let Some((kind, m, p)) = MachineKey::parse_input_any_prefix(topic)
                    .and_then(|k| Some((k.leaf.as_input()?, k.machine)))
                    .map(|((kind, id), m)| (kind, m, id))
                {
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

    pub(super) fn on_message(&mut self, ch: u16, log_time: u64, payload: &[u8], staged: bool) {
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
    pub(super) fn push(&mut self, it: Item) {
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

    pub(super) fn pop(&mut self) -> Option<Item> {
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

pub(super) fn source_id(s: &Sample) -> &str {
    match s {
        Sample::Vector(v) => &v.probe,
        Sample::Oil(o) => &o.bearing,
    }
}

pub(super) fn key_matches(s: &Sample, machine: &str, id: &str) -> bool {
    s.machine() == machine && source_id(s) == id
}

pub(super) fn read_full(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}
