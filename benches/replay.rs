//! Replay benchmark (issue 4 acceptance; SPEC.md performance targets).
//!
//! Makes a 24 h, 16-probe, 1 Hz trace (1.38 million 1X samples, plus oil state each
//! minute) in both encodings, then measures in the same run, on one core:
//! - the raw MCAP read rate: the `mcap` crate's streaming reader handing over every
//!   message record (decompressed, not decoded) — the baseline;
//! - `TraceReader`: read, decode, validate, order;
//! - `replay`: all of that plus the Monitor (model-free), events serialised to a sink,
//!   on one core (the target's terms) and with the reader on a second thread (the
//!   command's default);
//! - the Monitor alone over samples already in memory (where the time goes);
//!
//! and prints replay throughput (target >= 1e6 samples/s on one core) and its ratio to
//! the raw rate (target >= 0.20). Peak memory of a replay of that trace is measured in a child
//! process (VmHWM), beside a child that only starts up.
//!
//! `cargo bench --bench replay` (add `-- --quick` for a 2 h trace).

use std::path::{Path, PathBuf};
use std::time::Instant;

use spiralwatch::io::payload::Encoding;
use spiralwatch::io::trace::{TraceReader, TraceWriter};
use spiralwatch::replay::{Threads, model_free, replay_with};
use spiralwatch::sample::{OilState, Phasor, Sample, Vector1X};

/// The measuring helpers shared by the benches (the raw-read baseline, best of N).
mod shared;
use shared::{Noise, best, raw_read};

const T0: i64 = 1_765_584_000_000_000_000;
const PROBES: usize = 16;

/// 16 probes of one machine at 1 Hz: a slow spiral on each (period 2 h, growth time
/// constant 6 h, decaying after 12 h so amplitudes stay credible), noise 0.5 um.
fn write_trace(path: &Path, enc: Encoding, hours: f64) -> u64 {
    let mut w = TraceWriter::create(path, enc).expect("bench trace");
    let mut noise = Noise(0x9e3779b97f4a7c15);
    let n = (hours * 3600.0) as i64;
    let mut count = 0;
    let s = num_complex::Complex64::new(1.0 / (6.0 * 3600.0), -2.0 * std::f64::consts::PI / 7200.0);
    for k in 0..n {
        let t = k as f64;
        let tt = if t < 43_200.0 { t } else { 86_400.0 - t };
        for p in 0..PROBES {
            let x0 = Phasor::from_lag(30.0 + p as f64, 40.0 + 20.0 * p as f64).0;
            let b = Phasor::from_lag(8.0, 100.0 + 20.0 * p as f64).0;
            let x =
                x0 + b * (s * tt).exp() + num_complex::Complex64::new(noise.next(), noise.next());
            let ph = Phasor(x);
            w.write(&Sample::Vector(Vector1X {
                stamp_ns: T0 + k * 1_000_000_000,
                machine: "tg1".into(),
                probe: format!("B{}{}", p / 2 + 1, if p % 2 == 0 { 'X' } else { 'Y' }),
                speed_rpm: 3000.0 + noise.next(),
                amplitude_um_pp: ph.amplitude(),
                phase_lag_deg: ph.lag_deg(),
            }))
            .expect("write");
            count += 1;
        }
        if k % 60 == 0 {
            w.write(&Sample::Oil(OilState {
                stamp_ns: T0 + k * 1_000_000_000,
                machine: "tg1".into(),
                bearing: "B8".into(),
                inlet_temperature_c: 45.0,
                flow_l_min: f64::NAN,
            }))
            .expect("write");
        }
    }
    w.finish().expect("finish");
    count
}

fn read_decode(path: &Path) -> u64 {
    let mut r = TraceReader::open(&[path.to_path_buf()]).expect("open");
    let mut n = 0;
    while let Some(item) = r.next_item() {
        std::hint::black_box(&item);
        n += item.is_ok() as u64;
    }
    n
}

/// Every sample of the trace decoded into memory (for the Monitor-alone timing).
fn decoded(path: &Path) -> Vec<Sample> {
    let mut r = TraceReader::open(&[path.to_path_buf()]).expect("open");
    let mut v = Vec::new();
    while let Some(item) = r.next_item() {
        if let Ok(s) = item {
            v.push(s);
        }
    }
    v
}

/// The Monitor alone (model-free) over samples already in memory: the replay's
/// Monitor thread without the hand-over.
fn monitor_only(samples: &[Sample]) -> u64 {
    let setup = model_free();
    let mut m = spiralwatch::monitor::Monitor::new(setup.config, setup.predictors);
    let mut out = Vec::new();
    let mut events = 0u64;
    for s in samples {
        m.ingest(s, &mut out);
        events += out.len() as u64;
        out.clear();
    }
    events
}

fn do_replay(path: &Path, threads: Threads) -> (u64, u64) {
    let mut r = TraceReader::open(&[path.to_path_buf()]).expect("open");
    let mut sink = std::io::sink();
    let (sum, _) =
        replay_with(model_free(), &mut r, &mut sink, None, |_, _| {}, threads).expect("replay");
    (sum.samples, sum.events)
}

fn vm_hwm_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn child(mode: &str, path: &Path) -> Option<u64> {
    let exe = std::env::current_exe().ok()?;
    let out = std::process::Command::new(exe)
        .env("SPIRALWATCH_BENCH_CHILD", mode)
        .env("SPIRALWATCH_BENCH_TRACE", path)
        .output()
        .ok()?;
    String::from_utf8_lossy(&out.stdout).trim().parse().ok()
}

fn main() {
    if let Ok(mode) = std::env::var("SPIRALWATCH_BENCH_CHILD") {
        let path = PathBuf::from(std::env::var("SPIRALWATCH_BENCH_TRACE").unwrap_or_default());
        if mode == "replay" {
            std::hint::black_box(do_replay(&path, Threads::Two));
        }
        if mode == "read" {
            for _ in 0..10 {
                std::hint::black_box(read_decode(&path));
            }
        }
        if mode == "monitor" {
            // For profiling: `SPIRALWATCH_BENCH_CHILD=monitor SPIRALWATCH_BENCH_TRACE=F`.
            let samples = decoded(&path);
            for _ in 0..10 {
                std::hint::black_box(monitor_only(&samples));
            }
        }
        println!("{}", vm_hwm_kib().unwrap_or(0));
        return;
    }
    let quick = std::env::args().any(|a| a == "--quick");
    let hours = if quick { 2.0 } else { 24.0 };
    let reps = if quick { 1 } else { 3 };
    let tmp = tempfile::tempdir().expect("tempdir");
    // SPIRALWATCH_BENCH_DIR keeps the traces (for profiling the child modes).
    let keep = std::env::var_os("SPIRALWATCH_BENCH_DIR").map(PathBuf::from);
    let dir_path = keep.unwrap_or_else(|| tmp.path().to_path_buf());
    println!(
        "replay benchmark: {hours} h, {PROBES} probes, 1 Hz (plus oil state each minute), best of {reps}"
    );
    for enc in [Encoding::Cdr, Encoding::Json] {
        let path = dir_path.join(format!("bench_{}.mcap", enc.mcap_name()));
        let t = Instant::now();
        let vectors = write_trace(&path, enc, hours);
        let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        println!(
            "\n[{}] trace: {vectors} 1X samples, {:.1} MB, written in {:.2} s",
            enc.mcap_name(),
            size as f64 / 1e6,
            t.elapsed().as_secs_f64()
        );
        let (t_raw, messages) = best(reps, || raw_read(&[&path]));
        let (t_read, samples) = best(reps, || read_decode(&path));
        let (t_rep, (replayed, events)) = best(reps, || do_replay(&path, Threads::Two));
        let (t_one, (replayed_one, _)) = best(reps, || do_replay(&path, Threads::One));
        let one_rate = replayed_one as f64 / t_one;
        let in_memory = decoded(&path);
        let (t_mon, _) = best(reps, || monitor_only(&in_memory));
        let mon_rate = in_memory.len() as f64 / t_mon;
        drop(in_memory);
        let raw_rate = messages as f64 / t_raw;
        let read_rate = samples as f64 / t_read;
        let rep_rate = replayed as f64 / t_rep;
        println!(
            "  raw MCAP read (baseline):  {:>12.0} messages/s  ({messages} in {t_raw:.3} s)",
            raw_rate
        );
        println!(
            "  read + decode + validate:  {:>12.0} samples/s   ({:.2} of raw)",
            read_rate,
            read_rate / raw_rate
        );
        let verdict = |ok: bool| if ok { "met" } else { "NOT met" };
        println!(
            "  replay on one core:        {:>12.0} samples/s   ({:.2} of raw; target >= 0.20) [{}], target >= 1e6/s [{}]",
            one_rate,
            one_rate / raw_rate,
            verdict(one_rate / raw_rate >= 0.2),
            verdict(one_rate >= 1e6),
        );
        println!(
            "  replay, reader on a 2nd thread (the default): {:>8.0} samples/s ({:.2} of raw); {events} events",
            rep_rate,
            rep_rate / raw_rate,
        );
        println!(
            "  Monitor alone (samples already in memory): {:>8.0} samples/s ({:.0} ns per sample)",
            mon_rate,
            1e9 / mon_rate
        );
        if enc == Encoding::Cdr {
            match (child("idle", &path), child("replay", &path)) {
                (Some(idle), Some(rep)) => println!(
                    "  peak memory (VmHWM) of a replay of this trace: {:.1} MiB; a process that only starts: {:.1} MiB; difference {:.1} MiB for a {:.0} MB trace",
                    rep as f64 / 1024.0,
                    idle as f64 / 1024.0,
                    (rep as f64 - idle as f64) / 1024.0,
                    size as f64 / 1e6
                ),
                _ => println!("  peak memory: not measured (no /proc/self/status)"),
            }
        }
    }
}
