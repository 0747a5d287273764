//! Monitors that each hold some of the machines of one replay (`replay --threads`),
//! brought back together at the end. Machines never interact inside the Monitor, so
//! a machine's events do not depend on which shard ran it; only the whole-Monitor
//! counters are shared, and they add up.

use super::Monitor;
use super::predict::Predictor;

impl Monitor {
    /// Hands the Monitor the rotor model of `machine` (a shard receives a machine's
    /// predictor with its first sample).
    pub fn insert_predictor(&mut self, machine: &str, predictor: Box<dyn Predictor>) {
        self.predictors.insert(machine.to_string(), predictor);
    }

    /// Takes over from `other` the machines it ran (`owned`: their state, model and
    /// counters) and adds its whole-Monitor counters to this one's. A machine of
    /// `owned` that `other` does not know is skipped.
    pub fn absorb(&mut self, mut other: Monitor, owned: &[String]) {
        for name in owned {
            if let Some(m) = other.machines.remove(name) {
                self.machines.insert(m);
            }
            if let Some(p) = other.predictors.remove(name) {
                self.predictors.insert(name.clone(), p);
            }
        }
        self.counters.accepted += other.counters.accepted;
        self.counters.rejected += other.counters.rejected;
        for (r, n) in other.counters.rejected_by_reason {
            *self.counters.rejected_by_reason.entry(r).or_default() += n;
        }
        self.learnt_probes += other.learnt_probes;
    }
}
