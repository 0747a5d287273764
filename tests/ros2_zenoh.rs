//! The daemon on the rmw_zenoh wire format (issue 10 item 2): a peer that publishes
//! exactly as a ROS 2 Jazzy node on rmw_zenoh does (the key with the REP 2011 hash,
//! the 33-byte attachment, liveliness tokens) feeds `run` with the zenoh backend; the
//! peer subscribes to the exact keys a C++ rmw_zenoh subscriber declares and gets the
//! warnings (the replay's events) and the diagnostics, each with its attachment; the
//! daemon's node and endpoints are in the ROS graph; a wrong type on the topic is
//! counted; `status` keeps working over the daemon's own Zenoh.
//!
//! Everything on 127.0.0.1 with explicit endpoints, multicast scouting off.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;
use spiralwatch::daemon::ros2::msgs::{self, DiagnosticArray, level};
use spiralwatch::daemon::ros2::rmw_zenoh::Attachment;
use spiralwatch::io::payload::{Encoding, encode};
use spiralwatch::io::warning::decode_event_cdr;

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use common::{
    Proc, T0, assert_peak_within_32_mib, free_port, ready_daemon, status_command as status, vm_kib,
};

const DOMAIN: u16 = 5;
/// ROS 2 Jazzy's own hash of diagnostic_msgs/msg/DiagnosticArray: the key a C++
/// subscriber of /diagnostics declares.
const DIAGNOSTIC_ARRAY_HASH: &str =
    "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e";
const STRING_HASH: &str = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";

fn write_config(dir: &Path, ros_port: u16) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let model = root.join("config/models/tg9.toml");
    let text = format!(
        r#"
log_level = "info,zenoh=warn"
status_period_s = 0.5
tick_period_s = 0.5
data_quality_interval_s = 0

[[machines]]
inline = {{ machine = "tg1", rotation = "h_to_v", model = "{model}", hot_spots = ["B8-journal", "sliprings"], oil_bearing = "B8", speed_class_rpm = 3000, probes = [{{ id = "B8X", bearing = "B8", angle_deg = 45 }}, {{ id = "B8Y", bearing = "B8", angle_deg = 135 }}], fit = {{ window_s = 3600, min_fit_s = 600, refit_interval_s = 60 }}, levels = {{ on_delay_s = 120, off_delay_s = 600 }} }}

[ros2]
enabled = true
backend = "zenoh"
domain = {DOMAIN}
zenoh_connect = []
zenoh_listen = ["tcp/127.0.0.1:{ros_port}"]
"#,
        model = model.display()
    );
    let p = dir.join("spiralwatch.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// A temporary directory with [`write_config`] for a free ROS 2 port in it: the
/// directory, the config, a free port for the daemon's own Zenoh, the ROS 2 port.
fn setup() -> (tempfile::TempDir, PathBuf, u16, u16) {
    let dir = tempfile::tempdir().unwrap();
    let ros_port = free_port();
    let port = free_port();
    let cfg = write_config(dir.path(), ros_port);
    (dir, cfg, port, ros_port)
}

/// `spiralwatch run` with `config`, its Zenoh listening on `port`, once it is ready.
fn start_daemon(config: &Path, port: u16) -> Proc {
    ready_daemon::<&str>(config, port, &[])
}

/// A session of the test's ROS 2 peer, connected to the daemon's rmw_zenoh listener.
async fn ros_peer(ros_port: u16) -> zenoh::Session {
    spiralwatch::daemon::zenoh::client_session(&[format!("tcp/127.0.0.1:{ros_port}")], &[])
        .await
        .unwrap()
}

/// The key of /spiral/vector1x as a Jazzy publisher declares it.
fn vector1x_key() -> String {
    format!(
        "{DOMAIN}/spiral/vector1x/spiral_msgs::msg::dds_::Vector1X_/{}",
        msgs::type_hash(msgs::VECTOR1X)
    )
}

/// A publisher of `peer` on /spiral/vector1x, once the daemon has subscribed to it
/// (deadline 20 s).
async fn vector1x_publisher(peer: &zenoh::Session) -> zenoh::pubsub::Publisher<'static> {
    let key = vector1x_key();
    let publisher = peer
        .declare_publisher(key.clone())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .await
        .unwrap();
    let until = Instant::now() + Duration::from_secs(20);
    while !publisher.matching_status().await.unwrap().matching() {
        assert!(
            Instant::now() < until,
            "the daemon never subscribed to {key}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    publisher
}

/// What the peer received on one key: payload and attachment.
type Got = Arc<Mutex<Vec<(Vec<u8>, Option<Vec<u8>>)>>>;

async fn collect(session: &zenoh::Session, key: &str) -> (zenoh::pubsub::Subscriber<()>, Got) {
    let got: Got = Arc::new(Mutex::new(Vec::new()));
    let g = got.clone();
    let sub = session
        .declare_subscriber(key)
        .callback(move |s| {
            g.lock().unwrap().push((
                s.payload().to_bytes().to_vec(),
                s.attachment().map(|a| a.to_bytes().to_vec()),
            ));
        })
        .await
        .unwrap();
    (sub, got)
}

#[tokio::test(flavor = "multi_thread")]
async fn an_rmw_zenoh_peer_feeds_the_daemon_and_gets_warnings_and_diagnostics() {
    let (_dir, cfg, port, ros_port) = setup();
    let samples = common::spiral("tg1", 3 * 3600, 20);
    let expected = common::monitor_events(&cfg, &samples);
    assert!(
        expected.iter().any(|e| e["level"] == "alarm"),
        "the spiral must raise an alarm"
    );
    let d = start_daemon(&cfg, port);

    let peer = ros_peer(ros_port).await;
    let zid = peer.zid().to_string();
    // The exact keys a C++ rmw_zenoh subscriber declares (no wildcard on the hash).
    let warn_key = format!(
        "{DOMAIN}/spiral/warnings/spiral_msgs::msg::dds_::SpiralWarning_/{}",
        msgs::type_hash(msgs::SPIRAL_WARNING)
    );
    let diag_key = format!(
        "{DOMAIN}/diagnostics/diagnostic_msgs::msg::dds_::DiagnosticArray_/{DIAGNOSTIC_ARRAY_HASH}"
    );
    let (_ws, warnings) = collect(&peer, &warn_key).await;
    let (_ds, diags) = collect(&peer, &diag_key).await;

    // The daemon's node and endpoints are in the ROS graph.
    let until = Instant::now() + Duration::from_secs(20);
    let tokens = loop {
        let replies = peer
            .liveliness()
            .get(format!("@ros2_lv/{DOMAIN}/**"))
            .timeout(Duration::from_secs(2))
            .await
            .unwrap();
        let mut t = Vec::new();
        while let Ok(r) = replies.recv_async().await {
            if let Ok(s) = r.result() {
                t.push(s.key_expr().as_str().to_string());
            }
        }
        if t.len() >= 5 || Instant::now() > until {
            break t;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    let has = |needle: &str| tokens.iter().any(|t| t.contains(needle));
    assert!(has("/NN/%/%/spiralwatch"), "{tokens:#?}");
    assert!(
        has(&format!(
            "/MS/%/%/spiralwatch/%spiral%vector1x/spiral_msgs::msg::dds_::Vector1X_/{}/",
            msgs::type_hash(msgs::VECTOR1X)
        )),
        "{tokens:#?}"
    );
    assert!(
        has(&format!(
            "/MP/%/%/spiralwatch/%diagnostics/diagnostic_msgs::msg::dds_::DiagnosticArray_/{DIAGNOSTIC_ARRAY_HASH}/"
        )),
        "{tokens:#?}"
    );
    assert!(has("/MP/%/%/spiralwatch/%spiral%warnings/"), "{tokens:#?}");
    // Our own node and publisher, as rmw_zenoh declares them.
    let node_token = peer
        .liveliness()
        .declare_token(format!(
            "@ros2_lv/{DOMAIN}/{zid}/0/0/NN/%/%/vibration_frontend"
        ))
        .await
        .unwrap();
    let pub_token = peer
        .liveliness()
        .declare_token(format!(
            "@ros2_lv/{DOMAIN}/{zid}/0/1/MP/%/%/vibration_frontend/%spiral%vector1x/spiral_msgs::msg::dds_::Vector1X_/{}/::,10:,:,:,,",
            msgs::type_hash(msgs::VECTOR1X)
        ))
        .await
        .unwrap();
    let publisher = vector1x_publisher(&peer).await;
    let gid = [9u8; 16];
    // A message of another type on the topic first: counted, nothing else happens.
    let mut wrong = vec![0, 1, 0, 0, 6, 0, 0, 0];
    wrong.extend_from_slice(b"hello\0");
    peer.put(
        format!("{DOMAIN}/spiral/vector1x/std_msgs::msg::dds_::String_/{STRING_HASH}"),
        wrong,
    )
    .attachment(
        Attachment {
            sequence_number: 1,
            source_timestamp_ns: T0,
            gid: [8; 16],
        }
        .encode()
        .to_vec(),
    )
    .await
    .unwrap();
    for (i, s) in samples.iter().enumerate() {
        let att = Attachment {
            sequence_number: i as i64 + 1,
            source_timestamp_ns: s.stamp_ns(),
            gid,
        };
        publisher
            .put(encode(s, Encoding::Cdr))
            .attachment(att.encode().to_vec())
            .await
            .unwrap();
    }

    // Every sample taken, the events those of the replay, in order.
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        let st = status(port);
        if st["daemon"]["samples_in"].as_u64() == Some(samples.len() as u64)
            && warnings.lock().unwrap().len() > expected.len()
        {
            break;
        }
        assert!(
            Instant::now() < until,
            "status {st}, {} warnings",
            warnings.lock().unwrap().len()
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let got = warnings.lock().unwrap().clone();
    let mut events: Vec<Value> = got
        .iter()
        .map(|(p, _)| serde_json::to_value(decode_event_cdr(p).unwrap()).unwrap())
        .collect();
    // The message of another type came first: a data_quality event naming it.
    let first = events.remove(0);
    assert_eq!(
        (first["kind"].as_str(), first["reason"].as_str()),
        (Some("data_quality"), Some("malformed")),
        "{first}"
    );
    assert!(
        first["message"]
            .as_str()
            .unwrap()
            .contains("std_msgs::msg::dds_::String_")
    );
    assert_eq!(
        events, expected,
        "warnings over rmw_zenoh differ from replay"
    );
    let mut last_seq = 0;
    for (_, a) in &got {
        let a = a.as_ref().expect("every warning carries an attachment");
        assert_eq!(a.len(), 33);
        let a = Attachment::decode(a).unwrap();
        assert_eq!(
            a.sequence_number,
            last_seq + 1,
            "sequence numbers count from 1"
        );
        last_seq = a.sequence_number;
        assert!(a.source_timestamp_ns > T0);
    }
    // Diagnostics: at 1 Hz and on level changes, the machine at the replay's last level.
    let last_level = expected.last().unwrap()["level"]
        .as_str()
        .unwrap()
        .to_string();
    let until = Instant::now() + Duration::from_secs(10);
    let diag = loop {
        let d = diags.lock().unwrap().last().cloned();
        if let Some((p, a)) = d {
            assert_eq!(a.map(|a| a.len()), Some(33));
            let arr = DiagnosticArray::decode(&p).unwrap();
            if arr.status.first().map(|s| s.level) == Some(level::ERROR) || Instant::now() > until {
                break arr;
            }
        }
        assert!(Instant::now() < until, "no diagnostics");
        tokio::time::sleep(Duration::from_millis(100)).await;
    };
    assert_eq!(last_level, "alarm");
    let m = &diag.status[0];
    assert_eq!(
        (m.hardware_id.as_str(), m.level),
        ("tg1", level::ERROR),
        "{m:?}"
    );
    assert_eq!(m.value("level"), Some("alarm"));
    assert!(
        diag.status
            .iter()
            .any(|s| s.name == "spiralwatch: tg1/B8-journal"),
        "{diag:?}"
    );
    // The wrong type was counted as a rejected payload.
    let st = status(port);
    assert_eq!(st["daemon"]["payloads_rejected"].as_u64(), Some(1), "{st}");
    assert!(d.log().contains("wrong type"), "{}", d.log());
    drop((node_token, pub_token));
    assert_eq!(d.stop(), Some(0));
}

/// One Vector1X of tg1 at `t_s`, as CDR; its probe id `probe_bytes` long (0: `B8X`).
fn vector_cdr(t_s: i64, probe_bytes: usize) -> Vec<u8> {
    use spiralwatch::sample::{Sample, Vector1X};
    let probe = if probe_bytes == 0 {
        "B8X".to_string()
    } else {
        "P".repeat(probe_bytes)
    };
    encode(
        &Sample::Vector(Vector1X {
            stamp_ns: T0 + t_s * 1_000_000_000,
            machine: "tg1".into(),
            probe,
            speed_rpm: 3000.0,
            amplitude_um_pp: 40.0,
            phase_lag_deg: 120.0,
        }),
        Encoding::Cdr,
    )
}

/// A 64 MB and a 256 MB Vector1X from one rmw_zenoh publisher (issue 24: the rmw_zenoh
/// backend probed like DDS): zenoh drops each while reassembling it (the daemon's
/// message size limit, 1 MiB + 64 KiB), so the daemon's peak resident memory stays far
/// below one such sample; the two numbers the publisher skipped are counted in
/// `inputs_lost` and logged; the same publisher's good samples after them are taken.
#[tokio::test(flavor = "multi_thread")]
async fn oversized_rmw_zenoh_samples_are_dropped_in_bounded_memory_and_counted() {
    let (_dir, cfg, port, ros_port) = setup();
    let d = start_daemon(&cfg, port);
    let pid = d.child.id();
    let peer = ros_peer(ros_port).await;
    let publisher = vector1x_publisher(&peer).await;
    let gid = [4u8; 16];
    let mut sn = 0i64;
    let mut put = |payload: Vec<u8>| {
        sn += 1;
        let att = Attachment {
            sequence_number: sn,
            source_timestamp_ns: T0,
            gid,
        };
        publisher.put(payload).attachment(att.encode().to_vec())
    };
    put(vector_cdr(0, 0)).await.unwrap();
    let wait = |what: &str, n: u64, pred: &dyn Fn(&Value) -> bool| {
        let until = Instant::now() + Duration::from_secs(120);
        loop {
            let st = status(port);
            if pred(&st) {
                return st;
            }
            assert!(Instant::now() < until, "never {what} ({n}): {st}");
            std::thread::sleep(Duration::from_millis(100));
        }
    };
    wait("the first sample", 1, &|st| {
        st["daemon"]["samples_in"].as_u64() == Some(1)
    });
    let base = vm_kib(pid, "VmHWM");
    let t = Instant::now();
    for mb in [64usize, 256] {
        put(vector_cdr(1, mb << 20)).await.unwrap();
    }
    for k in 1..=20 {
        put(vector_cdr(20 * k, 0)).await.unwrap();
    }
    let st = wait("21 samples", 21, &|st| {
        st["daemon"]["samples_in"].as_u64() >= Some(21)
    });
    eprintln!("21 samples after {:?}: {}", t.elapsed(), st["daemon"]);
    assert_peak_within_32_mib(pid, base);
    assert_eq!(st["counters"]["accepted"].as_u64(), Some(21), "{st}");
    assert_eq!(st["daemon"]["inputs_lost"].as_u64(), Some(2), "{st}");
    let log = d.log();
    assert!(log.contains("rmw_zenoh samples lost"), "{log}");
    assert!(!log.contains("panicked"), "{log}");
    drop(publisher);
    peer.close().await.unwrap();
    assert_eq!(d.stop(), Some(0));
}
