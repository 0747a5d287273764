//! Hardening II (issue 24 item 6), the smaller items: a phase lag of 1e300 was accepted;
//! the replay summary listed 5 000 machines when 19 744 of 20 000 samples were rejected;
//! data after an MCAP footer was ignored without a note; Zenoh errors printed the build
//! machine's registry paths.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;
use spiralwatch::daemon::{DaemonConfig, Overrides};
use spiralwatch::io::payload::Encoding;
use spiralwatch::monitor::{Monitor, RejectReason};
use spiralwatch::sample::{Sample, Vector1X};

const T0: i64 = 1_765_584_000_000_000_000;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spiralwatch"))
        .args(args)
        .output()
        .unwrap()
}

/// tg1 (two probes at B8, the tg9 model), other machines refused.
fn config(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("c.toml");
    std::fs::write(
        &p,
        format!(
            r#"accept_unconfigured = false
[[machines]]
inline = {{ machine = "tg1", rotation = "h_to_v", model = "{}", hot_spots = ["B8-journal"], oil_bearing = "B8", speed_class_rpm = 3000, probes = [{{ id = "B8X", bearing = "B8", angle_deg = 45 }}, {{ id = "B8Y", bearing = "B8", angle_deg = 135 }}] }}
[zenoh]
multicast_scouting = false
"#,
            root().join("config/models/tg9.toml").display()
        ),
    )
    .unwrap();
    p
}

fn vector(t: i64, machine: &str, probe: &str, lag: f64) -> Sample {
    Sample::Vector(Vector1X {
        stamp_ns: t,
        machine: machine.into(),
        probe: probe.into(),
        speed_rpm: 3000.0,
        amplitude_um_pp: 50.0,
        phase_lag_deg: lag,
    })
}

/// A phase lag of 1e300 degrees (the spacing of f64 there is far beyond a turn) is
/// rejected as out_of_range with a sentence naming it; large but meaningful lags
/// (unwrapped by a source, -720 or 1e5 degrees) are still taken.
#[test]
fn absurd_phase_lags_are_rejected_by_range() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = DaemonConfig::load(&config(dir.path()), &Overrides::default()).unwrap();
    let preds = spiralwatch::config::load_predictors(&cfg).unwrap();
    let mut mon = Monitor::new(cfg.monitor.clone(), preds);
    let mut ev = Vec::new();
    for (i, lag) in [30.0, -720.0, 1e5, 1e300, -1e7].into_iter().enumerate() {
        mon.ingest(
            &vector(T0 + i as i64 * 1_000_000_000, "tg1", "B8X", lag),
            &mut ev,
        );
    }
    let c = mon.counters();
    assert_eq!(c.accepted, 3);
    assert_eq!(
        c.rejected_by_reason.get(&RejectReason::OutOfRange),
        Some(&2)
    );
    let msg: Vec<String> = ev
        .iter()
        .map(|e| e.message.clone())
        .filter(|m| m.contains("phase_lag_deg"))
        .collect();
    let all: Vec<&String> = ev.iter().map(|e| &e.message).collect();
    assert!(
        msg.iter()
            .any(|m| m.contains("phase_lag_deg 1e300 is outside")),
        "{all:?}"
    );
}

/// 20 000 samples of which 19 744 come from 4 936 machines nobody configured (four each):
/// the summary lists tg1 alone, counts the other names and every rejection by reason.
#[test]
fn the_replay_summary_lists_only_machines_with_accepted_samples() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path());
    let trace = dir.path().join("t.mcap");
    let mut w = spiralwatch::io::trace::TraceWriter::create(&trace, Encoding::Json).unwrap();
    for i in 0..128 {
        for p in ["B8X", "B8Y"] {
            w.write(&vector(T0 + i * 10_000_000_000, "tg1", p, 30.0))
                .unwrap();
        }
    }
    for i in 0..19_744i64 {
        let m = format!("intruder{}", i / 4);
        w.write(&vector(T0 + i * 1_000_000, &m, "P1", 30.0))
            .unwrap();
    }
    w.finish().unwrap();
    let args = |json: bool| {
        let mut a = vec!["replay", "--no-progress", "--config"];
        a.push(cfg.to_str().unwrap());
        a.extend(["--out", "/dev/null"]);
        if json {
            a.push("--json");
        }
        a.push(trace.to_str().unwrap());
        run(&a)
    };
    let out = args(true);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let sum: Value = serde_json::from_slice(&out.stdout).unwrap();
    let machines = sum["machines"].as_object().unwrap();
    assert_eq!(
        machines.keys().collect::<Vec<_>>(),
        ["tg1"],
        "{}",
        sum["machines"]
    );
    assert_eq!(sum["machines_without_accepted"], 4936);
    let rejected: u64 = sum["rejected"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(rejected, 19_744, "{}", sum["rejected"]);
    let para = String::from_utf8_lossy(&args(false).stderr).into_owned();
    assert!(
        para.contains("1 machine: tg1 (")
            && para.contains("and 4936 other machine names whose samples were all rejected")
            && para.contains("19744 samples rejected ("),
        "{para}"
    );
}

/// Bytes appended after an MCAP file's footer used to be ignored without a word: the
/// reader says how many and where; the samples before are all read.
#[test]
fn data_after_the_mcap_footer_is_noted() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("t.mcap");
    let mut w = spiralwatch::io::trace::TraceWriter::create(&trace, Encoding::Json).unwrap();
    for i in 0..10 {
        w.write(&vector(T0 + i * 1_000_000_000, "tg1", "B8X", 30.0))
            .unwrap();
    }
    w.finish().unwrap();
    let mut bytes = std::fs::read(&trace).unwrap();
    let end = bytes.len();
    let copy = bytes.clone();
    bytes.extend_from_slice(&copy);
    std::fs::write(&trace, &bytes).unwrap();
    let mut r = spiralwatch::io::trace::TraceReader::open(std::slice::from_ref(&trace)).unwrap();
    let mut n = 0;
    while let Some(item) = r.next_item() {
        item.unwrap();
        n += 1;
    }
    assert_eq!(n, 10);
    let text = r.report().to_string();
    assert!(
        text.contains(&format!(
            "{end} bytes after the MCAP footer (from byte {end}) were ignored"
        )),
        "{text}"
    );
    // A file without anything after its footer has nothing to say about it.
    std::fs::write(&trace, &copy).unwrap();
    let mut r = spiralwatch::io::trace::TraceReader::open(std::slice::from_ref(&trace)).unwrap();
    while r.next_item().is_some() {}
    assert!(!r.report().to_string().contains("footer"));
}

/// A zenoh error shown by `--check` (here: a json5 passthrough file zenoh cannot parse,
/// and an endpoint zenoh refuses in the router) names no file of the machine that
/// built the binary.
#[test]
fn zenoh_errors_carry_no_build_paths() {
    let dir = tempfile::tempdir().unwrap();
    let json5 = dir.path().join("z.json5");
    std::fs::write(
        &json5,
        "{ mode: \"peer\", transport: { unicast: { max_sessions: \"many\" } } }",
    )
    .unwrap();
    let out = run(&[
        "run",
        "--check",
        "--config",
        config(dir.path()).to_str().unwrap(),
        "--zenoh-config",
        json5.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("zenoh config"), "{err}");
    assert!(!err.contains(".cargo") && !err.contains(".rs:"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}
