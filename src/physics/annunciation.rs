//! Why an alarm is not annunciated (ISA-18.2 / IEC 62682 alarm states, EEMUA 191): the
//! `annunciation` field of an event the daemon's alarm management held back. An event
//! without it is annunciated (and every event of `replay`, which has no alarm
//! management, is).

use serde::{Deserialize, Serialize};

/// Why an event is evaluated and recorded but not annunciated to the operator
/// (JSON `annunciation`, snake_case). When several apply, the strongest is named:
/// out of service, then shelved, then suppressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Annunciation {
    /// Suppressed by the machine state (run-up, coast-down, slow roll): the 1X vector
    /// follows the speed there, not the thermal bow.
    Suppressed,
    /// Shelved by an operator for a stated time, with a reason.
    Shelved,
    /// The machine, or every probe the event rests on, is out of service
    /// (maintenance, a probe known to be faulty).
    OutOfService,
}

impl Annunciation {
    /// The JSON spelling (`"shelved"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Annunciation::Suppressed => "suppressed",
            Annunciation::Shelved => "shelved",
            Annunciation::OutOfService => "out_of_service",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spelt_as_in_the_json_and_ordered_by_strength() {
        for a in [
            Annunciation::Suppressed,
            Annunciation::Shelved,
            Annunciation::OutOfService,
        ] {
            let json = serde_json::to_string(&a).unwrap();
            assert_eq!(json, format!("\"{}\"", a.as_str()));
            assert_eq!(serde_json::from_str::<Annunciation>(&json).unwrap(), a);
        }
        assert!(Annunciation::OutOfService > Annunciation::Shelved);
        assert!(Annunciation::Shelved > Annunciation::Suppressed);
    }
}
