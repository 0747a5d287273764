//! What a rotor model answers the Monitor: the thermal eigenvalue and bow pattern of a
//! hot-spot candidate, how well a candidate matches a measured spiral, the nearest
//! critical speed, p and q identified from a spiral, and the advice that would make it
//! decay. Plain data, serialised into the events as they are.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::heat::HeatLaw;

/// The model's thermal eigenvalue for one hot-spot candidate at one operating point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidatePrediction {
    /// Hot-spot name from the rotor model.
    pub hot_spot: String,
    /// Heat law of the candidate.
    pub law: HeatLaw,
    /// Real part alpha of the thermal eigenvalue, 1/s.
    pub alpha_per_s: f64,
    /// Imaginary part nu of the thermal eigenvalue, rad/s.
    pub nu_rad_s: f64,
    /// Shaft speed Omega of the prediction, rad/s.
    pub speed_rad_s: f64,
    /// Oil inlet temperature of the prediction, degC (None: model's reference state).
    pub oil_inlet_c: Option<f64>,
    /// The heat parameter used: p [-] (p* [s^2] for the acceleration law).
    pub p: f64,
    /// The heat-removal parameter q used, 1/s.
    pub q_per_s: f64,
    /// Stability threshold p/q (p*/q for the acceleration law) at this speed, s (or s^3);
    /// None where no threshold exists (the candidate cannot become unstable here).
    pub threshold_p_over_q: Option<f64>,
}

impl CandidatePrediction {
    /// The measured-phasor exponent this prediction corresponds to,
    /// `s = alpha + i (nu - Omega)` (PHYSICS.md §6).
    pub fn phasor_exponent(&self) -> Complex64 {
        Complex64::new(self.alpha_per_s, self.nu_rad_s - self.speed_rad_s)
    }
}

/// A quantity the model was asked outside the range its tables cover: the table
/// lookup clamps it to the nearest edge, so the answer is the edge's (JSON `clamped`,
/// keys in alphabetical order like the rest of the event).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clamped {
    /// The value asked: degC for the oil inlet temperature, rpm for the speed.
    pub asked: f64,
    /// Which quantity: `"oil_inlet_temperature_c"` or `"speed_rpm"`.
    pub quantity: String,
    /// The tables that clamped it: bearing tags, hot-spot names (heat parameters).
    pub tables: Vec<String>,
    /// The value the lookup used instead (the table's edge), same unit.
    pub used: f64,
}

impl Clamped {
    /// The quantity with its unit, in words (`oil inlet temperature 90 degC`).
    pub fn asked_words(&self) -> String {
        match self.quantity.as_str() {
            "oil_inlet_temperature_c" => format!("oil inlet temperature {} degC", self.asked),
            "speed_rpm" => format!("speed {} rpm", self.asked),
            q => format!("{q} {}", self.asked),
        }
    }

    /// One clause: what was asked, which tables end before it, what they used.
    pub fn sentence(&self) -> String {
        let unit = if self.quantity == "speed_rpm" {
            "rpm"
        } else {
            "degC"
        };
        format!(
            "{} lies outside the tables of {}: the model uses {} {unit} there",
            self.asked_words(),
            self.tables.join(", "),
            self.used
        )
    }
}

/// The model's pattern of one candidate's thermal bow at the machine's probes: the
/// 1X phasor each configured probe reads per unit forward bow of the candidate's
/// thermal mode (lead convention), normalised to unit length with its largest entry
/// real and positive. A fitted spiral of this hot spot has radius vectors B
/// proportional to it, up to one complex factor common to all probes (`solve::shape`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidatePattern {
    /// Hot-spot name from the rotor model.
    pub hot_spot: String,
    /// `(probe id, phasor)` per configured probe, in configuration order; phasors
    /// dimensionless (unit-length vector).
    pub probes: Vec<(String, Complex64)>,
}

/// How well one candidate explains the measured spiral: its eigenvalue distance, its
/// shape correlation and the match score combining the two (`solve::shape`), as the
/// Monitor ranks the candidates (JSON `ranking`, best first; keys in alphabetical
/// order like the rest of the event).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CandidateMatch {
    /// Distance d of the measured exponent from the candidate's, in combined standard
    /// deviations (measurement and a 10 % model uncertainty).
    pub eigenvalue_distance: f64,
    /// Hot-spot name.
    pub hot_spot: String,
    /// Match score `c^2 exp(-(d/3)^2/2)` in [0, 1] (c counted as 1 without a shape).
    pub match_score: f64,
    /// Normalised complex correlation c in [0, 1] of the model's pattern with the
    /// fitted per-probe spiral radii B (None: no pattern, or fewer than two probes).
    pub shape_correlation: Option<f64>,
}

/// A critical speed of the rotor model: a crossing of a natural mode with damping ratio
/// below 0.2 with 1X (the shaft speed), at an oil inlet temperature. Operators keep
/// the running speed away from these (separation margin), and the paper's §7 reasons
/// with the nearest one: near a critical speed the bow's response, and so the spiral's
/// growth, is amplified.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CriticalSpeed {
    /// Speed of the crossing, rpm.
    pub speed_rpm: f64,
    /// Damped natural frequency there (equal to the speed), Hz.
    pub frequency_hz: f64,
    /// Damping ratio of the mode there, -.
    pub damping_ratio: f64,
    /// Sense of whirl of the mode there: `"forward"` or `"backward"`.
    pub whirl: String,
    /// Oil inlet temperature the modes were computed at, degC (None: the model's
    /// reference state).
    pub oil_inlet_temperature_c: Option<f64>,
}

/// p and q identified from a measured spiral for one candidate (PHYSICS.md §6).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identified {
    /// Hot-spot name.
    pub hot_spot: String,
    /// Identified p [-] (p* [s^2] for the acceleration law).
    pub p: f64,
    /// Identified q, 1/s.
    pub q_per_s: f64,
    /// Stability threshold p/q at the current speed (None: no threshold here).
    pub threshold_p_over_q: Option<f64>,
    /// Stability margin `1 - (p/q) / threshold`: positive is stable, negative unstable.
    pub margin: Option<f64>,
}

/// Which way the advice asks to move an operating quantity (JSON `advice.oil`,
/// `advice.speed`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdviceOutcome {
    /// Raise it to the advised value.
    Raise,
    /// Lower it to the advised value.
    Lower,
    /// The spiral already decays at the current point in the model.
    AlreadyStable,
    /// No value within the model's tables makes the spiral decay.
    NoneWithinTables,
    /// No advice possible (no oil reading, or nothing depends on oil).
    NotApplicable,
}

/// What the model says would make the identified spiral decay (alpha <= -margin): the oil
/// inlet temperature of the candidate's bearing at the current speed, and the nearest
/// speed at the current oil temperature, with p and q scaled from the identified
/// values by the model's oil dependence (`solve::advice`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Advice {
    /// Hot spot the advice is for.
    pub hot_spot: String,
    /// Bearing whose oil inlet temperature is meant.
    pub oil_bearing: Option<String>,
    /// Advised oil inlet temperature, degC (None: no change advised or possible).
    pub oil_inlet_temperature_c: Option<f64>,
    /// Which way the oil temperature should move.
    pub oil: AdviceOutcome,
    /// Advised speed, rpm (None: no change advised or possible).
    pub speed_rpm: Option<f64>,
    /// Which way the speed should move.
    pub speed: AdviceOutcome,
    /// Oil inlet temperature the advice starts from, degC.
    pub from_oil_inlet_temperature_c: Option<f64>,
    /// Speed the advice starts from, rpm.
    pub from_speed_rpm: f64,
    /// The stability margin aimed at: at the advised point the model's alpha is at
    /// most minus this, 1/s (0 in advice written before the margin).
    #[serde(default)]
    pub margin_per_s: f64,
}
