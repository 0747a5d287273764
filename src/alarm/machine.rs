//! The alarm state of one machine besides its level (which the Monitor keeps): its
//! shelf, whether it or some of its probes are out of service, the machine state that
//! may suppress it, the last acknowledgement, and the latest level event (announced
//! again when the alarm is still active after a shelf, an out-of-service or a
//! suppression ends). The persisted part is serde; the machine state is re-learnt
//! from the Monitor.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::monitor::event::{Event, EventKind};
use crate::monitor::run_state::RunState;
use crate::physics::{Annunciation, Level};
use crate::sample::StampNs;

/// A shelf: the machine's alarm is not annunciated until `until_ns`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Shelf {
    /// Since when, the daemon's time, ns.
    pub since_ns: StampNs,
    /// Until when, the daemon's time, ns.
    pub until_ns: StampNs,
    /// Who shelved it.
    pub operator: String,
    /// Why.
    pub reason: String,
}

/// An out-of-service hold on a machine or a probe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hold {
    /// Since when, the daemon's time, ns.
    pub since_ns: StampNs,
    /// Who took it out of service.
    pub operator: String,
    /// Why.
    pub reason: String,
}

/// The latest acknowledgement of a machine's alarm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ack {
    /// When, the daemon's time, ns.
    pub stamp_ns: StampNs,
    /// Who (`?` when an old-style acknowledgement named nobody).
    pub operator: String,
    /// The operator's comment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub comment: Option<String>,
}

/// One machine's alarm management state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MachineAlarm {
    /// The shelf, while shelved.
    #[serde(default)]
    pub shelf: Option<Shelf>,
    /// The machine is out of service.
    #[serde(default)]
    pub out_of_service: Option<Hold>,
    /// Probes out of service.
    #[serde(default)]
    pub probes_out_of_service: BTreeMap<String, Hold>,
    /// The latest acknowledgement.
    #[serde(default)]
    pub last_ack: Option<Ack>,
    /// The latest level event (spiral or model advisory), announced again on release.
    #[serde(default)]
    pub last_event: Option<Event>,
    /// The machine state the Monitor reports (not persisted: re-learnt).
    #[serde(skip)]
    pub run_state: Option<RunState>,
}

/// Whether an event is about the machine's level (the alarm that is shelved and
/// suppressed): spiral findings and the model's advisories.
pub fn is_level_event(e: &Event) -> bool {
    matches!(e.kind, EventKind::Spiral | EventKind::ModelAdvisory)
}

/// Whether an alarm at `level` is active: warning and alarm are; watch is advisory.
pub fn is_active(level: Level) -> bool {
    level >= Level::Warning
}

impl MachineAlarm {
    /// The machine state that suppresses the alarm now (run-up, coast-down, slow
    /// roll), if any.
    pub fn suppressed_by(&self) -> Option<RunState> {
        self.run_state.filter(|s| suppresses(*s))
    }

    /// Why the machine's level alarm is not annunciated now (None: it is): out of
    /// service, then shelved, then suppressed.
    pub fn standing(&self) -> Option<Annunciation> {
        if self.out_of_service.is_some() {
            Some(Annunciation::OutOfService)
        } else if self.shelf.is_some() {
            Some(Annunciation::Shelved)
        } else if self.suppressed_by().is_some() {
            Some(Annunciation::Suppressed)
        } else {
            None
        }
    }

    /// Why `e` is not annunciated (None: it is). A machine out of service holds back
    /// every event; an event resting only on probes out of service is held back too;
    /// shelving and suppression hold back the level events.
    pub fn annunciation(&self, e: &Event) -> Option<Annunciation> {
        if self.out_of_service.is_some() {
            return Some(Annunciation::OutOfService);
        }
        if !e.probes.is_empty()
            && e.probes
                .iter()
                .all(|p| self.probes_out_of_service.contains_key(p))
        {
            return Some(Annunciation::OutOfService);
        }
        if !is_level_event(e) {
            return None;
        }
        self.standing()
    }
}

/// Whether a machine state suppresses the spiral alarm: in a run-up, a coast-down and
/// slow roll the 1X vector follows the speed (resonances, runout), not the thermal bow.
pub fn suppresses(s: RunState) -> bool {
    matches!(
        s,
        RunState::RunUp | RunState::CoastDown | RunState::SlowRoll
    )
}
