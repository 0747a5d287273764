//! spiralwatch: early warning of thermal spiral vibrations (Newkirk effect) on
//! turbine-generators, with the rotordynamics behind each warning.
//!
//! Map of the crate, in the order data flows (SPEC.md "The whole, in one picture"):
//!
//! - [`sample`]: the boundary types: 1X vectors, oil state, the phasor convention.
//! - [`monitor`]: the Monitor, a pure synchronous state machine (samples in, events
//!   out) shared by the daemon, `replay` and the tests; it knows no IO.
//! - [`daemon`]: `spiralwatch run`, the online shell around the Monitor (Zenoh,
//!   persistence, signals, systemd).
//! - [`cli`]: one file per subcommand of the `spiralwatch` binary.

pub mod cli;
pub mod daemon;
pub mod model;
pub mod monitor;
pub mod sample;
pub mod solve;
