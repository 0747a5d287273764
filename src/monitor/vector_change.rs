//! Vector-change events: a step or a drift of the 1X vectors, told for what it is
//! ("a step, not a spiral"), like the 1X acceptance-region alarms of plant monitoring
//! systems. They never change the level. At most one per machine per
//! `change.report_interval_s`; what is held back is told, summed, with the next:
//!
//! - a **step** is told when the change point is declared (about a minute after it),
//!   with each probe's jump;
//! - a **drift** is told when the fitted current vector of some probe has moved
//!   `change.report_drift_um_pp` from where it was when a change was last told (or
//!   first fitted in the segment) while the trend shows no spiral. While a spiral is
//!   seen the references follow the vector: its motion is the spiral's.

use num_complex::Complex64;

use super::detect::{Reference, size_and_lag};
use super::event::{
    ChangeShape, Event, EventDetails, EventKind, EventReason, ProbeChange, VectorChange,
};
use super::machine::MachineState;
use super::message;
use super::time::{secs, to_ns};
use crate::sample::StampNs;

/// Whether a vector-change event of `m` may go out at `now`.
fn due(m: &MachineState, now: StampNs) -> bool {
    let interval = to_ns(m.config.change.report_interval_s);
    m.detect
        .last_report_ns
        .is_none_or(|t| now < t || now.saturating_sub(t) >= interval)
}

/// The event of a vector change of `m` at `now`.
fn event(m: &mut MachineState, now: StampNs, change: VectorChange) -> Event {
    m.detect.last_report_ns = Some(now);
    m.detect.vector_changes += 1;
    let message = match change.shape {
        ChangeShape::Step => message::vector_step(&change.probes, change.at_ns),
        ChangeShape::Drift => message::vector_drift(&change.probes, change.over_s),
    };
    let level = m.levels.level;
    Event {
        stamp_ns: now,
        machine: m.config.machine.clone(),
        level,
        previous_level: level,
        kind: EventKind::VectorChange,
        probes: change.probes.iter().map(|p| p.probe.clone()).collect(),
        measured: None,
        predicted: Vec::new(),
        time_to_danger_s: None,
        message,
        annunciation: None,
        details: EventDetails {
            reason: EventReason::VectorChange,
            spiral: None,
            vector_change: Some(change),
        },
    }
}

/// Per-probe changes, largest first (ties by probe id).
fn changes(list: impl IntoIterator<Item = (String, Complex64)>) -> Vec<ProbeChange> {
    let mut out: Vec<ProbeChange> = list
        .into_iter()
        .map(|(probe, d)| {
            let (size_um_pp, angle_deg) = size_and_lag(d);
            ProbeChange {
                probe,
                size_um_pp,
                angle_deg,
            }
        })
        .collect();
    out.sort_by(|a, b| {
        b.size_um_pp
            .total_cmp(&a.size_um_pp)
            .then(a.probe.cmp(&b.probe))
    });
    out
}

/// A change point of `m` at `at_ns` (declared at `now`) with each probe's jump (um
/// pp, lead convention): noted, and told when the rate limit allows.
pub(super) fn step(
    m: &mut MachineState,
    now: StampNs,
    at_ns: StampNs,
    jumps: Vec<(String, Complex64)>,
    events: &mut Vec<Event>,
) {
    m.detect.last_change_ns = Some(at_ns);
    m.detect.hold_until_ns = Some(now.saturating_add(to_ns(m.config.change.hold_s)));
    m.detect.change_points += 1;
    if !due(m, now) {
        // Told with the next report, as the net change since the references.
        m.detect.stepped_since_reference = true;
        return;
    }
    let change = VectorChange {
        shape: ChangeShape::Step,
        at_ns,
        over_s: secs(now.saturating_sub(at_ns)).max(0.0),
        probes: changes(jumps),
    };
    events.push(event(m, now, change));
    // The references are set again from the first fit after the step.
    m.detect.references.clear();
    m.detect.stepped_since_reference = false;
}

/// After a refit: the fitted current vector of each probe against its reference; a
/// drift (or the net change of held-back steps) told when it is large enough and the
/// rate limit allows.
pub(super) fn drift(m: &mut MachineState, now: StampNs, events: &mut Vec<Event>) {
    let Some(f) = m.fit.finding.as_ref() else {
        return;
    };
    let spiral = m.detect.trend.spiral_seen();
    let mut moved: Vec<(String, Complex64)> = Vec::new();
    let mut since = now;
    for p in &f.fits {
        let x = Complex64::new(p.x_now_um_pp[0], p.x_now_um_pp[1]);
        match m.detect.references.iter_mut().find(|r| r.probe == p.probe) {
            Some(r) if spiral => {
                r.vector_um_pp = [x.re, x.im];
                r.since_ns = now;
            }
            Some(r) => {
                let d = x - Complex64::new(r.vector_um_pp[0], r.vector_um_pp[1]);
                since = since.min(r.since_ns);
                moved.push((p.probe.clone(), d));
            }
            None => m.detect.references.push(Reference {
                probe: p.probe.clone(),
                vector_um_pp: [x.re, x.im],
                since_ns: now,
            }),
        }
    }
    let threshold = m.config.change.report_drift_um_pp;
    if spiral || !moved.iter().any(|(_, d)| d.norm() >= threshold) || !due(m, now) {
        return;
    }
    let shape = if m.detect.stepped_since_reference {
        ChangeShape::Step
    } else {
        ChangeShape::Drift
    };
    let at_ns = match shape {
        ChangeShape::Step => m.detect.last_change_ns.unwrap_or(since),
        ChangeShape::Drift => since,
    };
    let change = VectorChange {
        shape,
        at_ns,
        over_s: secs(now.saturating_sub(since)).max(0.0),
        probes: changes(moved),
    };
    events.push(event(m, now, change));
    let fits: Vec<(String, [f64; 2])> = f_vectors(m);
    for (probe, v) in fits {
        if let Some(r) = m.detect.references.iter_mut().find(|r| r.probe == probe) {
            r.vector_um_pp = v;
            r.since_ns = now;
        }
    }
    m.detect.stepped_since_reference = false;
}

/// The fitted current vector of every probe of `m`'s finding.
fn f_vectors(m: &MachineState) -> Vec<(String, [f64; 2])> {
    m.fit
        .finding
        .as_ref()
        .map(|f| {
            f.fits
                .iter()
                .map(|p| (p.probe.clone(), p.x_now_um_pp))
                .collect()
        })
        .unwrap_or_default()
}
