//! The Monitor: 1X samples and oil state in, events out. Pure, synchronous and
//! deterministic (time comes from the samples), so the daemon, `replay` and the tests
//! share one code path.

pub mod event;
pub mod predict;
