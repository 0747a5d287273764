//! Monitor events on the wire: the warning JSON of INTERFACES.md, or the ROS 2 message
//! `spiral_msgs/msg/SpiralWarning` in CDR (optional JSON values become NaN, `""` or a
//! false `has_measured` / `has_identified` / `has_advice`; `event_json` keeps the
//! complete event). Besides the measured spiral and the predictions it carries the
//! diagnosis typed: reason, best candidate, the ranking (`SpiralCandidate[]`), p, q and
//! the stability margin identified, the advice (`SpiralAdvice`) and the changes.

use super::cdr::{CdrReader, CdrWriter};
use super::payload::{Encoding, split_stamp};
use crate::monitor::event::{Change, Event};
use crate::monitor::predict::AdviceOutcome;

/// Encodes one event: the JSON object (one line), or the CDR `SpiralWarning`.
pub fn encode_event(e: &Event, enc: Encoding) -> Vec<u8> {
    let json = serde_json::to_vec(e).expect("events serialise to JSON");
    match enc {
        Encoding::Json => json,
        Encoding::Cdr => {
            let mut w = CdrWriter::new(256 + json.len());
            let (sec, nanosec) = split_stamp(e.stamp_ns);
            w.i32(sec);
            w.u32(nanosec);
            w.string(&e.machine);
            w.string(e.level.as_str());
            w.string(e.previous_level.as_str());
            w.string(e.kind.as_str());
            w.u32(e.probes.len() as u32);
            for p in &e.probes {
                w.string(p);
            }
            let m = e.measured.as_ref();
            w.bool(m.is_some());
            w.f64(m.map_or(f64::NAN, |m| m.growth_rate_per_s));
            let ci = m.map_or([f64::NAN; 2], |m| m.growth_rate_ci95);
            w.f64(ci[0]);
            w.f64(ci[1]);
            w.f64(m.and_then(|m| m.spiral_period_s).unwrap_or(f64::NAN));
            w.string(m.and_then(|m| m.direction).map_or("", |d| d.as_str()));
            w.f64(m.map_or(f64::NAN, |m| m.amplitude_um_pp));
            w.f64(m.map_or(f64::NAN, |m| m.fit_window_s));
            w.u32(m.map_or(0, |m| m.samples.min(u32::MAX as usize) as u32));
            w.u32(e.predicted.len() as u32);
            for p in &e.predicted {
                w.string(&p.hot_spot);
                w.f64(p.alpha_per_s);
                w.f64(p.spiral_period_s);
                w.string(p.direction.as_str());
                w.f64(p.speed_rpm);
                w.f64(p.oil_inlet_temperature_c.unwrap_or(f64::NAN));
            }
            w.f64(e.time_to_danger_s.unwrap_or(f64::NAN));
            encode_diagnosis(&mut w, e);
            w.string(&e.message);
            w.string(std::str::from_utf8(&json).expect("serde_json writes UTF-8"));
            w.finish()
        }
    }
}

/// The diagnosis fields of a `SpiralWarning`: reason, best candidate, ranking,
/// identification, advice and changes (absent values as NaN, `""` or a false `has_`
/// flag).
fn encode_diagnosis(w: &mut CdrWriter, e: &Event) {
    let d = e.spiral();
    w.string(e.reason().as_str());
    w.string(d.and_then(|d| d.best_candidate.as_deref()).unwrap_or(""));
    let ranking = d.map_or(&[][..], |d| d.ranking.as_slice());
    w.u32(ranking.len() as u32);
    for r in ranking {
        w.string(&r.hot_spot);
        w.f64(r.match_score);
        w.f64(r.shape_correlation.unwrap_or(f64::NAN));
        w.f64(r.eigenvalue_distance);
    }
    let id = d.and_then(|d| d.identified.as_ref());
    w.bool(id.is_some());
    w.string(id.map_or("", |i| i.hot_spot.as_str()));
    w.f64(id.map_or(f64::NAN, |i| i.p));
    w.f64(id.map_or(f64::NAN, |i| i.q_per_s));
    w.f64(id.and_then(|i| i.threshold_p_over_q).unwrap_or(f64::NAN));
    w.f64(id.and_then(|i| i.margin).unwrap_or(f64::NAN));
    let a = d.and_then(|d| d.advice.as_ref());
    w.bool(a.is_some());
    w.string(a.map_or("", |a| a.hot_spot.as_str()));
    w.string(a.and_then(|a| a.oil_bearing.as_deref()).unwrap_or(""));
    w.f64(
        a.and_then(|a| a.oil_inlet_temperature_c)
            .unwrap_or(f64::NAN),
    );
    w.string(a.map_or("", |a| outcome_str(a.oil)));
    w.f64(a.and_then(|a| a.speed_rpm).unwrap_or(f64::NAN));
    w.string(a.map_or("", |a| outcome_str(a.speed)));
    w.f64(
        a.and_then(|a| a.from_oil_inlet_temperature_c)
            .unwrap_or(f64::NAN),
    );
    w.f64(a.map_or(f64::NAN, |a| a.from_speed_rpm));
    let changes = d.map_or(&[][..], |d| d.changes.as_slice());
    w.u32(changes.len() as u32);
    for c in changes {
        w.string(change_str(*c));
    }
}

/// The JSON spelling of an advice outcome (`"raise"`, ...).
fn outcome_str(o: AdviceOutcome) -> &'static str {
    match o {
        AdviceOutcome::Raise => "raise",
        AdviceOutcome::Lower => "lower",
        AdviceOutcome::AlreadyStable => "already_stable",
        AdviceOutcome::NoneWithinTables => "none_within_tables",
        AdviceOutcome::NotApplicable => "not_applicable",
    }
}

/// The JSON spelling of a change (`"rotation_established"`, ...).
fn change_str(c: Change) -> &'static str {
    match c {
        Change::RotationEstablished => "rotation_established",
        Change::RotationReversed => "rotation_reversed",
        Change::BestCandidateChanged => "best_candidate_changed",
        Change::MarginIdentified => "margin_identified",
        Change::MarginCrossedZero => "margin_crossed_zero",
        Change::TimeToDangerHalved => "time_to_danger_halved",
        Change::PeriodChanged => "period_changed",
        Change::GrowthChanged => "growth_changed",
    }
}

/// The diagnosis fields as read from the CDR, to check against `event_json`.
struct DiagnosisFields {
    reason: String,
    best_candidate: String,
    /// (hot spot, match score, shape correlation, eigenvalue distance).
    ranking: Vec<(String, f64, f64, f64)>,
    /// (hot spot, p, q, threshold, margin) when `has_identified`.
    identified: Option<(String, [f64; 4])>,
    /// (hot spot, oil bearing, oil outcome, speed outcome, [oil_c, speed, from_oil_c,
    /// from_speed]) when `has_advice`.
    advice: Option<([String; 4], [f64; 4])>,
    changes: Vec<String>,
}

/// A sequence length that cannot exceed the bytes of the message.
fn count(
    r: &mut CdrReader<'_>,
    field: &'static str,
    len: usize,
) -> Result<u32, WarningDecodeError> {
    let n = r.u32(field)?;
    if n as usize > len {
        return Err(WarningDecodeError::Count { field, count: n });
    }
    Ok(n)
}

fn decode_diagnosis(
    r: &mut CdrReader<'_>,
    len: usize,
) -> Result<DiagnosisFields, WarningDecodeError> {
    let reason = r.string("reason")?.to_string();
    let best_candidate = r.string("best_candidate")?.to_string();
    let n = count(r, "ranking", len)?;
    let mut ranking = Vec::new();
    for _ in 0..n {
        ranking.push((
            r.string("ranking.hot_spot")?.to_string(),
            r.f64("ranking.match_score")?,
            r.f64("ranking.shape_correlation")?,
            r.f64("ranking.eigenvalue_distance")?,
        ));
    }
    let has_identified = r.u8("has_identified")? != 0;
    let hot_spot = r.string("identified_hot_spot")?.to_string();
    let nums = [
        r.f64("identified_p")?,
        r.f64("identified_q_per_s")?,
        r.f64("threshold_p_over_q")?,
        r.f64("stability_margin")?,
    ];
    let identified = has_identified.then_some((hot_spot, nums));
    let has_advice = r.u8("has_advice")? != 0;
    let hot_spot = r.string("advice.hot_spot")?.to_string();
    let bearing = r.string("advice.oil_bearing")?.to_string();
    let oil_c = r.f64("advice.oil_inlet_temperature_c")?;
    let oil = r.string("advice.oil")?.to_string();
    let speed_rpm = r.f64("advice.speed_rpm")?;
    let speed = r.string("advice.speed")?.to_string();
    let from_oil = r.f64("advice.from_oil_inlet_temperature_c")?;
    let from_speed = r.f64("advice.from_speed_rpm")?;
    let advice = has_advice.then_some((
        [hot_spot, bearing, oil, speed],
        [oil_c, speed_rpm, from_oil, from_speed],
    ));
    let n = count(r, "changes", len)?;
    let mut changes = Vec::new();
    for _ in 0..n {
        changes.push(r.string("changes")?.to_string());
    }
    Ok(DiagnosisFields {
        reason,
        best_candidate,
        ranking,
        identified,
        advice,
        changes,
    })
}

/// A number of the CDR (`cdr`) and the same one read back from `event_json`
/// (`json`) agree: equal to within a few units in the last place (serde_json's float
/// parsing is best-effort, not always correctly rounded), or absent in both (NaN; a
/// non-finite number is written to the JSON as `null`, read back as NaN).
fn same(cdr: f64, json: f64) -> bool {
    if !cdr.is_finite() || !json.is_finite() {
        return (cdr == json) || (json.is_nan() && !cdr.is_finite());
    }
    (cdr - json).abs() <= 4.0 * f64::EPSILON * cdr.abs().max(json.abs())
}

/// The first diagnosis field of the CDR that disagrees with the event (None: all agree).
fn disagreement(f: &DiagnosisFields, e: &Event) -> Option<&'static str> {
    let d = e.spiral();
    if f.reason != e.reason().as_str() {
        return Some("reason");
    }
    if f.best_candidate != d.and_then(|d| d.best_candidate.as_deref()).unwrap_or("") {
        return Some("best_candidate");
    }
    let ranking = d.map_or(&[][..], |d| d.ranking.as_slice());
    let ranking_ok = f.ranking.len() == ranking.len()
        && f.ranking.iter().zip(ranking).all(|((h, m, c, dist), r)| {
            *h == r.hot_spot
                && same(*m, r.match_score)
                && same(*c, r.shape_correlation.unwrap_or(f64::NAN))
                && same(*dist, r.eigenvalue_distance)
        });
    if !ranking_ok {
        return Some("ranking");
    }
    let id = d.and_then(|d| d.identified.as_ref());
    let id_ok = match (&f.identified, id) {
        (None, None) => true,
        (Some((h, [p, q, t, m])), Some(i)) => {
            *h == i.hot_spot
                && same(*p, i.p)
                && same(*q, i.q_per_s)
                && same(*t, i.threshold_p_over_q.unwrap_or(f64::NAN))
                && same(*m, i.margin.unwrap_or(f64::NAN))
        }
        _ => false,
    };
    if !id_ok {
        return Some("identified");
    }
    let a = d.and_then(|d| d.advice.as_ref());
    let advice_ok = match (&f.advice, a) {
        (None, None) => true,
        (Some(([h, b, oil, speed], [t, rpm, t0, rpm0])), Some(a)) => {
            *h == a.hot_spot
                && b == a.oil_bearing.as_deref().unwrap_or("")
                && oil == outcome_str(a.oil)
                && speed == outcome_str(a.speed)
                && same(*t, a.oil_inlet_temperature_c.unwrap_or(f64::NAN))
                && same(*rpm, a.speed_rpm.unwrap_or(f64::NAN))
                && same(*t0, a.from_oil_inlet_temperature_c.unwrap_or(f64::NAN))
                && same(*rpm0, a.from_speed_rpm)
        }
        _ => false,
    };
    if !advice_ok {
        return Some("advice");
    }
    let changes = d.map_or(&[][..], |d| d.changes.as_slice());
    if f.changes.len() != changes.len()
        || f.changes
            .iter()
            .zip(changes)
            .any(|(a, b)| a != change_str(*b))
    {
        return Some("changes");
    }
    None
}

/// Why a CDR `SpiralWarning` could not be decoded: one sentence naming the field.
#[derive(Debug, thiserror::Error)]
pub enum WarningDecodeError {
    /// A field cannot be read (truncated, misaligned, not UTF-8, ...).
    #[error("SpiralWarning {0}")]
    Field(#[from] super::cdr::CdrError),
    /// A sequence claims more entries than the message has bytes.
    #[error("SpiralWarning field {field} claims {count} entries")]
    Count {
        /// The sequence field.
        field: &'static str,
        /// The claimed length.
        count: u32,
    },
    /// `event_json` does not hold an event.
    #[error("SpiralWarning field event_json is not an event: {0}")]
    Json(#[source] serde_json::Error),
    /// A structured field (machine, level, stamp, or a diagnosis field) disagrees
    /// with `event_json`; the field is named.
    #[error("SpiralWarning field {0} disagrees with its event_json")]
    Disagree(&'static str),
}

/// Decodes a CDR `SpiralWarning`, walking every field (so a layout error shows), and
/// returns the event from its `event_json`, checked against the structured fields.
pub fn decode_event_cdr(bytes: &[u8]) -> Result<Event, WarningDecodeError> {
    let mut r = CdrReader::new(bytes)?;
    let sec = r.i32("stamp.sec")?;
    let nanosec = r.u32("stamp.nanosec")?;
    let machine = r.string("machine")?.to_string();
    let level = r.string("level")?.to_string();
    r.string("previous_level")?;
    r.string("kind")?;
    let n = r.u32("probes")?;
    if n as usize > bytes.len() {
        return Err(WarningDecodeError::Count {
            field: "probes",
            count: n,
        });
    }
    for _ in 0..n {
        r.string("probes")?;
    }
    // bool has_measured is one byte; the next f64 realigns.
    r.u8("has_measured")?;
    for f in [
        "growth_rate_per_s",
        "growth_rate_ci95",
        "growth_rate_ci95",
        "spiral_period_s",
    ] {
        r.f64(f)?;
    }
    r.string("direction")?;
    r.f64("amplitude_um_pp")?;
    r.f64("fit_window_s")?;
    r.u32("samples")?;
    let n = r.u32("predicted")?;
    if n as usize > bytes.len() {
        return Err(WarningDecodeError::Count {
            field: "predicted",
            count: n,
        });
    }
    for _ in 0..n {
        r.string("predicted.hot_spot")?;
        r.f64("predicted.alpha_per_s")?;
        r.f64("predicted.spiral_period_s")?;
        r.string("predicted.direction")?;
        r.f64("predicted.speed_rpm")?;
        r.f64("predicted.oil_inlet_temperature_c")?;
    }
    r.f64("time_to_danger_s")?;
    let diagnosis = decode_diagnosis(&mut r, bytes.len())?;
    r.string("message")?;
    let json = r.string("event_json")?;
    let ev: Event = serde_json::from_str(json).map_err(WarningDecodeError::Json)?;
    let stamp = i64::from(sec) * 1_000_000_000 + i64::from(nanosec);
    if ev.machine != machine {
        return Err(WarningDecodeError::Disagree("machine"));
    }
    if ev.level.as_str() != level {
        return Err(WarningDecodeError::Disagree("level"));
    }
    if ev.stamp_ns != stamp {
        return Err(WarningDecodeError::Disagree("stamp"));
    }
    if let Some(field) = disagreement(&diagnosis, &ev) {
        return Err(WarningDecodeError::Disagree(field));
    }
    Ok(ev)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitor::event::{
        Advice, CandidateMatch, EventDetails, EventKind, EventReason, Identified, Level,
        SpiralDetails,
    };

    fn event() -> Event {
        Event {
            stamp_ns: 1_772_345_940_000_000_123,
            machine: "tg1".into(),
            level: Level::Warning,
            previous_level: Level::Warning,
            kind: EventKind::Spiral,
            probes: vec!["B8X".into(), "B8Y".into()],
            measured: None,
            predicted: Vec::new(),
            time_to_danger_s: Some(9724.4),
            message: "Update on tg1 at warning: growth rate changed.".into(),
            annunciation: None,
            details: EventDetails {
                reason: EventReason::Diagnosis,
                spiral: Some(SpiralDetails {
                    condition: Level::Warning,
                    best_candidate: Some("B8-journal".into()),
                    ranking: vec![
                        CandidateMatch {
                            eigenvalue_distance: 0.74,
                            hot_spot: "B8-journal".into(),
                            match_score: 0.9677,
                            shape_correlation: Some(0.9988),
                        },
                        CandidateMatch {
                            eigenvalue_distance: 11.69,
                            hot_spot: "sliprings".into(),
                            match_score: 3.7e-4,
                            shape_correlation: None,
                        },
                    ],
                    identified: Some(Identified {
                        hot_spot: "B8-journal".into(),
                        p: 9.98e-5,
                        q_per_s: 3.02e-3,
                        threshold_p_over_q: Some(0.0303),
                        margin: Some(-0.091),
                    }),
                    advice: Some(Advice {
                        hot_spot: "B8-journal".into(),
                        oil_bearing: Some("B8".into()),
                        oil_inlet_temperature_c: Some(42.8),
                        oil: AdviceOutcome::Raise,
                        speed_rpm: None,
                        speed: AdviceOutcome::NoneWithinTables,
                        from_oil_inlet_temperature_c: Some(39.96),
                        from_speed_rpm: 3000.0,
                        margin_per_s: 2.0e-5,
                    }),
                    changes: vec![Change::GrowthChanged, Change::TimeToDangerHalved],
                    ..SpiralDetails::default()
                }),
                vector_change: None,
            },
        }
    }

    /// The typed diagnosis fields of an encoded event, read back.
    fn fields_of(bytes: &[u8]) -> DiagnosisFields {
        let mut r = CdrReader::new(bytes).unwrap();
        r.i32("sec").unwrap();
        r.u32("nanosec").unwrap();
        for _ in 0..4 {
            r.string("s").unwrap();
        }
        let n = r.u32("probes").unwrap();
        for _ in 0..n {
            r.string("probes").unwrap();
        }
        r.u8("has_measured").unwrap();
        for _ in 0..4 {
            r.f64("f").unwrap();
        }
        r.string("direction").unwrap();
        r.f64("a").unwrap();
        r.f64("w").unwrap();
        r.u32("samples").unwrap();
        assert_eq!(r.u32("predicted").unwrap(), 0);
        r.f64("ttd").unwrap();
        decode_diagnosis(&mut r, bytes.len()).unwrap()
    }

    #[test]
    fn the_diagnosis_fields_round_trip_and_must_agree_with_event_json() {
        let e = event();
        let bytes = encode_event(&e, Encoding::Cdr);
        assert_eq!(decode_event_cdr(&bytes).unwrap(), e);
        let f = fields_of(&bytes);
        assert_eq!(f.reason, "diagnosis");
        assert_eq!(f.best_candidate, "B8-journal");
        assert_eq!(f.ranking.len(), 2);
        assert_eq!(f.ranking[0].0, "B8-journal");
        assert!(f.ranking[1].2.is_nan(), "no shape: NaN");
        assert_eq!(f.identified.as_ref().unwrap().1[3], -0.091);
        let ([_, bearing, oil, speed], [t, rpm, _, _]) = f.advice.clone().unwrap();
        assert_eq!(
            (bearing.as_str(), oil.as_str(), speed.as_str()),
            ("B8", "raise", "none_within_tables")
        );
        assert_eq!(t, 42.8);
        assert!(rpm.is_nan());
        assert_eq!(f.changes, ["growth_changed", "time_to_danger_halved"]);
        // Each typed field is checked against the JSON it travels with.
        let mut other = e.clone();
        let d = other.details.spiral.as_mut().unwrap();
        d.advice.as_mut().unwrap().oil_inlet_temperature_c = Some(43.0);
        assert_eq!(disagreement(&f, &other), Some("advice"));
        let mut other = e.clone();
        other.details.spiral.as_mut().unwrap().ranking.swap(0, 1);
        assert_eq!(disagreement(&f, &other), Some("ranking"));
        let mut other = e.clone();
        other.details.spiral.as_mut().unwrap().changes.pop();
        assert_eq!(disagreement(&f, &other), Some("changes"));
        let mut other = e.clone();
        other.details.spiral.as_mut().unwrap().identified = None;
        assert_eq!(disagreement(&f, &other), Some("identified"));
        // A data-quality event: no diagnosis, flags false, empty sequences.
        let dq = Event {
            details: EventDetails::reason(EventReason::StaleProbe),
            kind: EventKind::DataQuality,
            ..e
        };
        let bytes = encode_event(&dq, Encoding::Cdr);
        assert_eq!(decode_event_cdr(&bytes).unwrap(), dq);
        let f = fields_of(&bytes);
        assert!(f.identified.is_none() && f.advice.is_none() && f.ranking.is_empty());
        assert_eq!(
            (f.reason.as_str(), f.best_candidate.as_str()),
            ("stale_probe", "")
        );
    }
}
