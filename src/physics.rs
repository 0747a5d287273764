//! Domain types of the thermal spiral that several layers share (the rotor model, the
//! solvers, the Monitor and everything above): the heat laws of a hot spot, the sense
//! of a spiral, the alarm levels, the phasor convention, and the contract between a
//! rotor model and the Monitor ([`Predictor`]).
//!
//! It sits at the bottom of the crate beside [`crate::sample`] and imports nothing of
//! the crate, so `model` and `solve` need not import the Monitor to speak its language.
//!
//! Phasor convention (PHYSICS.md §1): a probe signal `s(t) = A cos(Omega t - phi)` has
//! amplitude `A` (micrometres peak-to-peak outside) and phase lag `phi` (degrees
//! outside). Inside we use the phasor `X = A exp(-i phi)` so that
//! `s = Re(X exp(i Omega t))`. Convert at the edges only, with [`Phasor::from_lag`] and
//! [`Phasor::lag_deg`].

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

/// A 1X phasor in the lead convention, `X = A exp(-i phi)`, amplitude in um pp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Phasor(pub Complex64);

impl Phasor {
    /// From amplitude (um pp) and phase lag (degrees).
    pub fn from_lag(amplitude_um_pp: f64, phase_lag_deg: f64) -> Self {
        Phasor(Complex64::from_polar(
            amplitude_um_pp,
            -phase_lag_deg.to_radians(),
        ))
    }
    /// Amplitude, um pp.
    pub fn amplitude(&self) -> f64 {
        self.0.norm()
    }
    /// Phase lag in degrees, wrapped to [0, 360).
    pub fn lag_deg(&self) -> f64 {
        let d = (-self.0.arg()).to_degrees();
        let w = d.rem_euclid(360.0);
        if w >= 360.0 { 0.0 } else { w }
    }
}

/// Rotational speed conversion: rpm to rad/s.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::PI / 30.0
}

/// Rotational speed conversion: rad/s to rpm.
pub fn rad_s_to_rpm(rad_s: f64) -> f64 {
    rad_s * 30.0 / std::f64::consts::PI
}

/// Alarm level of a machine (INTERFACES.md "Levels"), ordered by severity.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    /// Nothing notable.
    #[default]
    Normal,
    /// A spiral is seen but not confidently growing, or the model predicts an increasing
    /// spiral at the current operating point.
    Watch,
    /// An increasing spiral: growth rate's 95% interval above zero, held for the on-delay.
    Warning,
    /// Increasing spiral projected to reach the danger amplitude within the horizon, or
    /// already above the alert amplitude while growing.
    Alarm,
}

impl Level {
    /// The JSON spelling (`"normal"`, ...).
    pub fn as_str(&self) -> &'static str {
        match self {
            Level::Normal => "normal",
            Level::Watch => "watch",
            Level::Warning => "warning",
            Level::Alarm => "alarm",
        }
    }
}

/// Sense in which the 1X vector (and the thermal bow) travels round the polar plot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// The spiral turns against shaft rotation (nu < Omega).
    AgainstRotation,
    /// The spiral turns with shaft rotation (nu > Omega).
    WithRotation,
}

impl Direction {
    /// The JSON spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            Direction::AgainstRotation => "against_rotation",
            Direction::WithRotation => "with_rotation",
        }
    }

    /// The sense of a spiral whose phasor turns at `rate` rad/s (`nu - Omega`):
    /// negative is against rotation, zero or positive with it.
    pub fn of_rate(rate: f64) -> Self {
        if rate < 0.0 {
            Direction::AgainstRotation
        } else {
            Direction::WithRotation
        }
    }
}

/// How a hot spot's added heat depends on the shaft motion (PHYSICS.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HeatLaw {
    /// Heat proportional to the deflection (journal bearing, eq. 5); parameter p [-].
    Displacement,
    /// Heat proportional to the velocity (phi = 90 deg); parameter p [-].
    Velocity,
    /// Heat proportional to the radial acceleration (sliprings, eq. 7/8); parameter
    /// p* [s^2], with p = -p* Omega^2.
    Acceleration,
    /// General heat-law angle phi, degrees; parameter p [-].
    Angle(f64),
}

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

/// What the model says would make the identified spiral decay (alpha <= 0): the oil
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
}

/// A rotor model as the Monitor uses it: the thermal eigenvalue of each hot-spot
/// candidate at an operating point, and p, q identified from a measured spiral.
/// Implementations cache per operating point. The Monitor sees only this trait, so it
/// stays free of finite elements and can be tested with a fake;
/// `solve::ModelPredictor` implements it on the FE model.
pub trait Predictor: Send {
    /// Names of the hot-spot candidates this predictor evaluates.
    fn candidates(&self) -> Vec<String>;

    /// Thermal eigenvalues of every candidate at `speed_rpm` and oil inlet temperature
    /// `oil_inlet_c` (degC; None for the model's reference state).
    fn predict(
        &mut self,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
    ) -> Result<Vec<CandidatePrediction>, PredictError>;

    /// Identify p and q of `hot_spot` from the measured phasor exponent
    /// `s = alpha + i (nu - Omega)` (1/s) at the given operating point.
    fn identify(
        &mut self,
        hot_spot: &str,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
        measured_s: Complex64,
    ) -> Result<Identified, PredictError>;

    /// The pattern of every candidate's bow at the machine's probes at `speed_rpm` and
    /// `oil_inlet_c`, for attribution by shape (the candidates of
    /// [`predict`](Self::predict), cached per operating point like the eigenvalues). A predictor
    /// that knows no probe positions gives none (an empty list): the ranking then rests
    /// on the eigenvalue alone.
    fn patterns(
        &mut self,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
    ) -> Result<Vec<CandidatePattern>, PredictError> {
        let _ = (speed_rpm, oil_inlet_c);
        Ok(Vec::new())
    }

    /// The critical speed nearest `speed_rpm` at oil inlet temperature `oil_inlet_c`
    /// (None: the model has none in the speed range it searches). A predictor without
    /// a structural model gives none.
    fn nearest_critical_speed(
        &mut self,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
    ) -> Result<Option<CriticalSpeed>, PredictError> {
        let _ = (speed_rpm, oil_inlet_c);
        Ok(None)
    }

    /// The oil temperature and speed at which the spiral of `identified` would decay,
    /// from the operating point it was identified at. A predictor without a model to
    /// search gives none (`NotIdentifiable`).
    fn advise(
        &mut self,
        identified: &Identified,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
    ) -> Result<Advice, PredictError> {
        let _ = (speed_rpm, oil_inlet_c);
        Err(PredictError::NotIdentifiable {
            hot_spot: identified.hot_spot.clone(),
            reason: "this predictor has no model to search for advice".into(),
        })
    }
}

/// An error of a lower layer (the FE solvers), kept as the
/// [`source`](std::error::Error::source) of a [`PredictError`].
pub type SourceError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Why a [`Predictor`] has no answer at an operating point: one sentence naming the
/// speed or the hot spot; a solver failure is the [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    /// The speed is not a positive finite number (rpm): a standing shaft has no
    /// thermal eigenvalue.
    #[error("no thermal eigenvalue at a speed of {speed_rpm} rpm (the shaft must turn)")]
    NotTurning {
        /// The speed asked for, rpm.
        speed_rpm: f64,
    },
    /// The hot spot is not one of the model's (the sentence lists those it has).
    #[error("{0}")]
    UnknownHotSpot(String),
    /// The solver failed for this hot spot.
    #[error("hot spot '{hot_spot}': {source}")]
    Solver {
        /// The hot spot.
        hot_spot: String,
        /// The solver's error.
        source: SourceError,
    },
    /// The natural modes against speed (critical speeds) could not be computed.
    #[error("critical speeds at {speed_rpm} rpm: {source}")]
    CriticalSpeeds {
        /// The speed asked for, rpm.
        speed_rpm: f64,
        /// The solver's error.
        source: SourceError,
    },
    /// The measured spiral does not determine p and q here (the sentence says why).
    #[error("hot spot '{hot_spot}': {reason}")]
    NotIdentifiable {
        /// The hot spot.
        hot_spot: String,
        /// Why, one clause.
        reason: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phasor_round_trip_wraps_lag() {
        let p = Phasor::from_lag(48.2, 371.5);
        assert!((p.amplitude() - 48.2).abs() < 1e-12);
        assert!((p.lag_deg() - 11.5).abs() < 1e-9);
    }

    #[test]
    fn direction_follows_the_sign_of_the_rate() {
        assert_eq!(Direction::of_rate(-1e-3), Direction::AgainstRotation);
        assert_eq!(Direction::of_rate(0.0), Direction::WithRotation);
        assert_eq!(Direction::of_rate(2e-3), Direction::WithRotation);
    }
}
