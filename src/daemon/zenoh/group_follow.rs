//! Standby honesty (rules in `docs/limits-ros2.md`): what a standby knows of the
//! leader's progress and of its own, per machine, kept free of Zenoh.
//!
//! - The leader's horizon: the latest sample stamp the leader has shown it has
//!   processed (its published status and events). A held event stamped at or before
//!   it is one the leader processed the samples of and did not publish: it is
//!   discarded, never published at a takeover.
//! - Missed samples: the leader's status says how many samples of a machine it has
//!   accepted up to its stamp; the standby's own statuses bracket its count at that
//!   stamp. When even the bracket's upper end is below the leader's count by more than
//!   it ever was, the standby has missed samples the leader took (a cut link, a
//!   process that was stopped): it says so, drops what it holds for the machine (its
//!   state no longer matches the leader's) and is not eligible to lead until its own
//!   clock has advanced by a full fit window of that machine.

use std::collections::{BTreeMap, VecDeque};

use crate::sample::StampNs;

/// Own statuses remembered per machine (to bracket the own count at a leader stamp).
const OWN_HISTORY: usize = 512;
/// Leader statuses waiting for the own clock to reach their stamp, per machine.
const LEADER_QUEUE: usize = 64;
/// Most machines followed (further machines are not compared).
const MAX_MACHINES: usize = 4096;

/// What one status report says: the latest sample stamp and the samples accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// Latest sample stamp of the machine, ns.
    pub stamp_ns: StampNs,
    /// Samples of the machine accepted by the Monitor, since its state began.
    pub accepted: u64,
}

impl Progress {
    /// The progress in a status JSON object (`stamp_ns`, `counters.accepted`).
    pub fn of_status(v: &serde_json::Value) -> Option<Progress> {
        Some(Progress {
            stamp_ns: v.get("stamp_ns")?.as_i64()?,
            accepted: v.get("counters")?.get("accepted")?.as_u64()?,
        })
    }
}

#[derive(Debug, Default)]
struct Machine {
    /// The leader's horizon, ns.
    horizon: Option<StampNs>,
    own: VecDeque<Progress>,
    leader: VecDeque<Progress>,
    /// The smallest upper bound seen of (leader count - own count) at one stamp: the
    /// offset of the two counts while in step (they began from different states).
    base: Option<i64>,
    /// Samples of this machine already reported missed (against `base`).
    counted: u64,
    /// Not eligible until the own clock reaches this stamp.
    resync_until: Option<StampNs>,
}

/// Samples of `machine` the standby missed (a lower bound).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Missed {
    /// The machine.
    pub machine: String,
    /// Samples the leader accepted that this daemon did not, at least.
    pub samples: u64,
}

/// The standby's view of the leader's progress and its own.
#[derive(Debug, Default)]
pub struct Follow {
    machines: BTreeMap<String, Machine>,
    leader: Option<String>,
    fit_window_ns: BTreeMap<String, i64>,
    default_window_ns: i64,
    /// Samples missed since the start (lower bound, every machine).
    pub missed: u64,
}

impl Follow {
    /// A view with the fit window of every configured machine, s (`default_s` for
    /// others).
    pub fn new(fit_windows_s: impl IntoIterator<Item = (String, f64)>, default_s: f64) -> Self {
        let ns = |s: f64| (s * 1e9) as i64;
        Follow {
            fit_window_ns: fit_windows_s.into_iter().map(|(m, s)| (m, ns(s))).collect(),
            default_window_ns: ns(default_s),
            ..Default::default()
        }
    }

    fn machine(&mut self, m: &str) -> Option<&mut Machine> {
        if !self.machines.contains_key(m) && self.machines.len() >= MAX_MACHINES {
            return None;
        }
        Some(self.machines.entry(m.to_string()).or_default())
    }

    /// The leader's horizon of `machine`: held events at or before it are not to be
    /// published.
    pub fn horizon(&self, machine: &str) -> Option<StampNs> {
        self.machines.get(machine).and_then(|m| m.horizon)
    }

    /// The leader published an event of `machine` stamped `stamp_ns`.
    pub fn leader_event(&mut self, machine: &str, stamp_ns: StampNs) {
        if let Some(m) = self.machine(machine) {
            m.horizon = Some(m.horizon.map_or(stamp_ns, |h| h.max(stamp_ns)));
        }
    }

    /// The leader `by` published the status `p` of `machine`.
    pub fn leader_status(&mut self, by: &str, machine: &str, p: Progress) -> Option<Missed> {
        if self.leader.as_deref() != Some(by) {
            // Another daemon's counts: nothing to compare with the old baselines.
            self.leader = Some(by.to_string());
            for m in self.machines.values_mut() {
                m.leader.clear();
                m.base = None;
                m.counted = 0;
            }
        }
        let m = self.machine(machine)?;
        m.horizon = Some(m.horizon.map_or(p.stamp_ns, |h| h.max(p.stamp_ns)));
        if m.leader.len() >= LEADER_QUEUE {
            m.leader.pop_front();
        }
        m.leader.push_back(p);
        self.compare(machine)
    }

    /// This daemon's own status `p` of `machine`.
    pub fn own_status(&mut self, machine: &str, p: Progress) -> Option<Missed> {
        let m = self.machine(machine)?;
        if m.own.back().is_some_and(|o| o.stamp_ns > p.stamp_ns) {
            // The clock went back (a restart of the machine's time line): start over.
            m.own.clear();
            m.leader.clear();
            m.base = None;
            m.counted = 0;
        }
        if m.own.len() >= OWN_HISTORY {
            m.own.pop_front();
        }
        m.own.push_back(p);
        if m.resync_until.is_some_and(|u| p.stamp_ns >= u) {
            m.resync_until = None;
        }
        self.compare(machine)
    }

    /// Compares the leader statuses the own clock has reached.
    fn compare(&mut self, machine: &str) -> Option<Missed> {
        let window = self
            .fit_window_ns
            .get(machine)
            .copied()
            .unwrap_or(self.default_window_ns);
        let m = self.machines.get_mut(machine)?;
        let mut missed = 0u64;
        while let Some(l) = m.leader.front().copied() {
            let Some(hi) = m.own.iter().find(|o| o.stamp_ns >= l.stamp_ns) else {
                break; // the own clock is not there yet
            };
            m.leader.pop_front();
            let Some(lo) = m.own.iter().rev().find(|o| o.stamp_ns <= l.stamp_ns) else {
                continue; // older than the own history: no bracket
            };
            // The own count at the leader's stamp is within [lo, hi].
            let least = l.accepted as i64 - hi.accepted as i64;
            let most = l.accepted as i64 - lo.accepted as i64;
            let base = *m.base.get_or_insert(most);
            m.base = Some(base.min(most));
            // At least `least - base` samples missed in all; report what is new.
            let total = (least - base).max(0) as u64;
            if total > m.counted {
                missed += total - m.counted;
                m.counted = total;
            }
        }
        if missed == 0 {
            return None;
        }
        self.missed += missed;
        let own = m.own.back().map_or(0, |o| o.stamp_ns);
        m.resync_until = Some(own.saturating_add(window));
        Some(Missed {
            machine: machine.to_string(),
            samples: missed,
        })
    }

    /// Whether this daemon may lead: no machine is resynchronising.
    pub fn eligible(&self) -> bool {
        self.machines.values().all(|m| m.resync_until.is_none())
    }

    /// Machines still resynchronising, with the own stamp each waits for.
    pub fn resyncing(&self) -> Vec<(String, StampNs)> {
        self.machines
            .iter()
            .filter_map(|(k, m)| m.resync_until.map(|u| (k.clone(), u)))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    fn p(t: i64, n: u64) -> Progress {
        Progress {
            stamp_ns: t * S,
            accepted: n,
        }
    }

    #[test]
    fn a_standby_in_step_with_its_leader_misses_nothing() {
        let mut f = Follow::new([("tg1".to_string(), 600.0)], 3600.0);
        // Both take 2 samples per second; statuses at other moments.
        for k in 0..100i64 {
            assert_eq!(f.own_status("tg1", p(k, 2 * k as u64)), None);
            assert_eq!(f.leader_status("a", "tg1", p(k, 2 * k as u64 + 1000)), None);
        }
        assert!(f.eligible());
        assert_eq!(f.horizon("tg1"), Some(99 * S));
        assert_eq!(f.missed, 0);
    }

    #[test]
    fn samples_the_leader_took_and_the_standby_did_not_are_counted_then_resync() {
        let mut f = Follow::new([("tg1".to_string(), 600.0)], 3600.0);
        for k in 0..10i64 {
            f.leader_status("a", "tg1", p(k, 2 * k as u64));
            f.own_status("tg1", p(k, 2 * k as u64));
        }
        // Stopped from 10 s to 40 s: the leader took 60 samples the standby never saw.
        for k in 10..40i64 {
            f.leader_status("a", "tg1", p(k, 2 * k as u64));
        }
        let m = f.own_status("tg1", p(40, 20)).expect("missed samples");
        assert_eq!(m.machine, "tg1");
        assert_eq!(
            m.samples, 58,
            "a lower bound: the own count at 39 s is not known"
        );
        assert!(!f.eligible());
        // Back in step: the bracket closes on the 60 missed; eligible after a fit
        // window of own samples.
        f.leader_status("a", "tg1", p(41, 82));
        let m = f.own_status("tg1", p(41, 22)).expect("the rest of the gap");
        assert_eq!((m.samples, f.missed), (2, 60));
        for k in 42..700i64 {
            f.leader_status("a", "tg1", p(k, 2 * k as u64));
            assert_eq!(f.own_status("tg1", p(k, 2 * k as u64 - 60)), None, "{k}");
            assert_eq!(f.eligible(), k >= 641, "{k}");
        }
        // A new leader: its counts start another baseline.
        assert_eq!(f.leader_status("b", "tg1", p(700, 5)), None);
        assert_eq!(f.own_status("tg1", p(700, 1340)), None);
    }

    #[test]
    fn the_horizon_is_the_latest_the_leader_showed() {
        let mut f = Follow::default();
        f.leader_event("tg1", 50 * S);
        f.leader_status("a", "tg1", p(40, 1));
        assert_eq!(f.horizon("tg1"), Some(50 * S));
        assert_eq!(f.horizon("tg2"), None);
        let v = serde_json::json!({"stamp_ns": 7, "counters": {"accepted": 3}});
        assert_eq!(
            Progress::of_status(&v),
            Some(Progress {
                stamp_ns: 7,
                accepted: 3
            })
        );
    }
}
