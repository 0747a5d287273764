//! The log records of the core: what happened, with its fields already clipped to
//! what the journal takes; the shell writes them with tracing ([`Log::write`]), tests
//! read them as values.

use std::path::PathBuf;

use tracing::{error, info, warn};

use super::super::limits::{LOG_FIELD_CHARS, clip};
use super::reload::RestartOnly;
use crate::monitor::RejectReason;
use crate::monitor::event::{Event, Level};
use crate::sample::StampNs;

/// One log record of the core.
#[derive(Debug, Clone, PartialEq)]
pub enum Log {
    /// An input was refused (rate-limited per machine).
    Rejected {
        /// Machine, clipped (`?` when unknown).
        machine: String,
        /// Probe or bearing, clipped (`?` when unknown).
        probe: String,
        /// Lines of this kind dropped in the previous window.
        suppressed_before: u64,
        /// Why.
        reason: RejectReason,
        /// What is wrong, clipped.
        detail: String,
    },
    /// An acknowledgement for a machine this daemon does not watch.
    AckUnwatched {
        /// Machine, clipped.
        machine: String,
        /// Lines of this kind dropped in the previous window.
        suppressed_before: u64,
    },
    /// An alarm was acknowledged.
    Acknowledged {
        /// Machine (a watched one).
        machine: String,
        /// Who, clipped (`?` when not said).
        by: String,
        /// Stamp of the acknowledgement, ns.
        stamp_ns: StampNs,
        /// Lines of this kind dropped in the previous window.
        suppressed_before: u64,
    },
    /// An event of the Monitor.
    Event {
        /// Machine, clipped.
        machine: String,
        /// Level after the event.
        level: Level,
        /// Level before it.
        previous: Level,
        /// Event kind, as its debug name.
        kind: String,
        /// Lines of this kind dropped in the previous window.
        suppressed_before: u64,
        /// The event's message, clipped.
        message: String,
    },
    /// A reload whose state does not fit the new machines: the running config stays.
    ReloadRejected {
        /// The config file.
        path: PathBuf,
        /// Why the state does not fit.
        why: String,
    },
    /// A setting a reload changed that only a restart applies.
    RestartOnly {
        /// Which.
        what: RestartOnly,
        /// The config file.
        path: PathBuf,
    },
    /// The input scope changed: the subscriptions are re-declared.
    ScopeChanged {
        /// The new partition.
        partition: Vec<String>,
    },
    /// Input resumed after a restore: the span not seen (super::super::restore).
    Resumed {
        /// The sentence saying it.
        message: String,
    },
    /// A reload took effect.
    Reloaded {
        /// The config file.
        path: PathBuf,
        /// The machines configured now.
        machines: Vec<String>,
    },
}

impl Log {
    /// The record of an event.
    pub fn event(e: &Event, suppressed_before: u64) -> Log {
        Log::Event {
            machine: clip(&e.machine, LOG_FIELD_CHARS),
            level: e.level,
            previous: e.previous_level,
            kind: format!("{:?}", e.kind),
            suppressed_before,
            message: clip(&e.message, 4 * LOG_FIELD_CHARS),
        }
    }

    /// Writes the record with tracing.
    pub fn write(&self) {
        match self {
            Log::Rejected {
                machine,
                probe,
                suppressed_before,
                reason,
                detail,
            } => warn!(
                machine = %machine, probe = %probe, suppressed_before = *suppressed_before,
                "input rejected: {reason}: {detail}"
            ),
            Log::AckUnwatched {
                machine,
                suppressed_before,
            } => warn!(
                machine = %machine, suppressed_before = *suppressed_before,
                "acknowledgement for a machine this daemon does not watch: ignored"
            ),
            Log::Acknowledged {
                machine,
                by,
                stamp_ns,
                suppressed_before,
            } => info!(
                machine = %machine, by = %by, stamp_ns = *stamp_ns,
                suppressed_before = *suppressed_before, "alarm acknowledged"
            ),
            Log::Event {
                machine,
                level,
                previous,
                kind,
                suppressed_before,
                message,
            } => info!(
                machine = %machine,
                level = level.as_str(),
                previous = previous.as_str(),
                kind = %kind,
                suppressed_before = *suppressed_before,
                "{message}"
            ),
            Log::ReloadRejected { path, why } => error!(
                "reload rejected: {}: the running state does not fit the new machines: {why} The running configuration stays in force.",
                path.display()
            ),
            Log::RestartOnly { what, path } => warn!("{}", what.message(path)),
            Log::ScopeChanged { partition } => {
                info!(partition = ?partition, "input scope changed: re-declaring the subscriptions")
            }
            Log::Resumed { message } => warn!("{message}"),
            Log::Reloaded { path, machines } => {
                info!(config = %path.display(), machines = ?machines, "configuration reloaded")
            }
        }
    }
}
