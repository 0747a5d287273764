//! The Monitor's counters: samples accepted and rejected by reason, in total and per
//! machine, with segments, refits, outliers and events per machine.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::reason::RejectReason;

/// Per-machine counters.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MachineCounters {
    /// Samples accepted (vectors and oil).
    pub accepted: u64,
    /// Samples rejected.
    pub rejected: u64,
    /// Rejections by reason (serialized by reason key).
    pub rejected_by_reason: BTreeMap<RejectReason, u64>,
    /// Accepted vectors screened out of the fit as single-sample outliers.
    pub outliers: u64,
    /// Steady-state segments started.
    pub segments: u64,
    /// Refits performed.
    pub fits: u64,
    /// Events emitted.
    pub events: u64,
    /// Times a probe of the machine was found suspect by sensor validation (frozen,
    /// dead, spikes, jump), whether or not the rate limit let its event out.
    #[serde(default)]
    pub probes_suspect: u64,
}

/// Counters of the whole Monitor: accepted, rejected by reason, per machine.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Samples accepted.
    pub accepted: u64,
    /// Samples rejected (by the shell through `reject`, or by the Monitor).
    pub rejected: u64,
    /// Rejections by reason key (`non_finite`, `duplicate`, `unknown_machine`, ...;
    /// the keys of [`RejectReason`]).
    pub rejected_by_reason: BTreeMap<RejectReason, u64>,
    /// Per-machine counters (known machines only).
    pub machines: BTreeMap<String, MachineCounters>,
}

impl Counters {
    /// Counts a rejection, for `machine` too when it is monitored.
    pub(super) fn reject(&mut self, machine: Option<&str>, reason: RejectReason) {
        self.rejected += 1;
        *self.rejected_by_reason.entry(reason).or_default() += 1;
        if let Some(c) = machine.and_then(|m| self.machines.get_mut(m)) {
            c.rejected += 1;
            *c.rejected_by_reason.entry(reason).or_default() += 1;
        }
    }

    /// Counts an accepted sample of `machine`; `f` updates the machine's other counters
    /// for it (segments, outliers, fits).
    pub(super) fn accept(&mut self, machine: &str, f: impl FnOnce(&mut MachineCounters)) {
        self.accepted += 1;
        if let Some(c) = self.machines.get_mut(machine) {
            c.accepted += 1;
            f(c);
        }
    }

    /// Counts `n` events emitted for `machine` (unknown machines are not counted).
    pub(super) fn events(&mut self, machine: &str, n: usize) {
        if let Some(c) = self.machines.get_mut(machine) {
            c.events += n as u64;
        }
    }
}
