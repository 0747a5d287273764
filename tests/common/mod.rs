//! The harness shared by the tests that run the `spiralwatch` binary (tests/daemon.rs,
//! tests/hardening*.rs, tests/fleet.rs, tests/ros2*.rs) and by the daemon benches
//! (benches/daemon.rs, fleet.rs, ros2.rs):
//! spawning a process and collecting its log, a daemon listening on a loopback port and
//! its `status` command, free loopback ports, waiting on a condition or a log line with
//! a deadline, signals through kill(1), SIGTERM with a deadline, zenoh gets and
//! liveliness waits, config files and traces, the `replay` command's events, a process's memory
//! from /proc.
//!
//! Each of those crates includes this module (`mod common;`) and uses only part of it:
//! the rest would be reported as dead code in that crate, which is why the including
//! file marks the module `#[allow(dead_code)]`.

use std::ffi::OsStr;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use serde_json::Value;
use spiralwatch::daemon::{DaemonConfig, Overrides};
use spiralwatch::monitor::Monitor;
use spiralwatch::sample::{Sample, Vector1X};

/// The `spiralwatch` binary under test.
pub const BIN: &str = env!("CARGO_BIN_EXE_spiralwatch");

/// A TCP port on 127.0.0.1 that was free a moment ago (the system chose it).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Polls `f` every 20 ms until it gives Some, for at most `limit`; panics with `what`.
pub fn wait_for<T>(what: &str, limit: Duration, mut f: impl FnMut() -> Option<T>) -> T {
    let until = Instant::now() + limit;
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(Instant::now() < until, "gave up waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Writes `text` to `dir/name`; the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// `spiralwatch.toml` in `dir`: the tg9 machine (model-based) with short periods
/// (snapshots every 1 s, status every 0.5 s), the top-level keys `top` before the
/// machine and the sections `sections` after it.
pub fn tg9_config(dir: &Path, top: &str, sections: &str) -> PathBuf {
    let tg9 = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/machines/tg9.toml");
    let text = format!(
        "log_level = \"info,zenoh=warn\"\nsnapshot_period_s = 1.0\nstatus_period_s = 0.5\n{top}\n[[machines]]\nfile = \"{}\"\n\n{sections}\n",
        tg9.display()
    );
    write(dir, "spiralwatch.toml", &text)
}

/// `samples` as a JSON MCAP trace at `path`.
pub fn write_trace(path: &Path, samples: &[Sample]) {
    let enc = spiralwatch::io::payload::Encoding::Json;
    let mut w = spiralwatch::io::trace::TraceWriter::create(path, enc).unwrap();
    for s in samples {
        w.write(s).unwrap();
    }
    w.finish().unwrap();
}

/// Valid items in a trace (what a daemon fed by `play` takes).
pub fn items_of(trace: &Path) -> u64 {
    let mut r = spiralwatch::io::trace::TraceReader::open(&[trace.to_path_buf()]).unwrap();
    let mut n = 0u64;
    while let Some(item) = r.next_item() {
        item.unwrap();
        n += 1;
    }
    n
}

/// `kind:level` of each event.
pub fn levels(ev: &[Value]) -> Vec<String> {
    ev.iter()
        .map(|e| format!("{}:{}", e["kind"], e["level"]))
        .collect()
}

/// replay/oil_step.mcap and the events the `replay` command gives for it with `cfg`
/// (written in `dir`), which must raise an alarm.
pub fn oil_step_replay(cfg: &Path, dir: &Path) -> (PathBuf, Vec<Value>) {
    let trace = Path::new(env!("CARGO_MANIFEST_DIR")).join("replay/oil_step.mcap");
    let expected = replay_command_events(cfg, &trace, dir);
    assert!(
        expected.iter().any(|e| e["level"] == "alarm"),
        "the oil-step trace must raise an alarm: {:?}",
        levels(&expected)
    );
    (trace, expected)
}

/// Peak resident memory of a finished child, KiB (wait4's rusage of that child alone),
/// and its exit code.
pub fn wait_peak_kib(child: &mut Child) -> (i32, i64) {
    let mut status = 0;
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    // SAFETY: waits for our own child; status and ru are valid out-pointers.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut ru) };
    assert_eq!(r, pid, "wait4: {}", std::io::Error::last_os_error());
    (libc::WEXITSTATUS(status), ru.ru_maxrss)
}

/// Runs the binary with `args`; it must succeed. Returns its stdout.
pub fn run_ok(args: &[&str]) -> String {
    String::from_utf8_lossy(&succeeded(Command::new(BIN).args(args)).stdout).into_owned()
}

/// The events of the `replay` command on `trace` with `cfg` (written to
/// `dir/replay.jsonl`).
pub fn replay_command_events(cfg: &Path, trace: &Path, dir: &Path) -> Vec<Value> {
    let out = dir.join("replay.jsonl");
    let st = Command::new(BIN)
        .args(["replay", "--no-progress", "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(&out)
        .arg(trace)
        .status()
        .unwrap();
    assert!(st.success());
    std::fs::read_to_string(&out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The binary started by `sh`, which runs `prelude` (shell commands: limits, traps,
/// exports) first and then execs it, so that the daemon keeps the shell's pid.
pub fn sh_command(prelude: &str) -> Command {
    let script = format!("{prelude} exec \"$0\" \"$@\"");
    let mut cmd = Command::new("sh");
    cmd.args(["-c", &script, BIN]);
    cmd
}

/// `spiralwatch run --config config --connect ep --state-dir state` (a zenoh client of
/// the router at `ep`), its stderr collected; does not wait for it to be ready.
pub fn client_daemon(config: &Path, state: &Path, ep: &str) -> Proc {
    let mut cmd = Command::new(BIN);
    cmd.args(["run", "--config"])
        .arg(config)
        .args(["--connect", ep, "--state-dir"])
        .arg(state);
    Proc::spawn(cmd, false)
}

/// `cmd` (a `run` with `--listen tcp/127.0.0.1:0`) spawned, its stderr collected,
/// once it has logged that it is ready (deadline 60 s); the port it bound, from its log.
pub fn ready_on_any_port(cmd: Command) -> (Proc, u16) {
    let p = Proc::spawn(cmd, false);
    p.wait_log("spiralwatch daemon ready", Duration::from_secs(60));
    let port = p
        .logged_after("zenoh listening on tcp/127.0.0.1:")
        .and_then(|rest| {
            let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
            digits.parse().ok()
        })
        .unwrap_or_else(|| panic!("the daemon did not log its endpoint:\n{}", p.log()));
    (p, port)
}

/// `spiralwatch run --config config --listen tcp/127.0.0.1:<port>` and `extra`, its
/// stderr collected, once it has logged that it is ready (deadline 60 s).
pub fn ready_daemon<S: AsRef<OsStr>>(config: &Path, port: u16, extra: &[S]) -> Proc {
    let mut cmd = Command::new(BIN);
    cmd.args(["run", "--config"])
        .arg(config)
        .args(["--listen", &format!("tcp/127.0.0.1:{port}")])
        .args(extra);
    let d = Proc::spawn(cmd, false);
    d.wait_log("spiralwatch daemon ready", Duration::from_secs(60));
    d
}

/// Runs `cmd` to its end and asserts that it succeeded (the message: the command and
/// its stderr); its output.
pub fn succeeded(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// tg1's status from the `status` command of the daemon listening on `port` (it must
/// succeed): the first line of its output, JSON.
pub fn status_command(port: u16) -> Value {
    let text = run_ok(&[
        "status",
        "tg1",
        "--connect",
        &format!("tcp/127.0.0.1:{port}"),
    ]);
    serde_json::from_str(text.lines().next().unwrap()).unwrap()
}

/// A field of `/proc/<pid>/status` in kB (`VmHWM`: the peak resident set; `VmRSS`).
pub fn vm_kib(pid: u32, field: &str) -> u64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    text.lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or_else(|| panic!("no {field} in /proc/{pid}/status"))
}

/// Process `pid`'s peak resident set now against `base` (its `VmHWM` before, kB):
/// both printed with its resident set, and the peak asserted less than 32 MiB above.
pub fn assert_peak_within_32_mib(pid: u32, base: u64) {
    let peak = vm_kib(pid, "VmHWM");
    let rss = vm_kib(pid, "VmRSS");
    eprintln!("VmHWM {base} kB before, {peak} kB after; VmRSS {rss} kB");
    assert!(
        peak < base + 32 * 1024,
        "peak resident memory grew from {base} kB to {peak} kB"
    );
}

/// A child process whose stderr (or stdout) lines are collected; killed when dropped.
pub struct Proc {
    /// The process.
    pub child: Child,
    log: Arc<Mutex<String>>,
    /// Set when the collector has read the pipe to its end.
    drained: Arc<std::sync::atomic::AtomicBool>,
}

impl Proc {
    /// Spawns `cmd` and collects its stdout (`stdout`) or its stderr; the other stream
    /// goes to /dev/null.
    pub fn spawn(mut cmd: Command, stdout: bool) -> Proc {
        if stdout {
            cmd.stdout(Stdio::piped()).stderr(Stdio::null());
        } else {
            cmd.stderr(Stdio::piped()).stdout(Stdio::null());
        }
        let mut child = cmd.spawn().unwrap();
        let log = Arc::new(Mutex::new(String::new()));
        let l = log.clone();
        let pipe: Box<dyn std::io::Read + Send> = if stdout {
            Box::new(child.stdout.take().unwrap())
        } else {
            Box::new(child.stderr.take().unwrap())
        };
        let drained = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let d = drained.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                let mut g = l.lock().unwrap();
                g.push_str(&line);
                g.push('\n');
            }
            d.store(true, std::sync::atomic::Ordering::SeqCst);
        });
        Proc {
            child,
            log,
            drained,
        }
    }

    /// The lines collected so far.
    pub fn log(&self) -> String {
        self.log.lock().unwrap().clone()
    }

    /// Waits until the log contains `needle` (deadline `limit`).
    pub fn wait_log(&self, needle: &str, limit: Duration) {
        self.wait_log_count(needle, 1, limit);
    }

    /// Waits until the log contains `needle` `n` times (deadline `limit`).
    pub fn wait_log_count(&self, needle: &str, n: usize, limit: Duration) {
        let until = Instant::now() + limit;
        while Instant::now() < until {
            if self.log().matches(needle).count() >= n {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("the log never showed {needle:?} {n} times:\n{}", self.log());
    }

    /// What follows `needle` on the first log line that contains it.
    pub fn logged_after(&self, needle: &str) -> Option<String> {
        self.log()
            .lines()
            .find_map(|l| Some(l[l.find(needle)? + needle.len()..].to_string()))
    }

    /// Sends signal `sig` (`TERM`, `HUP`, `STOP`, ...) with kill(1); it must succeed.
    pub fn signal(&self, sig: &str) {
        let st = Command::new("kill")
            .args([&format!("-{sig}"), &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(st.success());
    }

    /// Waits for the process to end by itself (deadline `limit`, then killed and a
    /// panic); its exit code.
    pub fn wait_exit(&mut self, limit: Duration) -> Option<i32> {
        let until = Instant::now() + limit;
        loop {
            if let Some(st) = self.child.try_wait().unwrap() {
                // The process is gone but its last lines may still be in the pipe: let
                // the collector read to the end (bounded), so that `log()` has them.
                let until = Instant::now() + Duration::from_secs(5);
                while !self.drained.load(std::sync::atomic::Ordering::SeqCst)
                    && Instant::now() < until
                {
                    std::thread::sleep(Duration::from_millis(5));
                }
                return st.code();
            }
            if Instant::now() > until {
                let _ = self.child.kill();
                panic!("the process did not exit:\n{}", self.log());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGTERM and wait (deadline 20 s); the exit code.
    pub fn stop(mut self) -> Option<i32> {
        self.signal("TERM");
        self.wait_exit(Duration::from_secs(20))
    }

    /// SIGKILL and reap.
    pub fn kill9(mut self) {
        self.child.kill().unwrap();
        let _ = self.child.wait();
    }

    /// Whether the process still runs.
    pub fn alive(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The successful replies to a get on `key` (none when the get fails).
pub async fn get_replies(
    session: &zenoh::Session,
    key: &str,
    timeout: Duration,
) -> Vec<zenoh::sample::Sample> {
    let mut out = Vec::new();
    let Ok(r) = session.get(key).timeout(timeout).await else {
        return out;
    };
    while let Ok(reply) = r.recv_async().await {
        if let Ok(s) = reply.result() {
            out.push(s.clone());
        }
    }
    out
}

/// The JSON of a reply or a sample (None: not JSON).
pub fn json_of(s: &zenoh::sample::Sample) -> Option<Value> {
    serde_json::from_slice(&s.payload().to_bytes()).ok()
}

/// A zenoh client session of the daemon listening on loopback `port`.
pub async fn session_of(port: u16) -> zenoh::Session {
    spiralwatch::daemon::zenoh::client_session(&[format!("tcp/127.0.0.1:{port}")], &[])
        .await
        .unwrap()
}

/// A subscriber of `key` on `session` that parses each sample as JSON (it must be),
/// appends it to the returned list and then calls `also` with it (the list still
/// locked, so what `also` counts is in the list).
pub async fn json_collector(
    session: &zenoh::Session,
    key: &str,
    also: impl Fn(&Value) + Send + Sync + 'static,
) -> (Arc<Mutex<Vec<Value>>>, zenoh::pubsub::Subscriber<()>) {
    let list = Arc::new(Mutex::new(Vec::new()));
    let l = list.clone();
    let sub = session
        .declare_subscriber(key)
        .callback(move |s| {
            let v: Value = serde_json::from_slice(&s.payload().to_bytes()).unwrap();
            let mut list = l.lock().unwrap();
            list.push(v);
            also(&list[list.len() - 1]);
        })
        .await
        .unwrap();
    (list, sub)
}

/// Whether a liveliness token matching `key` is live now (one get of 1 s).
pub async fn live(session: &zenoh::Session, key: &str) -> bool {
    let r = session
        .liveliness()
        .get(key)
        .timeout(Duration::from_secs(1))
        .await
        .unwrap();
    r.recv_async().await.is_ok()
}

/// Waits until a liveliness token matching `key` answers (gets of 1 s each, deadline
/// `limit`); false if none did.
pub async fn wait_liveliness(session: &zenoh::Session, key: &str, limit: Duration) -> bool {
    let until = Instant::now() + limit;
    loop {
        if live(session, key).await {
            return true;
        }
        if Instant::now() > until {
            return false;
        }
    }
}

/// The trace epoch of the shared samples: 2025-12-13 00:00 UTC, ns.
pub const T0: i64 = 1_765_584_000_000_000_000;

/// An increasing spiral on B8X/B8Y of `machine` at 3000 rpm, one sample per probe every
/// `dt_s` for `duration_s` from [`T0`]: X = X0 + B exp(s t), growth 1/h, period 2 h,
/// against rotation; it crosses alert (165 um) a little before 3 h.
pub fn spiral(machine: &str, duration_s: i64, dt_s: i64) -> Vec<Sample> {
    let alpha = 1.0 / 3600.0;
    let w = -2.0 * std::f64::consts::PI / 7200.0;
    let mut out = Vec::new();
    let mut t = 0;
    while t <= duration_s {
        for (probe, rot) in [("B8X", 0.0f64), ("B8Y", 90.0f64)] {
            let ts = t as f64;
            let x0 = num_complex::Complex64::from_polar(40.0, (-30.0 - rot).to_radians());
            let b = num_complex::Complex64::from_polar(12.0, (-120.0 - rot).to_radians());
            let x = x0 + b * (num_complex::Complex64::new(alpha, w) * ts).exp();
            out.push(Sample::Vector(Vector1X {
                stamp_ns: T0 + t * 1_000_000_000,
                machine: machine.into(),
                probe: probe.into(),
                speed_rpm: 3000.0,
                amplitude_um_pp: x.norm(),
                phase_lag_deg: (-x.arg()).to_degrees(),
            }));
        }
        t += dt_s;
    }
    out
}

/// The events of the Monitor of `config` over `samples`, through JSON text.
pub fn monitor_events(config: &Path, samples: &[Sample]) -> Vec<Value> {
    let cfg = DaemonConfig::load(config, &Overrides::default()).unwrap();
    let preds = spiralwatch::config::load_predictors(&cfg).unwrap();
    let mut mon = Monitor::new(cfg.monitor.clone(), preds);
    let mut ev = Vec::new();
    for s in samples {
        mon.ingest(s, &mut ev);
    }
    ev.iter()
        .map(|e| serde_json::from_str(&serde_json::to_string(e).unwrap()).unwrap())
        .collect()
}
