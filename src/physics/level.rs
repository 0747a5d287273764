//! The alarm levels of a machine (INTERFACES.md "Levels"): ordered, so the worst of
//! several is their maximum, with the JSON spelling every output uses.

use serde::{Deserialize, Serialize};

/// Alarm level of a machine (INTERFACES.md "Levels"), ordered by severity.
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    /// Nothing notable.
    #[default]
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
