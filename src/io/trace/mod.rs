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
//!
//! - `source`: one file: records, chunks (checked whole), salvage of a cut tail, the
//!   classification of its channels and the decoding of its messages;
//! - `reader`: the merge of several files in sample-time order (`TraceReader`);
//! - `writer`: writing a trace in one encoding (`TraceWriter`).

mod ahead;
mod reader;
mod source;
mod writer;

pub use reader::TraceReader;
pub use writer::TraceWriter;

use std::collections::BTreeMap;
use std::fmt;
use std::path::PathBuf;

use super::payload::DecodeErrorKind;
use crate::sample::StampNs;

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
