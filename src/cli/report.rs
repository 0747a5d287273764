//! Asking a running daemon over Zenoh (its queryables, INTERFACES.md):
//!
//! - `spiralwatch report MACHINE`: the live report of a machine
//!   (`<prefix>/<machine>/report`): one self-contained HTML page with the polar and APHT
//!   plots of what the Monitor's fit sees now, the fitted spiral, the level timeline
//!   and the latest events. Written to `-o FILE` or stdout.
//! - `spiralwatch status [MACHINE]`: the status JSON of one machine or of every watched
//!   machine (`<prefix>/<machine>/status`), one line per machine on stdout.

use std::path::PathBuf;
use std::time::Duration;

use super::{CliError, CliResult};
use crate::daemon::zenoh::client_session;

/// Where the daemon is (shared by `report` and `status`).
#[derive(clap::Args, Debug)]
pub struct DaemonAddress {
    /// Zenoh endpoint of the daemon (or a router) to connect to (repeatable).
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:7447")]
    pub connect: Vec<String>,
    /// Key prefix.
    #[arg(long, default_value = "spiral")]
    pub key_prefix: String,
    /// How long to wait for the daemon's answer, s.
    #[arg(long, default_value_t = 10.0)]
    pub timeout_s: f64,
}

/// Options of `spiralwatch report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Machine id, as in the daemon's config or its samples.
    pub machine: String,
    /// Write the page here instead of stdout.
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub daemon: DaemonAddress,
}

/// Options of `spiralwatch status`.
#[derive(clap::Args, Debug)]
pub struct StatusArgs {
    /// Machine id; every watched machine when omitted.
    pub machine: Option<String>,
    #[command(flatten)]
    pub daemon: DaemonAddress,
}

fn check_machine(m: &str) -> Result<(), CliError> {
    if m.is_empty() || m.contains(['/', '*', '$', '?', '#']) {
        return Err(CliError::input(format!(
            "{m:?} is not a machine id (no '/', '*', '$', '?' or '#')."
        )));
    }
    Ok(())
}

/// The replies (key, payload) to a get on `<prefix>/<machine>/<what>`, all of them or
/// only the first; Err when none came within the timeout.
fn query(
    d: &DaemonAddress,
    machine: &str,
    what: &str,
    first_only: bool,
) -> Result<Vec<(String, Vec<u8>)>, CliError> {
    if !(d.timeout_s.is_finite() && d.timeout_s > 0.0) {
        return Err(CliError::input(
            "--timeout-s must be a positive number of seconds.",
        ));
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::failure(format!("cannot start the tokio runtime: {e}.")))?;
    let key = format!("{}/{machine}/{what}", d.key_prefix);
    let got = rt.block_on(async {
        let session = client_session(&d.connect, &[])
            .await
            .map_err(CliError::failure)?;
        let replies = session
            .get(&key)
            .timeout(Duration::from_secs_f64(d.timeout_s))
            .await
            .map_err(|e| CliError::failure(format!("cannot query {key}: {e}.")))?;
        let mut got = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            match reply.result() {
                Ok(s) => {
                    got.push((s.key_expr().to_string(), s.payload().to_bytes().to_vec()));
                    if first_only {
                        break;
                    }
                }
                Err(e) => {
                    let why = String::from_utf8_lossy(&e.payload().to_bytes()).into_owned();
                    let _ = session.close().await;
                    return Err(CliError::failure(format!(
                        "the daemon refused {key}: {why}."
                    )));
                }
            }
        }
        let _ = session.close().await;
        Ok(got)
    })?;
    if got.is_empty() {
        return Err(CliError::failure(format!(
            "no daemon answered on {key} at {} within {} s (is it running, and does it watch {}?).",
            d.connect.join(", "),
            d.timeout_s,
            if machine == "*" {
                "any machine".to_string()
            } else {
                format!("machine {machine:?}")
            }
        )));
    }
    Ok(got)
}

fn write_out(out: &Option<PathBuf>, bytes: &[u8]) -> CliResult {
    match out {
        Some(p) => std::fs::write(p, bytes)
            .map_err(|e| CliError::failure(format!("cannot write {}: {e}.", p.display()))),
        None => {
            use std::io::Write as _;
            std::io::stdout()
                .write_all(bytes)
                .map_err(|e| CliError::failure(format!("cannot write to stdout: {e}.")))
        }
    }
}

/// Runs `report`.
pub fn run(args: ReportArgs) -> CliResult {
    check_machine(&args.machine)?;
    let got = query(&args.daemon, &args.machine, "report", true)?;
    write_out(&args.out, &got[0].1)
}

/// Runs `status`.
pub fn run_status(args: StatusArgs) -> CliResult {
    if let Some(m) = &args.machine {
        check_machine(m)?;
    }
    let machine = args.machine.as_deref().unwrap_or("*");
    let mut got = query(&args.daemon, machine, "status", false)?;
    got.sort();
    let mut text = Vec::new();
    for (_, body) in got {
        text.extend_from_slice(&body);
        text.push(b'\n');
    }
    write_out(&None, &text)
}
