//! The daemon's one clock. Everything that needs the time asks it: the shell stamps
//! each call into the core with it ([`Now`]), the standby group stamps
//! its leadership claims with it. Tests and benchmarks may give the daemon another
//! ([`super::shell::serve_with_clock`]).

use std::time::Instant;

use crate::sample::StampNs;

/// The time the core is given with every call: the wall clock (stamp sanity, the
/// stamps of rejections with no better time) and a monotonic instant (rate limits, the
/// Monitor's clock between samples).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Now {
    /// Wall clock, ns since the Unix epoch.
    pub wall_ns: StampNs,
    /// Monotonic time.
    pub mono: Instant,
}

/// A source of the time.
pub trait Clock: Send + Sync {
    /// The time now.
    fn now(&self) -> Now;

    /// The wall clock now, ns since the Unix epoch.
    fn wall_ns(&self) -> StampNs {
        self.now().wall_ns
    }
}

/// The system's clocks: `chrono`'s UTC wall clock and `std`'s monotonic instant.
#[derive(Debug, Clone, Copy, Default)]
pub struct SystemClock;

impl Clock for SystemClock {
    fn now(&self) -> Now {
        Now {
            wall_ns: chrono::Utc::now()
                .timestamp_nanos_opt()
                .unwrap_or(StampNs::MAX),
            mono: Instant::now(),
        }
    }
}
