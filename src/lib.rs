//! spiralwatch: early warning of thermal spiral vibrations (Newkirk effect) on
//! turbine-generators, with the rotordynamics behind each warning.
//!
//! Map of the crate, in the order data flows (SPEC.md "The whole, in one picture"),
//! lowest layer first:
//!
//! - [`sample`]: the boundary types: 1X vectors, oil state.
//! - [`physics`]: domain types shared by every layer, one file each: the phasor
//!   convention, speed units, levels, spiral direction, heat laws, what a rotor model
//!   predicts, and the rotor-model contract of the Monitor ([`physics::Predictor`]).
//! - [`model`]: the finite-element rotor model (what the machine is), validated, SI.
//! - [`solve`]: the structure's matrices, thermal eigenvalues (fast and dense),
//!   natural modes, stability charts, p/q estimation, the Monitor's predictor and the
//!   slow bow dynamics for simulation.
//! - [`monitor`]: the Monitor, a pure synchronous state machine (samples in, events
//!   out) shared by the daemon, `replay` and the tests; it knows no IO. One way
//!   through: intake -> sensor validation and machine state -> segment -> refit (step
//!   test, covariates, the spiral fit, the trend) -> levels -> events.
//! - [`io`]: one codec for Zenoh payloads and MCAP messages (JSON, CDR), MCAP traces,
//!   CSV logs, and the one typed key scheme ([`io::key`]): every Zenoh key the
//!   project reads or writes.
//! - [`config`]: the configuration files, one file per section of the daemon config
//!   (top level, `[zenoh]`, `[recorder]`, `[ros2]`, fleet), the machine files and the
//!   one loader of a machine with its rotor model and predictor
//!   ([`config::load_machine`]).
//! - [`alarm`]: alarm management for the console (ISA-18.2, EEMUA 191), pure: shelving,
//!   out of service, suppression by the machine state, acknowledgement with operator
//!   and comment, whether an event is annunciated, the bounded alarm journal and the
//!   alarm summary; the daemon's core drives it with the time passed in.
//! - [`report`]: SVG/HTML pictures: polar trends with the fitted spiral, APHT, levels,
//!   stability charts, the Campbell diagram; the one SVG writer ([`report::svg`]).
//! - [`sim`]: physically consistent traces from the model and a scenario.
//! - [`replay`]: the replay engine: the Monitor over recorded traces, events and a
//!   summary out.
//! - [`daemon`]: `spiralwatch run`: a sans-IO core ([`daemon::core`]: inputs and the
//!   time in, events, status, log records and state to write out) and the tokio shell
//!   that only moves them: Zenoh and ROS 2 transports, persistence, recorder, systemd
//!   notification; one clock, one shutdown.
//! - [`cli`]: one file per subcommand of the `spiralwatch` binary (arguments in, text
//!   out).
//!
//! # Layering
//!
//! From lower to higher:
//! `sample`/`physics` < `model` < `solve` < `monitor` < `io` < `config` < `alarm` <
//! `report` < `sim` < `replay` < `daemon` < `cli`. A module may use only the modules below it (and
//! itself): the Monitor never learns of a file, a solver never of the Monitor's policy,
//! no library module of the command line. `tests/layers.rs` reads every `crate::` path
//! of every file under `src/` and fails naming the file and the offending import.

// Index loops mirror the matrix formulas of the FE code; iterator chains would hide them.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is deliberate throughout: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod alarm;
pub mod cli;
pub mod config;
pub mod daemon;
pub mod io;
pub mod model;
pub mod monitor;
pub mod physics;
pub mod replay;
pub mod report;
pub mod sample;
pub mod sim;
pub mod solve;
