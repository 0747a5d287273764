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
    /// Counts a rejection in the totals (a monitored machine's own counters count it
    /// too: [`MachineCounters::reject`]).
    pub(super) fn reject(&mut self, reason: RejectReason) {
        self.rejected += 1;
        *self.rejected_by_reason.entry(reason).or_default() += 1;
    }
}

impl MachineCounters {
    /// Counts a rejection of one of the machine's samples.
    pub(super) fn reject(&mut self, reason: RejectReason) {
        self.rejected += 1;
        *self.rejected_by_reason.entry(reason).or_default() += 1;
    }
}
