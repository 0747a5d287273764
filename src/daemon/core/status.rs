//! The status content: one JSON object per watched machine (the Monitor's status, the
//! machine's counters, its alarm summary `alarms`, the daemon's counters with the
//! Monitor's totals, how the state started and the alarm counts `alarm_summary`, the
//! fleet fields), as published on `<prefix>/<machine>/status` and
//! answered by its queryable; and the one-line summary systemd shows.

use std::sync::atomic::Ordering;

use super::super::transport::StatusReport;

impl super::Core {
    /// The status of every watched machine.
    pub fn statuses(&self) -> Vec<StatusReport> {
        let mut daemon = self.counters.to_json();
        if let Some(o) = daemon.as_object_mut() {
            // Every sample the Monitor did not take, whatever machine it named (also
            // those for unknown machines, which no machine's counters show).
            let mc = self.monitor.counters();
            o.insert("monitor_accepted".into(), mc.accepted.into());
            o.insert("monitor_rejected".into(), mc.rejected.into());
            o.insert(
                "monitor_rejected_by_reason".into(),
                serde_json::to_value(&mc.rejected_by_reason).unwrap_or_default(),
            );
            if let Some(st) = self.state_report.as_object() {
                for (k, v) in st {
                    o.insert(k.clone(), v.clone());
                }
            }
        }
        let statuses = self.monitor.statuses();
        let summaries: Vec<crate::alarm::Summary> = statuses
            .iter()
            .map(|st| self.alarms.summary(&st.machine, st.level, st.acknowledged))
            .collect();
        if let Some(o) = daemon.as_object_mut() {
            let mut counts = crate::alarm::Counts::default();
            for s in &summaries {
                counts.add(s);
            }
            counts.journal_entries = self.alarms.journal().len() as u64;
            counts.journal_dropped = self.alarms.journal().dropped();
            o.insert(
                "alarm_summary".into(),
                serde_json::to_value(&counts).unwrap_or_default(),
            );
        }
        statuses
            .iter()
            .zip(&summaries)
            .filter_map(|(st, summary)| {
                let mut json = serde_json::to_value(st).ok()?;
                let machine = st.machine.clone();
                if let Some(o) = json.as_object_mut() {
                    if let Some(c) = self.monitor.machine_counters(&machine) {
                        o.insert("counters".into(), serde_json::to_value(c).ok()?);
                    }
                    o.insert("alarms".into(), serde_json::to_value(summary).ok()?);
                    o.insert("daemon".into(), daemon.clone());
                    o.extend(self.fleet.status_fields());
                }
                Some(StatusReport { machine, json })
            })
            .collect()
    }

    /// The one-line summary of `reports` (systemd's STATUS=).
    pub fn status_line(&self, reports: &[StatusReport]) -> String {
        let levels: Vec<String> = reports
            .iter()
            .map(|r| {
                format!(
                    "{}={}",
                    r.machine,
                    r.json.get("level").and_then(|l| l.as_str()).unwrap_or("?")
                )
            })
            .collect();
        format!(
            "watching {} machine(s); {} samples in, {} rejected payloads; {}",
            reports.len(),
            self.counters.samples_in.load(Ordering::Relaxed),
            self.counters.payloads_rejected.load(Ordering::Relaxed),
            levels.join(" ")
        )
    }
}

#[cfg(test)]
mod tests {
    use std::time::Instant;

    use super::super::tests::{WALL, at, core};
    use crate::daemon::transport::{Inbound, Rejection};
    use crate::monitor::RejectReason;

    #[test]
    fn every_watched_machine_has_its_status_with_the_daemon_and_fleet_fields() {
        let mut c = core();
        let t0 = Instant::now();
        let m = c.cfg().machine_ids()[0].clone();
        for reason in [
            RejectReason::Malformed,
            RejectReason::Malformed,
            RejectReason::TooLarge,
        ] {
            c.input(
                Inbound::Rejected(Rejection {
                    stamp_ns: Some(WALL),
                    machine: Some(m.clone()),
                    probe: None,
                    reason,
                    detail: String::new(),
                }),
                at(t0, 0.0),
            );
        }
        let st = c.statuses();
        assert_eq!(st.len(), c.cfg().machine_ids().len());
        let j = &st.iter().find(|r| r.machine == m).unwrap().json;
        assert_eq!(j["machine"], m.as_str());
        // The reasons as their keys, in key order (the JSON of string-keyed maps).
        assert_eq!(
            serde_json::to_string(&j["counters"]["rejected_by_reason"]).unwrap(),
            r#"{"malformed":2,"too_large":1}"#
        );
        let d = &j["daemon"];
        assert_eq!(d["monitor_rejected"], 3);
        assert_eq!(d["monitor_rejected_by_reason"]["malformed"], 2);
        assert_eq!(d["state_restored"], false);
        assert!(d["payloads_in"].is_u64() && d["acks_rate_limited"].is_u64());
        for k in c.fleet.status_fields().keys() {
            assert!(j.get(k).is_some(), "fleet field {k}");
        }
        let line = c.status_line(&st);
        assert!(
            line.starts_with(&format!("watching {} machine(s); 0 samples in", st.len())),
            "{line}"
        );
        assert!(line.contains(&format!("{m}=")), "{line}");
    }
}
