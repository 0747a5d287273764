//! Solvers on the rotor model: the structure's matrices, the thermal eigenvalue (fast
//! and dense reference), natural modes, stability charts and p/q estimation.

pub mod advice;
pub mod blocklu;
pub mod campbell;
pub mod chart;
pub mod dense;
pub mod estimate;
pub mod modal;
pub mod modes;
pub mod predictor;
pub mod shape;
pub mod slow;
pub mod structure;
pub mod thermal;

pub use predictor::ModelPredictor;
pub use structure::{OperatingPoint, Structure};
pub use thermal::{FastSolver, SolveError, ThermalEigenvalue, ThermalSpec};
