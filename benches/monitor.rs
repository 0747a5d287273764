//! Monitor benchmark (SPEC.md "Performance targets"): samples/s through the Monitor
//! and bytes of state per probe per hour of fit window.
//!
//! Run: `cargo bench --bench monitor` (or `cargo bench --profile dev --bench monitor`
//! to reuse the shared debug build). Figures are printed beside their targets and as
//! ratios to a baseline measured in the same run: the bare cost of turning the same
//! samples into phasors and summing them, the least any consumer of the samples pays.
//! On a shared machine the speed of the host drifts by tens of percent within
//! seconds, so the ratio is taken pair by pair: each of `SPIRALWATCH_BENCH_REPS`
//! (default 5) Monitor runs is paired with the best of two baseline runs just before
//! it and two just after, and the ratio printed is the median of the pairs' ratios
//! (the other figures are the best of the runs: the one least disturbed).

use std::collections::HashMap;
use std::hint::black_box;

mod shared;

use num_complex::Complex64;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use spiralwatch::monitor::Monitor;
use spiralwatch::monitor::config::{MachineConfig, MonitorConfig};
use spiralwatch::sample::{Phasor, Sample, Vector1X};

const T0: i64 = 1_765_584_000_000_000_000;

fn machine(window_s: f64) -> MachineConfig {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/machines/tg9.toml");
    let text = std::fs::read_to_string(path).expect("tg9 machine file");
    let mut cfg = MachineConfig::from_toml_str(&text, path).expect("valid tg9 machine file");
    cfg.model = None;
    cfg.hot_spots.clear();
    cfg.fit.window_s = window_s;
    cfg
}

/// 18 probes at 1 Hz: a slow spiral (period 40 min, e-folding 6 h) with noise.
fn samples(cfg: &MachineConfig, hours: f64) -> Vec<Sample> {
    let mut rng = StdRng::seed_from_u64(1);
    let s = Complex64::new(1.0 / 21600.0, -std::f64::consts::TAU / 2400.0);
    let mut out = Vec::new();
    let secs = (hours * 3600.0) as i64;
    for k in 0..secs {
        let t = k as f64;
        let spiral = (s * t).exp();
        for (i, p) in cfg.probes.iter().enumerate() {
            let x = Complex64::from_polar(40.0, 0.3 * i as f64)
                + Complex64::from_polar(5.0, 0.5 * i as f64) * spiral
                + Complex64::new(rng.random_range(-2.0..2.0), rng.random_range(-2.0..2.0));
            out.push(Sample::Vector(Vector1X {
                stamp_ns: T0 + k * 1_000_000_000 + i as i64 * 1000,
                machine: cfg.machine.clone(),
                probe: p.id.clone(),
                speed_rpm: 3000.0 + rng.random_range(-1.0..1.0),
                amplitude_um_pp: x.norm(),
                phase_lag_deg: -x.arg().to_degrees(),
            }));
        }
    }
    out
}

/// Samples/s of the bare phasor loop, best of `reps`.
fn baseline(samples: &[Sample], reps: usize) -> f64 {
    let (secs, _) = shared::best(reps, || {
        let mut acc = Complex64::new(0.0, 0.0);
        for s in samples {
            if let Sample::Vector(v) = black_box(s) {
                acc += Phasor::from_lag(v.amplitude_um_pp, v.phase_lag_deg).0;
            }
        }
        black_box(acc)
    });
    samples.len() as f64 / secs
}

/// The samples through a fresh Monitor: the Monitor and the number of events.
fn feed(cfg: &MachineConfig, samples: &[Sample]) -> (Monitor, usize) {
    let mut mon = Monitor::new(
        MonitorConfig::new(vec![cfg.clone()]).unwrap(),
        HashMap::new(),
    );
    let mut out = Vec::new();
    let mut events = 0;
    for s in samples {
        mon.ingest(s, &mut out);
        events += out.len();
        out.clear();
    }
    (mon, events)
}

/// Samples/s through a fresh Monitor, best of `reps`; the Monitor and events of the
/// last run.
fn run(cfg: &MachineConfig, samples: &[Sample], reps: usize) -> (f64, Monitor, usize) {
    let (secs, (mon, events)) = shared::best(reps, || feed(cfg, samples));
    (samples.len() as f64 / secs, mon, events)
}

/// `reps` Monitor runs, each between two baseline measurements (best of 2 runs each):
/// the best Monitor rate, samples/s, the median of the runs' ratios to the faster
/// baseline beside them, that baseline's best rate, and the last run's Monitor and
/// events.
fn paired(cfg: &MachineConfig, samples: &[Sample], reps: usize) -> (f64, f64, f64, Monitor, usize) {
    let mut ratios = Vec::new();
    let (mut best_rate, mut best_base) = (0.0f64, 0.0f64);
    let mut last = None;
    let mut before = baseline(samples, 2);
    for _ in 0..reps.max(1) {
        let (rate, mon, events) = run(cfg, samples, 1);
        let after = baseline(samples, 2);
        let base = before.max(after);
        ratios.push(rate / base);
        best_rate = best_rate.max(rate);
        best_base = best_base.max(base);
        last = Some((mon, events));
        before = after;
    }
    let (mon, events) = last.expect("at least one run");
    (
        best_rate,
        shared::pct(&mut ratios, 0.5),
        best_base,
        mon,
        events,
    )
}

fn main() {
    let hours = 24.0;
    let reps: usize = std::env::var("SPIRALWATCH_BENCH_REPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(5);
    println!("spiralwatch monitor benchmark: tg9 machine, 18 probes at 1 Hz, {hours} h of trace");
    for window_h in [2.0, 24.0] {
        let cfg = machine(window_h * 3600.0);
        let data = samples(&cfg, hours);
        let (rate, ratio, base, mon, events) = paired(&cfg, &data, reps);
        let fits = mon.counters().machines[&cfg.machine].fits;
        let bytes: Vec<usize> = cfg
            .probes
            .iter()
            .map(|p| mon.probe_state_bytes(&cfg.machine, &p.id).unwrap())
            .collect();
        let max_bytes = *bytes.iter().max().unwrap() as f64;
        let mut no_fit = cfg.clone();
        no_fit.fit.refit_interval_s = 1e9;
        let (rate_ingest, _, _) = run(&no_fit, &data, reps);
        println!("fit window {window_h} h:");
        println!(
            "  throughput      {:>12.0} samples/s   target >= 1e6/s: {:.2}x target; {:.3}x the bare phasor loop (median of {reps} pairs; best loop {:.0}/s)",
            rate,
            rate / 1e6,
            ratio,
            base
        );
        println!(
            "  per sample      {:>12.1} ns (refits: {fits}, events: {events}); without refits {:.1} ns, so {:.0} us per refit",
            1e9 / rate,
            1e9 / rate_ingest,
            (1.0 / rate - 1.0 / rate_ingest) * data.len() as f64 / fits as f64 * 1e6
        );
        println!(
            "  state per probe {:>12.0} B = {:.0} B per hour of window   target <= 1024 B/h: {:.2}x the limit",
            max_bytes,
            max_bytes / window_h,
            max_bytes / window_h / 1024.0
        );
    }
}
