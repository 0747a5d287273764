//! The ROS 2 flags `run` and `play` share: `--ros2`, `--ros2-domain`, `--ros2-backend`,
//! declared once and flattened into both (`#[command(flatten)]`). The help written here
//! is `run`'s; `play` puts its own on the same flags (`PlayArgs`).

use crate::config::ros2::Ros2Overrides;

/// `--ros2`, `--ros2-domain`, `--ros2-backend`.
#[derive(clap::Args, Debug, Clone)]
pub struct Ros2Flags {
    /// Also run the ROS 2 transport (the config's `[ros2]` section; DDS by default):
    /// subscribes /spiral/vector1x and /spiral/oil_state, publishes /spiral/warnings and
    /// /diagnostics. Zenoh keeps running beside it (status, ack, report).
    #[arg(id = "ros2", long = "ros2")]
    pub enable: bool,
    /// ROS 2 domain id; wins over the config's `ros2.domain` and over ROS_DOMAIN_ID.
    #[arg(id = "ros2_domain", long = "ros2-domain", value_name = "N")]
    pub domain: Option<u16>,
    /// ROS 2 middleware: `dds` (RustDDS) or `zenoh` (the rmw_zenoh wire format).
    #[arg(id = "ros2_backend", long = "ros2-backend", value_name = "BACKEND")]
    pub backend: Option<String>,
}

impl Ros2Flags {
    /// What the flags override of the `[ros2]` settings.
    pub fn overrides(&self) -> Ros2Overrides {
        Ros2Overrides {
            enable: self.enable,
            domain: self.domain,
            backend: self.backend.clone(),
        }
    }
}
