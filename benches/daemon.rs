//! Daemon over Zenoh on loopback, in one run (SPEC.md performance table):
//!
//! 1. raw zenoh pub/sub rate for the very payloads the daemon gets: plain (the
//!    baseline), and with the subscriber declaring the publication keys as the daemon
//!    does for its configured probes (zenoh at its best; the stricter comparison);
//! 2. the daemon's sustained ingest rate with zero loss (targets: at least 100k
//!    samples/s and 50% of raw), the tg9 demo machine with its rotor model, 18 probes;
//!    then the same for a machine the daemon learns from the data (model-free);
//! 3. publish-to-event latency p50/p99 (target p99 <= 10 ms): a sample the Monitor
//!    answers with an event (an unconfigured probe -> data_quality), timed from the put
//!    to the event arriving at a subscriber of `spiral/tg1/warning`;
//! 4. memory: RSS of the process while a 24 h, 18-probe, 1 Hz stream goes through the
//!    daemon at full speed (flat = bounded state).
//!
//! Phase 2c, the write-ahead journal's cost: fresh daemons on the same payloads, with
//! the journal and without it (snapshots only), alternated; the ratio of their rates.
//! `SPIRALWATCH_BENCH_JOURNAL_ONLY=1` runs that phase alone.
//!
//! Run: `cargo bench --bench daemon --profile dev` (the dev profile shares the
//! already-built dependencies; release is faster still). `SPIRALWATCH_BENCH_N` sets the
//! sample count of phases 1-2 (default 300000); `SPIRALWATCH_BENCH_24H=0` skips phase 4.

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use spiralwatch::daemon::zenoh::client_session;
use spiralwatch::daemon::{DaemonConfig, Overrides};
use spiralwatch::io::payload::{Encoding, encode};
use spiralwatch::sample::Sample;

/// The process harness of the tests (free ports).
#[allow(dead_code)] // the bench uses part of it
#[path = "../tests/common/mod.rs"]
mod common;

use common::free_port;

/// The measuring helpers shared by the benches (percentiles, the daemon harness).
mod shared;
use shared::daemon::{
    get_json, json_publisher, spawn_daemon, tg9_config_text, turning, wait_matching,
};
use shared::pct;

const PROBES: [&str; 18] = [
    "B1X", "B1Y", "B2X", "B2Y", "B3X", "B3Y", "B4X", "B4Y", "B5X", "B5Y", "B6X", "B6Y", "B7X",
    "B7Y", "B8X", "B8Y", "B9X", "B9Y",
];

/// Sample `i` of an 18-probe stream at 1 Hz per probe: a slowly turning 1X vector.
fn sample(i: u64, probe: &str) -> Sample {
    sample_of("tg1", i, probe)
}

/// Sample `i` of machine `machine`.
fn sample_of(machine: &str, i: u64, probe: &str) -> Sample {
    Sample::Vector(turning(machine, probe, (i / PROBES.len() as u64) as i64))
}

fn payloads(from: u64, n: u64) -> Vec<(usize, Vec<u8>)> {
    payloads_of("tg1", from, n)
}

fn payloads_of(machine: &str, from: u64, n: u64) -> Vec<(usize, Vec<u8>)> {
    (from..from + n)
        .map(|i| {
            let p = (i % PROBES.len() as u64) as usize;
            (p, encode(&sample_of(machine, i, PROBES[p]), Encoding::Json))
        })
        .collect()
}

async fn publishers(s: &zenoh::Session, machine: &str) -> Vec<zenoh::pubsub::Publisher<'static>> {
    shared::daemon::publishers(s, machine, &PROBES).await
}

/// Waits (at most 20 s) until the daemon's subscriber matches `p`.
async fn matched(p: &zenoh::pubsub::Publisher<'_>) {
    let until = Instant::now() + Duration::from_secs(20);
    wait_matching(p, until, "no subscriber matched").await;
}

/// Phase 1: raw zenoh rate, samples/s. With `declare_keys` the subscriber's session
/// declares the 18 publication keys first, as the daemon does for its configured
/// probes (zenoh then keeps the route of each key instead of matching every sample).
async fn raw_rate(data: &[(usize, Vec<u8>)], declare_keys: bool) -> f64 {
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let sub_s = client_session(&[], std::slice::from_ref(&ep))
        .await
        .unwrap();
    let mut keys = Vec::new();
    if declare_keys {
        for p in PROBES {
            keys.push(
                sub_s
                    .declare_keyexpr(format!("spiral/tg1/vector1x/{p}"))
                    .await
                    .unwrap(),
            );
        }
    }
    let count = Arc::new(AtomicU64::new(0));
    let c = count.clone();
    let _sub = sub_s
        .declare_subscriber("spiral/*/vector1x/*")
        .callback(move |s| {
            // Touch the payload as any consumer would.
            std::hint::black_box(s.payload().len());
            c.fetch_add(1, Ordering::Relaxed);
        })
        .await
        .unwrap();
    let pub_s = client_session(&[ep], &[]).await.unwrap();
    let pubs = publishers(&pub_s, "tg1").await;
    matched(&pubs[0]).await;
    let n = data.len() as u64;
    let t = Instant::now();
    for (p, body) in data {
        pubs[*p].put(body.clone()).await.unwrap();
    }
    while count.load(Ordering::Relaxed) < n {
        tokio::time::sleep(Duration::from_millis(1)).await;
        assert!(
            t.elapsed() < Duration::from_secs(300),
            "raw subscriber lost samples"
        );
    }
    let rate = n as f64 / t.elapsed().as_secs_f64();
    drop(pubs);
    let _ = pub_s.close().await;
    let _ = sub_s.close().await;
    rate
}

struct Status {
    accepted: u64,
    rejected: u64,
    /// The daemon's write-ahead journal: samples written, samples not journalled.
    journal_written: u64,
    journal_dropped: u64,
}

async fn status(s: &zenoh::Session) -> Option<Status> {
    status_of(s, "tg1").await
}

async fn status_of(s: &zenoh::Session, machine: &str) -> Option<Status> {
    let v = get_json(s, format!("spiral/{machine}/status")).await?;
    Some(Status {
        accepted: v["counters"]["accepted"].as_u64()?,
        rejected: v["counters"]["rejected"].as_u64()?,
        journal_written: v["daemon"]["journal_written"].as_u64().unwrap_or(0),
        journal_dropped: v["daemon"]["journal_dropped"].as_u64().unwrap_or(0),
    })
}

/// A daemon served in this process on its own port (the tg9 machine file, its state in
/// a fresh directory), a client session with publishers on tg1's 18 keys, matched, and
/// tg1's accepted count when the daemon first answered (`base`).
struct InProcess {
    stop: spiralwatch::daemon::Shutdown,
    daemon: tokio::task::JoinHandle<Result<(), spiralwatch::daemon::error::DaemonError>>,
    client: zenoh::Session,
    pubs: Vec<zenoh::pubsub::Publisher<'static>>,
    base: u64,
    _state: tempfile::TempDir,
}

impl InProcess {
    /// `accept_unconfigured`: the daemon learns machines it has no file for;
    /// `journal`: with the write-ahead journal, else with the snapshots alone (the state
    /// store injected, so no journal is kept).
    async fn start(accept_unconfigured: bool, journal: bool) -> InProcess {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let state = tempfile::tempdir().unwrap();
        let ep = format!("tcp/127.0.0.1:{}", free_port());
        let text = tg9_config_text(
            &format!("accept_unconfigured = {accept_unconfigured}\nsnapshot_period_s = 10\n"),
            "",
        );
        let ov = Overrides {
            listen: vec![ep.clone()],
            state_dir: Some(state.path().to_path_buf()),
            ..Default::default()
        };
        let cfg = DaemonConfig::parse(&text, "bench config", &root, &ov).unwrap();
        let store: Option<Arc<dyn spiralwatch::daemon::state::StateStore>> = if journal {
            None
        } else {
            Some(Arc::new(spiralwatch::daemon::state::DirStore(
                state.path().to_path_buf(),
            )))
        };
        let stop = spiralwatch::daemon::Shutdown::new();
        let daemon = spawn_daemon(cfg, &stop, Vec::new(), store);
        let client = client_session(&[ep], &[]).await.unwrap();
        let pubs = publishers(&client, "tg1").await;
        matched(&pubs[0]).await;
        let base = loop {
            if let Some(s) = status(&client).await {
                break s.accepted;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        };
        InProcess {
            stop,
            daemon,
            client,
            pubs,
            base,
            _state: state,
        }
    }

    /// Puts `data` on tg1's keys and waits until the daemon has taken every sample
    /// (accepted or rejected; at most 600 s). The seconds the puts took, the seconds
    /// until all was taken, and tg1's status then.
    async fn ingest(&self, data: &[(usize, Vec<u8>)]) -> (f64, f64, Status) {
        let n = data.len() as u64;
        let t = Instant::now();
        for (p, body) in data {
            self.pubs[*p].put(body.clone()).await.unwrap();
        }
        let publish_s = t.elapsed().as_secs_f64();
        let st = loop {
            let s = status(&self.client).await.expect("status");
            if s.accepted + s.rejected >= self.base + n {
                break s;
            }
            assert!(t.elapsed() < Duration::from_secs(600), "daemon stalled");
            tokio::time::sleep(Duration::from_millis(10)).await;
        };
        (publish_s, t.elapsed().as_secs_f64(), st)
    }

    /// Closes the client and stops the daemon.
    async fn stop(self) {
        drop(self.pubs);
        let _ = self.client.close().await;
        self.stop.trigger();
        let _ = self.daemon.await;
    }
}

/// The daemon's sustained ingest rate (samples/s) of `data` on tg1, with its state in a
/// fresh directory: with the write-ahead journal (`journal`), or with the snapshots
/// alone; and the samples lost.
async fn ingest_rate(data: &[(usize, Vec<u8>)], journal: bool) -> (f64, u64) {
    let d = InProcess::start(false, journal).await;
    let (_, elapsed, st) = d.ingest(data).await;
    let n = data.len() as u64;
    let lost = d.base + n - st.accepted;
    d.stop().await;
    (n as f64 / elapsed, lost)
}

/// Phase 2c: what the write-ahead journal costs, in one run: fresh daemons on the same
/// payloads, with and without the journal, alternated twice (the better of each).
async fn journal_cost(data: &[(usize, Vec<u8>)]) {
    let (mut with, mut without) = (0.0f64, 0.0f64);
    let mut lost = 0;
    for _ in 0..2 {
        let (r, l) = ingest_rate(data, true).await;
        with = with.max(r);
        lost += l;
        let (r, l) = ingest_rate(data, false).await;
        without = without.max(r);
        lost += l;
    }
    println!(
        "journal cost ({} samples, 18 probes, best of 2 each): with the journal {with:.0} samples/s, without {without:.0} samples/s, ratio {:.2} (lost {lost})",
        data.len(),
        with / without
    );
}

fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

/// Decode + Monitor alone on the same payloads (what the shell adds to zenoh), samples/s.
fn ceiling_rate(data: &[(usize, Vec<u8>)]) -> f64 {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    let cfg = DaemonConfig::parse(
        "[[machines]]\nfile = \"machines/tg9.toml\"\n",
        "bench config",
        &root,
        &Overrides::default(),
    )
    .unwrap();
    let preds = spiralwatch::config::load_predictors(&cfg).unwrap();
    let mut mon = spiralwatch::monitor::Monitor::new(cfg.monitor.clone(), preds);
    let mut ev = Vec::new();
    let t = Instant::now();
    for (_, body) in data {
        for s in spiralwatch::io::payload::decode(
            spiralwatch::io::payload::MessageKind::Vector1X,
            Encoding::Json,
            body,
        )
        .unwrap()
        {
            mon.ingest(&s, &mut ev);
        }
    }
    data.len() as f64 / t.elapsed().as_secs_f64()
}

#[tokio::main(flavor = "multi_thread")]
async fn main() {
    let n: u64 = std::env::var("SPIRALWATCH_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300_000);
    let do_24h = std::env::var("SPIRALWATCH_BENCH_24H").map_or(true, |v| v != "0");
    let data = payloads(0, n);
    if std::env::var_os("SPIRALWATCH_BENCH_CEILING_ONLY").is_some() {
        // For profiling the daemon's own work: decode + Monitor, ten times over.
        let mut r = 0.0;
        for _ in 0..10 {
            r = ceiling_rate(&data);
        }
        println!("decode + Monitor, no transport: {r:.0} samples/s");
        return;
    }
    if std::env::var_os("SPIRALWATCH_BENCH_JOURNAL_ONLY").is_some() {
        journal_cost(&data).await;
        return;
    }
    println!("daemon benchmark: {n} Vector1X JSON payloads, 18 probes, loopback TCP, one process");

    // 1. raw zenoh: plain pub/sub (the baseline) and with the keys declared on the
    // subscriber (zenoh at its best, the stricter comparison).
    let raw_plain = raw_rate(&data, false).await;
    let raw_keys = raw_rate(&data, true).await;
    let raw = raw_plain.max(raw_keys);
    println!("raw zenoh pub/sub, plain:     {raw_plain:>10.0} samples/s (baseline)");
    println!(
        "raw zenoh pub/sub, keys declared on the subscriber (as the daemon does): {raw_keys:.0} samples/s"
    );

    // 2. the daemon, in process, on its own port
    // Reference for what the shell adds: decode + Monitor alone on the same payloads.
    let ceiling = ceiling_rate(&data);
    println!(
        "decode + Monitor, no transport: {ceiling:>9.0} samples/s (same build; the daemon's ceiling)"
    );
    let d = InProcess::start(true, true).await;
    let (client, pubs, base) = (&d.client, &d.pubs, d.base);
    let (publish_s, elapsed, st) = d.ingest(&data).await;
    let ingest = n as f64 / elapsed;
    let lost = base + n - st.accepted;
    // Publisher, zenoh and daemon share this process's cores: when they are the limit,
    // moving a sample costs 1/raw and monitoring it 1/ceiling, so no shell can beat
    // 1 / (1/raw + 1/ceiling) here.
    let bound = 1.0 / (1.0 / raw + 1.0 / ceiling);
    let verdict = |ok: bool| if ok { "met" } else { "NOT met" };
    println!(
        "daemon sustained ingest:      {ingest:>10.0} samples/s, accepted {} of {n}, lost {lost} (publish side {:.0}/s); target >= 100000/s [{}]",
        st.accepted - base,
        n as f64 / publish_s,
        verdict(ingest >= 1e5 && lost == 0),
    );
    println!(
        "  vs plain zenoh pub/sub ({raw_plain:.0}/s): {:.0}% [target >= 50%: {}]; vs zenoh with the keys declared on the subscriber ({raw_keys:.0}/s): {:.0}% [{}]",
        100.0 * ingest / raw_plain,
        verdict(ingest >= 0.5 * raw_plain),
        100.0 * ingest / raw_keys,
        verdict(ingest >= 0.5 * raw_keys),
    );
    println!(
        "  shared-CPU bound 1/(1/raw + 1/ceiling) = {bound:.0} samples/s ({:.0}% of the better raw); the daemon reaches {:.0}% of it on {} cores",
        100.0 * bound / raw,
        100.0 * ingest / bound,
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );

    // 2b. a machine the daemon learns from the data (accept_unconfigured, model-free):
    // its keys are declared once its probes are known.
    {
        let learnt = payloads_of("tg5", 0, n / 3);
        let pubs5 = publishers(client, "tg5").await;
        let t = Instant::now();
        for (p, body) in &learnt {
            pubs5[*p].put(body.clone()).await.unwrap();
        }
        let st = loop {
            if let Some(s) = status_of(client, "tg5").await
                && s.accepted + s.rejected >= learnt.len() as u64
            {
                break s;
            }
            assert!(
                t.elapsed() < Duration::from_secs(600),
                "daemon stalled on tg5"
            );
            tokio::time::sleep(Duration::from_millis(10)).await;
        };
        let rate = learnt.len() as f64 / t.elapsed().as_secs_f64();
        println!(
            "learnt machine (accept_unconfigured, model-free): {rate:.0} samples/s, accepted {} of {}",
            st.accepted,
            learnt.len()
        );
    }

    // 2c. the write-ahead journal's cost (fresh daemons, same payloads).
    journal_cost(&data).await;

    // 3. latency: one sample of an unconfigured probe at a time -> data_quality event.
    let sent: Arc<std::sync::Mutex<HashMap<i64, Instant>>> = Default::default();
    let lat: Arc<std::sync::Mutex<Vec<f64>>> = Default::default();
    let (sm, lm) = (sent.clone(), lat.clone());
    let _sub = client
        .declare_subscriber("spiral/tg1/warning")
        .callback(move |s| {
            let now = Instant::now();
            let Ok(v) = serde_json::from_slice::<serde_json::Value>(&s.payload().to_bytes()) else {
                return;
            };
            if let Some(st) = v["stamp_ns"].as_i64()
                && let Some(t0) = sm.lock().unwrap().remove(&st)
            {
                lm.lock().unwrap().push((now - t0).as_secs_f64() * 1e3);
            }
        })
        .await
        .unwrap();
    let lat_pub = json_publisher(client, "spiral/tg1/vector1x/LAT1".into()).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let k = 2000;
    for j in 0..k {
        let mut s = sample(n + j, "LAT1");
        if let Sample::Vector(v) = &mut s {
            v.stamp_ns += 1_000_000_000 * (j as i64 + 10);
        }
        sent.lock().unwrap().insert(s.stamp_ns(), Instant::now());
        lat_pub.put(encode(&s, Encoding::Json)).await.unwrap();
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    let mut l = lat.lock().unwrap().clone();
    if l.is_empty() {
        println!("publish-to-event latency:     no events received");
    } else {
        let (p50, p99, max) = (pct(&mut l, 0.5), pct(&mut l, 0.99), pct(&mut l, 1.0));
        println!(
            "publish-to-event latency:     p50 {p50:.2} ms, p99 {p99:.2} ms, max {max:.2} ms over {} events (target p99 <= 10 ms)",
            l.len()
        );
    }

    // 4. memory over a 24 h stream at full speed.
    if do_24h {
        let total = 86_400 * PROBES.len() as u64;
        let start = n + k + 100 * PROBES.len() as u64;
        let rss0 = rss_kib();
        let mut marks = Vec::new();
        let t = Instant::now();
        let chunk = total / 8;
        for c in 0..8 {
            for i in 0..chunk {
                let idx = start + c * chunk + i;
                let p = (idx % PROBES.len() as u64) as usize;
                pubs[p]
                    .put(encode(&sample(idx, PROBES[p]), Encoding::Json))
                    .await
                    .unwrap();
            }
            marks.push(rss_kib());
        }
        let st = loop {
            let s = status(client).await.expect("status");
            if s.accepted + s.rejected >= base + n + k + 8 * chunk {
                break s;
            }
            tokio::time::sleep(Duration::from_millis(50)).await;
        };
        let rss_end = rss_kib();
        // The journal's counters once what is pending was written (one sync period on).
        tokio::time::sleep(Duration::from_millis(1500)).await;
        let (jw, jd) = status(client)
            .await
            .map_or((0, 0), |s| (s.journal_written, s.journal_dropped));
        println!(
            "24 h stream (18 probes, 1 Hz): {} samples in {:.1} s; RSS start {} MiB, per 3 h of trace: {:?} MiB, end {} MiB (accepted {}; journal: {} written, {} not journalled, in the whole run)",
            8 * chunk,
            t.elapsed().as_secs_f64(),
            rss0 / 1024,
            marks.iter().map(|m| m / 1024).collect::<Vec<_>>(),
            rss_end / 1024,
            st.accepted - base,
            jw,
            jd,
        );
    }

    d.stop().await;
}
