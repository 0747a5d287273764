//! The daemon (`spiralwatch run`): the shell that runs the Monitor online.
//!
//! - [`config`]: the daemon config file (machines, transports, state, recorder, logs).
//! - [`transport`]: what a transport (Zenoh now, ROS 2 next) gives and gets; the
//!   inbound sink (the Monitor on the source's thread) and the output ring; payload
//!   decoding + key checks.
//! - [`zenoh`]: the Zenoh transport (subscriptions, warnings, status, queryable,
//!   liveliness, acks).
//! - [`shell`]: the Monitor behind its lock and the loop around it: ticks, status,
//!   signals, reload, drain.
//! - [`ros2`]: the ROS 2 transport (DDS via ros2-client, or the rmw_zenoh wire format).
//! - [`state`]: atomic persistence of the Monitor snapshot.
//! - [`recorder`]: MCAP recording of inputs and events, rotated.
//! - [`models`]: rotor models as predictors.
//! - [`systemd`], [`logging`]: sd-notify and tracing setup.

pub mod config;
pub mod logging;
pub mod models;
pub mod recorder;
pub mod ros2;
pub mod shell;
pub mod state;
pub mod systemd;
pub mod transport;
pub mod zenoh;

pub use config::{DaemonConfig, Overrides};
pub use shell::{ServeOptions, serve};
