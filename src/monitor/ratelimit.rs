//! The data-quality rate limit: per machine and notice key, when the last notice went
//! out, so that a persistent fault is told once per interval, not once per sample.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::sample::StampNs;

/// When each data-quality key last gave an event, ns.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct RateLimit(BTreeMap<String, StampNs>);

impl RateLimit {
    /// Whether an event for `key` is due at `stamp` (then noted as given): none within
    /// `interval_ns` before it (a stamp before the last one is always due).
    pub(super) fn due(&mut self, key: &str, stamp: StampNs, interval_ns: i64) -> bool {
        if let Some(&last) = self.0.get(key)
            && stamp >= last
            && stamp.saturating_sub(last) < interval_ns
        {
            return false;
        }
        self.0.insert(key.to_string(), stamp);
        true
    }
}
