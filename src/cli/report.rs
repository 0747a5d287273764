//! Asking a running daemon over Zenoh (its queryables, INTERFACES.md):
//!
//! - `spiralwatch report MACHINE`: the live report of a machine
//!   (`<prefix>/<machine>/report`): one self-contained HTML page with the polar and APHT
//!   plots of what the Monitor's fit sees now, the fitted spiral, the level timeline
//!   and the latest events. Written to `-o FILE` (and said so on stderr) or stdout;
//!   `--json`: one JSON object saying what was fetched (with the page itself when no
//!   `-o` is given).
//! - `spiralwatch status [MACHINE]`: the status JSON of one machine or of every watched
//!   machine (`<prefix>/<machine>/status`), one line per machine on stdout; on a
//!   terminal (without `--json`) a table for people instead.
//! - `spiralwatch ack MACHINE [--operator NAME] [--comment TEXT]`: acknowledges a
//!   machine's alarm (`<prefix>/<machine>/ack`) and waits until the status shows it
//!   taken; the operator and the comment go to the daemon's alarm journal. One
//!   sentence, or with `--json` one JSON object.

use std::path::PathBuf;
use std::time::Duration;

use super::console::status_table;
use super::progress::{human_bytes, stdout_is_terminal};
use super::{CliError, CliResult, print_json};
use crate::daemon::zenoh::client_session;
use crate::io::key::{Leaf, MachineKey};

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
    /// One JSON object on stdout: machine, key, bytes, the file written (or the page
    /// itself as `html` without `-o`).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub daemon: DaemonAddress,
}

/// Options of `spiralwatch ack`.
#[derive(clap::Args, Debug)]
pub struct AckArgs {
    /// Machine id whose alarm is acknowledged.
    pub machine: String,
    /// Who acknowledges (written to the daemon's log and alarm journal).
    #[arg(
        long = "operator",
        visible_alias = "by",
        default_value = "spiralwatch ack"
    )]
    pub by: String,
    /// A comment for the alarm journal (what was done, why).
    #[arg(long)]
    pub comment: Option<String>,
    /// One JSON object on stdout (machine, by, acknowledged, already, message).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub daemon: DaemonAddress,
}

/// Options of `spiralwatch status`.
#[derive(clap::Args, Debug)]
pub struct StatusArgs {
    /// Machine id; every watched machine when omitted.
    pub machine: Option<String>,
    /// The status JSON lines even on a terminal (piped output is always JSON lines).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub daemon: DaemonAddress,
}

pub(super) fn check_machine(m: &str) -> Result<(), CliError> {
    if m.is_empty() || m.contains(['/', '*', '$', '?', '#']) {
        return Err(CliError::input(format!(
            "{m:?} is not a machine id (no '/', '*', '$', '?' or '#')."
        )));
    }
    Ok(())
}

pub(super) fn runtime() -> Result<tokio::runtime::Runtime, CliError> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| CliError::failure(format!("cannot start the tokio runtime: {e}.")))
}

/// Runs `work` on a client session of the daemon at `d` (on a runtime of its own) and
/// closes the session after it. Err: no session could be opened, or `work`'s error.
pub(super) fn on_session<T>(
    d: &DaemonAddress,
    work: impl AsyncFnOnce(&::zenoh::Session) -> Result<T, CliError>,
) -> Result<T, CliError> {
    runtime()?.block_on(async {
        let session = client_session(&d.connect, &[])
            .await
            .map_err(|e| CliError::failure(e.to_string()))?;
        let result = work(&session).await;
        let _ = session.close().await;
        result
    })
}

pub(super) fn timeout(d: &DaemonAddress) -> Result<Duration, CliError> {
    if !(d.timeout_s.is_finite() && d.timeout_s > 0.0) {
        return Err(CliError::input(
            "--timeout-s must be a positive number of seconds.",
        ));
    }
    Ok(Duration::from_secs_f64(d.timeout_s))
}

/// The successful replies (key, payload) to a get on `key`, all or only the first.
async fn get(
    session: &::zenoh::Session,
    key: &str,
    timeout: Duration,
    first_only: bool,
) -> Result<Vec<(String, Vec<u8>)>, CliError> {
    let replies = session
        .get(key)
        .timeout(timeout)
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
                return Err(CliError::failure(format!(
                    "the daemon refused {key}: {why}."
                )));
            }
        }
    }
    Ok(got)
}

pub(super) fn none_answered(d: &DaemonAddress, key: &str, machine: &str) -> CliError {
    CliError::failure(format!(
        "no daemon answered on {key} at {} within {} s (is it running, and does it watch {}?).",
        d.connect.join(", "),
        d.timeout_s,
        if machine == "*" {
            "any machine".to_string()
        } else {
            format!("machine {machine:?}")
        }
    ))
}

/// The replies (key, payload) to a get on `<prefix>/<machine>/<what>`, all of them or
/// only the first; Err when none came within the timeout.
fn query(
    d: &DaemonAddress,
    machine: &str,
    what: Leaf<'_>,
    first_only: bool,
) -> Result<Vec<(String, Vec<u8>)>, CliError> {
    let timeout = timeout(d)?;
    let key = MachineKey::new(&d.key_prefix, machine, what).to_string();
    let got = on_session(d, async |session| {
        get(session, &key, timeout, first_only).await
    })?;
    if got.is_empty() {
        return Err(none_answered(d, &key, machine));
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
    let got = query(&args.daemon, &args.machine, Leaf::Report, true)?;
    let (key, page) = &got[0];
    if args.json {
        if let Some(p) = &args.out {
            write_out(&args.out, page)?;
            eprintln!(
                "spiralwatch report: wrote {} ({}).",
                p.display(),
                human_bytes(page.len() as u64)
            );
        }
        print_json(&serde_json::json!({
            "machine": args.machine,
            "key": key,
            "bytes": page.len(),
            "out": args.out,
            "html": args.out.is_none().then(|| String::from_utf8_lossy(page)),
        }));
        return Ok(());
    }
    write_out(&args.out, page)?;
    if let Some(p) = &args.out {
        eprintln!(
            "spiralwatch report: wrote {} ({}, the live report of {}).",
            p.display(),
            human_bytes(page.len() as u64),
            args.machine
        );
    }
    Ok(())
}

/// Runs `status`.
pub fn run_status(args: StatusArgs) -> CliResult {
    if let Some(m) = &args.machine {
        check_machine(m)?;
    }
    let machine = args.machine.as_deref().unwrap_or("*");
    let mut got = query(&args.daemon, machine, Leaf::Status, false)?;
    got.sort();
    if !args.json && stdout_is_terminal() {
        // For people: a table; a reply that is not JSON is shown as it came.
        let mut rows = Vec::new();
        for (key, body) in &got {
            match serde_json::from_slice::<serde_json::Value>(body) {
                Ok(v) => rows.push(v),
                Err(e) => eprintln!("spiralwatch status: the reply on {key} is not JSON ({e})."),
            }
        }
        print!("{}", status_table(&rows));
        return Ok(());
    }
    let mut text = Vec::new();
    for (_, body) in got {
        text.extend_from_slice(&body);
        text.push(b'\n');
    }
    write_out(&None, &text)
}

/// Runs `ack`: acknowledges a machine's alarm (a put on `<prefix>/<machine>/ack`) and
/// waits until the daemon's status shows it taken.
pub fn run_ack(args: AckArgs) -> CliResult {
    check_machine(&args.machine)?;
    let d = &args.daemon;
    let timeout = timeout(d)?;
    let status_key = MachineKey::new(&d.key_prefix, &args.machine, Leaf::Status).to_string();
    let ack_key = MachineKey::new(&d.key_prefix, &args.machine, Leaf::Ack).to_string();
    let status = |got: Vec<(String, Vec<u8>)>| -> Result<serde_json::Value, CliError> {
        let (_, body) = got
            .into_iter()
            .next()
            .ok_or_else(|| none_answered(d, &status_key, &args.machine))?;
        serde_json::from_slice(&body)
            .map_err(|e| CliError::failure(format!("the status on {status_key} is not JSON: {e}.")))
    };
    let (already, message) = on_session(d, async |session| {
        let st = status(get(session, &status_key, timeout, true).await?)?;
        let level = st["level"].as_str().unwrap_or("?").to_string();
        if level != "alarm" {
            return Err(CliError::failure(format!(
                "{} is at level {level}, not in alarm: nothing to acknowledge.",
                args.machine
            )));
        }
        if st["acknowledged"] == true {
            return Ok((
                true,
                format!("The alarm on {} was already acknowledged.", args.machine),
            ));
        }
        let mut body = serde_json::json!({ "operator": args.by });
        if let Some(c) = &args.comment {
            body["comment"] = c.clone().into();
        }
        let body = body.to_string();
        session
            .put(&ack_key, body)
            .encoding(::zenoh::bytes::Encoding::APPLICATION_JSON)
            .await
            .map_err(|e| CliError::failure(format!("cannot put on {ack_key}: {e}.")))?;
        let until = std::time::Instant::now() + timeout;
        loop {
            let st = status(get(session, &status_key, timeout, true).await?)?;
            if st["acknowledged"] == true || st["level"] != "alarm" {
                return Ok((
                    false,
                    format!(
                        "The alarm on {} is acknowledged (by {}); it is raised again if the spiral worsens.",
                        args.machine, args.by
                    ),
                ));
            }
            if std::time::Instant::now() >= until {
                return Err(CliError::failure(format!(
                    "the daemon did not take the acknowledgement of {} within {} s.",
                    args.machine, d.timeout_s
                )));
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    })?;
    if args.json {
        print_json(&serde_json::json!({
            "machine": args.machine,
            "by": args.by,
            "acknowledged": true,
            "already": already,
            "message": message,
        }));
    } else {
        println!("{message}");
    }
    Ok(())
}
