//! The daemon (`spiralwatch run`): the shell that runs the Monitor online.
//!
//! Its config file is read in [`crate::config`] (`replay` reads it too).
//!
//! - [`core`]: the daemon's rules, sans IO: the Monitor plus stamp sanity, the ack and
//!   log rate limits, the Monitor's clock between samples, reload diffing, the status
//!   content; inputs and the time go in, outputs come out.
//! - [`shell`]: the tokio loop that moves items between the transports, the core and
//!   the disk: ticks, status, signals, reload, drain.
//! - [`shutdown`], [`clock`]: the one stop signal and the one clock.
//! - [`check`]: the one validation `--check`, start and SIGHUP run on a config.
//! - [`error`]: why the daemon could not start ([`DaemonError`]).
//! - [`transport`]: what a transport (Zenoh, ROS 2) gives and gets; the inbound sink
//!   (the Monitor on the source's thread) and the output ring; the one decode-and-count
//!   path of every transport.
//! - [`zenoh`]: the Zenoh transport (session, inputs, sink, standby group, queryables).
//! - [`fleet`]: partitions (input scope), the daemon's fleet view, hot-standby
//!   leadership and the events a standby holds.
//! - [`ros2`]: the ROS 2 transport (DDS via ros2-client, or the rmw_zenoh wire format).
//! - [`state`]: atomic persistence of the Monitor snapshot, the state directory lock;
//!   [`state_format`]: the state file's bytes (header, CRC-32, CBOR); [`journal`]: the
//!   write-ahead journal of the samples between snapshots.
//! - [`alarm_store`]: the alarm journal and alarm state files in the state directory.
//! - [`recorder`]: MCAP recording of inputs and events, rotated.
//! - [`systemd`], [`logging`]: sd-notify and tracing setup; [`redact`]: zenoh's errors
//!   without the build machine's paths; [`restore`]: what a restart did not see.

pub mod alarm_store;
pub mod check;
pub mod clock;
pub mod core;
pub mod error;
pub mod fleet;
pub mod journal;
pub mod limits;
pub mod logging;
pub mod recorder;
pub mod redact;
pub mod restore;
pub mod ros2;
pub mod shell;
pub mod shutdown;
pub mod state;
pub mod state_format;
pub mod systemd;
pub mod transport;
pub mod zenoh;

pub use crate::config::{DaemonConfig, Overrides};
pub use error::DaemonError;
pub use shell::{ServeOptions, serve, serve_with_clock};
pub use shutdown::Shutdown;
