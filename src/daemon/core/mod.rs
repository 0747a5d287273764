//! The daemon's core, sans IO (as the Monitor is): the Monitor plus the shell's rules
//! around it, driven by plain method calls with the time passed in, its effects
//! collected as [`Output`]s for the shell to carry out. It holds no socket, no runtime,
//! no clock and no logger, so every rule is tested by calling it (see the tests here
//! and in the files below) and the shell ([`super::shell`]) only moves items:
//!
//! - in: sample batches, rejections and acknowledgements from the transports
//!   ([`Core::input`]), ticks ([`Core::tick`]), status, report and journal requests,
//!   alarm commands ([`Core::alarm_command`]), reloads ([`Core::reload`]), the end
//!   ([`Core::close`]);
//! - out: events, status, watched machines, inputs and scope for the sinks
//!   ([`Output::Out`]), items for the recorder, Monitor snapshots to write, the alarm
//!   journal and state to write, log records ([`Log`]) and a new log level.
//!
//! The rules: stamp sanity ([`stamp_problem`]), the ack and log rate limits
//! ([`limits`]), the Monitor's clock between samples, persisting at once on a level
//! change, reload diffing ([`reload`]), the status content ([`status`]) and the live
//! report's memory ([`live`]), the alarm management ([`alarms`]: annunciation,
//! suppression, shelves, commands, the journal).

pub mod alarms;
pub mod live;
pub mod log;
pub mod reload;
pub mod status;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use self::live::LiveLog;
pub use self::log::Log;
use super::check::Predictors;
pub use super::clock::Now;
use super::fleet::FleetView;
use super::limits::{self, AckLimiter, LOG_FIELD_CHARS, LogLimiter, LogVerdict, clip};
use super::recorder::RecordItem;
use super::transport::{Inbound, Outbound, Rejection, ShellCounters};
use crate::alarm::{AlarmBook, Persist};
use crate::config::DaemonConfig;
use crate::io::payload::MessageKind;
use crate::monitor::event::Event;
use crate::monitor::{Monitor, MonitorSnapshot, RejectReason};
use crate::sample::{Sample, StampNs};

/// What the core asks the shell to do.
#[derive(Debug)]
pub enum Output {
    /// Hand to every sink (events, status, watched machines, inputs, scope).
    Out(Outbound),
    /// Hand to the recorder.
    Record(RecordItem),
    /// Write this snapshot of the Monitor.
    Save(Box<MonitorSnapshot>),
    /// Write this log record.
    Log(Log),
    /// Set the log filter to this level (a reload changed it).
    LogLevel(String),
    /// Write the alarm journal's new lines and the alarm state.
    Alarms(Persist),
}

/// How the core is built: the running configuration, its Monitor, and what the shell
/// has wired (recorder, state writer).
pub struct CoreSetup {
    /// The configuration in force.
    pub cfg: DaemonConfig,
    /// The Monitor, fresh or restored.
    pub monitor: Monitor,
    /// How the Monitor started (`state_restored`, ...), shown in every status.
    pub state_report: serde_json::Value,
    /// The shell's counters, shared with the transports.
    pub counters: Arc<ShellCounters>,
    /// Partition, id, role and leadership.
    pub fleet: Arc<FleetView>,
    /// A recorder takes the accepted inputs.
    pub record_inputs: bool,
    /// A recorder takes the events.
    pub record_events: bool,
    /// A state writer takes snapshots.
    pub persist: bool,
    /// The alarm management, fresh or read back from its files.
    pub alarms: AlarmBook,
}

/// Bound on the machines whose latest stamp the core tracks.
const MAX_TRACKED_MACHINES: usize = 4096;

/// The Monitor and the shell's rules around it.
pub struct Core {
    cfg: DaemonConfig,
    monitor: Monitor,
    counters: Arc<ShellCounters>,
    fleet: Arc<FleetView>,
    record_inputs: bool,
    record_events: bool,
    persist: bool,
    outputs: Vec<Output>,
    events: Vec<Event>,
    /// Latest sample stamp per machine (acks without a stamp use it), ns.
    latest: BTreeMap<String, StampNs>,
    /// Newest stamp of any sample and when it arrived: the Monitor's clock between
    /// samples advances from it in monotonic time, so a replayed historical stream is
    /// not stale while a stream that stops goes stale after its timeout in real time.
    clock: Option<(StampNs, Instant)>,
    watching: Vec<String>,
    dirty: bool,
    /// A machine not seen before sent samples: the watched set may have grown.
    machines_changed: bool,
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
    /// Input is refused from here on (shutdown has drained the sources).
    closed: bool,
    /// A restore waiting for its first live sample (the gap it did not see).
    resume: Option<super::restore::Resume>,
    /// Shelves, out-of-service holds, suppression, the alarm journal.
    alarms: AlarmBook,
    /// Events of `events` already marked by the alarm management.
    observed: usize,
    /// Alarm commands per machine, rate-limited.
    cmd_limits: AckLimiter,
    /// The newest sample stamp of a restored Monitor and when the core first ran
    /// after the restart: the alarm management's time until the first sample, so a
    /// shelf in the stream's time does not run out at once against the wall clock.
    resumed: Option<(StampNs, Option<Instant>)>,
}

/// Why a live sample's stamp is not believable (the reason and what is wrong), or
/// None: more than `ahead_ns` ahead of the wall clock `wall`, or before 1970.
pub fn stamp_problem(
    stamp: StampNs,
    wall: StampNs,
    ahead_ns: i64,
) -> Option<(RejectReason, String)> {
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

impl Core {
    /// The core of a daemon that starts now.
    pub fn new(s: CoreSetup) -> Core {
        let mut alarms = s.alarms;
        // The machine state of a restored Monitor is where the suppression starts.
        let mut newest = None;
        for st in s.monitor.statuses() {
            alarms.learn_state(&st.machine, st.machine_state);
            newest = newest.max(st.stamp_ns);
        }
        let mut core = Core {
            watching: s.cfg.machine_ids(),
            cfg: s.cfg,
            monitor: s.monitor,
            counters: s.counters,
            fleet: s.fleet,
            record_inputs: s.record_inputs,
            record_events: s.record_events,
            persist: s.persist,
            outputs: Vec::new(),
            events: Vec::new(),
            latest: BTreeMap::new(),
            clock: None,
            dirty: false,
            machines_changed: false,
            log_limits: LogLimiter::default(),
            ack_limits: AckLimiter::default(),
            state_report: s.state_report,
            live: BTreeMap::new(),
            learnt_probes: 0,
            closed: false,
            resume: None,
            alarms,
            observed: 0,
            cmd_limits: AckLimiter::default(),
            resumed: newest.map(|t| (t, None)),
        };
        // Probes the restored alarm state holds out of service leave the fits at once.
        core.sync_probe_holds();
        core
    }

    /// The configuration in force.
    pub fn cfg(&self) -> &DaemonConfig {
        &self.cfg
    }

    /// The shell's counters.
    pub fn counters(&self) -> &Arc<ShellCounters> {
        &self.counters
    }

    /// The Monitor.
    pub fn monitor(&self) -> &Monitor {
        &self.monitor
    }

    /// The machines watched now (configured and learnt).
    pub fn watching(&self) -> &[String] {
        &self.watching
    }

    /// The outputs produced since the last call, in order.
    pub fn outputs(&mut self) -> std::vec::Drain<'_, Output> {
        self.outputs.drain(..)
    }

    /// One item from a source: through the Monitor, events out, watched machines and
    /// inputs announced when they changed. False once the core is closed (the item is
    /// not taken).
    pub fn input(&mut self, item: Inbound, now: Now) -> bool {
        if self.closed {
            return false;
        }
        self.anchor(now);
        match item {
            Inbound::Samples(samples) => self.samples(samples, now),
            Inbound::Rejected(r) => self.rejected(r, now),
            Inbound::Ack {
                machine,
                stamp_ns,
                by,
                comment,
            } => self.ack(machine, stamp_ns, by, comment, now),
        }
        self.flush_events(now);
        self.persist_alarms();
        if self.machines_changed {
            self.update_watching();
        }
        if self.monitor.learnt_probes() != self.learnt_probes {
            self.sync_probe_holds();
            self.announce_inputs();
        }
        true
    }

    fn samples(&mut self, samples: Vec<Sample>, now: Now) {
        ShellCounters::add(&self.counters.samples_in, samples.len() as u64);
        if let (Some(r), Some(first)) = (self.resume, samples.first()) {
            self.resumed(r, first.stamp_ns());
        }
        let ahead = (self.cfg.future_stamp_tolerance_s * 1e9) as i64;
        for s in samples {
            // Time sanity: a stamp far ahead of the wall clock (or before 1970) is
            // rejected before it reaches the Monitor or the core's clock, so it never
            // moves either.
            if let Some(reason) = stamp_problem(s.stamp_ns(), now.wall_ns, ahead) {
                self.reject_sample(&s, reason, now);
                continue;
            }
            self.note(&s, now);
            self.monitor.ingest(&s, &mut self.events);
            self.track_state(s.machine(), now);
            if self.record_inputs {
                self.outputs.push(Output::Record(RecordItem::Sample(s)));
            }
        }
        self.expire_shelves(now);
    }

    fn rejected(&mut self, r: Rejection, now: Now) {
        let stamp = r
            .stamp_ns
            .or_else(|| r.machine.as_ref().and_then(|m| self.latest.get(m).copied()))
            .unwrap_or_else(|| self.now_ns(now).unwrap_or(0));
        // One log line per rejection would flood the journal under a bad publisher: a
        // few per machine and minute, fields clipped.
        let who = r.machine.as_deref().unwrap_or("?");
        if let Some(before) = self.may_log("rejected", who, now) {
            self.log(Log::Rejected {
                machine: clip(who, LOG_FIELD_CHARS),
                probe: clip(r.probe.as_deref().unwrap_or("?"), LOG_FIELD_CHARS),
                suppressed_before: before,
                reason: r.reason,
                detail: clip(&r.detail, 4 * LOG_FIELD_CHARS),
            });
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

    fn ack(
        &mut self,
        machine: String,
        stamp_ns: Option<StampNs>,
        by: Option<String>,
        comment: Option<String>,
        now: Now,
    ) {
        if !self.knows(&machine) {
            ShellCounters::add(&self.counters.acks_refused, 1);
            if let Some(before) = self.may_log("ack", &machine, now) {
                self.log(Log::AckUnwatched {
                    machine: clip(&machine, LOG_FIELD_CHARS),
                    suppressed_before: before,
                });
            }
            return;
        }
        if !self.ack_limits.allow_at(&machine, now.mono) {
            ShellCounters::add(&self.counters.acks_rate_limited, 1);
            return;
        }
        let stamp = stamp_ns
            .or_else(|| self.latest.get(&machine).copied())
            .or_else(|| self.now_ns(now))
            .unwrap_or(0);
        let by = clip(by.as_deref().unwrap_or("?"), limits::MAX_BY_CHARS);
        let comment = comment.map(|c| clip(&c, limits::MAX_COMMENT_CHARS));
        if let Some(before) = self.may_log("ack", &machine, now) {
            self.log(Log::Acknowledged {
                machine: machine.clone(),
                by: by.clone(),
                comment: comment.clone(),
                stamp_ns: stamp,
                suppressed_before: before,
            });
        }
        let before = self.monitor.level_of(&machine);
        self.monitor.acknowledge(&machine, stamp, &mut self.events);
        // Journaled when the Monitor took it: an alarm, not acknowledged before.
        if before == Some((crate::physics::Level::Alarm, false)) {
            self.journal_ack(&machine, &by, comment.as_deref(), now);
        }
        self.dirty = true;
    }

    /// Rejects a decoded sample (time sanity): counted by the Monitor under the reason,
    /// a data-quality event stamped with the machine's own time, not the sample's.
    fn reject_sample(&mut self, s: &Sample, (reason, detail): (RejectReason, String), now: Now) {
        let probe = match s {
            Sample::Vector(v) => v.probe.as_str(),
            Sample::Oil(o) => o.bearing.as_str(),
        };
        let stamp = self
            .latest
            .get(s.machine())
            .copied()
            .or_else(|| self.now_ns(now))
            .unwrap_or(now.wall_ns);
        if let Some(before) = self.may_log("rejected", s.machine(), now) {
            self.log(Log::Rejected {
                machine: clip(s.machine(), LOG_FIELD_CHARS),
                probe: clip(probe, LOG_FIELD_CHARS),
                suppressed_before: before,
                reason,
                detail: detail.clone(),
            });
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

    /// The state was restored (snapshot, journal): the first live sample says what the
    /// restart did not see.
    pub fn arm_resume(&mut self) {
        let before_ns = self
            .monitor
            .statuses()
            .iter()
            .filter_map(|s| s.stamp_ns)
            .max();
        self.resume = Some(super::restore::Resume { before_ns });
    }

    fn resumed(&mut self, r: super::restore::Resume, first_ns: StampNs) {
        self.resume = None;
        let gap = r.resumed(first_ns);
        self.monitor.resume_at(first_ns);
        if let Some(o) = self.state_report.as_object_mut() {
            o.insert("state_gap".into(), gap.json());
        }
        self.log(Log::Resumed {
            message: gap.sentence(),
        });
    }

    /// Whether the Monitor watches `machine` (configured or learnt).
    fn knows(&self, machine: &str) -> bool {
        self.monitor.watches(machine)
    }

    /// Whether a log line of `kind` about `machine` may be written at `now` (Some: the
    /// number of such lines suppressed in the previous window); counts the others.
    fn may_log(&mut self, kind: &str, machine: &str, now: Now) -> Option<u64> {
        let key = format!("{kind}/{}", clip(machine, LOG_FIELD_CHARS));
        match self.log_limits.check_at(&key, now.mono) {
            LogVerdict::Log { suppressed_before } => Some(suppressed_before),
            LogVerdict::Suppress => {
                ShellCounters::add(&self.counters.log_lines_suppressed, 1);
                None
            }
        }
    }

    fn log(&mut self, l: Log) {
        self.outputs.push(Output::Log(l));
    }

    fn note(&mut self, s: &Sample, now: Now) {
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
            self.clock = Some((st, now.mono));
        }
        self.dirty = true;
    }

    /// The Monitor's time at `now`: the newest stamp plus the time since it arrived.
    /// None before the first sample.
    pub fn now_ns(&self, now: Now) -> Option<StampNs> {
        self.clock.map(|(c, at)| {
            let since = now.mono.saturating_duration_since(at).as_nanos();
            c.saturating_add(since.min(i64::MAX as u128) as i64)
        })
    }

    /// Advances the Monitor's clock (stale probes); a no-op before the first sample.
    pub fn tick(&mut self, now: Now) {
        self.anchor(now);
        if let Some(t) = self.now_ns(now) {
            self.monitor.tick(t, &mut self.events);
        }
        self.expire_shelves(now);
        self.flush_events(now);
        self.persist_alarms();
    }

    /// Sends the events of this turn out; persists at once when a level changed so a
    /// crash cannot make the restarted daemon raise the same alarm again.
    fn flush_events(&mut self, now: Now) {
        self.annotate(now);
        if self.events.is_empty() {
            return;
        }
        self.observed = 0;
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
                self.may_log("event", &e.machine, now)
            };
            if let Some(before) = before {
                self.log(Log::event(&e, before));
            }
            // Only machines the Monitor watches have a live report: events about input
            // from unknown machines (any name a peer makes up) are not kept.
            if self.knows(&e.machine) {
                self.live.entry(e.machine.clone()).or_default().push(&e);
            }
            let e = Arc::new(e);
            if self.record_events {
                self.outputs
                    .push(Output::Record(RecordItem::Event(e.clone())));
            }
            self.outputs.push(Output::Out(Outbound::Event(e)));
        }
        // Keep the buffer's capacity for the next turn.
        self.events = events;
        if level_changed {
            self.save();
        }
    }

    /// Liveliness tokens follow the watched machines: the configured ones plus those
    /// the Monitor learnt from the data (accept_unconfigured).
    pub fn update_watching(&mut self) {
        self.machines_changed = false;
        let mut set: BTreeSet<String> = self.cfg.machine_ids().into_iter().collect();
        set.extend(self.monitor.statuses().into_iter().map(|st| st.machine));
        let v: Vec<String> = set.into_iter().collect();
        if v != self.watching {
            self.watching = v.clone();
            self.outputs
                .push(Output::Out(Outbound::Watching(Arc::new(v))));
        }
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
        self.outputs
            .push(Output::Out(Outbound::Inputs(Arc::new(v))));
    }

    /// A snapshot of the Monitor for the state writer, if there is one.
    fn save(&mut self) {
        if !self.persist {
            return;
        }
        self.outputs
            .push(Output::Save(Box::new(self.monitor.snapshot())));
        self.dirty = false;
    }

    /// The periodic snapshot: only when something changed since the last one.
    pub fn snapshot_due(&mut self) {
        if self.dirty {
            self.save();
        }
    }

    /// The periodic status: every machine's report out to the sinks; returns the
    /// one-line summary (systemd's STATUS=).
    pub fn publish_status(&mut self) -> String {
        let reports = self.statuses();
        let line = self.status_line(&reports);
        self.outputs
            .push(Output::Out(Outbound::Status(Arc::new(reports))));
        line
    }

    /// Swaps in a configuration the shell has read and checked (with its models): the
    /// Monitor is rebuilt from its own snapshot under the new machines; settings that
    /// only a restart applies stay as they are (each one logged). True when the new
    /// configuration replaced the running one.
    pub fn reload(&mut self, path: &Path, new: DaemonConfig, predictors: Predictors) -> bool {
        let snap = self.monitor.snapshot();
        match Monitor::restore(new.monitor.clone(), predictors, snap) {
            Ok(m) => {
                self.monitor = m;
                self.sync_probe_holds();
            }
            Err(e) => {
                self.log(Log::ReloadRejected {
                    path: path.to_path_buf(),
                    why: e.to_string(),
                });
                return false;
            }
        }
        let scope = super::fleet::input_scope(&new);
        for change in reload::diff(&self.cfg, &new, &scope, &self.fleet.scope()) {
            match change {
                reload::Change::RestartOnly(what) => self.log(Log::RestartOnly {
                    what,
                    path: path.to_path_buf(),
                }),
                reload::Change::LogLevel(l) => self.outputs.push(Output::LogLevel(l)),
                reload::Change::Scope(scope) => {
                    self.log(Log::ScopeChanged {
                        partition: scope.clone(),
                    });
                    self.fleet.set_scope(scope.clone());
                    self.outputs
                        .push(Output::Out(Outbound::Scope(Arc::new(scope))));
                }
            }
        }
        self.cfg = reload::merged(&self.cfg, new);
        self.alarms.set_settings(&self.cfg.alarms);
        self.watching.clear();
        self.update_watching();
        // Machines the new config adds: their input keys are declared like the others.
        self.announce_inputs();
        self.save();
        self.log(Log::Reloaded {
            path: path.to_path_buf(),
            machines: self.cfg.machine_ids(),
        });
        true
    }

    /// The periods of the shell's timers (tick, status, snapshot), s.
    pub fn periods(&self) -> (f64, f64, f64) {
        (
            self.cfg.tick_period_s,
            self.cfg.status_period_s,
            self.cfg.snapshot_period_s,
        )
    }

    /// The end: input is refused from here on, the final status goes out and the
    /// state is saved.
    pub fn close(&mut self) {
        self.closed = true;
        self.publish_status();
        self.save();
        self.persist_alarms();
    }
}

#[cfg(test)]
pub(crate) mod tests;
