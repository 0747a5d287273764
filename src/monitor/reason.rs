//! Why an input was refused ([`RejectReason`]) and why an event was emitted
//! ([`EventReason`]): closed sets, spelled in the JSON and the counters exactly as the
//! snake-case keys of INTERFACES.md (`non_finite`, `clock_jump`, ...).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Why an input sample was refused: the counter key of [`super::Counters`] and the
/// `reason` of the `data_quality` event that reports it. Ordered, hashed and
/// borrowed as its key (`Borrow<str>`), so a map keyed by reasons lists them as the
/// string-keyed JSON does and is indexed by key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RejectReason {
    /// A number is NaN or infinite where a finite value is required.
    NonFinite,
    /// A number is outside its credible range (amplitude, speed, oil temperature).
    OutOfRange,
    /// The machine is not configured (and unconfigured machines are not accepted).
    UnknownMachine,
    /// The probe is not configured for its (configured) machine.
    UnknownProbe,
    /// An unconfigured machine beyond the bound, or with an invalid id.
    TooManyMachines,
    /// A learnt probe beyond the bound of its machine, or with an invalid id.
    TooManyProbes,
    /// The stamp repeats the probe's previous one.
    Duplicate,
    /// Older than the probe's open history bin.
    OutOfOrder,
    /// Shell: the payload is larger than the configured limit.
    TooLarge,
    /// Shell: not parseable JSON or CDR, or a field is missing or has the wrong type.
    Malformed,
    /// Shell: an id is empty, too long or not allowed in a key.
    BadId,
    /// Shell: the payload names another machine or probe than its key or topic.
    KeyMismatch,
    /// Shell: the payload's encoding is neither JSON nor CDR.
    UnsupportedEncoding,
    /// Shell: a live sample stamped further ahead of the daemon's wall clock than the
    /// configured tolerance (it never moves the Monitor's time).
    FutureStamp,
    /// Shell or replay: a stamp outside any plausible time (before 1970, or in replay
    /// after 2100).
    BadStamp,
}

impl RejectReason {
    /// Every reason, in declaration order.
    pub const ALL: [RejectReason; 15] = [
        RejectReason::NonFinite,
        RejectReason::OutOfRange,
        RejectReason::UnknownMachine,
        RejectReason::UnknownProbe,
        RejectReason::TooManyMachines,
        RejectReason::TooManyProbes,
        RejectReason::Duplicate,
        RejectReason::OutOfOrder,
        RejectReason::TooLarge,
        RejectReason::Malformed,
        RejectReason::BadId,
        RejectReason::KeyMismatch,
        RejectReason::UnsupportedEncoding,
        RejectReason::FutureStamp,
        RejectReason::BadStamp,
    ];

    /// The snake-case key (counters, JSON `reason`).
    pub fn as_str(self) -> &'static str {
        match self {
            RejectReason::NonFinite => "non_finite",
            RejectReason::OutOfRange => "out_of_range",
            RejectReason::UnknownMachine => "unknown_machine",
            RejectReason::UnknownProbe => "unknown_probe",
            RejectReason::TooManyMachines => "too_many_machines",
            RejectReason::TooManyProbes => "too_many_probes",
            RejectReason::Duplicate => "duplicate",
            RejectReason::OutOfOrder => "out_of_order",
            RejectReason::TooLarge => "too_large",
            RejectReason::Malformed => "malformed",
            RejectReason::BadId => "bad_id",
            RejectReason::KeyMismatch => "key_mismatch",
            RejectReason::UnsupportedEncoding => "unsupported_encoding",
            RejectReason::FutureStamp => "future_stamp",
            RejectReason::BadStamp => "bad_stamp",
        }
    }
}

impl PartialOrd for RejectReason {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for RejectReason {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.as_str().cmp(other.as_str())
    }
}

impl std::hash::Hash for RejectReason {
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        self.as_str().hash(h)
    }
}

impl std::borrow::Borrow<str> for RejectReason {
    fn borrow(&self) -> &str {
        self.as_str()
    }
}

impl fmt::Display for RejectReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A key that names no reason (one sentence, naming the key).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0:?} is not a known reason key.")]
pub struct UnknownReason(pub String);

impl FromStr for RejectReason {
    type Err = UnknownReason;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RejectReason::ALL
            .into_iter()
            .find(|r| r.as_str() == s)
            .ok_or_else(|| UnknownReason(s.to_string()))
    }
}

/// Why an event was emitted (the `reason` field of every event).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EventReason {
    /// The level changed.
    Level,
    /// An acknowledged alarm worsened.
    Realarm,
    /// The operator acknowledged the alarm.
    Acknowledged,
    /// The model's stability verdict at the operating point changed.
    Advisory,
    /// The finding changed materially while at watch or above (no level change).
    Diagnosis,
    /// The daemon's alarm management announces a still-active alarm again: its shelf
    /// expired or was lifted, its machine or probe returned to service, or the machine
    /// state no longer suppresses it (never emitted by the Monitor).
    Reannounced,
    /// A probe stopped delivering samples.
    StaleProbe,
    /// A stale probe delivers samples again.
    ProbeResumed,
    /// A probe's clock went back for good; its machine's time line restarted.
    ClockJump,
    /// The rotor model could not predict the thermal eigenvalue.
    ModelError,
    /// The 1X vector changed (a step or a drift), not as a spiral.
    VectorChange,
    /// Sensor validation found a probe implausible (frozen, dead, spikes, a jump its
    /// bearing partner does not show); it is left out of the fit.
    ProbeSuspect,
    /// A suspect probe delivers plausible samples again; it is back in the fit.
    ProbeHealthy,
    /// Input was rejected, for this reason.
    Rejected(RejectReason),
}

impl EventReason {
    /// The snake-case spelling (JSON `reason`).
    pub fn as_str(self) -> &'static str {
        match self {
            EventReason::Level => "level",
            EventReason::Realarm => "realarm",
            EventReason::Acknowledged => "acknowledged",
            EventReason::Advisory => "advisory",
            EventReason::Diagnosis => "diagnosis",
            EventReason::Reannounced => "reannounced",
            EventReason::StaleProbe => "stale_probe",
            EventReason::ProbeResumed => "probe_resumed",
            EventReason::ClockJump => "clock_jump",
            EventReason::ModelError => "model_error",
            EventReason::VectorChange => "vector_change",
            EventReason::ProbeSuspect => "probe_suspect",
            EventReason::ProbeHealthy => "probe_healthy",
            EventReason::Rejected(r) => r.as_str(),
        }
    }
}

impl fmt::Display for EventReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for EventReason {
    type Err = UnknownReason;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s {
            "level" => EventReason::Level,
            "realarm" => EventReason::Realarm,
            "acknowledged" => EventReason::Acknowledged,
            "advisory" => EventReason::Advisory,
            "diagnosis" => EventReason::Diagnosis,
            "reannounced" => EventReason::Reannounced,
            "stale_probe" => EventReason::StaleProbe,
            "probe_resumed" => EventReason::ProbeResumed,
            "clock_jump" => EventReason::ClockJump,
            "model_error" => EventReason::ModelError,
            "vector_change" => EventReason::VectorChange,
            "probe_suspect" => EventReason::ProbeSuspect,
            "probe_healthy" => EventReason::ProbeHealthy,
            other => EventReason::Rejected(other.parse()?),
        })
    }
}

impl From<RejectReason> for EventReason {
    fn from(r: RejectReason) -> Self {
        EventReason::Rejected(r)
    }
}

macro_rules! serde_as_str {
    ($t:ty) => {
        impl Serialize for $t {
            fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.as_str())
            }
        }
        impl<'de> Deserialize<'de> for $t {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = String::deserialize(d)?;
                s.parse().map_err(serde::de::Error::custom)
            }
        }
    };
}

serde_as_str!(RejectReason);
serde_as_str!(EventReason);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_reason_reads_back_from_its_key() {
        for r in RejectReason::ALL {
            assert_eq!(r.as_str().parse::<RejectReason>(), Ok(r));
            let e = EventReason::Rejected(r);
            assert_eq!(e.as_str().parse::<EventReason>(), Ok(e));
            assert_eq!(serde_json::to_string(&e).unwrap(), format!("\"{r}\""));
        }
        for e in [
            EventReason::Level,
            EventReason::Realarm,
            EventReason::Acknowledged,
            EventReason::Advisory,
            EventReason::Diagnosis,
            EventReason::Reannounced,
            EventReason::StaleProbe,
            EventReason::ProbeResumed,
            EventReason::ClockJump,
            EventReason::ModelError,
            EventReason::ProbeSuspect,
            EventReason::ProbeHealthy,
        ] {
            let json = serde_json::to_string(&e).unwrap();
            assert_eq!(serde_json::from_str::<EventReason>(&json).unwrap(), e);
        }
        let bad = "bogus".parse::<EventReason>().unwrap_err();
        assert_eq!(bad.to_string(), "\"bogus\" is not a known reason key.");
    }
}
