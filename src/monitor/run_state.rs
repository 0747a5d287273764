//! The machine state from the speed signal ([`RunState`]): stopped, slow roll,
//! run-up, coast-down, at speed, or steady off the running speed, and the slow-roll
//! (runout) vector learnt per probe while in slow roll ([`SlowRoll`]).
//!
//! The speed trend is a robust slope (Theil-Sen: the median of the pairwise slopes)
//! of speed points at least [`POINT_SPACING_S`] apart over the last
//! [`SLOPE_WINDOW_S`], so single wrong speeds do not move it. A ramp starts at
//! `operating.ramp_rpm_per_min` and ends below half of it (hysteresis): speed wander
//! at running speed (+-50 rpm over minutes: tens of rpm/min at most) stays `at_speed`,
//! a real run-up or coast-down (hundreds of rpm/min) is seen within a minute.
//!
//! This file needs nothing of the machine state, so `machine.rs` can hold its types
//! without an import cycle; the glue is in `segment.rs`.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::config::MachineConfig;
use crate::sample::StampNs;

/// Speed points for the slope are taken at least this far apart, s.
pub const POINT_SPACING_S: f64 = 5.0;

/// The slope is fitted over the speed points of this last stretch of time, s.
pub const SLOPE_WINDOW_S: f64 = 60.0;

/// The slope needs points spanning at least this long, s.
const MIN_SLOPE_SPAN_S: f64 = 20.0;

/// Most speed points kept (the window at the point spacing, and one).
const MAX_POINTS: usize = 13;

/// Slow-roll samples a probe needs before its runout vector is used and reported.
pub const MIN_SLOW_ROLL_SAMPLES: u64 = 10;

/// The machine state from the speed signal (status `machine_state`, snake_case).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunState {
    /// No samples yet, or the speed below `operating.slow_roll_min_rpm`.
    #[default]
    Stopped,
    /// Steady low speed in `[operating.slow_roll_min_rpm, operating.slow_roll_max_rpm]`
    /// (turning gear, slow roll): the 1X vector is the probe's runout.
    SlowRoll,
    /// Speed rising faster than `operating.ramp_rpm_per_min`.
    RunUp,
    /// Speed falling faster than `operating.ramp_rpm_per_min`.
    CoastDown,
    /// Steady within `operating.at_speed_band_rpm` of the running speed
    /// (`speed_class_rpm`).
    AtSpeed,
    /// Steady above slow roll but away from the running speed (a hold during a
    /// run-up, a test at reduced speed).
    OffSpeed,
}

impl RunState {
    /// The snake-case name (status).
    pub fn as_str(self) -> &'static str {
        match self {
            RunState::Stopped => "stopped",
            RunState::SlowRoll => "slow_roll",
            RunState::RunUp => "run_up",
            RunState::CoastDown => "coast_down",
            RunState::AtSpeed => "at_speed",
            RunState::OffSpeed => "off_speed",
        }
    }

    /// Whether the spiral may be fitted (and the noise-based sensor tests run): only
    /// at a steady speed above slow roll. In a run-up or coast-down the 1X vector
    /// follows the speed (resonances), not the thermal bow.
    pub fn allows_spiral_fit(self) -> bool {
        matches!(self, RunState::AtSpeed | RunState::OffSpeed)
    }
}

/// Follows the machine state from the speeds of its 1X samples (kept per machine).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunTracker {
    /// The current state.
    pub state: RunState,
    /// When it was entered, ns (None: no sample yet).
    pub since_ns: Option<StampNs>,
    /// The latest robust speed slope, rpm/min (None: not enough points yet).
    pub slope_rpm_per_min: Option<f64>,
    /// Speed points of the slope window, oldest first: (ns, rpm).
    points: Vec<(StampNs, f64)>,
}

impl RunTracker {
    /// Follow one accepted sample's speed (rpm) at `stamp`; returns whether the state
    /// changed.
    pub fn update(&mut self, stamp: StampNs, speed_rpm: f64, cfg: &MachineConfig) -> bool {
        // The speed level: the median of the two newest points and this sample, so a
        // single wrong speed does not change the state.
        let level = match self.points.len() {
            n if n >= 2 => median3(self.points[n - 2].1, self.points[n - 1].1, speed_rpm),
            _ => speed_rpm,
        };
        let spacing = (POINT_SPACING_S * 1e9) as i64;
        let window = (SLOPE_WINDOW_S * 1e9) as i64;
        match self.points.last() {
            // A silence longer than the window: the old trend means nothing.
            Some(&(t, _)) if stamp.saturating_sub(t) > window => {
                self.points.clear();
                self.points.push((stamp, speed_rpm));
            }
            Some(&(t, _)) if stamp.saturating_sub(t) < spacing => {}
            _ => {
                self.points.push((stamp, speed_rpm));
                self.points.retain(|p| stamp.saturating_sub(p.0) <= window);
                if self.points.len() > MAX_POINTS {
                    self.points.remove(0);
                }
                self.slope_rpm_per_min = theil_sen(&self.points);
            }
        }
        let next = self.classify(level, cfg);
        if self.since_ns.is_some() && next == self.state {
            return false;
        }
        let changed = next != self.state;
        self.state = next;
        self.since_ns = Some(stamp);
        changed
    }

    /// The state for the latest speed and slope, with the ramp hysteresis.
    fn classify(&self, speed: f64, cfg: &MachineConfig) -> RunState {
        let op = &cfg.operating;
        if speed < op.slow_roll_min_rpm {
            return RunState::Stopped;
        }
        let k = self.slope_rpm_per_min.unwrap_or(0.0);
        let enter = op.ramp_rpm_per_min;
        let exit = 0.5 * enter;
        if k >= enter || (self.state == RunState::RunUp && k > exit) {
            return RunState::RunUp;
        }
        if k <= -enter || (self.state == RunState::CoastDown && k < -exit) {
            return RunState::CoastDown;
        }
        if speed <= op.slow_roll_max_rpm {
            return RunState::SlowRoll;
        }
        if (speed - cfg.speed_class_rpm).abs() <= cfg.at_speed_band() {
            RunState::AtSpeed
        } else {
            RunState::OffSpeed
        }
    }

    /// Bytes on the heap (the speed points).
    pub fn heap_bytes(&self) -> usize {
        self.points.capacity() * std::mem::size_of::<(StampNs, f64)>()
    }
}

/// The median of three numbers.
fn median3(a: f64, b: f64, c: f64) -> f64 {
    a.max(b).min(a.min(b).max(c))
}

/// Median of the pairwise slopes of the points, rpm/min (None: fewer than 3 points or
/// spanning less than [`MIN_SLOPE_SPAN_S`]).
fn theil_sen(points: &[(StampNs, f64)]) -> Option<f64> {
    let (first, last) = (points.first()?, points.last()?);
    if points.len() < 3 || ((last.0 - first.0) as f64) * 1e-9 < MIN_SLOPE_SPAN_S {
        return None;
    }
    // The slopes as keys in the order of `total_cmp` (integers: the selection below
    // compares them without a closure; the median is the same number, bit for bit).
    let mut keys = [0i64; MAX_POINTS * (MAX_POINTS - 1) / 2];
    let mut n = 0;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            let dt = (b.0 - a.0) as f64 * 1e-9;
            if dt > 0.0 {
                keys[n] = total_key((b.1 - a.1) / dt * 60.0);
                n += 1;
            }
        }
    }
    let s = &mut keys[..n];
    if s.is_empty() {
        return None;
    }
    // The middle one (or two) in the order of a sort, by selection: the value below
    // the upper middle is the largest of the part the selection leaves before it.
    let mid = n / 2;
    let (below, &mut upper, _) = s.select_nth_unstable(mid);
    let upper = from_total_key(upper);
    Some(if n % 2 == 1 {
        upper
    } else {
        let lower = from_total_key(*below.iter().max()?);
        0.5 * (lower + upper)
    })
}

/// `x` as an integer whose order is `f64::total_cmp`'s.
fn total_key(x: f64) -> i64 {
    let b = x.to_bits() as i64;
    b ^ ((((b >> 63) as u64) >> 1) as i64)
}

/// The number whose [`total_key`] is `k`.
fn from_total_key(k: i64) -> f64 {
    f64::from_bits((k ^ ((((k >> 63) as u64) >> 1) as i64)) as u64)
}

/// A probe's slow-roll (runout) vector: a robust (Huber) running mean of its phasors
/// while the machine is in slow roll, restarted at each slow roll; the vector of the
/// latest slow roll with at least [`MIN_SLOW_ROLL_SAMPLES`] is kept until the next one
/// has as many.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SlowRoll {
    /// Samples of the slow roll being learnt.
    n: u64,
    /// Its robust mean phasor, um pp `[re, im]`.
    mean: [f64; 2],
    /// Its robust scale of the deviations, um pp.
    scale: f64,
    /// Its sum of speeds, rpm.
    speed_sum: f64,
    /// The vector in use: mean `[re, im]` um pp, samples, mean speed rpm.
    pub learnt: Option<SlowRollVector>,
}

/// A learnt slow-roll vector (status and compensation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlowRollVector {
    /// Runout amplitude, um pp.
    pub amplitude_um_pp: f64,
    /// Runout phase lag, degrees in [0, 360).
    pub phase_lag_deg: f64,
    /// Slow-roll samples it rests on.
    pub samples: u64,
    /// Mean speed of those samples, rpm.
    pub speed_rpm: f64,
}

impl SlowRollVector {
    /// The vector as a phasor, um pp (lead convention).
    pub fn phasor(&self) -> Complex64 {
        Complex64::from_polar(self.amplitude_um_pp, -self.phase_lag_deg.to_radians())
    }
}

impl SlowRoll {
    /// A new slow roll begins: learn afresh (the vector in use stays until then).
    pub fn restart(&mut self) {
        self.n = 0;
        self.mean = [0.0; 2];
        self.scale = 0.0;
        self.speed_sum = 0.0;
    }

    /// One slow-roll sample: phasor `y` (um pp) at `speed_rpm`.
    pub fn learn(&mut self, y: Complex64, speed_rpm: f64) {
        self.n += 1;
        self.speed_sum += speed_rpm;
        let mean = Complex64::new(self.mean[0], self.mean[1]);
        let d = y - mean;
        let mean = if self.n <= 3 {
            mean + d / self.n as f64
        } else {
            // Huber step: deviations beyond 3 robust sigmas (at least 0.5 um pp)
            // count only up to that radius.
            let r = (3.0 * self.scale).max(0.5);
            let dn = d.norm();
            let dc = if dn > r { d * (r / dn) } else { d };
            self.scale += (dc.norm() / 1.2533 - self.scale) / self.n.min(32) as f64;
            mean + dc / self.n.min(1000) as f64
        };
        if self.n <= 3 {
            self.scale = (y - mean).norm().max(self.scale);
        }
        self.mean = [mean.re, mean.im];
        if self.n >= MIN_SLOW_ROLL_SAMPLES {
            self.learnt = Some(SlowRollVector {
                amplitude_um_pp: mean.norm(),
                phase_lag_deg: (-mean.arg()).to_degrees().rem_euclid(360.0),
                samples: self.n,
                speed_rpm: self.speed_sum / self.n as f64,
            });
        }
    }

    /// What to subtract from a vector at speed, um pp: the learnt runout when `enabled`
    /// (`operating.slow_roll_compensation`), else zero.
    pub fn compensation(&self, enabled: bool) -> Complex64 {
        match (&self.learnt, enabled) {
            (Some(v), true) => v.phasor(),
            _ => Complex64::new(0.0, 0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SEC: i64 = 1_000_000_000;

    fn cfg() -> MachineConfig {
        MachineConfig::model_free("m1", 3000.0)
    }

    /// The states entered along a speed profile sampled every `dt` s, with the time
    /// each was entered.
    fn states(profile: impl Fn(f64) -> f64, end_s: f64, dt: f64) -> Vec<(f64, RunState)> {
        let c = cfg();
        let mut r = RunTracker::default();
        let mut out: Vec<(f64, RunState)> = Vec::new();
        let mut t = 0.0;
        while t <= end_s {
            r.update((t * 1e9) as i64 + SEC, profile(t), &c);
            if out.last().is_none_or(|l| l.1 != r.state) {
                out.push((t, r.state));
            }
            t += dt;
        }
        out
    }

    #[test]
    fn a_start_steady_running_with_wander_a_coast_down_and_a_stop() {
        // 10 min turning gear at 200 rpm, a run-up at 300 rpm/min, 90 min at speed with
        // +-50 rpm wander (15 min period, plus +-5 rpm at 1 min), a coast-down at
        // 300 rpm/min, 10 min slow roll, stopped.
        let ramp = (3000.0 - 200.0) / 300.0 * 60.0;
        let (up, steady) = (600.0, 600.0 + ramp);
        let down = steady + 5400.0;
        let roll = down + ramp;
        let stop = roll + 600.0;
        let profile = move |t: f64| {
            use std::f64::consts::TAU;
            if t < up {
                200.0
            } else if t < steady {
                200.0 + 300.0 * (t - up) / 60.0
            } else if t < down {
                3000.0 + 50.0 * (TAU * (t - steady) / 900.0).sin() + 5.0 * (TAU * t / 60.0).sin()
            } else if t < roll {
                3000.0 - 300.0 * (t - down) / 60.0
            } else if t < stop {
                200.0
            } else {
                0.0
            }
        };
        let seen = states(profile, stop + 300.0, 10.0);
        let names: Vec<RunState> = seen.iter().map(|s| s.1).collect();
        use RunState::*;
        assert_eq!(
            names,
            [SlowRoll, RunUp, AtSpeed, CoastDown, SlowRoll, Stopped],
            "{seen:?}"
        );
        // Ramps are seen within a minute of their start; the stop at once.
        assert!(seen[1].0 - up <= 60.0, "{seen:?}");
        assert!(seen[3].0 - down <= 60.0, "{seen:?}");
        assert!(seen[5].0 - stop <= 10.0, "{seen:?}");
        // At speed from within a minute and a half of reaching it.
        assert!(seen[2].0 - steady <= 90.0, "{seen:?}");
        assert!(AtSpeed.allows_spiral_fit() && OffSpeed.allows_spiral_fit());
        for s in [Stopped, SlowRoll, RunUp, CoastDown] {
            assert!(!s.allows_spiral_fit(), "{s:?}");
        }
    }

    #[test]
    fn a_hold_off_running_speed_is_steady_and_a_single_wrong_speed_moves_nothing() {
        let seen = states(
            |t| match t {
                t if (600.0..605.0).contains(&t) => 0.0,
                t if t < 1200.0 => 1500.0,
                t if t < 1500.0 => 1500.0 + 300.0 * (t - 1200.0) / 60.0,
                _ => 3000.0,
            },
            2400.0,
            5.0,
        );
        let names: Vec<RunState> = seen.iter().map(|s| s.1).collect();
        use RunState::*;
        assert_eq!(names, [OffSpeed, RunUp, AtSpeed], "{seen:?}");
    }

    #[test]
    fn the_selected_median_slope_is_the_sorted_one() {
        let mut seed = 7u64;
        for n in 5..=MAX_POINTS {
            for _ in 0..50 {
                let points: Vec<(StampNs, f64)> = (0..n)
                    .map(|i| {
                        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                        let jitter = (seed >> 40) as f64 / (1u64 << 24) as f64;
                        (i as i64 * 5 * SEC, 3000.0 + 20.0 * jitter.round() - 10.0)
                    })
                    .collect();
                let mut slopes = Vec::new();
                for (i, a) in points.iter().enumerate() {
                    for b in &points[i + 1..] {
                        slopes.push((b.1 - a.1) / ((b.0 - a.0) as f64 * 1e-9) * 60.0);
                    }
                }
                slopes.sort_by(|a, b| a.total_cmp(b));
                let m = slopes.len();
                let want = if m % 2 == 1 {
                    slopes[m / 2]
                } else {
                    0.5 * (slopes[m / 2 - 1] + slopes[m / 2])
                };
                assert_eq!(theil_sen(&points).map(f64::to_bits), Some(want.to_bits()));
            }
        }
    }

    #[test]
    fn the_slow_roll_vector_is_a_robust_mean_used_only_when_enabled() {
        let mut s = SlowRoll::default();
        let runout = Complex64::from_polar(6.0, -0.5);
        for k in 0..40 {
            // Small noise, and every 8th sample a wild one.
            let wild = if k % 8 == 3 { 40.0 } else { 0.0 };
            let y = runout + Complex64::new(0.1 * ((k % 5) as f64 - 2.0) + wild, 0.0);
            s.learn(y, 200.0);
            if k + 1 < MIN_SLOW_ROLL_SAMPLES as usize {
                assert!(s.learnt.is_none());
            }
        }
        let v = s.learnt.unwrap();
        assert_eq!(v.samples, 40);
        assert!((v.phasor() - runout).norm() < 1.5, "{v:?}");
        assert!((v.speed_rpm - 200.0).abs() < 1e-9);
        assert_eq!(s.compensation(false), Complex64::new(0.0, 0.0));
        assert_eq!(s.compensation(true), v.phasor());
        // A new slow roll learns afresh but keeps the vector in use until it has enough.
        s.restart();
        s.learn(Complex64::new(1.0, 1.0), 100.0);
        assert_eq!(s.learnt, Some(v));
    }
}
