//! The runtime shell around the daemon's core ([`super::core`]): it owns the IO and
//! only moves items. The core sits behind one lock with the shell's outlets (the
//! sinks' broadcast ring, the recorder, the state writer): sources run each decoded
//! item through it on their own thread ([`InboundSink`]: no queue, no hand-over, no
//! wake-up per sample, and the source is slowed down when the Monitor is the limit),
//! while one loop answers status requests, ticks, publishes status, persists, reloads
//! and handles signals. Every call into the core is stamped by the daemon's one clock
//! ([`Clock`]); what the core returns ([`Output`]) is carried out at once, under the
//! lock, so events reach the sinks in the order the Monitor emitted them. Events fan
//! out through a broadcast ring that never blocks the Monitor.
//!
//! Nothing slow happens under the lock: state snapshots are taken there and written by
//! the [`StateWriter`]'s thread; a live report copies the plot data there and renders
//! the HTML outside; a reload reads and checks the new config and its models outside and
//! takes the lock only to swap the Monitor. A slow disk therefore never stalls ingestion.
//!
//! Shutdown has one path, the [`Shutdown`] signal (SIGTERM/SIGINT or the caller's
//! clone): sources stop and undeclare (what they are delivering still goes through the
//! Monitor), the core closes (it refuses input from then on), the final events and
//! status go out, the state is written, sinks finish, the recorder closes its file.

use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use tokio::sync::{broadcast, mpsc};
use tokio::time::{MissedTickBehavior, interval};
use tracing::{error, info, warn};

use super::alarm_store::{self, AlarmStore};
use super::clock::{Clock, SystemClock};
use super::core::{Core, CoreSetup, Output};
use super::error::DaemonError;
use super::fleet::FleetView;
use super::recorder::Recorder;
use super::state::{DirStore, StateStore, StateWriter};
use super::transport::{
    Control, Inbound, InboundSink, Outbound, ShellCounters, Shutdown, Transport, TransportCtx,
};
use super::zenoh::ZenohTransport;
use super::{check, journal, logging, restore, state, systemd};
use crate::config::{DaemonConfig, Overrides, load_predictors};
use crate::monitor::Monitor;
use crate::report::ReportData;

/// How a running daemon is controlled besides its transports.
pub struct ServeOptions {
    /// Where SIGHUP re-reads the config from (None: the embedded default, nothing to
    /// reload).
    pub reload_from: Option<(PathBuf, Overrides)>,
    /// Handle SIGTERM, SIGINT and SIGHUP (the binary does; in-process users may not).
    pub signals: bool,
    /// The stop signal, for in-process users (tests, benchmarks): triggering a clone
    /// of it stops the daemon. None: the daemon makes its own.
    pub stop: Option<Shutdown>,
    /// Extra transports next to Zenoh (e.g. ROS 2), started the same way.
    pub extra_transports: Vec<Box<dyn Transport>>,
    /// Where state snapshots are written instead of the config's state directory
    /// (None: the state directory, if the config names one). The state is still read
    /// from the state directory at start.
    pub state_store: Option<Arc<dyn StateStore>>,
}

/// How long shutdown waits for sources and sinks before giving up on them.
const DRAIN_LIMIT: Duration = Duration::from_secs(5);

/// Where the core's outputs go.
struct Outlets {
    out: broadcast::Sender<Outbound>,
    recorder: Option<Recorder>,
    state: Option<StateWriter>,
    /// The write-ahead journal of delivered samples (with a state directory).
    journal: Option<journal::Journal>,
    alarms: Option<AlarmStore>,
}

impl Outlets {
    /// Carries out one output of the core.
    fn carry(&self, o: Output) {
        match o {
            // No receiver (no sink yet) is not an error: events are logged too.
            Output::Out(o) => {
                let _ = self.out.send(o);
            }
            Output::Record(item) => {
                if let Some(r) = &self.recorder {
                    r.record(item);
                }
            }
            Output::Save(snap) => {
                if let Some(w) = &self.state {
                    // What comes after this snapshot goes to a new journal segment.
                    w.submit_marked(*snap, self.journal.as_ref().map(|j| j.rotate()));
                }
            }
            Output::Log(l) => l.write(),
            Output::Alarms(p) => {
                if let Some(w) = &self.alarms {
                    w.submit(p);
                }
            }
            Output::LogLevel(level) => {
                if let Err(e) = logging::init(&level) {
                    warn!("{e}");
                }
            }
        }
    }
}

/// What the lock guards: the core and its outlets.
struct Locked {
    core: Core,
    outlets: Outlets,
    /// The journal's encoding of the batch being delivered (its memory reused).
    encoded: journal::Encoded,
}

impl Locked {
    /// Carries out everything the core has produced.
    fn flush(&mut self) {
        for o in self.core.outputs() {
            self.outlets.carry(o);
        }
    }
}

/// The core behind its lock, shared by the sources and the shell's loop, and the clock
/// that stamps every call into it.
struct Shared {
    locked: Mutex<Locked>,
    clock: Arc<dyn Clock>,
}

impl Shared {
    /// The core; a panic while it was held (a bug) does not stop the daemon from
    /// draining and saving what it has.
    fn lock(&self) -> MutexGuard<'_, Locked> {
        self.locked.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// One item from a source, on the source's thread. False once the core is closed.
    fn deliver(&self, item: Inbound) -> bool {
        let mut c = self.lock();
        // The journal gets what the core takes (not what it refuses once closed),
        // encoded before the core consumes it.
        let c = &mut *c;
        let encoded = match (&c.outlets.journal, &item) {
            (Some(_), Inbound::Samples(batch)) => {
                c.encoded.encode(batch);
                true
            }
            _ => false,
        };
        let now = self.clock.now();
        let mut taken = true;
        // A panic here is a bug; unwinding into the source (zenoh's receive task) would
        // silently end that link. Log it, count it, lose this one item, keep going.
        if let Err(why) = guarded(|| taken = c.core.input(item, now)) {
            let n = c
                .core
                .counters()
                .internal_errors
                .fetch_add(1, Ordering::Relaxed)
                + 1;
            if n <= 10 || n % 1000 == 0 {
                error!(
                    total = n,
                    "internal error while processing an input (a bug; the item is lost, monitoring goes on): {why}"
                );
            }
        }
        if let (Some(j), true, true) = (&c.outlets.journal, encoded, taken)
            && !j.append(&c.encoded)
        {
            ShellCounters::add(&c.core.counters().journal_dropped, c.encoded.len() as u64);
        }
        c.flush();
        taken
    }

    /// Runs `f` on the core under the lock, then carries out its outputs.
    fn with<T>(&self, f: impl FnOnce(&mut Core) -> T) -> T {
        let mut c = self.lock();
        let r = f(&mut c.core);
        c.flush();
        r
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

/// Reads and checks the config a SIGHUP asks for, with its models: file IO and model
/// parsing, done outside the lock (on a blocking thread). None: nothing to reload, or
/// rejected (logged; the running configuration stays).
fn prepare_reload(
    from: &Option<(PathBuf, Overrides)>,
) -> Option<(PathBuf, DaemonConfig, check::Predictors)> {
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
            let _ = reply.send(shared.lock().core.statuses());
        }
        Control::Report { reply } => {
            let data = shared.lock().core.report_data();
            tokio::task::spawn_blocking(move || {
                let _ = reply.send(render_reports(data));
            });
        }
        Control::Alarm {
            machine,
            body,
            reply,
        } => {
            let now = shared.clock.now();
            let r = shared.with(|c| c.alarm_command(&machine, &body, now));
            let r = r.map(|r| r.map(|e| serde_json::to_string(&e).unwrap_or_default()));
            let _ = reply.send(r);
        }
        Control::Journal {
            machine,
            query,
            reply,
        } => {
            let _ = reply.send(shared.lock().core.journal(&machine, query));
        }
    }
}

/// How the Monitor started.
struct Started {
    monitor: Monitor,
    /// For the status: `state_restored`, `state_discarded` with the reason,
    /// `state_set_aside` with the file it was moved to, the snapshot's age.
    report: serde_json::Value,
    /// The journal to replay (the restored state file's mark).
    journal: Option<journal::JournalMark>,
    /// A snapshot was restored.
    restored: bool,
}

/// Builds the Monitor: restored from the state directory when a usable snapshot is
/// there, fresh otherwise (an unusable file is set aside, with one log line). A restore
/// says how old the snapshot is.
fn start_monitor(
    cfg: &DaemonConfig,
    predictors: check::Predictors,
) -> Result<Started, DaemonError> {
    let report = |restored: bool, discarded: Option<String>, aside: Option<PathBuf>| {
        serde_json::json!({
            "state_restored": restored,
            "state_discarded": discarded,
            "state_set_aside": aside.map(|p| p.display().to_string()),
        })
    };
    let fresh = |monitor, report| Started {
        monitor,
        report,
        journal: None,
        restored: false,
    };
    let Some(dir) = &cfg.state_dir else {
        return Ok(fresh(
            Monitor::new(cfg.monitor.clone(), predictors),
            report(false, None, None),
        ));
    };
    match state::load_full(dir) {
        Ok(None) => {
            info!(dir = %dir.display(), "no saved state, starting fresh");
            Ok(fresh(
                Monitor::new(cfg.monitor.clone(), predictors),
                report(false, None, None),
            ))
        }
        Ok(Some(loaded)) => match Monitor::restore(cfg.monitor.clone(), predictors, loaded.monitor)
        {
            Ok(m) => {
                let now = chrono::Utc::now().timestamp_nanos_opt().unwrap_or(0);
                let age_s = (now.saturating_sub(loaded.written_unix_ns)) as f64 / 1e9;
                let newest = m.statuses().iter().filter_map(|s| s.stamp_ns).max();
                info!(
                    dir = %dir.display(),
                    "state restored: snapshot written {age_s:.0} s ago ({}), newest sample {}",
                    restore::utc(loaded.written_unix_ns),
                    newest.map_or("none".into(), restore::utc)
                );
                let mut r = report(true, None, None);
                if let Some(o) = r.as_object_mut() {
                    o.insert(
                        "state_written_unix_ns".into(),
                        loaded.written_unix_ns.into(),
                    );
                    o.insert("state_age_s".into(), age_s.into());
                    o.insert("state_newest_stamp_ns".into(), newest.into());
                }
                Ok(Started {
                    monitor: m,
                    report: r,
                    journal: loaded.journal,
                    restored: true,
                })
            }
            Err(e) => {
                let aside = state::set_aside(dir);
                let why = format!("the saved state does not fit the configuration: {e}");
                error!(
                    "saved state in {} does not fit the configuration ({e}); set aside as {:?}, starting fresh",
                    dir.display(),
                    aside
                );
                Ok(fresh(
                    Monitor::new(cfg.monitor.clone(), load_predictors(cfg)?),
                    report(false, Some(why), aside),
                ))
            }
        },
        Err(e) => {
            let aside = state::set_aside(dir);
            error!("{e} Set aside as {aside:?}; starting fresh.");
            Ok(fresh(
                Monitor::new(cfg.monitor.clone(), predictors),
                report(false, Some(e.to_string()), aside),
            ))
        }
    }
}

/// Replays the journal after `mark` into a restored Monitor, before any source starts:
/// each sample goes through the same stamp check as live input (`wall_ns` is now,
/// `ahead_ns` the future-stamp tolerance), so what was refused live is refused (and
/// counted) again. The events are not sent again: they went out before the restart.
fn replay_into(
    dir: &std::path::Path,
    mark: journal::JournalMark,
    monitor: &mut crate::monitor::Monitor,
    wall_ns: i64,
    ahead_ns: i64,
) -> journal::Replayed {
    let mut events = Vec::new();
    journal::replay(dir, mark, |batch| {
        for s in batch {
            match super::core::stamp_problem(s.stamp_ns(), wall_ns, ahead_ns) {
                Some((reason, detail)) => {
                    let probe = match &s {
                        crate::sample::Sample::Vector(v) => v.probe.as_str(),
                        crate::sample::Sample::Oil(o) => o.bearing.as_str(),
                    };
                    monitor.reject(
                        wall_ns,
                        Some(s.machine()),
                        Some(probe),
                        reason,
                        &detail,
                        &mut events,
                    );
                }
                None => monitor.ingest(&s, &mut events),
            }
            events.clear();
        }
    })
}

/// Replays the journal of a restored state into its Monitor (before any source
/// starts), says what it found in the log and the status report.
fn replay_journal(dir: &std::path::Path, started: &mut Started, cfg: &DaemonConfig) {
    let Some(mark) = started.journal else {
        return;
    };
    let wall = chrono::Utc::now().timestamp_nanos_opt().unwrap_or(0);
    let ahead = (cfg.future_stamp_tolerance_s * 1e9) as i64;
    let r = replay_into(dir, mark, &mut started.monitor, wall, ahead);
    if r.samples > 0 || !r.damaged.is_empty() {
        info!(
            segments = r.segments,
            "journal replayed: {} samples delivered after the snapshot, newest {}",
            r.samples,
            r.newest_ns.map_or("none".into(), restore::utc)
        );
    }
    for d in &r.damaged {
        warn!("{d}");
    }
    if let Some(o) = started.report.as_object_mut() {
        o.insert("journal_replayed".into(), r.samples.into());
        o.insert("journal_damaged".into(), r.damaged.into());
    }
}

/// Runs the daemon until stopped; Ok after a clean drain. Err: why it could not start
/// (configuration, state directory, transports, signal handlers).
pub async fn serve(cfg: DaemonConfig, opts: ServeOptions) -> Result<(), DaemonError> {
    serve_with_clock(cfg, opts, Arc::new(SystemClock)).await
}

/// [`serve`] with the daemon's time taken from `clock`.
pub async fn serve_with_clock(
    cfg: DaemonConfig,
    opts: ServeOptions,
    clock: Arc<dyn Clock>,
) -> Result<(), DaemonError> {
    let ServeOptions {
        reload_from,
        signals,
        stop,
        extra_transports,
        state_store,
    } = opts;
    let shutdown = stop.unwrap_or_default();
    let counters = Arc::new(ShellCounters::default());
    // The same validation as `--check` and SIGHUP: what it accepts starts.
    let predictors = check::validate(&cfg)?;
    if let Some(dir) = &cfg.state_dir {
        state::lock(dir)?;
    }
    let mut started = start_monitor(&cfg, predictors)?;
    // The journal goes with snapshots in the state directory (they prune it).
    let journal_dir = match &state_store {
        None => cfg.state_dir.clone(),
        Some(_) => None,
    };
    if let Some(dir) = &journal_dir {
        replay_journal(dir, &mut started, &cfg);
    }
    let Started {
        monitor,
        report: state_report,
        restored,
        ..
    } = started;
    let (ctl_tx, mut ctl_rx) = mpsc::channel::<Control>(64);
    let (out_tx, _) = broadcast::channel::<Outbound>(cfg.output_queue);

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
    let journal = journal_dir.and_then(|d| match journal::Journal::start(&d, counters.clone()) {
        Ok(j) => Some(j),
        Err(e) => {
            error!(
                "{e} Samples are not journalled: a crash loses what came after the last snapshot."
            );
            None
        }
    });
    // Shelves, out-of-service holds and the journal are read back from the state
    // directory and written there (not to an injected snapshot store).
    let alarms = match &cfg.state_dir {
        Some(dir) => alarm_store::load(dir, &cfg.alarms),
        None => crate::alarm::AlarmBook::new(&cfg.alarms),
    };
    let alarm_store = cfg
        .state_dir
        .clone()
        .map(|d| AlarmStore::start(d, counters.clone()));
    let fleet = FleetView::new(&cfg);
    let core = Core::new(CoreSetup {
        monitor,
        state_report,
        counters: counters.clone(),
        fleet: fleet.clone(),
        record_inputs: recorder.as_ref().is_some_and(|r| r.inputs),
        record_events: recorder.as_ref().is_some_and(|r| r.events),
        persist: state.is_some(),
        alarms,
        cfg,
    });
    let watching = core.watching().to_vec();
    let max_payload_bytes = core.cfg().max_payload_bytes;
    let expected_inputs = core.cfg().expected_inputs();
    let shared = Arc::new(Shared {
        locked: Mutex::new(Locked {
            core,
            outlets: Outlets {
                out: out_tx.clone(),
                recorder,
                state,
                journal,
                alarms: alarm_store,
            },
            encoded: journal::Encoded::default(),
        }),
        clock: clock.clone(),
    });
    {
        let mut l = shared.lock();
        if restored {
            l.core.arm_resume();
        }
        // With a journal, a first snapshot (the restored state plus the replayed
        // journal) is its base: what comes from now on goes to the journal's segment.
        if let (Some(w), Some(j)) = (&l.outlets.state, &l.outlets.journal) {
            w.submit_marked(l.core.monitor().snapshot(), Some(j.mark()));
        }
    }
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
            clock: clock.clone(),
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
    shared.with(|c| c.update_watching());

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
    let mut periods = shared.lock().core.periods();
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
        let l = shared.lock();
        let c = &l.core;
        let first = c.statuses();
        systemd::ready(&c.status_line(&first));
        let cfg = c.cfg();
        info!(config = %cfg.origin, machines = ?cfg.machine_ids(),
            accept_unconfigured = cfg.monitor.accept_unconfigured,
            daemon_id = %cfg.fleet.daemon_id, role = cfg.fleet.role.as_str(),
            partition = ?fleet.scope(), "spiralwatch daemon ready");
    }

    let mut stop = shutdown.clone();
    loop {
        tokio::select! {
            biased;
            _ = sig(&mut sigterm) => { info!("SIGTERM: draining"); break; }
            _ = sig(&mut sigint) => { info!("SIGINT: draining"); break; }
            _ = stop.wait() => { info!("stop requested: draining"); break; }
            _ = sig(&mut sighup) => {
                let from = reload_from.clone();
                if let Ok(Some((path, new, predictors))) =
                    tokio::task::spawn_blocking(move || prepare_reload(&from)).await
                {
                    let p = shared.with(|c| {
                        c.reload(&path, new, predictors);
                        c.periods()
                    });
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
            _ = tick.tick() => shared.with(|c| c.tick(clock.now())),
            _ = status_tick.tick() => {
                let line = shared.with(|c| c.publish_status());
                systemd::status(&line);
            }
            _ = snap_tick.tick() => shared.with(|c| c.snapshot_due()),
            _ = wd_tick.tick(), if wd_period.is_some() => systemd::watchdog(),
        }
    }

    // Drain: sources stop; what they are delivering still goes through the Monitor.
    systemd::stopping();
    shutdown.trigger();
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
    let (recorder, state) = {
        let mut l = shared.lock();
        // A source that has not let go yet is refused from here on.
        l.core.close();
        l.flush();
        // The sinks finish once every sender of the ring is gone: the core's goes now
        // (a straggling source may still hold the core itself).
        let (dead, _) = broadcast::channel(1);
        drop(std::mem::replace(&mut l.outlets.out, dead));
        let journal = l.outlets.journal.take();
        (
            l.outlets.recorder.take(),
            (journal, l.outlets.state.take(), l.outlets.alarms.take()),
        )
    };
    // The journal is durable first: should the final snapshot fail, the next start
    // replays it onto the older snapshot. The final snapshot is written before the
    // daemon says it has stopped.
    let (journal, state, alarms) = state;
    if let Some(j) = journal {
        let _ = tokio::task::spawn_blocking(move || j.finish()).await;
    }
    if let Some(a) = alarms {
        let _ = tokio::task::spawn_blocking(move || a.finish()).await;
    }
    let mut final_save = Ok(());
    if let Some(w) = state {
        if let Ok(Err(why)) = tokio::task::spawn_blocking(move || w.finish()).await {
            error!(
                "the final state could not be written ({why}); the state on disk is older than this daemon's (the journal, if any, holds the rest)"
            );
            final_save = Err(DaemonError::FinalSave(why));
        }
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
    final_save
}

#[cfg(test)]
mod tests {
    use super::guarded;

    #[test]
    fn a_panic_becomes_an_error_with_its_message() {
        assert_eq!(guarded(|| {}), Ok(()));
        assert_eq!(guarded(|| panic!("bad {}", 7)), Err("bad 7".to_string()));
        assert_eq!(guarded(|| panic!("plain")), Err("plain".to_string()));
    }
}
