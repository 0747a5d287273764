//! spiralwatch: early warning of thermal spiral vibrations (Newkirk effect) on
//! turbine-generators, with the rotordynamics behind each warning.
//!
//! Map of the crate, in the order data flows (SPEC.md "The whole, in one picture"):
//!
//! - [`sample`]: the boundary types: 1X vectors, oil state.
//! - [`physics`]: domain types shared by every layer: the phasor convention, levels,
//!   spiral direction, heat laws, and the rotor-model contract of the Monitor
//!   ([`physics::Predictor`]).
//! - [`monitor`]: the Monitor, a pure synchronous state machine (samples in, events
//!   out) shared by the daemon, `replay` and the tests; it knows no IO.
//! - [`daemon`]: `spiralwatch run`, the online shell around the Monitor (Zenoh,
//!   persistence, signals, systemd).
//! - [`model`]: the finite-element rotor model (what the machine is), validated, SI.
//! - [`solve`]: the structure's matrices, thermal eigenvalues (fast and dense),
//!   natural modes, stability charts, p/q estimation, the Monitor's predictor and the
//!   slow bow dynamics for simulation.
//! - [`io`]: one codec for Zenoh payloads and MCAP messages (JSON, CDR), MCAP traces,
//!   CSV logs.
//! - [`daemon`]: the tokio shell around the Monitor: Zenoh transport, persistence,
//!   recorder, systemd notification.
//! - [`report`]: SVG/HTML pictures: polar trends with the fitted spiral, APHT, levels.
//! - [`sim`]: physically consistent traces from the model and a scenario.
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
pub mod physics;
pub mod report;
pub mod sample;
pub mod sim;
pub mod solve;
