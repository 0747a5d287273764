//! The contract between a rotor model and the Monitor ([`Predictor`]) and its error
//! ([`PredictError`]). The Monitor sees only this trait, so it stays free of finite
//! elements and can be tested with a fake; `solve::ModelPredictor` implements it.

use num_complex::Complex64;

use super::prediction::{
    Advice, CandidatePattern, CandidatePrediction, Clamped, CriticalSpeed, Identified,
};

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

    /// What of the operating point lies outside the model's tables (bearing
    /// coefficients against speed and oil, the candidates' heat parameters against
    /// oil), where [`predict`](Self::predict) answers with the tables' edge values.
    /// Empty when nothing is clamped, and for a predictor without tables.
    fn clamped(&self, speed_rpm: f64, oil_inlet_c: Option<f64>) -> Vec<Clamped> {
        let _ = (speed_rpm, oil_inlet_c);
        Vec::new()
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

    /// The oil temperature and speed at which the spiral of `identified` would decay
    /// with the margin `margin_per_s` (alpha <= -margin, 1/s), from the operating point
    /// it was identified at. A predictor without a model to search gives none
    /// (`NotIdentifiable`).
    fn advise(
        &mut self,
        identified: &Identified,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
        margin_per_s: f64,
    ) -> Result<Advice, PredictError> {
        let _ = (speed_rpm, oil_inlet_c, margin_per_s);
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
