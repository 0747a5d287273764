//! Hardening II (issue 24 item 2): `spiralwatch router` had no message-size limit: one
//! 512 MB put took it to 567 MB resident, retained, and its unit's MemoryMax=512M would
//! have killed it. Now the router applies the daemon's limits (a message over
//! `--max-payload-bytes` plus 64 KiB is dropped by zenoh while it is reassembled, the
//! link stays up). The router runs on 127.0.0.1 with an ephemeral port; the test's
//! sessions are peers with multicast scouting off.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

/// A zenoh client of the router at `ep` (clients are what the router routes between;
/// two peers would expect to reach each other directly).
async fn client(ep: &str) -> zenoh::Session {
    let settings = spiralwatch::config::ZenohSettings {
        enabled: true,
        mode: Some(spiralwatch::config::ZenohMode::Client),
        listen: Vec::new(),
        connect: vec![ep.to_string()],
        multicast_scouting: Some(false),
        gossip_scouting: Some(false),
        config_file: None,
        key_prefix: "spiral".into(),
        max_sessions: 4,
    };
    let cfg = spiralwatch::daemon::zenoh::zenoh_config(&settings).unwrap();
    zenoh::open(cfg).await.unwrap()
}

/// A 128 MiB put through the router (the limit is 1 MiB + 64 KiB) does not reach the
/// subscriber and does not make the router hold it (its peak resident set stays far
/// below the put); a small put after it on the same link goes through.
#[tokio::test(flavor = "multi_thread")]
async fn an_oversized_put_is_dropped_by_the_router_in_bounded_memory() {
    let mut router = Command::new(env!("CARGO_BIN_EXE_spiralwatch"))
        .args(["router", "--listen", "tcp/127.0.0.1:0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(router.stdout.take().unwrap()).lines();
    let mut ep = None;
    let mut limits = None;
    for line in lines.by_ref() {
        let line = line.unwrap();
        if let Some(e) = line.strip_prefix("router listening on ") {
            ep.get_or_insert(e.to_string());
        }
        if line.starts_with("router limits: ") {
            limits = Some(line.clone());
        }
        if line.ends_with(" ready") {
            break;
        }
    }
    let ep = ep.expect("the router says where it listens");
    let limits = limits.expect("the router states its limits");
    assert!(
        limits.contains(&format!("messages over {} bytes", (1 << 20) + 64 * 1024)),
        "{limits}"
    );
    std::thread::spawn(move || for _ in lines {});

    let sub = client(&ep).await;
    let got = Arc::new(AtomicU64::new(0));
    let largest = Arc::new(AtomicU64::new(0));
    let (g, l) = (got.clone(), largest.clone());
    let _s = sub
        .declare_subscriber("spiral/test/**")
        .callback(move |s| {
            g.fetch_add(1, Ordering::SeqCst);
            l.fetch_max(s.payload().len() as u64, Ordering::SeqCst);
        })
        .await
        .unwrap();
    let publ = client(&ep).await;
    // Routes are up once a small put arrives.
    let until = Instant::now() + Duration::from_secs(30);
    while got.load(Ordering::SeqCst) == 0 {
        assert!(Instant::now() < until, "no route through the router");
        publ.put("spiral/test/small", vec![1u8; 100]).await.unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let before = common::vm_kib(router.id(), "VmHWM");
    let big = vec![7u8; 128 << 20];
    publ.put("spiral/test/big", big)
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .await
        .unwrap();
    // A small put on the same link after it: when it has arrived, the big one has been
    // through the router (or dropped there).
    let n = got.load(Ordering::SeqCst);
    let until = Instant::now() + Duration::from_secs(60);
    while got.load(Ordering::SeqCst) == n {
        assert!(Instant::now() < until, "the link died after the big put");
        publ.put("spiral/test/after", vec![2u8; 100])
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert!(
        largest.load(Ordering::SeqCst) <= 100,
        "the big put reached the subscriber"
    );
    let peak = common::vm_kib(router.id(), "VmHWM");
    println!("router peak resident: {before} KiB before the put, {peak} KiB after");
    assert!(
        peak < before + 32 * 1024,
        "the router held the put: {before} -> {peak} KiB"
    );
    let _ = router.kill();
    let _ = router.wait();
}

/// Router options out of their bounds and endpoints that cannot work are refused with
/// one sentence (exit 2) before anything opens.
#[test]
fn router_options_are_checked() {
    for (args, needle) in [
        (
            vec!["--listen", "tcp/127.0.0.1:0", "--max-payload-bytes", "1"],
            "--max-payload-bytes must be within",
        ),
        (
            vec!["--listen", "tcp/127.0.0.1:0", "--max-sessions", "0"],
            "--max-sessions must be within",
        ),
        (vec!["--listen", "tcp/not-an-address"], "without a port"),
        (vec!["--listen", "xyz/127.0.0.1:1"], "protocol \"xyz\""),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_spiralwatch"))
            .arg("router")
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
    }
}
