//! The events of every `replay/` trace, byte for byte, against recorded outputs
//! (`tests/golden/`): a refactor must not change what an operator receives. Each trace
//! is replayed through the binary twice, model-free and with the tg9 machine file.
//!
//! When a change is *meant* to alter the events (a new event reason, a new field, a
//! new message text), regenerate the files with
//! `SPIRALWATCH_BLESS=1 cargo test --test golden` and say why in the commit.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The replay/ traces, sorted, so a new trace cannot go unchecked.
fn traces() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("replay"))
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    v.sort();
    v
}

fn replay_events(trace: &Path, config: Option<&Path>) -> Vec<u8> {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_spiralwatch"));
    cmd.arg("replay").arg(trace);
    if let Some(c) = config {
        cmd.arg("--config").arg(c);
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "replay of {} failed: {}",
        trace.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

fn check(trace: &Path, mode: &str, config: Option<&Path>) -> Option<String> {
    let name = trace.file_stem().unwrap().to_string_lossy().to_string();
    let golden = root()
        .join("tests/golden")
        .join(format!("{name}.{mode}.jsonl"));
    let got = replay_events(trace, config);
    if std::env::var_os("SPIRALWATCH_BLESS").is_some() {
        std::fs::create_dir_all(golden.parent().unwrap()).unwrap();
        std::fs::write(&golden, &got).unwrap();
        return None;
    }
    let want = std::fs::read(&golden)
        .unwrap_or_else(|e| panic!("{}: {e} (bless to create it)", golden.display()));
    if got == want {
        return None;
    }
    let (g, w) = (
        String::from_utf8_lossy(&got),
        String::from_utf8_lossy(&want),
    );
    let line = g
        .lines()
        .zip(w.lines())
        .position(|(a, b)| a != b)
        .unwrap_or(g.lines().count().min(w.lines().count()));
    Some(format!(
        "{name} ({mode}): events differ from {} at line {} ({} lines now, {} recorded):\n  now:      {}\n  recorded: {}",
        golden.display(),
        line + 1,
        g.lines().count(),
        w.lines().count(),
        g.lines().nth(line).unwrap_or("<end>"),
        w.lines().nth(line).unwrap_or("<end>"),
    ))
}

#[test]
fn every_trace_gives_the_recorded_events_byte_for_byte() {
    let tg9 = root().join("config/machines/tg9.toml");
    let traces = traces();
    assert!(traces.len() >= 8, "replay/ lost traces: {traces:?}");
    let mut failures = Vec::new();
    for t in &traces {
        failures.extend(check(t, "model_free", None));
        failures.extend(check(t, "tg9", Some(&tg9)));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
