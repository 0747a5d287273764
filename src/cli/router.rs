//! `spiralwatch router --listen EP`: a minimal Zenoh router (a session in router mode,
//! multicast and gossip scouting off, listening only where asked), for tests and small
//! sites. It prints each endpoint it bound on stdout (`router listening on tcp/...`, with
//! the port the system chose for `:0`) and routes until SIGTERM/SIGINT. Real sites run
//! `zenohd` (plugins, storage, admin space, its own config file).
//!
//! Bounded like the daemon's own sessions: a message whose fragments add up to more than
//! `--max-payload-bytes` plus the daemon's per-message overhead
//! (`MESSAGE_OVERHEAD_BYTES`, 64 KiB) is dropped by zenoh while it is reassembled (the
//! link stays up; the sender's other messages go through), and at most
//! `--max-sessions` sessions are connected at once. Each session reassembles at most one
//! message per priority and reliability channel (8 x 2), so the memory peers can make
//! the router hold is at most `max_sessions x 16 x (max_payload_bytes + 64 KiB)`: with
//! the defaults, 16 x 16 x 1.0625 MiB = 272 MiB, which with the process itself (about
//! 30 MiB) and the transmit queues (about 2 MiB per session) fits the unit's
//! `MemoryMax=512M` (systemd/spiralwatch-router.service).

use std::io::Write;
use std::path::PathBuf;

use super::{CliError, CliResult};
use crate::config::{ZenohMode, ZenohSettings};
use crate::daemon::zenoh::{MESSAGE_OVERHEAD_BYTES, bound_tcp_endpoints, session_config};

/// Default of `--max-payload-bytes`: the daemon's default `max_payload_bytes` (1 MiB).
pub const DEFAULT_MAX_PAYLOAD_BYTES: usize = 1 << 20;

/// Default of `--max-sessions`.
pub const DEFAULT_MAX_SESSIONS: u64 = 16;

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
    /// Largest payload routed, bytes (plus 64 KiB for key, encoding and framing); a
    /// larger message is dropped while it is reassembled. Match the daemons'
    /// `max_payload_bytes`.
    #[arg(long, value_name = "BYTES", default_value_t = DEFAULT_MAX_PAYLOAD_BYTES)]
    pub max_payload_bytes: usize,
    /// Most sessions (peers, clients, routers) connected at once.
    #[arg(long, value_name = "N", default_value_t = DEFAULT_MAX_SESSIONS)]
    pub max_sessions: u64,
}

/// Runs the router until SIGTERM or SIGINT.
pub fn run(args: RouterArgs) -> CliResult {
    let eps = args.listen.iter().map(|e| (e, true));
    for (ep, listen) in eps.chain(args.connect.iter().map(|e| (e, false))) {
        if let Some(why) = crate::config::zenoh::endpoint_problem(ep, listen) {
            return Err(CliError::input(format!("endpoint {ep:?} {why}.")));
        }
    }
    let (lo, hi) = crate::config::MAX_PAYLOAD_BYTES;
    if !(lo..=hi).contains(&(args.max_payload_bytes as u64)) {
        return Err(CliError::input(format!(
            "--max-payload-bytes must be within [{lo}, {hi}] bytes, got {}.",
            args.max_payload_bytes
        )));
    }
    let (lo, hi) = crate::config::MAX_SESSIONS;
    if !(lo..=hi).contains(&args.max_sessions) {
        return Err(CliError::input(format!(
            "--max-sessions must be within [{lo}, {hi}], got {}.",
            args.max_sessions
        )));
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
        max_sessions: args.max_sessions,
    };
    let cfg = session_config(&settings, args.max_payload_bytes)
        .map_err(|e| CliError::input(crate::daemon::redact::plain_error(&e.to_string())))?;
    let max_message = args.max_payload_bytes + MESSAGE_OVERHEAD_BYTES;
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
        let session = ::zenoh::open(cfg).await.map_err(|e| {
            CliError::failure(format!(
                "cannot open the router session: {}.",
                crate::daemon::redact::plain_error(&e.to_string())
            ))
        })?;
        {
            let mut out = std::io::stdout().lock();
            for ep in bound_tcp_endpoints() {
                let _ = writeln!(out, "router listening on {ep}");
            }
            let _ = writeln!(
                out,
                "router limits: messages over {max_message} bytes are dropped while reassembled; at most {} sessions",
                settings.max_sessions
            );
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
