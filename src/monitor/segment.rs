//! Operating state and the history push: a steady-state segment starts on a speed
//! change beyond `operating.speed_tolerance_rpm`, a stop (below `min_speed_rpm`), an
//! oil step beyond `operating.oil_step_c` or a silence longer than the fit window;
//! accepted vectors are screened for single-sample outliers and binned into their
//! probe's history.

use num_complex::Complex64;

use super::config::{iso_defaults, nearest_speed_class};
use super::machine::MachineState;
use super::run_state::RunState;
use super::time::{secs, to_ns};
use crate::sample::{OilState, Phasor, StampNs, Vector1X};

/// Follows the operating state with an accepted 1X sample; `prev_clock` is the
/// machine's newest stamp before it. Returns whether a running segment started.
pub(super) fn track_speed(m: &mut MachineState, v: &Vector1X, prev_clock: Option<StampNs>) -> bool {
    let stamp = v.stamp_ns;
    let window_ns = to_ns(m.config.fit.window_s);
    let gap_reset = prev_clock.is_some_and(|c| stamp.saturating_sub(c) > window_ns);
    let running = v.speed_rpm >= m.config.min_speed();
    let tol = m.config.operating.speed_tolerance_rpm;
    let new_seg = match &m.operating.segment {
        None => running,
        Some(seg) => !running || (v.speed_rpm - seg.ref_speed_rpm).abs() > tol || gap_reset,
    };
    if new_seg {
        m.reset_segment(stamp, running.then_some(v.speed_rpm));
    }
    learn_class(m, stamp);
    new_seg && running
}

/// An unconfigured machine learns its speed class, and the limits that follow from it
/// (ISO 20816-2 alert and danger amplitudes, the stopped speed), from steady
/// operation: once a segment has run `fit.min_fit_s` at one speed, the class is the
/// ISO class nearest its mean speed, revised on every such segment (not the first
/// sample's speed, which may be from a run-up).
fn learn_class(m: &mut MachineState, stamp: StampNs) {
    if !m.unconfigured {
        return;
    }
    let min_fit = to_ns(m.config.fit.min_fit_s);
    let Some(seg) = m.operating.segment.as_mut() else {
        return;
    };
    if seg.class_learnt || seg.speed_n == 0 || stamp.saturating_sub(seg.start_ns) < min_fit {
        return;
    }
    seg.class_learnt = true;
    let class = nearest_speed_class(seg.mean_speed());
    if class != m.config.speed_class_rpm {
        let (alert, danger) = iso_defaults(class).unwrap_or((165.0, 240.0));
        m.config.speed_class_rpm = class;
        m.config.alert_um_pp = Some(alert);
        m.config.danger_um_pp = Some(danger);
    }
}

/// Adds an accepted 1X sample of probe `pi` to the segment: its speed to the mean, its
/// phasor to the history unless the screen calls it an outlier. Returns whether it
/// was screened out.
pub(super) fn push(m: &mut MachineState, pi: usize, v: &Vector1X, y: Complex64) -> bool {
    let stamp = v.stamp_ns;
    let mut screened = false;
    if let Some(seg) = m.operating.segment.as_mut() {
        seg.speed_sum += v.speed_rpm;
        seg.speed_n += 1;
        let t = secs(stamp.saturating_sub(seg.start_ns));
        let fit = &m.config.fit;
        let p = &mut m.probes[pi];
        // Slow-roll compensation (run_state.rs; zero unless configured and learnt).
        let runout = p
            .slow_roll
            .compensation(m.config.operating.slow_roll_compensation);
        let y = y - runout;
        if let Some(last) = p.last_stamp {
            // A long gap makes the screen's recent past meaningless.
            let dt = secs(stamp.saturating_sub(last)).max(0.0);
            if p.dt_ewma_s > 0.0 && dt > 10.0 * p.dt_ewma_s {
                p.screen.clear();
            }
            p.dt_ewma_s = if p.dt_ewma_s == 0.0 {
                dt
            } else {
                p.dt_ewma_s + 0.1 * (dt.min(10.0 * p.dt_ewma_s) - p.dt_ewma_s)
            };
        }
        if p.screen.is_outlier(y, fit.outlier_sigma) {
            screened = true;
        } else if p.suspect.is_none() && !p.out_of_service {
            // A suspect probe's samples stay out of the history (sensor.rs), as do
            // those of a probe out of service (service.rs).
            p.history.push(t, y, fit.resolution_s, fit.bins_per_level);
        }
    }
    let p = &mut m.probes[pi];
    p.last_stamp = Some(p.last_stamp.map_or(stamp, |l| l.max(stamp)));
    screened
}

/// Adds the measured inputs at an accepted 1X sample (the current oil inlet
/// temperature, NaN when none is measured, and the sample's speed) to the machine's
/// input history, the fit's covariates.
pub(super) fn push_inputs(m: &mut MachineState, v: &Vector1X) {
    let Some(seg) = m.operating.segment.as_ref() else {
        return;
    };
    let t = secs(v.stamp_ns.saturating_sub(seg.start_ns));
    if !m.detect.inputs.accepts(t) {
        return;
    }
    let oil = m.operating.oil_c.unwrap_or(f64::NAN);
    let fit = &m.config.fit;
    m.detect.inputs.push(
        t,
        num_complex::Complex64::new(oil, v.speed_rpm),
        fit.resolution_s,
        fit.bins_per_level,
    );
}

/// Follows the oil state with an accepted oil sample: the oil bearing's inlet
/// temperature, and a new segment on a step beyond `operating.oil_step_c`. Returns
/// whether a segment started.
pub(super) fn track_oil(m: &mut MachineState, o: &OilState) -> bool {
    if m.config.oil_bearing.is_none() && m.unconfigured {
        m.config.oil_bearing = Some(o.bearing.clone());
    }
    if m.config.oil_bearing.as_deref() != Some(o.bearing.as_str()) {
        return false;
    }
    let t = o.inlet_temperature_c;
    m.operating.oil_c = Some(t);
    let step = m.config.operating.oil_step_c;
    let tau = m.config.operating.oil_step_window_s;
    let mut reset = None;
    if let Some(seg) = m.operating.segment.as_mut() {
        // A step is a fast change: the oil against a reference that follows it with
        // the time constant `oil_step_window_s`. A control loop's slow oscillation
        // stays within the tolerance of its follower (it is a covariate of the fit);
        // a step runs away from it.
        let dt = seg
            .oil_ref_ns
            .map_or(0.0, |last| secs(o.stamp_ns.saturating_sub(last)).max(0.0));
        seg.oil_ref_ns = Some(o.stamp_ns);
        match seg.oil_ref_c {
            None => seg.oil_ref_c = Some(t),
            Some(r) if (t - r).abs() > step => reset = Some(seg.mean_speed()),
            Some(r) => seg.oil_ref_c = Some(r + (t - r) * (1.0 - (-dt / tau).exp())),
        }
    }
    let Some(speed) = reset else {
        return false;
    };
    m.reset_segment(o.stamp_ns, Some(speed));
    if let Some(seg) = m.operating.segment.as_mut() {
        seg.oil_ref_c = Some(t);
        seg.oil_ref_ns = Some(o.stamp_ns);
    }
    true
}

/// Follows the machine state (`run_state.rs`) with an accepted 1X sample of probe
/// `pi`, and learns the probe's slow-roll vector while in slow roll (each probe learns
/// afresh when a slow roll begins). Returns whether the state changed.
pub(super) fn track_run_state(m: &mut MachineState, pi: usize, v: &Vector1X) -> bool {
    let changed = m.run.update(v.stamp_ns, v.speed_rpm, &m.config);
    if m.run.state == RunState::SlowRoll {
        if changed {
            m.probes.iter_mut().for_each(|p| p.slow_roll.restart());
        }
        let y = Phasor::from_lag(v.amplitude_um_pp, v.phase_lag_deg).0;
        m.probes[pi].slow_roll.learn(y, v.speed_rpm);
    }
    changed
}
