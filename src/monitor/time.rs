//! Trace time: the Monitor measures time in nanoseconds since the Unix epoch (the
//! samples' own stamps) and reasons in seconds; these are the two conversions,
//! and the evaluation grid in trace time.

use crate::sample::StampNs;

const NS: f64 = 1e-9;

/// Nanoseconds to seconds.
pub(super) fn secs(ns: i64) -> f64 {
    ns as f64 * NS
}

/// Seconds to nanoseconds, rounded.
pub(super) fn to_ns(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// Whether an evaluation is due at `stamp`, the last one having been at `last`: the
/// sample is the first of a new grid interval (or the clock went back).
pub(super) fn evaluation_due(last: Option<StampNs>, stamp: StampNs, interval_s: f64) -> bool {
    let Some(t) = last else {
        return true;
    };
    let step = to_ns(interval_s).max(1);
    stamp < t || stamp.div_euclid(step) > t.div_euclid(step)
}
