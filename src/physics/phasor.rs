//! The phasor convention (PHYSICS.md §1): a probe signal `s(t) = A cos(Omega t - phi)`
//! has amplitude `A` (micrometres peak-to-peak outside) and phase lag `phi` (degrees
//! outside). Inside we use the phasor `X = A exp(-i phi)` so that
//! `s = Re(X exp(i Omega t))`. Convert at the edges only, with [`Phasor::from_lag`] and
//! [`Phasor::lag_deg`], so no formula inside has to ask which sign a phase has.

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phasor_round_trip_wraps_lag() {
        let p = Phasor::from_lag(48.2, 371.5);
        assert!((p.amplitude() - 48.2).abs() < 1e-12);
        assert!((p.lag_deg() - 11.5).abs() < 1e-9);
    }
}
