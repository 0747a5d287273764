//! The replay engine: the daemon's own Monitor over recorded traces, as fast as they can
//! be read. Events go out as JSON lines, byte-identical across runs of the same input
//! (time is the trace's, nothing depends on the wall clock or hash order); a
//! [`ReplaySummary`] says what happened. `spiralwatch replay` (`cli/replay.rs`) parses
//! its arguments, calls [`replay_with`] and prints; the tests and the benchmark call it
//! directly.
//!
//! [`model_free`] runs the Monitor model-free and accepts every machine it sees
//! (`accept_unconfigured`). [`load_setup`] takes a daemon config (`config/spiralwatch.toml`:
//! its machines, models and policy) or a single machine file (`config/machines/*.toml`,
//! with the rotor model it names); machines with a model are monitored model-based.

use std::collections::{BTreeMap, HashMap};
use std::io::Write;
use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use crate::config::{ConfigFileError, DaemonConfig, Files, load_machine, load_predictors};
use crate::io::trace::{SkipReport, TraceError, TraceReader};
use crate::monitor::Monitor;
use crate::monitor::config::MonitorConfig;
use crate::monitor::event::{Event, Level};
use crate::monitor::predict::Predictor;
use crate::report::{FitCurve, ReportData};
use crate::sample::{Sample, StampNs};

mod shard;

/// What a replay did, for the closing paragraph (and `--json`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReplaySummary {
    /// Trace files read.
    pub traces: usize,
    /// Machines with at least one sample the Monitor accepted, with their highest level
    /// and first warning.
    pub machines: BTreeMap<String, MachineSummary>,
    /// Machine names in the trace none of whose samples the Monitor accepted (not in
    /// `machines`: a flood of made-up names is counted, not listed).
    pub machines_without_accepted: u64,
    /// Valid samples fed to the Monitor.
    pub samples: u64,
    /// Rejected items by reason key: those the trace reader refused and those the
    /// Monitor dropped (every sample that did not reach a fit).
    pub rejected: BTreeMap<String, u64>,
    /// Events written.
    pub events: u64,
    /// Highest level reached on any machine.
    pub highest_level: Option<Level>,
    /// Earliest first warning (level >= warning), trace time, ns.
    pub first_warning_ns: Option<StampNs>,
    /// First and last sample time, ns.
    pub span_ns: Option<(StampNs, StampNs)>,
    /// Wall time of the replay, s (not part of the events; differs between runs).
    pub wall_s: f64,
    /// What the reader skipped, one sentence per file with anything to say.
    pub skipped: Vec<String>,
}

/// One machine of a [`ReplaySummary`].
#[derive(Debug, Clone, Default, Serialize)]
pub struct MachineSummary {
    /// Samples accepted for it.
    pub samples: u64,
    /// Highest level reached.
    pub highest_level: Option<Level>,
    /// First time the level reached warning or alarm, ns.
    pub first_warning_ns: Option<StampNs>,
    /// Events.
    pub events: u64,
}

/// The Monitor's configuration and predictors for a replay.
pub struct Setup {
    /// Monitor configuration.
    pub config: MonitorConfig,
    /// Predictors of the machines with a model.
    pub predictors: HashMap<String, Box<dyn Predictor>>,
}

/// Model-free, every machine accepted (no `--config`).
pub fn model_free() -> Setup {
    Setup {
        config: MonitorConfig {
            accept_unconfigured: true,
            ..MonitorConfig::default()
        },
        predictors: HashMap::new(),
    }
}

/// Why a replay could not start or stopped: one sentence naming the file, field or
/// value at fault; the underlying error is the [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The config (daemon config or machine file) cannot be used.
    #[error("{0}")]
    Config(#[from] ConfigFileError),
    /// The config is not valid TOML.
    #[error("config {origin} is not valid TOML: {message}")]
    ConfigSyntax {
        /// The file.
        origin: String,
        /// The TOML error, on one line.
        message: String,
        /// The TOML error (boxed: it is large).
        source: Box<toml::de::Error>,
    },
    /// A trace cannot be opened or read.
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// The events cannot be written.
    #[error("events cannot be written: {0}")]
    Write(#[source] std::io::Error),
    /// An event cannot be serialised.
    #[error("event cannot be serialised: {0}")]
    Serialise(#[source] serde_json::Error),
    /// The reading thread panicked.
    #[error("the trace reader thread panicked")]
    ReaderPanicked,
    /// A Monitor thread of `--threads N` panicked.
    #[error("a Monitor thread of the replay panicked")]
    ShardPanicked,
}

impl ReplayError {
    /// True when the user's input (config or trace) is at fault, false for failures
    /// while writing (the command's exit status 2 vs 1).
    pub fn is_bad_input(&self) -> bool {
        match self {
            ReplayError::Config(_) | ReplayError::ConfigSyntax { .. } => true,
            ReplayError::Trace(t) => t.bad_input,
            _ => false,
        }
    }
}

/// Loads a config for a replay: a machine file (it has a top-level `machine`) or a
/// daemon config.
pub fn load_setup(path: &Path) -> Result<Setup, ReplayError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
        what: "config",
        path: path.display().to_string(),
        source,
    })?;
    let origin = path.display().to_string();
    let table: toml::Table =
        toml::from_str(&text).map_err(|source: toml::de::Error| ReplayError::ConfigSyntax {
            origin,
            message: source.to_string().trim().replace('\n', " "),
            source: Box::new(source),
        })?;
    if table.contains_key("machine") {
        let m = load_machine(Files::Disk, path)?;
        let mut predictors: HashMap<String, Box<dyn Predictor>> = HashMap::new();
        if let Some(p) = m.predictor {
            predictors.insert(m.config.machine.clone(), Box::new(p));
        }
        let config = MonitorConfig::new(vec![m.config]).map_err(ConfigFileError::from)?;
        Ok(Setup { config, predictors })
    } else {
        let cfg = DaemonConfig::load(path, &Default::default())?;
        let predictors = load_predictors(&cfg)?;
        Ok(Setup {
            config: cfg.monitor,
            predictors,
        })
    }
}

/// How a replay uses the machine's cores.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Threads {
    /// Reading and decoding on a thread of their own, the Monitor on the caller's
    /// (the default: the two halves cost about the same).
    #[default]
    Two,
    /// Everything on the caller's thread (one core).
    One,
    /// The machines spread over this many Monitors, each on a thread of its own, the
    /// merge on the caller's thread and several files each read on a thread of its own
    /// (`replay --threads N`, N >= 2): for traces of many machines. The events are byte
    /// for byte those of one thread.
    Machines(usize),
}

/// The summary's sample counts, kept on the reading side.
#[derive(Default)]
struct Counts {
    samples: u64,
    span_ns: Option<(StampNs, StampNs)>,
    /// 1X samples per machine (a fast hash: looked up once per sample).
    machines: rustc_hash::FxHashMap<String, u64>,
}

impl Counts {
    /// Adds the counts of another reader side (a shard's: its machines are its own).
    fn merge(&mut self, other: Counts) {
        self.samples += other.samples;
        if let Some((a, b)) = other.span_ns {
            self.span_ns = Some(self.span_ns.map_or((a, b), |(x, y)| (x.min(a), y.max(b))));
        }
        for (m, n) in other.machines {
            *self.machines.entry(m).or_insert(0) += n;
        }
    }

    fn add(&mut self, item: &TraceItem) {
        if let Ok(s) = item {
            self.samples += 1;
            let t = s.stamp_ns();
            // A bad stamp (rejected by the consumer) is not part of the trace's span.
            if (0..=MAX_PLAUSIBLE_STAMP_NS).contains(&t) {
                self.span_ns = Some(self.span_ns.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            }
            if let Sample::Vector(_) = s {
                match self.machines.get_mut(s.machine()) {
                    Some(n) => *n += 1,
                    None => {
                        self.machines.insert(s.machine().to_string(), 1);
                    }
                }
            }
        }
    }
}

type TraceItem = Result<Sample, crate::io::trace::Rejected>;

/// Latest stamp a replayed sample may carry: 2100-01-01T00:00:00Z, ns (the earliest is
/// 1970); outside them a sample is rejected as `bad_stamp`.
pub const MAX_PLAUSIBLE_STAMP_NS: StampNs = 4_102_444_800_000_000_000;

/// The Monitor side of a replay: items in, JSON lines and summary out.
struct Consumer<'a> {
    monitor: Monitor,
    events: Vec<Event>,
    sum: ReplaySummary,
    line: Vec<u8>,
    reason: String,
    out: &'a mut dyn Write,
    report: Option<&'a mut ReportData>,
}

/// Feeds one item to `monitor`: a sample, a bad stamp (rejected, never moving the
/// Monitor's time) or the reader's rejection; events go to `events`. The same for the
/// one Monitor of a plain replay and for each shard of `--threads N`.
pub(crate) fn feed(
    monitor: &mut Monitor,
    item: &TraceItem,
    reason: &mut String,
    events: &mut Vec<Event>,
) {
    match item {
        Ok(s) if !(0..=MAX_PLAUSIBLE_STAMP_NS).contains(&s.stamp_ns()) => {
            // Time sanity: a stamp before 1970 or after 2100 is no recording's; it
            // is counted and never moves the Monitor's time.
            let detail = format!("stamp {} ns is outside 1970-2100", s.stamp_ns());
            let (m, p) = match s {
                Sample::Vector(v) => (v.machine.as_str(), v.probe.as_str()),
                Sample::Oil(o) => (o.machine.as_str(), o.bearing.as_str()),
            };
            monitor.reject(
                s.stamp_ns().clamp(0, MAX_PLAUSIBLE_STAMP_NS),
                Some(m),
                Some(p),
                crate::monitor::RejectReason::BadStamp,
                &detail,
                events,
            );
        }
        Ok(s) => monitor.ingest(s, events),
        Err(rej) => {
            reason.clear();
            use std::fmt::Write as _;
            let _ = write!(reason, "{rej}");
            monitor.reject(
                rej.stamp_ns,
                rej.machine.as_deref(),
                rej.source_id.as_deref(),
                rej.kind.reject_reason(),
                reason,
                events,
            );
        }
    }
}

impl Consumer<'_> {
    fn item(&mut self, item: &TraceItem) -> Result<(), ReplayError> {
        feed(&mut self.monitor, item, &mut self.reason, &mut self.events);
        if let (Ok(s), Some(r)) = (item, self.report.as_deref_mut()) {
            r.add_sample(s);
        }
        self.write_events()
    }

    /// Writes the pending events as JSON lines and counts them in the summary (and the
    /// report).
    fn write_events(&mut self) -> Result<(), ReplayError> {
        for e in self.events.drain(..) {
            self.line.clear();
            serde_json::to_writer(&mut self.line, &e).map_err(ReplayError::Serialise)?;
            self.line.push(b'\n');
            self.out.write_all(&self.line).map_err(ReplayError::Write)?;
            self.sum.events += 1;
            let m = self.sum.machines.entry(e.machine.clone()).or_default();
            m.events += 1;
            if m.highest_level.is_none_or(|h| e.level > h) {
                m.highest_level = Some(e.level);
            }
            if e.level >= Level::Warning && m.first_warning_ns.is_none() {
                m.first_warning_ns = Some(e.stamp_ns);
            }
            if let Some(r) = self.report.as_deref_mut() {
                r.add_event(&e);
            }
        }
        Ok(())
    }
}

/// Replays `reader` through a Monitor built from `setup`, writing one JSON line per event
/// to `out`. The library form of the command (tests and the benchmark use it); reading
/// runs on a thread of its own ([`Threads::Two`]).
pub fn replay(
    setup: Setup,
    reader: &mut TraceReader,
    out: &mut dyn Write,
    report: Option<&mut ReportData>,
    progress: impl FnMut(&TraceReader, u64) + Send,
) -> Result<(ReplaySummary, Monitor), ReplayError> {
    replay_with(setup, reader, out, report, progress, Threads::Two)
}

/// [`replay`] with the choice of threads; the events are the same either way.
pub fn replay_with(
    setup: Setup,
    reader: &mut TraceReader,
    out: &mut dyn Write,
    report: Option<&mut ReportData>,
    mut progress: impl FnMut(&TraceReader, u64) + Send,
    threads: Threads,
) -> Result<(ReplaySummary, Monitor), ReplayError> {
    let started = Instant::now();
    let Setup {
        config,
        mut predictors,
    } = setup;
    let sharded = matches!(threads, Threads::Machines(_));
    let mut c = Consumer {
        monitor: Monitor::new(
            config.clone(),
            if sharded {
                HashMap::new()
            } else {
                std::mem::take(&mut predictors)
            },
        ),
        events: Vec::new(),
        sum: ReplaySummary::default(),
        line: Vec::with_capacity(1024),
        reason: String::new(),
        out,
        report,
    };
    const BATCH: usize = 4096;
    let counts = match threads {
        Threads::One => {
            let mut counts = Counts::default();
            let mut read: u64 = 0;
            while let Some(item) = reader.next_item() {
                counts.add(&item);
                c.item(&item)?;
                read += 1;
                if read % 65536 == 0 {
                    progress(reader, read);
                }
            }
            counts
        }
        Threads::Machines(n) => shard::run(&mut c, &config, predictors, reader, &mut progress, n)?,
        Threads::Two => {
            // Batches keep the hand-over cheap; the channel keeps the order, so the
            // events are the same as on one thread.
            type Batch = Vec<TraceItem>;
            let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(4);
            // Used batches go back to the reader, which frees their samples (its own
            // allocations: freeing them there is cheaper) and refills the vector.
            let (back_tx, back_rx) = std::sync::mpsc::channel::<Batch>();
            std::thread::scope(|scope| -> Result<Counts, ReplayError> {
                let reader_ref = &mut *reader;
                let progress_ref = &mut progress;
                let producer = scope.spawn(move || {
                    let mut read: u64 = 0;
                    let mut counts = Counts::default();
                    loop {
                        let mut batch = match back_rx.try_recv() {
                            Ok(mut used) => {
                                used.clear();
                                used
                            }
                            Err(_) => Vec::with_capacity(BATCH),
                        };
                        while batch.len() < BATCH {
                            match reader_ref.next_item() {
                                Some(item) => {
                                    counts.add(&item);
                                    batch.push(item);
                                }
                                None => break,
                            }
                        }
                        let done = batch.len() < BATCH;
                        read += batch.len() as u64;
                        if !batch.is_empty() && tx.send(batch).is_err() {
                            return counts;
                        }
                        if read % 65536 < BATCH as u64 {
                            progress_ref(reader_ref, read);
                        }
                        if done {
                            return counts;
                        }
                    }
                });
                let mut failed = None;
                for batch in rx.iter() {
                    if failed.is_none() {
                        for item in &batch {
                            if let Err(e) = c.item(item) {
                                failed = Some(e);
                                break;
                            }
                        }
                    }
                    // The reader may have finished already; then the batch is freed here.
                    let _ = back_tx.send(batch);
                    if failed.is_some() {
                        break;
                    }
                }
                drop(rx);
                let counts = producer.join().map_err(|_| ReplayError::ReaderPanicked)?;
                match failed {
                    Some(e) => Err(e),
                    None => Ok(counts),
                }
            })?
        }
    };
    let Consumer {
        monitor,
        mut sum,
        out,
        report,
        ..
    } = c;
    sum.samples = counts.samples;
    // Every loss by reason: what the reader refused (handed to the Monitor under the
    // same key) and what the Monitor itself dropped (duplicates, unknown or too many
    // machines, out of range, ...).
    sum.rejected = monitor
        .counters()
        .rejected_by_reason
        .iter()
        .map(|(r, n)| (r.to_string(), *n))
        .collect();
    sum.span_ns = counts.span_ns;
    // Only machines with an accepted sample are listed: most samples of a trace may be
    // rejected (unknown or too many machines), and listing every name they carried
    // would bury the machines that were monitored.
    let accepted = |name: &str| monitor.machine_counters(name).map_or(0, |c| c.accepted);
    for (name, n) in counts.machines {
        if accepted(&name) > 0 {
            sum.machines.entry(name).or_default().samples += n;
        } else {
            sum.machines_without_accepted += 1;
        }
    }
    sum.machines.retain(|name, _| accepted(name) > 0);
    out.flush().map_err(ReplayError::Write)?;
    for m in sum.machines.values_mut() {
        m.highest_level.get_or_insert(Level::Normal);
    }
    sum.highest_level = sum.machines.values().filter_map(|m| m.highest_level).max();
    sum.first_warning_ns = sum
        .machines
        .values()
        .filter_map(|m| m.first_warning_ns)
        .min();
    if let Some(r) = report {
        let names: Vec<String> = r.machines.keys().cloned().collect();
        for name in names {
            for f in monitor.fits(&name) {
                r.set_fit(&name, &f.probe, FitCurve::from(&f));
            }
            if let Some(st) = monitor.status(&name) {
                r.set_limits(&name, st.alert_um_pp, st.danger_um_pp);
                r.set_status(st);
            }
        }
    }
    let rep = reader.report();
    sum.traces = rep.files.len();
    sum.skipped = skipped_sentences(&rep);
    sum.wall_s = started.elapsed().as_secs_f64();
    Ok((sum, monitor))
}

fn skipped_sentences(rep: &SkipReport) -> Vec<String> {
    rep.files
        .iter()
        .filter(|f| {
            !f.complete
                || !f.skipped_channels.is_empty()
                || !f.damage.is_empty()
                || f.undefined_channel_messages > 0
                || f.late > 0
        })
        .map(|f| {
            SkipReport {
                files: vec![f.clone()],
            }
            .to_string()
        })
        .collect()
}

fn utc(ns: StampNs) -> String {
    chrono::DateTime::from_timestamp(ns.div_euclid(1_000_000_000), 0)
        .map(|d| d.format("%Y-%m-%d %H:%M:%S UTC").to_string())
        .unwrap_or_else(|| format!("{ns} ns"))
}

impl ReplaySummary {
    /// The closing paragraph (machines, samples, rejected with reasons, highest level,
    /// first warning time, what was skipped).
    pub fn paragraph(&self) -> String {
        let mut p = format!(
            "Replayed {} trace{}: {} samples",
            self.traces,
            if self.traces == 1 { "" } else { "s" },
            self.samples
        );
        if let Some((a, b)) = self.span_ns {
            p += &format!(
                " from {} to {} ({:.2} h of trace time)",
                utc(a),
                utc(b),
                (b - a) as f64 / 3.6e12
            );
        }
        p += &format!(
            " in {:.2} s ({:.0} samples/s)",
            self.wall_s,
            self.samples as f64 / self.wall_s.max(1e-9)
        );
        let ms: Vec<String> = self
            .machines
            .iter()
            .map(|(k, m)| {
                format!(
                    "{k} ({} 1X samples, highest level {})",
                    m.samples,
                    m.highest_level.unwrap_or(Level::Normal).as_str()
                )
            })
            .collect();
        p += &format!(
            "; {} machine{}: {}",
            ms.len(),
            if ms.len() == 1 { "" } else { "s" },
            if ms.is_empty() {
                "none".to_string()
            } else {
                ms.join(", ")
            }
        );
        if self.machines_without_accepted > 0 {
            p += &format!(
                " (and {} other machine name{} whose samples were all rejected)",
                self.machines_without_accepted,
                if self.machines_without_accepted == 1 {
                    ""
                } else {
                    "s"
                }
            );
        }
        let rejected: u64 = self.rejected.values().sum();
        if rejected > 0 {
            let by: Vec<String> = self
                .rejected
                .iter()
                .map(|(k, n)| format!("{n} {k}"))
                .collect();
            p += &format!("; {rejected} samples rejected ({})", by.join(", "));
        } else {
            p += "; no samples rejected";
        }
        p += &format!(
            "; highest level {}",
            self.highest_level.unwrap_or(Level::Normal).as_str()
        );
        match (self.first_warning_ns, self.span_ns) {
            (Some(w), Some((a, _))) => {
                p += &format!(
                    ", first warning at {} ({:.2} h into the trace)",
                    utc(w),
                    (w - a) as f64 / 3.6e12
                )
            }
            _ => p += ", no warning",
        }
        p += &format!("; {} events.", self.events);
        for s in &self.skipped {
            p += " Skipped: ";
            p += s;
        }
        p
    }
}
