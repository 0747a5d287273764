//! Where the warning text is written: the one sentence for an operator that every
//! event carries (level changes, re-alarms, acknowledgements, advisories, stale and
//! resumed probes, clock jumps, model errors, shell rejections). The sentences that
//! refuse a sample are written where the sample is validated (`intake.rs`).

use super::event::{Change, EventReason, Level, ProbeChange};
use super::finding::Finding;
use super::machine::MachineState;
use super::predict::{Advice, AdviceOutcome, CandidateMatch};
use super::trend::Trend;
use crate::physics::PredictError;

/// A duration for people: seconds below 2 min, minutes below 2 h, hours above.
pub(super) fn fmt_dur(s: f64) -> String {
    if s < 119.5 {
        // The bounds are where the rounded figure reaches the next unit's threshold,
        // so 7199 s reads "2.0 h", not "120 min".
        format!("{s:.0} s")
    } else if s < 7170.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// A probe went silent; `silent_s`: for how long (None: it never delivered).
pub(super) fn stale_probe(machine: &str, probe: &str, silent_s: Option<f64>) -> String {
    match silent_s {
        Some(s) => format!(
            "Probe {machine}/{probe} is stale: no samples for {}.",
            fmt_dur(s)
        ),
        None => format!("Probe {machine}/{probe} is stale: it has not delivered any sample."),
    }
}

/// A stale probe delivers again.
pub(super) fn probe_resumed(machine: &str, probe: &str) -> String {
    format!("Probe {machine}/{probe} delivers samples again.")
}

/// A probe's clock went back by `back_s` for `run` samples in a row.
pub(super) fn clock_jump(machine: &str, probe: &str, back_s: f64, run: u32) -> String {
    format!(
        "The clock of {machine}/{probe} jumped back by {}: {run} samples in a row were older than the newest one, so the machine's history restarts on the new time line.",
        fmt_dur(back_s)
    )
}

/// The rotor model failed at `speed_rpm`; `error` is its sentence.
pub(super) fn model_error(machine: &str, speed_rpm: f64, error: &PredictError) -> String {
    match error {
        PredictError::CriticalSpeeds { source, .. } => format!(
            "The rotor model of {machine} could not compute its critical speeds near {speed_rpm:.0} rpm: {}.",
            source.to_string().trim_end_matches('.')
        ),
        _ => format!(
            "The rotor model of {machine} could not predict the thermal eigenvalue at {speed_rpm:.0} rpm: {}.",
            error.to_string().trim_end_matches('.')
        ),
    }
}

/// The shell could not use an input of `machine`/`probe` (either may be unknown);
/// `reason` is the key, `detail` the decoder's sentence.
pub(super) fn shell_rejection(
    machine: Option<&str>,
    probe: Option<&str>,
    reason: &str,
    detail: &str,
) -> String {
    let who = match (machine, probe) {
        (Some(m), Some(p)) => format!("{m}/{p}"),
        (Some(m), None) => m.to_string(),
        _ => "an unknown source".into(),
    };
    let text = if detail.is_empty() {
        reason.to_string()
    } else {
        format!("{reason}: {detail}")
    };
    format!(
        "Input from {who} was rejected: {}.",
        text.trim_end_matches('.')
    )
}

/// The measured spiral in one clause: growth rate with its interval, period and
/// sense (or drift), amplitude.
fn describe(f: &Finding) -> String {
    let me = &f.measured;
    let ci = me.growth_rate_ci95;
    let turn = match (me.spiral_period_s, me.direction) {
        (Some(p), Some(d)) => {
            format!(", period {} {}", fmt_dur(p), d.as_str().replace('_', " "))
        }
        _ => ", no rotation established (drift)".into(),
    };
    format!(
        "growth rate {:.2e} 1/s (95% {:.2e} to {:.2e}){turn}, {:.0} um pp",
        me.growth_rate_per_s, ci[0], ci[1], me.amplitude_um_pp
    )
}

/// Where, how close and what would help, as a clause after the finding: the best
/// candidate and how well it matches, the stability margin, the time to the danger
/// amplitude and the model's advice (empty when there is nothing to say).
fn diagnosis_tail(m: &MachineState) -> String {
    let mut parts: Vec<String> = Vec::new();
    if let Some(b) = &m.model.best_candidate {
        let d = m
            .model
            .ranking
            .iter()
            .find(|r| &r.hot_spot == b)
            .map(|r| match_words(r, m.model.ranking.get(1)))
            .unwrap_or_default();
        parts.push(format!("hot spot {b}{d}"));
    } else if let Some(top) = m.model.ranking.first() {
        parts.push(format!(
            "no candidate matches (best {} at match score {:.2}, below {:.2})",
            top.hot_spot, top.match_score, m.config.diagnosis.min_match_score
        ));
    }
    if let Some(why) = &m.model.not_identified {
        parts.push(format!(
            "p and q not identified: {}",
            why.trim_end_matches('.')
        ));
    }
    if let Some(mg) = m.model.identified.as_ref().and_then(|i| i.margin) {
        parts.push(format!(
            "stability margin {:+.0}% ({})",
            100.0 * mg,
            if mg >= 0.0 {
                "stable"
            } else {
                "past the threshold"
            }
        ));
    }
    if let Some(t) = m.fit.finding.as_ref().and_then(|f| f.time_to_danger_s) {
        parts.push(format!(
            "danger {:.0} um pp in {}",
            m.config.danger(),
            fmt_dur(t)
        ));
    }
    if let Some(a) = &m.model.advice {
        parts.push(advice(a));
    }
    parts.extend(clamped_words(m));
    if parts.is_empty() {
        String::new()
    } else {
        format!("; {}", parts.join("; "))
    }
}

/// What the model was asked outside its tables, as a clause (None inside them).
fn clamped_words(m: &MachineState) -> Option<String> {
    (!m.model.clamped.is_empty()).then(|| {
        let each: Vec<String> = m.model.clamped.iter().map(|c| c.sentence()).collect();
        format!("beware: {}", each.join("; "))
    })
}

/// How well the best candidate matches, in a parenthesis: its match score, shape
/// correlation (when the model gave a pattern) and eigenvalue distance, and the
/// runner-up's score when there is one.
fn match_words(best: &CandidateMatch, next: Option<&CandidateMatch>) -> String {
    let shape = best
        .shape_correlation
        .map(|c| format!("shape correlation {c:.2}, "))
        .unwrap_or_default();
    let next = next
        .map(|n| format!("; next {} at {:.2}", n.hot_spot, n.match_score))
        .unwrap_or_default();
    format!(
        " (match score {:.2}: {shape}eigenvalue {:.1} sigma off{next})",
        best.match_score, best.eigenvalue_distance
    )
}

/// The model's advice in words.
fn advice(a: &Advice) -> String {
    let bearing = a.oil_bearing.as_deref().unwrap_or("the");
    let margin = if a.margin_per_s > 0.0 {
        format!(" (alpha <= -{:.1e} 1/s)", a.margin_per_s)
    } else {
        String::new()
    };
    let now = a
        .from_oil_inlet_temperature_c
        .map(|t| format!(" (now {t:.1} degC)"))
        .unwrap_or_default();
    let oil = match (a.oil, a.oil_inlet_temperature_c) {
        (AdviceOutcome::Raise, Some(t)) => Some(format!(
            "raise the {bearing} oil inlet temperature to {t:.1} degC{now}"
        )),
        (AdviceOutcome::Lower, Some(t)) => Some(format!(
            "lower the {bearing} oil inlet temperature to {t:.1} degC{now}"
        )),
        (AdviceOutcome::NoneWithinTables, _) => Some(format!(
            "no {bearing} oil inlet temperature within the model's tables"
        )),
        _ => None,
    };
    let speed = match (a.speed, a.speed_rpm) {
        (AdviceOutcome::Raise | AdviceOutcome::Lower, Some(r)) => Some(format!(
            "run at {r:.0} rpm (now {:.0} rpm)",
            a.from_speed_rpm
        )),
        (AdviceOutcome::NoneWithinTables, _) => Some("no speed within the tables".into()),
        _ => None,
    };
    match (oil, speed, a.oil, a.speed) {
        (_, _, AdviceOutcome::AlreadyStable, _) | (_, _, _, AdviceOutcome::AlreadyStable) => {
            "the model predicts this spiral decays at the current operating point".into()
        }
        (Some(o), Some(s), _, _) => {
            format!("the model says the spiral decays{margin} if you {o}, or {s}")
        }
        (Some(o), None, _, _) => format!("the model says the spiral decays{margin} if you {o}"),
        (None, Some(s), _, _) => format!("the model says the spiral decays{margin} if you {s}"),
        (None, None, _, _) => "the model gives no advice here".into(),
    }
}

/// The sentence of a diagnosis update of `m`: what changed, then the finding, where,
/// how close and the advice.
pub(super) fn diagnosis(m: &MachineState, changes: &[Change]) -> String {
    let what: Vec<&str> = changes.iter().map(|c| c.words()).collect();
    let finding = m
        .fit
        .finding
        .as_ref()
        .map(|f| format!(" ({})", describe(f)))
        .unwrap_or_default();
    format!(
        "Update on {} at {}: {}; spiral{finding}{}.",
        m.config.machine,
        m.levels.level.as_str(),
        what.join(", "),
        diagnosis_tail(m)
    )
}

/// The sentence of a level event of `m` (level change, re-alarm, acknowledgement or
/// advisory change); `model_only`: the level rests on the model alone.
pub(super) fn level(m: &MachineState, why: EventReason, model_only: bool) -> String {
    let level = m.levels.level;
    let f = m.fit.finding.as_ref();
    let id = &m.config.machine;
    let finding = || {
        f.map(|f| format!(" ({}){}", describe(f), diagnosis_tail(m)))
            .unwrap_or_default()
    };
    let text = match (why, level) {
        (EventReason::Advisory, _) if m.model.unstable => format!(
            "The rotor model of {id} predicts an increasing spiral at the current operating point ({}){}",
            m.model
                .predictions
                .iter()
                .filter(|c| c.alpha_per_s > 0.0)
                .map(|c| c.hot_spot.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            clamped_words(m)
                .map(|w| format!("; {w}"))
                .unwrap_or_default()
        ),
        (EventReason::Advisory, _) => format!(
            "The rotor model of {id} no longer predicts an increasing spiral at the current operating point"
        ),
        (EventReason::Acknowledged, _) => format!(
            "The alarm of {id} was acknowledged; level now {}",
            level.as_str()
        ),
        (EventReason::Realarm, _) => format!(
            "Re-alarm on {id}: the acknowledged spiral has worsened{}",
            finding()
        ),
        (_, Level::Alarm) => format!("Alarm on {id}: increasing spiral{}", finding()),
        (_, Level::Warning) => format!("Warning on {id}: increasing spiral{}", finding()),
        (_, Level::Watch) if model_only => format!(
            "Watch on {id}: the rotor model predicts an increasing spiral at the current operating point"
        ),
        (_, Level::Watch) => format!(
            "Watch on {id}: {}{}",
            watch_words(m.detect.trend),
            finding()
        ),
        (_, Level::Normal) => format!("{id} is back to normal"),
    };
    text + "."
}

/// What a watch rests on, by the trend.
fn watch_words(trend: Trend) -> &'static str {
    match trend {
        Trend::IncreasingSpiral => "an increasing spiral is seen, still growing too slowly to warn",
        Trend::SteadyRotating => "a steady rotating vector is seen, not growing",
        Trend::DecayingSpiral => "a decaying spiral is seen",
        _ => "a spiral is seen but not confidently growing",
    }
}

/// A stamp as the operator's clock shows it: `HH:MM UTC`.
fn clock(stamp_ns: i64) -> String {
    let day = stamp_ns.div_euclid(1_000_000_000).rem_euclid(86_400);
    format!("{:02}:{:02} UTC", day / 3600, (day % 3600) / 60)
}

/// The probes after the first: ` (B8Y 18 um pp at 95 deg, ...)`, or nothing.
fn other_changes(changes: &[ProbeChange]) -> String {
    if changes.len() < 2 {
        return String::new();
    }
    let rest: Vec<String> = changes[1..]
        .iter()
        .map(|c| {
            format!(
                "{} {:.0} um pp at {:.0} deg",
                c.probe, c.size_um_pp, c.angle_deg
            )
        })
        .collect();
    format!(" ({})", rest.join(", "))
}

/// A step of the 1X vectors at `at_ns`, largest change first.
pub(super) fn vector_step(changes: &[ProbeChange], at_ns: i64) -> String {
    let Some(c) = changes.first() else {
        return format!(
            "The 1X vectors stepped at {}: a step, not a spiral.",
            clock(at_ns)
        );
    };
    format!(
        "1X vector of {} moved {:.0} um pp at {:.0} deg at {}{}: a step, not a spiral.",
        c.probe,
        c.size_um_pp,
        c.angle_deg,
        clock(at_ns),
        other_changes(changes)
    )
}

/// A drift of the 1X vectors over `over_s`, largest change first.
pub(super) fn vector_drift(changes: &[ProbeChange], over_s: f64) -> String {
    let Some(c) = changes.first() else {
        return format!(
            "The 1X vectors drifted over {}: a drift, not a spiral.",
            fmt_dur(over_s)
        );
    };
    format!(
        "1X vector of {} drifted {:.0} um pp at {:.0} deg over {} without rotating{}: a drift, not a spiral.",
        c.probe,
        c.size_um_pp,
        c.angle_deg,
        fmt_dur(over_s),
        other_changes(changes)
    )
}
