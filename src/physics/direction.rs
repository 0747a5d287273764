//! The sense of a spiral round the polar plot, against or with shaft rotation: the
//! Monitor measures it, the model predicts it, and the two must use one definition.

use serde::{Deserialize, Serialize};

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

    /// The sense of a spiral whose phasor turns at `rate` rad/s (`nu - Omega`):
    /// negative is against rotation, zero or positive with it.
    pub fn of_rate(rate: f64) -> Self {
        if rate < 0.0 {
            Direction::AgainstRotation
        } else {
            Direction::WithRotation
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn direction_follows_the_sign_of_the_rate() {
        assert_eq!(Direction::of_rate(-1e-3), Direction::AgainstRotation);
        assert_eq!(Direction::of_rate(0.0), Direction::WithRotation);
        assert_eq!(Direction::of_rate(2e-3), Direction::WithRotation);
    }
}
