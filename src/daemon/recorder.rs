//! The MCAP recorder: accepted inputs and events written to rotating trace files
//! (`io::trace::TraceWriter`) on a thread of its own. The shell hands items over with
//! `try_send`: a full queue or a failing disk drops items (counted, logged once per
//! episode) and never slows ingestion; after a write error the recorder retries with a
//! fresh file at the next rotation instead of dying.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tokio::sync::mpsc;
use tracing::{error, info, warn};

use super::transport::ShellCounters;
use crate::config::RecorderSettings;
use crate::io::trace::TraceWriter;
use crate::monitor::event::Event;
use crate::sample::Sample;

/// What the recorder writes.
#[derive(Debug)]
pub enum RecordItem {
    /// An accepted input sample.
    Sample(Sample),
    /// An event.
    Event(Arc<Event>),
}

/// Handle the shell keeps; dropping it closes the current file.
pub struct Recorder {
    tx: Option<mpsc::Sender<RecordItem>>,
    thread: Option<std::thread::JoinHandle<()>>,
    counters: Arc<ShellCounters>,
    /// Record inputs.
    pub inputs: bool,
    /// Record events.
    pub events: bool,
}

impl Recorder {
    /// Starts the recorder thread.
    pub fn start(settings: RecorderSettings, counters: Arc<ShellCounters>) -> Self {
        let (tx, rx) = mpsc::channel(settings.queue);
        let inputs = settings.inputs;
        let events = settings.events;
        let c = counters.clone();
        let thread = std::thread::Builder::new()
            .name("spiralwatch-recorder".into())
            .spawn(move || run(settings, rx, c))
            .ok();
        Recorder {
            tx: Some(tx),
            thread,
            counters,
            inputs,
            events,
        }
    }

    /// Queues an item; drops it (counted) if the recorder is behind.
    pub fn record(&self, item: RecordItem) {
        if let Some(tx) = &self.tx
            && tx.try_send(item).is_err()
        {
            ShellCounters::add(&self.counters.recorder_dropped, 1);
        }
    }

    /// Closes the queue and waits for the current file to be finished.
    pub fn finish(mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct Current {
    writer: TraceWriter,
    path: PathBuf,
    opened: Instant,
    writes: u64,
}

fn open(s: &RecorderSettings) -> Result<Current, String> {
    std::fs::create_dir_all(&s.dir)
        .map_err(|e| format!("cannot create recorder directory {}: {e}", s.dir.display()))?;
    let stamp = chrono::Utc::now().format("%Y%m%dT%H%M%S%.3fZ");
    let path = s.dir.join(format!("spiralwatch-{stamp}.mcap"));
    let writer = TraceWriter::create(&path, s.encoding)
        .map_err(|e| format!("cannot create recording {}: {e}", path.display()))?;
    info!(file = %path.display(), "recording");
    Ok(Current {
        writer,
        path,
        opened: Instant::now(),
        writes: 0,
    })
}

fn close(c: Current) {
    let p = c.path.clone();
    if let Err(e) = c.writer.finish() {
        error!(file = %p.display(), "finishing recording failed: {e}");
    }
}

fn run(s: RecorderSettings, mut rx: mpsc::Receiver<RecordItem>, counters: Arc<ShellCounters>) {
    let rotate_after = Duration::from_secs_f64(s.rotate_s);
    let mut cur: Option<Current> = None;
    // After a failure, wait before trying a new file (a full disk stays full for a while).
    let mut retry_at = Instant::now();
    let mut failing = false;
    while let Some(item) = rx.blocking_recv() {
        let due = cur.as_ref().is_some_and(|c| {
            c.opened.elapsed() >= rotate_after
                || (c.writes % 1024 == 0
                    && std::fs::metadata(&c.path).map(|m| m.len()).unwrap_or(0) >= s.rotate_bytes)
        });
        if due && let Some(c) = cur.take() {
            close(c);
        }
        if cur.is_none() && Instant::now() >= retry_at {
            match open(&s) {
                Ok(c) => {
                    if failing {
                        info!("recorder recovered");
                    }
                    failing = false;
                    cur = Some(c);
                }
                Err(e) => {
                    if !failing {
                        error!("{e}; recording suspended, retrying");
                    }
                    failing = true;
                    retry_at = Instant::now() + Duration::from_secs(5);
                }
            }
        }
        let Some(c) = cur.as_mut() else {
            ShellCounters::add(&counters.recorder_dropped, 1);
            continue;
        };
        let r = match &item {
            RecordItem::Sample(x) => c.writer.write(x),
            RecordItem::Event(e) => c.writer.write_event(e),
        };
        c.writes += 1;
        if let Err(e) = r {
            ShellCounters::add(&counters.recorder_dropped, 1);
            warn!(file = %c.path.display(), "recording write failed: {e}; starting a new file later");
            if let Some(c) = cur.take() {
                close(c);
            }
            failing = true;
            retry_at = Instant::now() + Duration::from_secs(5);
        }
    }
    if let Some(c) = cur.take() {
        close(c);
    }
}
