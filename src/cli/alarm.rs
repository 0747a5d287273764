//! The alarm management of a running daemon over Zenoh (`crate::alarm`; keys in
//! `crate::io::key`):
//!
//! - `spiralwatch shelve MACHINE --for 2h --reason TEXT --operator NAME`: shelves the
//!   machine's spiral alarm (at most the daemon's `[alarms] max_shelve_h`);
//! - `spiralwatch unshelve MACHINE --operator NAME [--reason TEXT]`;
//! - `spiralwatch out-of-service MACHINE [--probe P] --reason TEXT --operator NAME`;
//! - `spiralwatch in-service MACHINE [--probe P] --operator NAME [--reason TEXT]`;
//! - `spiralwatch journal [--machine M] [--since WHEN] [--limit N] [--json]`: the
//!   alarm journal (who, what, when, why), oldest first.
//!
//! A command is a get on `<prefix>/<machine>/alarm` whose payload is its JSON; the
//! daemon answers with the journal entry it made, or with the one sentence why it
//! refused (printed, exit status 2).

use serde_json::{Value, json};

use super::report::{DaemonAddress, check_machine, none_answered, on_session, timeout};
use super::{CliError, CliResult};
use crate::io::key::{Leaf, MachineKey};

/// What `shelve`, `unshelve`, `out-of-service` and `in-service` all name: the machine,
/// why, who, and the daemon. The help here is the plainest; each command puts its own
/// on these flags (`mut_arg`).
#[derive(clap::Args, Debug)]
pub struct Signed {
    /// Machine id.
    pub machine: String,
    /// Why.
    #[arg(long)]
    pub reason: Option<String>,
    /// Who.
    #[arg(long)]
    pub operator: String,
    #[command(flatten)]
    pub daemon: DaemonAddress,
}

/// Options of `spiralwatch shelve`.
#[derive(clap::Args, Debug)]
#[command(
    mut_arg("machine", |a| a.help("Machine id whose spiral alarm is shelved")),
    mut_arg("reason", |a| a.required(true).help("Why (required; kept in the alarm journal)")),
    mut_arg("operator", |a| a.help("Who shelves it"))
)]
pub struct ShelveArgs {
    /// How long: `90s`, `30min`, `2h`, `1.5h`, `1d` (at most the daemon's
    /// `[alarms] max_shelve_h`).
    #[arg(long = "for", value_name = "DURATION")]
    pub duration: String,
    #[command(flatten)]
    pub signed: Signed,
}

/// Options of `spiralwatch unshelve`.
#[derive(clap::Args, Debug)]
#[command(
    mut_arg("reason", |a| a.help("Why (optional)")),
    mut_arg("operator", |a| a.help("Who lifts the shelf"))
)]
pub struct UnshelveArgs {
    #[command(flatten)]
    pub signed: Signed,
}

/// Options of `spiralwatch out-of-service` and `in-service`.
#[derive(clap::Args, Debug)]
#[command(mut_arg("reason", |a| a.help("Why (required to take out of service)")))]
pub struct ServiceArgs {
    /// One probe only (the whole machine when omitted).
    #[arg(long)]
    pub probe: Option<String>,
    #[command(flatten)]
    pub signed: Signed,
}

/// Options of `spiralwatch journal`.
#[derive(clap::Args, Debug)]
pub struct JournalArgs {
    /// One machine only (every machine when omitted).
    #[arg(long)]
    pub machine: Option<String>,
    /// Entries from then on: an RFC 3339 time (`2026-03-01T08:00:00Z`), a duration
    /// back from now (`2h`), or ns since the epoch; in the daemon's time.
    #[arg(long)]
    pub since: Option<String>,
    /// At most this many entries per machine (the newest).
    #[arg(long)]
    pub limit: Option<usize>,
    /// The entries as JSON lines.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub daemon: DaemonAddress,
}

/// A duration as `90s`, `30min`, `30m`, `2h`, `1.5h`, `1d` or plain seconds, s.
pub fn parse_duration(s: &str) -> Result<f64, CliError> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let k = match unit.trim() {
        "" | "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        "d" => 86_400.0,
        _ => f64::NAN,
    };
    match num.parse::<f64>() {
        Ok(v) if k.is_finite() && v.is_finite() && v > 0.0 => Ok(v * k),
        _ => Err(CliError::input(format!(
            "{s:?} is not a duration (write 90s, 30min, 2h, 1.5h or 1d)."
        ))),
    }
}

/// `--since`: an RFC 3339 time, a duration back from now, or ns; ns since the epoch.
fn parse_since(s: &str) -> Result<i64, CliError> {
    if let Ok(ns) = s.parse::<i64>() {
        return Ok(ns);
    }
    if let Ok(t) = chrono::DateTime::parse_from_rfc3339(s) {
        return t
            .timestamp_nanos_opt()
            .ok_or_else(|| CliError::input(format!("--since {s:?} is out of range.")));
    }
    let back = parse_duration(s).map_err(|_| {
        CliError::input(format!(
            "--since {s:?} is neither an RFC 3339 time, a duration (2h) nor ns since the epoch."
        ))
    })?;
    let now = chrono::Utc::now().timestamp_nanos_opt().unwrap_or(i64::MAX);
    Ok(now.saturating_sub((back * 1e9) as i64))
}

/// Sends the command `body` (its action and fields; `s` adds who and why) to the
/// daemon watching `s.machine` and returns the journal entry it made. Err: the daemon's
/// refusal (bad input), or no daemon answered.
fn send(s: &Signed, mut body: Value) -> Result<Value, CliError> {
    let (d, machine) = (&s.daemon, s.machine.as_str());
    check_machine(machine)?;
    body["reason"] = json!(s.reason);
    body["operator"] = json!(s.operator);
    let t = timeout(d)?;
    let key = MachineKey::new(&d.key_prefix, machine, Leaf::Alarm).to_string();
    let got = on_session(d, async |session| {
        let replies = session
            .get(&key)
            .payload(body.to_string())
            .encoding(::zenoh::bytes::Encoding::APPLICATION_JSON)
            .target(::zenoh::query::QueryTarget::All)
            .consolidation(::zenoh::query::ConsolidationMode::None)
            .timeout(t)
            .await
            .map_err(|e| CliError::failure(format!("cannot query {key}: {e}.")))?;
        match replies.recv_async().await {
            Ok(reply) => match reply.result() {
                Ok(s) => serde_json::from_slice::<Value>(&s.payload().to_bytes())
                    .map(Some)
                    .map_err(|e| {
                        CliError::failure(format!("the answer on {key} is not JSON: {e}."))
                    }),
                Err(e) => Err(CliError::input(format!(
                    "the daemon refused: {}",
                    String::from_utf8_lossy(&e.payload().to_bytes())
                ))),
            },
            Err(_) => Ok(None),
        }
    })?;
    got.ok_or_else(|| none_answered(d, &key, machine))
}

/// The daemon's time of an entry as text.
fn when(e: &Value, field: &str) -> String {
    e[field]
        .as_i64()
        .map(crate::alarm::stamp_text)
        .unwrap_or_else(|| "?".into())
}

/// Runs `shelve`.
pub fn run_shelve(a: ShelveArgs) -> CliResult {
    let for_s = parse_duration(&a.duration)?;
    let s = &a.signed;
    let e = send(s, json!({"action": "shelve", "for_s": for_s}))?;
    println!(
        "{} is shelved until {} by {} (journal entry {}); it is announced again then if still active.",
        s.machine,
        when(&e, "until_ns"),
        s.operator,
        e["seq"]
    );
    Ok(())
}

/// Runs `unshelve`.
pub fn run_unshelve(a: UnshelveArgs) -> CliResult {
    let e = send(&a.signed, json!({"action": "unshelve"}))?;
    println!(
        "{} is no longer shelved (journal entry {}).",
        a.signed.machine, e["seq"]
    );
    Ok(())
}

/// Runs `out-of-service` (`back`: false) or `in-service` (true).
pub fn run_service(a: ServiceArgs, back: bool) -> CliResult {
    let action = if back { "in_service" } else { "out_of_service" };
    let machine = &a.signed.machine;
    let e = send(&a.signed, json!({"action": action, "probe": a.probe}))?;
    let what = match &a.probe {
        Some(p) => format!("probe {p} of {machine}"),
        None => machine.clone(),
    };
    let state = if back {
        "back in service"
    } else {
        "out of service"
    };
    println!("{what} is {state} (journal entry {}).", e["seq"]);
    Ok(())
}

/// One entry as a line of text.
fn entry_line(e: &Value) -> String {
    let mut s = format!(
        "{}  {}  {}  by {}",
        when(e, "stamp_ns"),
        e["machine"].as_str().unwrap_or("?"),
        e["action"].as_str().unwrap_or("?"),
        e["operator"].as_str().unwrap_or("?")
    );
    let field = |k: &str| e.get(k).and_then(Value::as_str);
    if let Some(p) = field("probe") {
        s.push_str(&format!("  probe {p}"));
    }
    if let (Some(l), Some(p)) = (field("level"), field("previous_level")) {
        s.push_str(&format!("  {p} -> {l}"));
    } else if let Some(l) = field("level") {
        s.push_str(&format!("  at {l}"));
    }
    if e.get("until_ns").is_some_and(|v| !v.is_null()) {
        s.push_str(&format!("  until {}", when(e, "until_ns")));
    }
    if let Some(a) = field("annunciation") {
        s.push_str(&format!("  ({a})"));
    }
    for k in ["reason", "comment", "requested", "refusal"] {
        if let Some(v) = field(k) {
            s.push_str(&format!("  {k}: {v}"));
        }
    }
    s
}

/// Runs `journal`.
pub fn run_journal(a: JournalArgs) -> CliResult {
    if let Some(m) = &a.machine {
        check_machine(m)?;
    }
    let d = &a.daemon;
    let t = timeout(d)?;
    let machine = a.machine.as_deref().unwrap_or("*");
    let mut params = Vec::new();
    if let Some(s) = &a.since {
        params.push(format!("since={}", parse_since(s)?));
    }
    if let Some(n) = a.limit {
        params.push(format!("limit={n}"));
    }
    let mut key = MachineKey::new(&d.key_prefix, machine, Leaf::Journal).to_string();
    if !params.is_empty() {
        key = format!("{key}?{}", params.join(";"));
    }
    let bodies = on_session(d, async |session| {
        let replies = session
            .get(&key)
            .consolidation(::zenoh::query::ConsolidationMode::None)
            .timeout(t)
            .await
            .map_err(|e| CliError::failure(format!("cannot query {key}: {e}.")))?;
        let mut got = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(s) = reply.result() {
                got.push(String::from_utf8_lossy(&s.payload().to_bytes()).into_owned());
            }
        }
        Ok::<_, CliError>(got)
    })?;
    if bodies.is_empty() {
        let k = key.split('?').next().unwrap_or(&key).to_string();
        return Err(none_answered(d, &k, machine));
    }
    let mut entries: Vec<Value> = Vec::new();
    for line in bodies.iter().flat_map(|b| b.lines()) {
        let v: Value = serde_json::from_str(line)
            .map_err(|e| CliError::failure(format!("a journal line is not JSON: {e}.")))?;
        entries.push(v);
    }
    entries.sort_by_key(|e| (e["stamp_ns"].as_i64(), e["seq"].as_u64()));
    entries.dedup_by_key(|e| (e["machine"].clone(), e["seq"].as_u64()));
    for e in &entries {
        if a.json {
            println!("{e}");
        } else {
            println!("{}", entry_line(e));
        }
    }
    if !a.json && entries.is_empty() {
        println!(
            "The alarm journal has no entries{}.",
            if a.since.is_some() { " since then" } else { "" }
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_with_their_units() {
        assert_eq!(parse_duration("2h").unwrap(), 7200.0);
        assert_eq!(parse_duration("1.5h").unwrap(), 5400.0);
        assert_eq!(parse_duration("30min").unwrap(), 1800.0);
        assert_eq!(parse_duration("90s").unwrap(), 90.0);
        assert_eq!(parse_duration("45").unwrap(), 45.0);
        for bad in ["", "h", "-2h", "2 weeks", "0s"] {
            assert!(parse_duration(bad).is_err(), "{bad}");
        }
        assert_eq!(
            parse_since("2026-03-01T08:00:00Z").unwrap(),
            1_772_352_000_000_000_000
        );
        assert_eq!(parse_since("17").unwrap(), 17);
        assert!(parse_since("yesterday").is_err());
    }
}
