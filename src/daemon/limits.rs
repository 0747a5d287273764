//! Bounds on what peers can make the daemon log and do: log lines clipped to a length
//! and rate-limited per machine ([`LogLimiter`]), acknowledgements rate-limited per
//! machine ([`AckLimiter`]). Every table here is bounded in its number of keys, so a
//! flood of made-up machine names costs a fixed amount of memory.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// Longest text from the wire (ids, reasons, `by`) put in one log field, characters;
/// longer text is cut and marked with `...`.
pub const LOG_FIELD_CHARS: usize = 200;

/// Log lines per machine (and kind of line) in one [`LOG_WINDOW`]; the rest are
/// counted and summed up in one line when the window ends.
pub const LOG_LINES_PER_WINDOW: u32 = 20;

/// The window of [`LOG_LINES_PER_WINDOW`].
pub const LOG_WINDOW: Duration = Duration::from_secs(60);

/// Machines tracked by name in a limiter; further names share one bucket.
pub const LIMITER_KEYS: usize = 256;

/// Acknowledgements taken per machine in a burst; then one per [`ACK_REFILL`].
pub const ACK_BURST: f64 = 5.0;

/// One acknowledgement token comes back per this interval.
pub const ACK_REFILL: Duration = Duration::from_secs(1);

/// Largest acknowledgement body read, bytes (`{"by": ..., "stamp_ns": ...}` needs far
/// less); a larger one is refused and counted.
pub const MAX_ACK_BYTES: usize = 4096;

/// Longest `by` (who acknowledged) kept, characters.
pub const MAX_BY_CHARS: usize = 64;

/// Longest acknowledgement comment kept, characters.
pub const MAX_COMMENT_CHARS: usize = 500;

/// Largest published warning a standby reads to learn which events the leader has
/// published, bytes (an event's JSON is a few KiB).
pub const MAX_WARNING_BYTES: usize = 256 * 1024;

/// `s` cut to at most `max` characters (`...` marks the cut), control characters
/// replaced, so one field of a log line stays short and on one line.
pub fn clip(s: &str, max: usize) -> String {
    let mut out: String = s
        .chars()
        .take(max)
        .map(|c| if c.is_control() { '\u{FFFD}' } else { c })
        .collect();
    if s.chars().nth(max).is_some() {
        out.push_str("...");
    }
    out
}

/// The bucket of a key: the key itself while there is room, else one shared bucket.
fn bucket<'a, V>(map: &HashMap<String, V>, key: &'a str) -> &'a str {
    if map.contains_key(key) || map.len() < LIMITER_KEYS {
        key
    } else {
        "(other machines)"
    }
}

#[derive(Debug)]
struct Window {
    start: Instant,
    lines: u32,
    suppressed: u64,
}

/// Per-key rate limit of log lines: at most [`LOG_LINES_PER_WINDOW`] per key in each
/// [`LOG_WINDOW`].
#[derive(Debug, Default)]
pub struct LogLimiter {
    windows: HashMap<String, Window>,
}

/// What to do with one log line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogVerdict {
    /// Log it; `suppressed_before` lines of this key were dropped in the window that
    /// just ended (say so in the line).
    Log {
        /// Lines of this key not logged in the previous window.
        suppressed_before: u64,
    },
    /// Do not log it (counted).
    Suppress,
}

impl LogLimiter {
    /// Whether a line for `key` may be logged at `now`.
    pub fn check_at(&mut self, key: &str, now: Instant) -> LogVerdict {
        let k = bucket(&self.windows, key).to_string();
        let w = self.windows.entry(k).or_insert(Window {
            start: now,
            lines: 0,
            suppressed: 0,
        });
        let mut before = 0;
        if now.duration_since(w.start) >= LOG_WINDOW {
            before = w.suppressed;
            *w = Window {
                start: now,
                lines: 0,
                suppressed: 0,
            };
        }
        if w.lines < LOG_LINES_PER_WINDOW {
            w.lines += 1;
            LogVerdict::Log {
                suppressed_before: before,
            }
        } else {
            w.suppressed += 1;
            LogVerdict::Suppress
        }
    }
}

/// Per-machine token bucket of acknowledgements: [`ACK_BURST`] at once, then one per
/// [`ACK_REFILL`]; an ack flood costs one counter increment per ack beyond that.
#[derive(Debug, Default)]
pub struct AckLimiter {
    tokens: HashMap<String, (f64, Instant)>,
}

impl AckLimiter {
    /// Whether an acknowledgement for `machine` is taken at `now`.
    pub fn allow_at(&mut self, machine: &str, now: Instant) -> bool {
        let k = bucket(&self.tokens, machine).to_string();
        let (tokens, at) = self.tokens.entry(k).or_insert((ACK_BURST, now));
        let refill = now.duration_since(*at).as_secs_f64() / ACK_REFILL.as_secs_f64();
        *tokens = (*tokens + refill).min(ACK_BURST);
        *at = now;
        if *tokens >= 1.0 {
            *tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_cuts_and_flattens() {
        assert_eq!(clip("abc", 5), "abc");
        assert_eq!(clip("abcdef", 3), "abc...");
        assert_eq!(clip("a\nb", 5), "a\u{FFFD}b");
        assert_eq!(clip("ééé", 2), "éé...");
    }

    #[test]
    fn log_limiter_allows_a_window_per_key_then_reports_what_it_dropped() {
        let mut l = LogLimiter::default();
        let t = Instant::now();
        for _ in 0..LOG_LINES_PER_WINDOW {
            assert!(matches!(l.check_at("tg1", t), LogVerdict::Log { .. }));
        }
        for _ in 0..7 {
            assert_eq!(l.check_at("tg1", t), LogVerdict::Suppress);
        }
        // Another machine has its own window.
        assert!(matches!(l.check_at("tg2", t), LogVerdict::Log { .. }));
        assert_eq!(
            l.check_at("tg1", t + LOG_WINDOW),
            LogVerdict::Log {
                suppressed_before: 7
            }
        );
    }

    #[test]
    fn limiters_stay_bounded_under_a_flood_of_names() {
        let mut l = LogLimiter::default();
        let mut a = AckLimiter::default();
        let t = Instant::now();
        for i in 0..10_000 {
            l.check_at(&format!("m{i}"), t);
            a.allow_at(&format!("m{i}"), t);
        }
        assert!(l.windows.len() <= LIMITER_KEYS + 1);
        assert!(a.tokens.len() <= LIMITER_KEYS + 1);
    }

    #[test]
    fn acks_come_in_a_burst_then_at_the_refill_rate() {
        let mut a = AckLimiter::default();
        let t = Instant::now();
        let taken = (0..100).filter(|_| a.allow_at("tg1", t)).count();
        assert_eq!(taken, ACK_BURST as usize);
        assert!(!a.allow_at("tg1", t + ACK_REFILL / 2));
        assert!(a.allow_at("tg1", t + ACK_REFILL + ACK_REFILL / 2));
        assert!(a.allow_at("tg2", t), "another machine has its own bucket");
    }
}
