//! The alarm summary: per machine (the status's `alarms` object, the live report's
//! paragraph) and over all machines (the daemon's counts).

use std::collections::BTreeMap;

use serde::Serialize;

use super::journal::stamp_text;
use super::machine::{Ack, Hold, MachineAlarm, Shelf, is_active};
use crate::monitor::run_state::RunState;
use crate::physics::{Annunciation, Level};

/// One machine's alarm summary (status `alarms`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The spiral alarm is active: level warning or alarm.
    pub active: bool,
    /// The alarm is latched at level alarm and not acknowledged.
    pub unacknowledged: bool,
    /// Why the machine's alarm is not annunciated now (`shelved`, `suppressed`,
    /// `out_of_service`); null: annunciated.
    pub annunciation: Option<Annunciation>,
    /// The shelf, while shelved (until when, by whom, why).
    pub shelved: Option<Shelf>,
    /// The machine state suppressing the alarm (`run_up`, `coast_down`, `slow_roll`);
    /// null: not suppressed.
    pub suppressed: Option<RunState>,
    /// The machine is out of service (since when, by whom, why).
    pub out_of_service: Option<Hold>,
    /// Probes out of service, by probe id.
    pub probes_out_of_service: BTreeMap<String, Hold>,
    /// The latest acknowledgement (who, when, comment).
    pub last_acknowledgement: Option<Ack>,
    /// Longest shelf allowed, s (`[alarms] max_shelve_h`).
    pub max_shelve_s: f64,
}

impl Summary {
    /// The summary of `m` at the Monitor's `level` and acknowledgement.
    pub fn of(
        m: Option<&MachineAlarm>,
        level: Level,
        acknowledged: bool,
        max_shelve_s: f64,
    ) -> Self {
        let d = MachineAlarm::default();
        let m = m.unwrap_or(&d);
        Summary {
            active: is_active(level),
            unacknowledged: level == Level::Alarm && !acknowledged,
            annunciation: m.standing(),
            shelved: m.shelf.clone(),
            suppressed: m.suppressed_by(),
            out_of_service: m.out_of_service.clone(),
            probes_out_of_service: m.probes_out_of_service.clone(),
            last_acknowledgement: m.last_ack.clone(),
            max_shelve_s,
        }
    }

    /// One sentence for the live report.
    pub fn sentence(&self) -> String {
        let mut parts = Vec::new();
        parts.push(match (self.active, self.unacknowledged) {
            (true, true) => "active, not acknowledged".to_string(),
            (true, false) => "active".to_string(),
            (false, _) => "not active".to_string(),
        });
        if let Some(s) = &self.shelved {
            parts.push(format!(
                "shelved until {} by {} ({})",
                stamp_text(s.until_ns),
                s.operator,
                s.reason
            ));
        }
        if let Some(s) = self.suppressed {
            parts.push(format!("suppressed by the machine state ({})", s.as_str()));
        }
        if let Some(h) = &self.out_of_service {
            parts.push(format!("out of service by {} ({})", h.operator, h.reason));
        }
        for (p, h) in &self.probes_out_of_service {
            parts.push(format!(
                "probe {p} out of service by {} ({})",
                h.operator, h.reason
            ));
        }
        if let Some(a) = &self.last_acknowledgement {
            parts.push(format!(
                "last acknowledged {} by {}{}",
                stamp_text(a.stamp_ns),
                a.operator,
                a.comment
                    .as_deref()
                    .map(|c| format!(": {c}"))
                    .unwrap_or_default()
            ));
        }
        format!("Alarm: {}.", parts.join("; "))
    }
}

/// Counts over every watched machine (status `daemon.alarm_summary`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Machines whose alarm is active (warning or alarm).
    pub active: u64,
    /// Machines latched at alarm, not acknowledged.
    pub unacknowledged: u64,
    /// Machines shelved.
    pub shelved: u64,
    /// Machines suppressed by their machine state.
    pub suppressed: u64,
    /// Machines out of service.
    pub out_of_service: u64,
    /// Probes out of service, over all machines.
    pub probes_out_of_service: u64,
    /// Entries in the alarm journal.
    pub journal_entries: u64,
    /// Journal entries dropped beyond its bounds.
    pub journal_dropped: u64,
}

impl Counts {
    /// Adds one machine's summary.
    pub fn add(&mut self, s: &Summary) {
        self.active += u64::from(s.active);
        self.unacknowledged += u64::from(s.unacknowledged);
        self.shelved += u64::from(s.shelved.is_some());
        self.suppressed += u64::from(s.suppressed.is_some());
        self.out_of_service += u64::from(s.out_of_service.is_some());
        self.probes_out_of_service += s.probes_out_of_service.len() as u64;
    }
}
