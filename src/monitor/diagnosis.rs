//! Diagnosis updates: while a machine is at watch or above, the operator is told again
//! when the finding changes materially, not only when the level changes.
//!
//! What the operator was last told (by a level event or a diagnosis event) is kept as
//! a [`Told`]; every evaluation compares the current finding with it. Material
//! changes ([`Change`]): rotation established or reversed, the best candidate changed,
//! the stability margin crossed zero (by more than a 2-point deadband, so a margin
//! hovering at zero does not chatter), the time to danger halved, the period or the
//! growth rate left the previous 95 % interval. A diagnosis event is rate-limited per
//! machine (`levels.diagnosis_interval_s`, default 600 s, counted from the machine's
//! last spiral event of any reason); a change that arrives inside the interval is told
//! at the first evaluation after it, if it still holds then. A diagnosis event never
//! changes the level (ISA-18.2: the level logic alone raises and clears alarms).

use serde::{Deserialize, Serialize};

use super::evaluate::Finding;
use super::event::Direction;
use crate::sample::StampNs;

/// Margin deadband: a sign change counts once the new margin is this far past zero.
const MARGIN_DEADBAND: f64 = 0.02;

/// What the operator was last told about a machine's spiral.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Told {
    /// Rotation was established.
    pub rotation: bool,
    /// Sense of the spiral, when established.
    pub direction: Option<Direction>,
    /// Best candidate named.
    pub best_candidate: Option<String>,
    /// Stability margin told.
    pub margin: Option<f64>,
    /// Time to danger told, s.
    pub time_to_danger_s: Option<f64>,
    /// 95 % interval of the spiral period told, s.
    pub period_interval_s: Option<[f64; 2]>,
    /// 95 % interval of the growth rate told, 1/s.
    pub growth_interval: Option<[f64; 2]>,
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

/// Per machine: what was told, and when the last spiral event went out.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosisState {
    /// What the operator was last told (None below watch: the next watch starts over).
    pub told: Option<Told>,
    /// Stamp of the machine's last spiral event of any reason, ns.
    pub last_event_ns: Option<StampNs>,
}

/// The 95 % interval of the spiral period from the rate's: `2 pi / |rate|` over
/// `|rate| +- z sigma` (unbounded above when the interval reaches zero).
fn period_interval(rate: f64, half: f64) -> [f64; 2] {
    let lo = rate.abs() + half;
    let hi = rate.abs() - half;
    let tau = std::f64::consts::TAU;
    [tau / lo, if hi > 0.0 { tau / hi } else { f64::INFINITY }]
}

/// What the operator would be told now, from the current finding, best candidate and
/// margin; `z` is the interval's quantile (1.96 for 95 %).
pub fn told_now(f: &Finding, best_candidate: Option<&str>, margin: Option<f64>, z: f64) -> Told {
    let half = z * f.sigma_s_per_s;
    Told {
        rotation: f.rotation,
        direction: f.measured.direction,
        best_candidate: best_candidate.map(str::to_string),
        margin,
        time_to_danger_s: f.time_to_danger_s,
        period_interval_s: f.rotation.then(|| period_interval(f.s_per_s[1], half)),
        growth_interval: Some(f.measured.growth_rate_ci95),
    }
}

/// The material changes from `prev` (told) to `now` (would be told), in a fixed
/// order; `period_now` and `growth_now` are the current point estimates.
pub fn changes(prev: &Told, now: &Told, period_now: Option<f64>, growth_now: f64) -> Vec<Change> {
    let mut out = Vec::new();
    if now.rotation && !prev.rotation {
        out.push(Change::RotationEstablished);
    } else if let (Some(a), Some(b)) = (prev.direction, now.direction)
        && a != b
    {
        out.push(Change::RotationReversed);
    }
    if now.best_candidate.is_some() && now.best_candidate != prev.best_candidate {
        out.push(Change::BestCandidateChanged);
    }
    match (prev.margin, now.margin) {
        (None, Some(_)) => out.push(Change::MarginIdentified),
        (Some(a), Some(b)) if (a >= 0.0) != (b >= 0.0) && b.abs() >= MARGIN_DEADBAND => {
            out.push(Change::MarginCrossedZero)
        }
        _ => {}
    }
    match (prev.time_to_danger_s, now.time_to_danger_s) {
        (None, Some(_)) => out.push(Change::TimeToDangerHalved),
        (Some(a), Some(b)) if b <= 0.5 * a => out.push(Change::TimeToDangerHalved),
        _ => {}
    }
    if let (Some([lo, hi]), Some(p)) = (prev.period_interval_s, period_now)
        && prev.rotation
        && now.rotation
        && !(lo..=hi).contains(&p)
    {
        out.push(Change::PeriodChanged);
    }
    if let Some([lo, hi]) = prev.growth_interval
        && !(lo..=hi).contains(&growth_now)
    {
        out.push(Change::GrowthChanged);
    }
    out
}

/// Whether a diagnosis event may go out at `now` (the rate limit).
pub fn due(state: &DiagnosisState, now: StampNs, interval_s: f64) -> bool {
    match state.last_event_ns {
        None => true,
        Some(t) => now < t || (now - t) as f64 * 1e-9 >= interval_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn told() -> Told {
        Told {
            rotation: true,
            direction: Some(Direction::WithRotation),
            best_candidate: Some("B8-journal".into()),
            margin: Some(-0.05),
            time_to_danger_s: Some(7200.0),
            period_interval_s: Some([5000.0, 5800.0]),
            growth_interval: Some([1.5e-4, 2.3e-4]),
        }
    }

    #[test]
    fn material_changes_and_only_those() {
        let a = told();
        assert!(changes(&a, &a, Some(5400.0), 1.9e-4).is_empty());
        let mut b = a.clone();
        b.direction = Some(Direction::AgainstRotation);
        b.best_candidate = Some("sliprings".into());
        b.margin = Some(0.01); // inside the deadband: not a crossing yet
        b.time_to_danger_s = Some(3000.0);
        assert_eq!(
            changes(&a, &b, Some(6000.0), 2.5e-4),
            vec![
                Change::RotationReversed,
                Change::BestCandidateChanged,
                Change::TimeToDangerHalved,
                Change::PeriodChanged,
                Change::GrowthChanged
            ]
        );
        b.margin = Some(0.03);
        assert!(changes(&a, &b, Some(5400.0), 1.9e-4).contains(&Change::MarginCrossedZero));
        let none = Told::default();
        let c = changes(&none, &a, Some(5400.0), 1.9e-4);
        assert_eq!(
            c,
            vec![
                Change::RotationEstablished,
                Change::BestCandidateChanged,
                Change::MarginIdentified,
                Change::TimeToDangerHalved
            ]
        );
        assert_eq!(period_interval(-0.001, 0.002)[1], f64::INFINITY);
        let st = DiagnosisState {
            told: None,
            last_event_ns: Some(1_000_000_000_000),
        };
        assert!(!due(&st, 1_000_000_000_000 + 599_000_000_000, 600.0));
        assert!(due(&st, 1_000_000_000_000 + 600_000_000_000, 600.0));
    }
}
