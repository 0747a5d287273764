//! Historical logs at scale: `replay --threads N` gives the events of one thread, byte
//! for byte, and the evaluation schedule is stated in trace time, so the same spiral
//! sampled every 10 s and every 60 s changes level at the same times (within one
//! evaluation interval where the evidence is the same; see the test for what still
//! differs).

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use spiralwatch::config::{Files, load_machine};
use spiralwatch::io::payload::Encoding;
use spiralwatch::io::trace::{TraceReader, TraceWriter};
use spiralwatch::model::RotorModel;
use spiralwatch::monitor::Monitor;
use spiralwatch::monitor::config::MachineConfig;
use spiralwatch::monitor::event::{EventKind, Level};
use spiralwatch::replay::{ReplaySummary, Threads, model_free, replay_with};
use spiralwatch::sample::Sample;
use spiralwatch::sim::catalog::{Magnitude, QuietKind, SpiralKind, quiet, spiral};
use spiralwatch::sim::simulate_samples;

fn tg9() -> &'static (MachineConfig, Arc<RotorModel>) {
    static M: OnceLock<(MachineConfig, Arc<RotorModel>)> = OnceLock::new();
    M.get_or_init(|| {
        let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/machines/tg9.toml");
        let m = load_machine(Files::Disk, &p).unwrap();
        (m.config, m.model.unwrap())
    })
}

/// The samples of a scenario under another machine id.
fn as_machine(samples: Vec<Sample>, id: &str) -> Vec<Sample> {
    samples
        .into_iter()
        .map(|mut s| {
            match &mut s {
                Sample::Vector(v) => v.machine = id.to_string(),
                Sample::Oil(o) => o.machine = id.to_string(),
            }
            s
        })
        .collect()
}

fn replay_file(path: &std::path::Path, threads: Threads) -> (ReplaySummary, Vec<u8>) {
    let mut r = TraceReader::open(&[path.to_path_buf()]).unwrap();
    let mut out = Vec::new();
    let (sum, _) = replay_with(model_free(), &mut r, &mut out, None, |_, _| {}, threads).unwrap();
    (sum, out)
}

#[test]
fn machines_spread_over_threads_give_the_events_of_one_thread() {
    let (machine, model) = tg9();
    // Four machines in one trace: a spiral, a load-step machine, a machine with a
    // frozen probe and a steady one; plus a few broken samples.
    let mut all: Vec<Sample> = Vec::new();
    let scenarios = [
        ("tgA", spiral(SpiralKind::Increasing, 11)),
        ("tgB", quiet(QuietKind::LoadSteps, Magnitude::High, 11)),
        ("tgC", quiet(QuietKind::FrozenProbe, Magnitude::Mid, 12)),
        ("tgD", quiet(QuietKind::Steady, Magnitude::Low, 12)),
    ];
    for (id, sc) in scenarios {
        let t = simulate_samples(machine, model.clone(), &sc).unwrap();
        all.extend(as_machine(t.samples, id));
    }
    for (k, s) in all.iter_mut().enumerate() {
        if k % 997 == 0
            && let Sample::Vector(v) = s
        {
            v.amplitude_um_pp = f64::NAN;
        }
    }
    all.sort_by_key(|s| s.stamp_ns());
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fleet.mcap");
    let mut w = TraceWriter::create(&path, Encoding::Cdr).unwrap();
    for s in &all {
        w.write(s).unwrap();
    }
    w.finish().unwrap();

    let (one, out1) = replay_file(&path, Threads::One);
    assert!(one.events > 0, "the fleet trace gives events");
    assert!(
        one.highest_level >= Some(Level::Warning),
        "the spiral machine warns"
    );
    assert!(
        one.rejected.values().sum::<u64>() > 0,
        "the broken samples are rejected"
    );
    for n in [2, 3, 5] {
        let (sum, out) = replay_file(&path, Threads::Machines(n));
        assert!(
            out == out1,
            "--threads {n}: the events differ from one thread's"
        );
        assert_eq!(sum.events, one.events, "--threads {n}");
        assert_eq!(sum.samples, one.samples, "--threads {n}");
        assert_eq!(sum.rejected, one.rejected, "--threads {n}");
        assert_eq!(
            format!("{:?}", sum.machines),
            format!("{:?}", one.machines),
            "--threads {n}"
        );
    }
}

/// Level changes (time after the first sample, s; level) of the increasing B8 spiral
/// sampled every `dt` s at low noise, model-free.
fn level_changes(dt: f64) -> Vec<(f64, Level)> {
    let (machine, model) = tg9();
    let mut sc = spiral(SpiralKind::Increasing, 11);
    sc.sample_interval_s = dt;
    sc.noise.sigma_um_pp = 0.1;
    let t = simulate_samples(machine, model.clone(), &sc).unwrap();
    let setup = model_free();
    let mut mon = Monitor::new(setup.config, setup.predictors);
    let t0 = t.samples[0].stamp_ns();
    let mut out = Vec::new();
    let mut changes = Vec::new();
    let mut level = Level::Normal;
    for s in &t.samples {
        mon.ingest(s, &mut out);
        for e in out.drain(..) {
            if e.kind == EventKind::Spiral && e.level != level {
                level = e.level;
                changes.push(((e.stamp_ns - t0) as f64 * 1e-9, e.level));
            }
        }
    }
    changes
}

#[test]
fn the_same_spiral_at_10_s_and_60_s_sampling_changes_level_at_the_same_times() {
    let fine = level_changes(10.0);
    let coarse = level_changes(60.0);
    println!("10 s: {fine:?}\n60 s: {coarse:?}");
    assert!(
        fine.iter().any(|c| c.1 >= Level::Warning),
        "the spiral warns: {fine:?} vs {coarse:?}"
    );
    let levels = |v: &[(f64, Level)]| v.iter().map(|c| c.1).collect::<Vec<_>>();
    assert_eq!(
        levels(&fine),
        levels(&coarse),
        "the same level changes at 10 s and 60 s sampling: {fine:?} vs {coarse:?}"
    );
    // The evaluations fall on the same 60 s grid at both densities, and the rotation
    // and growth tests take the rates one standard deviation to the cautious side,
    // so a sparse window's scatter does not decide sooner. Measured: watch 1020 s at
    // both, warning 1620 s and 1680 s, alarm 11700 s at both.
    for (a, b) in fine.iter().zip(&coarse) {
        assert!(
            (a.0 - b.0).abs() <= 60.0,
            "{:?} at {:.0} s (10 s sampling) and {:.0} s (60 s sampling)",
            a.1,
            a.0,
            b.0
        );
    }
}
