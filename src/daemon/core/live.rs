//! What the live report of a machine remembers besides the Monitor: its recent level
//! changes and events, bounded.

use std::collections::VecDeque;

use crate::monitor::event::{Event, Level};
use crate::report::ReportData;
use crate::sample::StampNs;

/// Level changes kept per machine for the live report's timeline.
const LIVE_LEVELS: usize = 1000;
/// Events listed per machine in the live report.
const LIVE_EVENTS: usize = 50;

/// Level changes and events kept per machine for the live report (bounded).
#[derive(Debug, Default)]
pub struct LiveLog {
    levels: VecDeque<(StampNs, Level)>,
    events: VecDeque<Event>,
    event_count: u64,
}

impl LiveLog {
    /// Notes an event: its level when it changed (or is the first), the event itself.
    pub fn push(&mut self, e: &Event) {
        if e.level != e.previous_level || self.levels.is_empty() {
            if self.levels.len() >= LIVE_LEVELS {
                self.levels.pop_front();
            }
            self.levels.push_back((e.stamp_ns, e.level));
        }
        if self.events.len() >= LIVE_EVENTS {
            self.events.pop_front();
        }
        self.events.push_back(e.clone());
        self.event_count += 1;
    }
}

impl super::Core {
    /// What the live report of every machine the Monitor knows shows: the history bins
    /// the fit sees, the fitted spiral, the alert and danger limits, the recent level
    /// changes and events; (machine, data, page title). Copied here (under the shell's
    /// lock); the shell renders the pages outside it.
    pub fn report_data(&self) -> Vec<(String, ReportData, String)> {
        self.monitor
            .statuses()
            .iter()
            .map(|st| {
                let name = st.machine.as_str();
                let log = self.live.get(name);
                let (mut r, title) = crate::report::live_data(
                    &self.monitor,
                    st,
                    log.map(|l| l.levels.iter().copied().collect())
                        .unwrap_or_default(),
                    log.map(|l| l.events.iter().cloned().collect())
                        .unwrap_or_default(),
                    log.map_or(0, |l| l.event_count),
                );
                if let Some(m) = r.machines.get_mut(name) {
                    m.alarms = Some(self.alarms.summary(name, st.level, st.acknowledged));
                }
                (name.to_string(), r, title)
            })
            .collect()
    }
}
