//! The documentation tells the truth about the repository:
//!
//! - every path that README.md, docs/*.md, config/**/README.md and the `--help` text of
//!   every subcommand cite exists in the clone, and none of them cites a file outside
//!   it (the design notes a clone does not have, `../shared`, absolute paths into a
//!   work tree); the test fails with the list of every bad citation;
//! - the example inputs in `config/examples/` are what their generators give (the
//!   physics for the heat-up history, the simulator for the historian log; set
//!   `SPIRALWATCH_BLESS_EXAMPLES=1` to rewrite them), the commands the docs show run
//!   on them, and give what the docs say.

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spiralwatch"))
}

/// Every file and directory of the clone, relative to its root ('/'-separated), without
/// build output, VCS data and local virtual environments.
fn repo_files() -> BTreeSet<String> {
    fn walk(dir: &Path, rel: &str, out: &mut BTreeSet<String>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if rel.is_empty() && ["target", ".git", ".venv-ci"].contains(&name.as_str()) {
                continue;
            }
            let r = if rel.is_empty() {
                name.clone()
            } else {
                format!("{rel}/{name}")
            };
            let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
            out.insert(r.clone());
            if is_dir {
                walk(&e.path(), &r, out);
            }
        }
    }
    let mut out = BTreeSet::new();
    walk(&root(), "", &mut out);
    out
}

/// Files of the design notes that live outside the clone: never cite them as files.
const OUTSIDE: [&str; 5] = [
    "PHYSICS.md",
    "INTERFACES.md",
    "SPEC.md",
    "STYLE.md",
    "ROS2.md",
];
/// Top-level directories of the clone: a token starting with one is a path.
const TOP_DIRS: [&str; 10] = [
    "src/",
    "docs/",
    "config/",
    "replay/",
    "tests/",
    "benches/",
    "scripts/",
    "systemd/",
    "examples/",
    ".ci/",
];
/// Extensions of the files the docs cite.
const EXTENSIONS: [&str; 12] = [
    ".md", ".toml", ".mcap", ".csv", ".svg", ".rs", ".json", ".json5", ".py", ".msg", ".service",
    ".sh",
];
/// Flags whose value is a file a command writes (it need not exist).
const OUTPUT_FLAGS: [&str; 7] = [
    "-o",
    "--out",
    "--svg",
    "--csv",
    "--report",
    "--state-dir",
    ">",
];

/// One citation that does not hold.
#[derive(Debug, Clone, PartialEq)]
struct Bad {
    line: usize,
    token: String,
    why: &'static str,
}

/// Whether `name` matches the glob `pat` (only `*`, any run of characters).
fn glob(pat: &str, name: &str) -> bool {
    match pat.split_once('*') {
        None => pat == name,
        Some((head, rest)) => {
            name.starts_with(head)
                && (0..=name.len() - head.len()).any(|k| glob(rest, &name[head.len() + k..]))
        }
    }
}

/// Normalises `a/b/../c` to `a/c`; None when it climbs out of the root.
fn normalise(p: &str) -> Option<String> {
    let mut parts: Vec<&str> = Vec::new();
    for c in p.split('/') {
        match c {
            "" | "." => {}
            ".." => {
                parts.pop()?;
            }
            c => parts.push(c),
        }
    }
    Some(parts.join("/"))
}

/// Whether `path` (relative, maybe with a `*` in its last component) names something
/// of `files`, seen from the directory `dir` of the citing file or from the root.
fn exists(files: &BTreeSet<String>, dir: &str, path: &str) -> bool {
    let path = path.trim_end_matches('/');
    let mut bases = vec![String::new()];
    if !dir.is_empty() {
        bases.insert(0, format!("{dir}/"));
    }
    for base in bases {
        let Some(full) = normalise(&format!("{base}{path}")) else {
            continue;
        };
        if full.contains('*') {
            if files.iter().any(|f| glob(&full, f)) {
                return true;
            }
        } else if files.contains(&full) {
            return true;
        }
    }
    // A bare file name ("tg9.toml", "mod.rs") names a file anywhere in the clone.
    !path.contains('/')
        && files
            .iter()
            .any(|f| f.rsplit('/').next().is_some_and(|b| glob(path, b)))
}

/// The anchors of a Markdown text's headings, as GitHub makes them: lower case,
/// punctuation dropped (but `-` and `_`), spaces as `-`; a repeated heading gets `-1`,
/// `-2`, ...
fn anchors(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut in_code = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
        }
        let Some(h) = line.strip_prefix('#') else {
            continue;
        };
        if in_code || !(h.starts_with(' ') || h.starts_with('#')) {
            continue;
        }
        let slug: String = h
            .trim_start_matches('#')
            .trim()
            .to_lowercase()
            .chars()
            .filter(|c| c.is_alphanumeric() || *c == ' ' || *c == '-' || *c == '_')
            .map(|c| if c == ' ' { '-' } else { c })
            .collect();
        let mut name = slug.clone();
        let mut k = 1;
        while out.contains(&name) {
            name = format!("{slug}-{k}");
            k += 1;
        }
        out.insert(name);
    }
    out
}

/// The bad citations of `text`, the file `own` of the clone (`""`: a help text, read
/// from the root). Markdown link targets must exist relative to the file's directory
/// (and a `#heading` in the file they name); other path-like tokens relative to that
/// directory or the root.
fn scan(text: &str, own: &str, files: &BTreeSet<String>) -> Vec<Bad> {
    let dir = own.rsplit_once('/').map_or("", |p| p.0);
    let mut bad = Vec::new();
    let mut in_code = false;
    // Files a command shown earlier in the text writes (`-o FILE`): later lines may
    // read them.
    let mut written: BTreeSet<String> = BTreeSet::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        if line.trim_start().starts_with("```") {
            in_code = !in_code;
        }
        // Markdown links: [text](target).
        let mut links: Vec<&str> = Vec::new();
        let mut rest = line;
        while let Some(k) = rest.find("](") {
            let after = &rest[k + 2..];
            let Some(end) = after.find(')') else { break };
            let full_target = &after[..end];
            let (target, fragment) = full_target.split_once('#').unwrap_or((full_target, ""));
            links.push(full_target);
            let external = ["http://", "https://", "mailto:"]
                .iter()
                .any(|p| after.starts_with(p));
            if !external {
                let file = if target.is_empty() {
                    Some(own.to_string())
                } else {
                    normalise(&format!("{dir}/{target}"))
                        .filter(|f| files.contains(f.trim_end_matches('/')))
                };
                match file {
                    None => bad.push(Bad {
                        line: n,
                        token: full_target.to_string(),
                        why: "link target does not exist",
                    }),
                    Some(f) if !fragment.is_empty() && f.ends_with(".md") => {
                        let text = if target.is_empty() {
                            Some(text.to_string())
                        } else {
                            std::fs::read_to_string(root().join(&f)).ok()
                        };
                        if !text.is_some_and(|t| anchors(&t).contains(fragment)) {
                            bad.push(Bad {
                                line: n,
                                token: full_target.to_string(),
                                why: "link to a heading that does not exist",
                            });
                        }
                    }
                    Some(_) => {}
                }
            }
            rest = &after[end..];
        }
        // Path-like tokens.
        let tokens: Vec<&str> = line
            .split(|c: char| c.is_whitespace() || "`()[]\"',;|=".contains(c))
            .filter(|t| !t.is_empty())
            .collect();
        for (k, raw) in tokens.iter().enumerate() {
            let t = raw.trim_end_matches(['.', ':', '!', '?']);
            let t = t.trim_start_matches("./");
            let t = t.split('#').next().unwrap_or(t);
            if t.is_empty() || t.contains("://") || links.contains(raw) {
                continue;
            }
            if OUTSIDE
                .iter()
                .any(|o| t == *o || t.ends_with(&format!("/{o}")))
                || t.contains("../shared")
                || t.contains("/work/")
            {
                bad.push(Bad {
                    line: n,
                    token: t.to_string(),
                    why: "cites a file outside the clone",
                });
                continue;
            }
            let pathy = TOP_DIRS.iter().any(|d| t.starts_with(d))
                || t.starts_with("../")
                || EXTENSIONS
                    .iter()
                    .any(|e| t.ends_with(e) && t.len() > e.len());
            if !pathy || t.starts_with('/') || t.starts_with('~') || t.starts_with('-') {
                continue;
            }
            // Placeholders (`<machine>`, `{a,b}`, `$VAR`) and metavariables (`LOG.csv`).
            if t.contains(['<', '>', '{', '}', '$', '@']) && !t.starts_with("systemd/") {
                continue;
            }
            let stem = t.rsplit('/').next().unwrap_or(t);
            let stem = stem.split('.').next().unwrap_or(stem);
            if !stem.is_empty()
                && stem != "README"
                && stem
                    .chars()
                    .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
            {
                continue;
            }
            if k > 0 && OUTPUT_FLAGS.contains(&tokens[k - 1]) {
                written.insert(t.to_string());
                continue;
            }
            if !written.contains(t) && !exists(files, dir, t) {
                bad.push(Bad {
                    line: n,
                    token: t.to_string(),
                    why: if in_code {
                        "path in a command does not exist"
                    } else {
                        "path does not exist"
                    },
                });
            }
        }
    }
    bad
}

/// Every subcommand of the binary, from its top-level help.
fn subcommands() -> Vec<String> {
    let out = bin().arg("--help").output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

#[test]
fn every_path_the_docs_and_the_help_cite_exists() {
    let files = repo_files();
    let mut docs: Vec<String> = vec!["README.md".into()];
    docs.extend(
        files
            .iter()
            .filter(|f| {
                (f.starts_with("docs/") && f.ends_with(".md") && f.matches('/').count() == 1)
                    || (f.starts_with("config/") && f.ends_with("/README.md"))
            })
            .cloned(),
    );
    assert!(docs.len() >= 8, "found only {docs:?}");
    let mut report = Vec::new();
    for d in &docs {
        let text = std::fs::read_to_string(root().join(d)).unwrap();
        for b in scan(&text, d, &files) {
            report.push(format!("{d}:{}: `{}`: {}", b.line, b.token, b.why));
        }
    }
    let commands = subcommands();
    assert!(
        commands.len() >= 15 && commands.iter().any(|c| c == "eigen"),
        "{commands:?}"
    );
    let mut help = vec![("spiralwatch --help".to_string(), vec!["--help".to_string()])];
    help.extend(commands.iter().map(|c| {
        (
            format!("spiralwatch {c} --help"),
            vec![c.clone(), "--help".into()],
        )
    }));
    for (name, args) in help {
        let out = bin().args(&args).output().unwrap();
        assert!(out.status.success(), "{name} failed");
        let text = String::from_utf8(out.stdout).unwrap();
        for b in scan(&text, "", &files) {
            report.push(format!(
                "`{name}` line {}: `{}`: {}",
                b.line, b.token, b.why
            ));
        }
    }
    assert!(
        report.is_empty(),
        "{} bad citations:\n{}",
        report.len(),
        report.join("\n")
    );
}

#[test]
fn the_scanner_finds_what_it_must() {
    let files: BTreeSet<String> = [
        "README.md",
        "docs",
        "docs/physics.md",
        "config",
        "config/machines",
        "config/machines/tg9.toml",
    ]
    .into_iter()
    .map(String::from)
    .collect();
    let text = "See PHYSICS.md §1, [physics](physics.md), [gone](nope.md),\n\
        `config/machines/tg9.toml`, `config/machines/*.toml`, `src/missing.rs`,\n\
        ../shared/design/SPEC.md, `spiralwatch replay LOG.csv -o out.mcap`,\n\
        tg9.toml and `spiral/<machine>/status` and ../README.md.\n\
        [up](#top-heading), [down](#nowhere)\n\
        # Top heading";
    let bad = scan(text, "docs/guide.md", &files);
    let tokens: Vec<&str> = bad.iter().map(|b| b.token.as_str()).collect();
    assert_eq!(
        tokens,
        [
            "nope.md",
            "PHYSICS.md",
            "src/missing.rs",
            "../shared/design/SPEC.md",
            "#nowhere"
        ],
        "{bad:?}"
    );
    assert_eq!(bad[0].why, "link target does not exist");
    assert_eq!(bad[1].why, "cites a file outside the clone");
    assert_eq!(bad[1].line, 1);
    assert_eq!(bad[2].line, 2);
    assert_eq!(bad[4].why, "link to a heading that does not exist");
    assert!(glob("*.toml", "tg9.toml") && !glob("*.toml", "tg9.json"));
}

// ---------------------------------------------------------------------------------
// Example inputs.

/// The heat-up history's physics: the B8 journal hot spot of config/models/tg9.toml
/// at 40 degC oil (p, q of the model there), heated constantly at 3000 rpm with the
/// orbit radius of eq. (29) for the bearing numbers below.
const HEAT_P: f64 = 1.0680744782685438e-4;
const HEAT_Q_PER_S: f64 = 1.0 / 300.0;
const HEAT_DELTA_Q_W: f64 = 20_000.0;
const HEAT_POWER_LOSS_W: f64 = 250_000.0;
const HEAT_FILM_M: f64 = 150e-6;
/// Measurement noise of the deflection, m (1 um).
const HEAT_NOISE_M: f64 = 1e-6;

/// The command the engineer guide shows for the history (and this test runs).
const ESTIMATE_ARGS: &str = "estimate --history config/examples/b8_heatup.csv --speed-rpm 3000 --delta-q 20000 --power-loss-w 250000 --film-thickness-m 150e-6";
/// The commands the engineer guide shows for the CSV log.
const IMPORT_ARGS: &str = "import-csv config/examples/b8_historian.csv -o b8_historian.mcap";
const REPLAY_ARGS: &str = "replay b8_historian.mcap --config config/machines/tg9.toml";

/// A deterministic standard normal stream (SplitMix64 and Box-Muller), the same on
/// every platform and crate version.
struct Gauss(u64);

impl Gauss {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// `config/examples/b8_heatup.csv`: eq. (22), `rho_T = c/q (1 - exp(-q t))` with
/// `c = p Omega rho` (25) and rho from (29), every 30 s for 40 min, plus 1 um of noise.
fn heat_up_history() -> String {
    let omega = 3000.0 * std::f64::consts::TAU / 60.0;
    let rho = std::f64::consts::PI * HEAT_DELTA_Q_W * HEAT_FILM_M / (2.0 * HEAT_POWER_LOSS_W);
    let c = HEAT_P * omega * rho;
    let mut g = Gauss(22);
    let mut out = String::from("time_s,deflection\n");
    for k in 0..=80 {
        let t = 30.0 * k as f64;
        let clean = c / HEAT_Q_PER_S * (1.0 - (-HEAT_Q_PER_S * t).exp());
        let noisy = if k == 0 {
            0.0
        } else {
            clean + HEAT_NOISE_M * g.normal()
        };
        out.push_str(&format!("{t:.0},{noisy:.4e}\n"));
    }
    out
}

/// `config/examples/b8_historian.csv`: the simulator's trace of
/// `config/examples/b8_historian.toml` on the demo machine, written as a historian
/// export (RFC 3339 times, one row per probe and minute), with one row that the
/// historian marked as a communication failure.
fn historian_log() -> String {
    use spiralwatch::config::{Files, load_machine};
    use spiralwatch::sample::Sample;
    use spiralwatch::sim::{Scenario, simulate_samples};
    let m = load_machine(Files::Disk, &root().join("config/machines/tg9.toml")).unwrap();
    let path = root().join("config/examples/b8_historian.toml");
    let sc = Scenario::from_toml_str(
        &std::fs::read_to_string(&path).unwrap(),
        "config/examples/b8_historian.toml",
    )
    .unwrap();
    let tr = simulate_samples(&m.config, m.model.clone().unwrap(), &sc).unwrap();
    let mut out = String::from("timestamp,machine,probe,speed_rpm,amplitude_um_pp,phase_lag_deg\n");
    let mut row = 0;
    for s in &tr.samples {
        let Sample::Vector(v) = s else { continue };
        row += 1;
        let t = chrono::DateTime::from_timestamp(
            v.stamp_ns.div_euclid(1_000_000_000),
            v.stamp_ns.rem_euclid(1_000_000_000) as u32,
        )
        .unwrap()
        .format("%Y-%m-%dT%H:%M:%SZ");
        let (amp, phase) = if row == 400 {
            ("I/O Timeout".to_string(), "I/O Timeout".to_string())
        } else {
            (
                format!("{:.2}", v.amplitude_um_pp),
                format!("{:.1}", v.phase_lag_deg.rem_euclid(360.0)),
            )
        };
        out.push_str(&format!(
            "{t},{},{},{:.1},{amp},{phase}\n",
            v.machine, v.probe, v.speed_rpm
        ));
    }
    out
}

#[test]
fn example_inputs_are_what_their_generators_give() {
    let bless = std::env::var_os("SPIRALWATCH_BLESS_EXAMPLES").is_some();
    for (file, text) in [
        ("config/examples/b8_heatup.csv", heat_up_history()),
        ("config/examples/b8_historian.csv", historian_log()),
    ] {
        let path = root().join(file);
        if bless {
            std::fs::write(&path, &text).unwrap();
        }
        let shipped = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            shipped == text,
            "{file} is not what its generator in tests/docs.rs gives; regenerate it with \
             SPIRALWATCH_BLESS_EXAMPLES=1 cargo test --locked --test docs"
        );
    }
}

fn run(args: &str, dir: &Path) -> std::process::Output {
    common::succeeded(bin().current_dir(dir).args(args.split_whitespace()))
}

#[test]
fn estimate_on_the_example_history_recovers_the_models_p_and_q() {
    let guide = std::fs::read_to_string(root().join("docs/engineering.md")).unwrap();
    assert!(
        guide.contains(&format!("spiralwatch {ESTIMATE_ARGS}")),
        "docs/engineering.md does not show the command this test runs"
    );
    let out = run(&format!("{ESTIMATE_ARGS} --json"), &root());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let ls = &v["least_squares"];
    let (q, p) = (ls["q_per_s"].as_f64().unwrap(), ls["p"].as_f64().unwrap());
    // 1 um of noise on a 190 um bow: q and p within 2 % of the model's.
    assert!((q / HEAT_Q_PER_S - 1.0).abs() < 0.02, "q = {q}: {v}");
    assert!((p / HEAT_P - 1.0).abs() < 0.02, "p = {p}: {v}");
    // The two-point formulas (23, 24) are close but noisier.
    let q2 = v["two_point"]["q_per_s"].as_f64().unwrap();
    assert!((q2 / HEAT_Q_PER_S - 1.0).abs() < 0.1, "{v}");
    // p/q is past the model's threshold at 40 degC (the spiral increases there).
    assert!(ls["ratio_over_q"].as_f64().unwrap() > 0.02, "{v}");
}

#[test]
fn import_csv_and_replay_of_the_example_log_warn_of_the_b8_spiral() {
    let guide = std::fs::read_to_string(root().join("docs/engineering.md")).unwrap();
    for args in [IMPORT_ARGS, REPLAY_ARGS] {
        assert!(
            guide.contains(&format!("spiralwatch {args}")),
            "docs/engineering.md does not show `spiralwatch {args}`"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    // The commands as the guide gives them, from a clone's root: the trace goes to a
    // temporary directory instead.
    let trace = dir.path().join("b8_historian.mcap");
    let out = run(
        &IMPORT_ARGS.replace("b8_historian.mcap", trace.to_str().unwrap()),
        &root(),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 401:"), "the bad row is named: {err}");
    assert!(err.contains("963 of 964 rows written"), "{err}");
    let out = run(
        &REPLAY_ARGS.replace("b8_historian.mcap", trace.to_str().unwrap()),
        &root(),
    );
    let events: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let warned = events
        .iter()
        .filter(|e| {
            e["kind"] == "spiral"
                && ["warning", "alarm"].contains(&e["level"].as_str().unwrap_or(""))
        })
        .collect::<Vec<_>>();
    assert!(!warned.is_empty(), "no warning: {events:?}");
    assert!(
        // Without oil temperatures the match score stays below the floor, so no
        // candidate is named; the ranking still puts the B8 journal first.
        warned
            .iter()
            .all(|e| e["best_candidate"] == "B8-journal"
                || e["ranking"][0]["hot_spot"] == "B8-journal"),
        "{warned:?}"
    );
}
