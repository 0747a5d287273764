//! Hardening (issue 11): no input, peer or config can crash, exhaust or silently blind
//! the daemon. Each test reproduces one way it used to break and checks what happens
//! now: configs that passed `--check` and then panicked at start, the empty reload, the
//! large put and the name flood under a memory limit, the state directory lock, ...
//!
//! Every daemon here runs on its own 127.0.0.1 port, multicast scouting off, and every
//! wait polls a condition with a deadline.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::Value;
use spiralwatch::io::payload::{Encoding, encode};
use spiralwatch::sample::{Sample, Vector1X};

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use common::{
    BIN, Proc as Daemon, free_port, get_replies, json_of, wait_liveliness, write, write_trace,
};

const T0: i64 = 1_765_584_000_000_000_000;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The machine of most tests: tg1 with two probes at B8 and the tg9 model.
fn machine_inline(oil_bearing: &str, probe_bearing: &str) -> String {
    format!(
        r#"[[machines]]
inline = {{ machine = "tg1", rotation = "h_to_v", model = "{model}", hot_spots = ["B8-journal"], oil_bearing = "{oil_bearing}", speed_class_rpm = 3000, probes = [{{ id = "B8X", bearing = "{probe_bearing}", angle_deg = 45 }}, {{ id = "B8Y", bearing = "B8", angle_deg = 135 }}] }}
"#,
        model = root().join("config/models/tg9.toml").display()
    )
}

/// A config: `head` (top-level keys), the tg1 machine, then `tail` (tables).
fn config_text(head: &str, tail: &str) -> String {
    format!(
        "log_level = \"info,zenoh=warn\"\ndata_quality_interval_s = 0\n{head}\n{}\n[zenoh]\nmulticast_scouting = false\ngossip_scouting = false\n{tail}\n",
        machine_inline("B8", "B8")
    )
}

/// `c.toml` in `dir`: [`config_text`] taking every machine's keys (partition "*"), so
/// the traffic for unknown machines reaches the daemon and is counted (without it only
/// tg1's keys are subscribed).
fn every_machine_config(dir: &Path) -> PathBuf {
    write(dir, "c.toml", &config_text("partition = [\"*\"]", ""))
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).output().unwrap()
}

fn check(cfg: &Path) -> Output {
    run(&["run", "--check", "--config", cfg.to_str().unwrap()])
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A daemon process ([`Proc`](common::Proc)) whose stderr is collected.
impl Daemon {
    /// Starts `run --config cfg --listen port --state-dir state` after the shell
    /// `prelude` (limits); does not wait for it to be ready.
    fn spawn_run(cfg: &Path, port: u16, state: &Path, prelude: &str) -> Daemon {
        let mut cmd = common::sh_command(prelude);
        cmd.args(["run", "--config"])
            .arg(cfg)
            .args(["--listen", &format!("tcp/127.0.0.1:{port}"), "--state-dir"])
            .arg(state);
        Daemon::spawn(cmd, false)
    }

    fn start(cfg: &Path, port: u16, state: &Path) -> Daemon {
        Self::start_sh(cfg, port, state, "")
    }

    fn start_sh(cfg: &Path, port: u16, state: &Path, prelude: &str) -> Daemon {
        let d = Self::spawn_run(cfg, port, state, prelude);
        d.wait_log("spiralwatch daemon ready", Duration::from_secs(60));
        d
    }
}

/// A daemon of `cfg` on a free port (started after the shell `prelude`, ready) and a
/// client connected to it.
async fn daemon_and_client(cfg: &Path, state: &Path, prelude: &str) -> (Daemon, Client) {
    let port = free_port();
    let d = Daemon::start_sh(cfg, port, state, prelude);
    (d, Client::connect(port).await)
}

/// A test-side zenoh session connected to the daemon.
struct Client {
    session: zenoh::Session,
    status_puts: Arc<std::sync::atomic::AtomicU64>,
    _status_sub: zenoh::pubsub::Subscriber<()>,
}

impl Client {
    async fn connect(port: u16) -> Client {
        let session = common::session_of(port).await;
        let status_puts = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let sp = status_puts.clone();
        let status_sub = session
            .declare_subscriber("spiral/*/status")
            .callback(move |_| {
                sp.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            })
            .await
            .unwrap();
        let c = Client {
            session,
            status_puts,
            _status_sub: status_sub,
        };
        // The daemon's liveliness token shows the link is up and routes are known.
        assert!(
            wait_liveliness(&c.session, "spiral/*/monitor", Duration::from_secs(30)).await,
            "no daemon liveliness token"
        );
        c
    }

    /// Puts `body` on `key`, blocking rather than dropping when the link is busy.
    async fn put(&self, key: impl Into<String>, body: impl Into<zenoh::bytes::ZBytes>) {
        self.session
            .put(key.into(), body)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .unwrap();
    }

    /// [`Self::put`] of a JSON payload (encoding application/json).
    async fn put_json(&self, key: impl Into<String>, body: impl Into<zenoh::bytes::ZBytes>) {
        self.session
            .put(key.into(), body)
            .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .await
            .unwrap();
    }

    async fn status(&self, key: &str) -> Vec<Value> {
        get_replies(&self.session, key, Duration::from_secs(5))
            .await
            .iter()
            .map(|s| json_of(s).unwrap())
            .collect()
    }

    /// Polls tg1's status until `pred` holds (deadline 60 s); the status.
    async fn wait_status(&self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        let until = Instant::now() + Duration::from_secs(60);
        let mut last = Value::Null;
        loop {
            if let Some(st) = self.status("spiral/tg1/status").await.into_iter().next() {
                if pred(&st) {
                    return st;
                }
                last = st;
            }
            assert!(Instant::now() < until, "status never showed {what}: {last}");
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
}

fn vector(stamp_ns: i64, probe: &str, amp: f64) -> Sample {
    Sample::Vector(Vector1X {
        stamp_ns,
        machine: "tg1".into(),
        probe: probe.into(),
        speed_rpm: 3000.0,
        amplitude_um_pp: amp,
        phase_lag_deg: 30.0,
    })
}

// ---------------------------------------------------------------------------------
// 1. Config validation: one path for --check, start and SIGHUP.

/// Each config used to pass `run --check` and then panic or abort at start (or kill the
/// recorder thread): now `--check` refuses it with the bound in one sentence (exit 2),
/// and so does the start, before anything runs.
#[test]
fn configs_that_used_to_panic_at_start_are_refused_by_check_and_start() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let rec_table = |extra: &str| {
        format!(
            "[recorder]\nenabled = true\ndir = \"{}\"\n{extra}\n",
            rec.display()
        )
    };
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "tiny tick",
            config_text("tick_period_s = 1e-12", ""),
            "tick_period_s",
        ),
        (
            "huge snapshot",
            config_text("snapshot_period_s = 1e300", ""),
            "snapshot_period_s",
        ),
        (
            "huge status",
            config_text("status_period_s = 1e30", ""),
            "status_period_s",
        ),
        (
            "terabyte output queue",
            config_text("output_queue = 1000000000000", ""),
            "output_queue",
        ),
        (
            "huge recorder queue",
            config_text("", &rec_table("queue = 4000000000000000000")),
            "recorder.queue",
        ),
        (
            "huge rotate_s",
            config_text("", &rec_table("rotate_s = 1e300")),
            "recorder.rotate_s",
        ),
        (
            "huge rotate_mib",
            config_text("", &rec_table("rotate_mib = 9000000000000000000")),
            "recorder.rotate_mib",
        ),
        (
            "oversized payload limit",
            config_text("max_payload_bytes = 4000000000", ""),
            "max_payload_bytes",
        ),
        (
            "oil_bearing the model lacks",
            config_text("", "").replace("oil_bearing = \"B8\"", "oil_bearing = \"B88\""),
            "oil_bearing",
        ),
        (
            "probe at an unknown bearing",
            config_text("", "").replacen(
                "bearing = \"B8\", angle_deg = 45",
                "bearing = \"B10\", angle_deg = 45",
                1,
            ),
            "probes[0].bearing",
        ),
        ("empty file", String::new(), "allow_no_machines"),
    ];
    for (what, text, field) in cases {
        let cfg = write(dir.path(), "c.toml", &text);
        let out = check(&cfg);
        let err = stderr(&out);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{what}: --check must refuse: {err}"
        );
        assert!(
            err.contains(field),
            "{what}: the error names {field}: {err}"
        );
        assert_eq!(err.trim().lines().count(), 1, "{what}: one sentence: {err}");
        assert!(
            !err.contains("panicked") && !err.contains(".rs:"),
            "{what}: {err}"
        );
        // The start refuses it the same way, before opening anything.
        let mut d = Daemon::spawn_run(&cfg, free_port(), &dir.path().join("state"), "");
        assert_eq!(
            d.wait_exit(Duration::from_secs(30)),
            Some(2),
            "{what}: {}",
            d.log()
        );
        let log = d.log();
        assert!(
            log.contains(field) && !log.contains("panicked"),
            "{what}: {log}"
        );
    }
}

/// The extreme values the checker accepts start and run cleanly: the daemon answers
/// status, records (a huge `rotate_s` used to kill the recorder thread) and stops with 0.
#[tokio::test(flavor = "multi_thread")]
async fn the_bounds_the_checker_accepts_start_and_run_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let text = config_text(
        "tick_period_s = 0.01\nsnapshot_period_s = 86400\nstatus_period_s = 86400\noutput_queue = 65536\nmax_payload_bytes = 16777216",
        &format!(
            "[recorder]\nenabled = true\ndir = \"{}\"\nqueue = 1048576\nrotate_s = 2592000\nrotate_mib = 65536\nencoding = \"json\"\n",
            rec.display()
        ),
    );
    let cfg = write(dir.path(), "c.toml", &text);
    let out = check(&cfg);
    assert!(out.status.success(), "{}", stderr(&out));
    let (mut d, c) = daemon_and_client(&cfg, &dir.path().join("state"), "").await;
    for (i, p) in ["B8X", "B8Y"].iter().enumerate() {
        let s = vector(T0 + i as i64, p, 50.0);
        c.session
            .put(
                format!("spiral/tg1/vector1x/{p}"),
                encode(&s, Encoding::Json),
            )
            .encoding(zenoh::bytes::Encoding::APPLICATION_JSON)
            .await
            .unwrap();
    }
    let st = c
        .wait_status("2 samples", |s| s["daemon"]["samples_in"] == 2)
        .await;
    assert_eq!(st["counters"]["accepted"], 2, "{st}");
    assert!(d.alive());
    drop(c);
    assert_eq!(d.stop(), Some(0));
    let files: Vec<_> = std::fs::read_dir(&rec).unwrap().flatten().collect();
    assert_eq!(files.len(), 1, "the recorder wrote its file");
    let r = spiralwatch::io::trace::TraceReader::open(&[files[0].path()]).unwrap();
    assert_eq!(r.count(), 2, "both samples recorded");
}

/// SIGHUP with an empty config file used to drop every machine (and a latched alarm
/// with them): it is refused, the running configuration stays. A machine-less config
/// is taken only with `allow_no_machines = true`. The reload applies
/// `status_period_s`.
#[tokio::test(flavor = "multi_thread")]
async fn an_empty_reload_is_refused_and_a_reload_applies_the_status_period() {
    let dir = tempfile::tempdir().unwrap();
    let good = config_text("status_period_s = 86400", "");
    let cfg = write(dir.path(), "c.toml", &good);
    let (d, c) = daemon_and_client(&cfg, &dir.path().join("state"), "").await;

    std::fs::write(&cfg, "").unwrap();
    d.signal("HUP");
    d.wait_log("reload rejected", Duration::from_secs(10));
    assert!(d.log().contains("allow_no_machines"), "{}", d.log());
    assert_eq!(
        c.status("spiral/*/status").await.len(),
        1,
        "tg1 still watched"
    );

    // A status period of 86400 s gave one put at start; after a reload to 0.2 s the
    // puts come several times a second.
    let before = c.status_puts.load(std::sync::atomic::Ordering::Relaxed);
    std::fs::write(
        &cfg,
        good.replace("status_period_s = 86400", "status_period_s = 0.2"),
    )
    .unwrap();
    d.signal("HUP");
    d.wait_log("configuration reloaded", Duration::from_secs(10));
    let until = Instant::now() + Duration::from_secs(30);
    while c.status_puts.load(std::sync::atomic::Ordering::Relaxed) < before + 5 {
        assert!(
            Instant::now() < until,
            "the reloaded status period does not apply"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }

    // Explicitly machine-less: taken.
    std::fs::write(
        &cfg,
        "allow_no_machines = true\naccept_unconfigured = true\nstatus_period_s = 0.2\n",
    )
    .unwrap();
    d.signal("HUP");
    d.wait_log_count("configuration reloaded", 2, Duration::from_secs(10));
    drop(c);
    assert_eq!(d.stop(), Some(0));
}

// ---------------------------------------------------------------------------------
// 3. Replay in bounded memory.

/// A chunk record (opcode 0x06) with the given header fields and compressed records.
fn chunk_record(uncompressed_size: u64, compression: &str, records: &[u8]) -> Vec<u8> {
    let mut body = Vec::new();
    body.extend_from_slice(&0u64.to_le_bytes()); // message start time
    body.extend_from_slice(&0u64.to_le_bytes()); // message end time
    body.extend_from_slice(&uncompressed_size.to_le_bytes());
    body.extend_from_slice(&0u32.to_le_bytes()); // CRC 0: not checked
    body.extend_from_slice(&(compression.len() as u32).to_le_bytes());
    body.extend_from_slice(compression.as_bytes());
    body.extend_from_slice(&(records.len() as u64).to_le_bytes());
    body.extend_from_slice(records);
    let mut rec = vec![0x06];
    rec.extend_from_slice(&(body.len() as u64).to_le_bytes());
    rec.extend_from_slice(&body);
    rec
}

/// `good` with `bad` records inserted after its header record (before any schema,
/// channel or message), so the good samples come after the bad chunks.
fn splice_after_header(good: &[u8], bad: &[Vec<u8>]) -> Vec<u8> {
    assert_eq!(good[8], 0x01, "header record after the magic");
    let len = u64::from_le_bytes(good[9..17].try_into().unwrap()) as usize;
    let at = 8 + 9 + len;
    let mut out = good[..at].to_vec();
    for b in bad {
        out.extend_from_slice(b);
    }
    out.extend_from_slice(&good[at..]);
    out
}

/// A zstd bomb (22 KB that expand to 4.5 GB used to be decompressed whole): a chunk that
/// says it is over the limit is skipped without decompressing; one that expands beyond
/// what it says is cut at its stated size and skipped; one that claims 60 MiB and holds
/// a few bytes allocates what it holds. Reading goes on with the good chunk after them,
/// and the `replay` process stays small.
#[test]
fn zstd_bombs_are_skipped_in_bounded_memory() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.mcap");
    let samples: Vec<Sample> = (0..100)
        .map(|i| vector(T0 + i * 1_000_000_000, "B8X", 50.0))
        .collect();
    write_trace(&good, &samples);
    // 1 GiB of zeros is about 33 KB of zstd.
    let zeros = |n: u64| zstd::stream::encode_all(std::io::repeat(0).take(n), 3).unwrap();
    let gib = zeros(1 << 30);
    assert!(gib.len() < 64 * 1024, "{}", gib.len());
    let bad = vec![
        chunk_record(4_500_000_000, "zstd", &gib),
        chunk_record(1 << 20, "zstd", &gib),
        chunk_record(60 << 20, "zstd", &zeros(1000)),
    ];
    let bomb = dir.path().join("bomb.mcap");
    std::fs::write(
        &bomb,
        splice_after_header(&std::fs::read(&good).unwrap(), &bad),
    )
    .unwrap();

    let mut r = spiralwatch::io::trace::TraceReader::open(std::slice::from_ref(&bomb)).unwrap();
    let n = r.by_ref().filter(|i| i.is_ok()).count();
    assert_eq!(n, samples.len(), "the good chunk after the bombs is read");
    let rep = r.report();
    let f = &rep.files[0];
    assert_eq!(f.chunks_skipped, 3, "{:?}", f.damage);
    let d = f.damage.join(" | ");
    assert!(d.contains("over the limit of 67108864 bytes"), "{d}");
    assert!(
        d.contains("more than the 1048576 bytes its header states"),
        "{d}"
    );
    assert!(d.contains("not the 62914560 its header states"), "{d}");

    // The command, its peak memory measured: far below the 4.5 GB the bomb claims, and
    // below the 256 MiB the old record limit let a chunk allocate.
    let peak = |bin: &str| {
        let mut child = Command::new(bin)
            .args(["replay", "--no-progress", "--json", "--out", "/dev/null"])
            .arg(&bomb)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        common::wait_peak_kib(&mut child)
    };
    let (code, peak_kib) = peak(BIN);
    assert_eq!(code, 0);
    eprintln!("replay of the zstd bomb: peak RSS {peak_kib} KiB");
    if let Ok(other) = std::env::var("SPIRALWATCH_COMPARE_BIN") {
        eprintln!(
            "{other}: replay of the zstd bomb: peak RSS {} KiB",
            peak(&other).1
        );
    }
    // 64 MiB is the decompression cap of one chunk; the reader thread may hold a
    // second chunk's buffer while the first is freed, so the bound allows for two (109 MiB
    // was seen once under a loaded parallel suite), still well below 256 MiB.
    assert!(peak_kib < 160 * 1024, "peak RSS {peak_kib} KiB");
}

/// A FIFO (or a directory) as a trace used to hang `replay`: refused at once with a
/// sentence, exit 2.
#[test]
fn non_regular_traces_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("fifo.mcap");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    for (p, what) in [
        (fifo.as_path(), "is a FIFO"),
        (dir.path(), "is a directory"),
    ] {
        let out = run(&["replay", "--no-progress", p.to_str().unwrap()]);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(
            err.contains(what) && err.contains("regular MCAP file"),
            "{err}"
        );
    }
}

/// 720 hourly recordings (a month) replayed at once: files are opened as the merge
/// reaches them, so at most two are open and the peak memory is that of a short replay.
#[test]
fn a_month_of_hourly_files_replays_in_the_memory_of_a_few() {
    let dir = tempfile::tempdir().unwrap();
    let mut paths = Vec::new();
    for h in 0..720i64 {
        let p = dir.path().join(format!("rec-{h:03}.mcap"));
        let samples: Vec<Sample> = (0..60)
            .map(|i| vector(T0 + (h * 3600 + i * 60) * 1_000_000_000, "B8X", 50.0))
            .collect();
        write_trace(&p, &samples);
        paths.push(p);
    }
    // In process: the merge holds at most two files open and keeps the time order.
    let mut r = spiralwatch::io::trace::TraceReader::open(&paths).unwrap();
    let (mut n, mut max_open, mut last) = (0, 0, i64::MIN);
    while let Some(item) = r.next_item() {
        let s = item.unwrap();
        assert!(s.stamp_ns() >= last);
        last = s.stamp_ns();
        n += 1;
        max_open = max_open.max(r.files_open());
    }
    assert_eq!(n, 720 * 60);
    assert!(max_open <= 2, "{max_open} files open at once");

    let peak = |bin: &str, files: &[PathBuf]| {
        let mut child = Command::new(bin)
            .args(["replay", "--no-progress", "--out", "/dev/null"])
            .args(files)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let (code, kib) = common::wait_peak_kib(&mut child);
        assert_eq!(code, 0);
        kib
    };
    let few = peak(BIN, &paths[..10]);
    let month = peak(BIN, &paths);
    eprintln!("replay peak RSS: 10 files {few} KiB, 720 files {month} KiB");
    // Before/after figures: SPIRALWATCH_COMPARE_BIN names another build to measure.
    if let Ok(other) = std::env::var("SPIRALWATCH_COMPARE_BIN") {
        let (f, m) = (peak(&other, &paths[..10]), peak(&other, &paths));
        eprintln!("{other}: replay peak RSS: 10 files {f} KiB, 720 files {m} KiB");
    }
    // The month costs no more than the ten files plus a little per file of reports
    // (well under the ~8.6 MB per file the eager reader cost).
    assert!(
        month < few + 40 * 1024,
        "10 files {few} KiB, 720 files {month} KiB"
    );
}

// ---------------------------------------------------------------------------------
// 2. Bounded resources against peers.

/// The daemon (production policy: only tg1 accepted) runs under a 1 GiB address-space
/// limit (the unit's `MemoryMax=1G`) while a peer sends the largest allowed payloads,
/// 10 000 distinct machine names, an ack flood with oversized fields, and a 64 MiB put
/// (which used to be reassembled whole): it stays up, answers status, counts every loss,
/// keeps its log short, and its peak resident memory stays under 100 MiB (27 MB measured).
#[tokio::test(flavor = "multi_thread")]
async fn a_hostile_peer_cannot_exhaust_the_daemon() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = every_machine_config(dir.path());
    let (mut d, c) = daemon_and_client(
        &cfg,
        &dir.path().join("state"),
        "export MALLOC_ARENA_MAX=2; ulimit -v 1048576;",
    )
    .await;
    let pid = d.child.id();
    // Every put below blocks rather than drops when the link is busy: all of them
    // reach the daemon, so every count below is exact.

    // The largest allowed payload: a JSON batch just under max_payload_bytes (1 MiB).
    let one = String::from_utf8(encode(&vector(T0, "B8X", 50.0), Encoding::Json)).unwrap();
    let mut batch = String::from("[");
    let mut k = 0i64;
    while batch.len() + one.len() + 2 < 1 << 20 {
        if k > 0 {
            batch.push(',');
        }
        let s = vector(T0 + k * 1_000_000, "B8X", 50.0);
        batch.push_str(std::str::from_utf8(&encode(&s, Encoding::Json)).unwrap());
        k += 1;
    }
    batch.push(']');
    assert!(batch.len() <= 1 << 20);
    for _ in 0..10 {
        c.put_json("spiral/tg1/vector1x/B8X", batch.clone()).await;
    }
    // 10 000 distinct machine names (none configured).
    for i in 0..10_000 {
        let mut s = vector(T0, "P1", 50.0);
        if let Sample::Vector(v) = &mut s {
            v.machine = format!("intruder{i}");
        }
        c.put_json(
            format!("spiral/intruder{i}/vector1x/P1"),
            encode(&s, Encoding::Json),
        )
        .await;
    }
    // An ack flood: 2000 acks with a long `by`, 100 over the body limit, 100 for a
    // machine nobody watches.
    let long_by = format!("{{\"by\": \"{}\"}}", "x".repeat(3000));
    for _ in 0..2000 {
        c.put("spiral/tg1/ack", long_by.clone()).await;
    }
    let huge_ack = format!("{{\"by\": \"{}\"}}", "y".repeat(100_000));
    for _ in 0..100 {
        c.put("spiral/tg1/ack", huge_ack.clone()).await;
        c.put("spiral/nosuch/ack", "").await;
    }
    // A 64 MiB put: zenoh drops it while reassembling (limit 1 MiB + 64 KiB).
    c.put_json("spiral/tg1/vector1x/B8X", vec![b' '; 64 << 20])
        .await;
    // A good sample after it all still goes through.
    c.put_json(
        "spiral/tg1/vector1x/B8Y",
        encode(&vector(T0 + 5, "B8Y", 50.0), Encoding::Json),
    )
    .await;

    let batch_n = 10 * k as u64;
    let st = c
        .wait_status("every input counted", |s| {
            let d = &s["daemon"];
            d["monitor_rejected_by_reason"]["unknown_machine"] == 10_000
                && d["acks_refused"].as_u64() == Some(200)
                && d["samples_in"].as_u64() == Some(batch_n + 10_001)
        })
        .await;
    let daemon = &st["daemon"];
    assert!(d.alive(), "the daemon died:\n{}", d.log());
    let acks = daemon["acks_rate_limited"].as_u64().unwrap();
    assert!(acks >= 2000 - 50, "ack flood not rate-limited: {daemon}");
    // The 64 MiB put never reached the daemon: not in payloads_in.
    assert_eq!(
        daemon["payloads_in"].as_u64().unwrap(),
        10 + 10_000 + 2000 + 200 + 1,
        "{daemon}"
    );
    assert!(
        daemon["log_lines_suppressed"].as_u64().unwrap() > 0,
        "{daemon}"
    );
    let peak = common::vm_kib(pid, "VmHWM");
    eprintln!("daemon peak RSS under the flood: {peak} KiB; {daemon}");
    assert!(peak < 100 * 1024, "peak RSS {peak} KiB");
    let log = d.log();
    assert!(log.len() < 1 << 20, "log of {} bytes", log.len());
    assert!(log.lines().all(|l| l.len() < 4096), "a log line over 4 KiB");
    assert!(!log.contains("panicked"));
    drop(c);
    assert_eq!(d.stop(), Some(0));
}

// ---------------------------------------------------------------------------------
// 4. State directory.

/// Two daemons on one state directory used to share it (the last writer won): the
/// second exits 2 with a sentence naming the first one's pid. An unwritable state
/// directory is refused by `--check` and at start. A corrupt state file is set aside
/// and the status says so (`state_discarded` with the reason).
#[tokio::test(flavor = "multi_thread")]
async fn the_state_directory_is_locked_checked_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let state = dir.path().join("state");
    let cfg = write(dir.path(), "c.toml", &config_text("", ""));
    let (first, c) = daemon_and_client(&cfg, &state, "").await;
    let st = c.wait_status("a status", |_| true).await;
    assert_eq!(st["daemon"]["state_restored"], false, "{st}");
    assert!(st["daemon"]["state_discarded"].is_null(), "{st}");

    let mut second = Daemon::spawn_run(&cfg, free_port(), &state, "");
    assert_eq!(second.wait_exit(Duration::from_secs(30)), Some(2));
    let log = second.log();
    assert!(
        log.contains("is in use by the daemon with pid")
            && log.contains(&first.child.id().to_string()),
        "{log}"
    );
    drop(c);
    assert_eq!(first.stop(), Some(0));

    // A corrupt state file: set aside, started fresh, and the status says why.
    std::fs::write(state.join("monitor-state.cbor"), b"not cbor at all").unwrap();
    let (d, c) = daemon_and_client(&cfg, &state, "").await;
    let st = c.wait_status("a status", |_| true).await;
    let daemon = &st["daemon"];
    assert_eq!(daemon["state_restored"], false, "{daemon}");
    assert!(
        daemon["state_discarded"]
            .as_str()
            .is_some_and(|r| r.contains("is not usable")),
        "{daemon}"
    );
    assert!(daemon["state_set_aside"].as_str().is_some(), "{daemon}");
    drop(c);
    assert_eq!(d.stop(), Some(0));
    // Restarted on the state it wrote: restored.
    let (d, c) = daemon_and_client(&cfg, &state, "").await;
    let st = c.wait_status("a status", |_| true).await;
    assert_eq!(st["daemon"]["state_restored"], true, "{st}");
    drop(c);
    assert_eq!(d.stop(), Some(0));

    // Unwritable: below a regular file, and on a file system nobody can write.
    let file = write(dir.path(), "plain", "x");
    for bad in [file.join("state"), PathBuf::from("/proc/spiralwatch-state")] {
        let text = format!("state_dir = \"{}\"\n{}", bad.display(), config_text("", ""));
        let cfg = write(dir.path(), "bad.toml", &text);
        let out = check(&cfg);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains("state directory"), "{err}");
        let out = run(&["run", "--config", cfg.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    }
}

// ---------------------------------------------------------------------------------
// 6. Security defaults.

/// A peer session on loopback that authenticates as `user`.
async fn user_session(port: u16, user: &str, password: &str) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("connect/endpoints", format!("[\"tcp/127.0.0.1:{port}\"]")),
        ("listen/endpoints", "[]".to_string()),
        ("scouting/multicast/enabled", "false".to_string()),
        ("scouting/gossip/enabled", "false".to_string()),
        ("transport/auth/usrpwd/user", format!("\"{user}\"")),
        ("transport/auth/usrpwd/password", format!("\"{password}\"")),
    ] {
        c.insert_json5(k, &v).unwrap();
    }
    zenoh::open(c).await.unwrap()
}

async fn get_n(s: &zenoh::Session, key: &str) -> usize {
    let r = s.get(key).timeout(Duration::from_secs(3)).await.unwrap();
    let mut n = 0;
    while let Ok(reply) = r.recv_async().await {
        if reply.result().is_ok() {
            n += 1;
        }
    }
    n
}

/// The shipped production ACL (config/zenoh/acl.json5, which config/spiralwatch.toml
/// uses) with its user/password dictionary: a "dcs" reader can put samples, read status
/// and see the daemon's liveliness, but its acks and report queries are refused by zenoh;
/// an "operator" can ack and fetch the report. (The shipped file used to refuse the
/// report queryable to everyone.)
#[tokio::test(flavor = "multi_thread")]
async fn the_shipped_acl_gives_acks_and_reports_to_operators_only() {
    let dir = tempfile::tempdir().unwrap();
    let users = write(dir.path(), "users.txt", "dcs:dcs-pw\noperator:op-pw\n");
    let acl = std::fs::read_to_string(root().join("config/zenoh/acl.json5"))
        .unwrap()
        .replace("/etc/spiralwatch/zenoh-users.txt", users.to_str().unwrap());
    let acl = write(dir.path(), "acl.json5", &acl);
    let prod = std::fs::read_to_string(root().join("config/spiralwatch.toml")).unwrap();
    assert!(
        prod.contains("\nconfig_file = \"zenoh/acl.json5\""),
        "production uses the ACL"
    );
    // (config_text's tail lands in its [zenoh] table.)
    let text = config_text(
        "status_period_s = 0.2",
        &format!("config_file = \"{}\"\n", acl.display()),
    );
    let cfg = write(dir.path(), "c.toml", &text);
    let port = free_port();
    let d = Daemon::start(&cfg, port, &dir.path().join("state"));

    let payloads_in = |st: &[Value]| st.first().map(|s| s["daemon"]["payloads_in"].clone());
    let dcs = user_session(port, "dcs", "dcs-pw").await;
    let op = user_session(port, "operator", "op-pw").await;
    // The reader sees the daemon (liveliness, status) once the routes are up.
    let until = Instant::now() + Duration::from_secs(30);
    while get_n(&dcs, "spiral/tg1/status").await == 0 {
        assert!(
            Instant::now() < until,
            "dcs never got a status:\n{}",
            d.log()
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let r = dcs.liveliness().get("spiral/*/monitor").await.unwrap();
    assert!(
        r.recv_async().await.is_ok(),
        "dcs sees the liveliness token"
    );
    let status = |s: &zenoh::Session| {
        let s = s.clone();
        async move {
            let r = s.get("spiral/tg1/status").await.unwrap();
            let mut v = Vec::new();
            while let Ok(reply) = r.recv_async().await {
                if let Ok(x) = reply.result() {
                    v.push(serde_json::from_slice::<Value>(&x.payload().to_bytes()).unwrap());
                }
            }
            v
        }
    };
    // dcs: a sample goes in; an ack and a report query do not.
    dcs.put(
        "spiral/tg1/vector1x/B8X",
        encode(&vector(T0, "B8X", 50.0), Encoding::Json),
    )
    .await
    .unwrap();
    let until = Instant::now() + Duration::from_secs(30);
    while payloads_in(&status(&dcs).await) != Some(Value::from(1)) {
        assert!(Instant::now() < until, "dcs's sample never arrived");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    dcs.put("spiral/tg1/ack", "{\"by\": \"dcs\"}")
        .await
        .unwrap();
    assert_eq!(
        get_n(&dcs, "spiral/tg1/report").await,
        0,
        "dcs must not get the report"
    );
    // operator: the ack arrives (payloads_in counts it), the report comes back.
    op.put("spiral/tg1/ack", "{\"by\": \"op\"}").await.unwrap();
    let until = Instant::now() + Duration::from_secs(30);
    while payloads_in(&status(&op).await) != Some(Value::from(2)) {
        assert!(Instant::now() < until, "the operator's ack never arrived");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(
        get_n(&op, "spiral/tg1/report").await,
        1,
        "the operator gets the report"
    );
    // The dcs ack never reached the daemon: still 2 payloads (sample + operator ack).
    assert_eq!(payloads_in(&status(&op).await), Some(Value::from(2)));
    assert!(d.log().contains("by=op"), "{}", d.log());
    assert!(!d.log().contains("by=dcs"), "{}", d.log());
    drop((dcs, op));
    assert_eq!(d.stop(), Some(0));
}

// ---------------------------------------------------------------------------------
// 7. Time sanity.

/// One sample stamped far in the future (i64::MAX) used to move the daemon's clock
/// there: every probe then flipped stale/resumed each tick. Now it is rejected
/// (`future_stamp`), as is a negative stamp (`bad_stamp`); neither moves the Monitor's
/// time, and no stale event follows.
#[tokio::test(flavor = "multi_thread")]
async fn a_future_stamp_is_rejected_and_never_moves_the_clock() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(
        dir.path(),
        "c.toml",
        &config_text("tick_period_s = 0.05\nstatus_period_s = 0.1", ""),
    );
    let (d, c) = daemon_and_client(&cfg, &dir.path().join("state"), "").await;
    let now = chrono::Utc::now().timestamp_nanos_opt().unwrap();
    let put = |s: Sample, probe: &'static str| {
        c.put_json(
            format!("spiral/tg1/vector1x/{probe}"),
            encode(&s, Encoding::Json),
        )
    };
    put(vector(now, "B8X", 50.0), "B8X").await;
    put(vector(now, "B8Y", 50.0), "B8Y").await;
    put(vector(i64::MAX, "B8X", 50.0), "B8X").await;
    put(vector(now + 3_600_000_000_000, "B8Y", 50.0), "B8Y").await;
    put(vector(-5, "B8X", 50.0), "B8X").await;
    let st = c
        .wait_status("the bad stamps counted", |s| {
            s["counters"]["rejected_by_reason"]["future_stamp"] == 2
                && s["counters"]["rejected_by_reason"]["bad_stamp"] == 1
        })
        .await;
    assert_eq!(st["stamp_ns"], now, "the Monitor's time did not move: {st}");
    assert_eq!(st["counters"]["accepted"], 2, "{st}");
    // Ten status puts later (each two ticks or more): no probe went stale, the clock
    // is still near `now`.
    let seen = c.status_puts.load(std::sync::atomic::Ordering::Relaxed);
    let until = Instant::now() + Duration::from_secs(30);
    while c.status_puts.load(std::sync::atomic::Ordering::Relaxed) < seen + 10 {
        assert!(Instant::now() < until, "no status puts:\n{}", d.log());
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let st = c.wait_status("a status", |_| true).await;
    assert_eq!(st["stamp_ns"], now, "{st}");
    assert!(
        st["probes"]
            .as_array()
            .unwrap()
            .iter()
            .all(|p| p["stale"] == false),
        "{st}"
    );
    assert!(!d.log().contains("stale"), "{}", d.log());
    drop(c);
    assert_eq!(d.stop(), Some(0));
}

// ---------------------------------------------------------------------------------
// Every loss counted.

/// Known numbers of each kind of bad sample, as (key machine, key probe, payload).
fn bad_inputs(t0: i64) -> Vec<(String, String, Vec<u8>, &'static str)> {
    let j = |s: &Sample| encode(s, Encoding::Json);
    let mut v = Vec::new();
    let at = |i: i64| t0 + i * 60_000_000_000;
    for _ in 0..3 {
        // Repeats of the newest good sample's stamp.
        v.push((
            "tg1".into(),
            "B8X".into(),
            j(&vector(at(19), "B8X", 50.0)),
            "duplicate",
        ));
    }
    for i in 0..4 {
        let s = vector(at(i) + 7, "B8Y", 6000.0);
        v.push(("tg1".into(), "B8Y".into(), j(&s), "out_of_range"));
    }
    for _ in 0..2 {
        v.push((
            "tg1".into(),
            "B8X".into(),
            b"{not json".to_vec(),
            "malformed",
        ));
    }
    for i in 0..5 {
        let mut s = vector(at(i), "B8X", 50.0);
        if let Sample::Vector(x) = &mut s {
            x.machine = "TG1".into();
        }
        v.push(("TG1".into(), "B8X".into(), j(&s), "unknown_machine"));
    }
    for i in 0..6 {
        v.push((
            "tg1".into(),
            "B9X".into(),
            j(&vector(at(i), "B9X", 50.0)),
            "unknown_probe",
        ));
    }
    v.push((
        "tg1".into(),
        "B8X".into(),
        j(&vector(at(30), "B8Y", 50.0)),
        "key_mismatch",
    ));
    v
}

fn expected_counts(
    bad: &[(String, String, Vec<u8>, &'static str)],
) -> std::collections::BTreeMap<String, u64> {
    let mut m = std::collections::BTreeMap::new();
    for b in bad {
        *m.entry(b.3.to_string()).or_insert(0) += 1;
    }
    m
}

/// `replay` used to say "no samples rejected" while the Monitor dropped samples: its
/// summary (text and --json) now counts every kind, each with its exact number.
#[test]
fn replay_counts_every_loss_by_reason() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = write(dir.path(), "c.toml", &config_text("", ""));
    let t0 = T0;
    let trace = dir.path().join("t.mcap");
    let mut w = spiralwatch::io::trace::TraceWriter::create(&trace, Encoding::Json).unwrap();
    for i in 0..20 {
        for p in ["B8X", "B8Y"] {
            w.write(&vector(t0 + i * 60_000_000_000, p, 50.0)).unwrap();
        }
    }
    let bad = bad_inputs(t0);
    for (i, (m, p, body, _)) in bad.iter().enumerate() {
        w.write_raw(
            spiralwatch::io::payload::MessageKind::Vector1X,
            m,
            p,
            t0 + 30 * 60_000_000_000 + i as i64,
            body,
        )
        .unwrap();
    }
    w.finish().unwrap();
    let out = run(&[
        "replay",
        "--no-progress",
        "--json",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        "/dev/null",
        trace.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let sum: Value = serde_json::from_slice(&out.stdout).unwrap();
    let got: std::collections::BTreeMap<String, u64> =
        serde_json::from_value(sum["rejected"].clone()).unwrap();
    assert_eq!(got, expected_counts(&bad), "{sum}");
    let text = run(&[
        "replay",
        "--no-progress",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        "/dev/null",
        trace.to_str().unwrap(),
    ]);
    let para = stderr(&text);
    assert!(
        para.contains(&format!("{} samples rejected", bad.len()))
            && para.contains("3 duplicate")
            && para.contains("5 unknown_machine"),
        "{para}"
    );
}

/// The same bad samples over Zenoh, plus 70 unconfigured machines where 64 may be
/// learnt: every one is in the daemon's status, by reason.
#[tokio::test(flavor = "multi_thread")]
async fn the_daemon_counts_every_loss_by_reason() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = every_machine_config(dir.path());
    let (d, c) = daemon_and_client(&cfg, &dir.path().join("state"), "").await;
    let now = chrono::Utc::now().timestamp_nanos_opt().unwrap() - 3_600_000_000_000;
    let put = |key: String, body: Vec<u8>| c.put_json(key, body);
    for i in 0..20 {
        for p in ["B8X", "B8Y"] {
            let s = vector(now + i * 60_000_000_000, p, 50.0);
            put(
                format!("spiral/tg1/vector1x/{p}"),
                encode(&s, Encoding::Json),
            )
            .await;
        }
    }
    let bad = bad_inputs(now);
    for (m, p, body, _) in &bad {
        put(format!("spiral/{m}/vector1x/{p}"), body.clone()).await;
    }
    let mut want = expected_counts(&bad);
    // Time sanity: two stamps far ahead, one negative.
    for (stamp, key) in [
        (i64::MAX, "future_stamp"),
        (now + 86_400_000_000_000, "future_stamp"),
        (-1, "bad_stamp"),
    ] {
        put(
            "spiral/tg1/vector1x/B8X".into(),
            encode(&vector(stamp, "B8X", 50.0), Encoding::Json),
        )
        .await;
        *want.entry(key.to_string()).or_insert(0) += 1;
    }
    let want_total: u64 = want.values().sum();
    let st = c
        .wait_status("every loss", |s| {
            s["daemon"]["monitor_rejected"].as_u64() == Some(want_total)
        })
        .await;
    let got: std::collections::BTreeMap<String, u64> =
        serde_json::from_value(st["daemon"]["monitor_rejected_by_reason"].clone()).unwrap();
    assert_eq!(got, want, "{st}");
    // tg1's own counters: all but the unknown machine's.
    let mine: std::collections::BTreeMap<String, u64> =
        serde_json::from_value(st["counters"]["rejected_by_reason"].clone()).unwrap();
    let mut want_tg1 = want.clone();
    want_tg1.remove("unknown_machine");
    assert_eq!(mine, want_tg1, "{st}");
    assert_eq!(st["counters"]["accepted"], 40, "{st}");
    drop(c);
    assert_eq!(d.stop(), Some(0));

    // Learnt machines: 64 at most, the rest counted as too_many_machines.
    let cfg = write(
        dir.path(),
        "learn.toml",
        &config_text("accept_unconfigured = true", ""),
    );
    let (d, c) = daemon_and_client(&cfg, &dir.path().join("state2"), "").await;
    for i in 0..70 {
        let mut s = vector(now, "P1", 50.0);
        if let Sample::Vector(v) = &mut s {
            v.machine = format!("m{i}");
        }
        let key = format!("spiral/m{i}/vector1x/P1");
        c.put_json(key, encode(&s, Encoding::Json)).await;
    }
    let st = c
        .wait_status("too_many_machines", |s| {
            s["daemon"]["monitor_rejected_by_reason"]["too_many_machines"] == 6
        })
        .await;
    assert_eq!(st["daemon"]["monitor_rejected"], 6, "{st}");
    drop(c);
    assert_eq!(d.stop(), Some(0));
}

/// `replay` used to accept negative and extreme stamps: they are rejected as
/// `bad_stamp`, counted, and neither moves the Monitor's time nor the trace's span.
#[test]
fn replay_rejects_implausible_stamps() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("t.mcap");
    let mut w = spiralwatch::io::trace::TraceWriter::create(&trace, Encoding::Json).unwrap();
    for i in 0..10 {
        w.write(&vector(T0 + i * 1_000_000_000, "B8X", 50.0))
            .unwrap();
    }
    // Far future (year 2262) and negative stamps, as a JSON payload can carry them.
    for (k, stamp) in [(1, i64::MAX), (2, 5_000_000_000_000_000_000), (3, -7)] {
        let body = encode(&vector(stamp, "B8X", 50.0), Encoding::Json);
        w.write_raw(
            spiralwatch::io::payload::MessageKind::Vector1X,
            "tg1",
            "B8X",
            T0 + 20_000_000_000 + k,
            &body,
        )
        .unwrap();
    }
    w.finish().unwrap();
    let out = run(&[
        "replay",
        "--no-progress",
        "--json",
        "--out",
        "/dev/null",
        trace.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let sum: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(sum["rejected"]["bad_stamp"], 3, "{sum}");
    assert_eq!(sum["samples"], 13, "{sum}");
    assert_eq!(sum["span_ns"][1], T0 + 9_000_000_000, "{sum}");
}
