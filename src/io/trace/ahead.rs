//! Reading ahead: an open input file read and decoded on a thread of its own, its items
//! handed to the merge in batches, so that the thread that merges several files (and
//! feeds the Monitors of `replay --threads N`) only merges.
//!
//! The thread takes items from the file exactly as the merge would take them from a
//! file read in line (the reorder buffer topped up after every item), so the items,
//! their order and the file's report are the same either way.

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;

use super::source::{FileSource, Item};
use super::{FileReport, REORDER_WINDOW};
use crate::sample::StampNs;

/// Items per batch handed over (one batch waits in the channel, one is being filled,
/// one is being merged: memory per file about three batches beyond the reorder buffer).
const BATCH: usize = 2048;

/// What the reading thread sends.
enum Msg {
    Items(Vec<Item>),
    /// The file is used up: its final report and the bytes read.
    End(FileReport, u64),
}

/// An input being read ahead.
pub(super) struct Ahead {
    rx: mpsc::Receiver<Msg>,
    batch: VecDeque<Item>,
    /// Set once the thread said the file is used up (or stopped without saying so:
    /// `Some(None)`).
    end: Option<Option<(FileReport, u64)>>,
    /// Bytes of the file read so far (for progress).
    bytes: Arc<AtomicU64>,
}

impl Ahead {
    /// Starts reading `src` (opened and filled) on a thread of its own. Err: no thread
    /// could be started; the source comes back to be read in line.
    pub(super) fn start(src: Box<FileSource>) -> Result<Ahead, Box<FileSource>> {
        let (tx, rx) = mpsc::sync_channel::<Msg>(1);
        let (stx, srx) = mpsc::sync_channel::<Box<FileSource>>(1);
        let bytes = Arc::new(AtomicU64::new(src.bytes_read));
        let b = bytes.clone();
        let spawned = std::thread::Builder::new()
            .name("trace-read".into())
            .spawn(move || {
                if let Ok(src) = srx.recv() {
                    read(src, &tx, &b);
                }
            });
        match spawned {
            Ok(_) => {
                // The thread waits for it: the send cannot fail while it runs.
                let _ = stx.send(src);
                Ok(Ahead {
                    rx,
                    batch: VecDeque::new(),
                    end: None,
                    bytes,
                })
            }
            Err(_) => Err(src),
        }
    }

    /// The stamp of the next item (waiting for the thread if needed); None once the
    /// file is used up.
    pub(super) fn head(&mut self) -> Option<StampNs> {
        loop {
            if let Some(it) = self.batch.front() {
                return Some(it.stamp);
            }
            if self.end.is_some() {
                return None;
            }
            match self.rx.recv() {
                Ok(Msg::Items(v)) => self.batch = v.into(),
                Ok(Msg::End(report, bytes)) => self.end = Some(Some((report, bytes))),
                Err(_) => self.end = Some(None),
            }
        }
    }

    /// The next item (after [`Ahead::head`] said there is one).
    pub(super) fn pop(&mut self) -> Option<Item> {
        self.batch.pop_front()
    }

    /// Bytes of the file read so far.
    pub(super) fn bytes_read(&self) -> u64 {
        self.bytes.load(Ordering::Relaxed)
    }

    /// The file's final report and bytes read, once [`Ahead::head`] gave None; None if
    /// the thread stopped without giving them (it panicked).
    pub(super) fn finish(self) -> Option<(FileReport, u64)> {
        self.end.flatten()
    }
}

/// The reading thread: items in merge order, in batches, then the report.
fn read(mut src: Box<FileSource>, tx: &mpsc::SyncSender<Msg>, bytes: &AtomicU64) {
    let mut batch = Vec::with_capacity(BATCH);
    loop {
        if src.pending.len() <= REORDER_WINDOW && !src.done {
            src.fill();
        }
        let Some(it) = src.pop() else { break };
        batch.push(it);
        if batch.len() == BATCH {
            bytes.store(src.bytes_read, Ordering::Relaxed);
            let full = std::mem::replace(&mut batch, Vec::with_capacity(BATCH));
            if tx.send(Msg::Items(full)).is_err() {
                // The reader was dropped: nobody wants the rest.
                return;
            }
        }
    }
    if !batch.is_empty() && tx.send(Msg::Items(batch)).is_err() {
        return;
    }
    bytes.store(src.bytes_read, Ordering::Relaxed);
    let _ = tx.send(Msg::End(src.report, src.bytes_read));
}
