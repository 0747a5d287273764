//! Events the Monitor emits: the warning/status JSON of INTERFACES.md ("Outputs").
//! These types are the contract with every sink (stdout, Zenoh, ROS 2, MCAP recorder).

use serde::{Deserialize, Serialize};

use crate::sample::StampNs;

/// Alarm level of a machine (INTERFACES.md "Levels"), ordered by severity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    /// Nothing notable.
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

/// What an event is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// A finding from the measured 1X trend.
    Spiral,
    /// The model predicts an increasing spiral at the current operating point.
    ModelAdvisory,
    /// Stale probes, rejected input and similar.
    DataQuality,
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
}

/// The spiral measured from the 1X trend over the fit window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// Growth rate alpha of the spiral, 1/s (positive: increasing).
    pub growth_rate_per_s: f64,
    /// 95% interval of the growth rate, 1/s.
    pub growth_rate_ci95: [f64; 2],
    /// Period of one turn of the spiral, s (null when no rotation is established).
    pub spiral_period_s: Option<f64>,
    /// Sense of the spiral (null when no rotation is established).
    pub direction: Option<Direction>,
    /// Current 1X amplitude of the leading probe, um pp.
    pub amplitude_um_pp: f64,
    /// Length of the data window the fit rests on, s.
    pub fit_window_s: f64,
    /// Number of samples in the fit.
    pub samples: usize,
}

/// The model's thermal eigenvalue for one hot-spot candidate at the current speed and
/// oil state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Predicted {
    /// Hot-spot name from the rotor model.
    pub hot_spot: String,
    /// Real part of the thermal eigenvalue, 1/s.
    pub alpha_per_s: f64,
    /// Spiral period `2 pi / |nu - Omega|`, s.
    pub spiral_period_s: f64,
    /// Sense of the predicted spiral.
    pub direction: Direction,
    /// Speed the prediction was made at, rpm.
    pub speed_rpm: f64,
    /// Oil inlet temperature the prediction was made at, degC (null if unknown).
    pub oil_inlet_temperature_c: Option<f64>,
}

/// One event: a level change, a re-alarm, an advisory or a data-quality notice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Sample time of the evaluation, ns since the Unix epoch (trace time in replay).
    pub stamp_ns: StampNs,
    /// Machine id.
    pub machine: String,
    /// Level after this event.
    pub level: Level,
    /// Level before this event.
    pub previous_level: Level,
    /// What the event is about.
    pub kind: EventKind,
    /// Probe ids the finding rests on.
    pub probes: Vec<String>,
    /// The measured spiral, if any.
    pub measured: Option<Measured>,
    /// One prediction per hot-spot candidate (empty in model-free mode).
    pub predicted: Vec<Predicted>,
    /// Projected time until the danger amplitude is reached, s.
    pub time_to_danger_s: Option<f64>,
    /// One sentence for an operator.
    pub message: String,
    /// Further fields (best candidate, identified p and q, stability margin, reasons);
    /// flattened into the JSON object.
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}
