//! A fleet behind a real Zenoh router on loopback (issue 14): `spiralwatch router`
//! listening on `tcp/127.0.0.1:0` (it prints the port it bound), daemons as Zenoh
//! clients of it, multicast scouting off, one test session publishing.
//!
//! - Partitions: three daemons with disjoint partitions (per-machine declarations, an
//!   explicit partition, a partition that limits what is learnt) each receive exactly
//!   their own machines' samples, counted, and their events per machine equal the
//!   Monitor's over the same samples; a reload re-declares the subscriptions.
//! - Hot standby: a pair survives SIGKILL of its leader in the middle of a spiral, three
//!   takeovers in a row, and the warnings published equal the `replay` run of the same
//!   trace (ignoring `event_id` and `published_by`), none lost, none twice.
//!
//! Every wait is on a condition with a deadline, never a fixed time.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;
use spiralwatch::daemon::{DaemonConfig, Overrides};
use spiralwatch::io::key::MachineKey;
use spiralwatch::io::payload::{Encoding, encode};
use spiralwatch::monitor::Monitor;
use spiralwatch::sample::{Sample, Vector1X};
use zenoh::qos::CongestionControl;

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use common::{Proc, get_replies, json_of, live, replay_command_events, wait_for, wait_liveliness};

const T0: i64 = 1_765_584_000_000_000_000;

/// `spiralwatch router --listen tcp/127.0.0.1:0` and the endpoint it bound.
fn start_router() -> (Proc, String) {
    let mut cmd = Command::new(common::BIN);
    cmd.args(["router", "--listen", "tcp/127.0.0.1:0"]);
    let p = Proc::spawn(cmd, true);
    p.wait_log("ready", Duration::from_secs(30));
    let ep = p
        .logged_after("router listening on ")
        .unwrap_or_else(|| panic!("the router printed no endpoint:\n{}", p.log()));
    assert!(ep.starts_with("tcp/127.0.0.1:"), "{ep}");
    (p, ep)
}

/// A daemon as a zenoh client of the router at `ep`.
fn start_daemon(config: &Path, state: &Path, ep: &str) -> Proc {
    let p = common::client_daemon(config, state, ep);
    p.wait_log("spiralwatch daemon ready", Duration::from_secs(60));
    p
}

/// An inline machine with two probes at B8 (with the tg9 model when `model`).
fn machine(id: &str, model: bool) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let m = if model {
        format!(
            "model = \"{}\", hot_spots = [\"B8-journal\", \"sliprings\"], oil_bearing = \"B8\", ",
            root.join("config/models/tg9.toml").display()
        )
    } else {
        String::new()
    };
    format!(
        "\n[[machines]]\ninline = {{ machine = \"{id}\", rotation = \"h_to_v\", {m}speed_class_rpm = 3000, probes = [{{ id = \"B8X\", bearing = \"B8\", angle_deg = 45 }}, {{ id = \"B8Y\", bearing = \"B8\", angle_deg = 135 }}], fit = {{ window_s = 3600, min_fit_s = 600, refit_interval_s = 60 }}, levels = {{ on_delay_s = 120, off_delay_s = 600 }} }}\n"
    )
}

/// A daemon config: zenoh client, short periods, `head` lines on top, the machines.
fn write_config(path: &Path, head: &str, machines: &[(&str, bool)]) -> PathBuf {
    let mut text = format!(
        "log_level = \"info,zenoh=warn\"\nsnapshot_period_s = 0.2\nstatus_period_s = 0.5\ntick_period_s = 0.5\ndata_quality_interval_s = 0\n{head}\n\n[zenoh]\nmode = \"client\"\nmulticast_scouting = false\n"
    );
    for (m, model) in machines {
        text.push_str(&machine(m, *model));
    }
    std::fs::write(path, text).unwrap();
    path.to_path_buf()
}

/// `<dir>/<id>.toml`: member `id` of an active-standby pair (takeover_s = 2) for tg1
/// alone, with its model when `model`.
fn standby_config(dir: &Path, id: &str, model: bool) -> PathBuf {
    write_config(
        &dir.join(format!("{id}.toml")),
        &format!(
            "daemon_id = \"{id}\"\nrole = \"active-standby\"\ntakeover_s = 2\naccept_unconfigured = false"
        ),
        &[("tg1", model)],
    )
}

/// The test's zenoh session (peer, connected to the router only) and the warnings it
/// received, in arrival order.
struct Site {
    session: zenoh::Session,
    warnings: Arc<Mutex<Vec<Value>>>,
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl Site {
    /// Starts member a of a standby pair (`configs`, `states`: a's, then b's) and waits
    /// until it leads, then b and waits until it is standby under a.
    async fn start_pair(&self, configs: [&Path; 2], states: [&Path; 2], ep: &str) -> (Proc, Proc) {
        let a = start_daemon(configs[0], states[0], ep);
        self.wait_info("a", "lead", |v| v["leadership"]["role"] == "leader")
            .await;
        let b = start_daemon(configs[1], states[1], ep);
        self.wait_info("b", "standby under a", |v| {
            v["leadership"]["role"] == "standby" && v["leadership"]["leader"] == "a"
        })
        .await;
        (a, b)
    }

    async fn connect(ep: &str) -> Site {
        let session = spiralwatch::daemon::zenoh::client_session(&[ep.to_string()], &[])
            .await
            .unwrap();
        let warnings = Arc::new(Mutex::new(Vec::new()));
        let w = warnings.clone();
        let sub = session
            .declare_subscriber("spiral/*/warning")
            .callback(move |s| {
                let v: Value = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
                w.lock().unwrap().push(v);
            })
            .await
            .unwrap();
        Site {
            session,
            warnings,
            _sub: sub,
        }
    }

    /// The answer of `spiral/@daemons/<id>` (None: no such daemon answers).
    async fn info(&self, id: &str) -> Option<Value> {
        let key = format!("spiral/@daemons/{id}");
        get_replies(&self.session, &key, Duration::from_secs(2))
            .await
            .iter()
            .filter_map(json_of)
            .next_back()
    }

    /// Waits until daemon `id` answers and `pred` holds on its answer.
    async fn wait_info(&self, id: &str, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            let v = self.info(id).await;
            if let Some(v) = &v
                && pred(v)
            {
                return v.clone();
            }
            assert!(
                Instant::now() < until,
                "daemon {id}: gave up waiting for {what}: {v:?}"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// Waits until the daemon `id` is visible through the router (its liveliness token;
    /// its subscriptions were declared before it on the same link).
    async fn wait_daemon(&self, id: &str) {
        let key = format!("spiral/@daemons/{id}");
        assert!(
            wait_liveliness(&self.session, &key, Duration::from_secs(60)).await,
            "no liveliness token of daemon {id}"
        );
    }

    async fn publish(&self, samples: &[Sample]) {
        publish(&self.session, samples).await;
    }

    fn warnings_of(&self, machine: &str) -> Vec<Value> {
        self.warnings
            .lock()
            .unwrap()
            .iter()
            .filter(|v| v["machine"] == machine)
            .cloned()
            .collect()
    }
}

/// Puts every sample on its key, reliable and blocking (nothing dropped).
async fn publish(session: &zenoh::Session, samples: &[Sample]) {
    for s in samples {
        session
            .put(
                MachineKey::of_sample("spiral", s).to_string(),
                encode(s, Encoding::Json),
            )
            .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Block)
            .await
            .unwrap();
    }
}

fn counter(v: &Value, name: &str) -> u64 {
    v["counters"][name].as_u64().unwrap_or(u64::MAX)
}

/// Samples by time, machine after machine within a stamp.
fn interleave(mut all: Vec<Sample>) -> Vec<Sample> {
    all.sort_by_key(|s| s.stamp_ns());
    all
}

#[tokio::test(flavor = "multi_thread")]
async fn disjoint_partitions_each_receive_only_their_own_machines() {
    let dir = tempfile::tempdir().unwrap();
    let (router, ep) = start_router();
    // d1: no partition, accept_unconfigured = false: one declaration per machine.
    // d2: an explicit partition of its one machine.
    // d3: a partition with a pattern; accept_unconfigured = true learns tg5 inside it,
    //     never tg6 outside it.
    let cfgs = [
        (
            "d1",
            write_config(
                &dir.path().join("d1.toml"),
                "daemon_id = \"d1\"\naccept_unconfigured = false",
                &[("tg1", true), ("tg2", false)],
            ),
            vec!["tg1", "tg2"],
            vec!["tg1".to_string(), "tg2".to_string()],
        ),
        (
            "d2",
            write_config(
                &dir.path().join("d2.toml"),
                "daemon_id = \"d2\"\naccept_unconfigured = false\npartition = [\"tg3\"]",
                &[("tg3", false)],
            ),
            vec!["tg3"],
            vec!["tg3".to_string()],
        ),
        (
            "d3",
            write_config(
                &dir.path().join("d3.toml"),
                "daemon_id = \"d3\"\naccept_unconfigured = true\npartition = [\"tg4\", \"tg5$*\"]",
                &[("tg4", false)],
            ),
            vec!["tg4", "tg5a"],
            vec!["tg4".to_string(), "tg5$*".to_string()],
        ),
    ];
    let mut daemons = Vec::new();
    for (id, cfg, _, _) in &cfgs {
        daemons.push(start_daemon(
            cfg,
            &dir.path().join(format!("state-{id}")),
            &ep,
        ));
    }
    let site = Site::connect(&ep).await;
    for (id, _, _, scope) in &cfgs {
        site.wait_daemon(id).await;
        let v = site.wait_info(id, "its info", |_| true).await;
        assert_eq!(v["partition"], serde_json::json!(scope), "{id}: {v}");
        assert_eq!(v["daemon_id"], *id);
        assert_eq!(v["leadership"]["role"], "single");
    }
    // Distinct lengths per machine so that a count says whose samples arrived.
    let machines = ["tg1", "tg2", "tg3", "tg4", "tg5a", "tg6"];
    let mut by_machine = BTreeMap::new();
    for (k, m) in machines.iter().enumerate() {
        by_machine.insert(*m, common::spiral(m, 3 * 3600 + 600 * k as i64, 10));
    }
    let all = interleave(by_machine.values().flatten().cloned().collect());
    site.publish(&all).await;

    for (id, cfg, owned, _) in &cfgs {
        let expected: u64 = owned.iter().map(|m| by_machine[m].len() as u64).sum();
        let v = site
            .wait_info(id, "every sample of its partition", |v| {
                counter(v, "samples_in") >= expected
            })
            .await;
        // FIFO per link: the daemon's last own sample came after anything else the
        // router would have sent it, so these counts are final.
        assert_eq!(counter(&v, "samples_in"), expected, "{id}: {v}");
        assert_eq!(
            counter(&v, "payloads_in"),
            expected,
            "{id}: cross traffic: {v}"
        );
        assert_eq!(counter(&v, "payloads_rejected"), 0, "{id}: {v}");
        // Events per machine: those of the Monitor over that machine's samples.
        for m in owned {
            let want = common::monitor_events(cfg, &by_machine[m]);
            // The daemon's clock is the newest stamp of any of its machines plus the
            // time since: a machine whose samples end before another's (tg1 600 s of
            // trace before tg2) has its probes told stale at the next tick, which the
            // Monitor fed only this machine's samples never makes. Those come after the
            // machine's last sample and are not compared.
            let last = by_machine[m].iter().map(|s| s.stamp_ns()).max().unwrap();
            let events_of = || -> Vec<Value> {
                site.warnings_of(m)
                    .into_iter()
                    .filter(|e| {
                        !(e["reason"] == "stale_probe"
                            && e["stamp_ns"].as_i64().is_some_and(|t| t > last))
                    })
                    .collect()
            };
            let until = Instant::now() + Duration::from_secs(30);
            while events_of().len() < want.len() {
                assert!(Instant::now() < until, "{id}/{m}: events missing");
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
            assert_eq!(
                events_of(),
                want,
                "{id}/{m}: events differ from the Monitor's"
            );
        }
    }
    assert!(site.warnings_of("tg6").is_empty(), "nobody watches tg6");
    // The status shows the partition and who answers.
    let r = site
        .session
        .get("spiral/tg3/status")
        .timeout(Duration::from_secs(5))
        .await
        .unwrap();
    let st: Value = serde_json::from_slice(
        &r.recv_async()
            .await
            .unwrap()
            .result()
            .unwrap()
            .payload()
            .to_bytes(),
    )
    .unwrap();
    assert_eq!(st["daemon_id"], "d2");
    assert_eq!(st["partition"], serde_json::json!(["tg3"]));

    // A reload re-declares: d2's partition grows by tg6; tg6 samples now reach it.
    let (_, d2cfg, _, _) = &cfgs[1];
    write_config(
        d2cfg,
        "daemon_id = \"d2\"\naccept_unconfigured = false\npartition = [\"tg3\", \"tg6\"]",
        &[("tg3", false)],
    );
    daemons[1].signal("HUP");
    daemons[1].wait_log("configuration reloaded", Duration::from_secs(30));
    site.wait_info("d2", "the new partition", |v| {
        v["partition"] == serde_json::json!(["tg3", "tg6"])
    })
    .await;
    let before = counter(&site.info("d2").await.unwrap(), "payloads_in");
    let mut k = 0i64;
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        let s = Sample::Vector(Vector1X {
            stamp_ns: T0 + (5 * 3600 + k) * 1_000_000_000,
            machine: "tg6".into(),
            probe: "B8X".into(),
            speed_rpm: 3000.0,
            amplitude_um_pp: 40.0,
            phase_lag_deg: 10.0,
        });
        site.publish(&[s]).await;
        if counter(&site.info("d2").await.unwrap(), "payloads_in") > before {
            break;
        }
        assert!(
            Instant::now() < until,
            "tg6 never reached d2 after the reload"
        );
        k += 1;
    }
    let d3 = site.info("d3").await.unwrap();
    assert_eq!(
        counter(&d3, "payloads_in"),
        (by_machine["tg4"].len() + by_machine["tg5a"].len()) as u64,
        "d3 got tg6 traffic"
    );
    drop(site);
    for d in daemons {
        assert_eq!(d.stop(), Some(0));
    }
    drop(router);
}

/// Whether the snapshot in `state` covers `n` accepted samples of tg1.
fn snapshot_covers(cfg: &Path, state: &Path, n: u64) -> bool {
    let dcfg = DaemonConfig::load(cfg, &Overrides::default()).unwrap();
    let Ok(Some(snap)) = spiralwatch::daemon::state::load(state) else {
        return false;
    };
    let preds = spiralwatch::config::load_predictors(&dcfg).unwrap();
    Monitor::restore(dcfg.monitor.clone(), preds, snap)
        .ok()
        .and_then(|m| m.counters().machines.get("tg1").map(|c| c.accepted == n))
        .unwrap_or(false)
}

#[tokio::test(flavor = "multi_thread")]
async fn a_standby_pair_survives_sigkill_of_the_leader_three_times_without_losing_an_alarm() {
    let dir = tempfile::tempdir().unwrap();
    let (router, ep) = start_router();
    let ids = ["a", "b"];
    let cfg_of = |id: &str| {
        write_config(
            &dir.path().join(format!("{id}.toml")),
            &format!(
                "daemon_id = \"{id}\"\nrole = \"active-standby\"\naccept_unconfigured = false"
            ),
            &[("tg1", true)],
        )
    };
    let cfgs: BTreeMap<&str, PathBuf> = ids.iter().map(|id| (*id, cfg_of(id))).collect();
    let state_of = |id: &str| dir.path().join(format!("state-{id}"));

    // The whole trace and what an uninterrupted `replay` makes of it.
    let samples = common::spiral("tg1", 4 * 3600, 10);
    let trace = dir.path().join("spiral.mcap");
    common::write_trace(&trace, &samples);
    let expected = replay_command_events(&cfgs["a"], &trace, dir.path());
    let stamp_of = |level: &str| {
        expected
            .iter()
            .find(|e| e["level"] == level)
            .unwrap_or_else(|| panic!("the spiral must raise {level}: {expected:?}"))["stamp_ns"]
            .as_i64()
            .unwrap()
    };
    // Kill the leader right after the samples that raise the warning and the alarm
    // (their events may still be in flight), then once more later in the spiral.
    let after = |stamp: i64| samples.iter().position(|s| s.stamp_ns() > stamp).unwrap();
    let kills = [
        after(stamp_of("warning")),
        after(stamp_of("alarm")),
        samples.len() * 3 / 4,
    ];
    assert!(
        kills[0] + 100 < kills[1] && kills[1] + 100 < kills[2] && kills[2] + 100 < samples.len()
    );
    let bounds = [
        0,
        kills[0] + 100,
        kills[1] + 100,
        kills[2] + 100,
        samples.len(),
    ];

    let site = Site::connect(&ep).await;
    let mut procs: BTreeMap<&str, Proc> = BTreeMap::new();
    let (a, b) = site
        .start_pair(
            [&cfgs["a"], &cfgs["b"]],
            [&state_of("a"), &state_of("b")],
            &ep,
        )
        .await;
    procs.insert("a", a);
    procs.insert("b", b);

    // Samples each process has ingested since it started (counters restart with it).
    let mut since_start: BTreeMap<&str, u64> = ids.iter().map(|id| (*id, 0)).collect();
    let mut leader = "a";
    let segments: Vec<&[Sample]> = bounds.windows(2).map(|b| &samples[b[0]..b[1]]).collect();
    let mut fed = 0u64;
    for (round, seg) in segments.iter().enumerate() {
        let standby = if leader == "a" { "b" } else { "a" };
        let seg_n = seg.len() as u64;
        let kill = round < 3;
        // Publish the segment from another task: up to `hold` (a little before the
        // kill point), then the rest once told to.
        let at = if kill {
            kills[round] - bounds[round]
        } else {
            seg.len()
        };
        let hold = if kill { at - 10 } else { seg.len() };
        let session = site.session.clone();
        let seg_vec = seg.to_vec();
        let (go_tx, go_rx) = tokio::sync::oneshot::channel::<()>();
        let feeder = tokio::spawn(async move {
            let (first, rest) = seg_vec.split_at(hold);
            publish(&session, first).await;
            let _ = go_rx.await;
            publish(&session, rest).await;
        });
        if kill {
            // Freeze the leader just before the samples that raise an event: the
            // standby computes the event, holds it (the leader never publishes it),
            // and the SIGKILL then lands in the middle of the spiral.
            for (id, what) in [(leader, "the hold point"), (standby, "the hold point")] {
                let base = since_start[id];
                site.wait_info(id, what, |v| counter(v, "samples_in") >= base + hold as u64)
                    .await;
            }
            let took = site.wait_info(standby, "its info", |_| true).await;
            let takeovers = took["leadership"]["takeovers"].as_u64().unwrap();
            procs[leader].signal("STOP");
            let _ = go_tx.send(());
            let event_round = round < 2;
            if event_round {
                site.wait_info(standby, "a pending event", |v| {
                    v["leadership"]["pending_events"].as_u64() >= Some(1)
                })
                .await;
            }
            procs.remove(leader).unwrap().kill9();
            // The standby takes over (the router drops the dead link's tokens at once).
            site.wait_info(standby, "the takeover", |v| {
                v["leadership"]["role"] == "leader"
                    && v["leadership"]["takeovers"].as_u64() == Some(takeovers + 1)
            })
            .await;
            procs[standby].wait_log("takeover:", Duration::from_secs(10));
            let line = procs[standby]
                .log()
                .lines()
                .rfind(|l| l.contains("takeover:"))
                .unwrap()
                .to_string();
            eprintln!("round {round}: {line}");
            if event_round {
                assert!(
                    !line.contains("; 0 pending event(s) published"),
                    "the held event was not published on takeover: {line}"
                );
            }
        } else {
            let _ = go_tx.send(());
        }
        feeder.await.unwrap();
        fed += seg_n;
        for (id, n) in since_start.iter_mut() {
            if procs.contains_key(id) {
                *n += seg_n;
            }
        }
        let survivor = if kill { standby } else { leader };
        let want = since_start[survivor];
        site.wait_info(survivor, "the whole segment", |v| {
            counter(v, "samples_in") == want
        })
        .await;
        if !kill {
            let other = standby;
            let want = since_start[other];
            site.wait_info(other, "the whole segment", |v| {
                counter(v, "samples_in") == want
            })
            .await;
            continue;
        }
        // The killed member comes back as the new standby, seeded with the survivor's
        // state (its own missed half a segment): a returning member does not preempt.
        let killed = leader;
        wait_for("the survivor's snapshot", Duration::from_secs(20), || {
            snapshot_covers(&cfgs[survivor], &state_of(survivor), fed).then_some(())
        });
        std::fs::copy(
            state_of(survivor).join(spiralwatch::daemon::state::STATE_FILE),
            state_of(killed).join(spiralwatch::daemon::state::STATE_FILE),
        )
        .unwrap();
        procs.insert(killed, start_daemon(&cfgs[killed], &state_of(killed), &ep));
        assert!(procs[killed].log().contains("state restored"));
        site.wait_info(killed, "standby under the survivor", |v| {
            v["leadership"]["role"] == "standby" && v["leadership"]["leader"] == survivor
        })
        .await;
        since_start.insert(killed, 0);
        leader = survivor;
    }
    assert_eq!(fed, samples.len() as u64);

    // Every event of the uninterrupted run, once, in order.
    let strip = |v: &Value| {
        let mut v = v.clone();
        let o = v.as_object_mut().unwrap();
        assert!(o.remove("event_id").is_some(), "no event_id: {v}");
        assert!(o.remove("published_by").is_some());
        v
    };
    let until = Instant::now() + Duration::from_secs(30);
    while site.warnings.lock().unwrap().len() < expected.len() {
        assert!(
            Instant::now() < until,
            "{} of {} events received",
            site.warnings.lock().unwrap().len(),
            expected.len()
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let got: Vec<Value> = site.warnings.lock().unwrap().clone();
    let ids_seen: HashSet<&str> = got.iter().filter_map(|v| v["event_id"].as_str()).collect();
    assert_eq!(ids_seen.len(), got.len(), "an event was published twice");
    let publishers: HashSet<&str> = got
        .iter()
        .filter_map(|v| v["published_by"].as_str())
        .collect();
    assert_eq!(
        publishers.len(),
        2,
        "both members led at some point: {publishers:?}"
    );
    let stripped: Vec<Value> = got.iter().map(strip).collect();
    assert_eq!(
        stripped.len(),
        expected.len(),
        "events: {:?}",
        stripped
            .iter()
            .map(|e| format!("{}:{}", e["kind"], e["level"]))
            .collect::<Vec<_>>()
    );
    assert_eq!(stripped, expected, "the fleet's events differ from replay");
    // Only the leader answers the status queryable.
    let r = site
        .session
        .get("spiral/tg1/status")
        .timeout(Duration::from_secs(5))
        .await
        .unwrap();
    let mut answers = Vec::new();
    while let Ok(reply) = r.recv_async().await {
        if let Ok(s) = reply.result() {
            answers.push(serde_json::from_slice::<Value>(&s.payload().to_bytes()).unwrap());
        }
    }
    assert_eq!(answers.len(), 1, "{answers:?}");
    assert_eq!(answers[0]["daemon_id"], leader);
    assert_eq!(answers[0]["leadership"]["role"], "leader");
    // The spiral ended in a latched alarm: an acknowledgement reaches both members.
    assert_eq!(answers[0]["level"], "alarm");
    common::run_ok(&["ack", "tg1", "--by", "test operator", "--connect", &ep]);
    let standby = if leader == "a" { "b" } else { "a" };
    let dcfg = DaemonConfig::load(&cfgs[standby], &Overrides::default()).unwrap();
    wait_for(
        "the standby's state to show the acknowledgement",
        Duration::from_secs(20),
        || {
            let snap = spiralwatch::daemon::state::load(&state_of(standby)).ok()??;
            let preds = spiralwatch::config::load_predictors(&dcfg).unwrap();
            let m = Monitor::restore(dcfg.monitor.clone(), preds, snap).ok()?;
            m.statuses()
                .iter()
                .any(|st| st.machine == "tg1" && st.acknowledged)
                .then_some(())
        },
    );
    drop(site);
    for (_, p) in procs {
        assert_eq!(p.stop(), Some(0));
    }
    drop(router);
}

/// A leader that stops answering without closing its link (SIGSTOP: what a network cut
/// looks like to the router) loses the lead once the router's lease on it expires (the
/// member sets it below `takeover_s`); when it comes back it sees the later claim and
/// steps down instead of taking the lead back.
#[tokio::test(flavor = "multi_thread")]
async fn a_frozen_leader_is_replaced_after_its_lease_and_yields_when_it_returns() {
    let dir = tempfile::tempdir().unwrap();
    let (router, ep) = start_router();
    let cfg_of = |id: &str| standby_config(dir.path(), id, false);
    let state_of = |id: &str| dir.path().join(format!("state-{id}"));
    let site = Site::connect(&ep).await;
    let (a, b) = site
        .start_pair(
            [&cfg_of("a"), &cfg_of("b")],
            [&state_of("a"), &state_of("b")],
            &ep,
        )
        .await;
    a.signal("STOP");
    site.wait_info("b", "the takeover after a's lease", |v| {
        v["leadership"]["role"] == "leader" && v["leadership"]["takeovers"] == 1
    })
    .await;
    b.wait_log(
        "takeover: b now leads the group (a is gone)",
        Duration::from_secs(10),
    );
    a.signal("CONT");
    // a reconnects, sees b's later claim and steps down; b keeps the lead.
    site.wait_info("a", "a back as standby under b", |v| {
        v["leadership"]["role"] == "standby" && v["leadership"]["leader"] == "b"
    })
    .await;
    a.wait_log("stepping down: b leads the group", Duration::from_secs(10));
    let vb = site.info("b").await.unwrap();
    assert_eq!(vb["leadership"]["role"], "leader", "{vb}");
    drop(site);
    assert_eq!(a.stop(), Some(0));
    assert_eq!(b.stop(), Some(0));
    drop(router);
}

/// Issue 24: a standby frozen (SIGSTOP) past a spiral event misses the samples the
/// leader takes meanwhile. Once it runs again it says so (`missed_samples`, a log line)
/// and resynchronises; when the leader is then stopped normally, the standby takes over
/// and publishes none of the events it held (they are stamped at or before what the
/// leader had processed and did not publish) and no wall-clock notice (stale, resumed)
/// from its frozen time.
#[tokio::test(flavor = "multi_thread")]
async fn a_standby_that_missed_samples_publishes_no_stale_event_at_takeover() {
    let dir = tempfile::tempdir().unwrap();
    let (router, ep) = start_router();
    let cfg_of = |id: &str| standby_config(dir.path(), id, true);
    let state_of = |id: &str| dir.path().join(format!("state-{id}"));
    let samples = common::spiral("tg1", 4 * 3600, 10);
    let trace = dir.path().join("spiral.mcap");
    common::write_trace(&trace, &samples);
    let expected = replay_command_events(&cfg_of("a"), &trace, dir.path());
    let warning = expected
        .iter()
        .find(|e| e["level"] == "warning")
        .unwrap_or_else(|| panic!("the spiral must raise a warning: {expected:?}"))["stamp_ns"]
        .as_i64()
        .unwrap();
    let at_warning = samples.iter().position(|s| s.stamp_ns() > warning).unwrap();
    let frozen_from = at_warning / 2;
    let frozen_to = at_warning + 300;
    assert!(frozen_to + 800 < samples.len());

    let site = Site::connect(&ep).await;
    let (a, b) = site
        .start_pair(
            [&cfg_of("a"), &cfg_of("b")],
            [&state_of("a"), &state_of("b")],
            &ep,
        )
        .await;
    site.publish(&samples[..frozen_from]).await;
    for id in ["a", "b"] {
        site.wait_info(id, "the first part", |v| {
            counter(v, "samples_in") == frozen_from as u64
        })
        .await;
    }
    // b stops past the warning; the router drops it once its lease is over, and the
    // samples published from then on never reach it.
    let group = site.wait_info("b", "its group", |_| true).await["group"]
        .as_str()
        .unwrap()
        .to_string();
    let member_b = format!("spiral/@group/{group}/member/b");
    assert!(live(&site.session, &member_b).await, "no member token of b");
    b.signal("STOP");
    let until = Instant::now() + Duration::from_secs(60);
    while live(&site.session, &member_b).await {
        assert!(Instant::now() < until, "the router never dropped b");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    site.publish(&samples[frozen_from..frozen_to]).await;
    site.wait_info("a", "the frozen part", |v| {
        counter(v, "samples_in") == frozen_to as u64
    })
    .await;
    assert!(
        site.warnings_of("tg1")
            .iter()
            .any(|w| w["level"] == "warning" && w["published_by"] == "a"),
        "the leader published the warning while b was stopped"
    );
    b.signal("CONT");
    site.wait_info("b", "b back under a", |v| {
        v["leadership"]["role"] == "standby" && v["leadership"]["leader"] == "a"
    })
    .await;
    // The rest at the pace of a live plant (statuses in between), until b says it
    // missed samples.
    let mut next = frozen_to;
    for chunk in samples[frozen_to..frozen_to + 800].chunks(8) {
        site.publish(chunk).await;
        next += chunk.len();
        tokio::time::sleep(Duration::from_millis(40)).await;
    }
    site.wait_info("a", "everything", |v| {
        counter(v, "samples_in") == next as u64
    })
    .await;
    // b has taken what reaches it when its count stays put for a second.
    let mut last = u64::MAX;
    loop {
        let n = counter(
            &site.wait_info("b", "its count", |_| true).await,
            "samples_in",
        );
        if n == last {
            break;
        }
        last = n;
        tokio::time::sleep(Duration::from_secs(1)).await;
    }
    assert!(last < next as u64, "b missed nothing: {last} of {next}");
    let vb = site.wait_info("b", "its info", |_| true).await;
    eprintln!("b after its freeze: {}", vb["leadership"]);
    // b says it missed samples (from the leader's statuses) and resynchronises.
    assert!(
        vb["leadership"]["missed_samples"].as_u64() > Some(0),
        "{}",
        vb["leadership"]
    );
    b.wait_log("missed at least", Duration::from_secs(10));
    let published_by_a = site.warnings_of("tg1").len();
    // The leader stops normally: b takes over alone.
    assert_eq!(a.stop(), Some(0));
    site.wait_info("b", "the takeover", |v| {
        v["leadership"]["role"] == "leader" && v["leadership"]["takeovers"] == 1
    })
    .await;
    b.wait_log("takeover:", Duration::from_secs(10));
    let line = b
        .log()
        .lines()
        .rfind(|l| l.contains("takeover:"))
        .unwrap()
        .to_string();
    eprintln!("{line}");
    tokio::time::sleep(Duration::from_secs(2)).await;
    let all = site.warnings_of("tg1");
    let from_b: Vec<&Value> = all.iter().filter(|w| w["published_by"] == "b").collect();
    assert!(
        from_b.is_empty(),
        "b published events at its takeover: {from_b:#?}\n{line}"
    );
    assert!(line.contains("; 0 pending event(s) published"), "{line}");
    assert_eq!(all.len(), published_by_a);
    let ids: HashSet<&str> = all.iter().filter_map(|v| v["event_id"].as_str()).collect();
    assert_eq!(ids.len(), all.len(), "an event was published twice");
    let vb = site.info("b").await.unwrap();
    eprintln!("b as leader: {}", vb["leadership"]);
    drop(site);
    assert_eq!(b.stop(), Some(0));
    drop(router);
}
