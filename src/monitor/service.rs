//! Probes out of service: an operator takes a probe out of service (alarm management,
//! in the daemon) and the Monitor leaves it out of the spiral fit and so of the
//! machine's level, the way sensor validation leaves a suspect probe out: its history
//! is emptied and its samples stay out of it (`segment::push`), so the refit finds too
//! few bins of it to take it. Its samples are still accepted and counted, its stamps
//! still followed (it does not go stale while it delivers); sensor validation skips
//! it. Back in service its history starts afresh from the next sample: what it
//! measured during the work (a probe re-mounted, a cable swapped) never enters a fit.

use super::Monitor;

impl Monitor {
    /// Takes probe `probe` of `machine` out of service (`out = true`) or returns it
    /// to service (`false`). Returns false when the Monitor knows no such probe
    /// (nothing changes). Setting the flag it already has changes nothing either, so
    /// the daemon may apply its alarm state again at any time (at start, on reload).
    pub fn set_probe_out_of_service(&mut self, machine: &str, probe: &str, out: bool) -> bool {
        let Some(p) = self
            .machines
            .get_mut(machine)
            .and_then(|m| m.probes.iter_mut().find(|p| p.id == probe))
        else {
            return false;
        };
        if p.out_of_service != out {
            p.out_of_service = out;
            p.history.clear();
        }
        true
    }

    /// Whether probe `probe` of `machine` is out of service (None: no such probe).
    pub fn probe_out_of_service(&self, machine: &str, probe: &str) -> Option<bool> {
        self.machines
            .get(machine)?
            .probes
            .iter()
            .find(|p| p.id == probe)
            .map(|p| p.out_of_service)
    }
}
