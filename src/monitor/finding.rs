//! What one refit found: the measured spiral of a machine ([`Finding`]) and the fitted
//! spiral of each probe ([`ProbeFit`]), kept with the machine's state for the status,
//! the level logic and the pictures. Data only: the evaluation writes it, everything
//! downstream reads it.

use serde::{Deserialize, Serialize};

use super::event::Measured;
use super::trend::Trend;
use crate::sample::StampNs;

/// The fitted spiral of one probe (for polar overlays):
/// `X(t) = x0 + b exp(s (t - t0))`, t in seconds, phasors in the lead convention
/// (`[re, im]`, um pp).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeFit {
    /// Probe id.
    pub probe: String,
    /// Fixed point X0 of the spiral, um pp (None for a pure drift).
    pub x0_um_pp: Option<[f64; 2]>,
    /// Spiral radius vector B at t0, um pp (None for a pure drift).
    pub b_um_pp: Option<[f64; 2]>,
    /// Fitted vector at t0, um pp.
    pub x_now_um_pp: [f64; 2],
    /// Fitted velocity at t0, um pp / s (`X(t) = x_now + v (exp(s (t-t0)) - 1)/s`).
    pub velocity_um_pp_per_s: [f64; 2],
    /// Shared exponent s = alpha + i (nu - Omega), 1/s.
    pub s_per_s: [f64; 2],
    /// Reference time of the fit (newest data), ns since the Unix epoch.
    pub t0_ns: StampNs,
    /// Oldest data in the fit, ns since the Unix epoch.
    pub start_ns: StampNs,
}

/// The assessment of one refit (kept for status and the level logic).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finding {
    /// Evaluation time, ns.
    pub stamp_ns: StampNs,
    /// Start of the segment the fit rests on, ns.
    pub segment_start_ns: StampNs,
    /// The measured spiral.
    pub measured: Measured,
    /// s = alpha + i (nu - Omega), 1/s.
    pub s_per_s: [f64; 2],
    /// Standard deviation of alpha and of the spiral rate, 1/s.
    pub sigma_s_per_s: f64,
    /// alpha / sigma.
    pub growth_z: f64,
    /// Spiral-versus-constant improvement (chi-square units) and its threshold.
    pub significance: f64,
    /// Threshold for `significance`.
    pub significance_threshold: f64,
    /// Whether rotation (period, direction) is established (enough arc, rate clear
    /// of zero).
    pub rotation: bool,
    /// Projected time to the danger amplitude, s.
    pub time_to_danger_s: Option<f64>,
    /// Probes in the fit.
    pub probes: Vec<String>,
    /// Per-probe spirals.
    pub fits: Vec<ProbeFit>,
    /// What the trend is doing.
    #[serde(default)]
    pub trend: Trend,
    /// The measured inputs fitted as covariates (`oil_inlet_temperature`, `speed`).
    #[serde(default)]
    pub covariates: Vec<String>,
    /// How materially the spiral's radius grew within the window: the largest ratio
    /// over the probes of the growth to its margin (`[trend]`; >= 1: material).
    #[serde(default)]
    pub growth_margin_ratio: f64,
}

impl Finding {
    /// A spiral (or drift) is really there, beyond noise.
    pub fn significant(&self) -> bool {
        self.significance > self.significance_threshold
    }
}
