//! Historical-log benchmark: replays at the scale of a plant historian, each case
//! beside the raw MCAP read of the same file in the same run (the baseline: every
//! message record decompressed, nothing decoded).
//!
//! - `year`: one machine-year of one-minute samples of two probes (525 600 samples per
//!   probe, 1.05 M in all, plus oil state every 10 min), one MCAP file, zstd chunks:
//!   target <= 5 s on one core;
//! - `fleet`: 20 machines x 30 days of 10 s samples, two probes each (10.4 M samples),
//!   one file per machine, replayed with `--threads 1` and `--threads 2`: target a
//!   speed-up >= 1.7 on two cores, events identical;
//! - `day16`: the 24 h / 16 probe / 1 Hz case of `benches/replay.rs`, one core.
//!
//! The data: a steady 1X vector with a daily load cycle (the vector moves 6 um pp along
//! a line and back), 0.4 um pp noise, and once a month a slow increasing spiral over
//! 8 h that then decays (so every case has real evaluations to do, not only quiet ones).
//!
//! `cargo bench --locked --bench history` (`-- --quick` for a tenth of each case;
//! `-- year`, `-- fleet`, `-- day16` for one case).

use std::path::{Path, PathBuf};
use std::time::Instant;

use num_complex::Complex64;
use spiralwatch::io::payload::Encoding;
use spiralwatch::io::trace::{TraceReader, TraceWriter};
use spiralwatch::replay::{Threads, model_free, replay_with};
use spiralwatch::sample::{OilState, Phasor, Sample, Vector1X};

/// The measuring helpers shared by the benches (the raw-read baseline, best of N).
mod shared;
use shared::{Noise, best, raw_read};

/// 2026-01-01T00:00:00Z, ns.
const T0: i64 = 1_767_225_600_000_000_000;

/// The 1X vector of probe `p` of machine `m` at `t` s after T0, um pp (noise-free).
fn vector(m: usize, p: usize, t: f64) -> Complex64 {
    let day = 86_400.0;
    let x0 = Phasor::from_lag(
        35.0 + 3.0 * m as f64,
        40.0 + 90.0 * p as f64 + 7.0 * m as f64,
    )
    .0;
    // Daily load cycle: along a line, 6 um pp peak to peak.
    let load = Complex64::from_polar(3.0, 1.0 + p as f64) * (std::f64::consts::TAU * t / day).sin();
    // Monthly spiral episode: 8 h of growth (40 min a turn, e-folding 3 h), then decay.
    let month = 30.0 * day;
    let tm = t % month - (10.0 + m as f64 % 7.0) * day;
    let spiral = if (0.0..16.0 * 3600.0).contains(&tm) {
        let grow = tm.min(8.0 * 3600.0);
        let decay = (tm - 8.0 * 3600.0).max(0.0);
        let r = 3.0 * (grow / 10_800.0 - decay / 5_400.0).exp();
        Complex64::from_polar(r, -std::f64::consts::TAU * tm / 2400.0 + p as f64)
    } else {
        Complex64::new(0.0, 0.0)
    };
    x0 + load + spiral
}

/// Writes `probes` probes of machine `m` every `dt` s for `days`, plus oil state every
/// 10 min; returns the 1X sample count.
fn write_machine(path: &Path, m: usize, probes: usize, dt: f64, days: f64) -> u64 {
    let mut w = TraceWriter::create(path, Encoding::Cdr).expect("bench trace");
    let mut noise = Noise(0x9e37_79b9_7f4a_7c15 ^ (m as u64 + 1));
    let n = (days * 86_400.0 / dt) as i64;
    let step_ns = (dt * 1e9) as i64;
    let machine = format!("tg{}", m + 1);
    let names: Vec<String> = (0..probes)
        .map(|p| format!("B{}{}", p / 2 + 1, if p % 2 == 0 { 'X' } else { 'Y' }))
        .collect();
    let oil_every = ((600.0 / dt).round() as i64).max(1);
    let mut count = 0;
    for k in 0..n {
        let t = k as f64 * dt;
        let stamp = T0 + k * step_ns;
        for (p, name) in names.iter().enumerate() {
            let x = vector(m, p, t) + Complex64::new(0.4 * noise.next(), 0.4 * noise.next());
            let ph = Phasor(x);
            w.write(&Sample::Vector(Vector1X {
                stamp_ns: stamp,
                machine: machine.clone(),
                probe: name.clone(),
                speed_rpm: 3000.0 + noise.next(),
                amplitude_um_pp: ph.amplitude(),
                phase_lag_deg: ph.lag_deg(),
            }))
            .expect("write");
            count += 1;
        }
        if k % oil_every == 0 {
            w.write(&Sample::Oil(OilState {
                stamp_ns: stamp,
                machine: machine.clone(),
                bearing: "B1".into(),
                inlet_temperature_c: 45.0 + 0.05 * noise.next(),
                flow_l_min: f64::NAN,
            }))
            .expect("write");
        }
    }
    w.finish().expect("finish");
    count
}

/// One replay of `paths` on one core; (samples, events, bytes of event output).
fn replay_one(paths: &[PathBuf]) -> (u64, u64, Vec<u8>) {
    let mut r = TraceReader::open(paths).expect("open");
    let mut out = Vec::new();
    let (sum, mon) = replay_with(
        model_free(),
        &mut r,
        &mut out,
        None,
        |_, _| {},
        Threads::One,
    )
    .expect("replay");
    let fits: u64 = mon.counters().machines.values().map(|c| c.fits).sum();
    println!("  ({fits} refits)");
    (sum.samples, sum.events, out)
}

/// The fleet replay: one core (`--threads 1`) or the machines spread over `threads`
/// Monitor threads.
fn replay_threads(paths: &[PathBuf], threads: usize) -> (u64, u64, Vec<u8>) {
    let mut r = TraceReader::open(paths).expect("open");
    let mut out = Vec::new();
    let mode = if threads <= 1 {
        Threads::One
    } else {
        Threads::Machines(threads)
    };
    let (sum, _) =
        replay_with(model_free(), &mut r, &mut out, None, |_, _| {}, mode).expect("replay");
    (sum.samples, sum.events, out)
}

fn verdict(ok: bool) -> &'static str {
    if ok { "met" } else { "NOT met" }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let quick = args.iter().any(|a| a == "--quick");
    let scale = if quick { 0.1 } else { 1.0 };
    let only: Vec<&str> = args
        .iter()
        .map(String::as_str)
        .filter(|a| ["year", "fleet", "day16"].contains(a))
        .collect();
    let want = |c: &str| only.is_empty() || only.contains(&c);
    let tmp = tempfile::tempdir().expect("tempdir");
    let keep = std::env::var_os("SPIRALWATCH_BENCH_DIR").map(PathBuf::from);
    let dir = keep.unwrap_or_else(|| tmp.path().to_path_buf());
    std::fs::create_dir_all(&dir).expect("bench dir");
    println!(
        "historical-log benchmark{}",
        if quick {
            " (quick: a tenth of each case)"
        } else {
            ""
        }
    );

    if want("year") {
        let days = 365.0 * scale;
        let path = dir.join("year.mcap");
        let t = Instant::now();
        let n = write_machine(&path, 0, 2, 60.0, days);
        let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
        println!(
            "\n[year] {days:.0} days of one-minute samples, 2 probes: {n} 1X samples, {:.1} MB, written in {:.1} s",
            size as f64 / 1e6,
            t.elapsed().as_secs_f64()
        );
        let paths = vec![path];
        let (t_raw, msgs) = best(3, || raw_read(&paths));
        let (t_rep, (samples, events, _)) = best(2, || replay_one(&paths));
        let target = 5.0 * scale;
        println!(
            "  raw MCAP read (baseline): {t_raw:.3} s ({:.0} messages/s)",
            msgs as f64 / t_raw
        );
        println!(
            "  replay on one core:       {t_rep:.3} s ({:.0} samples/s, {:.1}x the raw read's time); {events} events; target <= {target:.1} s [{}]",
            samples as f64 / t_rep,
            t_rep / t_raw,
            verdict(t_rep <= target)
        );
    }

    if want("fleet") {
        let days = 30.0 * scale;
        let machines = 20;
        let t = Instant::now();
        let mut paths = Vec::new();
        let mut n = 0;
        for m in 0..machines {
            let path = dir.join(format!("fleet_{m:02}.mcap"));
            n += write_machine(&path, m, 2, 10.0, days);
            paths.push(path);
        }
        println!(
            "\n[fleet] {machines} machines x {days:.0} days of 10 s samples, 2 probes: {n} 1X samples in {machines} files, written in {:.1} s",
            t.elapsed().as_secs_f64()
        );
        let (t_raw, msgs) = best(2, || raw_read(&paths));
        let (t1, (s1, e1, out1)) = best(2, || replay_threads(&paths, 1));
        let (t2, (s2, e2, out2)) = best(2, || replay_threads(&paths, 2));
        println!(
            "  raw MCAP read (baseline): {t_raw:.3} s ({:.0} messages/s)",
            msgs as f64 / t_raw
        );
        println!(
            "  replay --threads 1:       {t1:.3} s ({:.0} samples/s, {:.1}x raw); {e1} events",
            s1 as f64 / t1,
            t1 / t_raw
        );
        println!(
            "  replay --threads 2:       {t2:.3} s ({:.0} samples/s); speed-up {:.2}, target >= 1.7 [{}]; events identical: {}",
            s2 as f64 / t2,
            t1 / t2,
            verdict(t1 / t2 >= 1.7),
            (s1, e1, &out1) == (s2, e2, &out2)
        );
    }

    if want("day16") {
        let hours = 24.0 * scale;
        let path = dir.join("day16.mcap");
        let n = write_machine(&path, 0, 16, 1.0, hours / 24.0);
        println!("\n[day16] {hours:.0} h of 1 Hz samples, 16 probes: {n} 1X samples");
        let paths = vec![path];
        let (t_raw, msgs) = best(3, || raw_read(&paths));
        let (t_rep, (samples, events, _)) = best(2, || replay_one(&paths));
        println!(
            "  raw MCAP read (baseline): {t_raw:.3} s ({:.0} messages/s)",
            msgs as f64 / t_raw
        );
        println!(
            "  replay on one core:       {t_rep:.3} s ({:.0} samples/s, {:.2} of the raw rate); {events} events",
            samples as f64 / t_rep,
            (samples as f64 / t_rep) / (msgs as f64 / t_raw)
        );
    }
}
