//! The daemon over Zenoh on loopback (issue 5 item 7): `play` of a trace into a running
//! daemon gives the same events as replaying it through the Monitor; the status
//! queryable answers; SIGKILL mid-spiral + restart resumes without losing history or
//! repeating an alarm; SIGHUP with a broken config keeps the old one; malformed payloads
//! are counted and answered with data_quality events while good samples keep flowing.
//!
//! Every test starts its own daemon binary listening on `tcp/127.0.0.1:0` (the system
//! picks the port, the daemon logs the endpoint it bound and the test reads it there),
//! multicast scouting off, and waits on conditions (counters, log lines, files) with
//! deadlines, never for a fixed time.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;
use spiralwatch::daemon::{DaemonConfig, Overrides};
use spiralwatch::io::payload::{Encoding, encode};
use spiralwatch::io::trace::TraceReader;
use spiralwatch::monitor::Monitor;
use spiralwatch::sample::Sample;

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use common::{
    BIN, Proc, get_replies, items_of, levels, replay_command_events, run_ok, wait_for,
    wait_liveliness, write_trace,
};

/// A daemon config: one machine with two probes at B8, the tg9 model, short periods.
fn write_config(dir: &Path, extra_machine: bool, accept_unconfigured: bool) -> PathBuf {
    write_config_with(dir, extra_machine, accept_unconfigured, "")
}

fn write_config_with(
    dir: &Path,
    extra_machine: bool,
    accept_unconfigured: bool,
    tail: &str,
) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = root.join("config/models/tg9.toml");
    let mut text = format!(
        r#"
log_level = "info,zenoh=warn"
accept_unconfigured = {accept_unconfigured}
snapshot_period_s = 0.2
status_period_s = 0.5
tick_period_s = 0.5
data_quality_interval_s = 0

[zenoh]
multicast_scouting = false

[[machines]]
inline = {{ machine = "tg1", rotation = "h_to_v", model = "{model}", hot_spots = ["B8-journal", "sliprings"], oil_bearing = "B8", speed_class_rpm = 3000, probes = [{{ id = "B8X", bearing = "B8", angle_deg = 45 }}, {{ id = "B8Y", bearing = "B8", angle_deg = 135 }}], fit = {{ window_s = 3600, min_fit_s = 600, refit_interval_s = 60 }}, levels = {{ on_delay_s = 120, off_delay_s = 600 }} }}
"#,
        model = model.display()
    );
    if extra_machine {
        text.push_str(
            r#"
[[machines]]
inline = { machine = "tg2", rotation = "h_to_v", speed_class_rpm = 3000, probes = [{ id = "B1X", bearing = "B1", angle_deg = 45 }] }
"#,
        );
    }
    text.push_str(tail);
    let p = dir.join("spiralwatch.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Events of the Monitor run over the trace in process: what `replay` produces.
fn replay_events(config: &Path, trace: &Path) -> Vec<Value> {
    let cfg = DaemonConfig::load(config, &Overrides::default()).unwrap();
    let preds = spiralwatch::config::load_predictors(&cfg).unwrap();
    let mut mon = Monitor::new(cfg.monitor.clone(), preds);
    let mut r = TraceReader::open(&[trace.to_path_buf()]).unwrap();
    let mut ev = Vec::new();
    while let Some(item) = r.next_item() {
        mon.ingest(&item.unwrap(), &mut ev);
    }
    // Through JSON text, as the events travel over Zenoh, so both sides parse the same
    // text with the same parser.
    ev.iter()
        .map(|e| serde_json::from_str(&serde_json::to_string(e).unwrap()).unwrap())
        .collect()
}

/// A daemon process whose stderr is collected, and the port it bound.
struct Daemon {
    p: Proc,
    /// The port the daemon's zenoh listener bound (chosen by the system).
    port: u16,
}

impl std::ops::Deref for Daemon {
    type Target = Proc;
    fn deref(&self) -> &Proc {
        &self.p
    }
}

impl Daemon {
    fn start(config: &Path, state: &Path) -> Daemon {
        Self::start_env(config, state, &[])
    }

    fn start_env(config: &Path, state: &Path, env: &[(&str, &str)]) -> Daemon {
        Self::start_sh(config, state, env, "")
    }

    /// Started by `sh`, which runs `prelude` (shell commands: limits, traps) first.
    fn start_sh(config: &Path, state: &Path, env: &[(&str, &str)], prelude: &str) -> Daemon {
        // Through `sh -c exec` so WATCHDOG_PID can name the daemon's own pid, as systemd
        // sets it (sd-notify ignores WATCHDOG_USEC meant for another process).
        let mut cmd = common::sh_command(&format!("{prelude} export WATCHDOG_PID=$$;"));
        cmd.envs(env.iter().copied())
            .args(["run", "--config"])
            .arg(config)
            .args(["--listen", "tcp/127.0.0.1:0", "--state-dir"])
            .arg(state);
        let (p, port) = common::ready_on_any_port(cmd);
        Daemon { p, port }
    }

    /// SIGTERM and wait; returns the exit status code.
    fn stop(self) -> Option<i32> {
        self.p.stop()
    }

    fn kill9(self) {
        self.p.kill9()
    }
}

fn play(trace: &Path, port: u16) {
    let ep = format!("tcp/127.0.0.1:{port}");
    let trace = trace.to_string_lossy();
    run_ok(&["play", &trace, "--rate", "max", "--connect", &ep]);
}

/// A test-side zenoh session connected to the daemon, collecting its warnings.
struct Client {
    session: zenoh::Session,
    events: Arc<Mutex<Vec<Value>>>,
    /// Periodic status puts seen on `spiral/*/status`.
    status_puts: Arc<std::sync::atomic::AtomicU64>,
    /// Events the Monitor had counted when this client connected (a restored Monitor
    /// keeps its counters across a restart).
    base_events: u64,
    _sub: zenoh::pubsub::Subscriber<()>,
    _status_sub: zenoh::pubsub::Subscriber<()>,
}

impl Client {
    async fn connect(port: u16) -> Client {
        let session = common::session_of(port).await;
        let (events, sub) = common::json_collector(&session, "spiral/*/warning", |_| {}).await;
        let status_puts = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let sp = status_puts.clone();
        let status_sub = session
            .declare_subscriber("spiral/*/status")
            .callback(move |s| {
                let v: Value = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
                assert!(v["machine"].is_string() && v["level"].is_string(), "{v}");
                sp.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            })
            .await
            .unwrap();
        // The daemon's liveliness token shows the link is up and routes are known.
        if !wait_liveliness(&session, "spiral/*/monitor", Duration::from_secs(20)).await {
            let st = get_replies(&session, "spiral/*/status", Duration::from_secs(2)).await;
            for r in &st {
                eprintln!("status reply: {} bytes", r.payload().to_bytes().len());
            }
            panic!("no daemon liveliness token ({} status replies)", st.len());
        }
        // A periodic status put reaching our subscriber shows the daemon has our
        // subscriptions (both were declared together), so no warning is lost.
        let until = Instant::now() + Duration::from_secs(20);
        while status_puts.load(std::sync::atomic::Ordering::Relaxed) == 0 {
            assert!(Instant::now() < until, "no status put reached the client");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        let mut c = Client {
            session,
            events,
            status_puts,
            base_events: 0,
            _sub: sub,
            _status_sub: status_sub,
        };
        c.base_events = c.counted_events(&c.status("spiral/*/status").await);
        c
    }

    /// Events the Monitor counted, over the machines of a status answer.
    fn counted_events(&self, st: &[Value]) -> u64 {
        st.iter()
            .filter_map(|s| s["counters"]["events"].as_u64())
            .sum()
    }

    /// The successful replies to a get on `key`.
    async fn get(&self, key: &str) -> Vec<zenoh::sample::Sample> {
        get_replies(&self.session, key, Duration::from_secs(5)).await
    }

    /// Replies to a get on `key`, as (key, HTML text).
    async fn pages(&self, key: &str) -> Vec<(String, String)> {
        self.get(key)
            .await
            .iter()
            .map(|s| {
                assert_eq!(s.encoding(), &zenoh::bytes::Encoding::TEXT_HTML);
                let text = String::from_utf8(s.payload().to_bytes().to_vec()).unwrap();
                (s.key_expr().to_string(), text)
            })
            .collect()
    }

    async fn status(&self, key: &str) -> Vec<Value> {
        self.get(key)
            .await
            .iter()
            .map(|s| serde_json::from_slice(&s.payload().to_bytes()).unwrap())
            .collect()
    }

    /// Waits until the daemon has handed `n` samples to the Monitor and this client
    /// has received every event the Monitor counted for them (all machines). The status
    /// is read under the Monitor's lock, so its sample and event counts agree.
    async fn wait_samples(&self, n: u64) {
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            let st = self.status("spiral/*/status").await;
            let got = st
                .first()
                .and_then(|s| s["daemon"]["samples_in"].as_u64())
                .unwrap_or(0);
            let events = self.counted_events(&st) - self.base_events;
            let received = self.events.lock().unwrap().len() as u64;
            if got >= n && received >= events {
                break;
            }
            assert!(
                Instant::now() < until,
                "daemon took {got} of {n} samples; {received} of {events} events received"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    fn take(&self) -> Vec<Value> {
        std::mem::take(&mut *self.events.lock().unwrap())
    }
}

fn d_log_ok(state: &Path) -> bool {
    state.exists() && std::fs::metadata(state).unwrap().len() > 0
}

#[tokio::test(flavor = "multi_thread")]
async fn play_gives_the_replay_events_and_status_answers() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let cfg = write_config_with(
        dir.path(),
        false,
        false,
        &format!(
            "\n[recorder]\nenabled = true\ndir = \"{}\"\nencoding = \"cdr\"\n",
            rec.display()
        ),
    );
    let trace = dir.path().join("spiral.mcap");
    let samples = common::spiral("tg1", 4 * 3600, 10);
    write_trace(&trace, &samples);
    let expected = replay_events(&cfg, &trace);
    assert!(
        expected.iter().any(|e| e["level"] == "warning"),
        "the test spiral must raise a warning: {:?}",
        levels(&expected)
    );

    let d = Daemon::start(&cfg, &dir.path().join("state"));
    let port = d.port;
    let c = Client::connect(port).await;
    play(&trace, port);
    c.wait_samples(samples.len() as u64).await;
    let got = c.take();
    assert_eq!(levels(&got), levels(&expected));
    assert_eq!(got, expected, "events over zenoh differ from replay");

    let st = c.status("spiral/tg1/status").await;
    assert_eq!(st.len(), 1);
    assert_eq!(st[0]["machine"], "tg1");
    assert_eq!(st[0]["level"], expected.last().unwrap()["level"]);
    assert_eq!(st[0]["counters"]["accepted"], samples.len() as u64);
    assert_eq!(c.status("spiral/*/status").await.len(), 1);
    assert!(c.status("spiral/nosuch/status").await.is_empty());
    // Periodic status puts (status_period_s = 0.5): more after the first one.
    let first = c.status_puts.load(std::sync::atomic::Ordering::Relaxed);
    wait_for(
        "another periodic status put",
        Duration::from_secs(10),
        || (c.status_puts.load(std::sync::atomic::Ordering::Relaxed) > first).then_some(()),
    );

    // The spiral ended in a latched alarm: an operator acknowledges it over Zenoh
    // (`spiralwatch ack` puts on spiral/tg1/ack and waits for the status to show it).
    assert_eq!(st[0]["level"], "alarm");
    assert_eq!(st[0]["acknowledged"], false);
    let ep = format!("tcp/127.0.0.1:{port}");
    let said = run_ok(&["ack", "tg1", "--by", "test operator", "--connect", &ep]);
    assert!(
        said.contains("The alarm on tg1 is acknowledged (by test operator)"),
        "{said}"
    );
    assert_eq!(c.status("spiral/tg1/status").await[0]["acknowledged"], true);
    let said = run_ok(&["ack", "tg1", "--connect", &ep]);
    assert!(said.contains("already acknowledged"), "{said}");
    let log = d.log();
    assert!(
        log.lines()
            .any(|l| l.contains("alarm acknowledged") && l.contains("test operator")),
        "the daemon logs who acknowledged"
    );
    drop(c);
    assert_eq!(d.stop(), Some(0), "SIGTERM must drain and exit 0");
    assert!(d_log_ok(&dir.path().join("state/monitor-state.cbor")));

    // The recorder wrote the accepted inputs and the events as a replayable trace.
    let files: Vec<PathBuf> = std::fs::read_dir(&rec)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let mut r = TraceReader::open(&files).unwrap();
    let mut n = 0;
    while let Some(item) = r.next_item() {
        item.unwrap();
        n += 1;
    }
    assert_eq!(n, samples.len(), "recorded samples");
}

#[tokio::test(flavor = "multi_thread")]
async fn sigkill_mid_spiral_resumes_without_duplicate_alarm() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_config(dir.path(), false, false);
    let samples = common::spiral("tg1", 4 * 3600, 10);
    let whole = dir.path().join("whole.mcap");
    write_trace(&whole, &samples);
    let expected = replay_events(&cfg, &whole);
    // Split after the warning has been raised, before the end of the spiral.
    let first_warning = expected
        .iter()
        .find(|e| e["level"] == "warning")
        .expect("a warning")["stamp_ns"]
        .as_i64()
        .unwrap();
    let cut = samples
        .iter()
        .position(|s| s.stamp_ns() > first_warning + 600_000_000_000)
        .unwrap();
    assert!(cut < samples.len() - 100);
    let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
    write_trace(&a, &samples[..cut]);
    write_trace(&b, &samples[cut..]);

    let state = dir.path().join("state");
    let d = Daemon::start(&cfg, &state);
    let port = d.port;
    let c = Client::connect(port).await;
    play(&a, port);
    c.wait_samples(cut as u64).await;
    // Wait until a periodic snapshot on disk covers the last samples, then kill
    // without warning.
    let dcfg = DaemonConfig::load(&cfg, &Overrides::default()).unwrap();
    wait_for(
        "a snapshot covering every sample",
        Duration::from_secs(20),
        || {
            let snap = spiralwatch::daemon::state::load(&state).ok()??;
            let preds = spiralwatch::config::load_predictors(&dcfg).unwrap();
            let m = Monitor::restore(dcfg.monitor.clone(), preds, snap).ok()?;
            (m.counters().machines.get("tg1")?.accepted == cut as u64).then_some(())
        },
    );
    d.kill9();
    let mut got = c.take();
    drop(c);

    let d = Daemon::start(&cfg, &state);
    let port = d.port;
    assert!(d.log().contains("state restored"), "{}", d.log());
    let c = Client::connect(port).await;
    play(&b, port);
    c.wait_samples((samples.len() - cut) as u64).await;
    got.extend(c.take());
    assert_eq!(levels(&got), levels(&expected));
    assert_eq!(
        got, expected,
        "interrupted run differs from the uninterrupted one"
    );
    drop(c);
    assert_eq!(d.stop(), Some(0));
}

#[tokio::test(flavor = "multi_thread")]
async fn sighup_with_a_broken_config_keeps_the_old_one() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_config(dir.path(), false, false);
    // Stand in for systemd: a notify socket and a 0.2 s watchdog.
    let sock_path = dir.path().join("notify.sock");
    let sock = std::os::unix::net::UnixDatagram::bind(&sock_path).unwrap();
    let d = Daemon::start_env(
        &cfg,
        &dir.path().join("state"),
        &[
            ("NOTIFY_SOCKET", sock_path.to_str().unwrap()),
            ("WATCHDOG_USEC", "200000"),
        ],
    );
    // Read it all the time, as systemd does (a full datagram queue would block the
    // daemon's sd_notify calls).
    let notified = Arc::new(Mutex::new(String::new()));
    {
        let n = notified.clone();
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(k) = sock.recv(&mut buf) {
                let mut g = n.lock().unwrap();
                g.push_str(&String::from_utf8_lossy(&buf[..k]));
                g.push('\n');
            }
        });
    }
    let notes = |_: &(), until: &str| {
        let deadline = Instant::now() + Duration::from_secs(15);
        loop {
            let all = notified.lock().unwrap().clone();
            if all.contains(until) {
                return all;
            }
            assert!(
                Instant::now() < deadline,
                "no {until} from the daemon: {all}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    let got = notes(&(), "WATCHDOG=1");
    assert!(
        got.contains("READY=1") && got.contains("STATUS=watching 1 machine"),
        "{got}"
    );
    let port = d.port;
    let c = Client::connect(port).await;

    let good = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(
        &cfg,
        good.replace("snapshot_period_s = 0.2", "snapshot_period_s = \"soon\""),
    )
    .unwrap();
    d.signal("HUP");
    d.wait_log("reload rejected", Duration::from_secs(10));
    assert!(d.log().contains("snapshot_period_s"), "{}", d.log());
    // Still running on the old config: tg1 answers, samples are taken.
    let trace = dir.path().join("t.mcap");
    write_trace(&trace, &common::spiral("tg1", 600, 10));
    play(&trace, port);
    c.wait_samples(122).await;
    assert_eq!(c.status("spiral/*/status").await.len(), 1);

    // A good new config (a second machine) is taken on the next SIGHUP.
    write_config(dir.path(), true, false);
    d.signal("HUP");
    d.wait_log("configuration reloaded", Duration::from_secs(10));
    let st = c.status("spiral/*/status").await;
    let mut names: Vec<&str> = st.iter().map(|s| s["machine"].as_str().unwrap()).collect();
    names.sort();
    assert_eq!(names, ["tg1", "tg2"]);
    let t1 = &st.iter().find(|s| s["machine"] == "tg1").unwrap()["counters"]["accepted"];
    assert_eq!(t1, 122, "reload must keep tg1's history");
    drop(c);
    assert_eq!(d.stop(), Some(0));
    assert!(notes(&(), "STOPPING=1").contains("STOPPING=1"));
}

#[tokio::test(flavor = "multi_thread")]
async fn malformed_payloads_are_counted_and_good_samples_flow() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write_config(dir.path(), false, false);
    let d = Daemon::start(&cfg, &dir.path().join("state"));
    let port = d.port;
    let c = Client::connect(port).await;
    let good = common::spiral("tg1", 300, 10);
    let s = &c.session;
    let json = zenoh::bytes::Encoding::APPLICATION_JSON;
    let cdr = zenoh::bytes::Encoding::APPLICATION_CDR;
    let mut nan = match &good[0] {
        Sample::Vector(v) => v.clone(),
        _ => unreachable!(),
    };
    nan.amplitude_um_pp = f64::NAN;
    let nan_cdr = encode(&Sample::Vector(nan.clone()), Encoding::Cdr);
    let mut unknown = nan.clone();
    unknown.amplitude_um_pp = 50.0;
    unknown.probe = "B99X".into();
    let bad: Vec<(&str, Vec<u8>, zenoh::bytes::Encoding)> = vec![
        ("spiral/tg1/vector1x/B8X", b"{not json".to_vec(), json.clone()),
        ("spiral/tg1/vector1x/B8X", b"\0\x01\0\0\x07garbage".to_vec(), cdr.clone()),
        (
            "spiral/tg1/vector1x/B8X",
            br#"{"stamp_ns":"soon","machine":"tg1","probe":"B8X","speed_rpm":3000.0,"amplitude_um_pp":1.0,"phase_lag_deg":0.0}"#.to_vec(),
            json.clone(),
        ),
        ("spiral/tg1/vector1x/B8X", nan_cdr, cdr.clone()),
        // Over max_payload_bytes (1 MiB) but within zenoh's reassembly limit (that
        // plus 64 KiB): refused and counted by the daemon. Larger puts zenoh drops
        // before reassembly (tests/hardening.rs).
        ("spiral/tg1/vector1x/B8X", vec![b' '; (1 << 20) + 1024], json.clone()),
        (
            "spiral/tg1/vector1x/B99X",
            encode(&Sample::Vector(unknown), Encoding::Json),
            json.clone(),
        ),
    ];
    // Bad payloads interleaved with the good stream.
    let mut bad_iter = bad.into_iter();
    for (i, g) in good.iter().enumerate() {
        let key = match g {
            Sample::Vector(v) => format!("spiral/tg1/vector1x/{}", v.probe),
            _ => unreachable!(),
        };
        let enc = if i % 2 == 0 {
            Encoding::Json
        } else {
            Encoding::Cdr
        };
        let zenc = if i % 2 == 0 {
            json.clone()
        } else {
            cdr.clone()
        };
        // Blocking puts: under load the session's own queue would drop a sample
        // behind the 1 MiB payload (zenoh's default for a put), and the count below
        // is of what the daemon was sent.
        s.put(&key, encode(g, enc))
            .encoding(zenc)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .unwrap();
        if i % 7 == 3
            && let Some((k, body, e)) = bad_iter.next()
        {
            s.put(k, body)
                .encoding(e)
                .congestion_control(zenoh::qos::CongestionControl::Block)
                .await
                .unwrap();
        }
    }
    assert!(bad_iter.next().is_none(), "all bad payloads were sent");
    c.wait_samples(good.len() as u64).await;
    let st = &c.status("spiral/tg1/status").await[0];
    assert_eq!(st["counters"]["accepted"], good.len() as u64, "{st}");
    assert_eq!(st["daemon"]["payloads_rejected"], 5, "{st}");
    let dq: Vec<Value> = c
        .take()
        .into_iter()
        .filter(|e| e["kind"] == "data_quality")
        .collect();
    let msgs: Vec<String> = dq
        .iter()
        .map(|e| e["message"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(
        dq.len(),
        6,
        "one data_quality event per bad payload: {msgs:#?}"
    );
    for needle in ["malformed", "non_finite", "too_large", "B99X"] {
        assert!(
            msgs.iter().any(|m| m.contains(needle))
                || dq.iter().any(|e| e.to_string().contains(needle)),
            "no data_quality event mentions {needle}: {msgs:#?}"
        );
    }
    let counts: HashMap<String, u64> =
        serde_json::from_value(st["counters"]["rejected_by_reason"].clone()).unwrap();
    assert_eq!(counts.values().sum::<u64>(), 6, "{counts:?}");
    assert!(!d.log().contains("panicked"));
    drop(c);
    assert_eq!(d.stop(), Some(0));
}

/// Issue 5's acceptance in its own words: `play` of a trace from `replay/` into a running
/// daemon gives over Zenoh exactly the events that the `replay` command gives for it,
/// with the same (model-based) configuration.
#[tokio::test(flavor = "multi_thread")]
async fn play_of_a_replay_trace_gives_the_events_of_the_replay_command() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = common::tg9_config(dir.path(), "", "[zenoh]\nmulticast_scouting = false\n");
    let (trace, expected) = common::oil_step_replay(&cfg, dir.path());
    let n = items_of(&trace);
    let d = Daemon::start(&cfg, &dir.path().join("state"));
    let port = d.port;
    let c = Client::connect(port).await;
    play(&trace, port);
    c.wait_samples(n).await;
    let got = c.take();
    assert_eq!(levels(&got), levels(&expected));
    assert_eq!(
        got, expected,
        "events over zenoh differ from the replay command's"
    );

    // The live report: over zenoh, and through the `report` command.
    let pages = c.pages("spiral/*/report").await;
    assert_eq!(pages.len(), 1, "one machine, one page");
    let (key, html) = &pages[0];
    assert_eq!(key, "spiral/tg1/report");
    check_live_page(html);
    let file = dir.path().join("live.html");
    let ep = format!("tcp/127.0.0.1:{port}");
    run_ok(&[
        "report",
        "tg1",
        "--connect",
        &ep,
        "-o",
        &file.to_string_lossy(),
    ]);
    check_live_page(&std::fs::read_to_string(&file).unwrap());
    let out = Command::new(BIN)
        .args(["report", "tg7", "--timeout-s", "1", "--connect"])
        .arg(format!("tcp/127.0.0.1:{port}"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no daemon answered on spiral/tg7/report") && err.contains("machine \"tg7\""),
        "{err}"
    );
    // The status command: one JSON line per watched machine.
    let stdout = run_ok(&["status", "--connect", &ep]);
    let lines: Vec<Value> = stdout
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 1);
    assert_eq!(lines[0]["machine"], "tg1");
    assert_eq!(lines[0]["level"], "alarm");
    assert_eq!(lines[0]["daemon"]["samples_in"].as_u64(), Some(n));
    drop(c);
    assert_eq!(d.stop(), Some(0));
}

/// The live page of tg1 after the oil-step trace: every probe's polar and APHT plot
/// with the fitted spiral, the level timeline, the alarm.
fn check_live_page(html: &str) {
    assert!(html.starts_with("<!DOCTYPE html>"));
    assert!(html.contains("level alarm"), "title names the level");
    assert_eq!(
        html.matches("<svg").count(),
        1 + 2 * 18,
        "timeline + 2 plots x 18 probes"
    );
    assert!(html.matches("class=\"fitted-spiral\"").count() >= 18);
    for p in ["B1X", "B8Y", "B9Y"] {
        assert!(html.contains(&format!("\">Probe {p} <a")), "{p} missing");
    }
    assert!(html.contains("Alarm on tg1"), "the alarm event is listed");
}

#[tokio::test(flavor = "multi_thread")]
async fn a_full_disk_costs_recordings_not_samples_or_events() {
    // The daemon runs with a file-size limit (SIGXFSZ ignored, so a write beyond it
    // fails with EFBIG as on a full disk): the recording of a 1.2 MB trace cannot fit.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let cfg = common::tg9_config(
        dir.path(),
        "",
        &format!(
            "[zenoh]\nmulticast_scouting = false\n\n[recorder]\nenabled = true\ndir = \"{}\"\nencoding = \"cdr\"\n",
            rec.display()
        ),
    );
    let trace = root.join("replay/oil_step.mcap");
    let expected = replay_command_events(&cfg, &trace, dir.path());
    let n = items_of(&trace);
    // 512 blocks: 256 KiB (dash counts 512-byte blocks), 512 KiB in shells that count KiB.
    let d = Daemon::start_sh(
        &cfg,
        &dir.path().join("state"),
        &[],
        "trap '' XFSZ; ulimit -f 512;",
    );
    let port = d.port;
    let c = Client::connect(port).await;
    play(&trace, port);
    c.wait_samples(n).await;
    let got = c.take();
    assert_eq!(
        got, expected,
        "events with a failing recorder differ from the replay command's"
    );
    let st = c.status("spiral/tg1/status").await;
    let daemon = &st.first().expect("status of tg1")["daemon"];
    assert_eq!(daemon["samples_in"].as_u64(), Some(n));
    assert!(
        daemon["recorder_dropped"].as_u64().unwrap_or(0) > 0,
        "the recorder lost nothing, so the limit did not bite: {daemon}"
    );
    let log = d.log();
    assert!(
        log.contains("recording write failed"),
        "no log line about the failing recording:\n{log}"
    );
    // What was written before the disk filled up is within the limit.
    for f in std::fs::read_dir(&rec).unwrap().flatten() {
        assert!(f.metadata().unwrap().len() <= 512 * 1024);
    }
    drop(c);
    assert_eq!(d.stop(), Some(0), "{}", log_tail(&log));
}

fn log_tail(log: &str) -> String {
    let lines: Vec<&str> = log.lines().collect();
    lines[lines.len().saturating_sub(30)..].join("\n")
}

/// A state store that blocks inside `save` until the test opens its gate: a disk so
/// slow that a snapshot write is in progress for as long as the test wants.
struct GatedStore {
    entered: std::sync::atomic::AtomicU64,
    open: Mutex<bool>,
    cv: std::sync::Condvar,
}

impl spiralwatch::daemon::state::StateStore for GatedStore {
    fn save(
        &self,
        _snap: spiralwatch::monitor::MonitorSnapshot,
    ) -> Result<(), spiralwatch::daemon::state::StateError> {
        self.entered
            .fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        let mut open = self.open.lock().unwrap();
        while !*open {
            open = self.cv.wait(open).unwrap();
        }
        Ok(())
    }
}

/// A transport that hands its context to the test: the test is the source.
struct HandOver(std::sync::mpsc::Sender<spiralwatch::daemon::transport::TransportCtx>);

impl spiralwatch::daemon::transport::Transport for HandOver {
    fn name(&self) -> &'static str {
        "test"
    }
    fn start(
        self: Box<Self>,
        ctx: spiralwatch::daemon::transport::TransportCtx,
    ) -> spiralwatch::daemon::transport::StartFuture {
        Box::pin(async move {
            let mut shutdown = ctx.shutdown.clone();
            self.0.send(ctx).unwrap();
            let task: spiralwatch::daemon::transport::TransportTask = Box::pin(async move {
                shutdown.wait().await;
            });
            Ok(task)
        })
    }
}

/// Issue 9: a snapshot write in progress (a store stuck inside `save`) does not stall
/// ingestion: samples keep being taken, counted and answered for while it lasts.
#[tokio::test(flavor = "multi_thread")]
async fn a_slow_state_write_does_not_stall_ingestion() {
    use spiralwatch::daemon::transport::{Control, Inbound};
    use std::sync::atomic::Ordering::SeqCst;
    let text = "log_level = \"warn\"\nsnapshot_period_s = 0.05\nstatus_period_s = 10\n\
        [[machines]]\ninline = { machine = \"tg1\", rotation = \"h_to_v\", speed_class_rpm = 3000, \
        probes = [{ id = \"B8X\", bearing = \"B8\", angle_deg = 45 }, { id = \"B8Y\", bearing = \"B8\", angle_deg = 135 }] }\n\
        [zenoh]\nenabled = false\n";
    let cfg =
        DaemonConfig::parse(text, "test config", Path::new("."), &Overrides::default()).unwrap();
    let store = Arc::new(GatedStore {
        entered: Default::default(),
        open: Mutex::new(false),
        cv: Default::default(),
    });
    let (ctx_tx, ctx_rx) = std::sync::mpsc::channel();
    let stop_tx = spiralwatch::daemon::Shutdown::new();
    let daemon = tokio::spawn(spiralwatch::daemon::serve(
        cfg,
        spiralwatch::daemon::ServeOptions {
            reload_from: None,
            signals: false,
            stop: Some(stop_tx.clone()),
            extra_transports: vec![Box::new(HandOver(ctx_tx))],
            state_store: Some(store.clone()),
        },
    ));
    let ctx = tokio::task::spawn_blocking(move || ctx_rx.recv_timeout(Duration::from_secs(30)))
        .await
        .unwrap()
        .expect("the daemon starts its transports");
    let samples = common::spiral("tg1", 3600, 10);
    let (first, rest) = samples.split_at(20);
    let inbound = ctx.inbound.clone();
    let send = move |batch: Vec<Sample>| inbound.send(Inbound::Samples(batch)).unwrap();
    send(first.to_vec());
    // The periodic snapshot of the dirty state is now stuck in the store.
    let s = store.clone();
    tokio::task::spawn_blocking(move || {
        wait_for("a snapshot write to start", Duration::from_secs(20), || {
            (s.entered.load(SeqCst) >= 1).then_some(())
        })
    })
    .await
    .unwrap();
    // While it is stuck, the rest goes in from a source thread...
    let rest = rest.to_vec();
    let n_rest = rest.len();
    let feeder = std::thread::spawn(move || {
        for chunk in rest.chunks(7) {
            send(chunk.to_vec());
        }
    });
    // ...and the status (answered under the same lock) counts every sample.
    let control = ctx.control.clone();
    let total = samples.len() as u64;
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        let (reply, answer) = tokio::sync::oneshot::channel();
        control.send(Control::Status { reply }).await.unwrap();
        let st = answer.await.unwrap();
        let got = st[0].json["daemon"]["samples_in"].as_u64().unwrap();
        let accepted = st[0].json["counters"]["accepted"].as_u64().unwrap();
        if got == total && accepted == total {
            break;
        }
        assert!(
            Instant::now() < until,
            "ingestion stalled behind the state write: {got} of {total} samples taken"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(
        !*store.open.lock().unwrap(),
        "the write was in progress all along"
    );
    assert_eq!(
        store.entered.load(SeqCst),
        1,
        "one write, still in progress"
    );
    feeder.join().unwrap();
    assert_eq!(n_rest as u64 + 20, total);
    // Let the disk finish; the daemon stops cleanly and writes its final state.
    *store.open.lock().unwrap() = true;
    store.cv.notify_all();
    stop_tx.trigger();
    drop(ctx);
    tokio::time::timeout(Duration::from_secs(30), daemon)
        .await
        .expect("the daemon stops")
        .unwrap()
        .unwrap();
    assert!(
        store.entered.load(SeqCst) >= 2,
        "the final state is written"
    );
}
