//! Inputs and outputs on disk and on the wire: the payload codec shared by Zenoh and
//! MCAP ([`payload`]), MCAP traces ([`trace`]), the `spiral_msgs` schemas ([`schema`]),
//! the Zenoh key scheme ([`key`]) and CSV logs ([`csv_log`]).

pub mod cdr;
pub mod csv_log;
pub(crate) mod json;
pub mod key;
pub mod payload;
pub mod schema;
pub mod trace;
pub mod warning;
