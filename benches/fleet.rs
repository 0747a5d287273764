//! A site behind one Zenoh router on loopback (issue 14), in one process:
//!
//! 1. 8 daemons (zenoh clients of the router) with 8 disjoint partitions of a
//!    64-machine site, fed by one publisher: each daemon's received sample count
//!    (`samples_in`, `payloads_in` of its `spiral/@daemons/<id>` answer) must equal its
//!    partition's (no cross traffic); the total ingest rate;
//! 2. the same stream into one daemon taking all 64 machines through the same router
//!    (the baseline the partitioned total is compared with, same run);
//! 3. publish-to-event latency p50/p99 through the router vs peer-to-peer (a sample of
//!    an unconfigured probe, answered with a data_quality event, one at a time), and
//!    the router's added p99;
//! 4. takeover time of a hot-standby pair (`role = "active-standby"`, two
//!    `spiralwatch run` processes, clients of the router): the leader is SIGKILLed
//!    (the router sees its link close) or SIGSTOPped (a network cut as the router sees
//!    it: the link's lease expires), and the time from the signal to the survivor's
//!    `spiral/@daemons/<id>` answer saying `"role": "leader"` is measured, p50 and max
//!    per case, for the default `takeover_s` and 1 s. `SPIRALWATCH_BENCH_KILLS` and
//!    `SPIRALWATCH_BENCH_STOPS` set the rounds per case (default 5 and 3).
//!
//! Run: `cargo bench --profile dev --bench fleet`. `SPIRALWATCH_BENCH_TICKS` sets the
//! ticks per probe (default 2000: 64 machines x 2 probes x 2000 = 256000 samples),
//! `SPIRALWATCH_BENCH_PINGS` the latency samples (default 300). Everything shares this
//! machine's cores: the ratio says what partitioning costs or gains here, not on a site
//! with one host per daemon.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use spiralwatch::config::{ZenohMode, ZenohSettings};
use spiralwatch::daemon::zenoh::{client_session, zenoh_config};
use spiralwatch::daemon::{DaemonConfig, Overrides};
use spiralwatch::io::payload::{Encoding, encode};
use spiralwatch::sample::Sample;

/// The process harness of the tests (spawn, log, signals, zenoh gets).
#[allow(dead_code)] // the bench uses part of it
#[path = "../tests/common/mod.rs"]
mod common;

use common::Proc;

/// The measuring helpers shared by the benches (percentiles, the daemon harness).
mod shared;
use shared::daemon::{get_json, json_publisher, spawn_daemon, turning, wait_matching};
use shared::pct;

const MACHINES: usize = 64;
const DAEMONS: usize = 8;
const PROBES: [&str; 2] = ["B8X", "B8Y"];

fn machine(k: usize) -> String {
    format!("m{k:02}")
}

/// Tick `t` of probe `p` of machine `m`: a slowly turning 1X vector.
fn sample(m: &str, t: i64, p: &str) -> Sample {
    Sample::Vector(turning(m, p, t))
}

/// A daemon config for `machines` (model-free, two probes each), with a partition of
/// exactly those machines when `partition`.
fn config(
    id: &str,
    machines: &[String],
    partition: bool,
    mode: &str,
    ov: &Overrides,
) -> DaemonConfig {
    let mut text = format!(
        "log_level = \"warn\"\ndaemon_id = \"{id}\"\naccept_unconfigured = false\ndata_quality_interval_s = 0\nstatus_period_s = 10\nsnapshot_period_s = 10\n"
    );
    if partition {
        let list: Vec<String> = machines.iter().map(|m| format!("\"{m}\"")).collect();
        text.push_str(&format!("partition = [{}]\n", list.join(", ")));
    }
    text.push_str(&format!(
        "[zenoh]\nmode = \"{mode}\"\nmulticast_scouting = false\ngossip_scouting = false\n"
    ));
    for m in machines {
        text.push_str(&format!(
            "[[machines]]\ninline = {{ machine = \"{m}\", rotation = \"h_to_v\", speed_class_rpm = 3000, probes = [{{ id = \"B8X\", bearing = \"B8\", angle_deg = 45 }}, {{ id = \"B8Y\", bearing = \"B8\", angle_deg = 135 }}] }}\n"
        ));
    }
    DaemonConfig::parse(&text, "bench config", Path::new("."), ov).unwrap()
}

/// In-process daemons and their stop signal.
struct Daemons {
    stop: spiralwatch::daemon::Shutdown,
    tasks: Vec<tokio::task::JoinHandle<Result<(), spiralwatch::daemon::error::DaemonError>>>,
}

impl Daemons {
    fn start(cfgs: Vec<DaemonConfig>) -> Daemons {
        let stop = spiralwatch::daemon::Shutdown::new();
        let tasks = cfgs
            .into_iter()
            .map(|cfg| spawn_daemon(cfg, &stop, Vec::new(), None))
            .collect();
        Daemons { stop, tasks }
    }

    async fn stop(self) {
        self.stop.trigger();
        for t in self.tasks {
            t.await.unwrap().unwrap();
        }
    }
}

/// The counters of daemon `id` from its `spiral/@daemons/<id>` answer.
async fn counters(s: &zenoh::Session, id: &str) -> Option<serde_json::Value> {
    let v = get_json(s, format!("spiral/@daemons/{id}")).await?;
    Some(v["counters"].clone())
}

async fn publishers(
    s: &zenoh::Session,
    machines: &[String],
) -> Vec<Vec<zenoh::pubsub::Publisher<'static>>> {
    let mut all = Vec::new();
    for m in machines {
        all.push(shared::daemon::publishers(s, m, &PROBES).await);
    }
    all
}

/// Waits (at most 60 s in all) until every publisher of `pubs` has a subscriber.
async fn all_matching(pubs: &[Vec<zenoh::pubsub::Publisher<'_>>]) {
    let until = Instant::now() + Duration::from_secs(60);
    for p in pubs.iter().flatten() {
        wait_matching(p, until, "a publisher found no subscriber").await;
    }
}

/// Publishes `ticks` ticks of every probe of every machine, tick after tick, and
/// waits until each daemon of `owned` (id, machines) has taken its share. Returns
/// the ingest rate over all daemons, samples/s, and each daemon's (samples_in,
/// payloads_in, expected).
async fn feed(
    s: &zenoh::Session,
    machines: &[String],
    owned: &[(String, Vec<String>)],
    ticks: i64,
) -> (f64, Vec<(String, u64, u64, u64)>) {
    let pubs = publishers(s, machines).await;
    all_matching(&pubs).await;
    let mut bodies = Vec::new();
    for t in 0..ticks {
        for (k, m) in machines.iter().enumerate() {
            for (p, probe) in PROBES.iter().enumerate() {
                bodies.push((k, p, encode(&sample(m, t, probe), Encoding::Json)));
            }
        }
    }
    let t0 = Instant::now();
    for (k, p, b) in bodies {
        pubs[k][p].put(b).await.unwrap();
    }
    let mut out = Vec::new();
    for (id, ms) in owned {
        let want = ms.len() as u64 * PROBES.len() as u64 * ticks as u64;
        let c = loop {
            if let Some(c) = counters(s, id).await
                && c["samples_in"].as_u64().unwrap_or(0) >= want
            {
                break c;
            }
            assert!(t0.elapsed() < Duration::from_secs(600), "{id} stalled");
            tokio::time::sleep(Duration::from_millis(5)).await;
        };
        out.push((
            id.clone(),
            c["samples_in"].as_u64().unwrap(),
            c["payloads_in"].as_u64().unwrap(),
            want,
        ));
    }
    let total: u64 = out.iter().map(|o| o.3).sum();
    (total as f64 / t0.elapsed().as_secs_f64(), out)
}

/// Publish-to-event latencies, ms: one sample of an unconfigured probe of `m00` at a
/// time, answered by the daemon with a data_quality event on `spiral/m00/warning`.
async fn pings(s: &zenoh::Session, n: usize) -> Vec<f64> {
    let (tx, rx) = flume::unbounded::<i64>();
    let _sub = s
        .declare_subscriber("spiral/m00/warning")
        .callback(move |zs| {
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(&zs.payload().to_bytes())
                && let Some(st) = v["stamp_ns"].as_i64()
            {
                let _ = tx.send(st);
            }
        })
        .await
        .unwrap();
    let p = json_publisher(s, "spiral/m00/vector1x/PING".into()).await;
    let until = Instant::now() + Duration::from_secs(60);
    wait_matching(&p, until, "the ping publisher found no subscriber").await;
    let mut lat = Vec::new();
    // Until a first answer arrives the route back to our subscriber may not be in
    // place: warm up with short waits (bounded), then time every ping.
    let mut j: i64 = 0;
    let mut answered = 0usize;
    let warmup_until = Instant::now() + Duration::from_secs(30);
    while lat.len() < n {
        let s = sample("m00", 100_000 + j, "PING");
        j += 1;
        let t = Instant::now();
        p.put(encode(&s, Encoding::Json)).await.unwrap();
        let limit = if answered == 0 {
            Duration::from_millis(200)
        } else {
            Duration::from_secs(10)
        };
        let got = loop {
            match tokio::time::timeout(limit, rx.recv_async()).await {
                Ok(Ok(st)) if st == s.stamp_ns() => break true,
                Ok(Ok(_)) => continue,
                _ => break false,
            }
        };
        if !got {
            assert!(
                answered == 0 && Instant::now() < warmup_until,
                "no event for ping {j}"
            );
            continue;
        }
        answered += 1;
        if answered > 20 {
            lat.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    lat
}

/// The `spiral/@daemons/<id>` answer of daemon `id` (None: it does not answer).
async fn info(s: &zenoh::Session, id: &str) -> Option<serde_json::Value> {
    let key = format!("spiral/@daemons/{id}");
    common::get_replies(s, &key, Duration::from_secs(2))
        .await
        .iter()
        .find_map(common::json_of)
}

/// Polls member `id` until it reports `role` under `leader` (deadline 60 s); the
/// moment it first did.
async fn wait_role(
    s: &zenoh::Session,
    members: &BTreeMap<&str, Proc>,
    id: &str,
    role: &str,
    leader: &str,
) -> Instant {
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(v) = info(s, id).await
            && role_is(&v, role, leader)
        {
            return Instant::now();
        }
        assert!(
            Instant::now() < until,
            "{id}: gave up waiting for {role} under {leader}:\n{}",
            members[id].log()
        );
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
}

fn role_is(v: &serde_json::Value, role: &str, leader: &str) -> bool {
    v["leadership"]["role"] == role && v["leadership"]["leader"] == leader
}

/// Takeover times of one standby pair, ms: `kills` rounds of SIGKILL of the leader
/// (restarted as the new standby) then `stops` rounds of SIGSTOP (SIGCONT once the
/// survivor leads; the old leader then steps down to standby).
async fn takeovers(
    s: &zenoh::Session,
    ep: &str,
    takeover_s: Option<f64>,
    kills: usize,
    stops: usize,
) -> (Vec<f64>, Vec<f64>) {
    let dir = tempfile::tempdir().unwrap();
    let cfg_of = |id: &str| {
        let path = dir.path().join(format!("{id}.toml"));
        let t = takeover_s.map_or(String::new(), |t| format!("takeover_s = {t}\n"));
        std::fs::write(
            &path,
            format!(
                "log_level = \"info,zenoh=warn\"\ndaemon_id = \"{id}\"\nrole = \"active-standby\"\n{t}accept_unconfigured = false\ndata_quality_interval_s = 0\nstatus_period_s = 1\nsnapshot_period_s = 10\n[zenoh]\nmode = \"client\"\nmulticast_scouting = false\ngossip_scouting = false\n[[machines]]\ninline = {{ machine = \"tg1\", rotation = \"h_to_v\", speed_class_rpm = 3000, probes = [{{ id = \"B8X\", bearing = \"B8\", angle_deg = 45 }}, {{ id = \"B8Y\", bearing = \"B8\", angle_deg = 135 }}] }}\n"
            ),
        )
        .unwrap();
        path
    };
    let (cfg_a, cfg_b) = (cfg_of("a"), cfg_of("b"));
    let cfg = |id: &str| if id == "a" { &cfg_a } else { &cfg_b };
    let state = |id: &str| dir.path().join(format!("state-{id}"));
    let mut members = BTreeMap::new();
    members.insert("a", common::client_daemon(cfg("a"), &state("a"), ep));
    wait_role(s, &members, "a", "leader", "a").await;
    members.insert("b", common::client_daemon(cfg("b"), &state("b"), ep));
    wait_role(s, &members, "b", "standby", "a").await;
    let (mut leader, mut standby) = ("a", "b");
    let (mut killed, mut stopped) = (Vec::new(), Vec::new());
    for round in 0..kills + stops {
        let kill = round < kills;
        let sig = if kill { libc::SIGKILL } else { libc::SIGSTOP };
        let t0 = Instant::now();
        // kill(2) directly rather than kill(1): no process start inside the timing.
        // SAFETY: our own child's pid, not reaped yet.
        let r = unsafe { libc::kill(members[leader].child.id() as libc::pid_t, sig) };
        assert_eq!(r, 0, "kill({sig}) failed");
        let t1 = wait_role(s, &members, standby, "leader", standby).await;
        let ms = (t1 - t0).as_secs_f64() * 1e3;
        if kill {
            killed.push(ms);
            drop(members.remove(leader));
            members.insert(
                leader,
                common::client_daemon(cfg(leader), &state(leader), ep),
            );
        } else {
            stopped.push(ms);
            members[leader].signal("CONT");
        }
        // The old leader, restarted or resumed, is standby under the survivor.
        wait_role(s, &members, leader, "standby", standby).await;
        std::mem::swap(&mut leader, &mut standby);
    }
    for (_, m) in std::mem::take(&mut members) {
        assert_eq!(m.stop(), Some(0));
    }
    (killed, stopped)
}

/// `name` from the environment, parsed, else `default`.
fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

#[tokio::main(flavor = "multi_thread")]
async fn main() {
    let ticks: i64 = env_or("SPIRALWATCH_BENCH_TICKS", 2000);
    let n_pings: usize = env_or("SPIRALWATCH_BENCH_PINGS", 300);
    let machines: Vec<String> = (0..MACHINES).map(machine).collect();
    let total = MACHINES as u64 * PROBES.len() as u64 * ticks as u64;
    println!(
        "fleet benchmark: {MACHINES} machines x {} probes x {ticks} ticks = {total} samples, one publisher, one router, loopback TCP, one process on {} cores",
        PROBES.len(),
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    let router_ep = format!("tcp/127.0.0.1:{}", common::free_port());
    let router = zenoh::open(
        zenoh_config(&ZenohSettings {
            enabled: true,
            mode: Some(ZenohMode::Router),
            listen: vec![router_ep.clone()],
            connect: Vec::new(),
            multicast_scouting: Some(false),
            gossip_scouting: Some(false),
            config_file: None,
            key_prefix: "spiral".into(),
            max_sessions: 1000,
        })
        .unwrap(),
    )
    .await
    .unwrap();
    let via_router = Overrides {
        connect: vec![router_ep.clone()],
        ..Default::default()
    };
    let client = client_session(std::slice::from_ref(&router_ep), &[])
        .await
        .unwrap();

    // 1. Eight partitioned daemons.
    let per = MACHINES / DAEMONS;
    let owned: Vec<(String, Vec<String>)> = (0..DAEMONS)
        .map(|d| (format!("d{d}"), machines[d * per..(d + 1) * per].to_vec()))
        .collect();
    let daemons = Daemons::start(
        owned
            .iter()
            .map(|(id, ms)| config(id, ms, true, "client", &via_router))
            .collect(),
    );
    let (rate8, counts) = feed(&client, &machines, &owned, ticks).await;
    let mut exact = true;
    for (id, samples_in, payloads_in, want) in &counts {
        let ok = samples_in == want && payloads_in == want;
        exact &= ok;
        println!(
            "  {id}: received {samples_in} samples in {payloads_in} payloads, its partition's {want} [{}]",
            if ok { "equal" } else { "DIFFERENT" }
        );
    }
    daemons.stop().await;
    println!(
        "8 partitioned daemons: total ingest {rate8:.0} samples/s; every daemon got exactly its partition: {}",
        if exact { "yes" } else { "NO" }
    );

    // 2. One daemon taking all 64 machines, same stream, same router.
    let one = vec![("all".to_string(), machines.clone())];
    let daemons = Daemons::start(vec![config("all", &machines, false, "client", &via_router)]);
    let (rate1, counts) = feed(&client, &machines, &one, ticks).await;
    daemons.stop().await;
    println!(
        "1 daemon, all 64 machines: ingest {rate1:.0} samples/s (received {} of {}); partitioned / single = {:.2}",
        counts[0].1,
        counts[0].3,
        rate8 / rate1
    );

    // 3. Latency through the router vs peer to peer.
    let m00 = vec![machine(0)];
    let daemons = Daemons::start(vec![config("lat-r", &m00, true, "client", &via_router)]);
    let mut routed = pings(&client, n_pings).await;
    daemons.stop().await;
    let p2p_ep = format!("tcp/127.0.0.1:{}", common::free_port());
    let direct = Overrides {
        listen: vec![p2p_ep.clone()],
        ..Default::default()
    };
    let daemons = Daemons::start(vec![config("lat-p", &m00, true, "peer", &direct)]);
    let peer = client_session(std::slice::from_ref(&p2p_ep), &[])
        .await
        .unwrap();
    let mut p2p = pings(&peer, n_pings).await;
    daemons.stop().await;
    let (r50, r99) = (pct(&mut routed, 0.5), pct(&mut routed, 0.99));
    let (d50, d99) = (pct(&mut p2p, 0.5), pct(&mut p2p, 0.99));
    println!(
        "publish-to-event latency over {n_pings} pings: via router p50 {r50:.3} ms p99 {r99:.3} ms; peer-to-peer p50 {d50:.3} ms p99 {d99:.3} ms; router adds {:.3} ms at p50, {:.3} ms at p99",
        r50 - d50,
        r99 - d99
    );
    let _ = peer.close().await;

    // 4. Takeover of a standby pair, default takeover_s and 1 s.
    let kills: usize = env_or("SPIRALWATCH_BENCH_KILLS", 5);
    let stops: usize = env_or("SPIRALWATCH_BENCH_STOPS", 3);
    for t in [None, Some(1.0)] {
        let limit = t.unwrap_or(spiralwatch::config::fleet::DEFAULT_TAKEOVER_S);
        let (mut k, mut st) = takeovers(&client, &router_ep, t, kills, stops).await;
        for (what, v) in [("SIGKILL", &mut k), ("SIGSTOP", &mut st)] {
            if v.is_empty() {
                continue;
            }
            let n = v.len();
            let (p50, max) = (pct(v, 0.5), pct(v, 1.0));
            println!(
                "takeover_s = {limit} s{}: leader {what} x{n}: signal to the survivor's answer as leader p50 {p50:.0} ms, max {max:.0} ms [{}]",
                if t.is_none() { " (default)" } else { "" },
                if max <= limit * 1e3 {
                    "within takeover_s"
                } else {
                    "EXCEEDS takeover_s"
                }
            );
        }
    }
    let _ = client.close().await;
    let _ = router.close().await;
}
