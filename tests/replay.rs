//! Replays every trace of `replay/` and checks its expected outcome
//! (`replay/expected.toml`); checks that replay is deterministic, that the same trace
//! in both encodings gives the same events, and that damaged traces still give their
//! valid part. These are the acceptance checks of issue 4.

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use std::path::{Path, PathBuf};

use serde::Deserialize;
use spiralwatch::io::payload::Encoding;
use spiralwatch::io::trace::{TraceReader, TraceWriter};
use spiralwatch::monitor::Monitor;
use spiralwatch::monitor::event::{Direction, Level};
use spiralwatch::replay::{
    ReplaySummary, Setup, Threads, load_setup, model_free, replay, replay_with,
};
use spiralwatch::sample::Sample;

fn replay_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("replay")
}

#[derive(Deserialize)]
struct Expected {
    trace: Vec<TraceCase>,
}

#[derive(Deserialize)]
struct Tol {
    value: f64,
    rel_tol: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TraceCase {
    file: String,
    #[allow(dead_code)]
    description: String,
    #[allow(dead_code)]
    made_with: String,
    config: Option<String>,
    machine: String,
    /// Exact highest level (give this or `max_level`).
    highest_level: Option<Level>,
    /// Highest level allowed (quiet traces: `"watch"`).
    max_level: Option<Level>,
    first_warning_s: Option<[f64; 2]>,
    direction: Option<Direction>,
    spiral_period_s: Option<Tol>,
    growth_rate_per_s: Option<Tol>,
    best_candidate: Option<String>,
    #[serde(default)]
    rejected: u64,
    /// Every diagnosis update of the machine, in order (required: `[]` for none).
    diagnosis: Vec<DiagnosisCase>,
    /// Most events of the machine per hour of trace.
    max_events_per_hour: Option<f64>,
    /// No event calls the trend an increasing spiral.
    #[serde(default)]
    no_spiral_claim: bool,
    /// `data_quality` events with reason `probe_suspect` that must come.
    #[serde(default)]
    probe_suspect: Vec<ProbeReport>,
    /// `data_quality` events with reason `probe_healthy` that must come.
    #[serde(default)]
    probe_healthy: Vec<ProbeReport>,
    /// Set (to the issue, e.g. "issue 21") while the Monitor does not meet this outcome
    /// yet: the entry is skipped.
    pending: Option<String>,
}

/// An expected probe report (a `data_quality` event naming the probe).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProbeReport {
    /// Probe id the event's `probes` must name.
    probe: String,
    /// Window of its stamp, s after the trace's first sample.
    at_s: [f64; 2],
}

/// Checks the optional quiet-trace expectations of `case` on the event lines `events`.
fn check_quiet(case: &TraceCase, events: &[u8], start_ns: i64, span_h: f64) {
    let name = &case.file;
    let all: Vec<serde_json::Value> = std::str::from_utf8(events)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|e| e["machine"] == case.machine.as_str())
        .collect();
    if let Some(max) = case.max_events_per_hour {
        let rate = all.len() as f64 / span_h.max(1e-9);
        assert!(
            rate <= max,
            "{name}: {rate:.2} events per hour ({} events), at most {max}",
            all.len()
        );
    }
    if case.no_spiral_claim {
        // The event contract of issue 21: a spiral warning or alarm, a trend of
        // "increasing_spiral", or a message saying so.
        let claim = all.iter().find(|e| {
            (e["kind"] == "spiral" && (e["level"] == "warning" || e["level"] == "alarm"))
                || e["trend"] == "increasing_spiral"
                || e["message"]
                    .as_str()
                    .is_some_and(|m| m.to_lowercase().contains("increasing spiral"))
        });
        assert!(
            claim.is_none(),
            "{name}: calls it an increasing spiral: {claim:?}"
        );
    }
    for (reason, want) in [
        ("probe_suspect", &case.probe_suspect),
        ("probe_healthy", &case.probe_healthy),
    ] {
        for w in want {
            let found = all.iter().any(|e| {
                let t = (e["stamp_ns"].as_i64().unwrap() - start_ns) as f64 * 1e-9;
                e["kind"] == "data_quality"
                    && e["reason"] == reason
                    && e["probes"]
                        .as_array()
                        .is_some_and(|ps| ps.iter().any(|p| p == w.probe.as_str()))
                    && w.at_s[0] <= t
                    && t <= w.at_s[1]
            });
            assert!(
                found,
                "{name}: no {reason} event for {} in {:?} s",
                w.probe, w.at_s
            );
        }
    }
}

/// One expected diagnosis update.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct DiagnosisCase {
    /// Window of its stamp, s after the trace's first sample.
    at_s: [f64; 2],
    /// Level it was told at.
    level: Level,
    /// Its material changes, in order.
    changes: Vec<String>,
}

/// Checks the diagnosis updates of `machine` in the event lines `events` against
/// `want`, and the rule: a diagnosis update never changes the level and comes at
/// least `interval_s` after the machine's previous spiral event.
fn check_diagnosis(
    name: &str,
    events: &[u8],
    machine: &str,
    start_ns: i64,
    interval_s: f64,
    want: &[DiagnosisCase],
) {
    let spiral: Vec<serde_json::Value> = std::str::from_utf8(events)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|e| e["machine"] == machine && e["kind"] == "spiral")
        .collect();
    let mut got = Vec::new();
    for (i, e) in spiral.iter().enumerate() {
        if e["reason"] != "diagnosis" {
            continue;
        }
        assert_eq!(e["level"], e["previous_level"], "{name}: {e}");
        if i > 0 {
            let gap = e["stamp_ns"].as_i64().unwrap() - spiral[i - 1]["stamp_ns"].as_i64().unwrap();
            assert!(
                gap as f64 * 1e-9 >= interval_s,
                "{name}: a diagnosis update {} s after the previous spiral event",
                gap as f64 * 1e-9
            );
        }
        got.push(e);
    }
    let summary: Vec<String> = got
        .iter()
        .map(|e| {
            format!(
                "{:.0} s {} {}",
                (e["stamp_ns"].as_i64().unwrap() - start_ns) as f64 * 1e-9,
                e["level"],
                e["changes"]
            )
        })
        .collect();
    assert_eq!(
        got.len(),
        want.len(),
        "{name}: diagnosis updates {summary:#?}"
    );
    for (e, w) in got.iter().zip(want) {
        let t = (e["stamp_ns"].as_i64().unwrap() - start_ns) as f64 * 1e-9;
        let changes: Vec<&str> = e["changes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_str().unwrap())
            .collect();
        assert!(
            w.at_s[0] <= t
                && t <= w.at_s[1]
                && e["level"] == w.level.as_str()
                && changes == w.changes,
            "{name}: diagnosis updates {summary:#?}"
        );
    }
}

fn run(paths: &[PathBuf], setup: Setup) -> (Vec<u8>, ReplaySummary, Monitor) {
    let mut r = TraceReader::open(paths).unwrap();
    let mut out = Vec::new();
    let (sum, m) = replay(setup, &mut r, &mut out, None, |_, _| {}).unwrap();
    (out, sum, m)
}

fn setup_for(case: &TraceCase) -> Setup {
    match &case.config {
        Some(c) => load_setup(&replay_dir().join(c)).unwrap(),
        None => model_free(),
    }
}

#[test]
fn every_trace_in_replay_meets_its_expected_outcome() {
    let text = std::fs::read_to_string(replay_dir().join("expected.toml")).unwrap();
    let expected: Expected = toml::from_str(&text).unwrap();
    assert!(!expected.trace.is_empty());
    let mut listed: Vec<String> = expected.trace.iter().map(|t| t.file.clone()).collect();
    listed.sort();
    let mut present: Vec<String> = std::fs::read_dir(replay_dir())
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".mcap"))
        .collect();
    present.sort();
    assert_eq!(
        listed, present,
        "every trace needs an expected outcome, and vice versa"
    );
    for case in &expected.trace {
        let path = replay_dir().join(&case.file);
        let size = std::fs::metadata(&path).unwrap().len();
        assert!(size < 5_000_000, "{} is {size} bytes, over 5 MB", case.file);
        if case.pending.is_some() {
            continue;
        }
        let (a, sum, monitor) = run(std::slice::from_ref(&path), setup_for(case));
        let (b, _, _) = run(std::slice::from_ref(&path), setup_for(case));
        assert_eq!(a, b, "{}: events differ between two runs", case.file);
        let name = &case.file;
        let m = &sum.machines[&case.machine];
        assert!(
            case.highest_level.is_some() || case.max_level.is_some(),
            "{name}: give highest_level or max_level"
        );
        if let Some(want) = case.highest_level {
            assert_eq!(m.highest_level, Some(want), "{name}: {}", sum.paragraph());
        }
        if let Some(max) = case.max_level {
            assert!(
                m.highest_level.is_some_and(|h| h <= max),
                "{name}: highest level above {}: {}",
                max.as_str(),
                sum.paragraph()
            );
        }
        let start = sum.span_ns.unwrap().0;
        let (span_a, span_b) = sum.span_ns.unwrap();
        check_quiet(case, &a, start, (span_b - span_a) as f64 / 3.6e12);
        match (case.first_warning_s, m.first_warning_ns) {
            (Some([lo, hi]), Some(t)) => {
                let s = (t - start) as f64 * 1e-9;
                assert!(
                    lo <= s && s <= hi,
                    "{name}: first warning after {s} s, expected {lo}..{hi}"
                );
            }
            (None, None) => {}
            (want, got) => panic!("{name}: first warning {got:?}, expected {want:?}"),
        }
        let rejected: u64 = sum.rejected.values().sum();
        assert_eq!(rejected, case.rejected, "{name}: {}", sum.paragraph());
        let status = monitor.status(&case.machine).unwrap();
        let measured = status.measured.as_ref();
        if let Some(d) = case.direction {
            assert_eq!(measured.and_then(|m| m.direction), Some(d), "{name}");
        }
        let check = |what: &str, tol: &Option<Tol>, got: Option<f64>| {
            if let Some(t) = tol {
                let g = got.unwrap_or_else(|| panic!("{name}: no measured {what}"));
                assert!(
                    (g - t.value).abs() <= t.rel_tol * t.value.abs(),
                    "{name}: {what} {g}, expected {} +/- {}%",
                    t.value,
                    t.rel_tol * 100.0
                );
            }
        };
        check(
            "spiral period",
            &case.spiral_period_s,
            measured.and_then(|m| m.spiral_period_s),
        );
        check(
            "growth rate",
            &case.growth_rate_per_s,
            measured.map(|m| m.growth_rate_per_s),
        );
        if let Some(c) = &case.best_candidate {
            assert_eq!(status.best_candidate.as_ref(), Some(c), "{name}");
        }
        // No trace's config sets levels.diagnosis_interval_s: the default holds.
        let interval_s = spiralwatch::monitor::config::LevelConfig::default().diagnosis_interval_s;
        check_diagnosis(name, &a, &case.machine, start, interval_s, &case.diagnosis);
    }
}

fn samples_of(path: &Path) -> Vec<Sample> {
    TraceReader::open(&[path.to_path_buf()])
        .unwrap()
        .filter_map(Result::ok)
        .collect()
}

fn write(path: &Path, enc: Encoding, samples: &[Sample], chunk: u64) {
    let mut w = TraceWriter::with_chunk_size(path, enc, chunk).unwrap();
    for s in samples {
        w.write(s).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn same_trace_in_both_encodings_gives_the_same_events() {
    let dir = tempfile::tempdir().unwrap();
    let original = replay_dir().join("interop_mcap_ros2.mcap");
    let samples = samples_of(&original);
    let cdr = dir.path().join("cdr.mcap");
    let json = dir.path().join("json.mcap");
    write(&cdr, Encoding::Cdr, &samples, 1 << 20);
    write(&json, Encoding::Json, &samples, 1 << 20);
    let (e0, _, _) = run(&[original], model_free());
    let (e1, s1, _) = run(&[cdr], model_free());
    let (e2, s2, _) = run(&[json], model_free());
    assert!(!e0.is_empty());
    assert_eq!(String::from_utf8_lossy(&e1), String::from_utf8_lossy(&e0));
    assert_eq!(String::from_utf8_lossy(&e2), String::from_utf8_lossy(&e1));
    assert_eq!(s1.samples, s2.samples);

    // The simulated pair of replay/: one scenario written in each encoding.
    let setup = || load_setup(&replay_dir().join("../config/machines/tg9.toml")).unwrap();
    let (c, _, _) = run(&[replay_dir().join("b8_increasing.mcap")], setup());
    let (j, _, _) = run(&[replay_dir().join("b8_increasing_json.mcap")], setup());
    assert!(!c.is_empty());
    assert_eq!(String::from_utf8_lossy(&c), String::from_utf8_lossy(&j));
}

#[test]
fn one_thread_and_two_threads_give_the_same_events() {
    // The dirty trace has rejections, outliers and gaps: every path of the consumer.
    for (file, setup) in [
        ("dirty.mcap", None),
        ("oil_step.mcap", Some("../config/machines/tg9.toml")),
    ] {
        let make = || match setup {
            Some(c) => load_setup(&replay_dir().join(c)).unwrap(),
            None => model_free(),
        };
        let path = [replay_dir().join(file)];
        let (two, s2, _) = run(&path, make());
        let mut r = TraceReader::open(&path).unwrap();
        let mut one = Vec::new();
        let (s1, _) = replay_with(make(), &mut r, &mut one, None, |_, _| {}, Threads::One).unwrap();
        assert!(!one.is_empty(), "{file}: no events");
        assert_eq!(
            String::from_utf8_lossy(&one),
            String::from_utf8_lossy(&two),
            "{file}"
        );
        assert_eq!(
            (s1.samples, s1.events, &s1.rejected),
            (s2.samples, s2.events, &s2.rejected)
        );
    }
}

#[test]
fn truncated_and_corrupted_traces_replay_their_valid_part() {
    let dir = tempfile::tempdir().unwrap();
    let samples = samples_of(&replay_dir().join("interop_mcap_ros2.mcap"));
    let full = dir.path().join("full.mcap");
    write(&full, Encoding::Cdr, &samples, 16 * 1024);
    let bytes = std::fs::read(&full).unwrap();
    let (_, whole, _) = run(std::slice::from_ref(&full), model_free());

    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let (_, sum, _) = run(std::slice::from_ref(&cut), model_free());
    assert!(sum.samples > whole.samples / 2 && sum.samples < whole.samples);
    let text = sum.paragraph();
    assert!(text.contains("truncated"), "{text}");
    // The spiral starts early: the valid part still raises the warning, at the same time.
    assert_eq!(
        sum.machines["tg1"].first_warning_ns,
        whole.machines["tg1"].first_warning_ns
    );

    let mut bad = bytes.clone();
    let mid = bad.len() / 2;
    for b in &mut bad[mid..mid + 64] {
        *b ^= 0xa5;
    }
    let corrupt = dir.path().join("corrupt.mcap");
    std::fs::write(&corrupt, &bad).unwrap();
    let (_, sum, _) = run(std::slice::from_ref(&corrupt), model_free());
    assert!(
        sum.samples > whole.samples / 2 && sum.samples < whole.samples,
        "{}",
        sum.paragraph()
    );
    assert!(
        sum.paragraph().contains("damaged chunk"),
        "{}",
        sum.paragraph()
    );
}

#[test]
fn command_line_replay_is_byte_identical_and_bad_input_exits_2() {
    let exe = env!("CARGO_BIN_EXE_spiralwatch");
    let dir = tempfile::tempdir().unwrap();
    let trace = replay_dir().join("interop_mcap_ros2.mcap");
    let mut outs = Vec::new();
    for k in 0..2 {
        let out = dir.path().join(format!("ev{k}.jsonl"));
        let st = common::succeeded(
            std::process::Command::new(exe)
                .arg("replay")
                .arg(&trace)
                .arg("--out")
                .arg(&out)
                .arg("--report")
                .arg(dir.path().join("report")),
        );
        let stderr = String::from_utf8_lossy(&st.stderr);
        assert!(stderr.contains("highest level warning"), "{stderr}");
        outs.push(std::fs::read(&out).unwrap());
    }
    assert!(!outs[0].is_empty());
    assert_eq!(outs[0], outs[1]);
    for f in [
        "index.html",
        "tg1_B8X_polar.svg",
        "tg1_B8X_apht.svg",
        "tg1_levels.svg",
    ] {
        assert!(dir.path().join("report").join(f).exists(), "{f} missing");
    }
    let polar = std::fs::read_to_string(dir.path().join("report/tg1_B8X_polar.svg")).unwrap();
    assert!(
        polar.contains(" um pp<") && polar.contains("fitted-spiral"),
        "rings or fit missing"
    );

    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, "not a trace").unwrap();
    let st = std::process::Command::new(exe)
        .arg("replay")
        .arg(&junk)
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&st.stderr);
    assert!(stderr.contains("is not an MCAP file"), "{stderr}");
}

/// `--config` takes a machine file or the daemon config naming it; both run the same
/// model-based Monitor (predictions for the machine's hot-spot candidates in the events).
#[test]
fn model_based_replay_from_machine_file_or_daemon_config() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let trace = replay_dir().join("interop_mcap_ros2.mcap");
    let (a, sum, _) = run(
        std::slice::from_ref(&trace),
        load_setup(&root.join("config/machines/tg9.toml")).unwrap(),
    );
    let (b, _, _) = run(
        std::slice::from_ref(&trace),
        load_setup(&root.join("config/spiralwatch.toml")).unwrap(),
    );
    assert_eq!(a, b);
    let text = String::from_utf8(a).unwrap();
    let spiral: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|e| e["kind"] == "spiral")
        .collect();
    assert!(!spiral.is_empty(), "{}", sum.paragraph());
    let hot: Vec<&str> = spiral[0]["predicted"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["hot_spot"].as_str().unwrap())
        .collect();
    assert_eq!(hot, ["B8-journal", "sliprings"]);
    let e = load_setup(&root.join("Cargo.toml")).err().unwrap();
    assert_eq!(spiralwatch::cli::CliError::from(e).status, 2);
}
