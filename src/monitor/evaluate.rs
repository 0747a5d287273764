//! Where the spiral is assessed and compared with the model. One evaluation of a
//! machine: stale probes, the model's thermal eigenvalues when the operating point
//! moved, the refit of the shared spiral over the fit window ([`super::fit`]), its
//! assessment (growth interval, rotation, time to danger: a [`Finding`]), the
//! comparison with each hot-spot candidate (best candidate, p and q identified), and
//! the level logic ([`super::levels`]) with the events it calls for.

use num_complex::Complex64;

use super::event::{
    Direction, Event, EventDetails, EventKind, EventReason, Level, Predicted, SpiralDetails, Trend,
};
use super::finding::Finding;
use super::levels::LevelInputs;
use super::machine::{Comparison, MachineState};
use super::predict::{CandidateMatch, CandidatePattern, PredictError, Predictor};
use super::{diagnosis, message, quality, refit, vector_change};
use crate::sample::{StampNs, rad_s_to_rpm};
use crate::solve::shape;

/// What one evaluation produced.
pub(super) struct Evaluation {
    /// Events, in emission order.
    pub events: Vec<Event>,
    /// A refit was attempted (enough data in the window).
    pub fitted: bool,
}

/// Refit, predict and run the level logic for machine `m` at `now`; `scratch` the
/// refit's reusable buffers, `dq_interval_s` the data-quality rate limit.
pub(super) fn evaluate(
    m: &mut MachineState,
    pred: Option<&mut Box<dyn Predictor>>,
    scratch: &mut refit::Scratch,
    dq_interval_s: f64,
    now: StampNs,
) -> Evaluation {
    let mut pred: Option<&mut (dyn Predictor + 'static)> = pred.map(|b| &mut **b);
    let mut events = Vec::new();
    m.clock.last_eval_ns = Some(now);
    quality::stale_check(m, now, &mut events);
    update_predictions(m, pred.as_deref_mut(), dq_interval_s, now, &mut events);
    let fitted = refit::refit(m, scratch, now, &mut events);
    compare(m, pred.as_deref_mut());
    update_advice(m, pred);
    level_step(m, now, &mut events);
    vector_change::drift(m, now, &mut events);
    Evaluation { events, fitted }
}

/// The model's thermal eigenvalues when the operating point moved beyond the
/// prediction tolerances (none while stopped); a model error gives a rate-limited
/// `model_error` event.
fn update_predictions(
    m: &mut MachineState,
    pred: Option<&mut (dyn Predictor + 'static)>,
    dq_interval_s: f64,
    now: StampNs,
    events: &mut Vec<Event>,
) {
    // No operating point while stopped or in a transient (run-up, coast-down, slow
    // roll): no thermal eigenvalue either, so no advisory from a speed passed through.
    let steady = m.operating.segment.is_some() && m.run.state.allows_spiral_fit();
    if !steady && !m.model.predictions.is_empty() {
        m.model.predictions.clear();
        m.model.patterns.clear();
        m.model.clamped.clear();
        m.model.predicted_at = None;
    }
    let (Some(pred), Some(speed), true) = (pred, m.speed_rpm(), steady) else {
        return;
    };
    let oil = m.operating.oil_c;
    let op = &m.config.operating;
    let moved = match m.model.predicted_at {
        None => true,
        Some((s0, o0)) => {
            (speed - s0).abs() > op.predict_speed_tolerance_rpm
                || match (oil, o0) {
                    (Some(a), Some(b)) => (a - b).abs() > op.predict_oil_tolerance_c,
                    (None, None) => false,
                    _ => true,
                }
        }
    };
    if !moved {
        // A critical speed still being searched for (or none in range: the answer is
        // then cached and asking costs nothing).
        if m.model.critical.is_none()
            && let Some((s0, o0)) = m.model.predicted_at
            && let Ok(c) = pred.nearest_critical_speed(s0, o0)
        {
            m.model.critical = c;
        }
        // Predictions without patterns (a state saved before the Monitor compared
        // shapes): ask for the patterns of the same operating point again. A predictor
        // without probe positions answers at once with none.
        if m.model.patterns.is_empty()
            && !m.model.predictions.is_empty()
            && let Some((s0, o0)) = m.model.predicted_at
            && let Ok(mut patterns) = pred.patterns(s0, o0)
        {
            if !m.config.hot_spots.is_empty() {
                patterns.retain(|c| m.config.hot_spots.contains(&c.hot_spot));
            }
            m.model.patterns = patterns;
        }
        return;
    }
    m.model.predicted_at = Some((speed, oil));
    m.model.identified_s = None;
    m.model.clamped = pred.clamped(speed, oil);
    let both = pred
        .predict(speed, oil)
        .and_then(|list| Ok((list, pred.patterns(speed, oil)?)));
    // The nearest critical speed: a model that searches in the background answers
    // None until it is done (asked again below while it is None).
    let critical = pred.nearest_critical_speed(speed, oil);
    match both {
        Ok((mut list, mut patterns)) => {
            if !m.config.hot_spots.is_empty() {
                list.retain(|c| m.config.hot_spots.contains(&c.hot_spot));
                patterns.retain(|c| m.config.hot_spots.contains(&c.hot_spot));
            }
            m.model.predictions = list;
            m.model.patterns = patterns;
        }
        Err(e) => {
            m.model.predictions.clear();
            m.model.patterns.clear();
            model_error(m, now, speed, &e, dq_interval_s, events);
        }
    }
    match critical {
        Ok(c) => m.model.critical = c,
        Err(e) => {
            m.model.critical = None;
            model_error(m, now, speed, &e, dq_interval_s, events);
        }
    }
}

/// A `model_error` notice (rate limited like every data-quality notice).
fn model_error(
    m: &mut MachineState,
    now: StampNs,
    speed: f64,
    e: &PredictError,
    dq_interval_s: f64,
    events: &mut Vec<Event>,
) {
    let msg = message::model_error(&m.config.machine, speed, e);
    events.extend(quality::event(
        m,
        now,
        "model_error",
        Vec::new(),
        msg,
        EventReason::ModelError,
        dq_interval_s,
    ));
}

/// The fitted per-probe spiral radii B of a finding, by probe id (um pp). For a fit
/// too short to separate B from the fixed point (a drift) the velocities `v = s B`
/// stand in: they share the one exponent s, so their pattern across the probes is
/// B's up to a common factor, which the shape correlation ignores.
fn fitted_radii(f: &Finding) -> Vec<(&str, Complex64)> {
    let all_b = f.fits.iter().all(|p| p.b_um_pp.is_some());
    f.fits
        .iter()
        .map(|p| {
            let [re, im] = if all_b {
                p.b_um_pp.unwrap_or(p.velocity_um_pp_per_s)
            } else {
                p.velocity_um_pp_per_s
            };
            (p.probe.as_str(), Complex64::new(re, im))
        })
        .collect()
}

/// The shape correlation of a candidate's pattern with the fitted radii, over the
/// probes both have (None: no pattern, or fewer than two common probes).
fn shape_correlation(
    pattern: Option<&CandidatePattern>,
    radii: &[(&str, Complex64)],
) -> Option<f64> {
    let pattern = pattern?;
    let (b, fitted): (Vec<Complex64>, Vec<Option<Complex64>>) = radii
        .iter()
        .filter_map(|(id, r)| {
            let b = pattern.probes.iter().find(|(p, _)| p == id)?.1;
            Some((b, Some(*r)))
        })
        .unzip();
    shape::correlation(&b, &fitted)
}

/// Ranking of the candidates and identified p, q of the best. The eigenvalue distance
/// of candidate c is `d = |s_measured - s_c| / sqrt(sigma_s^2 + (0.1 |s_c|)^2)`: the
/// measured uncertainty and a 10% model uncertainty, combined. The shape correlation
/// c compares the model's bow pattern of the candidate at the probes with the fitted
/// spiral radii B (magnitude ratios and relative phases, `solve::shape`). The match
/// score `c^2 exp(-(d/3)^2/2)` ranks them (ties: nearer eigenvalue, then name); the
/// highest is the best candidate. Without patterns c counts as 1: eigenvalue only.
fn compare(m: &mut MachineState, pred: Option<&mut (dyn Predictor + 'static)>) {
    let Some(f) = m.fit.finding.as_ref() else {
        return;
    };
    if m.model.predictions.is_empty() || !f.significant() || !f.trend.spiral_seen() {
        return;
    }
    let s = Complex64::new(f.s_per_s[0], f.s_per_s[1]);
    let sig = f.sigma_s_per_s;
    let rotation = f.rotation;
    let radii = fitted_radii(f);
    let mut ranking: Vec<CandidateMatch> = m
        .model
        .predictions
        .iter()
        .map(|c| {
            let sc = c.phasor_exponent();
            let d = (s - sc).norm() / (sig * sig + (0.1 * sc.norm()).powi(2)).sqrt();
            let pattern = m.model.patterns.iter().find(|p| p.hot_spot == c.hot_spot);
            let corr = shape_correlation(pattern, &radii);
            CandidateMatch {
                hot_spot: c.hot_spot.clone(),
                match_score: shape::match_score(corr, d),
                shape_correlation: corr,
                eigenvalue_distance: d,
            }
        })
        .collect();
    ranking.sort_by(|a, b| {
        b.match_score
            .total_cmp(&a.match_score)
            .then(a.eigenvalue_distance.total_cmp(&b.eigenvalue_distance))
            .then(a.hot_spot.cmp(&b.hot_spot))
    });
    // Below the stated match score no candidate is named: a spiral the model's hot
    // spots do not explain is not attributed to the least bad of them.
    let best = (ranking[0].match_score >= m.config.diagnosis.min_match_score)
        .then(|| ranking[0].hot_spot.clone());
    let cmp = &mut m.model;
    cmp.candidate_distance = ranking
        .iter()
        .map(|r| (r.hot_spot.clone(), r.eigenvalue_distance))
        .collect();
    cmp.ranking = ranking;
    let changed_best = cmp.best_candidate != best;
    cmp.best_candidate = best.clone();
    let (Some(pred), Some(best)) = (pred, best) else {
        cmp.identified = None;
        cmp.not_identified = None;
        cmp.identified_s = None;
        return;
    };
    if !rotation {
        return;
    }
    // Identify again only when s moved by more than 5% (or the operating point or
    // the candidate changed): identification solves the model and is not free.
    let redo = changed_best
        || match cmp.identified_s {
            None => true,
            Some(prev) => {
                let p = Complex64::new(prev[0], prev[1]);
                (s - p).norm() > 0.05 * p.norm()
            }
        };
    if !redo {
        return;
    }
    // At the operating point of the predictions: the event's `predicted`, the
    // identification and the advice all rest on one speed and one oil temperature.
    let Some((speed, oil)) = cmp.predicted_at else {
        return;
    };
    match pred.identify(&best, speed, oil, s) {
        Ok(id) => {
            cmp.identified = Some(id);
            cmp.not_identified = None;
        }
        Err(e) => {
            cmp.identified = None;
            cmp.not_identified = Some(e.to_string());
        }
    }
    cmp.identified_s = Some([s.re, s.im]);
}

/// The model's advice for the identified spiral, at watch or above (raised or called
/// for), from the operating point of the predictions and aiming at the configured
/// margin (`diagnosis.advice_margin_per_s`), recomputed when the identification moved
/// by more than 2 % in p or q, named another hot spot or the operating point moved;
/// dropped with the identification.
fn update_advice(m: &mut MachineState, pred: Option<&mut (dyn Predictor + 'static)>) {
    let Some(id) = m.model.identified.as_ref() else {
        m.model.advice = None;
        m.model.advice_for = None;
        return;
    };
    if m.levels.level.max(m.levels.raw) < Level::Watch {
        return;
    }
    let Some((speed, oil)) = m.model.predicted_at else {
        return;
    };
    let near = |a: f64, b: f64| (a - b).abs() <= 0.02 * b.abs();
    let same = m
        .model
        .advice_for
        .is_some_and(|[p, q]| near(p, id.p) && near(q, id.q_per_s))
        && m.model.advice.as_ref().is_some_and(|a| {
            a.hot_spot == id.hot_spot
                && a.from_speed_rpm == speed
                && a.from_oil_inlet_temperature_c == oil
        });
    let Some(pred) = pred else {
        return;
    };
    if same {
        return;
    }
    let margin = m.config.diagnosis.advice_margin_per_s;
    m.model.advice = pred.advise(id, speed, oil, margin).ok();
    m.model.advice_for = Some([id.p, id.q_per_s]);
}

/// What the level logic needs from the current finding of `m`.
fn level_inputs(m: &MachineState) -> LevelInputs {
    let f = m.fit.finding.as_ref();
    LevelInputs {
        significant: f.is_some_and(|f| f.significant()),
        growth_z: f.map_or(0.0, |f| f.growth_z),
        growth_rate_per_s: f.map_or(0.0, |f| f.measured.growth_rate_per_s),
        amplitude_um_pp: f.map_or(0.0, |f| f.measured.amplitude_um_pp),
        time_to_danger_s: f.and_then(|f| f.time_to_danger_s),
        increasing: f.is_some_and(|f| f.trend == Trend::IncreasingSpiral),
        spiral_seen: f.is_some_and(|f| f.trend.spiral_seen()),
        model_unstable: m.model.unstable,
        alert_um_pp: m.config.alert(),
        danger_um_pp: m.config.danger(),
    }
}

/// The level logic at `now`: an event for a level change or re-alarm, else for a
/// change of the model's stability verdict.
fn level_step(m: &mut MachineState, now: StampNs, events: &mut Vec<Event>) {
    let unstable = m.model.predictions.iter().any(|c| c.alpha_per_s > 0.0);
    let advisory_changed = unstable != m.model.unstable;
    m.model.unstable = unstable;
    let inputs = level_inputs(m);
    // After a change point the level may rise but not fall until the new fit can
    // judge a spiral going on through the step.
    let held = m.detect.hold_until_ns.is_some_and(|t| now < t)
        && m.levels.condition(&inputs, &m.config.levels) < m.levels.level;
    if held {
        return;
    }
    let step = m.levels.update(now, &inputs, &m.config.levels);
    if let Some(prev) = step.changed_from {
        let why = if step.realarm {
            EventReason::Realarm
        } else {
            EventReason::Level
        };
        events.push(level_event(m, now, prev, why));
        told(m, now);
    } else if advisory_changed {
        events.push(level_event(m, now, m.levels.level, EventReason::Advisory));
        told(m, now);
    } else if let Some(ev) = diagnosis_event(m, now) {
        events.push(ev);
        told(m, now);
    }
}

/// What the operator is told now, by an event of `m` at `now`: kept for the next
/// diagnosis update (forgotten below watch).
fn told(m: &mut MachineState, now: StampNs) {
    m.diagnosis.last_event_ns = Some(now);
    m.diagnosis.told = (m.levels.level >= Level::Watch).then(|| match m.fit.finding.as_ref() {
        Some(f) if f.significant() => diagnosis::told_now(
            f,
            m.model.best_candidate.as_deref(),
            m.model.identified.as_ref().and_then(|i| i.margin),
            1.96,
        ),
        _ => diagnosis::Told::default(),
    });
}

/// A level change of `m` is pending: the condition differs from the level inside its
/// on/off delay (a latched, unacknowledged alarm is not pending: it stays).
fn level_pending(m: &MachineState) -> bool {
    let l = &m.levels;
    let latched = l.level == Level::Alarm && !l.acknowledged;
    l.raw > l.level || (l.raw < l.level && !latched)
}

/// A diagnosis update of `m` at `now`, when at watch or above the finding changed
/// materially since the operator was last told and the rate limit allows it.
fn diagnosis_event(m: &MachineState, now: StampNs) -> Option<Event> {
    if m.levels.level < Level::Watch
        || level_pending(m)
        || !diagnosis::due(&m.diagnosis, now, m.config.levels.diagnosis_interval_s)
    {
        return None;
    }
    let f = m.fit.finding.as_ref().filter(|f| f.significant())?;
    let now_told = diagnosis::told_now(
        f,
        m.model.best_candidate.as_deref(),
        m.model.identified.as_ref().and_then(|i| i.margin),
        1.96,
    );
    let prev = m.diagnosis.told.clone().unwrap_or_default();
    let changes = diagnosis::changes(
        &prev,
        &now_told,
        m.config.levels.horizon_s,
        m.config.levels.diagnosis_interval_s,
    );
    if changes.is_empty() {
        return None;
    }
    let mut ev = level_event(m, now, m.levels.level, EventReason::Diagnosis);
    ev.message = message::diagnosis(m, &changes);
    if let Some(d) = ev.details.spiral.as_mut() {
        d.changes = changes;
    }
    Some(ev)
}

/// The model's predictions at the operating point, as events and status show them.
pub(super) fn predicted_list(m: &MachineState) -> Vec<Predicted> {
    m.model
        .predictions
        .iter()
        .map(|c| {
            let rate = c.nu_rad_s - c.speed_rad_s;
            Predicted {
                hot_spot: c.hot_spot.clone(),
                alpha_per_s: c.alpha_per_s,
                spiral_period_s: if rate != 0.0 {
                    std::f64::consts::TAU / rate.abs()
                } else {
                    f64::MAX
                },
                direction: Direction::of_rate(rate),
                speed_rpm: rad_s_to_rpm(c.speed_rad_s),
                oil_inlet_temperature_c: c.oil_inlet_c,
            }
        })
        .collect()
}

/// What the rotor model's comparison `c` says of the measured spiral, as a level
/// event's details tell it and the status too ([`super::Monitor::status`]): the best
/// candidate, every candidate's distance and match, p and q identified for it (or why
/// not) and what of the operating point is clamped; the other fields are defaults.
pub(super) fn identification(c: &Comparison) -> SpiralDetails {
    SpiralDetails {
        best_candidate: c.best_candidate.clone(),
        candidate_distance: c.candidate_distance.iter().cloned().collect(),
        ranking: c.ranking.clone(),
        identified: c.identified.clone(),
        not_identified: c.not_identified.clone(),
        clamped: c.clamped.clone(),
        ..SpiralDetails::default()
    }
}

/// The event for a level change (or re-alarm, acknowledgement, advisory change).
pub(super) fn level_event(m: &MachineState, now: StampNs, prev: Level, why: EventReason) -> Event {
    let level = m.levels.level;
    let f = m.fit.finding.as_ref();
    let model_only = m.model.unstable && !f.is_some_and(|f| f.significant());
    let kind = if why == EventReason::Advisory || (model_only && level == Level::Watch) {
        EventKind::ModelAdvisory
    } else {
        EventKind::Spiral
    };
    let spiral = SpiralDetails {
        acknowledged: m.levels.acknowledged,
        condition: m.levels.raw,
        segment_start_ns: m.operating.segment.as_ref().map(|s| s.start_ns),
        significant: f.map(|f| f.significant()),
        growth_z: f.map(|f| f.growth_z),
        advice: m.model.advice.clone(),
        changes: Vec::new(),
        trend: Some(m.detect.trend),
        ..identification(&m.model)
    };
    Event {
        stamp_ns: now,
        machine: m.config.machine.clone(),
        level,
        previous_level: prev,
        kind,
        probes: f.map(|f| f.probes.clone()).unwrap_or_default(),
        measured: f.map(|f| f.measured.clone()),
        predicted: predicted_list(m),
        time_to_danger_s: f.and_then(|f| f.time_to_danger_s),
        message: message::level(m, why, model_only),
        annunciation: None,
        details: EventDetails {
            reason: why,
            spiral: Some(spiral),
            vector_change: None,
        },
    }
}
