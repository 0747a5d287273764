//! Modal benchmark (SPEC.md performance targets), figures as ratios measured in one run:
//! - structured modes of tg9 at 3000 rpm below 70 Hz, against the dense path on the
//!   same model and operating point (ratio, agreement, mode counts),
//! - the comparison with ROSS `run_modal` (3.4 s on the same machine class, measured
//!   outside the project; target <= 34 ms, i.e. >= 100x),
//! - a 200-speed Campbell diagram of tg9, 0..3600 rpm, below 70 Hz (target <= 2 s).
//!
//! Run: `cargo bench --bench modes` (release: the figures the targets are about), or
//! `cargo bench --profile dev --bench modes` to reuse the test build (our crate at
//! opt-level 1: about 1.6x the release times).

use std::path::Path;
use std::time::{Duration, Instant};

use spiralwatch::model::RotorModel;
use spiralwatch::sample::rpm_to_rad_s;
use spiralwatch::solve::OperatingPoint;
use spiralwatch::solve::campbell::{campbell, chunks_for};
use spiralwatch::solve::modal::ModalSolver;
use spiralwatch::solve::modes::{Method, dense_band, modes_with};

/// ROSS `run_modal` on tg9 (dense), seconds, from issue 13.
const ROSS_RUN_MODAL_S: f64 = 3.4;

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn main() {
    let model = RotorModel::load(Path::new("config/models/tg9.toml")).expect("tg9 model");
    let op = OperatingPoint {
        speed_rad_s: rpm_to_rad_s(3000.0),
        oil_c: Some(45.0),
    };
    let max_hz = 70.0;
    // Structured: the whole search (count, find, polish, shapes) from nothing, each run
    // on a fresh solver, so that nothing carries over.
    let mut times = Vec::new();
    let mut evals = 0;
    let mut structured = Vec::new();
    for _ in 0..15 {
        let t = Instant::now();
        let mut s = ModalSolver::new(model.clone());
        let set = s.solve(&op, max_hz).expect("structured modes");
        times.push(t.elapsed());
        evals = set.evaluations;
        structured = set.eigenvalues;
    }
    let t_struct = median(times);
    // The same on one thread (the default splits a solve over two where there are
    // two cores: seeds beside the real-axis scan, the count's top edge in halves).
    let mut times1 = Vec::new();
    for _ in 0..15 {
        let t = Instant::now();
        let mut s = ModalSolver::new(model.clone());
        s.set_parallel(false);
        s.solve(&op, max_hz).expect("structured modes");
        times1.push(t.elapsed());
    }
    let t_struct1 = median(times1);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    // The whole `modes` library call (what the command does), structured.
    let t = Instant::now();
    let list = modes_with(&model, &op, false, max_hz, Method::Structured).expect("modes");
    let t_call = t.elapsed();
    // Dense reference: eigenvalues of the 1894-state first-order system.
    let mut dtimes = Vec::new();
    let mut dense = Vec::new();
    for _ in 0..3 {
        let t = Instant::now();
        dense = dense_band(&model, &op, max_hz).expect("dense modes");
        dtimes.push(t.elapsed());
    }
    let t_dense = median(dtimes);
    let mut worst: f64 = 0.0;
    for l in &structured {
        let d = dense
            .iter()
            .map(|x| (x - l).norm() / x.norm())
            .fold(f64::INFINITY, f64::min);
        worst = worst.max(d);
    }
    let heavy = list.iter().filter(|m| m.damping_ratio > 0.9).count();
    println!("tg9 at 3000 rpm, oil 45 degC, modes below {max_hz} Hz:");
    println!(
        "  structured: {:>10.3} ms ({} modes counted and found, {} of them with damping ratio > 0.9; {} det Z evaluations, {:.2} us of wall time each)",
        t_struct.as_secs_f64() * 1e3,
        structured.len(),
        heavy,
        evals,
        t_struct.as_secs_f64() * 1e6 / evals as f64
    );
    println!(
        "  structured on one thread: {:.3} ms ({cores} cores here; the figure above uses {})",
        t_struct1.as_secs_f64() * 1e3,
        if cores >= 2 {
            "two threads"
        } else {
            "one thread"
        }
    );
    println!(
        "  modes() call incl. model setup: {:.3} ms",
        t_call.as_secs_f64() * 1e3
    );
    println!(
        "  dense:      {:>10.3} ms ({} modes)",
        t_dense.as_secs_f64() * 1e3,
        dense.len()
    );
    println!(
        "  ratio dense / structured: {:.1}x; largest relative difference {worst:.2e}; counts {}",
        t_dense.as_secs_f64() / t_struct.as_secs_f64(),
        if dense.len() == structured.len() {
            "equal"
        } else {
            "DIFFER"
        }
    );
    println!(
        "  vs ROSS run_modal {ROSS_RUN_MODAL_S} s: {:.0}x (target >= 100x, i.e. <= 34 ms: {})",
        ROSS_RUN_MODAL_S / t_struct.as_secs_f64(),
        if t_struct.as_secs_f64() <= 0.034 {
            "met"
        } else {
            "NOT met"
        }
    );
    let speeds: Vec<f64> = (0..200)
        .map(|i| rpm_to_rad_s(3600.0 * i as f64 / 199.0))
        .collect();
    let t = Instant::now();
    let c = campbell(model.clone(), &speeds, Some(45.0), max_hz).expect("campbell");
    let t_c = t.elapsed();
    println!(
        "Campbell diagram of tg9, 200 speeds 0..3600 rpm, below {max_hz} Hz, on {} threads: {:.3} s ({} tracks, {}..{} modes per speed, {} crossings with 1X, {} critical; {} det Z evaluations) (target <= 2 s: {})",
        chunks_for(speeds.len()),
        t_c.as_secs_f64(),
        c.tracks.len(),
        c.counts.iter().min().unwrap_or(&0),
        c.counts.iter().max().unwrap_or(&0),
        c.crossings.len(),
        c.crossings.iter().filter(|x| x.critical).count(),
        c.evaluations,
        if t_c.as_secs_f64() <= 2.0 {
            "met"
        } else {
            "NOT met"
        }
    );
    println!(
        "  vs {} dense solves at the dense time above: {:.1}x",
        speeds.len(),
        speeds.len() as f64 * t_dense.as_secs_f64() / t_c.as_secs_f64()
    );
}
