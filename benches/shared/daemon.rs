//! What the daemon benches (daemon, fleet, ros2) share: the synthetic 1X stream, the
//! in-process daemon and its config, its publishers and the one-answer Zenoh get of its
//! JSON.

use std::sync::Arc;
use std::time::{Duration, Instant};

use spiralwatch::daemon::error::DaemonError;
use spiralwatch::daemon::state::StateStore;
use spiralwatch::daemon::transport::Transport;
use spiralwatch::daemon::{DaemonConfig, ServeOptions, Shutdown, serve};
use spiralwatch::sample::Vector1X;
use zenoh::qos::CongestionControl;

/// The first stamp of the synthetic streams, ns.
pub const T0: i64 = 1_765_584_000_000_000_000;

/// Second `t` of probe `probe` of `machine`: a slowly turning 1X vector at 3000 rpm.
pub fn turning(machine: &str, probe: &str, t: i64) -> Vector1X {
    let ts = t as f64;
    Vector1X {
        stamp_ns: T0 + t * 1_000_000_000,
        machine: machine.into(),
        probe: probe.into(),
        speed_rpm: 3000.0,
        amplitude_um_pp: 40.0 + 5.0 * (ts / 3600.0).sin(),
        phase_lag_deg: 120.0 + ts / 60.0,
    }
}

/// A daemon config text (paths relative to `config/`): the tg9 machine file, Zenoh
/// in peer mode without scouting, status every 10 s, no data-quality notices; `top`
/// adds top-level keys (lines), `sections` tables after the others.
pub fn tg9_config_text(top: &str, sections: &str) -> String {
    format!(
        r#"
log_level = "warn"
{top}data_quality_interval_s = 0
status_period_s = 10
[[machines]]
file = "machines/tg9.toml"
[zenoh]
mode = "peer"
multicast_scouting = false
gossip_scouting = false
{sections}"#
    )
}

/// `cfg` served in this process until `stop` (no signals, no reload file), with
/// `extra_transports` beside its Zenoh and `state_store` (None: the state directory's
/// own, with the journal).
pub fn spawn_daemon(
    cfg: DaemonConfig,
    stop: &Shutdown,
    extra_transports: Vec<Box<dyn Transport>>,
    state_store: Option<Arc<dyn StateStore>>,
) -> tokio::task::JoinHandle<Result<(), DaemonError>> {
    tokio::spawn(serve(
        cfg,
        ServeOptions {
            reload_from: None,
            signals: false,
            stop: Some(stop.clone()),
            extra_transports,
            state_store,
        },
    ))
}

/// A publisher of JSON payloads on `key` that blocks rather than drops.
pub async fn json_publisher(s: &zenoh::Session, key: String) -> zenoh::pubsub::Publisher<'static> {
    s.declare_publisher(key)
        .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
        .congestion_control(CongestionControl::Block)
        .await
        .unwrap()
}

/// One JSON publisher per probe on `spiral/<machine>/vector1x/<probe>`.
pub async fn publishers(
    s: &zenoh::Session,
    machine: &str,
    probes: &[&str],
) -> Vec<zenoh::pubsub::Publisher<'static>> {
    let mut v = Vec::new();
    for p in probes {
        v.push(json_publisher(s, format!("spiral/{machine}/vector1x/{p}")).await);
    }
    v
}

/// Waits until `p` has a matching subscriber; panics with `what` after `until`.
pub async fn wait_matching(p: &zenoh::pubsub::Publisher<'_>, until: Instant, what: &str) {
    while !p.matching_status().await.unwrap().matching() {
        assert!(Instant::now() < until, "{what}");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// The first answer to a get of `key` (within 5 s), as JSON; None when nothing answers
/// or the answer is not JSON.
pub async fn get_json(s: &zenoh::Session, key: String) -> Option<serde_json::Value> {
    let r = s.get(key).timeout(Duration::from_secs(5)).await.ok()?;
    let reply = r.recv_async().await.ok()?;
    serde_json::from_slice(&reply.result().ok()?.payload().to_bytes()).ok()
}
