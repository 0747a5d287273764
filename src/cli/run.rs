//! `spiralwatch run`: the daemon. With no `--config`, the embedded default (Zenoh peer
//! listening on tcp/127.0.0.1:7447, multicast scouting off, the tg9 demo machine,
//! other machines accepted model-free). `--listen`, `--connect` and `--state-dir` work
//! with or without a config file and win over it. `--ros2` adds the ROS 2 transport
//! (`[ros2]` in the config; `--ros2-domain`, `--ros2-backend` win over it).

use std::path::PathBuf;

use super::ros2_flags::Ros2Flags;
use super::{CliError, CliResult};
use crate::daemon::{self, DaemonConfig, Overrides, ServeOptions};

/// Options of `spiralwatch run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Daemon config file (TOML, see config/spiralwatch.toml); default: embedded demo config.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Zenoh endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447; replaces the config's.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable): a peer or a router; replaces the config's.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Directory of the persisted state (overrides the config's `state_dir`).
    #[arg(long, value_name = "DIR")]
    pub state_dir: Option<PathBuf>,
    /// Zenoh json5 config file (TLS, auth, ACL...), applied under the daemon's settings.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Log filter (e.g. info, debug, spiralwatch=debug,zenoh=warn); RUST_LOG wins.
    #[arg(long, value_name = "FILTER")]
    pub log_level: Option<String>,
    /// Validate the configuration (and its machine files) and exit.
    #[arg(long)]
    pub check: bool,
    #[command(flatten)]
    pub ros2: Ros2Flags,
}

/// Runs the daemon until SIGTERM/SIGINT; exit status 0 after a clean drain.
pub fn run(args: RunArgs) -> CliResult {
    let ov = Overrides {
        listen: args.listen,
        connect: args.connect,
        state_dir: args.state_dir,
        zenoh_config: args.zenoh_config,
        log_level: args.log_level,
        ros2: args.ros2.overrides(),
    };
    let cfg = match &args.config {
        Some(p) => DaemonConfig::load(p, &ov),
        None => DaemonConfig::embedded(&ov),
    }
    .map_err(|e| CliError::input(e.to_string()))?;
    // The same validation the daemon runs at start and on SIGHUP.
    daemon::check::validate(&cfg).map_err(|e| CliError::input(e.to_string()))?;
    if args.check {
        println!(
            "{}: valid; machines {:?}; accept_unconfigured = {}; daemon_id {}; role {}; input scope {:?}",
            cfg.origin,
            cfg.machine_ids(),
            cfg.monitor.accept_unconfigured,
            cfg.fleet.daemon_id,
            cfg.fleet.role.as_str(),
            daemon::fleet::input_scope(&cfg)
        );
        if cfg.ros2.enabled {
            println!(
                "ros2: {} on domain {}, node {}/{}",
                cfg.ros2.backend.as_str(),
                cfg.ros2.domain_id,
                cfg.ros2.namespace.trim_end_matches('/'),
                cfg.ros2.node_name
            );
        }
        return Ok(());
    }
    // Before anything else: a second daemon on the same state directory stops here.
    if let Some(dir) = &cfg.state_dir {
        daemon::state::lock(dir).map_err(|e| CliError::input(e.to_string()))?;
    }
    daemon::logging::init(&cfg.log_level).map_err(|e| CliError::input(e.to_string()))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("spiralwatch")
        .build()
        .map_err(|e| CliError::failure(format!("cannot start the tokio runtime: {e}.")))?;
    let opts = ServeOptions {
        reload_from: args.config.map(|p| (p, ov)),
        signals: true,
        stop: None,
        extra_transports: if cfg.ros2.enabled {
            vec![daemon::ros2::transport(&cfg.ros2)]
        } else {
            Vec::new()
        },
        state_store: None,
    };
    rt.block_on(daemon::serve(cfg, opts))
        .map_err(|e| CliError::failure(e.to_string()))
}
