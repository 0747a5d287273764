//! Hardening II (issue 24 item 5): `run --check` runs every validation the start runs.
//! Each config here used to pass `--check` and then fail or mislead at start: a key
//! prefix zenoh refuses, the shipped ACL file whose user/password dictionary does not
//! exist, endpoints that listen nowhere or speak no protocol of this build, a recorder
//! directory that cannot be created, a model of a billion shaft elements (3.4 GB in
//! 20 s). Now `--check` refuses each with one sentence (exit 2), and so does the start.
//! Every shipped daemon config passes `--check`, or fails with the documented sentence
//! naming what the user must provide.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use common::{BIN, Proc, free_port, write};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn machine(model: &Path) -> String {
    format!(
        r#"[[machines]]
inline = {{ machine = "tg1", rotation = "h_to_v", model = "{}", hot_spots = ["B8-journal"], oil_bearing = "B8", speed_class_rpm = 3000, probes = [{{ id = "B8X", bearing = "B8", angle_deg = 45 }}] }}
"#,
        model.display()
    )
}

/// A config: `head` (top-level keys), tg1 on `model`, `[zenoh]` with `zenoh` and
/// `tail` (tables).
fn config(head: &str, model: &Path, zenoh: &str, tail: &str) -> String {
    format!(
        "log_level = \"info,zenoh=warn\"\n{head}\n{}\n[zenoh]\nmulticast_scouting = false\ngossip_scouting = false\n{zenoh}\n{tail}\n",
        machine(model)
    )
}

fn tg9() -> PathBuf {
    root().join("config/models/tg9.toml")
}

fn check(cfg: &Path) -> Output {
    Command::new(BIN)
        .args(["run", "--check", "--config"])
        .arg(cfg)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn configs_that_misled_at_start_are_refused_by_check_and_start() {
    let dir = tempfile::tempdir().unwrap();
    // A model of a billion shaft elements: tg9 with its first element's count raised.
    let huge = std::fs::read_to_string(tg9()).unwrap();
    let at = huge.find("count = ").expect("tg9 has counts");
    let end = at + huge[at..].find('\n').unwrap();
    let huge = format!("{}count = 1000000000{}", &huge[..at], &huge[end..]);
    let huge = write(dir.path(), "huge.toml", &huge);
    let acl = root().join("config/zenoh/acl.json5");
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "key prefix with an empty segment",
            config("", &tg9(), "key_prefix = \"a//b\"", ""),
            "`zenoh.key_prefix`",
        ),
        (
            "the shipped ACL without its dictionary",
            config(
                "",
                &tg9(),
                &format!("config_file = \"{}\"", acl.display()),
                "",
            ),
            "`transport/auth/usrpwd/dictionary_file` names /etc/spiralwatch/zenoh-users.txt, which cannot be read",
        ),
        (
            "an endpoint without an address",
            config("", &tg9(), "listen = [\"tcp/not-an-address\"]", ""),
            "without a port",
        ),
        (
            "an endpoint of no protocol of this build",
            config("", &tg9(), "listen = [\"xyz/127.0.0.1:17499\"]", ""),
            "has protocol \"xyz\"",
        ),
        (
            "a recorder directory that cannot be created",
            config(
                "",
                &tg9(),
                "",
                "[recorder]\nenabled = true\ndir = \"/proc/1/nope\"\n",
            ),
            "`recorder.dir` /proc/1/nope",
        ),
        (
            "a billion shaft elements",
            config("", &huge, "", ""),
            "beyond the limit of 1000",
        ),
    ];
    for (what, text, needle) in cases {
        let cfg = write(dir.path(), "c.toml", &text);
        let mut child = Command::new(BIN)
            .args(["run", "--check", "--config"])
            .arg(&cfg)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let (code, peak_kib) = common::wait_peak_kib(&mut child);
        assert_eq!(code, 2, "{what}: --check must refuse");
        // The model's size is refused before it is assembled (it used to take 3.4 GB).
        assert!(peak_kib < 200 * 1024, "{what}: peak {peak_kib} KiB");
        let out = check(&cfg);
        let err = stderr(&out);
        assert!(err.contains(needle), "{what}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{what}: one sentence: {err}");
        assert!(
            !err.contains("panicked") && !err.contains(".rs:") && !err.contains(".cargo"),
            "{what}: {err}"
        );
        // The start refuses it the same way, before it says it is ready.
        let mut cmd = Command::new(BIN);
        cmd.args(["run", "--config"])
            .arg(&cfg)
            .arg("--state-dir")
            .arg(dir.path().join("state"));
        // (No --listen: the config's endpoints are the ones under test.)
        let mut d = Proc::spawn(cmd, false);
        assert_eq!(
            d.wait_exit(Duration::from_secs(60)),
            Some(2),
            "{what}: {}",
            d.log()
        );
        let log = d.log();
        assert!(log.contains(needle), "{what}: {log}");
        assert!(!log.contains("daemon ready"), "{what}: {log}");
    }
}

/// Every shipped daemon config passes `--check` as shipped, or fails with the
/// documented sentence naming the file the user must provide (the production config's
/// ACL needs its user/password dictionary, docs/hardening.md); given that file, it
/// passes.
#[test]
fn every_shipped_config_passes_check_or_says_what_to_provide() {
    let mut configs: Vec<PathBuf> = ["config", "config/site"]
        .iter()
        .flat_map(|d| std::fs::read_dir(root().join(d)).unwrap().flatten())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    configs.sort();
    assert!(configs.len() >= 4, "{configs:?}");
    let dir = tempfile::tempdir().unwrap();
    for cfg in configs {
        let text = std::fs::read_to_string(&cfg).unwrap();
        // The state directory of a shipped config is the installed one: check it here.
        let out = Command::new(BIN)
            .args(["run", "--check", "--state-dir"])
            .arg(dir.path().join("state"))
            .arg("--config")
            .arg(&cfg)
            .output()
            .unwrap();
        let err = stderr(&out);
        if out.status.success() {
            continue;
        }
        assert_eq!(out.status.code(), Some(2), "{}: {err}", cfg.display());
        assert!(
            text.contains("zenoh/acl.json5")
                && err.contains("`transport/auth/usrpwd/dictionary_file` names /etc/spiralwatch/zenoh-users.txt, which cannot be read")
                && err.contains("provide that file"),
            "{}: {err}",
            cfg.display()
        );
        // With the dictionary in place (here: the ACL copied with its path changed),
        // the same config passes.
        let users = write(dir.path(), "users.txt", "dcs:pw\noperator:pw\n");
        let acl = std::fs::read_to_string(root().join("config/zenoh/acl.json5"))
            .unwrap()
            .replace("/etc/spiralwatch/zenoh-users.txt", users.to_str().unwrap());
        let acl = write(dir.path(), "acl.json5", &acl);
        let out = Command::new(BIN)
            .args(["run", "--check", "--state-dir"])
            .arg(dir.path().join("state"))
            .arg("--zenoh-config")
            .arg(&acl)
            .arg("--config")
            .arg(&cfg)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}: {}", cfg.display(), stderr(&out));
    }
}

/// Good endpoints and prefixes still pass, and a daemon on them starts: the checks
/// refuse only what cannot work.
#[test]
fn good_endpoints_and_prefixes_pass_and_start() {
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let cfg = write(
        dir.path(),
        "c.toml",
        &config(
            "",
            &tg9(),
            &format!("key_prefix = \"plant/unit1\"\nlisten = [\"tcp/127.0.0.1:{port}\"]"),
            "",
        ),
    );
    let out = check(&cfg);
    assert!(out.status.success(), "{}", stderr(&out));
    let mut cmd = Command::new(BIN);
    cmd.args(["run", "--config"])
        .arg(&cfg)
        .arg("--state-dir")
        .arg(dir.path().join("state"));
    let d = Proc::spawn(cmd, false);
    d.wait_log("spiralwatch daemon ready", Duration::from_secs(60));
    assert_eq!(d.stop(), Some(0));
}
