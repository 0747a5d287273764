//! Alarm management for the console (ISA-18.2 / IEC 62682, EEMUA 191), pure: no IO,
//! no runtime, the time passed in ([`At`]). The daemon's sans-IO core drives it; the
//! Monitor keeps the level and its latching, this module what an operator does with the
//! alarm and whether it is annunciated:
//!
//! - **shelving** ([`command::Request::Shelve`]): an operator shelves a machine's
//!   spiral alarm for a stated time (at most `[alarms] max_shelve_h`) with a reason;
//!   it unshelves itself at expiry ([`AlarmBook::expire`]);
//! - **out of service**: a machine, or one probe, taken out of service and back, with
//!   a reason;
//! - **suppression by the machine state**: in a run-up, a coast-down and slow roll
//!   (the Monitor's machine state) the level alarm is suppressed;
//! - **acknowledgement** with operator and comment ([`AlarmBook::acknowledged`]; the
//!   Monitor does the latching);
//! - held-back events are still evaluated and recorded: only their `annunciation`
//!   field says they were not annunciated ([`crate::physics::Annunciation`]); lifting a
//!   shelf (or its expiry), a return to service and the end of a suppression announce a
//!   still-active alarm again (reason `reannounced`);
//! - **the journal** ([`journal`]): every action and every level change (who, what,
//!   when, why), bounded, as JSON lines the shell persists;
//! - **the summary** ([`summary`]): active, unacknowledged, shelved, suppressed, out of
//!   service, per machine and in all.
//!
//! The per-machine state is in `machine`; the commands as they come over the wire in
//! [`command`].

pub mod command;
pub mod journal;
mod machine;
pub mod summary;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

pub use self::command::{Refused, Request};
pub use self::journal::{
    Action, At, DAEMON, Entry, Journal, JournalQuery, JournalWrite, Restored, stamp_text,
};
use self::machine::is_level_event;
pub use self::machine::{Ack, Hold, MachineAlarm, Shelf, is_active, suppresses};
pub use self::summary::{Counts, Summary};
use crate::config::AlarmSettings;
use crate::monitor::event::{Event, EventDetails, EventKind, EventReason, SpiralDetails};
use crate::monitor::run_state::RunState;
use crate::physics::{Annunciation, Level};
use crate::sample::StampNs;

/// Format version of the persisted alarm state.
const STATE_VERSION: u32 = 1;

/// The persisted alarm state (JSON).
#[derive(Serialize, Deserialize)]
struct StateFile {
    version: u32,
    machines: BTreeMap<String, serde_json::Value>,
}

/// What the shell writes after a call: the journal's lines, the alarm state.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Persist {
    /// Lines to append to the journal file, or its new text.
    pub journal: Option<JournalWrite>,
    /// The alarm state file's new text (JSON), when it changed.
    pub state: Option<String>,
}

/// What [`AlarmBook::restore`] found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RestoreReport {
    /// The journal file.
    pub journal: Restored,
    /// Why the alarm state file could not be used (it is ignored), one sentence.
    pub state_error: Option<String>,
    /// Machines whose state was read back.
    pub machines: usize,
}

/// Every machine's alarm management state and the journal (see the module docs).
#[derive(Debug, Clone)]
pub struct AlarmBook {
    max_shelve_s: f64,
    machines: BTreeMap<String, MachineAlarm>,
    journal: Journal,
    state_dirty: bool,
    /// The earliest shelf end (None: nothing shelved).
    next_expiry: Option<StampNs>,
}

/// A duration as an operator reads it (`2 h`, `90 min`, `45 s`).
fn duration_text(s: f64) -> String {
    if s >= 3600.0 && (s / 3600.0).fract().abs() < 1e-9 {
        format!("{} h", s / 3600.0)
    } else if s >= 3600.0 {
        format!("{:.2} h", s / 3600.0)
    } else if s >= 60.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{s:.0} s")
    }
}

impl AlarmBook {
    /// An empty book under `s`.
    pub fn new(s: &AlarmSettings) -> AlarmBook {
        AlarmBook {
            max_shelve_s: s.max_shelve_s,
            machines: BTreeMap::new(),
            journal: Journal::new(s.journal_max_entries, s.journal_max_bytes),
            state_dirty: false,
            next_expiry: None,
        }
    }

    /// The book read back from its files (None: no file): the journal within the
    /// bounds, the machines' shelves, out-of-service holds, acknowledgements and latest
    /// level events. A state file that cannot be read is ignored (said in the report);
    /// a machine whose latest event cannot be read keeps the rest.
    pub fn restore(
        s: &AlarmSettings,
        journal: Option<&str>,
        state: Option<&str>,
    ) -> (AlarmBook, RestoreReport) {
        let mut b = AlarmBook::new(s);
        let mut report = RestoreReport::default();
        if let Some(text) = journal {
            let (j, r) = Journal::restore(text, s.journal_max_entries, s.journal_max_bytes);
            b.journal = j;
            report.journal = r;
        }
        if let Some(text) = state {
            match serde_json::from_str::<StateFile>(text) {
                Ok(f) if f.version == STATE_VERSION => {
                    for (id, mut v) in f.machines {
                        let m = serde_json::from_value::<MachineAlarm>(v.clone()).or_else(|_| {
                            // An event that does not read back (a NaN written as null)
                            // costs only the re-announcement's details.
                            if let Some(o) = v.as_object_mut() {
                                o.remove("last_event");
                            }
                            serde_json::from_value::<MachineAlarm>(v)
                        });
                        if let Ok(m) = m {
                            b.machines.insert(id, m);
                            report.machines += 1;
                        }
                    }
                }
                Ok(f) => {
                    report.state_error = Some(format!(
                        "the alarm state has format version {}, this build reads {STATE_VERSION}.",
                        f.version
                    ))
                }
                Err(e) => {
                    report.state_error = Some(format!("the alarm state is not readable: {e}."))
                }
            }
        }
        b.update_expiry();
        (b, report)
    }

    /// New settings (a reload): the longest shelf and the journal's bounds apply from
    /// the next command and entry on.
    pub fn set_settings(&mut self, s: &AlarmSettings) {
        self.max_shelve_s = s.max_shelve_s;
        self.journal
            .set_bounds(s.journal_max_entries, s.journal_max_bytes);
    }

    /// The journal.
    pub fn journal(&self) -> &Journal {
        &self.journal
    }

    /// One machine's state (None: nothing known of it).
    pub fn machine(&self, machine: &str) -> Option<&MachineAlarm> {
        self.machines.get(machine)
    }

    /// The summary of `machine` at the Monitor's level and acknowledgement.
    pub fn summary(&self, machine: &str, level: Level, acknowledged: bool) -> Summary {
        Summary::of(
            self.machines.get(machine),
            level,
            acknowledged,
            self.max_shelve_s,
        )
    }

    fn entry(&mut self, machine: &str) -> &mut MachineAlarm {
        if !self.machines.contains_key(machine) {
            self.machines
                .insert(machine.to_string(), MachineAlarm::default());
        }
        self.machines.get_mut(machine).expect("inserted above")
    }

    fn update_expiry(&mut self) {
        self.next_expiry = self
            .machines
            .values()
            .filter_map(|m| m.shelf.as_ref().map(|s| s.until_ns))
            .min();
    }

    /// The machine state the Monitor reports at start (a restored Monitor): taken as
    /// it is, nothing journaled.
    pub fn learn_state(&mut self, machine: &str, state: RunState) {
        self.entry(machine).run_state = Some(state);
    }

    /// Marks a Monitor event (of a watched machine): its `annunciation`; a level change
    /// is journaled; a level event is kept for a later re-announcement. Events this
    /// book made (re-announcements) pass unchanged.
    pub fn observe(&mut self, e: &mut Event, at: At) {
        if e.reason() == EventReason::Reannounced {
            return;
        }
        let m = self.entry(&e.machine);
        e.annunciation = m.annunciation(e);
        let run_state = m.run_state;
        if is_level_event(e) && e.spiral().is_some() {
            m.last_event = Some(e.clone());
            self.state_dirty = true;
        }
        if e.level != e.previous_level {
            let mut j = Entry::new(
                At {
                    stamp_ns: e.stamp_ns,
                    wall_ns: at.wall_ns,
                },
                &e.machine,
                Action::Level,
                DAEMON,
            );
            j.level = Some(e.level);
            j.previous_level = Some(e.previous_level);
            j.annunciation = e.annunciation;
            j.reason = Some(e.reason().as_str().to_string());
            j.machine_state = run_state;
            self.journal.push(j);
        }
    }

    /// The machine state the Monitor reports after a sample. Entering or leaving a
    /// suppressing state (run-up, coast-down, slow roll) is journaled; leaving it with
    /// the alarm still active (`level`) and nothing else holding it back announces it
    /// again (the returned event).
    pub fn machine_state(
        &mut self,
        machine: &str,
        state: RunState,
        level: Level,
        acknowledged: bool,
        at: At,
    ) -> Option<Event> {
        if let Some(m) = self.machines.get(machine)
            && m.run_state == Some(state)
        {
            return None;
        }
        let m = self.entry(machine);
        let before = m.suppressed_by();
        m.run_state = Some(state);
        let after = m.suppressed_by();
        match (before, after) {
            (None, Some(s)) => {
                let mut j = Entry::new(at, machine, Action::Suppressed, DAEMON);
                j.machine_state = Some(s);
                j.level = Some(level);
                j.reason = Some(format!("machine state {}", s.as_str()));
                self.journal.push(j);
                None
            }
            (Some(_), None) => {
                let mut j = Entry::new(at, machine, Action::Unsuppressed, DAEMON);
                j.machine_state = Some(state);
                j.level = Some(level);
                j.reason = Some(format!("machine state {}", state.as_str()));
                self.journal.push(j);
                self.reannounce(
                    machine,
                    level,
                    acknowledged,
                    at,
                    &format!("no longer suppressed: machine state {}", state.as_str()),
                )
            }
            _ => None,
        }
    }

    /// An acknowledgement the Monitor took: journaled with who and the comment, kept
    /// for the summary.
    pub fn acknowledged(
        &mut self,
        machine: &str,
        operator: &str,
        comment: Option<&str>,
        level: Level,
        at: At,
    ) -> Entry {
        let m = self.entry(machine);
        m.last_ack = Some(Ack {
            stamp_ns: at.stamp_ns,
            operator: operator.to_string(),
            comment: comment.map(str::to_string),
        });
        self.state_dirty = true;
        let mut j = Entry::new(at, machine, Action::Acknowledged, operator);
        j.comment = comment.map(str::to_string);
        j.level = Some(level);
        self.journal.push(j)
    }

    /// A command whose form was refused ([`command::parse`]): journaled.
    pub fn refused(&mut self, machine: &str, r: &Refused, at: At) -> Entry {
        let mut j = Entry::new(
            at,
            machine,
            Action::Refused,
            r.operator.as_deref().unwrap_or("?"),
        );
        j.requested = r.requested.clone();
        j.refusal = Some(r.why.clone());
        self.journal.push(j)
    }

    /// Applies an operator's command to `machine` (whose probes are `probes`, whose
    /// Monitor level and acknowledgement are `level`, `acknowledged`): the journal entry
    /// and, when it releases a still-active alarm, its re-announcement. Err: why it is
    /// refused, one sentence (journaled too).
    pub fn command(
        &mut self,
        machine: &str,
        req: Request,
        probes: &[String],
        level: Level,
        acknowledged: bool,
        at: At,
    ) -> Result<(Entry, Option<Event>), String> {
        match self.apply(machine, &req, probes, level, acknowledged, at) {
            Ok(r) => {
                self.state_dirty = true;
                self.update_expiry();
                Ok(r)
            }
            Err(why) => {
                self.refused(
                    machine,
                    &Refused {
                        requested: Some(req.name().to_string()),
                        operator: Some(req.operator().to_string()),
                        why: why.clone(),
                    },
                    at,
                );
                Err(why)
            }
        }
    }

    fn apply(
        &mut self,
        machine: &str,
        req: &Request,
        probes: &[String],
        level: Level,
        acknowledged: bool,
        at: At,
    ) -> Result<(Entry, Option<Event>), String> {
        let max = self.max_shelve_s;
        let m = self.entry(machine);
        let hold = |operator: &str, reason: &str| Hold {
            since_ns: at.stamp_ns,
            operator: operator.to_string(),
            reason: reason.to_string(),
        };
        let since = |h: &Hold| format!("since {}, by {}", stamp_text(h.since_ns), h.operator);
        let known = |p: &str| -> Result<(), String> {
            if probes.iter().any(|q| q == p) {
                Ok(())
            } else {
                Err(format!(
                    "{p:?} is not a probe of {machine} (its probes: {}).",
                    probes.join(", ")
                ))
            }
        };
        let (mut j, release) = match req {
            Request::Shelve {
                for_s,
                operator,
                reason,
            } => {
                if *for_s > max {
                    return Err(format!(
                        "shelving {machine} for {} is longer than the longest shelf allowed, {} ([alarms] max_shelve_h).",
                        duration_text(*for_s),
                        duration_text(max)
                    ));
                }
                let until = at.stamp_ns.saturating_add((for_s * 1e9) as i64);
                m.shelf = Some(Shelf {
                    since_ns: at.stamp_ns,
                    until_ns: until,
                    operator: operator.clone(),
                    reason: reason.clone(),
                });
                let mut j = Entry::new(at, machine, Action::Shelved, operator);
                j.until_ns = Some(until);
                j.reason = Some(reason.clone());
                (j, None)
            }
            Request::Unshelve { operator, reason } => {
                if m.shelf.take().is_none() {
                    return Err(format!("{machine} is not shelved."));
                }
                let mut j = Entry::new(at, machine, Action::Unshelved, operator);
                j.reason = reason.clone();
                (j, Some(format!("unshelved by {operator}")))
            }
            Request::OutOfService {
                probe: None,
                operator,
                reason,
            } => {
                if let Some(h) = &m.out_of_service {
                    return Err(format!(
                        "{machine} is already out of service ({}).",
                        since(h)
                    ));
                }
                m.out_of_service = Some(hold(operator, reason));
                let mut j = Entry::new(at, machine, Action::OutOfService, operator);
                j.reason = Some(reason.clone());
                (j, None)
            }
            Request::OutOfService {
                probe: Some(p),
                operator,
                reason,
            } => {
                known(p)?;
                if let Some(h) = m.probes_out_of_service.get(p) {
                    return Err(format!(
                        "probe {p} of {machine} is already out of service ({}).",
                        since(h)
                    ));
                }
                m.probes_out_of_service
                    .insert(p.clone(), hold(operator, reason));
                let mut j = Entry::new(at, machine, Action::OutOfService, operator);
                j.probe = Some(p.clone());
                j.reason = Some(reason.clone());
                (j, None)
            }
            Request::InService {
                probe: None,
                operator,
                reason,
            } => {
                if m.out_of_service.take().is_none() {
                    return Err(format!("{machine} is not out of service."));
                }
                let mut j = Entry::new(at, machine, Action::InService, operator);
                j.reason = reason.clone();
                (j, Some(format!("returned to service by {operator}")))
            }
            Request::InService {
                probe: Some(p),
                operator,
                reason,
            } => {
                // The latest level event was held back by this probe's hold alone: its
                // alarm is released with it.
                let held = |m: &MachineAlarm| {
                    m.last_event
                        .as_ref()
                        .is_some_and(|e| m.annunciation(e) == Some(Annunciation::OutOfService))
                };
                let was_held = held(m);
                if m.probes_out_of_service.remove(p).is_none() {
                    return Err(format!("probe {p} of {machine} is not out of service."));
                }
                let released = was_held && !held(m);
                let mut j = Entry::new(at, machine, Action::InService, operator);
                j.probe = Some(p.clone());
                j.reason = reason.clone();
                (
                    j,
                    released.then(|| format!("probe {p} returned to service by {operator}")),
                )
            }
        };
        j.level = Some(level);
        let j = self.journal.push(j);
        let e = release.and_then(|why| self.reannounce(machine, level, acknowledged, at, &why));
        Ok((j, e))
    }

    /// Ends the shelves due at `at` (journaled by the daemon) and announces the alarms
    /// they held back that are still active (`level_of`: the Monitor's level and
    /// acknowledgement of a machine).
    pub fn expire(
        &mut self,
        at: At,
        level_of: impl Fn(&str) -> Option<(Level, bool)>,
    ) -> Vec<Event> {
        if self.next_expiry.is_none_or(|t| t > at.stamp_ns) {
            return Vec::new();
        }
        let due: Vec<String> = self
            .machines
            .iter()
            .filter(|(_, m)| m.shelf.as_ref().is_some_and(|s| s.until_ns <= at.stamp_ns))
            .map(|(k, _)| k.clone())
            .collect();
        let mut out = Vec::new();
        for id in due {
            let Some(s) = self.entry(&id).shelf.take() else {
                continue;
            };
            let (level, ack) = level_of(&id).unwrap_or_default();
            let mut j = Entry::new(at, &id, Action::ShelfExpired, DAEMON);
            j.until_ns = Some(s.until_ns);
            j.level = Some(level);
            j.reason = Some(format!(
                "the shelf by {} ({}) ran out at {}",
                s.operator,
                s.reason,
                stamp_text(s.until_ns)
            ));
            self.journal.push(j);
            out.extend(self.reannounce(&id, level, ack, at, "the shelf expired"));
        }
        self.state_dirty = true;
        self.update_expiry();
        out
    }

    /// The re-announcement of a still-active alarm that nothing holds back any more:
    /// the latest level event again (or, without one, the level alone), stamped now,
    /// reason `reannounced`; journaled.
    fn reannounce(
        &mut self,
        machine: &str,
        level: Level,
        acknowledged: bool,
        at: At,
        why: &str,
    ) -> Option<Event> {
        if !is_active(level) {
            return None;
        }
        let m = self.machines.get(machine)?;
        if m.standing().is_some() {
            return None;
        }
        let mut e = match &m.last_event {
            Some(e) if e.level == level => e.clone(),
            _ => bare_event(machine, level),
        };
        let was = std::mem::take(&mut e.message);
        e.stamp_ns = at.stamp_ns;
        e.previous_level = level;
        e.annunciation = None;
        e.details.reason = EventReason::Reannounced;
        if let Some(d) = e.details.spiral.as_mut() {
            d.acknowledged = acknowledged;
            d.changes.clear();
        }
        e.message = if was.is_empty() {
            format!("{machine} is still at level {} ({why}).", level.as_str())
        } else {
            format!(
                "{machine} is still at level {} ({why}); announced again: {was}",
                level.as_str()
            )
        };
        let mut j = Entry::new(at, machine, Action::Reannounced, DAEMON);
        j.level = Some(level);
        j.reason = Some(why.to_string());
        self.journal.push(j);
        Some(e)
    }

    /// What to write since the last call (None: nothing changed).
    pub fn take_persist(&mut self) -> Option<Persist> {
        let journal = self.journal.take_write();
        let state = std::mem::take(&mut self.state_dirty).then(|| self.state_text());
        (journal.is_some() || state.is_some()).then_some(Persist { journal, state })
    }

    /// The alarm state file's text (JSON): every machine with something to keep.
    pub fn state_text(&self) -> String {
        let machines = self
            .machines
            .iter()
            .filter(|(_, m)| {
                m.shelf.is_some()
                    || m.out_of_service.is_some()
                    || !m.probes_out_of_service.is_empty()
                    || m.last_ack.is_some()
                    || m.last_event.is_some()
            })
            .filter_map(|(k, m)| Some((k.clone(), serde_json::to_value(m).ok()?)))
            .collect();
        serde_json::to_string(&StateFile {
            version: STATE_VERSION,
            machines,
        })
        .expect("the alarm state serialises")
    }
}

/// A level event of `machine` at `level` with nothing more known (a re-announcement
/// when the latest event was lost).
fn bare_event(machine: &str, level: Level) -> Event {
    Event {
        stamp_ns: 0,
        machine: machine.to_string(),
        level,
        previous_level: level,
        kind: EventKind::Spiral,
        probes: Vec::new(),
        measured: None,
        predicted: Vec::new(),
        time_to_danger_s: None,
        message: String::new(),
        annunciation: None,
        details: EventDetails {
            reason: EventReason::Reannounced,
            spiral: Some(SpiralDetails {
                condition: level,
                ..SpiralDetails::default()
            }),
            vector_change: None,
        },
    }
}

#[cfg(test)]
mod tests;
