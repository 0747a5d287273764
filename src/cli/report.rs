//! `spiralwatch report MACHINE`: fetches the live report of a machine from a running
//! daemon (the `<prefix>/<machine>/report` queryable): one self-contained HTML page with
//! the polar and APHT plots of what the Monitor's fit sees now, the fitted spiral, the
//! level timeline and the latest events. Written to `-o FILE` or stdout.

use std::path::PathBuf;
use std::time::Duration;

use super::{CliError, CliResult};
use crate::daemon::zenoh::client_session;

/// Options of `spiralwatch report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Machine id, as in the daemon's config or its samples.
    pub machine: String,
    /// Zenoh endpoint of the daemon (or a router) to connect to (repeatable).
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:7447")]
    pub connect: Vec<String>,
    /// Key prefix.
    #[arg(long, default_value = "spiral")]
    pub key_prefix: String,
    /// Write the page here instead of stdout.
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// How long to wait for the daemon's answer, s.
    #[arg(long, default_value_t = 10.0)]
    pub timeout_s: f64,
}

/// Runs `report`.
pub fn run(args: ReportArgs) -> CliResult {
    if args.machine.is_empty() || args.machine.contains(['/', '*', '$', '?', '#']) {
        return Err(CliError::input(format!(
            "{:?} is not a machine id (no '/', '*', '$', '?' or '#').",
            args.machine
        )));
    }
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0) {
        return Err(CliError::input(
            "--timeout-s must be a positive number of seconds.",
        ));
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::failure(format!("cannot start the tokio runtime: {e}.")))?;
    let page = rt.block_on(fetch(&args))?;
    match &args.out {
        Some(p) => std::fs::write(p, page)
            .map_err(|e| CliError::failure(format!("cannot write {}: {e}.", p.display())))?,
        None => {
            use std::io::Write as _;
            std::io::stdout()
                .write_all(page.as_bytes())
                .map_err(|e| CliError::failure(format!("cannot write the page: {e}.")))?;
        }
    }
    Ok(())
}

async fn fetch(args: &ReportArgs) -> Result<String, CliError> {
    let session = client_session(&args.connect, &[])
        .await
        .map_err(CliError::failure)?;
    let key = format!("{}/{}/report", args.key_prefix, args.machine);
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let replies = session
        .get(&key)
        .timeout(timeout)
        .await
        .map_err(|e| CliError::failure(format!("cannot query {key}: {e}.")))?;
    // The first reply is the machine's page (one daemon watches a machine).
    let page = match replies.recv_async().await {
        Ok(reply) => match reply.result() {
            Ok(s) => Some(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned()),
            Err(e) => {
                let why = String::from_utf8_lossy(&e.payload().to_bytes()).into_owned();
                let _ = session.close().await;
                return Err(CliError::failure(format!(
                    "the daemon refused {key}: {why}."
                )));
            }
        },
        Err(_) => None,
    };
    let _ = session.close().await;
    page.ok_or_else(|| {
        CliError::failure(format!(
            "no daemon answered for machine {:?} on {} within {} s (is it running, and does it watch that machine?).",
            args.machine,
            args.connect.join(", "),
            args.timeout_s
        ))
    })
}
