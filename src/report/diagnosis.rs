//! The diagnosis block that leads each machine's page: the current finding in words,
//! measured against predicted per hot-spot candidate, the identified heat parameters
//! and stability margin, and the model's advice. Rendered from the Monitor's status,
//! so the page says what the status query and the events say.

use std::fmt::Write as _;

use super::svg::esc;
use crate::monitor::MachineStatus;
use crate::monitor::event::{Direction, Measured};
use crate::monitor::predict::AdviceOutcome;

/// A duration for people: seconds, minutes or hours.
pub fn duration(s: f64) -> String {
    if !s.is_finite() {
        "never".into()
    } else if s < 119.5 {
        // The bounds are where the rounded figure reaches the next unit's threshold,
        // so 7199 s reads "2.0 h", not "120 min".
        format!("{s:.0} s")
    } else if s < 7170.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

fn direction(d: Option<Direction>) -> &'static str {
    match d {
        Some(Direction::AgainstRotation) => "against rotation",
        Some(Direction::WithRotation) => "with rotation",
        None => "no rotation established",
    }
}

/// "growing, e-folding 1.4 h" / "decaying, halving 20 min".
fn growth(alpha: f64) -> String {
    if alpha > 0.0 {
        format!(
            "growing ({:.2e} 1/s, e-folding {})",
            alpha,
            duration(1.0 / alpha)
        )
    } else if alpha < 0.0 {
        format!(
            "decaying ({:.2e} 1/s, halving {})",
            alpha,
            duration(std::f64::consts::LN_2 / -alpha)
        )
    } else {
        "neither growing nor decaying".into()
    }
}

fn measured_words(me: &Measured) -> String {
    let ci = me.growth_rate_ci95;
    let turn = match me.spiral_period_s {
        Some(p) => format!("period {} {}", duration(p), direction(me.direction)),
        None => "no rotation established (drift)".into(),
    };
    format!(
        "{}, 95% {:.2e} to {:.2e} 1/s; {turn}; {:.0} um pp; over {} of data",
        growth(me.growth_rate_per_s),
        ci[0],
        ci[1],
        me.amplitude_um_pp,
        duration(me.fit_window_s)
    )
}

/// The diagnosis block of one machine as HTML.
pub fn html(st: &MachineStatus) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<div class=\"diagnosis\"><h3>Diagnosis</h3>\n<p class=\"finding\">Level <b class=\"{l}\">{l}</b>",
        l = st.level.as_str()
    );
    if let Some(rpm) = st.speed_rpm {
        let _ = write!(h, " at {rpm:.0} rpm");
    }
    if let Some(t) = st.oil_inlet_temperature_c {
        let _ = write!(h, ", oil inlet {t:.1} degC");
    }
    let _ = write!(
        h,
        "; machine state <b>{}</b>, trend <b>{}</b>",
        st.machine_state.as_str().replace('_', " "),
        esc(st.trend.words())
    );
    h.push_str(".</p>\n<ul>\n");
    // What is seen.
    match &st.measured {
        Some(me) => {
            let _ = writeln!(
                h,
                "<li><b>Seen</b>: {}{}.</li>",
                esc(&measured_words(me)),
                if st.finding_current {
                    ""
                } else {
                    " (from the previous steady segment)"
                }
            );
        }
        None => h.push_str("<li><b>Seen</b>: no spiral fit yet (not enough steady data).</li>\n"),
    }
    // Where.
    if st.model_free {
        h.push_str(
            "<li><b>Where</b>: monitored without a rotor model, so no hot spot is named.</li>\n",
        );
    } else if let Some(b) = &st.best_candidate {
        let how = st
            .ranking
            .iter()
            .find(|r| &r.hot_spot == b)
            .map(|r| {
                let shape = r
                    .shape_correlation
                    .map(|c| format!("shape correlation {c:.2}, "))
                    .unwrap_or_default();
                format!(
                    " (match score {:.2}: {shape}eigenvalue {:.1} sigma off)",
                    r.match_score, r.eigenvalue_distance
                )
            })
            .unwrap_or_default();
        let _ = writeln!(
            h,
            "<li><b>Where</b>: best candidate <b>{}</b>{}.</li>",
            esc(b),
            esc(&how)
        );
    } else {
        h.push_str("<li><b>Where</b>: no candidate attributed yet.</li>\n");
    }
    // How close.
    let mut close = Vec::new();
    if let Some(id) = &st.identified
        && let Some(m) = id.margin
    {
        close.push(format!(
            "stability margin {:+.0}% ({})",
            100.0 * m,
            if m >= 0.0 {
                "below the threshold"
            } else {
                "past the threshold"
            }
        ));
    }
    match st.time_to_danger_s {
        // Zero: the fitted amplitude is at or past the danger amplitude already.
        Some(t) if t <= 0.0 => close.push(format!(
            "the fitted amplitude has reached the danger amplitude of {:.0} um pp",
            st.danger_um_pp
        )),
        Some(t) => close.push(format!(
            "danger amplitude {:.0} um pp projected in {}",
            st.danger_um_pp,
            duration(t)
        )),
        None => close.push(format!(
            "danger amplitude {:.0} um pp not projected within the horizon",
            st.danger_um_pp
        )),
    }
    let _ = writeln!(h, "<li><b>How close</b>: {}.</li>", esc(&close.join("; ")));
    h.push_str("</ul>\n");
    // Measured against predicted per candidate.
    if !st.predicted.is_empty() {
        h.push_str("<table class=\"candidates\"><tr><th></th><th>growth rate, 1/s</th><th>spiral period</th><th>direction</th><th>eigenvalue distance</th><th>shape correlation</th><th>match score</th></tr>\n");
        if let Some(me) = &st.measured {
            let _ = writeln!(
                h,
                "<tr><td>measured</td><td>{:+.2e}</td><td>{}</td><td>{}</td><td></td><td></td><td></td></tr>",
                me.growth_rate_per_s,
                me.spiral_period_s.map_or("-".into(), duration),
                direction(me.direction)
            );
        }
        // Best match first, then the candidates the ranking does not list.
        let rank = |name: &str| {
            st.ranking
                .iter()
                .position(|r| r.hot_spot == name)
                .unwrap_or(usize::MAX)
        };
        let mut order: Vec<_> = st.predicted.iter().collect();
        order.sort_by_key(|c| rank(&c.hot_spot));
        for c in order {
            let best = st.best_candidate.as_deref() == Some(c.hot_spot.as_str());
            let r = st.ranking.iter().find(|r| r.hot_spot == c.hot_spot);
            let _ = writeln!(
                h,
                "<tr{}><td>model: {}</td><td>{:+.2e}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                if best { " class=\"best\"" } else { "" },
                esc(&c.hot_spot),
                c.alpha_per_s,
                duration(c.spiral_period_s),
                direction(Some(c.direction)),
                r.map_or("-".into(), |r| format!(
                    "{:.1} sigma",
                    r.eigenvalue_distance
                )),
                r.and_then(|r| r.shape_correlation)
                    .map_or("-".into(), |c| format!("{c:.2}")),
                r.map_or("-".into(), |r| format!("{:.2}", r.match_score))
            );
        }
        h.push_str("</table>\n");
        if !st.ranking.is_empty() {
            let shape = st.ranking.iter().any(|r| r.shape_correlation.is_some());
            h.push_str(if shape {
                "<p class=\"note\">The match score (0 to 1) is high when the model's bow pattern across the probes (magnitude ratios and relative phases) agrees with the fitted spiral, and the model's thermal eigenvalue lies within a few standard deviations of the measured one.</p>\n"
            } else {
                "<p class=\"note\">The match score (0 to 1) is high when the model's thermal eigenvalue lies within a few standard deviations of the measured one (the model has no probe positions to compare the bow pattern with).</p>\n"
            });
        }
    }
    if let Some(id) = &st.identified {
        let _ = writeln!(
            h,
            "<p>Identified for {}: p = {:.3e}, q = {:.3e} 1/s (p/q = {:.3e} s){}.</p>",
            esc(&id.hot_spot),
            id.p,
            id.q_per_s,
            id.p / id.q_per_s,
            match id.threshold_p_over_q {
                Some(t) => format!("; threshold p/q = {t:.3e} s here"),
                None => "; no stability threshold at this speed".into(),
            }
        );
    }
    if let Some(a) = &st.advice {
        let bearing = a.oil_bearing.as_deref().unwrap_or("the oil bearing");
        let from_oil = a
            .from_oil_inlet_temperature_c
            .map(|t| format!(" (now {t:.1} degC)"))
            .unwrap_or_default();
        let oil = match (a.oil, a.oil_inlet_temperature_c) {
            (AdviceOutcome::Raise, Some(t)) => {
                format!("raise the {bearing} oil inlet temperature to {t:.1} degC{from_oil}")
            }
            (AdviceOutcome::Lower, Some(t)) => {
                format!("lower the {bearing} oil inlet temperature to {t:.1} degC{from_oil}")
            }
            (AdviceOutcome::AlreadyStable, _) => {
                "none needed: the model predicts a decaying spiral here".into()
            }
            (AdviceOutcome::NoneWithinTables, _) => format!(
                "no {bearing} oil inlet temperature within the model's tables makes it decay"
            ),
            _ => "not applicable (no oil reading or no oil dependence in the model)".into(),
        };
        let speed = match (a.speed, a.speed_rpm) {
            (AdviceOutcome::Raise, Some(r)) => {
                format!("raise it to {r:.0} rpm (now {:.0} rpm)", a.from_speed_rpm)
            }
            (AdviceOutcome::Lower, Some(r)) => {
                format!("lower it to {r:.0} rpm (now {:.0} rpm)", a.from_speed_rpm)
            }
            (AdviceOutcome::AlreadyStable, _) => "none needed".into(),
            (AdviceOutcome::NoneWithinTables, _) => {
                "no speed within the tables makes it decay".into()
            }
            _ => "not applicable".into(),
        };
        let _ = writeln!(
            h,
            "<p class=\"advice\"><b>Advice</b> (model, for {}): oil: {}; speed: {}.</p>",
            esc(&a.hot_spot),
            esc(&oil),
            esc(&speed)
        );
    }
    h.push_str("</div>\n");
    h
}
