//! What the Monitor asks of a rotor model: the thermal eigenvalue of each hot-spot
//! candidate at an operating point, and p, q identified from a measured spiral.
//!
//! The trait and its data types are domain types shared with the solvers, so they
//! live in [`crate::physics`]; they are re-exported here under the Monitor's name for
//! them. `solve::ModelPredictor` implements [`Predictor`] on the FE model.

pub use crate::physics::{
    Advice, AdviceOutcome, CandidateMatch, CandidatePattern, CandidatePrediction, Clamped,
    CriticalSpeed, HeatLaw, Identified, PredictError, Predictor,
};
