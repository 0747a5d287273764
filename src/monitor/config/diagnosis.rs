//! Tuning of the diagnosis against the rotor model: the `[diagnosis]` table of a
//! machine file (which hot spot the spiral is attributed to, and how far the advice
//! aims past the stability threshold).

use serde::{Deserialize, Serialize};

use super::{ConfigError, check_nonneg, err};

/// Attribution and advice (`[diagnosis]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiagnosisConfig {
    /// Lowest match score (`c^2 exp(-(d/3)^2/2)`, 0..1) at which the best-ranked
    /// candidate is named as the hot spot; below it the event says no candidate
    /// matches, and nothing is identified or advised. 0.1: a perfect shape 6.4 sigma
    /// off in eigenvalue, or a shape correlation of 0.32 with the eigenvalue spot on.
    pub min_match_score: f64,
    /// Stability margin the advice aims at, 1/s: the advised oil temperature or speed
    /// makes the model's alpha at most minus this, not merely zero, so that the
    /// advice holds against the model's and the identification's small errors
    /// (2e-5 1/s: the amplitude decays by e in 14 h).
    pub advice_margin_per_s: f64,
}

impl Default for DiagnosisConfig {
    fn default() -> Self {
        DiagnosisConfig {
            min_match_score: 0.1,
            advice_margin_per_s: 2.0e-5,
        }
    }
}

impl DiagnosisConfig {
    /// Validate the `[diagnosis]` table; `o` names the file.
    pub(super) fn validate(&self, o: &str) -> Result<(), ConfigError> {
        if !(self.min_match_score >= 0.0 && self.min_match_score <= 1.0) {
            return Err(err(
                o,
                "diagnosis.min_match_score",
                format!(
                    "must lie between 0 and 1 (a match score), got {}",
                    self.min_match_score
                ),
            ));
        }
        check_nonneg(o, "diagnosis.advice_margin_per_s", self.advice_margin_per_s)
    }
}
