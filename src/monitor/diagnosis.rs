//! Diagnosis updates: while a machine is at watch or above, the operator is told again
//! when the finding changes materially, not only when the level changes.
//!
//! What the operator was last told (by a level event or a diagnosis event) is kept as
//! a [`Told`]; every evaluation compares the current finding with it. Material
//! changes ([`Change`]): rotation established or reversed, the best candidate changed,
//! the stability margin crossed zero (by more than a 2-point deadband, so a margin
//! hovering at zero does not chatter), the time to danger halved (while it is longer
//! than the rate-limit interval: an imminent danger is not re-told), the period left the
//! previous 95 % interval and moved by at least 10 %, the growth rate left the previous
//! 95 % interval and moved by at least a quarter of the larger of the two rates and by
//! at least a tenth of an e-fold per alarm horizon (`0.1 / levels.horizon_s`, 1.4e-5 1/s
//! by default: slower changes do not alter what the operator should do).
//!
//! The rule (EEMUA 191 / ISA-18.2): a diagnosis event goes out only at watch or above,
//! only on a material change, no sooner than `levels.diagnosis_interval_s` (default
//! 600 s) after the machine's previous spiral event of any reason, and not while a
//! level change is pending (the condition differs from the level inside its on/off
//! delay: the level event, when it comes, carries the finding). A change that arrives
//! inside the interval is told at the first evaluation after it, if it still holds
//! then. Level events are never held back by this rule, and a diagnosis event never
//! changes the level (the level logic alone raises and clears alarms).

use serde::{Deserialize, Serialize};

use super::event::{Change, Direction};
use super::finding::Finding;
use crate::sample::StampNs;

/// Margin deadband: a sign change counts once the new margin is this far past zero.
const MARGIN_DEADBAND: f64 = 0.02;

/// A period change counts once it is at least this fraction of the period told.
const PERIOD_REL: f64 = 0.10;

/// A growth change counts once it is at least this fraction of the larger rate.
const GROWTH_REL: f64 = 0.25;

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
    /// Spiral period told, s.
    #[serde(default)]
    pub period_s: Option<f64>,
    /// Growth rate told, 1/s.
    #[serde(default)]
    pub growth_per_s: Option<f64>,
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
        period_s: f.rotation.then_some(f.measured.spiral_period_s).flatten(),
        growth_per_s: Some(f.measured.growth_rate_per_s),
    }
}

/// The material changes from `prev` (told) to `now` (would be told), in a fixed
/// order; `horizon_s` is the alarm horizon (the growth floor is `0.1 / horizon_s`),
/// `interval_s` the rate-limit interval: a time to danger shorter than it is not told
/// as halved again (the danger is imminent; the level says so).
pub fn changes(prev: &Told, now: &Told, horizon_s: f64, interval_s: f64) -> Vec<Change> {
    let mut out = Vec::new();
    if now.rotation && !prev.rotation {
        out.push(Change::RotationEstablished);
    } else if let (Some(a), Some(b)) = (prev.direction, now.direction)
        && prev.rotation
        && now.rotation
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
        (Some(a), Some(b)) if b <= 0.5 * a && b >= interval_s => {
            out.push(Change::TimeToDangerHalved)
        }
        _ => {}
    }
    if let (Some([lo, hi]), Some(told), Some(p)) =
        (prev.period_interval_s, prev.period_s, now.period_s)
        && prev.rotation
        && now.rotation
        && !(lo..=hi).contains(&p)
        && (p - told).abs() >= PERIOD_REL * told
    {
        out.push(Change::PeriodChanged);
    }
    if let (Some([lo, hi]), Some(told), Some(g)) =
        (prev.growth_interval, prev.growth_per_s, now.growth_per_s)
        && !(lo..=hi).contains(&g)
        && (g - told).abs() >= GROWTH_REL * g.abs().max(told.abs())
        && (g - told).abs() >= 0.1 / horizon_s
    {
        out.push(Change::GrowthChanged);
    }
    out
}

/// Whether a diagnosis event may go out at `now` (the rate limit, counted from the
/// machine's last spiral event of any reason).
pub fn due(state: &DiagnosisState, now: StampNs, interval_s: f64) -> bool {
    match state.last_event_ns {
        None => true,
        Some(t) => now < t || (now - t) as f64 * 1e-9 >= interval_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f64 = 7200.0;

    fn told() -> Told {
        Told {
            rotation: true,
            direction: Some(Direction::WithRotation),
            best_candidate: Some("B8-journal".into()),
            margin: Some(-0.05),
            time_to_danger_s: Some(7200.0),
            period_interval_s: Some([5000.0, 5800.0]),
            growth_interval: Some([1.5e-4, 2.3e-4]),
            period_s: Some(5400.0),
            growth_per_s: Some(1.9e-4),
        }
    }

    #[test]
    fn material_changes_and_only_those() {
        let a = told();
        assert!(changes(&a, &a, H, 600.0).is_empty());
        let mut b = a.clone();
        b.direction = Some(Direction::AgainstRotation);
        b.best_candidate = Some("sliprings".into());
        b.margin = Some(0.01); // inside the deadband: not a crossing yet
        b.time_to_danger_s = Some(3000.0);
        b.period_s = Some(6000.0);
        b.growth_per_s = Some(2.6e-4);
        assert_eq!(
            changes(&a, &b, H, 600.0),
            vec![
                Change::RotationReversed,
                Change::BestCandidateChanged,
                Change::TimeToDangerHalved,
                Change::PeriodChanged,
                Change::GrowthChanged
            ]
        );
        let mut soon = a.clone();
        soon.time_to_danger_s = Some(500.0);
        let mut sooner = a.clone();
        sooner.time_to_danger_s = Some(200.0);
        assert!(changes(&soon, &sooner, H, 600.0).is_empty());
        b.margin = Some(0.03);
        assert!(changes(&a, &b, H, 600.0).contains(&Change::MarginCrossedZero));
        let none = Told::default();
        let c = changes(&none, &a, H, 600.0);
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

    #[test]
    fn small_moves_outside_a_narrow_interval_are_not_material() {
        // A steady spiral: growth near zero with a narrow interval; the estimate
        // wanders out of it by far less than the floor 0.1 / horizon.
        let mut a = told();
        a.growth_interval = Some([-9.7e-7, 9.5e-7]);
        a.growth_per_s = Some(-9.3e-9);
        a.period_interval_s = Some([7150.0, 7250.0]);
        a.period_s = Some(7200.0);
        let mut b = a.clone();
        b.growth_per_s = Some(1.5e-6);
        b.period_s = Some(7300.0); // out of the interval, but only 1.4 %
        assert!(
            changes(&a, &b, H, 600.0).is_empty(),
            "{:?}",
            changes(&a, &b, H, 600.0)
        );
        b.growth_per_s = Some(2.0e-5);
        b.period_s = Some(8000.0);
        assert_eq!(
            changes(&a, &b, H, 600.0),
            vec![Change::PeriodChanged, Change::GrowthChanged]
        );
    }
}
