//! Trace time: the Monitor measures time in nanoseconds since the Unix epoch (the
//! samples' own stamps) and reasons in seconds; these are the two conversions.

const NS: f64 = 1e-9;

/// Nanoseconds to seconds.
pub(super) fn secs(ns: i64) -> f64 {
    ns as f64 * NS
}

/// Seconds to nanoseconds, rounded.
pub(super) fn to_ns(s: f64) -> i64 {
    (s * 1e9).round() as i64
}
