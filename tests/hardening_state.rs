//! Hardening II (issue 24 item 4): the state file and the journal. A failed final save
//! used to exit 0 (and the next start restored the old snapshot without a word), a
//! SIGKILL lost everything since the last snapshot, the first samples after a restart
//! made every other probe "stale for 62 min", a damaged state file was often accepted
//! and a huge one was read whole. Each test reproduces one of these against the binary.
//!
//! Every daemon here runs on its own 127.0.0.1 port, multicast scouting off, and every
//! wait polls a condition with a deadline; no timing is asserted.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde_json::Value;
use spiralwatch::io::payload::{Encoding, encode};
use spiralwatch::sample::{Sample, Vector1X};

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use common::{
    Proc, T0, free_port, get_replies, json_of, ready_daemon, vm_kib, wait_for, wait_liveliness,
    write,
};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// tg1 (two probes at B8, the tg9 model), ticks every 0.1 s, status every 0.2 s, and
/// periodic snapshots only every `snapshot_s`.
fn config(dir: &Path, snapshot_s: f64) -> PathBuf {
    let text = format!(
        r#"log_level = "info,zenoh=warn"
data_quality_interval_s = 0
tick_period_s = 0.1
status_period_s = 0.2
snapshot_period_s = {snapshot_s}
[[machines]]
inline = {{ machine = "tg1", rotation = "h_to_v", model = "{model}", hot_spots = ["B8-journal"], oil_bearing = "B8", speed_class_rpm = 3000, probes = [{{ id = "B8X", bearing = "B8", angle_deg = 45 }}, {{ id = "B8Y", bearing = "B8", angle_deg = 135 }}] }}
[zenoh]
multicast_scouting = false
gossip_scouting = false
"#,
        model = root().join("config/models/tg9.toml").display()
    );
    write(dir, "c.toml", &text)
}

/// A temporary directory with [`config`] in it and the path of the state directory
/// inside it (not made yet).
fn setup(snapshot_s: f64) -> (tempfile::TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let cfg = config(dir.path(), snapshot_s);
    (dir, state, cfg)
}

/// `run --config cfg --listen <a free port> --state-dir state`, ready, and a session
/// connected to it that has seen its liveliness token.
async fn start(cfg: &Path, state: &Path) -> (Proc, zenoh::Session) {
    let port = free_port();
    let d = ready_daemon(cfg, port, &[OsStr::new("--state-dir"), state.as_os_str()]);
    (d, session(port).await)
}

/// Closes the session and stops the daemon, which must exit 0.
fn shut_down(d: Proc, s: zenoh::Session) {
    drop(s);
    assert_eq!(d.stop(), Some(0));
}

async fn session(port: u16) -> zenoh::Session {
    let s = spiralwatch::daemon::zenoh::client_session(&[format!("tcp/127.0.0.1:{port}")], &[])
        .await
        .unwrap();
    assert!(
        wait_liveliness(&s, "spiral/*/monitor", Duration::from_secs(30)).await,
        "no daemon liveliness token"
    );
    s
}

async fn status(s: &zenoh::Session) -> Option<Value> {
    get_replies(s, "spiral/tg1/status", Duration::from_secs(5))
        .await
        .first()
        .and_then(json_of)
}

/// Polls tg1's status until `pred` holds (deadline 60 s).
async fn wait_status(s: &zenoh::Session, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
    let until = Instant::now() + Duration::from_secs(60);
    let mut last = Value::Null;
    loop {
        if let Some(st) = status(s).await {
            if pred(&st) {
                return st;
            }
            last = st;
        }
        assert!(Instant::now() < until, "status never showed {what}: {last}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Waits for the status of a restarted daemon to say it restored the state.
async fn restored(s: &zenoh::Session) -> Value {
    wait_status(s, "the restore", |st| {
        st["daemon"]["state_restored"] == true
    })
    .await
}

/// Input resumes at `t_s` (one sample of B8X); waits for the status to show the gap.
async fn resume(s: &zenoh::Session, t_s: i64) -> Value {
    s.put(
        "spiral/tg1/vector1x/B8X",
        encode(&vector(t_s, "B8X"), Encoding::Json),
    )
    .await
    .unwrap();
    wait_status(s, "the gap", |st| st["daemon"]["state_gap"].is_object()).await
}

fn vector(t_s: i64, probe: &str) -> Sample {
    Sample::Vector(Vector1X {
        stamp_ns: T0 + t_s * 1_000_000_000,
        machine: "tg1".into(),
        probe: probe.into(),
        speed_rpm: 3000.0,
        amplitude_um_pp: 40.0 + (t_s % 7) as f64 * 0.1,
        phase_lag_deg: 30.0,
    })
}

/// Puts the sample of `probe` at `t_s` (blocking when congested).
async fn put(s: &zenoh::Session, t_s: i64, probe: &str) -> zenoh::Result<()> {
    s.put(
        format!("spiral/tg1/vector1x/{probe}"),
        encode(&vector(t_s, probe), Encoding::Json),
    )
    .congestion_control(zenoh::qos::CongestionControl::Block)
    .await
}

/// Puts samples of both probes at `from_s..to_s` (one per second of stamp time).
async fn feed(s: &zenoh::Session, from_s: i64, to_s: i64) {
    for t in from_s..to_s {
        for p in ["B8X", "B8Y"] {
            put(s, t, p).await.unwrap();
        }
    }
}

fn accepted(st: &Value) -> u64 {
    st["daemon"]["monitor_accepted"].as_u64().unwrap_or(0)
}

/// Samples of tg1 the state file in `state` covers (what a restart gets without the
/// journal).
fn snapshot_accepted(cfg: &Path, state: &Path) -> u64 {
    use spiralwatch::daemon::{DaemonConfig, Overrides};
    let dcfg = DaemonConfig::load(cfg, &Overrides::default()).unwrap();
    let snap = spiralwatch::daemon::state::load(state).unwrap().unwrap();
    let preds = spiralwatch::config::load_predictors(&dcfg).unwrap();
    let m = spiralwatch::monitor::Monitor::restore(dcfg.monitor.clone(), preds, snap).unwrap();
    m.counters().accepted
}

/// A failed final save used to exit 0, and the next start restored the previous
/// snapshot without a word. Now: logged at ERROR, exit status 1; the journal kept what
/// the snapshot lacks, so the next start still has every sample.
#[tokio::test(flavor = "multi_thread")]
async fn a_failed_final_save_exits_non_zero_and_the_journal_keeps_the_rest() {
    let (_dir, state, cfg) = setup(3600.0);
    let (d, s) = start(&cfg, &state).await;
    feed(&s, 0, 100).await;
    wait_status(&s, "200 accepted", |st| accepted(st) == 200).await;
    // The start's base snapshot is on disk; then no new state file can be written
    // (the temp file's name taken by a directory: this fails even for root, unlike a
    // read-only directory).
    wait_for("the base snapshot", Duration::from_secs(20), || {
        state.join("monitor-state.cbor").exists().then_some(())
    });
    std::fs::create_dir(state.join("monitor-state.cbor.tmp")).unwrap();
    drop(s);
    let mut d = d;
    d.signal("TERM");
    let code = d.wait_exit(Duration::from_secs(30));
    let log = d.log();
    assert_eq!(code, Some(1), "{log}");
    assert!(
        log.lines()
            .any(|l| l.contains("ERROR") && l.contains("the final state could not be written")),
        "{log}"
    );
    assert!(log.contains("the final state was not written"), "{log}");

    // Restarted: the older snapshot plus the journal give every sample back, and the
    // status says how old the snapshot is.
    std::fs::remove_dir(state.join("monitor-state.cbor.tmp")).unwrap();
    let on_disk = snapshot_accepted(&cfg, &state);
    assert!(on_disk < 200, "the snapshot on disk is the older one");
    let (d, s) = start(&cfg, &state).await;
    let st = restored(&s).await;
    let daemon = &st["daemon"];
    assert_eq!(accepted(&st), 200, "{daemon}");
    assert_eq!(daemon["journal_replayed"], 200 - on_disk, "{daemon}");
    assert!(daemon["state_age_s"].as_f64().is_some(), "{daemon}");
    assert!(
        d.log().contains("state restored: snapshot written"),
        "{}",
        d.log()
    );
    shut_down(d, s);
}

/// SIGKILL used to lose every sample since the last snapshot (up to snapshot_period_s);
/// now at most the journal's fsync interval (1 s). After the burst the test waits until
/// the status says the journal holds it (`journal_written`), kills, restarts: every
/// sample is back, the gap to the first new sample is said in the log and the status,
/// and the other probe is not called stale for the span the daemon did not see.
#[tokio::test(flavor = "multi_thread")]
async fn sigkill_loses_at_most_the_journal_interval_and_the_gap_is_said() {
    // No periodic snapshot during the test: only the base snapshot and the journal.
    let (_dir, state, cfg) = setup(3600.0);
    let (d, s) = start(&cfg, &state).await;
    let n = 300i64;
    feed(&s, 0, n).await;
    let st = wait_status(&s, "the burst journalled", |st| {
        st["daemon"]["journal_written"].as_u64() == Some(2 * n as u64)
    })
    .await;
    assert_eq!(accepted(&st), 2 * n as u64, "{st}");
    drop(s);
    d.kill9();
    let on_disk = snapshot_accepted(&cfg, &state);
    assert!(
        on_disk < 2 * n as u64,
        "the journal holds what the snapshot lacks"
    );

    let (d, s) = start(&cfg, &state).await;
    let st = restored(&s).await;
    assert_eq!(
        accepted(&st),
        2 * n as u64,
        "lost by SIGKILL: {}",
        st["daemon"]
    );
    assert_eq!(
        st["daemon"]["journal_replayed"],
        2 * n as u64 - on_disk,
        "{}",
        st["daemon"]
    );
    assert!(st["daemon"]["state_gap"].is_null(), "no live sample yet");

    // The plant went on while the daemon was down: input resumes 62 min later, on B8X
    // only at first.
    let st = resume(&s, n - 1 + 3720).await;
    let gap = &st["daemon"]["state_gap"];
    assert_eq!(gap["seconds"], 3720.0, "{gap}");
    assert_eq!(gap["from_ns"], T0 + (n - 1) * 1_000_000_000, "{gap}");
    let msg = gap["message"].as_str().unwrap();
    assert!(msg.contains("were not seen"), "{msg}");
    d.wait_log("were not seen", Duration::from_secs(10));
    // Ten more status rounds (ticks every 0.1 s): B8Y is judged from the resumption,
    // not from its last sample 62 min of stamp time before.
    for _ in 0..10 {
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let st = status(&s).await.unwrap();
    let probes = st["probes"].as_array().unwrap();
    assert!(probes.iter().all(|p| p["stale"] == false), "{st}");
    assert!(!d.log().contains("is stale"), "{}", d.log());
    shut_down(d, s);
}

/// SIGKILL in the middle of a fast burst (issue 24: "SIGKILL after a burst"), without
/// waiting for the journal: the test polls the status while it feeds, kills the
/// daemon right after a status answer, restarts it. What comes back is all the daemon
/// took up to at most the journal's fsync interval (1 s, `SYNC_PERIOD`) before the
/// kill, plus the time of one write: asserted within 2 s on this shared host, and the
/// figure printed. The start says what it replayed (log and `journal_replayed`), and
/// the first new sample the gap (`state_gap`).
#[tokio::test(flavor = "multi_thread")]
async fn sigkill_during_a_fast_burst_loses_at_most_the_fsync_interval() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
    let (_dir, state, cfg) = setup(3600.0);
    let (d, s) = start(&cfg, &state).await;
    let stop = Arc::new(AtomicBool::new(false));
    let next = Arc::new(AtomicI64::new(0));
    let feeder = {
        let (s, stop, next) = (s.clone(), stop.clone(), next.clone());
        tokio::spawn(async move {
            let mut t = 0i64;
            while !stop.load(Ordering::Relaxed) {
                for p in ["B8X", "B8Y"] {
                    // The daemon may be gone: a put without a subscriber is no error.
                    let _ = put(&s, t, p).await;
                }
                t += 1;
                next.store(t, Ordering::Relaxed);
            }
        })
    };
    // (time of the answer, samples accepted) while the burst goes on.
    let mut seen: Vec<(Instant, u64)> = Vec::new();
    let began = Instant::now();
    loop {
        if let Some(st) = status(&s).await {
            seen.push((Instant::now(), accepted(&st)));
        }
        if began.elapsed() > Duration::from_secs(4) && seen.last().is_some_and(|x| x.1 > 1000) {
            break;
        }
        assert!(
            began.elapsed() < Duration::from_secs(60),
            "the burst is not taken: {seen:?}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    d.kill9();
    let killed = Instant::now();
    stop.store(true, Ordering::Relaxed);
    let _ = feeder.await;
    drop(s);
    let (last_at, last) = *seen.last().unwrap();
    let rate = last as f64 / last_at.duration_since(seen[0].0).as_secs_f64().max(1e-3);
    let on_disk = snapshot_accepted(&cfg, &state);

    let (d, s) = start(&cfg, &state).await;
    let st = restored(&s).await;
    let back = accepted(&st);
    let daemon = &st["daemon"];
    // The restored count is what the daemon had taken at some moment before the kill:
    // the last status answer that had no more than that.
    let covered_at = seen
        .iter()
        .rev()
        .find(|(_, n)| *n <= back)
        .map_or(began, |(t, _)| *t);
    let lost_s = killed.duration_since(covered_at).as_secs_f64();
    let lost = last.saturating_sub(back);
    eprintln!(
        "burst at {rate:.0} samples/s: {last} taken at the last status before SIGKILL, {back} back after the restart ({} from the snapshot, {} replayed from the journal, damaged {}): lost {lost} samples, at most the last {lost_s:.2} s of input",
        on_disk, daemon["journal_replayed"], daemon["journal_damaged"]
    );
    assert!(
        back > on_disk,
        "nothing came back from the journal: {daemon}"
    );
    assert_eq!(daemon["journal_replayed"], back - on_disk, "{daemon}");
    assert!(
        lost_s <= 2.0,
        "SIGKILL lost {lost_s:.2} s of input ({lost} samples), more than the fsync interval and one write"
    );
    assert!(d.log().contains("journal replayed: "), "{}", d.log());
    // Input resumes (the next stamp after what the feeder sent): the gap is said.
    let st = resume(&s, next.load(Ordering::Relaxed) + 10).await;
    let msg = st["daemon"]["state_gap"]["message"].as_str().unwrap();
    assert!(msg.contains("were not seen"), "{msg}");
    shut_down(d, s);
}

/// A state file with one flipped bit (14 of 40 used to be restored as valid) and a
/// sparse 1.5 GB one (read whole: 1.55 GB resident) are refused with one sentence, set
/// aside, and the daemon starts fresh and small.
#[tokio::test(flavor = "multi_thread")]
async fn damaged_and_oversized_state_files_are_refused_with_a_sentence() {
    let (_dir, state, cfg) = setup(0.2);
    let (d, s) = start(&cfg, &state).await;
    feed(&s, 0, 50).await;
    wait_status(&s, "100 accepted", |st| accepted(st) == 100).await;
    shut_down(d, s);
    let file = state.join("monitor-state.cbor");

    let mut flipped = 0;
    for (i, bit) in [(30usize, 0u8), (0, 3), (9, 1), (14, 6), (21, 2), (200, 7)] {
        let good = std::fs::read(&file).unwrap();
        let mut b = good.clone();
        let at = i.min(b.len() - 1);
        b[at] ^= 1 << bit;
        std::fs::write(&file, &b).unwrap();
        let (d, s) = start(&cfg, &state).await;
        let st = status(&s).await.unwrap();
        let daemon = &st["daemon"];
        assert_eq!(daemon["state_restored"], false, "byte {at}: {daemon}");
        let why = daemon["state_discarded"].as_str().unwrap();
        assert!(why.starts_with("state file"), "{why}");
        assert!(!why.trim_end().contains('\n'), "{why}");
        assert!(daemon["state_set_aside"].as_str().is_some(), "{daemon}");
        assert!(d.log().contains("starting fresh"), "{}", d.log());
        shut_down(d, s);
        // The daemon wrote a fresh state; put the good one back for the next flip.
        std::fs::write(&file, &good).unwrap();
        flipped += 1;
    }
    assert_eq!(flipped, 6);

    let f = std::fs::File::create(&file).unwrap();
    f.set_len(1_500_000_000).unwrap();
    drop(f);
    let (d, s) = start(&cfg, &state).await;
    let st = status(&s).await.unwrap();
    let why = st["daemon"]["state_discarded"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(
        why.contains("is 1500000000 bytes, more than the limit"),
        "{why}"
    );
    let hwm = vm_kib(d.child.id(), "VmHWM");
    assert!(hwm < 200 * 1024, "peak resident {hwm} KiB");
    shut_down(d, s);
}
