//! The runtime shell around the Monitor. The Monitor and its bookkeeping (the core) sit
//! behind one lock: sources run each decoded item through it on their own thread
//! ([`InboundSink`]: no queue, no hand-over, no wake-up per sample, and the source is
//! slowed down when the Monitor is the limit), while one loop answers status requests,
//! ticks the Monitor's clock, persists state, publishes status and handles signals.
//! Events fan out to the sinks through a broadcast ring that never blocks the Monitor.
//!
//! Nothing slow happens under the lock: state snapshots are taken there and written by
//! the [`StateWriter`]'s thread; a live report copies the plot data there and renders
//! the HTML outside; a reload reads and checks the new config and its models outside and
//! takes the lock only to swap the Monitor. A slow disk therefore never stalls ingestion.
//!
//! Shutdown (SIGTERM/SIGINT or the caller's stop signal): sources stop and undeclare
//! (what they are delivering still goes through the Monitor), the final events and
//! status go out, the state is written, sinks finish, the recorder closes its file.

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use tokio::sync::{broadcast, mpsc, watch};
use tokio::time::{MissedTickBehavior, interval};
use tracing::{error, info, warn};

use super::error::DaemonError;
use super::fleet::{FleetView, input_scope};
use super::limits::{self, AckLimiter, LOG_FIELD_CHARS, LogLimiter, LogVerdict, clip};
use super::recorder::{RecordItem, Recorder};
use super::state::{DirStore, StateStore, StateWriter};
use super::transport::{
    Control, Inbound, InboundSink, Outbound, ShellCounters, Shutdown, StatusReport, Transport,
    TransportCtx,
};
use super::zenoh::ZenohTransport;
use super::{check, logging, state, systemd};
use crate::config::{DaemonConfig, FleetSettings, Overrides, load_predictors};
use crate::io::payload::MessageKind;
use crate::monitor::event::{Event, Level};
use crate::monitor::{Monitor, RejectReason};
use crate::report::{FitCurve, ReportData, TrendPoint};
use crate::sample::{Sample, StampNs};

/// How a running daemon is controlled besides its transports.
pub struct ServeOptions {
    /// Where SIGHUP re-reads the config from (None: the embedded default, nothing to
    /// reload).
    pub reload_from: Option<(PathBuf, Overrides)>,
    /// Handle SIGTERM, SIGINT and SIGHUP (the binary does; in-process users may not).
    pub signals: bool,
    /// An extra stop signal (in-process users, benchmarks): `true` stops the daemon.
    pub stop: Option<watch::Receiver<bool>>,
    /// Extra transports next to Zenoh (e.g. ROS 2), started the same way.
    pub extra_transports: Vec<Box<dyn Transport>>,
    /// Where state snapshots are written instead of the config's state directory
    /// (None: the state directory, if the config names one). The state is still read
    /// from the state directory at start.
    pub state_store: Option<Arc<dyn StateStore>>,
}

/// Bound on the machines whose latest stamp the shell tracks.
const MAX_TRACKED_MACHINES: usize = 4096;

/// How long shutdown waits for sources and sinks before giving up on them.
const DRAIN_LIMIT: Duration = Duration::from_secs(5);

struct Core {
    cfg: DaemonConfig,
    monitor: Monitor,
    out: broadcast::Sender<Outbound>,
    counters: Arc<ShellCounters>,
    recorder: Option<Recorder>,
    /// Writes the state snapshots (None: no persistence).
    state: Option<StateWriter>,
    events: Vec<Event>,
    /// Latest sample stamp per machine (acks without a stamp use it), ns.
    latest: BTreeMap<String, StampNs>,
    /// Newest stamp of any sample and when it arrived: the Monitor's clock between
    /// samples advances from it in wall time, so a replayed historical stream is not
    /// stale while a stream that stops goes stale after its timeout in real time.
    clock: Option<(StampNs, Instant)>,
    watching: Vec<String>,
    dirty: bool,
    /// A machine not seen before sent samples: the watched set may have grown.
    machines_changed: bool,
    last_save: Instant,
    /// Log lines per machine (rejections, acknowledgements, events), rate-limited.
    log_limits: LogLimiter,
    /// Acknowledgements per machine, rate-limited.
    ack_limits: AckLimiter,
    /// How the Monitor started: state restored, or discarded and why (for the status).
    state_report: serde_json::Value,
    /// Per machine, the recent level changes and events for the live report.
    live: BTreeMap<String, LiveLog>,
    /// The Monitor's learnt-probe count when the inputs were last announced.
    learnt_probes: u64,
    /// Partition, id, role and leadership (shown in every status).
    fleet: Arc<FleetView>,
}

/// Level changes and events kept per machine for the live report (bounded).
#[derive(Default)]
struct LiveLog {
    levels: VecDeque<(StampNs, Level)>,
    events: VecDeque<Event>,
    event_count: u64,
}

/// Level changes kept per machine for the live report's timeline.
const LIVE_LEVELS: usize = 1000;
/// Events listed per machine in the live report.
const LIVE_EVENTS: usize = 50;

/// The core behind its lock, shared by the sources and the shell's loop.
struct Shared {
    core: Mutex<Core>,
    /// False once shutdown has drained the sources.
    open: AtomicBool,
}

impl Shared {
    /// The core; a panic while it was held (a bug) does not stop the daemon from
    /// draining and saving what it has.
    fn lock(&self) -> MutexGuard<'_, Core> {
        self.core.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// One item from a source, on the source's thread: Monitor, events out, watched
    /// machines. False once the shell has stopped taking input.
    fn deliver(&self, item: Inbound) -> bool {
        if !self.open.load(Ordering::Relaxed) {
            return false;
        }
        let mut c = self.lock();
        // A panic here is a bug; unwinding into the source (zenoh's receive task) would
        // silently end that link. Log it, count it, lose this one item, keep going.
        if let Err(why) = guarded(|| {
            c.process(item);
            c.flush_events();
            if c.machines_changed {
                c.update_watching();
            }
            if c.monitor.learnt_probes() != c.learnt_probes {
                c.announce_inputs();
            }
        }) {
            let n = c.counters.internal_errors.fetch_add(1, Ordering::Relaxed) + 1;
            if n <= 10 || n % 1000 == 0 {
                error!(
                    total = n,
                    "internal error while processing an input (a bug; the item is lost, monitoring goes on): {why}"
                );
            }
        }
        true
    }
}

/// The wall clock, ns since the Unix epoch.
fn wall_ns() -> StampNs {
    chrono::Utc::now()
        .timestamp_nanos_opt()
        .unwrap_or(StampNs::MAX)
}

/// Why a live sample's stamp is not believable (the reason and what is wrong), or
/// None: more than `ahead_ns` ahead of the wall clock `wall`, or before 1970.
fn stamp_problem(stamp: StampNs, wall: StampNs, ahead_ns: i64) -> Option<(RejectReason, String)> {
    if stamp < 0 {
        Some((
            RejectReason::BadStamp,
            format!("stamp {stamp} ns is before 1970 (negative)"),
        ))
    } else if stamp > wall.saturating_add(ahead_ns) {
        Some((
            RejectReason::FutureStamp,
            format!(
                "stamp {stamp} ns is {:.0} s ahead of the daemon's clock (tolerance {:.0} s)",
                (stamp as f64 - wall as f64) / 1e9,
                ahead_ns as f64 / 1e9
            ),
        ))
    } else {
        None
    }
}

/// Runs `f`, turning a panic into Err with its message.
fn guarded(f: impl FnOnce()) -> Result<(), String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|p| {
        p.downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into())
    })
}

impl Core {
    fn process(&mut self, item: Inbound) {
        match item {
            Inbound::Samples(samples) => {
                ShellCounters::add(&self.counters.samples_in, samples.len() as u64);
                let wall = wall_ns();
                let ahead = (self.cfg.future_stamp_tolerance_s * 1e9) as i64;
                for s in samples {
                    // Time sanity: a stamp far ahead of the wall clock (or before 1970)
                    // is rejected before it reaches the Monitor or the shell's clock,
                    // so it never moves either.
                    if let Some(reason) = stamp_problem(s.stamp_ns(), wall, ahead) {
                        self.reject_sample(&s, reason);
                        continue;
                    }
                    self.note(&s);
                    self.monitor.ingest(&s, &mut self.events);
                    if let Some(r) = &self.recorder
                        && r.inputs
                    {
                        r.record(RecordItem::Sample(s));
                    }
                }
            }
            Inbound::Rejected(r) => {
                let stamp = r
                    .stamp_ns
                    .or_else(|| r.machine.as_ref().and_then(|m| self.latest.get(m).copied()))
                    .unwrap_or_else(|| self.now_ns().unwrap_or(0));
                // One log line per rejection would flood the journal under a bad
                // publisher: a few per machine and minute, fields clipped.
                let who = r.machine.as_deref().unwrap_or("?");
                if let Some(before) = self.may_log("rejected", who) {
                    warn!(
                        machine = %clip(who, LOG_FIELD_CHARS),
                        probe = %clip(r.probe.as_deref().unwrap_or("?"), LOG_FIELD_CHARS),
                        suppressed_before = before,
                        "input rejected: {}: {}",
                        r.reason,
                        clip(&r.detail, 4 * LOG_FIELD_CHARS)
                    );
                }
                self.monitor.reject(
                    stamp,
                    r.machine.as_deref(),
                    r.probe.as_deref(),
                    r.reason,
                    &r.detail,
                    &mut self.events,
                );
            }
            Inbound::Ack {
                machine,
                stamp_ns,
                by,
            } => {
                if !self.knows(&machine) {
                    ShellCounters::add(&self.counters.acks_refused, 1);
                    if let Some(before) = self.may_log("ack", &machine) {
                        warn!(machine = %clip(&machine, LOG_FIELD_CHARS), suppressed_before = before,
                            "acknowledgement for a machine this daemon does not watch: ignored");
                    }
                    return;
                }
                if !self.ack_limits.allow(&machine) {
                    ShellCounters::add(&self.counters.acks_rate_limited, 1);
                    return;
                }
                let stamp = stamp_ns
                    .or_else(|| self.latest.get(&machine).copied())
                    .or_else(|| self.now_ns())
                    .unwrap_or(0);
                if let Some(before) = self.may_log("ack", &machine) {
                    let by = clip(by.as_deref().unwrap_or("?"), limits::MAX_BY_CHARS);
                    info!(machine = %machine, by = %by, stamp_ns = stamp, suppressed_before = before, "alarm acknowledged");
                }
                self.monitor.acknowledge(&machine, stamp, &mut self.events);
                self.dirty = true;
            }
        }
    }

    /// Rejects a decoded sample (time sanity): counted by the Monitor under the reason
    /// key, a data-quality event stamped with the machine's own time, not the sample's.
    fn reject_sample(&mut self, s: &Sample, (reason, detail): (RejectReason, String)) {
        let probe = match s {
            Sample::Vector(v) => v.probe.as_str(),
            Sample::Oil(o) => o.bearing.as_str(),
        };
        let stamp = self
            .latest
            .get(s.machine())
            .copied()
            .or_else(|| self.now_ns())
            .unwrap_or_else(wall_ns);
        if let Some(before) = self.may_log("rejected", s.machine()) {
            warn!(machine = %clip(s.machine(), LOG_FIELD_CHARS), probe = %clip(probe, LOG_FIELD_CHARS),
                suppressed_before = before, "input rejected: {reason}: {detail}");
        }
        self.monitor.reject(
            stamp,
            Some(s.machine()),
            Some(probe),
            reason,
            &detail,
            &mut self.events,
        );
    }

    /// Whether the Monitor watches `machine` (configured or learnt).
    fn knows(&self, machine: &str) -> bool {
        self.monitor.counters().machines.contains_key(machine)
    }

    /// Whether a log line of `kind` about `machine` may be written now (Some: the
    /// number of such lines suppressed in the previous window); counts the others.
    fn may_log(&mut self, kind: &str, machine: &str) -> Option<u64> {
        let key = format!("{kind}/{}", clip(machine, LOG_FIELD_CHARS));
        match self.log_limits.check(&key) {
            LogVerdict::Log { suppressed_before } => Some(suppressed_before),
            LogVerdict::Suppress => {
                ShellCounters::add(&self.counters.log_lines_suppressed, 1);
                None
            }
        }
    }

    fn note(&mut self, s: &Sample) {
        let st = s.stamp_ns();
        let m = s.machine();
        let room = self.latest.len() < MAX_TRACKED_MACHINES;
        match self.latest.get_mut(m) {
            Some(v) => *v = (*v).max(st),
            // Machine ids come from the wire: bound the table so a flood of made-up
            // ids cannot grow it (the Monitor bounds the machines it learns far lower).
            None if room => {
                self.latest.insert(m.to_string(), st);
                self.machines_changed = true;
            }
            None => {}
        }
        if self.clock.is_none_or(|(c, _)| st >= c) {
            self.clock = Some((st, Instant::now()));
        }
        self.dirty = true;
    }

    fn now_ns(&self) -> Option<StampNs> {
        self.clock
            .map(|(c, at)| c.saturating_add(at.elapsed().as_nanos().min(i64::MAX as u128) as i64))
    }

    /// Sends the events of this turn out; persists at once when a level changed so a
    /// crash cannot make the restarted daemon raise the same alarm again.
    fn flush_events(&mut self) {
        if self.events.is_empty() {
            return;
        }
        let mut level_changed = false;
        let mut events = std::mem::take(&mut self.events);
        for e in events.drain(..) {
            let changed = e.level != e.previous_level;
            level_changed |= changed;
            // Level changes are always logged; other events (data quality, stale
            // probes) a few per machine and minute.
            let before = if changed {
                Some(0)
            } else {
                self.may_log("event", &e.machine)
            };
            if let Some(before) = before {
                info!(
                    machine = %clip(&e.machine, LOG_FIELD_CHARS),
                    level = e.level.as_str(),
                    previous = e.previous_level.as_str(),
                    kind = ?e.kind,
                    suppressed_before = before,
                    "{}",
                    clip(&e.message, 4 * LOG_FIELD_CHARS)
                );
            }
            // Only machines the Monitor watches have a live report: events about input
            // from unknown machines (any name a peer makes up) are not kept.
            if self.knows(&e.machine) {
                let log = self.live.entry(e.machine.clone()).or_default();
                if e.level != e.previous_level || log.levels.is_empty() {
                    if log.levels.len() >= LIVE_LEVELS {
                        log.levels.pop_front();
                    }
                    log.levels.push_back((e.stamp_ns, e.level));
                }
                if log.events.len() >= LIVE_EVENTS {
                    log.events.pop_front();
                }
                log.events.push_back(e.clone());
                log.event_count += 1;
            }
            let e = Arc::new(e);
            if let Some(r) = &self.recorder
                && r.events
            {
                r.record(RecordItem::Event(e.clone()));
            }
            // No receiver (no sink yet) is not an error: the event is logged above.
            let _ = self.out.send(Outbound::Event(e));
        }
        if level_changed {
            self.save();
        }
    }

    /// Liveliness tokens follow the watched machines: the configured ones plus those
    /// the Monitor learnt from the data (accept_unconfigured).
    fn update_watching(&mut self) {
        self.machines_changed = false;
        let mut set: BTreeSet<String> = self.cfg.machine_ids().into_iter().collect();
        set.extend(self.monitor.statuses().into_iter().map(|st| st.machine));
        let v: Vec<String> = set.into_iter().collect();
        if v != self.watching {
            self.watching = v.clone();
            let _ = self.out.send(Outbound::Watching(Arc::new(v)));
        }
    }

    fn statuses(&self) -> Vec<StatusReport> {
        let mut daemon = self.counters.to_json();
        if let Some(o) = daemon.as_object_mut() {
            // Every sample the Monitor did not take, whatever machine it named (also
            // those for unknown machines, which no machine's counters show).
            let mc = self.monitor.counters();
            o.insert("monitor_accepted".into(), mc.accepted.into());
            o.insert("monitor_rejected".into(), mc.rejected.into());
            o.insert(
                "monitor_rejected_by_reason".into(),
                serde_json::to_value(&mc.rejected_by_reason).unwrap_or_default(),
            );
            if let Some(st) = self.state_report.as_object() {
                for (k, v) in st {
                    o.insert(k.clone(), v.clone());
                }
            }
        }
        self.monitor
            .statuses()
            .iter()
            .filter_map(|st| {
                let mut json = serde_json::to_value(st).ok()?;
                let machine = st.machine.clone();
                if let Some(o) = json.as_object_mut() {
                    if let Some(c) = self.monitor.counters().machines.get(&machine) {
                        o.insert("counters".into(), serde_json::to_value(c).ok()?);
                    }
                    o.insert("daemon".into(), daemon.clone());
                    o.extend(self.fleet.status_fields());
                }
                Some(StatusReport { machine, json })
            })
            .collect()
    }

    /// Tells the transports every input the Monitor takes, after it learnt new ones.
    fn announce_inputs(&mut self) {
        self.learnt_probes = self.monitor.learnt_probes();
        let v: Vec<(MessageKind, String, String)> = self
            .monitor
            .vector_inputs()
            .into_iter()
            .map(|(m, p)| (MessageKind::Vector1X, m, p))
            .collect();
        let _ = self.out.send(Outbound::Inputs(Arc::new(v)));
    }

    /// What the live report of every machine the Monitor knows shows: the history bins
    /// the fit sees, the fitted spiral, the alert and danger limits, the recent level
    /// changes and events; (machine, data, page title). Copied under the lock; the
    /// pages are rendered outside it ([`render_reports`]).
    fn report_data(&self) -> Vec<(String, ReportData, String)> {
        self.monitor
            .statuses()
            .iter()
            .map(|st| {
                let name = st.machine.as_str();
                let mut r = ReportData::new();
                let mut span: Option<(StampNs, StampNs)> = None;
                for t in self.monitor.trends(name) {
                    let pts: Vec<TrendPoint> = t
                        .bins
                        .iter()
                        .map(|b| TrendPoint {
                            stamp_ns: b.stamp_ns,
                            x: b.x_um_pp,
                            speed_rpm: t.speed_rpm,
                        })
                        .collect();
                    if let (Some(a), Some(b)) = (pts.first(), pts.last()) {
                        span = Some(span.map_or((a.stamp_ns, b.stamp_ns), |(x, y)| {
                            (x.min(a.stamp_ns), y.max(b.stamp_ns))
                        }));
                    }
                    r.set_trend(name, &t.probe, pts);
                }
                for f in self.monitor.fits(name) {
                    r.set_fit(name, &f.probe, FitCurve::from(&f));
                }
                let m = r.machines.entry(name.to_string()).or_default();
                m.span_ns = span;
                if let Some(log) = self.live.get(name) {
                    m.levels = log.levels.iter().copied().collect();
                    m.events = log.events.iter().cloned().collect();
                    m.event_count = log.event_count;
                }
                r.set_limits(name, st.alert_um_pp, st.danger_um_pp);
                let title = format!(
                    "spiralwatch live report: {name}, level {}",
                    st.level.as_str()
                );
                (name.to_string(), r, title)
            })
            .collect()
    }

    fn status_line(&self, reports: &[StatusReport]) -> String {
        let levels: Vec<String> = reports
            .iter()
            .map(|r| {
                format!(
                    "{}={}",
                    r.machine,
                    r.json.get("level").and_then(|l| l.as_str()).unwrap_or("?")
                )
            })
            .collect();
        format!(
            "watching {} machine(s); {} samples in, {} rejected payloads; {}",
            reports.len(),
            self.counters.samples_in.load(Ordering::Relaxed),
            self.counters.payloads_rejected.load(Ordering::Relaxed),
            levels.join(" ")
        )
    }

    /// Hands a snapshot of the Monitor to the state writer (the write happens on its
    /// thread, after the lock is released); failures are counted and logged there.
    fn save(&mut self) {
        let Some(w) = &self.state else {
            return;
        };
        w.submit(self.monitor.snapshot());
        self.dirty = false;
        self.last_save = Instant::now();
    }

    /// Swaps in a configuration [`prepare_reload`] has read and checked: the Monitor is
    /// rebuilt from its own snapshot under the new machines (CPU only, under the lock so
    /// no sample falls between the snapshot and the swap).
    /// True when the new configuration replaced the running one.
    fn apply_reload(
        &mut self,
        path: &std::path::Path,
        new: DaemonConfig,
        predictors: Predictors,
    ) -> bool {
        let snap = self.monitor.snapshot();
        match Monitor::restore(new.monitor.clone(), predictors, snap) {
            Ok(m) => self.monitor = m,
            Err(e) => {
                error!(
                    "reload rejected: {}: the running state does not fit the new machines: {e} The running configuration stays in force.",
                    path.display()
                );
                return false;
            }
        }
        if new.zenoh != self.cfg.zenoh {
            warn!(
                "zenoh settings changed in {}; they take effect at the next restart",
                path.display()
            );
        }
        if new.recorder != self.cfg.recorder {
            warn!(
                "recorder settings changed in {}; they take effect at the next restart",
                path.display()
            );
        }
        if new.log_level != self.cfg.log_level
            && let Err(e) = logging::init(&new.log_level)
        {
            warn!("{e}");
        }
        if new.state_dir != self.cfg.state_dir {
            warn!(
                "state_dir changed in {}; it takes effect at the next restart (this daemon holds the lock of the running one)",
                path.display()
            );
        }
        if new.max_payload_bytes != self.cfg.max_payload_bytes
            || new.output_queue != self.cfg.output_queue
        {
            warn!(
                "max_payload_bytes or output_queue changed in {}; they take effect at the next restart",
                path.display()
            );
        }
        // The partition is re-declared at once; who the daemon is stays until restart.
        let scope = input_scope(&new);
        if scope != self.fleet.scope() {
            info!(partition = ?scope, "input scope changed: re-declaring the subscriptions");
            self.fleet.set_scope(scope.clone());
            let _ = self.out.send(Outbound::Scope(Arc::new(scope)));
        }
        let fleet = FleetSettings {
            partition: new.fleet.partition.clone(),
            ..self.cfg.fleet.clone()
        };
        if fleet != new.fleet {
            warn!(
                "daemon_id, role, group or takeover_s changed in {}; they take effect at the next restart",
                path.display()
            );
        }
        let (zenoh, recorder, state_dir) = (
            self.cfg.zenoh.clone(),
            self.cfg.recorder.clone(),
            self.cfg.state_dir.clone(),
        );
        let (max_payload_bytes, output_queue) = (self.cfg.max_payload_bytes, self.cfg.output_queue);
        self.cfg = DaemonConfig {
            zenoh,
            fleet,
            recorder,
            state_dir,
            max_payload_bytes,
            output_queue,
            ..new
        };
        self.watching.clear();
        self.update_watching();
        // Machines the new config adds: their input keys are declared like the others.
        self.announce_inputs();
        self.save();
        info!(config = %path.display(), machines = ?self.cfg.machine_ids(), "configuration reloaded");
        true
    }

    /// The periods of the loop's timers (tick, status, snapshot), s.
    fn periods(&self) -> (f64, f64, f64) {
        (
            self.cfg.tick_period_s,
            self.cfg.status_period_s,
            self.cfg.snapshot_period_s,
        )
    }
}

/// The predictors of a configuration's machines, by machine id.
type Predictors = std::collections::HashMap<String, Box<dyn crate::monitor::predict::Predictor>>;

/// Reads and checks the config a SIGHUP asks for, with its models: file IO and model
/// parsing, done outside the lock (on a blocking thread). None: nothing to reload, or
/// rejected (logged; the running configuration stays).
fn prepare_reload(
    from: &Option<(PathBuf, Overrides)>,
) -> Option<(PathBuf, DaemonConfig, Predictors)> {
    let Some((path, ov)) = from else {
        info!("SIGHUP: running on the embedded default, nothing to reload");
        return None;
    };
    let new = match DaemonConfig::load(path, ov) {
        Ok(c) => c,
        Err(e) => {
            error!("reload rejected: {e} The running configuration stays in force.");
            return None;
        }
    };
    // The same validation as `--check` and the start.
    let predictors = match check::validate(&new) {
        Ok(p) => p,
        Err(e) => {
            error!("reload rejected: {e} The running configuration stays in force.");
            return None;
        }
    };
    Some((path.clone(), new, predictors))
}

/// Renders the live report pages from what [`Core::report_data`] copied.
fn render_reports(data: Vec<(String, ReportData, String)>) -> Vec<(String, String)> {
    data.into_iter()
        .filter_map(|(name, r, title)| Some((name.clone(), r.page(&name, &title)?)))
        .collect()
}

/// Answers a transport's request: status under the lock (small JSON), the report's
/// data copied under the lock and rendered on a blocking thread.
fn control(shared: &Shared, c: Control) {
    match c {
        Control::Status { reply } => {
            let _ = reply.send(shared.lock().statuses());
        }
        Control::Report { reply } => {
            let data = shared.lock().report_data();
            tokio::task::spawn_blocking(move || {
                let _ = reply.send(render_reports(data));
            });
        }
    }
}

/// Builds the Monitor: restored from the state directory when a usable snapshot is
/// there, fresh otherwise (an unusable file is set aside, with one log line). The second
/// value says which, for the status (`state_restored`, `state_discarded` with the
/// reason, `state_set_aside` with the file it was moved to).
fn start_monitor(
    cfg: &DaemonConfig,
    predictors: check::Predictors,
) -> Result<(Monitor, serde_json::Value), DaemonError> {
    let report = |restored: bool, discarded: Option<String>, aside: Option<PathBuf>| {
        serde_json::json!({
            "state_restored": restored,
            "state_discarded": discarded,
            "state_set_aside": aside.map(|p| p.display().to_string()),
        })
    };
    let Some(dir) = &cfg.state_dir else {
        return Ok((
            Monitor::new(cfg.monitor.clone(), predictors),
            report(false, None, None),
        ));
    };
    match state::load(dir) {
        Ok(None) => {
            info!(dir = %dir.display(), "no saved state, starting fresh");
            Ok((
                Monitor::new(cfg.monitor.clone(), predictors),
                report(false, None, None),
            ))
        }
        Ok(Some(snap)) => match Monitor::restore(cfg.monitor.clone(), predictors, snap) {
            Ok(m) => {
                info!(dir = %dir.display(), "state restored");
                Ok((m, report(true, None, None)))
            }
            Err(e) => {
                let aside = state::set_aside(dir);
                let why = format!("the saved state does not fit the configuration: {e}");
                error!(
                    "saved state in {} does not fit the configuration ({e}); set aside as {:?}, starting fresh",
                    dir.display(),
                    aside
                );
                Ok((
                    Monitor::new(cfg.monitor.clone(), load_predictors(cfg)?),
                    report(false, Some(why), aside),
                ))
            }
        },
        Err(e) => {
            let aside = state::set_aside(dir);
            error!("{e} Set aside as {aside:?}; starting fresh.");
            Ok((
                Monitor::new(cfg.monitor.clone(), predictors),
                report(false, Some(e.to_string()), aside),
            ))
        }
    }
}

async fn recv_stop(stop: &mut Option<watch::Receiver<bool>>) {
    match stop {
        Some(rx) => {
            let _ = rx.wait_for(|v| *v).await;
        }
        None => std::future::pending().await,
    }
}

/// Runs the daemon until stopped; Ok after a clean drain. Err: why it could not start
/// (configuration, state directory, transports, signal handlers).
pub async fn serve(cfg: DaemonConfig, opts: ServeOptions) -> Result<(), DaemonError> {
    let ServeOptions {
        reload_from,
        signals,
        mut stop,
        extra_transports,
        state_store,
    } = opts;
    let counters = Arc::new(ShellCounters::default());
    // The same validation as `--check` and SIGHUP: what it accepts starts.
    let predictors = check::validate(&cfg)?;
    if let Some(dir) = &cfg.state_dir {
        state::lock(dir)?;
    }
    let (monitor, state_report) = start_monitor(&cfg, predictors)?;
    let (ctl_tx, mut ctl_rx) = mpsc::channel::<Control>(64);
    let (out_tx, _) = broadcast::channel::<Outbound>(cfg.output_queue);
    let (stop_tx, shutdown) = Shutdown::new();

    let mut transports: Vec<Box<dyn Transport>> = Vec::new();
    if cfg.zenoh.enabled {
        transports.push(Box::new(ZenohTransport::new(cfg.zenoh.clone())));
    }
    transports.extend(extra_transports);
    if transports.is_empty() {
        return Err(DaemonError::NoTransport {
            origin: cfg.origin.clone(),
        });
    }

    let recorder = cfg
        .recorder
        .clone()
        .map(|r| Recorder::start(r, counters.clone()));
    let store: Option<Arc<dyn StateStore>> = state_store.or_else(|| {
        cfg.state_dir
            .clone()
            .map(|d| Arc::new(DirStore(d)) as Arc<dyn StateStore>)
    });
    let state = store.map(|s| StateWriter::start(s, counters.clone()));
    let fleet = FleetView::new(&cfg);
    let core = Core {
        fleet: fleet.clone(),
        monitor,
        state,
        out: out_tx.clone(),
        counters: counters.clone(),
        recorder,
        events: Vec::new(),
        latest: BTreeMap::new(),
        clock: None,
        watching: cfg.machine_ids(),
        dirty: false,
        machines_changed: false,
        last_save: Instant::now(),
        log_limits: LogLimiter::default(),
        ack_limits: AckLimiter::default(),
        state_report,
        live: BTreeMap::new(),
        learnt_probes: 0,
        cfg,
    };
    let watching = core.watching.clone();
    let max_payload_bytes = core.cfg.max_payload_bytes;
    let expected_inputs = core.cfg.expected_inputs();
    let shared = Arc::new(Shared {
        core: Mutex::new(core),
        open: AtomicBool::new(true),
    });
    let (in_tx, sources_rx) = {
        let shared = shared.clone();
        InboundSink::new(move |item| shared.deliver(item))
    };
    let mut tasks = Vec::new();
    for t in transports {
        let name = t.name();
        let ctx = TransportCtx {
            inbound: in_tx.clone(),
            control: ctl_tx.clone(),
            outbound: out_tx.subscribe(),
            counters: counters.clone(),
            shutdown: shutdown.clone(),
            max_payload_bytes,
            watching: watching.clone(),
            expected_inputs: expected_inputs.clone(),
            fleet: fleet.clone(),
        };
        let task = t
            .start(ctx)
            .await
            .map_err(|source| DaemonError::Transport { name, source })?;
        tasks.push(tokio::spawn(task));
    }
    // The shell keeps no sink: `sources_rx` fails once every source has stopped.
    drop(in_tx);
    drop(ctl_tx);
    shared.lock().update_watching();

    let timers = |(tick_s, status_s, snap_s): (f64, f64, f64)| {
        let secs = Duration::from_secs_f64;
        let mut t = [
            interval(secs(tick_s)),
            interval(secs(status_s)),
            interval(secs(snap_s)),
        ];
        for t in &mut t {
            t.set_missed_tick_behavior(MissedTickBehavior::Delay);
        }
        t
    };
    let mut periods = shared.lock().periods();
    let [mut tick, mut status_tick, mut snap_tick] = timers(periods);
    let wd_period = systemd::watchdog_period();
    let mut wd_tick = interval(wd_period.unwrap_or(Duration::from_secs(3600)));
    wd_tick.set_missed_tick_behavior(MissedTickBehavior::Delay);

    use tokio::signal::unix::{SignalKind, signal};
    let mk = |k: SignalKind| -> Result<Option<tokio::signal::unix::Signal>, DaemonError> {
        if signals {
            signal(k).map(Some).map_err(DaemonError::Signals)
        } else {
            Ok(None)
        }
    };
    let mut sigterm = mk(SignalKind::terminate())?;
    let mut sigint = mk(SignalKind::interrupt())?;
    let mut sighup = mk(SignalKind::hangup())?;
    async fn sig(s: &mut Option<tokio::signal::unix::Signal>) {
        match s {
            Some(s) => {
                s.recv().await;
            }
            None => std::future::pending().await,
        }
    }

    {
        let c = shared.lock();
        let first = c.statuses();
        systemd::ready(&c.status_line(&first));
        info!(config = %c.cfg.origin, machines = ?c.cfg.machine_ids(),
            accept_unconfigured = c.cfg.monitor.accept_unconfigured,
            daemon_id = %c.cfg.fleet.daemon_id, role = c.cfg.fleet.role.as_str(),
            partition = ?c.fleet.scope(), "spiralwatch daemon ready");
    }

    loop {
        tokio::select! {
            biased;
            _ = sig(&mut sigterm) => { info!("SIGTERM: draining"); break; }
            _ = sig(&mut sigint) => { info!("SIGINT: draining"); break; }
            _ = recv_stop(&mut stop) => { info!("stop requested: draining"); break; }
            _ = sig(&mut sighup) => {
                let from = reload_from.clone();
                if let Ok(Some((path, new, predictors))) =
                    tokio::task::spawn_blocking(move || prepare_reload(&from)).await
                {
                    let p = {
                        let mut c = shared.lock();
                        c.apply_reload(&path, new, predictors);
                        c.periods()
                    };
                    // New periods (tick, status, snapshot) apply from the reload on.
                    if p != periods {
                        periods = p;
                        [tick, status_tick, snap_tick] = timers(p);
                    }
                }
            }
            Some(c) = ctl_rx.recv() => control(&shared, c),
            _ = sources_rx.recv_async() => {
                warn!("all sources have stopped");
                break;
            }
            _ = tick.tick() => {
                let mut c = shared.lock();
                if let Some(now) = c.now_ns() {
                    let mut events = std::mem::take(&mut c.events);
                    c.monitor.tick(now, &mut events);
                    c.events = events;
                    c.flush_events();
                }
            }
            _ = status_tick.tick() => {
                let c = shared.lock();
                let reports = c.statuses();
                systemd::status(&c.status_line(&reports));
                let _ = c.out.send(Outbound::Status(Arc::new(reports)));
            }
            _ = snap_tick.tick() => {
                let mut c = shared.lock();
                if c.dirty {
                    c.save();
                }
            }
            _ = wd_tick.tick(), if wd_period.is_some() => systemd::watchdog(),
        }
    }

    // Drain: sources stop; what they are delivering still goes through the Monitor.
    systemd::stopping();
    let _ = stop_tx.send(true);
    let deadline = tokio::time::Instant::now() + DRAIN_LIMIT;
    loop {
        tokio::select! {
            _ = sources_rx.recv_async() => break,
            Some(c) = ctl_rx.recv() => control(&shared, c),
            _ = tokio::time::sleep_until(deadline) => {
                warn!("sources did not stop within {DRAIN_LIMIT:?}; leaving the rest unread");
                break;
            }
        }
    }
    // A source that has not let go yet is refused from here on.
    shared.open.store(false, Ordering::SeqCst);
    let (recorder, state, counters) = {
        let mut c = shared.lock();
        let reports = c.statuses();
        let _ = c.out.send(Outbound::Status(Arc::new(reports)));
        c.save();
        // The sinks finish once every sender of the ring is gone: the core's goes now
        // (a straggling source may still hold the core itself).
        let (dead, _) = broadcast::channel(1);
        drop(std::mem::replace(&mut c.out, dead));
        (c.recorder.take(), c.state.take(), c.counters.clone())
    };
    // The final snapshot is written before the daemon says it has stopped.
    if let Some(w) = state {
        let _ = tokio::task::spawn_blocking(move || w.finish()).await;
    }
    drop(out_tx);
    for t in tasks {
        if tokio::time::timeout(DRAIN_LIMIT, t).await.is_err() {
            warn!("a transport did not finish within {DRAIN_LIMIT:?}");
        }
    }
    if let Some(r) = recorder {
        let _ = tokio::task::spawn_blocking(move || r.finish()).await;
    }
    info!(counters = %counters.to_json(), "spiralwatch daemon stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{guarded, stamp_problem};
    use crate::monitor::RejectReason;

    #[test]
    fn stamps_far_ahead_or_before_1970_are_refused_with_their_key() {
        let wall = 1_800_000_000_000_000_000;
        let tol = 300_000_000_000;
        assert_eq!(stamp_problem(wall, wall, tol), None);
        assert_eq!(stamp_problem(wall + tol, wall, tol), None);
        assert_eq!(stamp_problem(0, wall, tol), None, "history is fine");
        let reason = |s| stamp_problem(s, wall, tol).unwrap().0;
        assert_eq!(reason(wall + tol + 1), RejectReason::FutureStamp);
        assert_eq!(reason(i64::MAX), RejectReason::FutureStamp);
        assert_eq!(reason(-1), RejectReason::BadStamp);
    }

    #[test]
    fn a_panic_becomes_an_error_with_its_message() {
        assert_eq!(guarded(|| {}), Ok(()));
        assert_eq!(guarded(|| panic!("bad {}", 7)), Err("bad 7".to_string()));
        assert_eq!(guarded(|| panic!("plain")), Err("plain".to_string()));
    }
}
