//! Solver benchmark (SPEC.md performance targets), figures printed as ratios against a
//! baseline measured in the same run:
//! - fast thermal eigenvalue on tg9 (target <= 200 us per operating point),
//! - the dense reference on the same model and operating point, and the ratio
//!   (target >= 1000x), with the agreement of the two,
//! - a 400-speed stability chart on tg9 (target <= 100 ms).
//!
//! Run: `cargo bench --bench solver`.

use std::path::Path;
use std::time::{Duration, Instant};

use spiralwatch::model::RotorModel;
use spiralwatch::solve::blocklu::BlockLu;
use spiralwatch::solve::chart::chart;
use spiralwatch::solve::structure::PreparedZ;
use spiralwatch::solve::{FastSolver, OperatingPoint, ThermalSpec, dense};

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn main() {
    let model = RotorModel::load(Path::new("config/models/tg9.toml")).expect("tg9 model");
    let dofs = model.node_count() * 4
        + 2 * model
            .bearings
            .iter()
            .filter(|b| b.pedestal.is_some())
            .count();
    let mut fast = FastSolver::new(model.clone());
    let spec = ThermalSpec::from_model(&model, 0, Some(45.0));
    // Different operating points each call, so no cache can help (there is none).
    let ops: Vec<OperatingPoint> = (0..200)
        .map(|k| OperatingPoint {
            speed_rad_s: 300.0 + 0.1 * k as f64,
            oil_c: Some(40.0 + 0.05 * k as f64),
        })
        .collect();
    for op in ops.iter().take(20) {
        fast.eigenvalues(op, &[spec]).unwrap();
    }
    let f0 = fast.factorisations();
    let mut times = Vec::new();
    for op in &ops {
        let t = Instant::now();
        std::hint::black_box(fast.eigenvalues(op, &[spec]).unwrap());
        times.push(t.elapsed());
    }
    let per_factor = (fast.factorisations() - f0) as f64 / ops.len() as f64;
    let t_fast = median(times);
    let op = OperatingPoint {
        speed_rad_s: 314.159,
        oil_c: Some(45.0),
    };
    let ev_fast = fast.eigenvalues(&op, &[spec]).unwrap()[0];
    let t = Instant::now();
    let ev_dense = dense::thermal_eigenvalues(&model, &op, &[spec]).unwrap();
    let t_dense = t.elapsed();
    let agree = ((ev_fast.alpha_per_s - ev_dense.eigenvalues[0].alpha_per_s)
        / ev_dense.eigenvalues[0].alpha_per_s)
        .abs();
    let speeds: Vec<f64> = (0..400)
        .map(|k| (500.0 + 3100.0 * k as f64 / 399.0) * std::f64::consts::PI / 30.0)
        .collect();
    let mut chart_times = Vec::new();
    for _ in 0..5 {
        let t = Instant::now();
        std::hint::black_box(chart(&mut fast, &speeds, Some(45.0), &spec).unwrap());
        chart_times.push(t.elapsed());
    }
    let t_chart = median(chart_times);
    // Breakdown of one evaluation: factorisation of Z (fill + block LU) and one solve.
    let (bearings, _) = spiralwatch::solve::structure::bearing_states(&model, &op);
    let lam = num_complex::Complex64::new(-3e-4, 314.16);
    let t = Instant::now();
    for _ in 0..1000 {
        fast.factor(&bearings, 314.159, lam).unwrap();
    }
    let t_factor = t.elapsed() / 1000;
    // The same factorisation with the SSE2-baseline sweep (what CPUs without AVX2 and
    // FMA run), measured alongside as the ratio's baseline.
    let prepared = PreparedZ::new(fast.structure(), &bearings, 314.159);
    let mut lu = BlockLu::new(model.node_count());
    let time_factor = |lu: &mut BlockLu, baseline: bool| {
        let t = Instant::now();
        for _ in 0..1000 {
            if baseline {
                lu.factor_baseline(&prepared, lam, usize::MAX).unwrap();
            } else {
                lu.factor(&prepared, lam, usize::MAX).unwrap();
            }
        }
        t.elapsed() / 1000
    };
    let t_sweep_base = time_factor(&mut lu, true);
    let t_sweep = time_factor(&mut lu, false);
    let mut x = vec![num_complex::Complex64::new(1.0, 0.0); model.node_count() * 4];
    let t = Instant::now();
    for _ in 0..1000 {
        fast.solve_in_place(std::hint::black_box(&mut x));
    }
    let t_solve = t.elapsed() / 1000;
    println!(
        "solver benchmark on tg9 ({} nodes, {dofs} structural DOFs, dense state size {})",
        model.node_count(),
        ev_dense.state_size
    );
    println!(
        "  fast thermal eigenvalue     : {:>10.1} us per operating point (median of {}; {:.1} factorisations each)  target <= 200 us: {}",
        t_fast.as_secs_f64() * 1e6,
        ops.len(),
        per_factor,
        if t_fast.as_secs_f64() <= 200e-6 {
            "met"
        } else {
            "NOT met"
        }
    );
    println!(
        "  of which per evaluation     : fill + block LU {:.1} us, one solve {:.1} us",
        t_factor.as_secs_f64() * 1e6,
        t_solve.as_secs_f64() * 1e6
    );
    println!(
        "  block LU sweep ({:<8})   : {:.1} us vs {:.1} us for the SSE2 baseline sweep ({:.2}x)",
        BlockLu::sweep_kernel(),
        t_sweep.as_secs_f64() * 1e6,
        t_sweep_base.as_secs_f64() * 1e6,
        t_sweep_base.as_secs_f64() / t_sweep.as_secs_f64()
    );
    println!(
        "  dense reference (same point): {:>10.1} ms",
        t_dense.as_secs_f64() * 1e3
    );
    let ratio = t_dense.as_secs_f64() / t_fast.as_secs_f64();
    println!(
        "  dense / fast                : {:>10.0} x  target >= 1000x: {}",
        ratio,
        if ratio >= 1000.0 { "met" } else { "NOT met" }
    );
    println!(
        "  agreement of alpha          : {:>10.2e} relative (target <= 1e-9)",
        agree
    );
    println!(
        "  stability chart, 400 speeds : {:>10.1} ms (median of 5)  target <= 100 ms: {}",
        t_chart.as_secs_f64() * 1e3,
        if t_chart.as_secs_f64() <= 0.1 {
            "met"
        } else {
            "NOT met"
        }
    );
}
