//! The command line as people and programs meet it: the terminal forms of `replay`
//! (on a pseudo-terminal, made by util-linux `script`), `--json` on every command that
//! prints data, notes of what a command wrote, the model answering outside its tables
//! (`clamped`), no hot spot named below the match score, no identification with a
//! heat removal that is not physical, and advice that aims past the threshold at one
//! stated oil temperature.

use std::path::PathBuf;
use std::process::{Command, Output};

use num_complex::Complex64;
use serde_json::Value;
use spiralwatch::model::RotorModel;
use spiralwatch::physics::{PredictError, Predictor};
use spiralwatch::solve::FastSolver;
use spiralwatch::solve::ModelPredictor;
use spiralwatch::solve::advice::{AdviceRequest, Search, advise, advise_with_margin};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_spiralwatch"));
    c.current_dir(root());
    c
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn ok(args: &[&str]) -> Output {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `command --model MODEL --speed-rpm speed_rpm --oil-c oil_c` and `more`; it must
/// succeed.
fn at_point(command: &str, speed_rpm: &str, oil_c: &str, more: &[&str]) -> Output {
    let mut args = vec![
        command,
        "--model",
        MODEL,
        "--speed-rpm",
        speed_rpm,
        "--oil-c",
        oil_c,
    ];
    args.extend(more);
    ok(&args)
}

/// `chart --model MODEL --hot-spot B8-journal --speeds speeds` and `more`; it must
/// succeed.
fn chart(speeds: &str, more: &[&str]) -> Output {
    let mut args = vec![
        "chart",
        "--model",
        MODEL,
        "--hot-spot",
        "B8-journal",
        "--speeds",
        speeds,
    ];
    args.extend(more);
    ok(&args)
}

/// Asserts that `out` wrote nothing on stderr.
fn assert_quiet(out: &Output) {
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn json_lines(out: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect()
}

/// Runs the binary with `args` on a pseudo-terminal (stdout and stderr both on it),
/// via util-linux `script`; None when `script` is not there. The output as the
/// terminal received it (`\r\n` line ends).
fn on_terminal(args: &[&str]) -> Option<String> {
    let which = Command::new("script").arg("--version").output().ok()?;
    if !which.status.success() {
        return None;
    }
    let mut cmd = String::from("exec ");
    cmd.push_str(&shell_quote(env!("CARGO_BIN_EXE_spiralwatch")));
    for a in args {
        cmd.push(' ');
        cmd.push_str(&shell_quote(a));
    }
    let out = Command::new("script")
        .args(["-q", "-e", "-c", &cmd, "/dev/null"])
        .current_dir(root())
        .env("TERM", "dumb")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{args:?} on a terminal: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    Some(String::from_utf8_lossy(&out.stdout).replace("\r\n", "\n"))
}

fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

const TRACE: &str = "replay/b8_increasing.mcap";
const MACHINE: &str = "config/machines/tg9.toml";
const MODEL: &str = "config/models/tg9.toml";

#[test]
fn replay_on_a_terminal_prints_one_line_per_event_and_a_status_table() {
    let piped = ok(&["replay", TRACE, "--config", MACHINE]);
    let events = json_lines(&piped);
    assert!(events.len() > 3, "{}", events.len());
    let Some(text) = on_terminal(&["replay", TRACE, "--config", MACHINE, "--no-progress"]) else {
        eprintln!("util-linux script is not installed: terminal form not tested");
        return;
    };
    let lines: Vec<&str> = text.lines().collect();
    // One line per event, in order, with time, machine, level, kind and message.
    for (e, line) in events.iter().zip(&lines) {
        assert!(!line.starts_with('{'), "JSON on a terminal: {line}");
        let msg = e["message"].as_str().unwrap();
        assert!(line.ends_with(msg), "{line}\nshould end with {msg}");
        assert!(line.contains(e["kind"].as_str().unwrap()), "{line}");
        assert!(line.starts_with("2026-03-01 "), "{line}");
        assert!(line.contains(" tg1 "), "{line}");
    }
    // Then the table: a header and one row per machine, with what, where, how close.
    let head = lines
        .iter()
        .position(|l| l.starts_with("MACHINE"))
        .unwrap_or_else(|| panic!("no status table:\n{text}"));
    assert!(head >= events.len(), "{text}");
    for col in ["LEVEL", "STATE", "SEEN", "WHERE", "HOW CLOSE"] {
        assert!(lines[head].contains(col), "{}", lines[head]);
    }
    let row = lines[head + 1];
    assert!(row.starts_with("tg1"), "{row}");
    assert!(row.contains("alarm"), "{row}");
    assert!(row.contains("B8-journal (match"), "{row}");
    assert!(
        row.contains("danger 240 um pp in") || row.contains("margin"),
        "{row}"
    );
    // The closing paragraph is still there (stderr, same terminal).
    assert!(text.contains("Replayed 1 trace"), "{text}");
    // --json keeps the JSON lines on a terminal, exactly as piped.
    let json = on_terminal(&[
        "replay",
        TRACE,
        "--config",
        MACHINE,
        "--json",
        "--no-progress",
    ])
    .unwrap();
    let piped_text = String::from_utf8_lossy(&piped.stdout);
    assert!(json.starts_with(piped_text.as_ref()), "{json}");
}

#[test]
fn replay_out_says_what_it_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("events.jsonl");
    let out = ok(&["replay", TRACE, "--out", p.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    let n = std::fs::read_to_string(&p).unwrap().lines().count();
    assert!(
        err.contains(&format!("spiralwatch replay: wrote {} (", p.display()))
            && err.contains(&format!("{n} events as JSON lines")),
        "{err}"
    );
}

#[test]
fn every_daemon_command_takes_json() {
    // Nothing listens on port 1: each command fails to reach a daemon (exit 1), but
    // none refuses --json as an argument (clap's exit 2).
    for args in [
        vec!["status", "--json"],
        vec!["status", "tg1", "--json"],
        vec!["report", "tg1", "--json"],
        vec!["ack", "tg1", "--json"],
    ] {
        let mut a = args.clone();
        a.extend(["--connect", "tcp/127.0.0.1:1", "--timeout-s", "0.5"]);
        let out = run(&a);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("unexpected argument"), "{a:?}: {err}");
        assert_eq!(out.status.code(), Some(1), "{a:?}: {err}");
    }
}

#[test]
fn eigen_answers_without_the_critical_speed_search_unless_asked() {
    let out = at_point("eigen", "3000", "40", &["--json"]);
    let v = json_lines(&out);
    assert_eq!(v.len(), 2, "one object per hot spot");
    for e in &v {
        assert!(e.get("nearest_critical_speed_rpm").is_none(), "{e}");
        assert_eq!(e["clamped"], serde_json::json!([]), "{e}");
        assert!(e["alpha_per_s"].as_f64().is_some());
    }
    let text = at_point("eigen", "3000", "40", &[]);
    let t = String::from_utf8_lossy(&text.stdout);
    assert!(!t.contains("nearest critical speed"), "{t}");
    assert!(t.contains("B8-journal: alpha = "), "{t}");
    assert_quiet(&text);
}

fn clamped_of(v: &Value, quantity: &str) -> Value {
    v["clamped"]
        .as_array()
        .unwrap_or_else(|| panic!("no clamped list: {v}"))
        .iter()
        .find(|c| c["quantity"] == quantity)
        .cloned()
        .unwrap_or_else(|| panic!("{quantity} not clamped: {v}"))
}

#[test]
fn outside_the_tables_the_answer_says_what_it_used() {
    // Oil above the tables (35-60 degC): bearings and heat parameters use 60 degC.
    let out = at_point("eigen", "3000", "90", &["--json"]);
    let v = json_lines(&out);
    let b8 = v.iter().find(|e| e["hot_spot"] == "B8-journal").unwrap();
    let c = clamped_of(b8, "oil_inlet_temperature_c");
    assert_eq!(c["asked"], 90.0);
    assert_eq!(c["used"], 60.0);
    let tables: Vec<&str> = c["tables"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_str().unwrap())
        .collect();
    assert!(
        tables.contains(&"B8") && tables.contains(&"B8-journal"),
        "{tables:?}"
    );
    // Speed above the tables (up to 3300 rpm), in the text on stderr.
    let out = at_point("eigen", "5000", "45", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("spiralwatch eigen: note: speed 5000 rpm lies outside the tables of")
            && err.contains("the model uses 3300 rpm there"),
        "{err}"
    );
    // modes: the structure alone (bearings), JSON and text.
    let out = at_point("modes", "3000", "90", &["--json"]);
    let v = &json_lines(&out)[0];
    let c = clamped_of(v, "oil_inlet_temperature_c");
    assert_eq!(c["used"], 60.0);
    assert!(
        !c["tables"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t == "B8-journal"),
        "modes do not use heat parameters: {c}"
    );
    assert_quiet(&at_point("modes", "3000", "45", &[]));
    // chart over a grid reaching past the tables.
    let out = chart("3000:3600:3", &["--oil-c", "45", "--json"]);
    let c = clamped_of(&json_lines(&out)[0], "speed_rpm");
    assert_eq!(
        (c["asked"].as_f64(), c["used"].as_f64()),
        (Some(3600.0), Some(3300.0))
    );
}

#[test]
fn files_written_are_said_on_stderr() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("chart.svg");
    let csv = dir.path().join("chart.csv");
    let out = chart(
        "2000:3000:3",
        &[
            "--svg",
            svg.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("spiralwatch chart: wrote {} (", svg.display()))
            && err.contains("stability chart of B8-journal, 3 speeds"),
        "{err}"
    );
    assert!(
        err.contains(&format!("spiralwatch chart: wrote {} (", csv.display()))
            && err.contains("CSV, 3 rows"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "files only: nothing on stdout");
}

fn replay_tg9(trace: &str) -> Vec<Value> {
    json_lines(&ok(&["replay", trace, "--config", MACHINE]))
}

#[test]
fn no_candidate_is_named_below_the_match_score() {
    // One probe turning against rotation (the interop trace) and a rub: neither is
    // explained by a hot spot of tg9; the ranking is shown, no candidate named.
    for trace in ["replay/interop_mcap_ros2.mcap", "replay/spiral_rub.mcap"] {
        let events = replay_tg9(trace);
        let ranked: Vec<&Value> = events
            .iter()
            .filter(|e| e.get("ranking").is_some())
            .collect();
        assert!(!ranked.is_empty(), "{trace}: no ranked event");
        for e in ranked {
            let top = e["ranking"][0]["match_score"].as_f64().unwrap();
            assert!(top < 0.1, "{trace}: {e}");
            assert!(e.get("best_candidate").is_none(), "{trace}: {e}");
            assert!(
                e.get("identified").is_none() && e.get("advice").is_none(),
                "{e}"
            );
            let msg = e["message"].as_str().unwrap();
            assert!(msg.contains("no candidate matches (best "), "{msg}");
            assert!(!msg.contains("hot spot "), "{msg}");
        }
    }
}

#[test]
fn an_identified_q_below_zero_is_not_an_identification() {
    let model = RotorModel::load(&root().join(MODEL)).unwrap();
    let mut pred = ModelPredictor::new(model, &[]).unwrap();
    // The interop trace's one-probe spiral against rotation at 3000 rpm and 45 degC,
    // offered to sliprings (what the ranking used to name, with q = -0.021 1/s):
    // growth 1.28e-4 1/s, one turn in 7538 s against rotation.
    let s = Complex64::new(1.275e-4, -std::f64::consts::TAU / 7537.6);
    match pred.identify("sliprings", 3000.0, Some(45.0), s) {
        Err(PredictError::NotIdentifiable { reason, .. }) => assert!(
            reason.contains("q = -2.") && reason.contains("is not physical (q must be positive)"),
            "{reason}"
        ),
        other => panic!("an identification with q <= 0: {other:?}"),
    }
    // The B8 spiral of the demo identifies with a positive q.
    let b8 = Complex64::new(2.7e-4, std::f64::consts::TAU / 5528.0);
    let id = pred.identify("B8-journal", 3000.0, Some(40.0), b8).unwrap();
    assert!(id.q_per_s > 0.0, "{id:?}");
}

#[test]
fn advice_aims_at_the_margin_from_the_reported_oil_temperature() {
    let model = RotorModel::load(&root().join(MODEL)).unwrap();
    let k = model.hot_spot_index("B8-journal").unwrap();
    let mut solver = FastSolver::new(model.clone());
    let (p40, q40) = model.hot_spots[k].params.at(Some(40.0));
    let req = AdviceRequest {
        hot_spot: k,
        speed_rpm: 3000.0,
        oil_c: Some(40.0),
        param: 1.1 * p40,
        q_per_s: q40,
    };
    let margin = 2.0e-5;
    let bare = advise(&mut solver, &req).unwrap();
    let with = advise_with_margin(&mut solver, &req, margin).unwrap();
    let (Search::Found(b), Search::Found(w)) = (bare.oil, with.oil) else {
        panic!("{bare:?} {with:?}")
    };
    assert!(
        w.value > b.value,
        "the margin asks for warmer oil: {w:?} vs {b:?}"
    );
    assert!(w.alpha_per_s <= -margin, "{w:?}");
    assert_eq!(with.margin_per_s, margin);
    assert!(advise_with_margin(&mut solver, &req, -1.0).is_err());
    // In the replay: the advice starts from the oil temperature the event's
    // predictions report, and the message says that one as "now".
    let events = replay_tg9(TRACE);
    let advised: Vec<&Value> = events
        .iter()
        .filter(|e| e.get("advice").is_some())
        .collect();
    assert!(!advised.is_empty());
    for e in advised {
        let a = &e["advice"];
        let from = a["from_oil_inlet_temperature_c"].as_f64().unwrap();
        for p in e["predicted"].as_array().unwrap() {
            assert_eq!(p["oil_inlet_temperature_c"].as_f64(), Some(from), "{e}");
        }
        assert_eq!(a["margin_per_s"].as_f64(), Some(margin), "{e}");
        let msg = e["message"].as_str().unwrap();
        if a["oil"] == "raise" {
            assert!(msg.contains(&format!("(now {from:.1} degC)")), "{msg}");
            assert!(
                msg.contains("decays (alpha <= -2.0e-5 1/s) if you"),
                "{msg}"
            );
        }
    }
}

#[test]
fn json_is_accepted_by_every_command_that_prints_data() {
    // The local commands: each prints JSON on stdout with --json.
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("t.mcap");
    let csv = dir.path().join("log.csv");
    std::fs::write(
        &csv,
        "timestamp,machine,probe,speed_rpm,amplitude_um_pp,phase_lag_deg\n1772344800,tg1,B8X,3000,40,10\n",
    )
    .unwrap();
    let csv_s = csv.to_str().unwrap();
    let trace_s = trace.to_str().unwrap();
    let events = dir.path().join("e.jsonl");
    let events_s = events.to_str().unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["modes", "--model", MODEL, "--speed-rpm", "3000", "--json"],
        vec![
            "campbell",
            "--model",
            MODEL,
            "--speeds",
            "2800:3000:3",
            "--json",
        ],
        vec!["verify", "--json"],
        vec!["import-csv", csv_s, "-o", trace_s, "--json"],
        vec!["replay", trace_s, "--json", "--out", events_s],
    ];
    for c in cases {
        let out = ok(&c);
        let v = json_lines(&out);
        assert!(!v.is_empty(), "{c:?}: no JSON");
    }
}
