//! What the Monitor asks of a rotor model: the thermal eigenvalue of each hot-spot
//! candidate at an operating point, and p, q identified from a measured spiral.
//!
//! The Monitor sees only this trait, so it stays free of finite elements and can be
//! tested with a fake; `solve::ModelPredictor` implements it on the FE model.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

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

/// A rotor model as the Monitor uses it. Implementations cache per operating point.
pub trait Predictor: Send {
    /// Names of the hot-spot candidates this predictor evaluates.
    fn candidates(&self) -> Vec<String>;

    /// Thermal eigenvalues of every candidate at `speed_rpm` and oil inlet temperature
    /// `oil_inlet_c` (degC; None for the model's reference state). Err is one sentence.
    fn predict(
        &mut self,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
    ) -> Result<Vec<CandidatePrediction>, String>;

    /// Identify p and q of `hot_spot` from the measured phasor exponent
    /// `s = alpha + i (nu - Omega)` (1/s) at the given operating point.
    fn identify(
        &mut self,
        hot_spot: &str,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
        measured_s: Complex64,
    ) -> Result<Identified, String>;
}
