//! What the 1X trend of a machine is doing, in the operator's words: an increasing
//! spiral, a steady rotating vector, a decaying spiral, a step, a drift, an
//! input-driven oscillation, a transient or noise. Only an increasing spiral may raise
//! a spiral warning or alarm; the rest is reported for what it is.
//!
//! The classification is a pure function of one evaluation's facts ([`TrendFacts`]),
//! with the thresholds of [`super::config::TrendConfig`]:
//!
//! - not at steady speed (stopped, run-up, coast-down, slow roll): `transient`;
//! - no fit yet: `step` within `trend.step_memory_s` after a change point, else
//!   `insufficient_data`;
//! - the spiral does not improve on a constant vector plus the measured inputs
//!   (significance test of the fit): `input_driven` when the inputs (oil inlet
//!   temperature, speed) explain the vector's motion, `step` shortly after a change
//!   point, `noise` otherwise;
//! - a significant trend without established rotation (arc swept below
//!   `trend.rotation_arc_deg`, or the rotation rate's interval includes zero):
//!   `step` shortly after a change point, else `drift` (straight or settling);
//! - rotation established: `increasing_spiral` when the growth rate's 95 % interval
//!   is above zero AND the spiral's own radius grew materially within the window
//!   (`radius_growth >= max(trend.growth_noise_sigmas x noise, trend.growth_rel_x0 x
//!   |X0|, trend.growth_min_um_pp)` on some probe); `decaying_spiral` when the
//!   interval is below zero; `steady_rotating` otherwise.
//!
//! Once the machine is at warning or above the thresholds relax (hysteresis): the z
//! of the growth test by `levels.deadband_sigma`, the growth margin to half, the arc
//! to three quarters, so that a warning does not chatter on one noisy refit.

use serde::{Deserialize, Serialize};

use super::config::TrendConfig;

/// What the trend is doing (JSON `trend`, snake_case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Trend {
    /// Not enough steady data for a fit yet.
    #[default]
    InsufficientData,
    /// Rotating and growing materially: the one trend that can raise a warning.
    IncreasingSpiral,
    /// Rotating at about constant radius.
    SteadyRotating,
    /// Rotating and shrinking.
    DecayingSpiral,
    /// The vector changed at a change point (a load change, a trip of a heater...).
    Step,
    /// The vector moves without rotating: straight or settling.
    Drift,
    /// The motion follows a measured input (oil inlet temperature, speed).
    InputDriven,
    /// The speed is not steady (run-up, coast-down, slow roll, stopped).
    Transient,
    /// Nothing beyond the noise.
    Noise,
}

impl Trend {
    /// A few words for the operator.
    pub fn words(self) -> &'static str {
        match self {
            Trend::InsufficientData => "not enough steady data yet",
            Trend::IncreasingSpiral => "an increasing spiral",
            Trend::SteadyRotating => "a steady rotating vector",
            Trend::DecayingSpiral => "a decaying spiral",
            Trend::Step => "a step",
            Trend::Drift => "a drift without rotation",
            Trend::InputDriven => "a response to the measured inputs",
            Trend::Transient => "a speed transient",
            Trend::Noise => "noise",
        }
    }

    /// A spiral is seen (rotation established): the trends that put a machine at
    /// watch.
    pub fn spiral_seen(self) -> bool {
        matches!(
            self,
            Trend::IncreasingSpiral | Trend::SteadyRotating | Trend::DecayingSpiral
        )
    }
}

/// The facts one evaluation gives the classification.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrendFacts {
    /// The machine runs at steady speed (spiral evaluation allowed).
    pub steady: bool,
    /// A fit exists for this evaluation.
    pub fitted: bool,
    /// The spiral improves significantly on a constant vector plus the inputs.
    pub significant: bool,
    /// The measured inputs explain the vector's motion significantly.
    pub inputs_explain: bool,
    /// Arc the fitted spiral swept over the fit window, degrees.
    pub arc_deg: f64,
    /// |rotation rate| over its standard deviation.
    pub rotation_z: f64,
    /// Growth rate over its standard deviation.
    pub growth_z: f64,
    /// Largest ratio over the probes of the spiral radius's growth within the window
    /// to its materiality margin (>= 1: material).
    pub growth_margin_ratio: f64,
    /// Seconds since the last change point (None: none in this segment).
    pub since_change_s: Option<f64>,
}

/// The trend of one evaluation; `relaxed`: the machine is at warning or above (the
/// thresholds relax, see the module docs); `deadband_sigma` from the level config.
pub fn classify(f: &TrendFacts, cfg: &TrendConfig, relaxed: bool, deadband_sigma: f64) -> Trend {
    let after_step = f.since_change_s.is_some_and(|s| s <= cfg.step_memory_s);
    if !f.steady {
        return Trend::Transient;
    }
    if !f.fitted {
        return if after_step {
            Trend::Step
        } else {
            Trend::InsufficientData
        };
    }
    if !f.significant {
        return if f.inputs_explain {
            Trend::InputDriven
        } else if after_step {
            Trend::Step
        } else {
            Trend::Noise
        };
    }
    let (arc, z, margin) = if relaxed {
        (0.75 * cfg.rotation_arc_deg, 1.96 - deadband_sigma, 0.5)
    } else {
        (cfg.rotation_arc_deg, 1.96, 1.0)
    };
    let rotation = f.arc_deg >= arc && f.rotation_z > cfg.rotation_z;
    if !rotation {
        return if after_step {
            Trend::Step
        } else {
            Trend::Drift
        };
    }
    if f.growth_z > z && f.growth_margin_ratio >= margin {
        Trend::IncreasingSpiral
    } else if f.growth_z < -1.96 {
        Trend::DecayingSpiral
    } else {
        Trend::SteadyRotating
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spiral() -> TrendFacts {
        TrendFacts {
            steady: true,
            fitted: true,
            significant: true,
            inputs_explain: false,
            arc_deg: 90.0,
            rotation_z: 10.0,
            growth_z: 5.0,
            growth_margin_ratio: 2.0,
            since_change_s: None,
        }
    }

    #[test]
    fn only_a_material_rotating_growth_is_an_increasing_spiral() {
        let cfg = TrendConfig::default();
        assert_eq!(
            classify(&spiral(), &cfg, false, 0.5),
            Trend::IncreasingSpiral
        );
        // A micrometre-sized component: rotating, statistically growing, immaterial.
        let small = TrendFacts {
            growth_margin_ratio: 0.3,
            ..spiral()
        };
        assert_eq!(classify(&small, &cfg, false, 0.5), Trend::SteadyRotating);
        // Too little arc: a drift.
        let arc = TrendFacts {
            arc_deg: 20.0,
            ..spiral()
        };
        assert_eq!(classify(&arc, &cfg, false, 0.5), Trend::Drift);
        // The same shortly after a change point: a step.
        let step = TrendFacts {
            since_change_s: Some(600.0),
            ..arc
        };
        assert_eq!(classify(&step, &cfg, false, 0.5), Trend::Step);
        let decaying = TrendFacts {
            growth_z: -4.0,
            ..spiral()
        };
        assert_eq!(classify(&decaying, &cfg, false, 0.5), Trend::DecayingSpiral);
        let moving = TrendFacts {
            steady: false,
            ..spiral()
        };
        assert_eq!(classify(&moving, &cfg, false, 0.5), Trend::Transient);
        let inputs = TrendFacts {
            significant: false,
            inputs_explain: true,
            ..spiral()
        };
        assert_eq!(classify(&inputs, &cfg, false, 0.5), Trend::InputDriven);
    }

    #[test]
    fn a_warning_holds_through_a_noisy_refit() {
        let cfg = TrendConfig::default();
        let dip = TrendFacts {
            growth_z: 1.7,
            growth_margin_ratio: 0.7,
            arc_deg: 0.8 * cfg.rotation_arc_deg,
            ..spiral()
        };
        assert_eq!(classify(&dip, &cfg, false, 0.5), Trend::Drift);
        assert_eq!(classify(&dip, &cfg, true, 0.5), Trend::IncreasingSpiral);
    }
}
