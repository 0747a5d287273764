//! Where samples are validated: finite values, credible ranges, known (or learnable)
//! machines and probes, and the stamp order per probe (duplicates, late samples, a
//! backward clock jump). Each refusal is a [`Rejection`]: its [`RejectReason`] (the
//! counter key) and one sentence naming the machine, probe, field and value.

use super::config::{MAX_ISO_CLASS_RPM, MachineConfig};
use super::event::{Event, EventReason};
use super::machine::{MachineState, ProbeState};
use super::reason::RejectReason;
use super::time::secs;
use super::{Monitor, message, quality};
use crate::sample::{OilState, StampNs, Vector1X};

/// This many consecutive late samples of one probe are taken as a backward clock jump.
pub(super) const CLOCK_JUMP_RUN: u32 = 30;

/// Longest machine or probe id learnt from the data, bytes.
const MAX_ID_LEN: usize = 64;

/// A refused sample: why (counter key) and one sentence for the operator.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Rejection {
    /// Counter key and event reason.
    pub reason: RejectReason,
    /// One sentence naming machine, probe, field and value.
    pub message: String,
}

fn reject<T>(reason: RejectReason, message: String) -> Result<T, Rejection> {
    Err(Rejection { reason, message })
}

/// An id the Monitor may learn: not empty, at most 64 bytes, no '/' (a key separator).
fn learnable_id(id: &str) -> bool {
    !id.is_empty() && id.len() <= MAX_ID_LEN && !id.contains('/')
}

/// Values of a 1X sample that no machine could accept: non-finite numbers.
pub(super) fn check_vector(v: &Vector1X) -> Result<(), Rejection> {
    if v.speed_rpm.is_finite() && v.amplitude_um_pp.is_finite() && v.phase_lag_deg.is_finite() {
        return Ok(());
    }
    reject(
        RejectReason::NonFinite,
        format!(
            "A 1X sample of {}/{} was rejected: speed_rpm, amplitude_um_pp and phase_lag_deg must be finite (got {}, {}, {}).",
            v.machine, v.probe, v.speed_rpm, v.amplitude_um_pp, v.phase_lag_deg
        ),
    )
}

/// An oil-state sample: inlet temperature finite in [-40, 200] degC, flow NaN (not
/// measured) or finite and >= 0.
pub(super) fn check_oil(o: &OilState) -> Result<(), Rejection> {
    let bad_flow = !o.flow_l_min.is_nan() && (o.flow_l_min.is_infinite() || o.flow_l_min < 0.0);
    if o.inlet_temperature_c.is_finite()
        && (-40.0..=200.0).contains(&o.inlet_temperature_c)
        && !bad_flow
    {
        return Ok(());
    }
    let reason = if o.inlet_temperature_c.is_finite() && !o.flow_l_min.is_infinite() {
        RejectReason::OutOfRange
    } else {
        RejectReason::NonFinite
    };
    reject(
        reason,
        format!(
            "An oil-state sample of {}/{} was rejected: inlet_temperature_c must be finite in [-40, 200] degC and flow_l_min NaN or >= 0 (got {}, {}).",
            o.machine, o.bearing, o.inlet_temperature_c, o.flow_l_min
        ),
    )
}

/// Largest phase lag taken, in magnitude, degrees (a million degrees, 2778 turns): any
/// real lag is wrapped, but beyond this the number says nothing about the angle (at
/// 1e300 the spacing of f64 values is far larger than a turn), so it is a broken
/// source, not a reading.
pub const MAX_PHASE_LAG_DEG: f64 = 1e6;

/// Amplitude, speed and phase lag of a 1X sample against its machine's limits
/// (`unconfigured`: the machine was learnt from the data).
fn check_range(c: &MachineConfig, unconfigured: bool, v: &Vector1X) -> Result<(), Rejection> {
    if v.phase_lag_deg.abs() > MAX_PHASE_LAG_DEG {
        return reject(
            RejectReason::OutOfRange,
            format!(
                "A 1X sample of {}/{} was rejected: phase_lag_deg {:e} is outside [-{MAX_PHASE_LAG_DEG:e}, {MAX_PHASE_LAG_DEG:e}] degrees.",
                v.machine, v.probe, v.phase_lag_deg
            ),
        );
    }
    let max_amp = c.operating.max_amplitude_um_pp;
    up_to(v, "amplitude_um_pp", v.amplitude_um_pp, max_amp, "um pp")?;
    // Twice the class; for a machine learnt from the data (class not yet known from
    // steady running) at least 1.3 x the highest ISO class, so a run-up seen first
    // never makes rated speed out of range.
    let max_speed = if unconfigured {
        (2.0 * c.speed_class_rpm.max(1000.0)).max(1.3 * MAX_ISO_CLASS_RPM)
    } else {
        2.0 * c.speed_class_rpm.max(1000.0)
    };
    up_to(v, "speed_rpm", v.speed_rpm, max_speed, "rpm")
}

/// The field `name` of 1X sample `v`, whose value is `x`, in `[0, max]` (`unit`), or
/// the sample's rejection naming the field, the value and the range.
fn up_to(v: &Vector1X, name: &str, x: f64, max: f64, unit: &str) -> Result<(), Rejection> {
    if x < 0.0 || x > max {
        return reject(
            RejectReason::OutOfRange,
            format!(
                "A 1X sample of {}/{} was rejected: {name} {x} is outside [0, {max}] {unit}.",
                v.machine, v.probe
            ),
        );
    }
    Ok(())
}

/// The index of the sample's probe in `m`, learning it on an unconfigured machine
/// (`learnt` is then incremented); range checks come first.
pub(super) fn probe_for(
    m: &mut MachineState,
    v: &Vector1X,
    max_probes: usize,
    learnt: &mut u64,
) -> Result<usize, Rejection> {
    let at = m.probe_index(&v.probe);
    check_range(&m.config, m.unconfigured, v)?;
    if let Some(i) = at {
        return Ok(i);
    }
    if !m.unconfigured {
        return reject(
            RejectReason::UnknownProbe,
            format!(
                "A 1X sample of {}/{} was rejected: probe {:?} is not configured for machine {}.",
                v.machine, v.probe, v.probe, v.machine
            ),
        );
    }
    if m.probes.len() >= max_probes || !learnable_id(&v.probe) {
        return reject(
            RejectReason::TooManyProbes,
            format!(
                "A 1X sample of {}/{} was rejected: the probe id is invalid or the machine already has {} probes.",
                v.machine, v.probe, max_probes
            ),
        );
    }
    m.probes.push(ProbeState::new(&v.probe));
    *learnt += 1;
    Ok(m.probes.len() - 1)
}

/// The stamp order of probe `pi`: a repeated stamp is a duplicate; a sample older than
/// the probe's open history bin is late, and the 30th late one in a row is a backward
/// clock jump that restarts the machine's time line (its event goes to `pending`).
pub(super) fn check_order(
    m: &mut MachineState,
    pi: usize,
    v: &Vector1X,
    pending: &mut Vec<Event>,
) -> Result<(), Rejection> {
    let stamp = v.stamp_ns;
    let Some(last) = m.probes[pi].last_stamp else {
        return Ok(());
    };
    if stamp == last {
        return reject(
            RejectReason::Duplicate,
            format!(
                "A 1X sample of {}/{} was rejected: its stamp {} repeats the previous one (duplicate).",
                v.machine, v.probe, stamp
            ),
        );
    }
    if stamp > last {
        return Ok(());
    }
    let late = match &m.operating.segment {
        Some(seg) => {
            stamp < seg.start_ns
                || !m.probes[pi]
                    .history
                    .accepts(secs(stamp.saturating_sub(seg.start_ns)))
        }
        None => true,
    };
    if !late {
        return Ok(());
    }
    if m.probes[pi].ooo_run + 1 >= CLOCK_JUMP_RUN {
        clock_jump(m, v, last, pending);
        return Ok(());
    }
    m.probes[pi].ooo_run += 1;
    reject(
        RejectReason::OutOfOrder,
        format!(
            "A 1X sample of {}/{} was rejected: its stamp {} is {:.3} s older than the probe's newest sample (out of order).",
            v.machine,
            v.probe,
            stamp,
            secs(last.saturating_sub(stamp))
        ),
    )
}

/// The source's clock went back for good: restart on its new time line instead of
/// rejecting it forever.
fn clock_jump(m: &mut MachineState, v: &Vector1X, last: StampNs, pending: &mut Vec<Event>) {
    let stamp = v.stamp_ns;
    let back_s = secs(last.saturating_sub(stamp));
    let msg = message::clock_jump(&v.machine, &v.probe, back_s, CLOCK_JUMP_RUN);
    m.reset_segment(stamp, None);
    for p in m.probes.iter_mut() {
        p.last_stamp = None;
        p.ooo_run = 0;
    }
    m.clock.latest_ns = None;
    m.clock.last_eval_ns = None;
    pending.extend(quality::event(
        m,
        stamp,
        "clock_jump",
        vec![v.probe.clone()],
        msg,
        EventReason::ClockJump,
        0.0,
    ));
}

/// Notes an accepted 1X stamp on the machine's time line and its probe (a stale probe
/// resumes, with an event to `pending`); returns the machine's newest stamp before it.
pub(super) fn note_stamp(
    m: &mut MachineState,
    pi: usize,
    v: &Vector1X,
    pending: &mut Vec<Event>,
) -> Option<StampNs> {
    let stamp = v.stamp_ns;
    m.clock.first_ns.get_or_insert(stamp);
    let prev = m.clock.latest_ns;
    m.clock.latest_ns = Some(prev.map_or(stamp, |c| c.max(stamp)));
    let p = &mut m.probes[pi];
    p.ooo_run = 0;
    if p.stale {
        p.stale = false;
        let msg = message::probe_resumed(&v.machine, &v.probe);
        let key = format!("resumed:{}", v.probe);
        pending.extend(quality::event(
            m,
            stamp,
            &key,
            vec![v.probe.clone()],
            msg,
            EventReason::ProbeResumed,
            0.0,
        ));
    }
    prev
}

impl Monitor {
    /// Makes sure the machine of a sample is monitored: configured, or learnt now
    /// (model-free, at `speed_rpm`'s speed class) when `accept_unconfigured` allows it.
    pub(super) fn admit(&mut self, machine: &str, speed_rpm: f64) -> Result<(), Rejection> {
        if self.machines.contains_key(machine) {
            return Ok(());
        }
        if !self.config.accept_unconfigured {
            return reject(
                RejectReason::UnknownMachine,
                format!("Samples for machine {machine:?} were rejected: it is not configured."),
            );
        }
        let learnt = self.machines.values().filter(|m| m.unconfigured).count();
        if learnt >= self.config.max_unconfigured_machines || !learnable_id(machine) {
            return reject(
                RejectReason::TooManyMachines,
                format!(
                    "Samples for unconfigured machine {machine:?} were rejected: the id is invalid or {} unconfigured machines are already monitored.",
                    self.config.max_unconfigured_machines
                ),
            );
        }
        let cfg = MachineConfig::model_free(machine, speed_rpm);
        self.machines.insert(MachineState::new(cfg, true));
        Ok(())
    }
}
