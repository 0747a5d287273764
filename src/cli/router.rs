//! `spiralwatch router --listen EP`: a minimal Zenoh router (a session in router mode,
//! multicast and gossip scouting off, listening only where asked), for tests and small
//! sites. It prints each endpoint it bound on stdout (`router listening on tcp/...`, with
//! the port the system chose for `:0`) and routes until SIGTERM/SIGINT. Real sites run
//! `zenohd` (plugins, storage, admin space, its own config file).

use std::io::Write;
use std::path::PathBuf;

use super::{CliError, CliResult};
use crate::config::{ZenohMode, ZenohSettings};
use crate::daemon::zenoh::{bound_tcp_endpoints, zenoh_config};

/// Options of `spiralwatch router`.
#[derive(clap::Args, Debug)]
pub struct RouterArgs {
    /// Endpoint to listen on (repeatable), e.g. tcp/127.0.0.1:7447 (`:0`: the system picks).
    #[arg(long, value_name = "ENDPOINT", required = true)]
    pub listen: Vec<String>,
    /// Other routers to connect to (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Zenoh json5 config file (TLS, auth, ACL...), applied under these settings.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

/// Runs the router until SIGTERM or SIGINT.
pub fn run(args: RouterArgs) -> CliResult {
    for ep in args.listen.iter().chain(&args.connect) {
        if !ep.contains('/') {
            return Err(CliError::input(format!(
                "endpoint {ep:?} is not of the form PROTOCOL/ADDRESS (e.g. tcp/127.0.0.1:7447)."
            )));
        }
    }
    let settings = ZenohSettings {
        enabled: true,
        mode: Some(ZenohMode::Router),
        listen: args.listen,
        connect: args.connect,
        multicast_scouting: Some(false),
        gossip_scouting: Some(false),
        config_file: args.zenoh_config,
        key_prefix: "spiral".into(),
        max_sessions: crate::config::MAX_SESSIONS.1,
    };
    let cfg = zenoh_config(&settings).map_err(|e| CliError::input(e.to_string()))?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("spiralwatch-router")
        .build()
        .map_err(|e| CliError::failure(format!("cannot start the tokio runtime: {e}.")))?;
    rt.block_on(async move {
        use tokio::signal::unix::{SignalKind, signal};
        let mut term = signal(SignalKind::terminate())
            .map_err(|e| CliError::failure(format!("cannot install a signal handler: {e}.")))?;
        let mut int = signal(SignalKind::interrupt())
            .map_err(|e| CliError::failure(format!("cannot install a signal handler: {e}.")))?;
        let session = ::zenoh::open(cfg)
            .await
            .map_err(|e| CliError::failure(format!("cannot open the router session: {e}.")))?;
        {
            let mut out = std::io::stdout().lock();
            for ep in bound_tcp_endpoints() {
                let _ = writeln!(out, "router listening on {ep}");
            }
            let _ = writeln!(out, "router {} ready", session.zid());
            let _ = out.flush();
        }
        tokio::select! {
            _ = term.recv() => {}
            _ = int.recv() => {}
        }
        let _ = session.close().await;
        Ok(())
    })
}
