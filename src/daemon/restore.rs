//! What a restart did not see, said once: the daemon that restores a snapshot (and
//! replays its journal) knows the newest stamp it has; the first live sample after the
//! restart tells where input resumed. Between the two, samples were not seen: the gap
//! is logged, shown in the status (`state_gap`), and the Monitor judges stale probes
//! from the resumption on ([`crate::monitor::Monitor::resume_at`]), not across the gap.

use crate::sample::StampNs;

/// A restore waiting for its first live sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Resume {
    /// Newest stamp the restored state (snapshot and journal) holds, ns (None: it holds
    /// no sample).
    pub before_ns: Option<StampNs>,
}

/// The span a restart did not see.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Gap {
    /// Newest stamp before the restart, ns.
    pub from_ns: Option<StampNs>,
    /// First live stamp after it, ns.
    pub to_ns: StampNs,
}

/// A stamp as UTC text (RFC 3339, ms), or the raw ns when out of chrono's range.
pub fn utc(ns: StampNs) -> String {
    chrono::DateTime::from_timestamp_nanos(ns)
        .format("%Y-%m-%dT%H:%M:%S%.3fZ")
        .to_string()
}

impl Resume {
    /// The gap once input resumes at `first_ns`.
    pub fn resumed(self, first_ns: StampNs) -> Gap {
        Gap {
            from_ns: self.before_ns,
            to_ns: first_ns,
        }
    }
}

impl Gap {
    /// Seconds not seen (0 when input resumed at or before the restored state's end).
    pub fn seconds(&self) -> f64 {
        self.from_ns
            .map_or(0.0, |f| (self.to_ns.saturating_sub(f)).max(0) as f64 / 1e9)
    }

    /// One sentence for the log and the status.
    pub fn sentence(&self) -> String {
        match self.from_ns {
            Some(f) => format!(
                "input resumed after the restart: samples between {} and {} ({:.0} s) were not seen; stale probes are judged from {}.",
                utc(f),
                utc(self.to_ns),
                self.seconds(),
                utc(self.to_ns)
            ),
            None => format!(
                "input resumed after the restart at {}; the restored state held no sample.",
                utc(self.to_ns)
            ),
        }
    }

    /// The status field `state_gap`.
    pub fn json(&self) -> serde_json::Value {
        serde_json::json!({
            "from_ns": self.from_ns,
            "to_ns": self.to_ns,
            "seconds": self.seconds(),
            "message": self.sentence(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_gap_names_both_ends() {
        let t = 1_765_584_000_000_000_000;
        let g = Resume { before_ns: Some(t) }.resumed(t + 3_720_000_000_000);
        assert_eq!(g.seconds(), 3720.0);
        assert_eq!(
            g.sentence(),
            "input resumed after the restart: samples between 2025-12-13T00:00:00.000Z and 2025-12-13T01:02:00.000Z (3720 s) were not seen; stale probes are judged from 2025-12-13T01:02:00.000Z."
        );
        assert_eq!(g.json()["seconds"], 3720.0);
    }
}
