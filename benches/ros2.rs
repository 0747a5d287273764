//! The daemon over ROS 2 DDS on loopback, in one run, inside a private network
//! namespace (the bench runs itself again under `unshare -n`, as tests/ros2.rs does, so
//! that DDS discovery cannot reach any other interface):
//!
//! 1. raw ros2-client pub/sub rate of the very messages the daemon gets (Vector1X,
//!    typed with serde, reliable, keep all on the writer, keep last 10000 on the
//!    reader: the daemon's QoS), counted at the subscriber: the baseline;
//! 2. the daemon's sustained ingest rate with zero loss over DDS (targets: at least
//!    50k samples/s and 50% of raw), the tg9 demo machine with its rotor model;
//! 3. publish-to-warning latency p50/p99 (target p99 <= 20 ms): a Vector1X the Monitor
//!    answers with an event (a NaN amplitude -> data_quality), timed from the DDS write
//!    to the SpiralWarning arriving at a DDS reader of /spiral/warnings.
//!
//! Run: `cargo bench --profile dev --bench ros2` (the dev profile is optimised: opt-level
//! 1, dependencies 2; release figures are higher). `SPIRALWATCH_BENCH_N` sets the sample count of
//! phases 1-2 (default 100000); `SPIRALWATCH_BENCH_REORDER_S` the daemon's
//! `[ros2] reorder_window_s` (default 0.002).

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use ros2_client::{
    Context, MessageTypeName, Name, NodeName, NodeOptions,
    qos::{History, QosProfile, WhenFull},
};
use serde::{Deserialize, Serialize};
use spiralwatch::daemon::ros2::dds::{DdsNode, RawCdr, RawReader, wait_for_reader};
use spiralwatch::daemon::ros2::msgs;
use spiralwatch::daemon::zenoh::client_session;
use spiralwatch::daemon::{DaemonConfig, Overrides};
use spiralwatch::io::payload::{Encoding, encode};
use spiralwatch::sample::{Sample, Vector1X};

/// The process harness of the tests (free ports).
#[allow(dead_code)] // the bench uses part of it
#[path = "../tests/common/mod.rs"]
mod common;

use common::free_port;

/// The measuring helpers shared by the benches (percentiles, the daemon harness).
mod shared;
use shared::daemon::{T0, get_json, spawn_daemon, tg9_config_text, turning};
use shared::pct;

const INSIDE: &str = "SPIRALWATCH_BENCH_NETNS";
const PROBES: [&str; 4] = ["B8X", "B8Y", "B7X", "B7Y"];

#[derive(Serialize, Deserialize, Clone, Debug)]
struct Time {
    sec: i32,
    nanosec: u32,
}

/// spiral_msgs/msg/Vector1X as a ros2-client user writes it.
#[derive(Serialize, Deserialize, Clone, Debug)]
struct Vector1XMsg {
    stamp: Time,
    machine: String,
    probe: String,
    speed_rpm: f64,
    amplitude_um_pp: f64,
    phase_lag_deg: f64,
}

fn sample(i: u64) -> Vector1X {
    let probe = PROBES[(i % PROBES.len() as u64) as usize];
    turning("tg1", probe, (i / PROBES.len() as u64) as i64)
}

fn msg(v: &Vector1X) -> Vector1XMsg {
    Vector1XMsg {
        stamp: Time {
            sec: (v.stamp_ns / 1_000_000_000) as i32,
            nanosec: (v.stamp_ns % 1_000_000_000) as u32,
        },
        machine: v.machine.clone(),
        probe: v.probe.clone(),
        speed_rpm: v.speed_rpm,
        amplitude_um_pp: v.amplitude_um_pp,
        phase_lag_deg: v.phase_lag_deg,
    }
}

/// Phase 1: typed ros2-client publisher and subscription in two participants, n
/// messages; (rate at the subscriber in messages/s, received).
async fn raw_rate(n: u64) -> (f64, u64) {
    let qos_w = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Block)
        .history(History::KeepAll);
    let qos_r = QosProfile::publisher_default().history(History::KeepLast { depth: 10_000 });
    let ca = Context::with_options(ros2_client::ContextOptions::new().domain_id(11)).unwrap();
    let cb = Context::with_options(ros2_client::ContextOptions::new().domain_id(11)).unwrap();
    let mut na = ca
        .new_node(
            NodeName::new("/", "bench_pub").unwrap(),
            NodeOptions::new().enable_rosout(false),
        )
        .unwrap();
    let mut nb = cb
        .new_node(
            NodeName::new("/", "bench_sub").unwrap(),
            NodeOptions::new().enable_rosout(false),
        )
        .unwrap();
    let name = Name::new("/spiral", "vector1x").unwrap();
    let ty = MessageTypeName::new("spiral_msgs", "Vector1X");
    let ta = na.create_topic(&name, ty.clone(), &qos_w).unwrap();
    let tb = nb.create_topic(&name, ty, &qos_r).unwrap();
    let publisher = na
        .create_publisher::<Vector1XMsg>(&ta, Some(qos_w))
        .unwrap();
    let sub = nb
        .create_subscription::<Vector1XMsg>(&tb, Some(qos_r))
        .unwrap();
    // The nodes learn of each other's endpoints through their spinners.
    let spin_a = tokio::spawn(na.spinner().unwrap().spin());
    let spin_b = tokio::spawn(nb.spinner().unwrap().spin());
    let until = Instant::now() + Duration::from_secs(30);
    while publisher.get_subscription_count(&na) == 0 {
        assert!(Instant::now() < until, "raw: no subscription matched");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let msgs: Vec<Vector1XMsg> = (0..n).map(|i| msg(&sample(i))).collect();
    let reader = tokio::spawn(async move {
        use futures::StreamExt;
        let mut got = 0u64;
        let mut first: Option<Instant> = None;
        let stream = sub.async_stream();
        futures::pin_mut!(stream);
        let deadline = Instant::now() + Duration::from_secs(300);
        while got < n && Instant::now() < deadline {
            match tokio::time::timeout(Duration::from_secs(5), stream.next()).await {
                Ok(Some(Ok(_))) => {
                    first.get_or_insert_with(Instant::now);
                    got += 1;
                }
                Ok(Some(Err(_))) => {}
                Ok(None) | Err(_) => break,
            }
        }
        (got, Instant::now())
    });
    let t = Instant::now();
    for m in msgs {
        publisher.async_publish(m).await.unwrap();
    }
    let (got, end) = reader.await.unwrap();
    spin_a.abort();
    spin_b.abort();
    drop((publisher, na, nb, ca, cb));
    (got as f64 / (end - t).as_secs_f64(), got)
}

fn drain_count(r: &RawReader) -> usize {
    r.drain_read_notifications();
    let mut n = 0;
    while let Ok(Some(_)) = r.try_take_one() {
        n += 1;
    }
    n
}

/// tg1's (accepted, rejected) and the daemon's inputs_lost.
async fn accepted(s: &zenoh::Session) -> Option<(u64, u64, u64)> {
    let v = get_json(s, "spiral/tg1/status".into()).await?;
    Some((
        v["counters"]["accepted"].as_u64()?,
        v["counters"]["rejected"].as_u64()?,
        v["daemon"]["inputs_lost"].as_u64()?,
    ))
}

fn inside_netns() -> bool {
    if std::env::var_os(INSIDE).is_some() {
        return true;
    }
    let exe = std::env::current_exe().unwrap();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let script = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$0\" \"$@\"";
    let root = Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false);
    let st = Command::new("unshare")
        .args([if root { "-n" } else { "-rn" }, "--", "sh", "-c", script])
        .arg(exe)
        .args(args)
        .env(INSIDE, "1")
        .status();
    match st {
        Ok(s) if s.success() => {}
        Ok(s) => panic!("the bench failed inside its network namespace: {s}"),
        Err(e) => eprintln!(
            "ros2 bench: SKIPPED: cannot make a private network namespace ({e}); DDS runs only inside one"
        ),
    }
    false
}

fn main() {
    if !inside_netns() {
        return;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .unwrap();
    rt.block_on(run());
}

async fn run() {
    let n: u64 = std::env::var("SPIRALWATCH_BENCH_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100_000);
    println!(
        "ros2 benchmark: {n} Vector1X messages over DDS (RustDDS) on loopback in a private network namespace, one process"
    );

    // 1. raw ros2-client
    let (raw, raw_got) = raw_rate(n).await;
    println!(
        "raw ros2-client pub/sub (typed Vector1X, reliable): {raw:>9.0} messages/s, received {raw_got} of {n} (baseline)"
    );

    // 2. the daemon in process, ROS 2 over DDS beside its Zenoh (for the status)
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    // The hold-back of the input merge (reorder.rs) is latency added to every sample:
    // SPIRALWATCH_BENCH_REORDER_S sets it (default: the daemon's default).
    let reorder_s: f64 = std::env::var("SPIRALWATCH_BENCH_REORDER_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(spiralwatch::daemon::ros2::settings::DEFAULT_REORDER_WINDOW_S);
    println!("daemon: [ros2] reorder_window_s = {reorder_s}");
    // The reader's history holds the whole run: RustDDS acknowledges what it receives,
    // taken or not (no flow control back to the publisher), so the publisher may run
    // ahead and the ingest rate is how fast the daemon takes the samples.
    let text = tg9_config_text(
        "",
        &format!(
            "[ros2]\nenabled = true\ndomain = 12\ninput_history_depth = {}\nreorder_window_s = {reorder_s}\n",
            n.max(10_000)
        ),
    );
    let ov = Overrides {
        listen: vec![ep.clone()],
        ..Default::default()
    };
    let cfg = DaemonConfig::parse(&text, "bench config", &root, &ov).unwrap();
    let ros2 = spiralwatch::daemon::ros2::transport(&cfg.ros2);
    let stop_tx = spiralwatch::daemon::Shutdown::new();
    let daemon = spawn_daemon(cfg, &stop_tx, vec![ros2], None);
    let client = client_session(&[ep], &[]).await.unwrap();
    let node = DdsNode::new(12, "/", "bench_frontend", &[]).unwrap();
    let w = node
        .writer(&msgs::TOPIC_VECTOR1X, None, Duration::from_secs(30))
        .unwrap();
    let warnings = node.reader(&msgs::TOPIC_WARNINGS, 10_000).unwrap();
    assert!(
        wait_for_reader(&w, Duration::from_secs(30)).await,
        "daemon reader"
    );
    let base = loop {
        if let Some((a, _, _)) = accepted(&client).await {
            break a;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    let data: Vec<Vec<u8>> = (0..n)
        .map(|i| encode(&Sample::Vector(sample(i)), Encoding::Cdr))
        .collect();
    let t = Instant::now();
    for b in data {
        w.async_write(RawCdr(b), None).await.unwrap();
    }
    let publish_s = t.elapsed().as_secs_f64();
    let (acc, rej, dds_lost) = loop {
        let s = accepted(&client).await.expect("status");
        if s.0 + s.1 + s.2 >= base + n {
            break s;
        }
        assert!(
            t.elapsed() < Duration::from_secs(600),
            "daemon stalled at {s:?}"
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    };
    let elapsed = t.elapsed().as_secs_f64();
    let ingest = n as f64 / elapsed;
    let lost = (base + n).saturating_sub(acc);
    let verdict = |ok: bool| if ok { "met" } else { "NOT met" };
    println!(
        "daemon sustained ingest over DDS: {ingest:>9.0} samples/s, accepted {} of {n} ({rej} rejected), lost {lost} ({dds_lost} counted as inputs_lost) (publish side {:.0}/s); target >= 50000/s with zero loss [{}]",
        acc - base,
        n as f64 / publish_s,
        verdict(ingest >= 5e4 && lost == 0),
    );
    println!(
        "  vs raw ros2-client pub/sub ({raw:.0}/s): {:.0}% [target >= 50%: {}]",
        100.0 * ingest / raw,
        verdict(ingest >= 0.5 * raw),
    );

    // 3. latency: a NaN sample -> a data_quality SpiralWarning
    drain_count(&warnings);
    let mut lat = Vec::new();
    let mut stamp = T0 + 10_000_000 * 1_000_000_000;
    for _ in 0..300 {
        stamp += 1_000_000_000;
        let mut v = sample(0);
        v.stamp_ns = stamp;
        v.amplitude_um_pp = f64::NAN;
        let b = encode(&Sample::Vector(v), Encoding::Cdr);
        let t = Instant::now();
        w.write(RawCdr(b), None).unwrap();
        let until = t + Duration::from_secs(5);
        loop {
            if drain_count(&warnings) > 0 {
                lat.push(t.elapsed().as_secs_f64() * 1e3);
                break;
            }
            if Instant::now() > until {
                break;
            }
            std::hint::spin_loop();
            tokio::task::yield_now().await;
        }
    }
    let answered = lat.len();
    let p50 = pct(&mut lat, 0.5);
    let p99 = pct(&mut lat, 0.99);
    println!(
        "publish-to-warning latency over DDS: p50 {p50:.2} ms, p99 {p99:.2} ms ({answered} of 300 answered); target p99 <= 20 ms [{}]",
        verdict(p99 <= 20.0 && answered == 300)
    );
    drop((w, warnings, node));
    stop_tx.trigger();
    let _ = tokio::time::timeout(Duration::from_secs(20), daemon).await;
}
