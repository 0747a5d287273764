//! The daemon over ROS 2 DDS (issue 10): `play --ros2` of a `replay/` trace into
//! `run --ros2` gives on /spiral/warnings the events of `replay`, and /diagnostics
//! shows the machine at the right level; an independent DDS implementation (Eclipse
//! Cyclone DDS through its Python binding) publishes Vector1X and receives
//! SpiralWarning and DiagnosticArray; bad ROS 2 input is counted and a burst of 1000
//! samples loses none; `status` keeps working over Zenoh beside ROS 2.
//!
//! Not one packet may leave the machine, and DDS discovers by multicast on every
//! interface: each test therefore runs itself again inside a private network namespace
//! (`unshare -n`, with `-r` when not root), where only `lo` exists, brought up with
//! multicast routed to it. The daemon, `play` and the peers all run inside it. Where a
//! namespace cannot be made the test says so and passes without running.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;
use spiralwatch::daemon::ros2::dds::{DdsNode, RawCdr, RawReader, RawWriter, wait_for_reader};
use spiralwatch::daemon::ros2::msgs::{self, DiagnosticArray, level};
use spiralwatch::io::payload::{Encoding, encode};
use spiralwatch::io::warning::decode_event_cdr;
use spiralwatch::sample::{Sample, Vector1X};

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use common::{
    Proc, T0, assert_peak_within_32_mib, free_port, items_of, levels, ready_daemon,
    replay_command_events, run_ok, status_command, vm_kib,
};

const INSIDE: &str = "SPIRALWATCH_TEST_NETNS";

/// True inside the test's private network namespace (go on with the test). Outside,
/// runs this test binary again for `test` inside a new namespace, asserts that it
/// passed, and returns false (the caller returns).
fn in_private_netns(test: &str) -> bool {
    if std::env::var_os(INSIDE).is_some() {
        return true;
    }
    let root = Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false);
    let flags = if root { "-n" } else { "-rn" };
    let probe = Command::new("unshare")
        .args([flags, "true"])
        .stderr(Stdio::null())
        .status();
    if !probe.map(|s| s.success()).unwrap_or(false) {
        assert!(
            std::env::var_os("CI").is_none(),
            "{test}: cannot make a private network namespace (unshare {flags}) on CI"
        );
        eprintln!(
            "{test}: SKIPPED: cannot make a private network namespace (unshare {flags} failed), and DDS tests run only inside one so that no packet leaves loopback"
        );
        return false;
    }
    let exe = std::env::current_exe().unwrap();
    let script = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$0\" \"$@\"";
    let st = Command::new("unshare")
        .args([flags, "--", "sh", "-c", script])
        .arg(exe)
        .args([test, "--exact", "--nocapture", "--test-threads=1"])
        .env(INSIDE, "1")
        .status()
        .unwrap();
    assert!(st.success(), "{test} failed inside its network namespace");
    false
}

/// A daemon process (stderr collected) and the port its Zenoh listens on.
struct Daemon {
    proc: Proc,
    port: u16,
}

impl Daemon {
    /// `run --config config --ros2 --ros2-domain domain`, ready.
    fn start(config: &Path, domain: u16) -> Daemon {
        let port = free_port();
        let dom = domain.to_string();
        let d = Daemon {
            proc: ready_daemon(config, port, &["--ros2", "--ros2-domain", &dom]),
            port,
        };
        assert!(
            d.log().contains("ros2 transport ready (dds)"),
            "{}",
            d.log()
        );
        d
    }

    fn log(&self) -> String {
        self.proc.log()
    }

    fn stop(self) -> Option<i32> {
        self.proc.stop()
    }

    /// Stops the daemon: it must not have panicked and must exit 0.
    fn stop_clean(self) {
        assert!(!self.log().contains("panicked"), "{}", self.log());
        assert_eq!(self.stop(), Some(0));
    }

    /// tg1's status through the `status` command over the daemon's Zenoh.
    fn status(&self) -> Value {
        status_command(self.port)
    }

    /// Waits until the daemon has handed `n` samples to the Monitor.
    fn wait_samples(&self, n: u64) -> Value {
        self.wait_status(&format!("{n} samples"), |st| {
            st["daemon"]["samples_in"].as_u64() >= Some(n)
        })
    }

    /// Polls the status until `done` holds (deadline 120 s); that status.
    fn wait_status(&self, what: &str, done: impl Fn(&Value) -> bool) -> Value {
        let until = Instant::now() + Duration::from_secs(120);
        loop {
            let st = self.status();
            if done(&st) {
                return st;
            }
            assert!(Instant::now() < until, "daemon never reached {what}: {st}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// Everything a reader holds now.
fn drain(r: &RawReader) -> Vec<Vec<u8>> {
    r.drain_read_notifications();
    let mut out = Vec::new();
    while let Ok(Some(c)) = r.try_take_one() {
        out.push(c.into_value().0);
    }
    out
}

/// A test-side ROS 2 node listening to the daemon's outputs.
struct Listener {
    _node: DdsNode,
    warnings: RawReader,
    diagnostics: RawReader,
    got_w: Vec<Value>,
    got_d: Vec<DiagnosticArray>,
}

impl Listener {
    fn new(domain: u16) -> Listener {
        let node = DdsNode::new(domain, "/", "test_listener", &[]).unwrap();
        let warnings = node.reader(&msgs::TOPIC_WARNINGS, 100_000).unwrap();
        let diagnostics = node.reader(&msgs::TOPIC_DIAGNOSTICS, 1000).unwrap();
        Listener {
            _node: node,
            warnings,
            diagnostics,
            got_w: Vec::new(),
            got_d: Vec::new(),
        }
    }

    fn poll(&mut self) {
        for b in drain(&self.warnings) {
            let e = decode_event_cdr(&b).unwrap();
            self.got_w.push(serde_json::to_value(e).unwrap());
        }
        for b in drain(&self.diagnostics) {
            self.got_d.push(DiagnosticArray::decode(&b).unwrap());
        }
    }

    /// Polls until `n` warnings have come and nothing more comes for a moment.
    fn wait_warnings(&mut self, n: usize) {
        let until = Instant::now() + Duration::from_secs(60);
        while self.got_w.len() < n {
            assert!(
                Instant::now() < until,
                "{} of {n} warnings",
                self.got_w.len()
            );
            std::thread::sleep(Duration::from_millis(50));
            self.poll();
        }
        std::thread::sleep(Duration::from_millis(700));
        self.poll();
    }

    /// Polls until a DiagnosticArray whose machine status is at `lvl`.
    fn wait_diagnostics(&mut self, lvl: u8) -> DiagnosticArray {
        let until = Instant::now() + Duration::from_secs(20);
        loop {
            self.poll();
            if let Some(a) = self.got_d.last()
                && a.status.first().map(|s| s.level) == Some(lvl)
            {
                return a.clone();
            }
            assert!(
                Instant::now() < until,
                "no diagnostics at level {lvl}: {:?}",
                self.got_d.last()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// A config of the tg9 machine (model-based), short periods, ROS 2 section `ros2`.
fn tg9_config(dir: &Path, ros2: &str) -> PathBuf {
    common::tg9_config(dir, "data_quality_interval_s = 0\n", ros2)
}

/// A temporary directory with [`tg9_config`] (no ROS 2 section) and a daemon of it on
/// ROS 2 `domain`.
fn tg9_daemon(domain: u16) -> (tempfile::TempDir, Daemon) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tg9_config(dir.path(), "");
    let d = Daemon::start(&cfg, domain);
    (dir, d)
}

/// Issue 10's acceptance: `play --ros2` of a `replay/` trace into `run --ros2` gives on
/// /spiral/warnings exactly the events that `replay` gives for it, and /diagnostics
/// shows the machine in alarm; `status` answers over Zenoh beside ROS 2. Run with the
/// default hold-back of the topic merge and with none: `play` acknowledges one topic
/// before it writes the other, so the merge's empty-reader rule alone keeps the order.
#[test]
fn play_ros2_of_a_replay_trace_gives_the_replay_events_over_dds() {
    if !in_private_netns("play_ros2_of_a_replay_trace_gives_the_replay_events_over_dds") {
        return;
    }
    play_ros2_into_the_daemon("", 3);
    play_ros2_into_the_daemon("reorder_window_s = 0", 13);
}

fn play_ros2_into_the_daemon(ros2: &str, domain: u16) {
    let dir = tempfile::tempdir().unwrap();
    // RustDDS readers acknowledge what they receive, taken or not, and keep the latest
    // `input_history_depth`: `play --rate max` is not slowed down by the Monitor, so
    // the history holds the whole trace (a daemon on a loaded machine may fall behind
    // by more than the default 10000; it would count the loss in `inputs_lost`).
    let cfg = tg9_config(
        dir.path(),
        &format!("[ros2]\ninput_history_depth = 50000\n{ros2}"),
    );
    let (trace, expected) = common::oil_step_replay(&cfg, dir.path());
    let n = items_of(&trace);
    let dom = domain.to_string();
    let d = Daemon::start(&cfg, domain);
    let mut l = Listener::new(domain);
    let out = run_ok(&[
        "play",
        &trace.to_string_lossy(),
        "--ros2",
        "--ros2-domain",
        &dom,
        "--rate",
        "max",
        "--json",
    ]);
    let summary: Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(summary["published"].as_u64(), Some(n), "{summary}");
    let st = d.wait_samples(n);
    assert_eq!(st["daemon"]["samples_in"].as_u64(), Some(n), "{st}");
    assert_eq!(st["daemon"]["inputs_lost"].as_u64(), Some(0), "{st}");
    assert_eq!(st["level"], "alarm", "{st}");
    l.wait_warnings(expected.len());
    assert_eq!(levels(&l.got_w), levels(&expected));
    assert_eq!(
        l.got_w, expected,
        "events over ROS 2 ({ros2:?}) differ from the replay command's"
    );
    let a = l.wait_diagnostics(level::ERROR);
    let m = &a.status[0];
    assert_eq!(
        (m.hardware_id.as_str(), m.name.as_str()),
        ("tg1", "spiralwatch: tg1")
    );
    assert_eq!(m.value("level"), Some("alarm"));
    assert!(
        m.value("growth_rate_per_s")
            .is_some_and(|g| g.parse::<f64>().is_ok()),
        "{m:?}"
    );
    let candidates: Vec<&str> = a.status[1..].iter().map(|s| s.name.as_str()).collect();
    assert!(
        candidates.contains(&"spiralwatch: tg1/B8-journal"),
        "{candidates:?}"
    );
    assert!(a.status.iter().all(|s| s.hardware_id == "tg1"));
    assert_eq!(d.stop(), Some(0));
}

/// One Vector1X of tg1.
fn vector(t_s: i64, probe: &str, amp: f64) -> Vector1X {
    Vector1X {
        stamp_ns: T0 + t_s * 1_000_000_000,
        machine: "tg1".into(),
        probe: probe.into(),
        speed_rpm: 3000.0,
        amplitude_um_pp: amp,
        phase_lag_deg: 120.0,
    }
}

/// The CDR of `v`.
fn cdr(v: Vector1X) -> Vec<u8> {
    encode(&Sample::Vector(v), Encoding::Cdr)
}

/// A good sample of `probe` at `t_s` (40 um pp), to write.
fn good(t_s: i64, probe: &str) -> RawCdr {
    RawCdr(cdr(vector(t_s, probe, 40.0)))
}

/// A test-side node `name` on `domain` and its Vector1X writer (history `depth`, None:
/// keep all; a write blocks up to `blocking`), once the daemon's reader has matched it.
fn vector_writer(
    domain: u16,
    name: &str,
    depth: Option<usize>,
    blocking: Duration,
) -> (DdsNode, RawWriter) {
    let node = DdsNode::new(domain, "/", name, &[]).unwrap();
    let w = node.writer(&msgs::TOPIC_VECTOR1X, depth, blocking).unwrap();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    assert!(rt.block_on(wait_for_reader(&w, Duration::from_secs(20))));
    (node, w)
}

/// Bad ROS 2 input (a message of another type, NaN, an unknown machine, huge strings)
/// is counted and never stops the transport; a burst of 1000 samples loses none.
#[test]
fn bad_ros2_input_is_counted_and_a_burst_of_1000_loses_none() {
    if !in_private_netns("bad_ros2_input_is_counted_and_a_burst_of_1000_loses_none") {
        return;
    }
    let (_dir, d) = tg9_daemon(4);
    let mut l = Listener::new(4);
    let (node, w) = vector_writer(4, "test_publisher", None, Duration::from_secs(30));

    // A std_msgs/String's CDR on the topic, NaN, an unknown machine, a 300 kB id.
    let mut wrong = vec![0u8, 1, 0, 0, 14, 0, 0, 0];
    wrong.extend_from_slice(b"not a vector\0\0");
    let mut nan = vector(0, "B8X", 50.0);
    nan.amplitude_um_pp = f64::NAN;
    let mut unknown = vector(0, "B8X", 50.0);
    unknown.machine = "tg7".into();
    let mut huge = vector(0, "B8X", 50.0);
    huge.probe = "P".repeat(300_000);
    let bad = [wrong, cdr(nan), cdr(huge)];
    let mut burst = Vec::new();
    for i in 0..500 {
        for p in ["B8X", "B8Y"] {
            burst.push(good(i, p));
        }
    }
    // The bad ones first, then the unknown machine inside the burst of 1000.
    for b in &bad {
        w.write(RawCdr(b.clone()), None).unwrap();
    }
    for (i, b) in burst.into_iter().enumerate() {
        if i == 500 {
            w.write(RawCdr(cdr(unknown.clone())), None).unwrap();
        }
        w.write(b, None).unwrap();
    }
    assert!(w.wait_for_acknowledgments(Duration::from_secs(30)).unwrap());
    // 1000 good + the unknown machine reach the Monitor; the 3 bad are rejected before.
    let st = d.wait_samples(1001);
    assert_eq!(st["counters"]["accepted"].as_u64(), Some(1000), "{st}");
    assert_eq!(st["daemon"]["payloads_rejected"].as_u64(), Some(3), "{st}");
    let by_reason = &st["counters"]["rejected_by_reason"];
    assert_eq!(by_reason["non_finite"].as_u64(), Some(1), "{st}");
    assert_eq!(by_reason["bad_id"].as_u64(), Some(1), "{st}");
    // The unknown machine and the unreadable message are data_quality events too.
    let until = Instant::now() + Duration::from_secs(20);
    loop {
        l.poll();
        let dq: Vec<&Value> = l
            .got_w
            .iter()
            .filter(|e| e["kind"] == "data_quality")
            .collect();
        let has = |r: &str| dq.iter().any(|e| e["reason"] == r);
        if has("unknown_machine") && has("malformed") {
            break;
        }
        assert!(Instant::now() < until, "data_quality events: {dq:#?}");
        std::thread::sleep(Duration::from_millis(100));
    }
    // And the transport still takes samples.
    w.write(RawCdr(cdr(vector(600, "B8X", 41.0))), None)
        .unwrap();
    let st = d.wait_samples(1002);
    assert_eq!(st["counters"]["accepted"].as_u64(), Some(1001), "{st}");
    drop(w);
    drop(node);
    d.stop_clean();
}

/// The Python interpreter with `cyclonedds` (.ci/run makes the venv and sets
/// SPIRALWATCH_CYCLONE_PYTHON); None when there is none here (never on CI).
fn cyclone_python() -> Option<PathBuf> {
    let p = std::env::var_os("SPIRALWATCH_CYCLONE_PYTHON")
        .map(PathBuf::from)
        .or_else(|| {
            let v = Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv-ci/bin/python");
            v.exists().then_some(v)
        });
    let ok = p.as_ref().is_some_and(|p| {
        Command::new(p)
            .args(["-c", "import cyclonedds"])
            .status()
            .map(|s| s.success())
            .unwrap_or(false)
    });
    if ok {
        return p;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "no Python with cyclonedds on CI (SPIRALWATCH_CYCLONE_PYTHON={p:?})"
    );
    None
}

/// The typed diagnosis fields of a SpiralWarning as the Cyclone peer decoded them
/// (`w`) agree with the JSON event it carries (`e`): reason, best candidate, the
/// ranking, the identification, the advice and the changes (absent JSON values are
/// NaN / "" / a false has_ flag in the message; the peer turns NaN into null).
fn typed_diagnosis_agrees(w: &Value, e: &Value) {
    let or = |v: &Value, d: Value| if v.is_null() { d } else { v.clone() };
    assert_eq!(w["reason"], e["reason"]);
    assert_eq!(
        w["best_candidate"],
        or(&e["best_candidate"], Value::from(""))
    );
    assert_eq!(
        w["ranking"],
        or(&e["ranking"], Value::Array(Vec::new())),
        "{e}"
    );
    assert_eq!(
        w["has_identified"].as_bool(),
        Some(!e["identified"].is_null())
    );
    if !e["identified"].is_null() {
        assert_eq!(w["identified"], e["identified"]);
        assert_eq!(w["identified"]["margin"], e["stability_margin"]);
    }
    assert_eq!(w["has_advice"].as_bool(), Some(!e["advice"].is_null()));
    if !e["advice"].is_null() {
        assert_eq!(w["advice"], e["advice"]);
    }
    assert_eq!(w["changes"], or(&e["changes"], Value::Array(Vec::new())));
}

/// The Python with `cyclonedds` for `test`, inside the test's private network namespace;
/// None when the test is to return: no such Python here (said), no namespace, or the
/// test ran again inside one ([`in_private_netns`]).
fn cyclone_in_netns(test: &str) -> Option<PathBuf> {
    let Some(python) = cyclone_python() else {
        eprintln!(
            "{test}: SKIPPED: no Python with cyclonedds (run .ci/run, or set SPIRALWATCH_CYCLONE_PYTHON)"
        );
        return None;
    };
    in_private_netns(test).then_some(python)
}

/// Interoperability with a DDS implementation that is not RustDDS: Eclipse Cyclone DDS
/// publishes Vector1X with ROS 2 type names on rt/spiral/vector1x, and receives the
/// SpiralWarnings (the events of `replay` of the same samples) and a DiagnosticArray
/// at the machine's level.
#[test]
fn a_cyclone_dds_peer_interoperates_with_the_daemon() {
    let Some(python) = cyclone_in_netns("a_cyclone_dds_peer_interoperates_with_the_daemon") else {
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let cfg = tg9_config(dir.path(), "");
    // An increasing spiral (the daemon tests' shape), 3 h at one sample per probe per 20 s.
    let samples = common::spiral("tg1", 3 * 3600, 20);
    let trace = dir.path().join("spiral.mcap");
    common::write_trace(&trace, &samples);
    let expected = replay_command_events(&cfg, &trace, dir.path());
    let last = expected.last().unwrap()["level"]
        .as_str()
        .unwrap()
        .to_string();
    let want_level = spiralwatch::daemon::ros2::diagnostics::level_of(&last);
    let jsonl = dir.path().join("samples.jsonl");
    let text: String = samples
        .iter()
        .map(|s| {
            format!(
                "{}\n",
                String::from_utf8(encode(s, Encoding::Json)).unwrap()
            )
        })
        .collect();
    std::fs::write(&jsonl, text).unwrap();
    let d = Daemon::start(&cfg, 6);
    let out = dir.path().join("peer.jsonl");
    let st = Command::new(&python)
        .arg(root.join("tests/ros2_peer/cyclone_peer.py"))
        .args(["6"])
        .arg(&jsonl)
        .arg(&out)
        .arg(expected.len().to_string())
        .arg(want_level.to_string())
        .args(["90", "good"])
        .status()
        .unwrap();
    assert!(
        st.success(),
        "the Cyclone DDS peer failed; daemon log:\n{}",
        d.log()
    );
    let lines: Vec<Value> = std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let got: Vec<Value> = lines
        .iter()
        .filter_map(|l| l.get("warning"))
        .map(|w| {
            // The typed fields agree with the JSON event they carry.
            let e = &w["event"];
            assert_eq!(w["machine"], e["machine"]);
            assert_eq!(w["level"], e["level"]);
            assert_eq!(w["kind"], e["kind"]);
            assert_eq!(w["stamp_ns"], e["stamp_ns"]);
            assert_eq!(w["has_measured"].as_bool(), Some(!e["measured"].is_null()));
            typed_diagnosis_agrees(w, e);
            e.clone()
        })
        .collect();
    assert_eq!(
        got, expected,
        "SpiralWarnings at the Cyclone peer differ from replay"
    );
    let diag = lines
        .iter()
        .filter_map(|l| l.get("diagnostics"))
        .next_back()
        .unwrap();
    assert_eq!(diag[0]["hardware_id"], "tg1");
    assert_eq!(diag[0]["level"].as_u64(), Some(u64::from(want_level)));
    assert_eq!(diag[0]["values"]["level"], last.as_str());
    // Every Vector1X the peer wrote was taken (the String on the topic is not one).
    let st = d.status();
    assert_eq!(
        st["counters"]["accepted"].as_u64(),
        Some(samples.len() as u64),
        "{st}"
    );
    assert_eq!(d.stop(), Some(0));
}

/// Bad input from the Cyclone DDS peer, in the forms that reach a reader of ours: a
/// message that calls itself spiral_msgs/msg/Vector1X but is laid out otherwise (a
/// std_msgs/String's body: what a writer of another type name sends never matches),
/// NaN, an unknown machine, a 300 kB probe id. All counted by reason; the transport
/// keeps taking samples.
#[test]
fn a_cyclone_dds_peer_s_bad_input_is_counted() {
    let Some(python) = cyclone_in_netns("a_cyclone_dds_peer_s_bad_input_is_counted") else {
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (dir, d) = tg9_daemon(7);
    let peer = |jsonl: &Path, mode: &str| {
        let st = Command::new(&python)
            .arg(root.join("tests/ros2_peer/cyclone_peer.py"))
            .arg("7")
            .arg(jsonl)
            .arg(dir.path().join("peer.jsonl"))
            .args(["0", "-1", "60", mode])
            .status()
            .unwrap();
        assert!(
            st.success(),
            "the Cyclone DDS peer ({mode}) failed; daemon log:\n{}",
            d.log()
        );
    };
    let empty = dir.path().join("empty.jsonl");
    std::fs::write(&empty, "").unwrap();
    peer(&empty, "wrong-layout");
    // Python's json reads NaN; the good samples around the bad ones go through.
    let line = |t: i64, machine: &str, probe: &str, amp: &str| {
        format!(
            "{{\"stamp_ns\": {}, \"machine\": \"{machine}\", \"probe\": \"{probe}\", \"speed_rpm\": 3000.0, \"amplitude_um_pp\": {amp}, \"phase_lag_deg\": 120.0}}\n",
            T0 + t * 1_000_000_000
        )
    };
    let huge = "P".repeat(300_000);
    let text = [
        line(0, "tg1", "B8X", "40.0"),
        line(20, "tg1", "B8X", "NaN"),
        line(40, "tg7", "B8X", "40.0"),
        line(60, "tg1", &huge, "40.0"),
        line(80, "tg1", "B8X", "41.0"),
    ]
    .concat();
    let samples = dir.path().join("bad.jsonl");
    std::fs::write(&samples, text).unwrap();
    peer(&samples, "good");
    // 3 wrong layouts, NaN and the huge id are refused before the Monitor; the two good
    // samples and the unknown machine reach it. Wait for every count, not only for the
    // third sample: a refused payload is counted when it is received
    // (payloads_rejected) and by reason when the core takes it, apart from the samples,
    // so a status read at the third sample may come before some of them (a likely
    // cause of the one failure seen under load).
    let st = d.wait_status("3 samples in and 6 inputs rejected by reason", |st| {
        let by_reason = st["daemon"]["monitor_rejected_by_reason"]
            .as_object()
            .map_or(0, |m| m.values().filter_map(Value::as_u64).sum::<u64>());
        st["daemon"]["samples_in"].as_u64() >= Some(3)
            && st["daemon"]["payloads_rejected"].as_u64() >= Some(5)
            && by_reason >= 6
    });
    assert_eq!(st["daemon"]["payloads_rejected"].as_u64(), Some(5), "{st}");
    // Daemon-wide: the wrong layouts name no machine; tg1's own counters have the rest.
    let by_reason = &st["daemon"]["monitor_rejected_by_reason"];
    assert_eq!(by_reason["malformed"].as_u64(), Some(3), "{st}");
    assert_eq!(by_reason["non_finite"].as_u64(), Some(1), "{st}");
    assert_eq!(by_reason["bad_id"].as_u64(), Some(1), "{st}");
    assert_eq!(by_reason["unknown_machine"].as_u64(), Some(1), "{st}");
    let tg1 = &st["counters"]["rejected_by_reason"];
    assert_eq!(tg1["non_finite"].as_u64(), Some(1), "{st}");
    assert_eq!(tg1["bad_id"].as_u64(), Some(1), "{st}");
    assert_eq!(st["counters"]["accepted"].as_u64(), Some(2), "{st}");
    d.stop_clean();
}

/// A Vector1X of tg1 whose probe id makes its CDR about `bytes` long.
fn oversized(bytes: usize) -> Vec<u8> {
    let mut v = vector(0, "B8X", 40.0);
    v.probe = "P".repeat(bytes);
    cdr(v)
}

/// A 64 MB and a 256 MB Vector1X over DDS (issue 24): refused before RustDDS
/// reassembles them (the socket filter of the daemon's participant), so the daemon's
/// peak resident memory stays far below one such sample; counted (the datagrams the
/// kernel dropped); the daemon alive and still taking good samples after them. (The
/// writer of the oversized samples holds back its own later samples: it never gives
/// the refused ones up, see the next test, so the good ones come from another writer.)
#[test]
fn oversized_dds_samples_are_refused_before_reassembly_and_counted() {
    if !in_private_netns("oversized_dds_samples_are_refused_before_reassembly_and_counted") {
        return;
    }
    let (_dir, d) = tg9_daemon(8);
    assert!(
        d.log()
            .contains("refused before reassembly (socket filter)"),
        "{}",
        d.log()
    );
    let pid = d.proc.child.id();
    let (node, w) = vector_writer(8, "test_publisher", None, Duration::from_secs(30));
    let (big, wb) = vector_writer(8, "test_big_publisher", Some(10), Duration::from_secs(1));
    w.write(good(0, "B8X"), None).unwrap();
    d.wait_samples(1);
    let base = vm_kib(pid, "VmHWM");
    let t = Instant::now();
    for mb in [64, 256] {
        wb.write(RawCdr(oversized(mb << 20)), None).unwrap();
    }
    for k in 1..=20 {
        w.write(good(20 * k, "B8X"), None).unwrap();
    }
    let st = d.wait_samples(21);
    eprintln!("21 samples after {:?}: {}", t.elapsed(), st["daemon"]);
    assert_peak_within_32_mib(pid, base);
    assert_eq!(st["counters"]["accepted"].as_u64(), Some(21), "{st}");
    let until = Instant::now() + Duration::from_secs(10);
    let dropped = loop {
        let n = d.status()["daemon"]["datagrams_dropped"].as_u64().unwrap();
        if n > 0 || Instant::now() > until {
            break n;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    assert!(dropped > 0, "no dropped datagram counted");
    let log = d.log();
    let rustdds = log.lines().filter(|l| l.contains("rustdds")).count();
    eprintln!("datagrams_dropped {dropped}; RustDDS log lines {rustdds}");
    assert!(log.contains("DDS datagrams dropped by the kernel"), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    // The big writer goes; memory comes back to where it was.
    drop(wb);
    drop(big);
    w.write(good(500, "B8X"), None).unwrap();
    d.wait_samples(22);
    let rss = vm_kib(pid, "VmRSS");
    eprintln!("VmRSS {rss} kB at the end");
    assert!(
        rss < base + 16 * 1024,
        "resident memory {rss} kB, was {base} kB"
    );
    drop(w);
    drop(node);
    assert_eq!(d.stop(), Some(0));
}

/// A 64 MB Vector1X refused by the socket filter, then small samples from the SAME
/// reliable writer (keep last 10, the ROS 2 default depth). Reliable samples are
/// delivered in order, so RustDDS's reader holds them back behind the refused one,
/// whose fragments the writer keeps resending (the kernel drops them, counted in
/// `datagrams_dropped`) and whose sequence number it never gives up, even once 20
/// later samples have passed through its history of 10. Measured here, and asserted so
/// that the day RustDDS releases them this test says so (then docs/limits-ros2.md
/// changes): none of the 20 is taken within 10 s, while the daemon keeps taking every
/// other writer's samples; the refused writer costs the daemon nothing but the
/// dropped datagrams; once it goes, its held samples are gone with it.
#[test]
fn a_refused_dds_sample_holds_back_its_own_writer_s_later_samples_not_others() {
    if !in_private_netns(
        "a_refused_dds_sample_holds_back_its_own_writer_s_later_samples_not_others",
    ) {
        return;
    }
    let (_dir, d) = tg9_daemon(9);
    let pid = d.proc.child.id();
    let (node, w) = vector_writer(9, "test_publisher", Some(10), Duration::from_secs(1));
    let (other_node, other) =
        vector_writer(9, "test_other_publisher", None, Duration::from_secs(30));
    w.write(good(0, "B8X"), None).unwrap();
    d.wait_samples(1);
    let base = vm_kib(pid, "VmHWM");
    w.write(RawCdr(oversized(64 << 20)), None).unwrap();
    for k in 1..=20 {
        w.write(good(20 * k, "B8X"), None).unwrap();
    }
    // Another writer's samples meanwhile: all taken.
    for k in 1..=5 {
        other.write(good(20 * k, "B8Y"), None).unwrap();
    }
    let st = d.wait_samples(6);
    std::thread::sleep(Duration::from_secs(10));
    let st10 = d.status();
    let taken = st10["daemon"]["samples_in"].as_u64().unwrap() - 6;
    let dropped = st10["daemon"]["datagrams_dropped"].as_u64().unwrap();
    let peak = vm_kib(pid, "VmHWM");
    eprintln!(
        "same writer: {taken} of its 20 later samples taken within 10 s; the other writer's 5 taken ({}); datagrams_dropped {dropped}, inputs_lost {}; VmHWM {base} kB before, {peak} kB after",
        st["daemon"]["samples_in"], st10["daemon"]["inputs_lost"]
    );
    assert_eq!(
        taken, 0,
        "RustDDS now releases a writer's samples after a refused one: update docs/limits-ros2.md"
    );
    assert!(dropped > 0, "{}", st10["daemon"]);
    assert!(peak < base + 32 * 1024, "VmHWM {base} -> {peak} kB");
    // The held writer goes; the daemon goes on with the other.
    drop(w);
    drop(node);
    other.write(good(200, "B8Y"), None).unwrap();
    let st = d.wait_samples(7);
    assert_eq!(st["counters"]["accepted"].as_u64(), Some(7), "{st}");
    drop(other);
    drop(other_node);
    d.stop_clean();
}
