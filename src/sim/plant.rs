//! Ordinary plant behaviour added to the model's 1X response (issue 21): load steps
//! with thermal settling, straight drifts, a slow-roll runout, the oil-inlet
//! temperature control loop and speed wander (both moving the operating point the model
//! is evaluated at, and each with a 1X response proportional to its deviation).
//!
//! None of these is a thermal instability: they are what a monitor must *not* call a
//! spiral. Every additive effect is a 1X vector in um pp with a phase lag in degrees
//! (the lag convention of the trace messages), at one probe or at one bearing:
//!
//! - `probe = "B8X"`: that probe sees the vector as given.
//! - `bearing = "B8"`: a forward circular orbit change at the bearing; `angle_deg` is
//!   the lag a probe at +h would read, so a probe at `theta` degrees from +h in the
//!   sense of rotation reads the lag `angle_deg + theta` (the X/Y pair of tg9, at 45 and
//!   135 degrees, see it 90 degrees apart, as they see any forward 1X orbit).

use num_complex::Complex64 as C64;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::Deserialize;

use crate::physics::Phasor;

/// Where an additive effect is seen: one probe or every probe of one bearing.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantVector {
    /// Probe id (give this or `bearing`).
    #[serde(default)]
    pub probe: Option<String>,
    /// Bearing tag of the model (give this or `probe`).
    #[serde(default)]
    pub bearing: Option<String>,
    /// Size of the 1X vector, um pp.
    pub size_um_pp: f64,
    /// Its phase lag, degrees (at the probe, or at +h for a bearing).
    #[serde(default)]
    pub angle_deg: f64,
}

/// A load step: the 1X vector jumps at `at_s`; `settling_fraction` of the jump arrives
/// only with a first-order thermal lag of `settling_tau_s` (the rotor and bearing
/// temperatures settling at the new load), the rest at once.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadStep {
    /// Time of the step, s after the trace start.
    pub at_s: f64,
    /// Probe id (give this or `bearing`).
    #[serde(default)]
    pub probe: Option<String>,
    /// Bearing tag (give this or `probe`).
    #[serde(default)]
    pub bearing: Option<String>,
    /// Size of the whole change once settled, um pp.
    pub size_um_pp: f64,
    /// Phase lag of the change, degrees.
    #[serde(default)]
    pub angle_deg: f64,
    /// Part of the change that settles with the thermal lag, 0..1.
    #[serde(default)]
    pub settling_fraction: f64,
    /// Time constant of the settling part, s (default 900: 15 min).
    #[serde(default = "default_settling_tau")]
    pub settling_tau_s: f64,
}

fn default_settling_tau() -> f64 {
    900.0
}

/// A straight drift: from `start_s` the 1X vector moves along a line at
/// `rate_um_pp_per_h` for `duration_s`, then holds where it got to (a generator rotor's
/// thermal sensitivity to field current, a slowly warming casing).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drift {
    /// Start, s after the trace start.
    pub start_s: f64,
    /// How long it moves, s.
    pub duration_s: f64,
    /// Probe id (give this or `bearing`).
    #[serde(default)]
    pub probe: Option<String>,
    /// Bearing tag (give this or `probe`).
    #[serde(default)]
    pub bearing: Option<String>,
    /// Speed of the vector along the line, um pp per hour.
    pub rate_um_pp_per_h: f64,
    /// Phase lag of the direction it moves in, degrees.
    #[serde(default)]
    pub angle_deg: f64,
}

/// Oil-inlet temperature control-loop oscillation: `amplitude_c * sin(2 pi (t -
/// start_s) / period_s)` added to the profile's oil temperature from `start_s` to
/// `end_s` (the reported oil state and the model's bearing coefficients follow), and a
/// 1X response proportional to the deviation: each `response` vector is the one seen
/// at a deviation of `+amplitude_c`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OilOscillation {
    /// Amplitude, K (degC).
    pub amplitude_c: f64,
    /// Period, s.
    pub period_s: f64,
    /// Start, s after the trace start (default 0).
    #[serde(default)]
    pub start_s: f64,
    /// End, s after the trace start (default: the end of the trace).
    #[serde(default)]
    pub end_s: Option<f64>,
    /// 1X response at a deviation of `+amplitude_c`.
    #[serde(default)]
    pub response: Vec<PlantVector>,
}

/// How the speed wanders.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WanderShape {
    /// `amplitude_rpm * sin(2 pi (t - start_s) / period_s)`.
    #[default]
    Sine,
    /// A random walk pulled back to the set speed (Ornstein-Uhlenbeck, correlation time
    /// `period_s`, standard deviation `amplitude_rpm / 2`), clipped to `+-amplitude_rpm`.
    RandomWalk,
}

/// Speed wander (grid frequency, governor): a deviation added to the profile's speed
/// from `start_s` to `end_s` (the reported speed and the model's operating point
/// follow), and a 1X response proportional to it: each `response` vector is the one
/// seen at a deviation of `+amplitude_rpm`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedWander {
    /// Largest deviation, rpm.
    pub amplitude_rpm: f64,
    /// Period (sine) or correlation time (random walk), s.
    pub period_s: f64,
    /// Shape of the wander.
    #[serde(default)]
    pub shape: WanderShape,
    /// Start, s after the trace start (default 0).
    #[serde(default)]
    pub start_s: f64,
    /// End, s after the trace start (default: the end of the trace).
    #[serde(default)]
    pub end_s: Option<f64>,
    /// 1X response at a deviation of `+amplitude_rpm`.
    #[serde(default)]
    pub response: Vec<PlantVector>,
}

/// Where a probe of the simulation sits, for resolving `probe` / `bearing` targets.
#[derive(Debug, Clone)]
pub struct ProbeSite {
    /// Probe id.
    pub id: String,
    /// Bearing tag of the model the probe sits at, if any.
    pub bearing: Option<String>,
    /// Probe angle from +h in the sense of rotation, degrees.
    pub angle_deg: f64,
}

/// The 1X phasor (um pp, `X = A exp(-i lag)`) a probe sees of a target vector, or
/// `None` when the target is not at this probe.
fn seen_at(
    probe: &Option<String>,
    bearing: &Option<String>,
    size: f64,
    lag: f64,
    site: &ProbeSite,
) -> Option<C64> {
    if probe.as_deref() == Some(site.id.as_str()) {
        return Some(Phasor::from_lag(size, lag).0);
    }
    if bearing.is_some() && bearing == &site.bearing {
        return Some(Phasor::from_lag(size, lag + site.angle_deg).0);
    }
    None
}

/// Checks that every target names a probe or a bearing of the simulation.
pub(super) fn check_target(
    what: &str,
    probe: &Option<String>,
    bearing: &Option<String>,
    sites: &[ProbeSite],
) -> Result<(), String> {
    match (probe, bearing) {
        (Some(p), None) if sites.iter().any(|s| &s.id == p) => Ok(()),
        (Some(p), None) => Err(format!("{what} names probe '{p}', which is not simulated")),
        (None, Some(b)) if sites.iter().any(|s| s.bearing.as_ref() == Some(b)) => Ok(()),
        (None, Some(b)) => Err(format!(
            "{what} names bearing '{b}', where no simulated probe sits"
        )),
        _ => Err(format!("{what}: give probe or bearing (one of them)")),
    }
}

/// The plant effects of a scenario, resolved for its probes: what to add to each
/// probe's 1X phasor and to the operating point at any sample time.
pub(super) struct Plant {
    /// Per probe: constant runout, um pp phasor.
    runout: Vec<C64>,
    /// Per step: time, per-probe phasor of the whole change, settling fraction, tau.
    steps: Vec<(f64, Vec<C64>, f64, f64)>,
    /// Per drift: start, duration, per-probe phasor per hour.
    drifts: Vec<(f64, f64, Vec<C64>)>,
    /// Oil oscillation and its per-probe response at +amplitude.
    oil: Option<(OilOscillation, Vec<C64>)>,
    /// Speed wander, its per-probe response at +amplitude, and the random-walk
    /// deviations on the sample grid (empty for a sine).
    speed: Option<(SpeedWander, Vec<C64>, Vec<f64>)>,
    /// Sample interval, s (the random walk's grid).
    dt: f64,
}

fn sum_at(vs: &[PlantVector], site: &ProbeSite) -> C64 {
    vs.iter()
        .filter_map(|v| seen_at(&v.probe, &v.bearing, v.size_um_pp, v.angle_deg, site))
        .sum()
}

fn window(t: f64, start: f64, end: Option<f64>) -> bool {
    t >= start && end.is_none_or(|e| t < e)
}

/// The plant effects of a scenario, as the simulator hands them over (the scenario
/// file's sections and the few scalars they need; this file knows nothing else of the
/// scenario).
pub(super) struct PlantSpec<'a> {
    /// `[[runout]]`.
    pub runout: &'a [PlantVector],
    /// `[[load_step]]`.
    pub load_step: &'a [LoadStep],
    /// `[[drift]]`.
    pub drift: &'a [Drift],
    /// `[oil_oscillation]`.
    pub oil_oscillation: &'a Option<OilOscillation>,
    /// `[speed_wander]`.
    pub speed_wander: &'a Option<SpeedWander>,
    /// Interval between 1X samples, s.
    pub sample_interval_s: f64,
    /// Length of the scenario, s.
    pub duration_s: f64,
    /// The scenario's seed.
    pub seed: u64,
}

impl Plant {
    /// Resolves the scenario's plant effects for `sites`; the random walk is drawn
    /// from its own generator (seeded from `seed`), so adding plant effects never
    /// changes the measurement noise of a scenario.
    pub(super) fn new(s: &PlantSpec<'_>, sites: &[ProbeSite]) -> Result<Plant, String> {
        for (i, v) in s.runout.iter().enumerate() {
            check_target(&format!("runout[{i}]"), &v.probe, &v.bearing, sites)?;
        }
        for (i, v) in s.load_step.iter().enumerate() {
            check_target(&format!("load_step[{i}]"), &v.probe, &v.bearing, sites)?;
        }
        for (i, v) in s.drift.iter().enumerate() {
            check_target(&format!("drift[{i}]"), &v.probe, &v.bearing, sites)?;
        }
        if let Some(o) = &s.oil_oscillation {
            for (i, v) in o.response.iter().enumerate() {
                check_target(
                    &format!("oil_oscillation.response[{i}]"),
                    &v.probe,
                    &v.bearing,
                    sites,
                )?;
            }
        }
        if let Some(w) = &s.speed_wander {
            for (i, v) in w.response.iter().enumerate() {
                check_target(
                    &format!("speed_wander.response[{i}]"),
                    &v.probe,
                    &v.bearing,
                    sites,
                )?;
            }
        }
        let per_site = |f: &dyn Fn(&ProbeSite) -> C64| sites.iter().map(f).collect::<Vec<C64>>();
        let dt = s.sample_interval_s;
        let speed = s.speed_wander.as_ref().map(|w| {
            let mut walk = Vec::new();
            if w.shape == WanderShape::RandomWalk {
                // Exact OU discretisation on the sample grid: x' = x e^(-dt/T) + sd
                // sqrt(1 - e^(-2 dt/T)) N(0, 1).
                let mut rng = rand::rngs::StdRng::seed_from_u64(s.seed ^ 0x5bd1_e995_0000_0001);
                let n = Normal::new(0.0, 1.0).expect("unit normal");
                let sd = w.amplitude_rpm / 2.0;
                let a = (-dt / w.period_s).exp();
                let b = sd * (1.0 - a * a).sqrt();
                let steps = (s.duration_s / dt).floor() as usize;
                let mut x: f64 = 0.0;
                for _ in 0..=steps {
                    walk.push(x.clamp(-w.amplitude_rpm, w.amplitude_rpm));
                    x = a * x + b * n.sample(&mut rng);
                }
            }
            (w.clone(), per_site(&|p| sum_at(&w.response, p)), walk)
        });
        Ok(Plant {
            runout: per_site(&|p| sum_at(s.runout, p)),
            steps: s
                .load_step
                .iter()
                .map(|st| {
                    let v = per_site(&|p| {
                        seen_at(&st.probe, &st.bearing, st.size_um_pp, st.angle_deg, p)
                            .unwrap_or_default()
                    });
                    (st.at_s, v, st.settling_fraction, st.settling_tau_s)
                })
                .collect(),
            drifts: s
                .drift
                .iter()
                .map(|d| {
                    let v = per_site(&|p| {
                        seen_at(&d.probe, &d.bearing, d.rate_um_pp_per_h, d.angle_deg, p)
                            .unwrap_or_default()
                    });
                    (d.start_s, d.duration_s, v)
                })
                .collect(),
            oil: s
                .oil_oscillation
                .as_ref()
                .map(|o| (o.clone(), per_site(&|p| sum_at(&o.response, p)))),
            speed,
            dt,
        })
    }

    /// Whether the scenario has no additive effect (the model's response is the truth).
    pub(super) fn is_empty(&self) -> bool {
        self.runout.iter().all(|z| *z == C64::default())
            && self.steps.is_empty()
            && self.drifts.is_empty()
            && self.oil.is_none()
            && self.speed.is_none()
    }

    /// Whether the operating point moves off the profile (oil loop or speed wander).
    pub(super) fn moves_operating_point(&self) -> bool {
        self.oil.is_some() || self.speed.is_some()
    }

    /// Oil-temperature deviation at `t`, K.
    pub(super) fn oil_dev(&self, t: f64) -> f64 {
        match &self.oil {
            Some((o, _)) if window(t, o.start_s, o.end_s) => {
                o.amplitude_c * (std::f64::consts::TAU * (t - o.start_s) / o.period_s).sin()
            }
            _ => 0.0,
        }
    }

    /// Speed deviation at `t` (a time of the sample grid), rpm.
    pub(super) fn speed_dev(&self, t: f64) -> f64 {
        match &self.speed {
            Some((w, _, walk)) if window(t, w.start_s, w.end_s) => match w.shape {
                WanderShape::Sine => {
                    w.amplitude_rpm * (std::f64::consts::TAU * (t - w.start_s) / w.period_s).sin()
                }
                WanderShape::RandomWalk => {
                    let k = ((t / self.dt).round() as usize).min(walk.len().saturating_sub(1));
                    walk.get(k).copied().unwrap_or(0.0)
                }
            },
            _ => 0.0,
        }
    }

    /// What the plant adds to probe `k`'s 1X phasor at `t`, um pp (`X = A exp(-i lag)`).
    pub(super) fn vector(&self, k: usize, t: f64) -> C64 {
        let mut z = self.runout[k];
        for (at, v, f, tau) in &self.steps {
            if t >= *at {
                let settled = 1.0 - (-(t - at) / tau.max(1e-9)).exp();
                z += v[k] * ((1.0 - f) + f * settled);
            }
        }
        for (start, dur, v) in &self.drifts {
            let h = (t - start).clamp(0.0, *dur) / 3600.0;
            z += v[k] * h;
        }
        if let Some((o, r)) = &self.oil {
            if o.amplitude_c > 0.0 {
                z += r[k] * (self.oil_dev(t) / o.amplitude_c);
            }
        }
        if let Some((w, r, _)) = &self.speed {
            if w.amplitude_rpm > 0.0 {
                z += r[k] * (self.speed_dev(t) / w.amplitude_rpm);
            }
        }
        z
    }
}
