//! The heat laws of a hot spot (PHYSICS.md §3): how the added heat follows the shaft
//! motion. The rotor model names one per hot spot and the solvers turn it into the
//! heat-law angle; both need the same enum.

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
