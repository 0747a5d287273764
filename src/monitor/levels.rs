//! Level logic of INTERFACES.md: normal / watch / warning / alarm from the latest
//! finding, with on/off delays, a deadband on the growth test and on the alert
//! amplitude, alarm latching until acknowledged, and re-alarm when an acknowledged
//! alarm worsens (alarm-management practice, ISA-18.2 / EEMUA 191).

use serde::{Deserialize, Serialize};

use super::config::LevelConfig;
use super::event::Level;
use crate::sample::StampNs;

/// z-score of the growth rate for a 95% interval above zero (two-sided 1.96).
pub const Z95: f64 = 1.96;

/// What the level logic needs from one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelInputs {
    /// A spiral (or drift) is there beyond noise.
    pub significant: bool,
    /// Growth rate over its standard deviation.
    pub growth_z: f64,
    /// Fitted growth rate alpha, 1/s.
    pub growth_rate_per_s: f64,
    /// Current amplitude of the leading probe, um pp.
    pub amplitude_um_pp: f64,
    /// Projected time to the danger amplitude, s.
    pub time_to_danger_s: Option<f64>,
    /// The trend is an increasing spiral (rotating, growing materially: see
    /// `monitor::trend`): the one trend that can raise a warning.
    pub increasing: bool,
    /// A spiral is seen (increasing, steady or decaying): watch.
    pub spiral_seen: bool,
    /// The model predicts an increasing spiral at this operating point.
    pub model_unstable: bool,
    /// Alert amplitude, um pp.
    pub alert_um_pp: f64,
    /// Danger amplitude, um pp.
    pub danger_um_pp: f64,
}

/// Level state of one machine (serialised with the snapshot).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LevelState {
    /// Current level.
    pub level: Level,
    /// Level the latest evaluation called for (before delays and latching).
    pub raw: Level,
    /// The latched alarm has been acknowledged.
    pub acknowledged: bool,
    /// Since when the condition has been at least watch / warning / alarm, ns.
    above_since: [Option<StampNs>; 3],
    /// Since when the condition has been below the current level, ns.
    below_since: Option<StampNs>,
    /// Amplitude and time to danger when the alarm was acknowledged.
    ack_amplitude: f64,
    ack_ttd: Option<f64>,
}

impl Default for LevelState {
    fn default() -> Self {
        LevelState {
            level: Level::Normal,
            raw: Level::Normal,
            acknowledged: false,
            above_since: [None; 3],
            below_since: None,
            ack_amplitude: 0.0,
            ack_ttd: None,
        }
    }
}

/// Result of one update.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Step {
    /// The level changed (or re-alarmed) from this one.
    pub changed_from: Option<Level>,
    /// This is a re-alarm of an acknowledged alarm.
    pub realarm: bool,
}

fn idx(l: Level) -> usize {
    match l {
        Level::Normal => usize::MAX,
        Level::Watch => 0,
        Level::Warning => 1,
        Level::Alarm => 2,
    }
}

const UP: [Level; 3] = [Level::Watch, Level::Warning, Level::Alarm];

impl LevelState {
    /// The level the inputs call for, with the deadbands relative to the current level.
    pub fn condition(&self, i: &LevelInputs, cfg: &LevelConfig) -> Level {
        let z_on = if self.level >= Level::Warning {
            Z95 - cfg.deadband_sigma
        } else {
            Z95
        };
        // Growth must be statistically clear of zero AND physically relevant: the
        // amplitude doubles, or reaches danger, within levels.growth_horizon_s (the
        // doubling test holds down to twice that time once at warning).
        let doubling_s = if self.level >= Level::Warning {
            2.0 * cfg.growth_horizon_s
        } else {
            cfg.growth_horizon_s
        };
        let relevant = i.growth_rate_per_s * doubling_s >= std::f64::consts::LN_2
            || i.time_to_danger_s
                .is_some_and(|t| t <= cfg.growth_horizon_s);
        let growing = i.increasing && i.significant && i.growth_z > z_on && relevant;
        let alert = if self.level == Level::Alarm {
            i.alert_um_pp * (1.0 - cfg.deadband_pct / 100.0)
        } else {
            i.alert_um_pp
        };
        let soon = i.time_to_danger_s.is_some_and(|t| t <= cfg.horizon_s);
        if growing && (soon || i.amplitude_um_pp >= alert) {
            Level::Alarm
        } else if growing {
            Level::Warning
        } else if (i.significant && i.spiral_seen) || i.model_unstable {
            Level::Watch
        } else {
            Level::Normal
        }
    }

    /// One evaluation at `now`.
    pub fn update(&mut self, now: StampNs, i: &LevelInputs, cfg: &LevelConfig) -> Step {
        let raw = self.condition(i, cfg);
        self.raw = raw;
        for l in UP {
            let k = idx(l);
            if raw >= l {
                self.above_since[k].get_or_insert(now);
            } else {
                self.above_since[k] = None;
            }
        }
        let on = (cfg.on_delay_s * 1e9) as i64;
        let off = (cfg.off_delay_s * 1e9) as i64;
        let prev = self.level;
        // Up: the highest level whose condition has held for the on-delay.
        let mut target = prev;
        for l in UP {
            if l > prev
                && let Some(t0) = self.above_since[idx(l)]
                && now.saturating_sub(t0) >= on
            {
                target = l;
            }
        }
        if target > prev {
            self.level = target;
            self.below_since = None;
            self.acknowledged = false;
            return Step {
                changed_from: Some(prev),
                realarm: false,
            };
        }
        // Re-alarm: an acknowledged alarm that has got worse.
        if prev == Level::Alarm && self.acknowledged && raw == Level::Alarm {
            let crossed_danger =
                i.amplitude_um_pp >= i.danger_um_pp && self.ack_amplitude < i.danger_um_pp;
            let sooner = match (self.ack_ttd, i.time_to_danger_s) {
                (Some(a), Some(b)) => b < 0.5 * a,
                (None, Some(_)) => true,
                _ => false,
            };
            if crossed_danger || sooner {
                self.acknowledged = false;
                return Step {
                    changed_from: Some(prev),
                    realarm: true,
                };
            }
        }
        if raw < prev {
            let since = *self.below_since.get_or_insert(now);
            let latched = prev == Level::Alarm && !self.acknowledged;
            if !latched && now.saturating_sub(since) >= off {
                self.level = raw;
                self.below_since = None;
                self.acknowledged = false;
                return Step {
                    changed_from: Some(prev),
                    realarm: false,
                };
            }
        } else {
            self.below_since = None;
        }
        Step::default()
    }

    /// Operator acknowledgement. Returns the previous level if the level changed
    /// (an alarm whose condition has already cleared drops at once).
    pub fn acknowledge(&mut self, _now: StampNs) -> Option<Level> {
        if self.level != Level::Alarm || self.acknowledged {
            return None;
        }
        self.acknowledged = true;
        if self.raw < Level::Alarm && self.below_since.is_some() {
            let prev = self.level;
            self.level = self.raw;
            self.acknowledged = false;
            self.below_since = None;
            return Some(prev);
        }
        None
    }

    /// Remember the alarm's state at acknowledgement (for re-alarm).
    pub fn note_ack_state(&mut self, amplitude: f64, ttd: Option<f64>) {
        self.ack_amplitude = amplitude;
        self.ack_ttd = ttd;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(z: f64, amp: f64) -> LevelInputs {
        LevelInputs {
            significant: true,
            growth_z: z,
            growth_rate_per_s: 1e-4,
            amplitude_um_pp: amp,
            time_to_danger_s: None,
            increasing: true,
            spiral_seen: true,
            model_unstable: false,
            alert_um_pp: 165.0,
            danger_um_pp: 240.0,
        }
    }

    #[test]
    fn delays_latch_and_acknowledge() {
        let cfg = LevelConfig::default();
        let mut s = LevelState::default();
        let sec = 1_000_000_000i64;
        // Warning condition must hold for the on-delay (300 s).
        assert_eq!(s.update(0, &inputs(5.0, 100.0), &cfg).changed_from, None);
        assert_eq!(
            s.update(200 * sec, &inputs(5.0, 100.0), &cfg).changed_from,
            None
        );
        assert_eq!(
            s.update(300 * sec, &inputs(5.0, 100.0), &cfg).changed_from,
            Some(Level::Normal)
        );
        assert_eq!(s.level, Level::Warning);
        // A trend that is not an increasing spiral (a drift, a step) never warns:
        // watch at most, and only where a spiral is seen.
        let drift = LevelInputs {
            increasing: false,
            spiral_seen: false,
            ..inputs(9.0, 200.0)
        };
        assert_eq!(LevelState::default().condition(&drift, &cfg), Level::Normal);
        let steady = LevelInputs {
            increasing: false,
            ..inputs(9.0, 200.0)
        };
        assert_eq!(LevelState::default().condition(&steady, &cfg), Level::Watch);
        // Deadband: z = 1.7 keeps the warning.
        s.update(400 * sec, &inputs(1.7, 100.0), &cfg);
        assert_eq!(s.raw, Level::Warning);
        // Alarm on amplitude, latched after the condition clears.
        s.update(500 * sec, &inputs(5.0, 170.0), &cfg);
        s.update(800 * sec, &inputs(5.0, 170.0), &cfg);
        assert_eq!(s.level, Level::Alarm);
        let mut quiet = inputs(0.0, 50.0);
        quiet.significant = false;
        for k in 0..30 {
            s.update((900 + 100 * k) * sec, &quiet, &cfg);
        }
        assert_eq!(s.level, Level::Alarm, "latched until acknowledged");
        assert_eq!(s.acknowledge(4000 * sec), Some(Level::Alarm));
        assert_eq!(s.level, Level::Normal);
    }

    #[test]
    fn significant_but_negligible_growth_does_not_warn() {
        let cfg = LevelConfig::default();
        let s = LevelState::default();
        // z = 8 but doubling in 8 days (alpha = 1e-6 1/s): watch, not warning.
        let mut i = inputs(8.0, 100.0);
        i.growth_rate_per_s = 1e-6;
        assert_eq!(s.condition(&i, &cfg), Level::Watch);
        // Doubling in 24 h exactly (the default floor): growth.
        i.growth_rate_per_s = std::f64::consts::LN_2 / cfg.growth_horizon_s;
        assert_eq!(s.condition(&i, &cfg), Level::Warning);
        // Slow, but danger projected within the growth horizon: growth.
        i.growth_rate_per_s = 1e-6;
        i.time_to_danger_s = Some(0.5 * cfg.growth_horizon_s);
        assert_eq!(s.condition(&i, &cfg), Level::Warning);
        // Hysteresis: at warning, doubling within twice the horizon still holds.
        let mut w = LevelState {
            level: Level::Warning,
            ..LevelState::default()
        };
        i.time_to_danger_s = None;
        i.growth_rate_per_s = std::f64::consts::LN_2 / (1.5 * cfg.growth_horizon_s);
        assert_eq!(w.condition(&i, &cfg), Level::Warning);
        assert_eq!(s.condition(&i, &cfg), Level::Watch);
        i.growth_rate_per_s = 1e-6;
        w.level = Level::Warning;
        assert_eq!(w.condition(&i, &cfg), Level::Watch);
    }

    #[test]
    fn acknowledged_alarm_realarms_when_it_worsens() {
        let cfg = LevelConfig::default();
        let mut s = LevelState::default();
        let sec = 1_000_000_000i64;
        let mut i = inputs(5.0, 100.0);
        i.time_to_danger_s = Some(3000.0);
        s.update(0, &i, &cfg);
        s.update(300 * sec, &i, &cfg);
        assert_eq!(s.level, Level::Alarm);
        s.note_ack_state(100.0, Some(3000.0));
        assert_eq!(s.acknowledge(310 * sec), None, "condition still active");
        assert!(s.acknowledged);
        // Same condition: no new event.
        assert_eq!(s.update(360 * sec, &i, &cfg), Step::default());
        // Danger now projected in less than half the time: re-alarm.
        i.time_to_danger_s = Some(1000.0);
        let step = s.update(420 * sec, &i, &cfg);
        assert!(step.realarm);
        assert_eq!(step.changed_from, Some(Level::Alarm));
        assert!(!s.acknowledged);
    }
}
