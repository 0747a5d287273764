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

// Index loops mirror the matrix formulas of the FE code; iterator chains would hide them.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod cli;
pub mod daemon;
pub mod io;
pub mod model;
pub mod monitor;
pub mod report;
pub mod sample;
pub mod sim;
pub mod solve;
