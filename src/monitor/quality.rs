//! Data-quality events: the rate limit per machine and key, stale-probe detection, and
//! the events for input of machines the Monitor does not know.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::event::{Event, EventDetails, EventKind, EventReason, Level};
use super::machine::MachineState;
use super::message;
use super::time::{secs, to_ns};
use crate::sample::StampNs;

/// Bound on the data-quality rate-limit table for unknown machines.
const MAX_UNKNOWN_KEYS: usize = 256;

/// A data-quality event of machine `m`, rate-limited per key (interval in s; 0: always).
pub(super) fn event(
    m: &mut MachineState,
    stamp: StampNs,
    key: &str,
    probes: Vec<String>,
    message: String,
    reason: EventReason,
    interval_s: f64,
) -> Option<Event> {
    if !m.quality.due(key, stamp, to_ns(interval_s)) {
        return None;
    }
    Some(data_quality(
        stamp,
        m.config.machine.clone(),
        m.levels.level,
        probes,
        message,
        reason,
    ))
}

/// A data-quality event: it reports, it does not change the level (`level` is both the
/// level and the previous level).
fn data_quality(
    stamp: StampNs,
    machine: String,
    level: Level,
    probes: Vec<String>,
    message: String,
    reason: EventReason,
) -> Event {
    Event {
        stamp_ns: stamp,
        machine,
        level,
        previous_level: level,
        kind: EventKind::DataQuality,
        probes,
        measured: None,
        predicted: Vec::new(),
        time_to_danger_s: None,
        message,
        annunciation: None,
        details: EventDetails::reason(reason),
    }
}

/// Marks the probes of `m` silent for longer than `operating.stale_after_s` at `now`
/// stale, with one event each.
pub(super) fn stale_check(m: &mut MachineState, now: StampNs, evs: &mut Vec<Event>) {
    let Some(first) = m.clock.first_ns else {
        return;
    };
    let limit = to_ns(m.config.operating.stale_after_s);
    for i in 0..m.probes.len() {
        let p = &mut m.probes[i];
        // After a restore, silence counts from where input resumed.
        let last = p.last_stamp.unwrap_or(first);
        let last = m.clock.resumed_ns.map_or(last, |r| r.max(last));
        if p.stale || now.saturating_sub(last) <= limit {
            continue;
        }
        p.stale = true;
        let id = p.id.clone();
        let silent = p.last_stamp.map(|_| secs(now.saturating_sub(last)));
        let msg = message::stale_probe(&m.config.machine, &id, silent);
        let key = format!("stale:{id}");
        if let Some(ev) = event(m, now, &key, vec![id], msg, EventReason::StaleProbe, 0.0) {
            evs.push(ev);
        }
    }
}

/// Data-quality rate limit for input of machines the Monitor does not monitor, keyed
/// `machine/reason`, bounded.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct UnknownSources(BTreeMap<String, StampNs>);

impl UnknownSources {
    /// The event for a rejected input of an unknown machine (`None`: an unknown source),
    /// if one is due.
    pub fn event(
        &mut self,
        stamp: StampNs,
        machine: Option<&str>,
        probes: Vec<String>,
        reason: EventReason,
        message: String,
        interval_s: f64,
    ) -> Option<Event> {
        let name = machine.unwrap_or("unknown").to_string();
        let k = format!("{name}/{reason}");
        let interval = to_ns(interval_s);
        let due = match self.0.get(&k) {
            Some(&last) => stamp.saturating_sub(last) >= interval || stamp < last,
            None => self.0.len() < MAX_UNKNOWN_KEYS,
        };
        if !due {
            return None;
        }
        self.0.insert(k, stamp);
        Some(data_quality(
            stamp,
            name,
            Level::Normal,
            probes,
            message,
            reason,
        ))
    }
}
