//! Scenario files (`config/scenarios/*.toml`): what happens to the machine during a
//! simulated trace: speed and oil-temperature profile, unbalance, the active hot spots
//! and their parameters, the initial bow, measurement imperfections, ordinary plant
//! behaviour ([`super::plant`]) and sensor faults ([`super::faults`]). Fields and units
//! are documented in `config/scenarios/README.md`.

use serde::Deserialize;

use super::faults::{Burst, Dead, Freeze, Spikes};
use super::plant::{Drift, LoadStep, OilOscillation, PlantVector, SpeedWander};

/// A scenario as written in the file. `Default` is no valid scenario (no start, no
/// profile): it is the base for building one in code with `..Default::default()`.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Scenario name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Start time of the trace, RFC 3339 (e.g. `2026-03-01T06:00:00Z`).
    pub start: String,
    /// Interval between 1X samples of each probe, s.
    pub sample_interval_s: f64,
    /// Interval between oil-state samples, s.
    #[serde(default = "default_oil_interval")]
    pub oil_sample_interval_s: f64,
    /// Seed of the noise generator (same seed, same trace).
    #[serde(default)]
    pub seed: u64,
    /// Probes to record (default: all of the machine's).
    #[serde(default)]
    pub probes: Vec<String>,
    /// Active hot spots (default: the machine's candidates).
    #[serde(default)]
    pub hot_spots: Vec<String>,
    /// Parameter overrides of active hot spots.
    #[serde(default, rename = "hot_spot")]
    pub hot_spot_params: Vec<HotSpotParams>,
    /// Mass unbalances.
    #[serde(default)]
    pub unbalance: Vec<UnbalanceFile>,
    /// Offsets of the initial bow from the settled bow.
    #[serde(default)]
    pub initial_bow: Vec<InitialBow>,
    /// Phases of the operating profile, in order.
    pub profile: Vec<Phase>,
    /// Measurement imperfections.
    #[serde(default)]
    pub noise: Noise,
    /// Periods without any samples (relative to the start, s).
    #[serde(default)]
    pub gap: Vec<Gap>,
    /// Lowest speed at which the monitoring system gives 1X vectors, rpm (default
    /// [`super::MIN_SPEED_RPM`]); lower it to see a slow roll at 50 rpm.
    #[serde(default)]
    pub min_speed_rpm: Option<f64>,
    /// Slow-roll runout (mechanical and electrical runout of the probe track): a
    /// constant 1X vector added at every speed.
    #[serde(default)]
    pub runout: Vec<PlantVector>,
    /// Load steps with thermal settling.
    #[serde(default)]
    pub load_step: Vec<LoadStep>,
    /// Straight drifts that then hold.
    #[serde(default)]
    pub drift: Vec<Drift>,
    /// Oil-inlet temperature oscillation of the control loop.
    #[serde(default)]
    pub oil_oscillation: Option<OilOscillation>,
    /// Speed wander about the profile's speed.
    #[serde(default)]
    pub speed_wander: Option<SpeedWander>,
    /// Frozen probes.
    #[serde(default)]
    pub freeze: Vec<Freeze>,
    /// Dead probes.
    #[serde(default)]
    pub dead: Vec<Dead>,
    /// Spikes on single samples.
    #[serde(default)]
    pub spikes: Vec<Spikes>,
    /// Bursts of noise.
    #[serde(default)]
    pub burst: Vec<Burst>,
}

fn default_oil_interval() -> f64 {
    60.0
}

/// Parameter overrides for one hot spot.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HotSpotParams {
    /// Hot-spot name in the model.
    pub name: String,
    /// p [-] or p* [s^2] (acceleration law) instead of the model's.
    pub p: Option<f64>,
    /// Factor on the model's p (or p*), applied at every oil temperature.
    pub p_scale: Option<f64>,
    /// q [1/s] instead of the model's.
    pub q: Option<f64>,
}

/// A mass unbalance.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UnbalanceFile {
    /// Model node.
    pub node: usize,
    /// Mass times eccentricity, kg m.
    pub magnitude_kg_m: f64,
    /// Angular position on the rotor, degrees from +h toward +v at the keyphasor
    /// instant (in the machine's real rotation frame).
    #[serde(default)]
    pub angle_deg: f64,
}

/// Offset of a hot spot's initial bow from its settled bow (the fixed point of the
/// spiral at the first operating point).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialBow {
    /// Hot-spot name.
    pub hot_spot: String,
    /// Bow at the hot spot, micrometres (0-pk deflection).
    pub offset_um: f64,
    /// Angle of the offset on the rotor, degrees.
    #[serde(default)]
    pub angle_deg: f64,
}

/// One phase of the operating profile.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Phase {
    /// Duration, s.
    pub duration_s: f64,
    /// Constant speed, rpm (or give from_rpm and to_rpm for a linear ramp).
    pub speed_rpm: Option<f64>,
    /// Ramp start speed, rpm.
    pub from_rpm: Option<f64>,
    /// Ramp end speed, rpm.
    pub to_rpm: Option<f64>,
    /// Oil inlet temperature, degC (default: the previous phase's end value, or 45).
    pub oil_c: Option<f64>,
    /// Oil temperature at the end of the phase, degC (linear change), default oil_c.
    pub oil_to_c: Option<f64>,
}

/// Measurement imperfections.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Noise {
    /// Gaussian noise on each phasor component, um pp (standard deviation).
    #[serde(default)]
    pub sigma_um_pp: f64,
    /// Fraction of 1X samples replaced by outliers, 0..1.
    #[serde(default)]
    pub outlier_fraction: f64,
    /// Size of an outlier's error, um pp.
    #[serde(default)]
    pub outlier_um_pp: f64,
    /// Uniform jitter of the stamps, +- s.
    #[serde(default)]
    pub jitter_s: f64,
    /// Fraction of samples sent twice.
    #[serde(default)]
    pub duplicate_fraction: f64,
    /// Gaussian noise on the oil temperature, K.
    #[serde(default)]
    pub oil_sigma_c: f64,
}

/// A gap without samples.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gap {
    /// Start, s after the trace start.
    pub start_s: f64,
    /// End, s after the trace start.
    pub end_s: f64,
}

/// Why a scenario file was refused: one sentence naming the file and the field.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// Not valid TOML, or a field of the wrong type or unknown.
    #[error("{origin}: {message}")]
    Syntax {
        /// The file.
        origin: String,
        /// The TOML error, on one line.
        message: String,
        /// The TOML error (boxed: it is large).
        source: Box<toml::de::Error>,
    },
    /// A field has a value outside its range.
    #[error("{origin}: field '{field}': {message}")]
    Field {
        /// The file.
        origin: String,
        /// The field, e.g. `profile[2].duration_s`.
        field: String,
        /// What is wrong.
        message: String,
    },
}

impl Scenario {
    /// Parse and check a scenario; errors name the origin and the field.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let s: Scenario =
            toml::from_str(text).map_err(|source: toml::de::Error| ScenarioError::Syntax {
                origin: origin.to_string(),
                message: source.message().replace('\n', " "),
                source: Box::new(source),
            })?;
        let bad = |f: &str, m: String| {
            Err(ScenarioError::Field {
                origin: origin.to_string(),
                field: f.to_string(),
                message: m,
            })
        };
        if !(s.sample_interval_s.is_finite() && s.sample_interval_s > 0.0) {
            return bad(
                "sample_interval_s",
                format!("must be positive, got {}", s.sample_interval_s),
            );
        }
        if !(s.oil_sample_interval_s.is_finite() && s.oil_sample_interval_s > 0.0) {
            return bad(
                "oil_sample_interval_s",
                format!("must be positive, got {}", s.oil_sample_interval_s),
            );
        }
        if chrono::DateTime::parse_from_rfc3339(&s.start).is_err() {
            return bad(
                "start",
                format!(
                    "'{}' is not an RFC 3339 time such as 2026-03-01T06:00:00Z",
                    s.start
                ),
            );
        }
        if s.profile.is_empty() {
            return bad("profile", "must have at least one phase".into());
        }
        for (i, p) in s.profile.iter().enumerate() {
            if !(p.duration_s.is_finite() && p.duration_s > 0.0) {
                return bad(
                    &format!("profile[{i}].duration_s"),
                    format!("must be positive, got {}", p.duration_s),
                );
            }
            match (p.speed_rpm, p.from_rpm, p.to_rpm) {
                (Some(v), None, None) if v.is_finite() && v >= 0.0 => {}
                (None, Some(a), Some(b))
                    if a.is_finite() && b.is_finite() && a >= 0.0 && b >= 0.0 => {}
                _ => {
                    return bad(
                        &format!("profile[{i}]"),
                        "give speed_rpm (steady) or from_rpm and to_rpm (ramp), all >= 0".into(),
                    );
                }
            }
        }
        let n = &s.noise;
        for (f, v) in [
            ("noise.sigma_um_pp", n.sigma_um_pp),
            ("noise.outlier_um_pp", n.outlier_um_pp),
            ("noise.jitter_s", n.jitter_s),
            ("noise.oil_sigma_c", n.oil_sigma_c),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(f, format!("must be zero or positive, got {v}"));
            }
        }
        for (f, v) in [
            ("noise.outlier_fraction", n.outlier_fraction),
            ("noise.duplicate_fraction", n.duplicate_fraction),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(f, format!("must lie in 0..1, got {v}"));
            }
        }
        for (i, u) in s.unbalance.iter().enumerate() {
            if !(u.magnitude_kg_m.is_finite() && u.magnitude_kg_m >= 0.0) {
                return bad(
                    &format!("unbalance[{i}].magnitude_kg_m"),
                    format!("must be zero or positive, got {}", u.magnitude_kg_m),
                );
            }
        }
        for (i, g) in s.gap.iter().enumerate() {
            if !(g.end_s > g.start_s) {
                return bad(&format!("gap[{i}]"), "end_s must be after start_s".into());
            }
        }
        if let Err((f, m)) = s.check_plant() {
            return bad(&f, m);
        }
        Ok(s)
    }

    /// Ranges of the plant and fault sections: the field and what is wrong.
    fn check_plant(&self) -> Result<(), (String, String)> {
        let nonneg = |f: String, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err((f, format!("must be zero or positive, got {v}")))
            }
        };
        let pos = |f: String, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((f, format!("must be positive, got {v}")))
            }
        };
        let after = |f: String, start: f64, end: Option<f64>| match end {
            Some(e) if !(e > start) => Err((f, format!("must be after the start ({start} s)"))),
            _ => Ok(()),
        };
        if let Some(v) = self.min_speed_rpm {
            pos("min_speed_rpm".into(), v)?;
        }
        for (i, v) in self.runout.iter().enumerate() {
            nonneg(format!("runout[{i}].size_um_pp"), v.size_um_pp)?;
        }
        for (i, v) in self.load_step.iter().enumerate() {
            nonneg(format!("load_step[{i}].at_s"), v.at_s)?;
            nonneg(format!("load_step[{i}].size_um_pp"), v.size_um_pp)?;
            pos(format!("load_step[{i}].settling_tau_s"), v.settling_tau_s)?;
            if !(0.0..=1.0).contains(&v.settling_fraction) {
                return Err((
                    format!("load_step[{i}].settling_fraction"),
                    format!("must lie in 0..1, got {}", v.settling_fraction),
                ));
            }
        }
        for (i, v) in self.drift.iter().enumerate() {
            nonneg(format!("drift[{i}].start_s"), v.start_s)?;
            nonneg(format!("drift[{i}].duration_s"), v.duration_s)?;
            nonneg(format!("drift[{i}].rate_um_pp_per_h"), v.rate_um_pp_per_h)?;
        }
        if let Some(o) = &self.oil_oscillation {
            nonneg("oil_oscillation.amplitude_c".into(), o.amplitude_c)?;
            pos("oil_oscillation.period_s".into(), o.period_s)?;
            after("oil_oscillation.end_s".into(), o.start_s, o.end_s)?;
            for (i, v) in o.response.iter().enumerate() {
                nonneg(
                    format!("oil_oscillation.response[{i}].size_um_pp"),
                    v.size_um_pp,
                )?;
            }
        }
        if let Some(w) = &self.speed_wander {
            nonneg("speed_wander.amplitude_rpm".into(), w.amplitude_rpm)?;
            pos("speed_wander.period_s".into(), w.period_s)?;
            after("speed_wander.end_s".into(), w.start_s, w.end_s)?;
            for (i, v) in w.response.iter().enumerate() {
                nonneg(
                    format!("speed_wander.response[{i}].size_um_pp"),
                    v.size_um_pp,
                )?;
            }
        }
        for (i, f) in self.freeze.iter().enumerate() {
            after(format!("freeze[{i}].end_s"), f.start_s, f.end_s)?;
        }
        for (i, d) in self.dead.iter().enumerate() {
            after(format!("dead[{i}].end_s"), d.start_s, d.end_s)?;
            nonneg(format!("dead[{i}].residual_um_pp"), d.residual_um_pp)?;
        }
        for (i, x) in self.spikes.iter().enumerate() {
            nonneg(format!("spikes[{i}].rate_per_h"), x.rate_per_h)?;
            nonneg(format!("spikes[{i}].size_um_pp"), x.size_um_pp)?;
        }
        for (i, b) in self.burst.iter().enumerate() {
            nonneg(format!("burst[{i}].duration_s"), b.duration_s)?;
            nonneg(format!("burst[{i}].sigma_um_pp"), b.sigma_um_pp)?;
        }
        Ok(())
    }

    /// Total duration, s.
    pub fn duration_s(&self) -> f64 {
        self.profile.iter().map(|p| p.duration_s).sum()
    }

    /// Speed (rpm) and oil inlet temperature (degC) at `t` seconds after the start.
    pub fn state_at(&self, t: f64) -> (f64, f64) {
        let mut t0 = 0.0;
        let mut oil = 45.0;
        for p in &self.profile {
            let o0 = p.oil_c.unwrap_or(oil);
            let o1 = p.oil_to_c.unwrap_or(o0);
            if t < t0 + p.duration_s {
                let w = ((t - t0) / p.duration_s).clamp(0.0, 1.0);
                let speed = match (p.speed_rpm, p.from_rpm, p.to_rpm) {
                    (Some(v), _, _) => v,
                    (None, Some(a), Some(b)) => a + (b - a) * w,
                    _ => 0.0,
                };
                return (speed, o0 + (o1 - o0) * w);
            }
            t0 += p.duration_s;
            oil = o1;
        }
        let last = self.profile.last().expect("profile is not empty");
        (last.speed_rpm.or(last.to_rpm).unwrap_or(0.0), oil)
    }

    /// Whether `t` falls in a gap.
    pub fn in_gap(&self, t: f64) -> bool {
        self.gap.iter().any(|g| t >= g.start_s && t < g.end_s)
    }
}
