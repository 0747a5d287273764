//! The log records of the core: what happened, with its fields already clipped to
//! what the journal takes; the shell writes them with tracing ([`Log::write`]), tests
//! read them as values.
//!
//! Events are logged at the severity of what they announce: an annunciated warning
//! event (a spiral or model-advisory event at level warning) at WARN, an annunciated
//! alarm event at ERROR, every other event (data quality, vector changes, lower levels,
//! and events the alarm management held back: shelved, suppressed, out of service) at
//! INFO, with the kind spelt as in the JSON (`model_advisory`).

use std::path::PathBuf;

use tracing::{error, info, warn};

use super::super::limits::{LOG_FIELD_CHARS, clip};
use super::reload::RestartOnly;
use crate::monitor::RejectReason;
use crate::monitor::event::{Annunciation, Event, EventKind, Level};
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
        /// The operator's comment, clipped.
        comment: Option<String>,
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
        /// Event kind, as in the JSON (`model_advisory`).
        kind: EventKind,
        /// Why the alarm management did not annunciate it (None: annunciated).
        annunciation: Option<Annunciation>,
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
    /// An operator's alarm command took effect (or a shelf ran out).
    Alarm {
        /// Machine (a watched one).
        machine: String,
        /// What (the journal's `action`).
        action: &'static str,
        /// Who.
        operator: String,
        /// Probe, until when, why; clipped.
        detail: String,
    },
    /// An alarm command was refused.
    AlarmRefused {
        /// Machine, clipped.
        machine: String,
        /// Why, one sentence, clipped.
        why: String,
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
            kind: e.kind,
            annunciation: e.annunciation,
            suppressed_before,
            message: clip(&e.message, 4 * LOG_FIELD_CHARS),
        }
    }

    /// The severity an event is logged at (see the module docs).
    pub fn event_severity(
        kind: EventKind,
        level: Level,
        annunciation: Option<Annunciation>,
    ) -> tracing::Level {
        let level_event = matches!(kind, EventKind::Spiral | EventKind::ModelAdvisory);
        match (level_event && annunciation.is_none(), level) {
            (true, Level::Alarm) => tracing::Level::ERROR,
            (true, Level::Warning) => tracing::Level::WARN,
            _ => tracing::Level::INFO,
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
                comment,
                stamp_ns,
                suppressed_before,
            } => info!(
                machine = %machine, by = %by, comment = comment.as_deref().unwrap_or(""),
                stamp_ns = *stamp_ns, suppressed_before = *suppressed_before,
                "alarm acknowledged"
            ),
            Log::Event {
                machine,
                level,
                previous,
                kind,
                annunciation,
                suppressed_before,
                message,
            } => {
                let severity = Self::event_severity(*kind, *level, *annunciation);
                let annunciation = annunciation.map_or("annunciated", |a| a.as_str());
                macro_rules! event_line {
                    ($mac:ident) => {
                        $mac!(
                            machine = %machine,
                            level = level.as_str(),
                            previous = previous.as_str(),
                            kind = %kind.as_str(),
                            annunciation = %annunciation,
                            suppressed_before = *suppressed_before,
                            "{message}"
                        )
                    };
                }
                match severity {
                    tracing::Level::ERROR => event_line!(error),
                    tracing::Level::WARN => event_line!(warn),
                    _ => event_line!(info),
                }
            }
            Log::Alarm {
                machine,
                action,
                operator,
                detail,
            } => info!(
                machine = %machine, action = *action, operator = %operator,
                "alarm {}: {detail}", action.replace('_', " ")
            ),
            Log::AlarmRefused { machine, why } => {
                warn!(machine = %machine, "alarm command refused: {why}")
            }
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

#[cfg(test)]
mod tests {
    use std::sync::{Arc, Mutex};

    use tracing_subscriber::layer::SubscriberExt;

    use super::*;
    use crate::daemon::logging::format_layer;

    /// A writer into a shared buffer.
    #[derive(Clone, Default)]
    struct Buf(Arc<Mutex<Vec<u8>>>);

    impl std::io::Write for Buf {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn event(kind: EventKind, level: Level, annunciation: Option<Annunciation>) -> Log {
        Log::Event {
            machine: "tg1".into(),
            level,
            previous: Level::Normal,
            kind,
            annunciation,
            suppressed_before: 0,
            message: format!("{} at {}", kind.as_str(), level.as_str()),
        }
    }

    /// The lines the daemon's format writes for `logs`, plain or for journald.
    fn lines(logs: &[Log], journald: bool) -> Vec<String> {
        let buf = Buf::default();
        let w = buf.clone();
        let sub =
            tracing_subscriber::registry().with(format_layer(move || w.clone(), journald, false));
        tracing::subscriber::with_default(sub, || {
            for l in logs {
                l.write();
            }
        });
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        text.lines().map(str::to_string).collect()
    }

    #[test]
    fn warnings_at_warn_alarms_at_error_the_rest_at_info_with_the_json_kind() {
        let logs = [
            event(EventKind::Spiral, Level::Alarm, None),
            event(EventKind::ModelAdvisory, Level::Warning, None),
            event(EventKind::ModelAdvisory, Level::Watch, None),
            event(EventKind::DataQuality, Level::Alarm, None),
            event(EventKind::Spiral, Level::Alarm, Some(Annunciation::Shelved)),
        ];
        let expect = [
            ("ERROR", 3, "kind=spiral", "annunciation=annunciated"),
            ("WARN", 4, "kind=model_advisory", "annunciation=annunciated"),
            ("INFO", 6, "kind=model_advisory", "level=\"watch\""),
            ("INFO", 6, "kind=data_quality", "level=\"alarm\""),
            ("INFO", 6, "kind=spiral", "annunciation=shelved"),
        ];
        for journald in [false, true] {
            let got = lines(&logs, journald);
            assert_eq!(got.len(), expect.len(), "{got:?}");
            for (line, (word, prio, kind, field)) in got.iter().zip(expect) {
                let head = if journald {
                    // journald: the priority prefix, no time stamp.
                    let rest = line
                        .strip_prefix(&format!("<{prio}>"))
                        .unwrap_or_else(|| panic!("{line}"));
                    rest.trim_start()
                } else {
                    // Plain: an RFC 3339 time stamp first.
                    let (stamp, rest) = line.split_once(' ').unwrap();
                    assert!(stamp.ends_with('Z') && stamp.contains('T'), "{line}");
                    rest.trim_start()
                };
                assert!(head.starts_with(word), "{line}");
                assert!(line.contains(kind), "{line}");
                assert!(line.contains(field), "{line}");
                assert!(!line.contains("ModelAdvisory") && !line.contains("DataQuality"));
            }
        }
    }
}
