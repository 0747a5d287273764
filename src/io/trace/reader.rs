//! The merge of several MCAP files into one stream of samples in time order, files
//! opened lazily.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::path::PathBuf;

use crate::sample::{Sample, StampNs};

use super::ahead::Ahead;
use super::source::FileSource;
use super::{FileReport, REORDER_WINDOW, Rejected, SkipReport, TraceError};

/// One input file of a [`TraceReader`]: waiting to be read (its first stamp known),
/// being read, or finished (its report kept).
pub(super) struct Input {
    pub(super) path: PathBuf,
    /// The file's first stamp in the merge (the head of its reorder buffer after the
    /// first fill); None: no item at all.
    pub(super) first: Option<StampNs>,
    /// The open reader while the merge takes items from the file (read in line).
    pub(super) src: Option<Box<FileSource>>,
    /// The open reader while the merge takes items from the file (read ahead on a
    /// thread of its own).
    pub(super) ahead: Option<Ahead>,
    /// The report: initial (path, size) while waiting, final once finished.
    pub(super) report: FileReport,
    /// Bytes read from the file (final once finished).
    pub(super) bytes_read: u64,
    pub(super) finished: bool,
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
    pub(super) inputs: Vec<Input>,
    /// Indices of the inputs being read.
    pub(super) open: Vec<usize>,
    /// Indices of the inputs still waiting, by (first stamp, index), next first.
    pub(super) waiting: VecDeque<usize>,
    /// Stamp of the last item handed out, ns (for progress: how far in trace time).
    pub(super) last_stamp: Option<StampNs>,
    /// The merge: (head stamp, index) of every open input, earliest first (ties: the
    /// earlier file).
    pub(super) heads: BinaryHeap<Reverse<(StampNs, usize)>>,
    /// Files opened from now on are read ahead, each on a thread of its own.
    pub(super) read_ahead: bool,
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
        let mut heads = BinaryHeap::new();
        for (i, p) in paths.iter().enumerate() {
            let mut s = FileSource::open(p)?;
            let initial = s.report.clone();
            s.fill();
            let first = s.pending.front().map(|it| it.stamp);
            let mut input = Input {
                path: p.clone(),
                first,
                src: None,
                ahead: None,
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
                heads.push(Reverse((first.unwrap_or(StampNs::MIN), i)));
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
            last_stamp: None,
            heads,
            read_ahead: false,
        })
    }

    /// Reads the files opened from now on ahead, each on a thread of its own, so that
    /// the caller's thread only merges (for `replay --threads N`, whose own thread
    /// feeds N Monitors). The items and reports are the same either way; memory per
    /// open file grows by a few thousand items. A single file given alone is opened
    /// at once and stays read in line.
    pub fn set_read_ahead(&mut self, on: bool) {
        self.read_ahead = on;
    }

    /// Starts reading a waiting input again from its beginning.
    pub(super) fn reopen(&mut self, i: usize) {
        let inp = &mut self.inputs[i];
        match FileSource::open(&inp.path) {
            Ok(mut s) => {
                s.fill();
                if let Some(stamp) = s.pending.front().map(|h| h.stamp) {
                    let mut s = Box::new(s);
                    if self.read_ahead {
                        match Ahead::start(s) {
                            Ok(a) => {
                                inp.ahead = Some(a);
                                self.open.push(i);
                                self.refilled(i);
                                return;
                            }
                            Err(back) => s = back,
                        }
                    }
                    self.heads.push(Reverse((stamp, i)));
                    inp.src = Some(s);
                    self.open.push(i);
                } else {
                    // Nothing in it this time (changed since it was first read).
                    inp.report = s.report;
                    inp.bytes_read = s.bytes_read;
                    inp.finished = true;
                }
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
            let best = self.heads.peek().map(|h| h.0);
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
            let (stamp, i) = best?;
            self.heads.pop();
            self.last_stamp = Some(stamp);
            let inp = &mut self.inputs[i];
            let it = match (&mut inp.src, &mut inp.ahead) {
                (Some(s), _) => s.pop(),
                (None, Some(a)) => a.pop(),
                (None, None) => None,
            }
            .expect("an input in the merge has an item");
            debug_assert!(it.seq > 0);
            self.refilled(i);
            return Some(it.item);
        }
    }

    /// After input `i` gave an item: tops up its reorder buffer and puts its new head
    /// into the merge, or, used up, keeps its report and frees its buffers.
    fn refilled(&mut self, i: usize) {
        let inp = &mut self.inputs[i];
        if let Some(a) = inp.ahead.as_mut() {
            match a.head() {
                Some(stamp) => self.heads.push(Reverse((stamp, i))),
                None => {
                    let a = inp.ahead.take().expect("read ahead");
                    match a.finish() {
                        Some((report, bytes)) => {
                            inp.report = report;
                            inp.bytes_read = bytes;
                        }
                        None => inp
                            .report
                            .damage
                            .push("reading stopped: its reading thread failed".into()),
                    }
                    inp.finished = true;
                    self.open.retain(|&k| k != i);
                }
            }
            return;
        }
        let s = inp.src.as_mut().expect("an open input has a reader");
        if s.pending.len() <= REORDER_WINDOW && !s.done {
            s.fill();
        }
        match s.pending.front() {
            Some(h) => self.heads.push(Reverse((h.stamp, i))),
            None => {
                let s = inp.src.take().expect("an open input has a reader");
                inp.report = s.report;
                inp.bytes_read = s.bytes_read;
                inp.finished = true;
                self.open.retain(|&k| k != i);
            }
        }
    }

    /// Bytes of the files read so far, for progress.
    pub fn bytes_read(&self) -> u64 {
        self.inputs
            .iter()
            .map(|i| match (&i.src, &i.ahead) {
                (Some(s), _) => s.bytes_read,
                (None, Some(a)) => a.bytes_read(),
                (None, None) => i.bytes_read,
            })
            .sum()
    }

    /// Stamp of the last item handed out (the trace time reached), ns; None before the
    /// first.
    pub fn last_stamp_ns(&self) -> Option<StampNs> {
        self.last_stamp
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
