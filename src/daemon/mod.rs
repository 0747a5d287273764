//! The daemon (`spiralwatch run`): the shell that runs the Monitor online.
//!
//! Its config file is read in [`crate::config`] (`replay` reads it too).
//!
//! - [`check`]: the one validation `--check`, start and SIGHUP run on a config.
//! - [`error`]: why the daemon could not start ([`DaemonError`]).
//! - [`transport`]: what a transport (Zenoh now, ROS 2 next) gives and gets; the
//!   inbound sink (the Monitor on the source's thread) and the output ring; payload
//!   decoding + key checks.
//! - [`zenoh`]: the Zenoh transport (subscriptions, warnings, status, queryable,
//!   liveliness, acks).
//! - [`fleet`]: partitions (input scope), the daemon's fleet view, hot-standby
//!   leadership and the events a standby holds.
//! - [`shell`]: the Monitor behind its lock and the loop around it: ticks, status,
//!   signals, reload, drain.
//! - [`state`]: atomic persistence of the Monitor snapshot, the state directory lock.
//! - [`limits`]: bounds on log lines and acknowledgements per machine.
//! - [`recorder`]: MCAP recording of inputs and events, rotated.
//! - [`systemd`], [`logging`]: sd-notify and tracing setup.

pub mod check;
pub mod error;
pub mod fleet;
pub mod limits;
pub mod logging;
pub mod recorder;
pub mod shell;
pub mod state;
pub mod systemd;
pub mod transport;
pub mod zenoh;

pub use crate::config::{DaemonConfig, Overrides};
pub use error::DaemonError;
pub use shell::{ServeOptions, serve};
