//! Events the Monitor emits: the warning/status JSON of INTERFACES.md ("Outputs").
//! These types are the contract with every sink (stdout, Zenoh, ROS 2, MCAP recorder).

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

pub use super::reason::EventReason;
pub use super::trend::Trend;
pub use crate::physics::{
    Advice, Annunciation, CandidateMatch, Clamped, Direction, Identified, Level,
};
use crate::sample::StampNs;

/// What an event is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A finding from the measured 1X trend.
    Spiral,
    /// The model predicts an increasing spiral at the current operating point.
    ModelAdvisory,
    /// Stale probes, rejected input and similar.
    DataQuality,
    /// The 1X vector stepped or drifted: reported, not a spiral (like the acceptance
    /// regions of plant monitoring systems); never raises the level.
    VectorChange,
}

impl EventKind {
    /// The snake-case spelling (JSON `kind`).
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Spiral => "spiral",
            EventKind::ModelAdvisory => "model_advisory",
            EventKind::DataQuality => "data_quality",
            EventKind::VectorChange => "vector_change",
        }
    }
}

/// The spiral measured from the 1X trend over the fit window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// Growth rate alpha of the spiral, 1/s (positive: increasing).
    pub growth_rate_per_s: f64,
    /// 95% interval of the growth rate, 1/s.
    pub growth_rate_ci95: [f64; 2],
    /// Period of one turn of the spiral, s (null when no rotation is established).
    pub spiral_period_s: Option<f64>,
    /// Sense of the spiral (null when no rotation is established).
    pub direction: Option<Direction>,
    /// Current 1X amplitude of the leading probe, um pp.
    pub amplitude_um_pp: f64,
    /// Length of the data window the fit rests on, s.
    pub fit_window_s: f64,
    /// Number of samples in the fit.
    pub samples: usize,
}

/// The model's thermal eigenvalue for one hot-spot candidate at the current speed and
/// oil state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Predicted {
    /// Hot-spot name from the rotor model.
    pub hot_spot: String,
    /// Real part of the thermal eigenvalue, 1/s.
    pub alpha_per_s: f64,
    /// Spiral period `2 pi / |nu - Omega|`, s.
    pub spiral_period_s: f64,
    /// Sense of the predicted spiral.
    pub direction: Direction,
    /// Speed the prediction was made at, rpm.
    pub speed_rpm: f64,
    /// Oil inlet temperature the prediction was made at, degC (null if unknown).
    pub oil_inlet_temperature_c: Option<f64>,
}

/// One event: a level change, a re-alarm, an advisory or a data-quality notice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Sample time of the evaluation, ns since the Unix epoch (trace time in replay).
    pub stamp_ns: StampNs,
    /// Machine id.
    pub machine: String,
    /// Level after this event.
    pub level: Level,
    /// Level before this event.
    pub previous_level: Level,
    /// What the event is about.
    pub kind: EventKind,
    /// Probe ids the finding rests on.
    pub probes: Vec<String>,
    /// The measured spiral, if any.
    pub measured: Option<Measured>,
    /// One prediction per hot-spot candidate (empty in model-free mode).
    pub predicted: Vec<Predicted>,
    /// Projected time until the danger amplitude is reached, s.
    pub time_to_danger_s: Option<f64>,
    /// One sentence for an operator.
    pub message: String,
    /// Why the daemon's alarm management did not annunciate it (shelved, suppressed by
    /// the machine state, out of service); absent: annunciated. The Monitor never sets
    /// it, so `replay` never writes it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub annunciation: Option<Annunciation>,
    /// Why it was emitted and, for spiral and advisory events, the details of the
    /// assessment; flattened into the JSON object.
    #[serde(flatten)]
    pub details: EventDetails,
}

impl Event {
    /// Why the event was emitted.
    pub fn reason(&self) -> EventReason {
        self.details.reason
    }

    /// The assessment details of a level event (None for data quality).
    pub fn spiral(&self) -> Option<&SpiralDetails> {
        self.details.spiral.as_ref()
    }
}

/// The fields of an event beyond the common ones: its reason, and for level events
/// (spiral, advisory) the details of the assessment.
#[derive(Debug, Clone, PartialEq)]
pub struct EventDetails {
    /// Why the event was emitted (JSON `reason`).
    pub reason: EventReason,
    /// Details of the assessment (level events only; None for data quality).
    pub spiral: Option<SpiralDetails>,
    /// The change of a vector-change event (JSON `vector_change`).
    pub vector_change: Option<VectorChange>,
}

impl EventDetails {
    /// Details of an event that carries only its reason (data quality).
    pub fn reason(reason: impl Into<EventReason>) -> Self {
        EventDetails {
            reason: reason.into(),
            spiral: None,
            vector_change: None,
        }
    }
}

/// What a level event says beyond the measured and predicted spiral: the state of the
/// level logic and the comparison with the rotor model.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SpiralDetails {
    /// The latched alarm has been acknowledged (JSON `acknowledged`).
    pub acknowledged: bool,
    /// The level the latest evaluation called for, before delays and latching (JSON
    /// `condition`).
    pub condition: Level,
    /// Start of the current steady-state segment, ns (JSON `segment_start_ns`, absent
    /// while stopped).
    pub segment_start_ns: Option<StampNs>,
    /// Hot-spot candidate with the highest match score, shape and eigenvalue (JSON
    /// `best_candidate`).
    pub best_candidate: Option<String>,
    /// Distance of every candidate from the measured spiral, in combined standard
    /// deviations (JSON `candidate_distance`, written with `best_candidate`).
    pub candidate_distance: BTreeMap<String, f64>,
    /// Every candidate's match with the measured spiral, best first: match score,
    /// shape correlation and eigenvalue distance (JSON `ranking`, written with
    /// `best_candidate`).
    pub ranking: Vec<CandidateMatch>,
    /// p and q identified for the best candidate (JSON `identified`; its margin is
    /// repeated as `stability_margin`).
    pub identified: Option<Identified>,
    /// Why p and q were not identified for the best candidate, one clause (JSON
    /// `not_identified`; absent when identified or not tried): e.g. an identified q
    /// that is not physical.
    pub not_identified: Option<String>,
    /// What of the operating point lies outside the rotor model's tables, where its
    /// predictions are the tables' edge values (JSON `clamped`; absent when nothing
    /// is clamped).
    pub clamped: Vec<Clamped>,
    /// Whether the finding is significant beyond noise (JSON `significant`; absent
    /// without a finding).
    pub significant: Option<bool>,
    /// Growth rate over its standard deviation (JSON `growth_z`; absent without a
    /// finding).
    pub growth_z: Option<f64>,
    /// The model's advice for the identified spiral (JSON `advice`; absent without).
    pub advice: Option<Advice>,
    /// What changed materially since the operator was last told (JSON `changes`;
    /// diagnosis events only).
    pub changes: Vec<Change>,
    /// What the trend is doing (JSON `trend`; absent in events written before it).
    pub trend: Option<Trend>,
}

/// Whether a vector change came at once or over time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChangeShape {
    /// At a change point (within a minute or two).
    Step,
    /// Over time, without rotating.
    Drift,
}

/// How one probe's 1X vector changed (fields in the JSON's alphabetical order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeChange {
    /// Direction of the change as a phase lag (the 1X convention), degrees in
    /// [0, 360).
    pub angle_deg: f64,
    /// Probe id.
    pub probe: String,
    /// Size of the change, um pp.
    pub size_um_pp: f64,
}

/// A vector change (JSON `vector_change` of a `vector_change` event; fields in the
/// JSON's alphabetical order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VectorChange {
    /// When it began: the change point of a step, the reference time of a drift, ns.
    pub at_ns: StampNs,
    /// Over how long it happened, s.
    pub over_s: f64,
    /// Per probe, the change, largest first.
    pub probes: Vec<ProbeChange>,
    /// Step or drift.
    pub shape: ChangeShape,
}

/// The flattened JSON form of [`EventDetails`]: keys in alphabetical order, as the
/// map that held them before they were typed wrote them.
#[derive(Serialize)]
struct FlatRef<'a> {
    #[serde(skip_serializing_if = "Option::is_none")]
    acknowledged: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    advice: Option<&'a Advice>,
    #[serde(skip_serializing_if = "Option::is_none")]
    best_candidate: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    candidate_distance: Option<&'a BTreeMap<String, f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    changes: Option<&'a [Change]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    clamped: Option<&'a [Clamped]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    condition: Option<Level>,
    #[serde(skip_serializing_if = "Option::is_none")]
    growth_z: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    identified: Option<SortedIdentified<'a>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    not_identified: Option<&'a str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    ranking: Option<&'a [CandidateMatch]>,
    reason: EventReason,
    #[serde(skip_serializing_if = "Option::is_none")]
    segment_start_ns: Option<StampNs>,
    #[serde(skip_serializing_if = "Option::is_none")]
    significant: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    stability_margin: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    trend: Option<Trend>,
    #[serde(skip_serializing_if = "Option::is_none")]
    vector_change: Option<&'a VectorChange>,
}

/// [`Identified`] with its keys in alphabetical order (the event JSON's spelling).
#[derive(Serialize)]
struct SortedIdentified<'a> {
    hot_spot: &'a str,
    margin: Option<f64>,
    p: f64,
    q_per_s: f64,
    threshold_p_over_q: Option<f64>,
}

/// The flattened JSON form read back; `stability_margin` repeats `identified.margin`.
/// Non-finite numbers were written as `null` and read back as NaN.
#[derive(Deserialize)]
struct Flat {
    acknowledged: Option<bool>,
    advice: Option<Advice>,
    changes: Option<Vec<Change>>,
    clamped: Option<Vec<Clamped>>,
    best_candidate: Option<String>,
    candidate_distance: Option<BTreeMap<String, Num>>,
    condition: Option<Level>,
    #[serde(default, deserialize_with = "present_num")]
    growth_z: Option<f64>,
    identified: Option<LooseIdentified>,
    not_identified: Option<String>,
    ranking: Option<Vec<LooseMatch>>,
    reason: EventReason,
    segment_start_ns: Option<StampNs>,
    significant: Option<bool>,
    trend: Option<Trend>,
    vector_change: Option<VectorChange>,
}

/// A number that may have been written as `null` (NaN or infinite).
#[derive(Deserialize)]
#[serde(transparent)]
struct Num(#[serde(deserialize_with = "num")] f64);

fn num<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

fn present_num<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
    num(d).map(Some)
}

/// [`CandidateMatch`] as read back (a NaN distance was written as `null`).
#[derive(Deserialize)]
struct LooseMatch {
    #[serde(deserialize_with = "num")]
    eigenvalue_distance: f64,
    hot_spot: String,
    #[serde(deserialize_with = "num")]
    match_score: f64,
    shape_correlation: Option<f64>,
}

/// [`Identified`] as read back (p and q may be `null`).
#[derive(Deserialize)]
struct LooseIdentified {
    hot_spot: String,
    #[serde(deserialize_with = "num")]
    p: f64,
    #[serde(deserialize_with = "num")]
    q_per_s: f64,
    threshold_p_over_q: Option<f64>,
    margin: Option<f64>,
}

impl Serialize for EventDetails {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let d = self.spiral.as_ref();
        let best = d.and_then(|d| d.best_candidate.as_deref());
        let identified = d.and_then(|d| d.identified.as_ref());
        FlatRef {
            acknowledged: d.map(|d| d.acknowledged),
            advice: d.and_then(|d| d.advice.as_ref()),
            changes: d.map(|d| d.changes.as_slice()).filter(|c| !c.is_empty()),
            clamped: d.map(|d| d.clamped.as_slice()).filter(|c| !c.is_empty()),
            best_candidate: best,
            candidate_distance: d.filter(|_| best.is_some()).map(|d| &d.candidate_distance),
            condition: d.map(|d| d.condition),
            growth_z: d.and_then(|d| d.growth_z),
            identified: identified.map(|i| SortedIdentified {
                hot_spot: &i.hot_spot,
                margin: i.margin,
                p: i.p,
                q_per_s: i.q_per_s,
                threshold_p_over_q: i.threshold_p_over_q,
            }),
            not_identified: d.and_then(|d| d.not_identified.as_deref()),
            // Also without a best candidate: the ranking shows why none matches.
            ranking: d
                .filter(|d| !d.ranking.is_empty())
                .map(|d| d.ranking.as_slice()),
            reason: self.reason,
            segment_start_ns: d.and_then(|d| d.segment_start_ns),
            significant: d.and_then(|d| d.significant),
            stability_margin: identified.and_then(|i| i.margin),
            trend: d.and_then(|d| d.trend),
            vector_change: self.vector_change.as_ref(),
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for EventDetails {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let f = Flat::deserialize(d)?;
        let spiral = (f.acknowledged.is_some() || f.condition.is_some()).then(|| SpiralDetails {
            acknowledged: f.acknowledged.unwrap_or(false),
            condition: f.condition.unwrap_or(Level::Normal),
            segment_start_ns: f.segment_start_ns,
            best_candidate: f.best_candidate,
            candidate_distance: f
                .candidate_distance
                .unwrap_or_default()
                .into_iter()
                .map(|(k, v)| (k, v.0))
                .collect(),
            identified: f.identified.map(|i| Identified {
                hot_spot: i.hot_spot,
                p: i.p,
                q_per_s: i.q_per_s,
                threshold_p_over_q: i.threshold_p_over_q,
                margin: i.margin,
            }),
            not_identified: f.not_identified,
            clamped: f.clamped.unwrap_or_default(),
            ranking: f
                .ranking
                .unwrap_or_default()
                .into_iter()
                .map(|r| CandidateMatch {
                    eigenvalue_distance: r.eigenvalue_distance,
                    hot_spot: r.hot_spot,
                    match_score: r.match_score,
                    shape_correlation: r.shape_correlation,
                })
                .collect(),
            significant: f.significant,
            growth_z: f.growth_z,
            advice: f.advice,
            changes: f.changes.unwrap_or_default(),
            trend: f.trend,
        });
        Ok(EventDetails {
            reason: f.reason,
            spiral,
            vector_change: f.vector_change,
        })
    }
}

#[cfg(test)]
mod tests {
    use serde_json::{Value, json};

    use super::*;
    use crate::monitor::reason::RejectReason;

    /// The map the details were written from before they were typed (keys sorted by
    /// serde_json's map).
    fn old_map(d: &EventDetails) -> serde_json::Map<String, Value> {
        let mut m = serde_json::Map::new();
        m.insert("reason".into(), Value::String(d.reason.as_str().into()));
        if let Some(v) = &d.vector_change {
            m.insert("vector_change".into(), json!(v));
        }
        let Some(s) = &d.spiral else {
            return m;
        };
        if let Some(t) = s.trend {
            m.insert("trend".into(), json!(t));
        }
        m.insert("acknowledged".into(), Value::Bool(s.acknowledged));
        m.insert("condition".into(), json!(s.condition));
        if let Some(t) = s.segment_start_ns {
            m.insert("segment_start_ns".into(), json!(t));
        }
        if let Some(b) = &s.best_candidate {
            m.insert("best_candidate".into(), Value::String(b.clone()));
            let d: serde_json::Map<String, Value> = s
                .candidate_distance
                .iter()
                .map(|(k, v)| (k.clone(), json!(v)))
                .collect();
            m.insert("candidate_distance".into(), Value::Object(d));
        }
        if let Some(i) = &s.identified {
            m.insert("identified".into(), json!(i));
            if let Some(mg) = i.margin {
                m.insert("stability_margin".into(), json!(mg));
            }
        }
        if let Some(sig) = s.significant {
            m.insert("significant".into(), Value::Bool(sig));
        }
        if let Some(z) = s.growth_z {
            m.insert("growth_z".into(), json!(z));
        }
        m
    }

    #[test]
    fn details_serialise_as_the_untyped_map_did_and_read_back() {
        let full = SpiralDetails {
            acknowledged: true,
            condition: Level::Alarm,
            segment_start_ns: Some(1_765_584_000_000_000_000),
            best_candidate: Some("B8-journal".into()),
            candidate_distance: [
                ("sliprings".to_string(), 7.25),
                ("B8-journal".into(), f64::NAN),
            ]
            .into_iter()
            .collect(),
            ranking: Vec::new(),
            identified: Some(Identified {
                hot_spot: "B8-journal".into(),
                p: 1.9e-3,
                q_per_s: 8.3e-4,
                threshold_p_over_q: None,
                margin: Some(-0.25),
            }),
            not_identified: None,
            clamped: Vec::new(),
            significant: Some(true),
            growth_z: Some(4.5),
            advice: None,
            changes: Vec::new(),
            trend: Some(Trend::IncreasingSpiral),
        };
        let cases = [
            EventDetails::reason(RejectReason::OutOfOrder),
            EventDetails::reason(EventReason::StaleProbe),
            EventDetails {
                reason: EventReason::Realarm,
                spiral: Some(full.clone()),
                vector_change: None,
            },
            EventDetails {
                reason: EventReason::Level,
                spiral: Some(SpiralDetails {
                    identified: None,
                    best_candidate: None,
                    segment_start_ns: None,
                    ..full.clone()
                }),
                vector_change: None,
            },
            EventDetails {
                reason: EventReason::VectorChange,
                spiral: None,
                vector_change: Some(VectorChange {
                    shape: ChangeShape::Step,
                    at_ns: 1_765_584_000_000_000_000,
                    over_s: 75.0,
                    probes: vec![ProbeChange {
                        probe: "B8X".into(),
                        size_um_pp: 22.0,
                        angle_deg: 130.0,
                    }],
                }),
            },
        ];
        for d in &cases {
            let typed = serde_json::to_string(d).unwrap();
            let old = serde_json::to_string(&old_map(d)).unwrap();
            assert_eq!(typed, old);
            let back: EventDetails = serde_json::from_str(&typed).unwrap();
            // NaN distances read back as null, which is not a number: compare the text.
            assert_eq!(serde_json::to_string(&back).unwrap(), typed);
        }
    }
}

/// A material change of the finding since the operator was last told (JSON
/// `changes` of a diagnosis event).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Change {
    /// The spiral's rotation (period, direction) is now established.
    RotationEstablished,
    /// The spiral turns the other way.
    RotationReversed,
    /// Another hot-spot candidate explains the spiral best (or one is named for the
    /// first time).
    BestCandidateChanged,
    /// The stability margin is known for the first time.
    MarginIdentified,
    /// The stability margin crossed zero.
    MarginCrossedZero,
    /// The projected time to the danger amplitude halved (or appeared).
    TimeToDangerHalved,
    /// The spiral period left the previous 95 % interval.
    PeriodChanged,
    /// The growth rate left the previous 95 % interval.
    GrowthChanged,
}

impl Change {
    /// A few words for the operator.
    pub fn words(self) -> &'static str {
        match self {
            Change::RotationEstablished => "rotation established",
            Change::RotationReversed => "rotation reversed",
            Change::BestCandidateChanged => "best candidate changed",
            Change::MarginIdentified => "stability margin identified",
            Change::MarginCrossedZero => "stability margin crossed zero",
            Change::TimeToDangerHalved => "time to danger halved",
            Change::PeriodChanged => "period changed",
            Change::GrowthChanged => "growth rate changed",
        }
    }
}
