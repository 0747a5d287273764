//! The alarm management in the core ([`crate::alarm`]), in the daemon's time (the
//! Monitor's clock; after a restart, before the first sample, the restored Monitor's
//! newest stamp running on in real time; the wall clock only for a fresh start before
//! any sample): every Monitor event of a
//! watched machine is marked (annunciated or why not) and its level changes journaled,
//! the machine state is followed after every sample (suppression), shelves expire in
//! the daemon's time, operator commands ([`super::Core::alarm_command`]) and
//! acknowledgements are applied and journaled, the journal is answered
//! ([`super::Core::journal`]), and what changed is handed to the shell to persist
//! ([`super::Output::Alarms`]).

pub use crate::alarm::JournalQuery;
use crate::alarm::{At, Entry, command};

use super::super::limits::{LOG_FIELD_CHARS, clip};
use super::{Log, Now, Output};

/// Most journal entries one query answers per machine.
pub const MAX_JOURNAL_REPLY: usize = 10_000;

impl super::Core {
    /// The time of a call into the alarm management: the daemon's time (the Monitor's
    /// clock, or the wall clock before the first sample) and the wall clock.
    pub(super) fn alarm_time(&self, now: Now) -> At {
        let resumed = self.resumed.and_then(|(t, at)| {
            let since = now.mono.saturating_duration_since(at?).as_nanos();
            Some(t.saturating_add(since.min(i64::MAX as u128) as i64))
        });
        At {
            stamp_ns: self.now_ns(now).or(resumed).unwrap_or(now.wall_ns),
            wall_ns: now.wall_ns,
        }
    }

    /// Starts the restored Monitor's time at the first call after a restart.
    pub(super) fn anchor(&mut self, now: Now) {
        if let Some((_, at @ None)) = &mut self.resumed {
            *at = Some(now.mono);
        }
    }

    /// Marks the events the Monitor emitted since the last call.
    pub(super) fn annotate(&mut self, now: Now) {
        if self.observed >= self.events.len() {
            return;
        }
        let at = self.alarm_time(now);
        for i in self.observed..self.events.len() {
            if self.knows(&self.events[i].machine) {
                self.alarms.observe(&mut self.events[i], at);
            }
        }
        self.observed = self.events.len();
    }

    /// Follows the machine state of `machine` after a sample (suppression), then marks
    /// the events of that sample.
    pub(super) fn track_state(&mut self, machine: &str, now: Now) {
        if let Some(rs) = self.monitor.run_state(machine)
            && !self
                .alarms
                .machine(machine)
                .is_some_and(|m| m.run_state == Some(rs))
        {
            // A watched machine only: the book is bounded by the Monitor's machines.
            let (level, ack) = self.monitor.level_of(machine).unwrap_or_default();
            let at = self.alarm_time(now);
            let again = self.alarms.machine_state(machine, rs, level, ack, at);
            self.events.extend(again);
        }
        self.annotate(now);
    }

    /// Ends the shelves due now; their still-active alarms are announced again.
    pub(super) fn expire_shelves(&mut self, now: Now) {
        let at = self.alarm_time(now);
        let monitor = &self.monitor;
        let again = self.alarms.expire(at, |m| monitor.level_of(m));
        for e in &again {
            self.log(Log::Alarm {
                machine: e.machine.clone(),
                action: "shelf_expired",
                operator: crate::alarm::DAEMON.into(),
                detail: "the shelf ran out; the alarm is announced again".into(),
            });
        }
        self.events.extend(again);
    }

    /// Makes the Monitor leave the probes the alarm book holds out of service out of
    /// its fits (and take the others back): after a command, at start (the restored
    /// alarm state), after a reload and when the Monitor learnt probes. Cheap (the
    /// probes of the watched machines); applying a flag again changes nothing.
    pub(super) fn sync_probe_holds(&mut self) {
        for machine in &self.watching {
            let held = self.alarms.machine(machine);
            for p in self.monitor.probe_ids(machine) {
                let out = held.is_some_and(|h| h.probes_out_of_service.contains_key(&p));
                self.monitor.set_probe_out_of_service(machine, &p, out);
            }
        }
    }

    /// Hands what the alarm management changed to the shell.
    pub(super) fn persist_alarms(&mut self) {
        if let Some(p) = self.alarms.take_persist() {
            self.outputs.push(Output::Alarms(p));
        }
    }

    /// Sets the time and who of an acknowledgement the Monitor took in the journal.
    pub(super) fn journal_ack(
        &mut self,
        machine: &str,
        operator: &str,
        comment: Option<&str>,
        now: Now,
    ) {
        let at = self.alarm_time(now);
        let level = self
            .monitor
            .level_of(machine)
            .map(|l| l.0)
            .unwrap_or_default();
        self.alarms
            .acknowledged(machine, operator, comment, level, at);
    }

    /// An operator's command (`body`: the JSON of [`crate::alarm::command`]) for
    /// `machine`: the journal entry it made, or why it was refused (one sentence,
    /// journaled and logged). None: this daemon does not watch the machine (another
    /// daemon may; it stays silent).
    pub fn alarm_command(
        &mut self,
        machine: &str,
        body: &[u8],
        now: Now,
    ) -> Option<Result<Entry, String>> {
        if !self.knows(machine) {
            return None;
        }
        self.anchor(now);
        let at = self.alarm_time(now);
        let result = if !self.cmd_limits.allow_at(machine, now.mono) {
            Err(format!(
                "too many alarm commands for {machine}; try again in a few seconds."
            ))
        } else {
            match command::parse(body) {
                Err(r) => {
                    self.alarms.refused(machine, &r, at);
                    Err(r.why)
                }
                Ok(req) => {
                    let probes = self.monitor.probe_ids(machine);
                    let (level, ack) = self.monitor.level_of(machine).unwrap_or_default();
                    let operator = req.operator().to_string();
                    match self.alarms.command(machine, req, &probes, level, ack, at) {
                        Ok((entry, again)) => {
                            if entry.probe.is_some() {
                                self.sync_probe_holds();
                            }
                            self.log(Log::Alarm {
                                machine: machine.to_string(),
                                action: entry.action.as_str(),
                                operator: operator.clone(),
                                detail: entry_detail(&entry),
                            });
                            self.events.extend(again);
                            Ok(entry)
                        }
                        Err(why) => Err(why),
                    }
                }
            }
        };
        if let Err(why) = &result {
            self.log(Log::AlarmRefused {
                machine: clip(machine, LOG_FIELD_CHARS),
                why: clip(why, 4 * LOG_FIELD_CHARS),
            });
        }
        self.flush_events(now);
        self.persist_alarms();
        Some(result)
    }

    /// The journal entries of every machine matching `machine` (an id, or `*`): the
    /// watched machines and those the journal names, each with its entries as JSON
    /// lines (possibly none).
    pub fn journal(&self, machine: &str, q: JournalQuery) -> Vec<(String, String)> {
        let mut ids: std::collections::BTreeSet<String> =
            self.alarms.journal().machines().into_iter().collect();
        ids.extend(self.watching.iter().cloned());
        let limit = q.limit.unwrap_or(MAX_JOURNAL_REPLY).min(MAX_JOURNAL_REPLY);
        ids.into_iter()
            .filter(|m| machine == "*" || m == machine)
            .map(|m| {
                let mut text = String::new();
                for e in self.alarms.journal().query(Some(&m), q.since_ns, limit) {
                    text.push_str(&serde_json::to_string(e).unwrap_or_default());
                    text.push('\n');
                }
                (m, text)
            })
            .collect()
    }
}

/// What a command did, for the log line.
fn entry_detail(e: &Entry) -> String {
    let mut s = String::new();
    if let Some(p) = &e.probe {
        s.push_str(&format!("probe {p}; "));
    }
    if let Some(u) = e.until_ns {
        s.push_str(&format!("until {}; ", crate::alarm::stamp_text(u)));
    }
    if let Some(r) = &e.reason {
        s.push_str(r);
    }
    clip(s.trim_end_matches("; "), 4 * LOG_FIELD_CHARS)
}

#[cfg(test)]
mod tests {
    use std::time::Instant;

    use super::super::tests::{WALL, at, core};
    use super::*;
    use crate::alarm::Action;
    use crate::daemon::transport::Inbound;

    #[test]
    fn commands_are_applied_journaled_and_persisted_or_refused_in_one_sentence() {
        let mut c = core();
        let t0 = Instant::now();
        let m = c.cfg().machine_ids()[0].clone();
        assert!(
            c.alarm_command("nobody", b"{}", at(t0, 0.0)).is_none(),
            "silent about a machine it does not watch"
        );
        let r = c.alarm_command(
            &m,
            br#"{"action":"shelve","for_s":60,"operator":"ann"}"#,
            at(t0, 0.0),
        );
        assert_eq!(r, Some(Err("shelving needs a reason.".to_string())));
        let e = c
            .alarm_command(
                &m,
                br#"{"action":"shelve","for_s":60,"reason":"work","operator":"ann"}"#,
                at(t0, 1.0),
            )
            .unwrap()
            .unwrap();
        assert_eq!(e.action, Action::Shelved);
        // Before any sample the daemon's time is the wall clock.
        assert_eq!(e.stamp_ns, WALL + 1_000_000_000);
        assert_eq!(e.until_ns, Some(WALL + 61_000_000_000));
        assert!(c.outputs().any(|o| matches!(o, Output::Alarms(_))));
        // An old-style acknowledgement (nobody named, no comment) is taken as before;
        // with nothing in alarm there is nothing to journal.
        c.input(
            Inbound::Ack {
                machine: m.clone(),
                stamp_ns: None,
                by: None,
                comment: None,
            },
            at(t0, 2.0),
        );
        let j = c.journal(&m, JournalQuery::default());
        assert_eq!(j.len(), 1);
        let lines: Vec<&str> = j[0].1.lines().collect();
        assert_eq!(lines.len(), 2);
        assert!(lines[0].contains("\"action\":\"refused\""), "{}", lines[0]);
        // The tick after the shelf's end lifts it (journaled by the daemon).
        c.tick(at(t0, 70.0));
        let j = c.journal(&m, JournalQuery::default());
        assert!(j[0].1.contains("shelf_expired"), "{}", j[0].1);
        let st = c.statuses();
        assert_eq!(st[0].json["alarms"]["shelved"], serde_json::Value::Null);
        assert_eq!(st[0].json["daemon"]["alarm_summary"]["journal_entries"], 3);
    }
}
