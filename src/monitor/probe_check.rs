//! Sensor validation applied to a machine: every accepted sample of a running machine
//! goes through its probe's validator (`sensor.rs`). A fault makes the probe suspect:
//! a frozen or dead span is forgotten from its history, a jump restarts its history,
//! its later samples stay out of the history and the probe out of the fit, and a
//! `data_quality` event with reason `probe_suspect` says what was seen. Plausible
//! samples again give `probe_healthy`. Both events are rate-limited per probe like the
//! other data-quality events. A one-probe step is judged against the other probe of
//! the same bearing (`bearing` in the machine file): only a step the partner does not
//! show is a probe fault.

use super::event::{Event, EventReason};
use super::machine::MachineState;
use super::quality;
use super::sensor::{self, Observation, Seen, Suspect, SuspectReason};
use super::time::secs;
use num_complex::Complex64;

use crate::sample::{StampNs, Vector1X};

/// A partner moved less than this many of its own sigmas across the step...
const PARTNER_PUT_SIGMA: f64 = 4.0;
/// ... and less than this fraction of the step: it stayed put.
const PARTNER_PUT_FRACTION: f64 = 0.25;

/// Validates sample `v` of probe `pi` (`screened`: the outlier screen set it aside;
/// `steady`: the machine runs steadily at speed); events go to `evs`, rate-limited per
/// `interval_s`. Returns whether the probe became suspect with it.
#[allow(clippy::too_many_arguments)] // one sample's facts, each of them used
pub(super) fn check(
    m: &mut MachineState,
    pi: usize,
    v: &Vector1X,
    y: Complex64,
    screened: bool,
    steady: bool,
    interval_s: f64,
    evs: &mut Vec<Event>,
) -> bool {
    let Some(seg_start) = m.operating.segment.as_ref().map(|s| s.start_ns) else {
        return false; // stopped: nothing to validate against
    };
    if m.probes[pi].out_of_service {
        return false; // out of service (service.rs): not in the fit, nothing to judge
    }
    let obs = Observation {
        stamp_ns: v.stamp_ns,
        amplitude_um_pp: v.amplitude_um_pp,
        phase_lag_deg: v.phase_lag_deg,
        y,
        screened,
        steady,
        segment_start_ns: seg_start,
    };
    let cfg = &m.config.sensor;
    let p = &mut m.probes[pi];
    match p.sensor.observe(&obs, cfg, p.suspect.is_some()) {
        Seen::Fault(f) => {
            let msg = sensor::suspect_message(&m.config.machine, &p.id, &f, cfg);
            declare(
                m, pi, f.reason, f.since_ns, v.stamp_ns, msg, interval_s, evs,
            );
            true
        }
        Seen::Healthy { samples } => {
            if let Some(was) = p.suspect.take() {
                let id = p.id.clone();
                let msg = sensor::healthy_message(&m.config.machine, &id, was.reason, samples);
                let key = format!("healthy:{id}");
                let r = EventReason::ProbeHealthy;
                evs.extend(quality::event(
                    m,
                    v.stamp_ns,
                    &key,
                    vec![id],
                    msg,
                    r,
                    interval_s,
                ));
            }
            false
        }
        Seen::Nothing => judge_jump(m, pi, v.stamp_ns, interval_s, evs),
    }
}

/// Makes probe `pi` suspect for `reason` seen since `since`: its frozen or dead span
/// leaves the history, a jump restarts it; the rate-limited `probe_suspect` event.
#[allow(clippy::too_many_arguments)]
fn declare(
    m: &mut MachineState,
    pi: usize,
    reason: SuspectReason,
    since: StampNs,
    stamp: StampNs,
    msg: String,
    interval_s: f64,
    evs: &mut Vec<Event>,
) {
    let seg_start = m.operating.segment.as_ref().map_or(since, |s| s.start_ns);
    let p = &mut m.probes[pi];
    p.suspect = Some(Suspect {
        reason,
        since_ns: since,
        declared_ns: stamp,
    });
    match reason {
        SuspectReason::Frozen | SuspectReason::Dead => {
            sensor::forget_since(&mut p.history, secs(since.saturating_sub(seg_start)));
        }
        SuspectReason::Jump => p.history.clear(),
        // The spikes themselves were screened out already.
        SuspectReason::Spikes => {}
    }
    let id = p.id.clone();
    let key = format!("suspect:{id}");
    let r = EventReason::ProbeSuspect;
    evs.extend(quality::event(m, stamp, &key, vec![id], msg, r, interval_s));
}

/// A pending one-probe step of `pi` judged against its bearing partner: a fault when
/// the partner stayed put across it, dropped when the partner moved too (a real
/// change of the shaft's vector) or cannot be judged (none, suspect, stale, not
/// enough data). Returns whether the probe became suspect.
fn judge_jump(
    m: &mut MachineState,
    pi: usize,
    stamp: StampNs,
    interval_s: f64,
    evs: &mut Vec<Event>,
) -> bool {
    let Some(j) = m.probes[pi].sensor.pending.as_deref().copied() else {
        return false;
    };
    let Some(qi) = partner(m, pi) else {
        m.probes[pi].sensor.settle_step();
        return false;
    };
    let q = &m.probes[qi];
    let judged = if q.suspect.is_some() || q.stale || !q.sensor.reaches_before(j.before_ns) {
        None // the partner cannot judge: drop the step
    } else {
        match q.sensor.step_between(j.before_ns, j.after_ns) {
            Some(moved) => Some(moved),
            None => return false, // the partner's samples after the step are to come
        }
    };
    let partner_id = q.id.clone();
    m.probes[pi].sensor.settle_step();
    let Some((moved, sigma)) = judged else {
        return false;
    };
    let size = j.step[0].hypot(j.step[1]);
    if moved >= PARTNER_PUT_SIGMA * sigma || moved >= PARTNER_PUT_FRACTION * size {
        return false; // the partner moved too: the shaft's vector changed
    }
    let msg = sensor::jump_message(&m.config.machine, &m.probes[pi].id, &partner_id, &j, moved);
    declare(
        m,
        pi,
        SuspectReason::Jump,
        j.after_ns,
        stamp,
        msg,
        interval_s,
        evs,
    );
    true
}

/// The other probe of probe `pi`'s bearing (configured probes only: their order in
/// `m.probes` is the configuration's).
fn partner(m: &MachineState, pi: usize) -> Option<usize> {
    let me = m.config.probes.get(pi)?;
    let bearing = me.bearing.as_deref()?;
    m.config
        .probes
        .iter()
        .enumerate()
        .position(|(i, c)| i != pi && c.bearing.as_deref() == Some(bearing))
        .filter(|&i| i < m.probes.len() && m.probes[i].id == m.config.probes[i].id)
}
