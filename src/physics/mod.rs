//! Domain types of the thermal spiral that several layers share (the rotor model, the
//! solvers, the Monitor and everything above), one concept per file: the phasor
//! convention ([`phasor`]), speed units ([`speed`]), the alarm levels ([`level`]) and
//! why an alarm is not annunciated ([`annunciation`]), the
//! sense of a spiral ([`direction`]), the heat laws of a hot spot ([`heat`]), what a
//! rotor model answers ([`prediction`]) and the contract between a rotor model and the
//! Monitor ([`predictor`]).
//!
//! It sits at the bottom of the crate beside [`crate::sample`] and imports nothing of
//! the crate, so `model` and `solve` need not import the Monitor to speak its language.
//! Everything is re-exported here: callers write `crate::physics::Level`, not the file.

pub mod annunciation;
pub mod direction;
pub mod heat;
pub mod level;
pub mod phasor;
pub mod prediction;
pub mod predictor;
pub mod speed;

pub use annunciation::Annunciation;
pub use direction::Direction;
pub use heat::HeatLaw;
pub use level::Level;
pub use phasor::Phasor;
pub use prediction::{
    Advice, AdviceOutcome, CandidateMatch, CandidatePattern, CandidatePrediction, Clamped,
    CriticalSpeed, Identified,
};
pub use predictor::{PredictError, Predictor, SourceError};
pub use speed::{rad_s_to_rpm, rpm_to_rad_s};
