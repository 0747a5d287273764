//! Alarm management over Zenoh on loopback, from the CLI (issue 25 items 1 and 6): a
//! shelved alarm is recorded but not annunciated and is announced again when its shelf
//! runs out; a longer shelf than allowed is refused with one sentence; an
//! acknowledgement carries its operator and comment into the journal; the journal
//! survives a restart, bounded, as do the shelves; a machine and a probe go out of
//! service and back; a coast-down suppresses the alarm; the status carries the alarm
//! summary; a probe out of service is left out of the fit and the level, and is
//! fitted again back in service; a latched alarm outlasts a coast-down held back and
//! is announced again back at speed.
//!
//! The alarm inputs come from the repository's trace `replay/b8_increasing.mcap` (an
//! increasing spiral that reaches alarm) and from `spiralwatch simulate` (the same
//! spiral, then a coast-down, slow roll and run-up). Every test starts its own daemon
//! on `tcp/127.0.0.1:0` (multicast scouting off) and waits on conditions with
//! deadlines, never for a fixed time.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;
use spiralwatch::io::payload::Encoding;
use spiralwatch::io::trace::{TraceReader, TraceWriter};
use spiralwatch::sample::Sample;

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use common::{BIN, Proc, get_replies, run_ok, wait_liveliness};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// A daemon config for the machine file `machine` (absolute), short periods, the
/// `[alarms]` section `alarms`.
fn write_config(dir: &Path, machine: &str, alarms: &str) -> PathBuf {
    let text = format!(
        r#"
log_level = "info,zenoh=warn"
snapshot_period_s = 0.2
status_period_s = 0.5
tick_period_s = 0.2

[zenoh]
multicast_scouting = false

[[machines]]
file = "{}"

[alarms]
{alarms}
"#,
        root().join(machine).display()
    );
    common::write(dir, "spiralwatch.toml", &text)
}

/// The samples of a trace.
fn samples_of(trace: &Path) -> Vec<Sample> {
    let mut r = TraceReader::open(&[trace.to_path_buf()]).unwrap();
    let mut v = Vec::new();
    while let Some(item) = r.next_item() {
        v.push(item.unwrap());
    }
    v
}

/// Writes the samples with `from_s <= t - t0 < to_s` to a JSON trace.
fn part(samples: &[Sample], from_s: f64, to_s: f64, path: &Path) -> u64 {
    let t0 = samples[0].stamp_ns();
    let mut w = TraceWriter::create(path, Encoding::Json).unwrap();
    let mut n = 0;
    for s in samples {
        let t = (s.stamp_ns() - t0) as f64 / 1e9;
        if t >= from_s && t < to_s {
            w.write(s).unwrap();
            n += 1;
        }
    }
    w.finish().unwrap();
    n
}

/// A daemon process and the port it bound.
struct Daemon {
    p: Proc,
    port: u16,
}

impl Daemon {
    fn start(config: &Path, state: &Path) -> Daemon {
        let mut cmd = Command::new(BIN);
        cmd.args(["run", "--config"])
            .arg(config)
            .args(["--listen", "tcp/127.0.0.1:0", "--state-dir"])
            .arg(state);
        let (p, port) = common::ready_on_any_port(cmd);
        Daemon { p, port }
    }

    fn ep(&self) -> String {
        format!("tcp/127.0.0.1:{}", self.port)
    }

    /// `spiralwatch ARGS --connect <daemon>`: exit status and stdout + stderr.
    fn cli(&self, args: &[&str]) -> (i32, String) {
        let out = Command::new(BIN)
            .args(args)
            .args(["--connect", &self.ep()])
            .output()
            .unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        (out.status.code().unwrap_or(-1), text)
    }

    /// Like [`Self::cli`], which must succeed; its stdout.
    fn cli_ok(&self, args: &[&str]) -> String {
        let (code, text) = self.cli(args);
        assert_eq!(code, 0, "spiralwatch {}: {text}", args.join(" "));
        text
    }

    /// Plays part `k` of `parts` (sample counts `n`) and waits until the client has
    /// seen the daemon take it and every part before.
    async fn play_part(&self, c: &Client, parts: &[PathBuf], n: &[u64; 3], k: usize) {
        self.play(&parts[k]);
        c.wait_samples(n[..=k].iter().sum(), 0).await;
    }

    fn play(&self, trace: &Path) {
        run_ok(&[
            "play",
            &trace.to_string_lossy(),
            "--rate",
            "max",
            "--connect",
            &self.ep(),
        ]);
    }
}

/// A test-side zenoh session collecting the daemon's warnings.
struct Client {
    session: zenoh::Session,
    events: Arc<Mutex<Vec<Value>>>,
    /// Events received in all (`take` empties `events`, not this).
    total: Arc<AtomicU64>,
    _sub: zenoh::pubsub::Subscriber<()>,
    _status_sub: zenoh::pubsub::Subscriber<()>,
}

impl Client {
    async fn connect(port: u16) -> Client {
        let session = common::session_of(port).await;
        let total = Arc::new(AtomicU64::new(0));
        let n = total.clone();
        let (events, sub) = common::json_collector(&session, "spiral/*/warning", move |_| {
            n.fetch_add(1, Ordering::SeqCst);
        })
        .await;
        let puts = Arc::new(AtomicU64::new(0));
        let p = puts.clone();
        let status_sub = session
            .declare_subscriber("spiral/*/status")
            .callback(move |_| {
                p.fetch_add(1, Ordering::SeqCst);
            })
            .await
            .unwrap();
        assert!(wait_liveliness(&session, "spiral/*/monitor", Duration::from_secs(20)).await);
        // A periodic status put reaching us shows the daemon has our subscriptions
        // (declared together), so no warning is lost.
        let until = Instant::now() + Duration::from_secs(20);
        while puts.load(Ordering::SeqCst) == 0 {
            assert!(Instant::now() < until, "no status put reached the client");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        Client {
            session,
            events,
            total,
            _sub: sub,
            _status_sub: status_sub,
        }
    }

    async fn status(&self) -> Value {
        let r = get_replies(&self.session, "spiral/tg1/status", Duration::from_secs(5)).await;
        serde_json::from_slice(&r[0].payload().to_bytes()).unwrap()
    }

    /// Waits until the daemon took `n` samples in all and every event the Monitor
    /// counted since `base` (its count when this client connected) has arrived
    /// (re-announcements come on top).
    async fn wait_samples(&self, n: u64, base: u64) {
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            let st = self.status().await;
            let got = st["daemon"]["samples_in"].as_u64().unwrap_or(0);
            let counted = st["counters"]["events"].as_u64().unwrap_or(0) - base;
            let received = self.total.load(Ordering::SeqCst);
            if got >= n && received >= counted {
                return;
            }
            assert!(Instant::now() < until, "took {got} of {n} samples");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Waits until an event matching `f` has arrived.
    async fn wait_event(&self, what: &str, f: impl Fn(&Value) -> bool) -> Value {
        let until = Instant::now() + Duration::from_secs(30);
        loop {
            if let Some(e) = self.events.lock().unwrap().iter().find(|e| f(e)) {
                return e.clone();
            }
            assert!(
                Instant::now() < until,
                "no event {what}: {:?}",
                self.events()
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    fn events(&self) -> Vec<Value> {
        self.events.lock().unwrap().clone()
    }

    fn take(&self) -> Vec<Value> {
        std::mem::take(&mut *self.events.lock().unwrap())
    }

    /// The journal over Zenoh (`spiral/tg1/journal`), as JSON entries.
    async fn journal(&self) -> Vec<Value> {
        let r = get_replies(&self.session, "spiral/tg1/journal", Duration::from_secs(5)).await;
        assert_eq!(r.len(), 1);
        String::from_utf8(r[0].payload().to_bytes().to_vec())
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }
}

fn actions(j: &[Value]) -> Vec<String> {
    j.iter()
        .map(|e| e["action"].as_str().unwrap().to_string())
        .collect()
}

/// Where `action` first stands in `acts` (it must).
fn first_action(acts: &[String], action: &str) -> usize {
    acts.iter()
        .position(|x| x == action)
        .unwrap_or_else(|| panic!("{action}: {acts:?}"))
}

#[tokio::test(flavor = "multi_thread")]
async fn a_shelved_alarm_is_announced_again_at_expiry_and_the_journal_survives_a_restart() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_config(
        dir.path(),
        "config/machines/tg9.toml",
        "max_shelve_h = 2\njournal_max_entries = 10",
    );
    let state = dir.path().join("state");
    // b8_increasing reaches alarm 2.3 h in; the first 2.5 h, then the rest.
    let all = samples_of(&root().join("replay/b8_increasing.mcap"));
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    let na = part(&all, 0.0, 9000.0, &a);
    let nb = part(&all, 9000.0, 1e9, &b);
    let d = Daemon::start(&cfg, &state);
    let c = Client::connect(d.port).await;
    d.play(&a);
    c.wait_samples(na, 0).await;
    let st = c.status().await;
    assert_eq!(st["level"], "alarm");
    assert_eq!(st["alarms"]["active"], true);
    assert_eq!(st["alarms"]["unacknowledged"], true);
    assert_eq!(st["alarms"]["annunciation"], Value::Null);
    assert_eq!(st["daemon"]["alarm_summary"]["unacknowledged"], 1);
    assert!(
        c.take().iter().all(|e| e.get("annunciation").is_none()),
        "nothing held back yet"
    );

    // Acknowledged with a comment; the journal has who and why.
    let said = d.cli_ok(&[
        "ack",
        "tg1",
        "--operator",
        "carol",
        "--comment",
        "oil inlet raised to 45 degC",
    ]);
    assert!(said.contains("acknowledged (by carol)"), "{said}");
    // Longer than [alarms] max_shelve_h: refused with one sentence, exit status 2.
    let (code, said) = d.cli(&[
        "shelve",
        "tg1",
        "--for",
        "3h",
        "--reason",
        "probe work",
        "--operator",
        "alice",
    ]);
    assert_eq!(code, 2, "{said}");
    assert!(
        said.contains("shelving tg1 for 3 h is longer than the longest shelf allowed, 2 h"),
        "{said}"
    );
    let said = d.cli_ok(&[
        "shelve",
        "tg1",
        "--for",
        "1h",
        "--reason",
        "probe work",
        "--operator",
        "alice",
    ]);
    assert!(said.contains("tg1 is shelved until"), "{said}");
    let st = c.status().await;
    assert_eq!(st["alarms"]["annunciation"], "shelved");
    assert_eq!(st["alarms"]["shelved"]["operator"], "alice");
    assert_eq!(
        st["alarms"]["last_acknowledgement"]["comment"],
        "oil inlet raised to 45 degC"
    );

    // The rest of the trace: the alarm's updates while shelved are recorded but not
    // annunciated; after an hour of the daemon's time the shelf runs out and the
    // still-active alarm is announced again.
    d.play(&b);
    c.wait_samples(na + nb, 0).await;
    let again = c
        .wait_event("re-announced", |e| e["reason"] == "reannounced")
        .await;
    assert_eq!(
        (again["level"].as_str(), again["previous_level"].as_str()),
        (Some("alarm"), Some("alarm"))
    );
    assert!(again.get("annunciation").is_none());
    assert!(
        again["message"]
            .as_str()
            .unwrap()
            .contains("the shelf expired")
    );
    let ev = c.take();
    let shelved: Vec<&Value> = ev
        .iter()
        .filter(|e| e["annunciation"] == "shelved")
        .collect();
    assert!(
        !shelved.is_empty(),
        "a diagnosis update came while shelved: {ev:?}"
    );
    let until = |e: &Value| e["stamp_ns"].as_i64().unwrap();
    let t_again = until(&again);
    assert!(shelved.iter().all(|e| until(e) < t_again));
    assert!(
        ev.iter()
            .filter(|e| until(e) > t_again)
            .all(|e| e.get("annunciation").is_none()),
        "annunciated again after the shelf"
    );
    let st = c.status().await;
    assert_eq!(st["alarms"]["shelved"], Value::Null);
    assert_eq!(st["alarms"]["annunciation"], Value::Null);

    let j = c.journal().await;
    assert_eq!(
        actions(&j),
        [
            "level",
            "level",
            "level",
            "acknowledged",
            "refused",
            "shelved",
            "shelf_expired",
            "reannounced"
        ]
    );
    assert_eq!(j[3]["operator"], "carol");
    assert_eq!(j[3]["comment"], "oil inlet raised to 45 degC");
    assert!(j[4]["refusal"].as_str().unwrap().contains("longest shelf"));
    assert_eq!(
        (j[2]["previous_level"].as_str(), j[2]["level"].as_str()),
        (Some("warning"), Some("alarm"))
    );
    // The same over the CLI, as text and as JSON lines.
    let text = d.cli_ok(&["journal", "--machine", "tg1"]);
    assert!(
        text.contains("shelved  by alice") && text.contains("reason: probe work"),
        "{text}"
    );
    let lines: Vec<Value> = d
        .cli_ok(&["journal", "--json"])
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines, j);
    let since = j[5]["stamp_ns"].as_i64().unwrap().to_string();
    let tail = d.cli_ok(&["journal", "--machine", "tg1", "--json", "--since", &since]);
    assert_eq!(tail.lines().count(), 3, "{tail}");

    // A new shelf, then a restart: the journal and the shelf are read back.
    d.cli_ok(&[
        "shelve",
        "tg1",
        "--for",
        "2h",
        "--reason",
        "night shift",
        "--operator",
        "dan",
    ]);
    let before = c.journal().await;
    let shelf = c.status().await["alarms"]["shelved"].clone();
    drop(c);
    assert_eq!(d.p.stop(), Some(0));
    let d = Daemon::start(&cfg, &state);
    let c = Client::connect(d.port).await;
    assert_eq!(
        c.journal().await,
        before,
        "the journal survives the restart"
    );
    assert_eq!(
        c.status().await["alarms"]["shelved"],
        shelf,
        "so does the shelf"
    );
    // Bounded at 10 entries: four more actions push the oldest out, counted.
    for (verb, extra) in [("out-of-service", "--reason"), ("in-service", "--reason")] {
        d.cli_ok(&[
            verb,
            "tg1",
            "--probe",
            "B8X",
            extra,
            "cable check",
            "--operator",
            "erin",
        ]);
    }
    for verb in ["out-of-service", "in-service"] {
        d.cli_ok(&[
            verb,
            "tg1",
            "--probe",
            "B9X",
            "--reason",
            "cable check",
            "--operator",
            "erin",
        ]);
    }
    let j = c.journal().await;
    assert_eq!(j.len(), 10);
    assert_eq!(j[0]["seq"], 4, "the oldest three dropped");
    assert_eq!(j[9]["probe"], "B9X");
    assert_eq!(
        c.status().await["daemon"]["alarm_summary"]["journal_dropped"],
        3
    );
    let file = std::fs::read_to_string(state.join("alarm-journal.jsonl")).unwrap();
    assert!(file.lines().count() <= 1 + 12, "bounded on disk: {file}");
    drop(c);
    assert_eq!(d.p.stop(), Some(0));
}

/// A B8-journal spiral at 3000 rpm for `at_speed_s`, then a coast-down (20 min), slow
/// roll at 150 rpm (30 min), run-up (20 min) and 30 min at speed again. `head`: the
/// scenario's name, description, seed and probes.
fn coastdown_scenario(head: &str, at_speed_s: f64) -> String {
    format!(
        r#"{head}
start = "2026-03-01T06:00:00Z"
sample_interval_s = 10.0
oil_sample_interval_s = 60.0
hot_spots = ["B8-journal"]
min_speed_rpm = 30.0

[[unbalance]]
node = 200
magnitude_kg_m = 0.02
angle_deg = 30.0

[[initial_bow]]
hot_spot = "B8-journal"
offset_um = 8.0
angle_deg = 0.0

[[profile]]
duration_s = {at_speed_s:.1}
speed_rpm = 3000.0
oil_c = 40.0

[[profile]]
duration_s = 1200.0
from_rpm = 3000.0
to_rpm = 150.0
oil_c = 40.0

[[profile]]
duration_s = 1800.0
speed_rpm = 150.0
oil_c = 40.0

[[profile]]
duration_s = 1200.0
from_rpm = 150.0
to_rpm = 3000.0
oil_c = 40.0

[[profile]]
duration_s = 1800.0
speed_rpm = 3000.0
oil_c = 40.0

[noise]
sigma_um_pp = 0.5
oil_sigma_c = 0.05
"#
    )
}

/// The samples of a [`coastdown_scenario`] cut into three traces in `dir`: at speed
/// (the first `at_speed_s`), the coast-down with slow roll (the next 50 min) and the
/// run-up with the time at speed after it; their paths and sample counts.
fn coastdown_parts(dir: &Path, all: &[Sample], at_speed_s: f64) -> (Vec<PathBuf>, [u64; 3]) {
    let paths: Vec<PathBuf> = ["at_speed", "coastdown", "runup"]
        .iter()
        .map(|n| dir.join(format!("{n}.mcap")))
        .collect();
    let slow_end = at_speed_s + 3000.0;
    let n = [
        part(all, 0.0, at_speed_s, &paths[0]),
        part(all, at_speed_s, slow_end, &paths[1]),
        part(all, slow_end, 1e9, &paths[2]),
    ];
    (paths, n)
}

/// Scenario `text` (named `name`) simulated on `machine` and cut by [`coastdown_parts`]
/// after `at_speed_s`; a daemon of the machine in `dir`, a client of it, and the part
/// at speed played and taken. The parts and their sample counts.
async fn coast_down_daemon(
    dir: &Path,
    machine: &str,
    name: &str,
    text: &str,
    at_speed_s: f64,
) -> (Daemon, Client, Vec<PathBuf>, [u64; 3]) {
    let all = simulate(dir, machine, name, text);
    let (paths, n) = coastdown_parts(dir, &all, at_speed_s);
    let cfg = write_config(dir, machine, "");
    let d = Daemon::start(&cfg, &dir.join("state"));
    let c = Client::connect(d.port).await;
    d.play_part(&c, &paths, &n, 0).await;
    (d, c, paths, n)
}

/// The b8 spiral (warning after 1.5 h at 3000 rpm), 4 h at speed, then the coast-down,
/// slow roll and run-up of [`coastdown_scenario`].
fn coastdown() -> String {
    coastdown_scenario(
        r#"name = "spiral_then_coastdown"
description = "B8 journal increasing spiral at 3000 rpm, then a coast-down, slow roll and run-up"
seed = 3
probes = ["B8X", "B8Y"]"#,
        14400.0,
    )
}

#[tokio::test(flavor = "multi_thread")]
async fn out_of_service_and_back_and_a_coast_down_suppresses_the_alarm() {
    let dir = tempfile::tempdir().unwrap();
    let (d, c, paths, n) = coast_down_daemon(
        dir.path(),
        "config/machines/tg9_b8.toml",
        "coastdown",
        &coastdown(),
        14400.0,
    )
    .await;
    assert_eq!(c.status().await["level"], "warning");
    c.take();

    // A probe out of service, one that is not the machine's refused; then the machine.
    d.cli_ok(&[
        "out-of-service",
        "tg1",
        "--probe",
        "B8X",
        "--reason",
        "cable",
        "--operator",
        "bob",
    ]);
    let (code, said) = d.cli(&[
        "out-of-service",
        "tg1",
        "--probe",
        "B7X",
        "--reason",
        "x",
        "--operator",
        "bob",
    ]);
    assert_eq!(code, 2);
    assert!(
        said.contains("\"B7X\" is not a probe of tg1 (its probes: B8X, B8Y)."),
        "{said}"
    );
    let said = d.cli_ok(&[
        "out-of-service",
        "tg1",
        "--reason",
        "bearing inspection",
        "--operator",
        "bob",
    ]);
    assert!(said.contains("tg1 is out of service"), "{said}");
    let st = c.status().await;
    assert_eq!(st["alarms"]["annunciation"], "out_of_service");
    assert_eq!(
        st["alarms"]["out_of_service"]["reason"],
        "bearing inspection"
    );
    assert_eq!(
        st["alarms"]["probes_out_of_service"]["B8X"]["operator"],
        "bob"
    );
    assert_eq!(st["daemon"]["alarm_summary"]["out_of_service"], 1);
    // Back in service at speed: the active warning is announced again.
    d.cli_ok(&["in-service", "tg1", "--operator", "bob"]);
    d.cli_ok(&["in-service", "tg1", "--probe", "B8X", "--operator", "bob"]);
    let again = c
        .wait_event("re-announced", |e| e["reason"] == "reannounced")
        .await;
    assert_eq!(again["level"], "warning");
    assert!(
        again["message"]
            .as_str()
            .unwrap()
            .contains("returned to service by bob")
    );
    c.take();

    // The coast-down and slow roll: suppressed. The warning clears while coasting
    // down: that level change is recorded but not annunciated.
    d.play_part(&c, &paths, &n, 1).await;
    let st = c.status().await;
    assert_eq!(st["machine_state"], "slow_roll");
    assert_eq!(st["alarms"]["suppressed"], "slow_roll");
    assert_eq!(st["alarms"]["annunciation"], "suppressed");
    let ev = c.take();
    let cleared = ev
        .iter()
        .find(|e| e["previous_level"] == "warning" && e["level"] == "normal")
        .unwrap_or_else(|| panic!("the warning clears in the coast-down: {ev:?}"));
    assert_eq!(cleared["annunciation"], "suppressed");
    // Back at speed: no longer suppressed (nothing active to announce again).
    d.play_part(&c, &paths, &n, 2).await;
    let st = c.status().await;
    assert_eq!(st["machine_state"], "at_speed");
    assert_eq!(st["alarms"]["suppressed"], Value::Null);
    let j = c.journal().await;
    let acts = actions(&j);
    let pos = |a: &str| first_action(&acts, a);
    assert!(pos("suppressed") < pos("unsuppressed"), "{acts:?}");
    let sup = &j[pos("suppressed")];
    assert_eq!(sup["machine_state"], "coast_down");
    assert_eq!(j[pos("unsuppressed")]["machine_state"], "at_speed");
    let cleared_entry = j
        .iter()
        .find(|e| e["action"] == "level" && e["level"] == "normal")
        .unwrap();
    assert_eq!(cleared_entry["annunciation"], "suppressed");
    assert!(acts.contains(&"out_of_service".to_string()) && acts.contains(&"refused".to_string()));
    // The log: warnings at WARN with the JSON kind names; held-back events at INFO.
    let log = d.p.log();
    assert!(
        log.lines().any(|l| l.contains(" WARN ")
            && l.contains("kind=spiral")
            && l.contains("level=\"warning\"")),
        "{log}"
    );
    assert!(
        log.lines()
            .any(|l| l.contains(" INFO ") && l.contains("annunciation=suppressed")),
        "{log}"
    );
    assert!(!log.contains("ModelAdvisory"));
    drop(c);
    assert_eq!(d.p.stop(), Some(0));
}

/// Runs `spiralwatch simulate` of scenario `text` on machine file `machine` into
/// `dir/name.mcap` (JSON messages); its samples.
fn simulate(dir: &Path, machine: &str, name: &str, text: &str) -> Vec<Sample> {
    let scenario = common::write(dir, &format!("{name}.toml"), text);
    let trace = dir.join(format!("{name}.mcap"));
    run_ok(&[
        "simulate",
        "--machine",
        &root().join(machine).to_string_lossy(),
        "--scenario",
        &scenario.to_string_lossy(),
        "--encoding",
        "json",
        "-o",
        &trace.to_string_lossy(),
    ]);
    samples_of(&trace)
}

/// The samples with probe `probe`'s 1X vector replaced by a steady one (its first
/// vector plus 0.5 um pp of Gaussian noise per component, a fixed seed): the spiral
/// is left on the other probes only.
fn steady_probe(samples: &[Sample], probe: &str) -> Vec<Sample> {
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut uniform = move || {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut normal = move || {
        let (u, v) = (uniform(), uniform());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    };
    let mut first: Option<(f64, f64)> = None;
    samples
        .iter()
        .map(|s| match s {
            Sample::Vector(v) if v.probe == probe => {
                let (a, phi) = *first.get_or_insert((v.amplitude_um_pp, v.phase_lag_deg));
                let (x, y) = (
                    a * phi.to_radians().cos() + 0.5 * normal(),
                    a * phi.to_radians().sin() + 0.5 * normal(),
                );
                let mut v = v.clone();
                v.amplitude_um_pp = x.hypot(y);
                v.phase_lag_deg = y.atan2(x).to_degrees().rem_euclid(360.0);
                Sample::Vector(v)
            }
            s => s.clone(),
        })
        .collect()
}

/// 6 h at 3000 rpm with the B8 journal spiral growing from a larger bow (warning
/// within the first hour on both B8 probes).
const SPIRAL_6H: &str = r#"
name = "b8_spiral_6h"
description = "B8 journal increasing spiral at 3000 rpm, 6 h"
start = "2026-03-01T06:00:00Z"
sample_interval_s = 10.0
oil_sample_interval_s = 60.0
seed = 5
probes = ["B8X", "B8Y"]
hot_spots = ["B8-journal"]

[[unbalance]]
node = 200
magnitude_kg_m = 0.02
angle_deg = 30.0

[[initial_bow]]
hot_spot = "B8-journal"
offset_um = 30.0
angle_deg = 0.0

[[profile]]
duration_s = 21600.0
speed_rpm = 3000.0
oil_c = 40.0

[noise]
sigma_um_pp = 0.5
oil_sigma_c = 0.05
"#;

/// Whether `e` is a spiral event at warning or above that was annunciated.
fn annunciated_warning(e: &Value) -> bool {
    e["kind"] == "spiral"
        && matches!(e["level"].as_str(), Some("warning" | "alarm"))
        && e.get("annunciation").is_none()
}

#[tokio::test(flavor = "multi_thread")]
async fn a_probe_out_of_service_is_left_out_of_the_fit_and_the_level_and_taken_back() {
    let dir = tempfile::tempdir().unwrap();
    let machine = "config/machines/tg9_b8.toml";
    // The spiral on B8X alone: B8Y holds a steady vector.
    let all = steady_probe(&simulate(dir.path(), machine, "spiral", SPIRAL_6H), "B8Y");
    let paths: Vec<PathBuf> = ["before", "held", "back"]
        .iter()
        .map(|n| dir.path().join(format!("{n}.mcap")))
        .collect();
    let n = [
        part(&all, 0.0, 1200.0, &paths[0]),
        part(&all, 1200.0, 10800.0, &paths[1]),
        part(&all, 10800.0, 1e9, &paths[2]),
    ];
    let cfg = write_config(dir.path(), machine, "");
    let d = Daemon::start(&cfg, &dir.path().join("state"));
    let c = Client::connect(d.port).await;
    d.play_part(&c, &paths, &n, 0).await;
    let st = c.status().await;
    assert!(
        !matches!(st["level"].as_str(), Some("warning" | "alarm")),
        "{st}"
    );
    c.take();

    // B8X out of service for 2.7 h while its spiral grows: no fit rests on it, so
    // nothing warns; its samples are still taken and counted.
    d.cli_ok(&[
        "out-of-service",
        "tg1",
        "--probe",
        "B8X",
        "--reason",
        "probe re-mounted",
        "--operator",
        "bob",
    ]);
    d.play_part(&c, &paths, &n, 1).await;
    let st = c.status().await;
    let probe = |st: &Value, id: &str| -> Value {
        st["probes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["probe"] == id)
            .unwrap()
            .clone()
    };
    let b8x = probe(&st, "B8X");
    assert_eq!(b8x["out_of_service"], true, "{b8x}");
    assert_eq!(b8x["samples"], 0, "none of its samples enter its history");
    let last = all
        .iter()
        .filter(|s| matches!(s, Sample::Vector(v) if v.probe == "B8X"))
        .map(Sample::stamp_ns)
        .filter(|&t| t < all[0].stamp_ns() + 10_800_000_000_000)
        .max()
        .unwrap();
    assert_eq!(b8x["last_stamp_ns"], last, "its samples are still taken");
    assert_eq!(b8x["stale"], false);
    assert!(probe(&st, "B8Y").get("out_of_service").is_none());
    assert!(probe(&st, "B8Y")["samples"].as_u64().unwrap() > 0);
    assert_eq!(st["daemon"]["samples_in"], n[0] + n[1]);
    assert!(
        !matches!(st["level"].as_str(), Some("warning" | "alarm")),
        "no warning from a probe out of service: {st}"
    );
    let ev = c.take();
    assert!(
        !ev.iter()
            .any(|e| e["kind"] == "spiral"
                && matches!(e["level"].as_str(), Some("warning" | "alarm"))),
        "{ev:?}"
    );
    assert!(
        ev.iter().all(|e| !e["probes"]
            .as_array()
            .is_some_and(|p| p.iter().any(|p| p == "B8X"))
            || e["kind"] == "data_quality"),
        "no finding rests on B8X: {ev:?}"
    );

    // Back in service: B8X is fitted again from its next samples on, and warns.
    d.cli_ok(&["in-service", "tg1", "--probe", "B8X", "--operator", "bob"]);
    d.play_part(&c, &paths, &n, 2).await;
    let w = c
        .wait_event("a warning on B8X", |e| {
            annunciated_warning(e)
                && e["probes"]
                    .as_array()
                    .is_some_and(|p| p.iter().any(|p| p == "B8X"))
        })
        .await;
    assert_eq!(w["trend"], "increasing_spiral", "{w}");
    let st = c.status().await;
    assert!(probe(&st, "B8X").get("out_of_service").is_none());
    assert!(probe(&st, "B8X")["samples"].as_u64().unwrap() > 0);
    drop(c);
    assert_eq!(d.p.stop(), Some(0));
}

/// The b8 spiral on the whole tg9 train (alarm 2.3 h in), 3 h at speed, then a
/// coast-down to 150 rpm in 20 min, 30 min of slow roll, a run-up in 20 min and 30
/// min at speed: the latched alarm outlasts the coast-down.
fn alarm_coastdown() -> String {
    coastdown_scenario(
        r#"name = "alarm_then_coastdown"
description = "B8 journal increasing spiral to alarm at 3000 rpm, then a coast-down, slow roll and run-up"
seed = 1"#,
        10800.0,
    )
}

#[tokio::test(flavor = "multi_thread")]
async fn a_latched_alarm_is_suppressed_in_a_coast_down_and_announced_again_back_at_speed() {
    let dir = tempfile::tempdir().unwrap();
    let (d, c, paths, n) = coast_down_daemon(
        dir.path(),
        "config/machines/tg9.toml",
        "alarm_cd",
        &alarm_coastdown(),
        10800.0,
    )
    .await;
    let st = c.status().await;
    assert_eq!(st["level"], "alarm");
    assert_eq!(st["alarms"]["unacknowledged"], true);
    c.wait_event("the alarm", |e| {
        e["level"] == "alarm" && annunciated_warning(e)
    })
    .await;
    c.take();

    // Coast-down and slow roll: the alarm stays latched (not acknowledged), held back.
    d.play_part(&c, &paths, &n, 1).await;
    let st = c.status().await;
    assert_eq!(st["machine_state"], "slow_roll");
    assert_eq!(st["level"], "alarm", "latched through the coast-down");
    assert_eq!(st["alarms"]["annunciation"], "suppressed");
    assert_eq!(st["alarms"]["active"], true);
    let held = c.take();
    assert!(
        held.iter()
            .filter(|e| matches!(e["kind"].as_str(), Some("spiral" | "model_advisory")))
            .all(|e| e["annunciation"] == "suppressed"),
        "level events in the coast-down are held back: {held:?}"
    );

    // Back at speed: no longer suppressed, and the still-active alarm is announced
    // again, on the warning key and in the journal.
    d.play_part(&c, &paths, &n, 2).await;
    let again = c
        .wait_event("re-announced", |e| e["reason"] == "reannounced")
        .await;
    assert_eq!(
        (again["level"].as_str(), again["previous_level"].as_str()),
        (Some("alarm"), Some("alarm"))
    );
    assert!(again.get("annunciation").is_none(), "{again}");
    let msg = again["message"].as_str().unwrap();
    assert!(
        msg.contains("tg1 is still at level alarm (no longer suppressed: machine state"),
        "{msg}"
    );
    let st = c.status().await;
    assert_eq!(st["machine_state"], "at_speed");
    assert_eq!(st["alarms"]["suppressed"], Value::Null);
    assert_eq!(st["alarms"]["annunciation"], Value::Null);
    let j = c.journal().await;
    let acts = actions(&j);
    let at = |a: &str| first_action(&acts, a);
    assert!(
        at("suppressed") < at("unsuppressed") && at("unsuppressed") < at("reannounced"),
        "{acts:?}"
    );
    assert_eq!(j[at("suppressed")]["machine_state"], "coast_down");
    assert_eq!(j[at("reannounced")]["level"], "alarm");
    // From the CLI as well.
    let text = d.cli_ok(&["journal", "--machine", "tg1"]);
    assert!(text.contains("reannounced"), "{text}");
    drop(c);
    assert_eq!(d.p.stop(), Some(0));
}
