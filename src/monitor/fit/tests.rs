//! Unit tests of the parent module.

use super::*;

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
}

#[test]
fn basis_is_the_bin_mean() {
    let s = Complex64::new(2e-4, -3e-3);
    // 15 evenly spread samples around t = -600 s, 1 s apart.
    let ts: Vec<f64> = (0..15).map(|k| -607.0 + k as f64).collect();
    let mean: Complex64 = ts
        .iter()
        .map(|&t| ((s * t).exp() - 1.0) / s)
        .sum::<Complex64>()
        / 15.0;
    let var = ts.iter().map(|t| (t + 600.0).powi(2)).sum::<f64>() / 15.0;
    let g = basis(s, -600.0, (3.0 * var).sqrt());
    assert!((g - mean).norm() < 1e-6 * mean.norm(), "{g} {mean}");
    // Regular at s = 0.
    assert!((basis(Complex64::new(0.0, 0.0), -5.0, 2.0) + 5.0).norm() < 1e-12);
}

#[test]
fn basis_derivative_matches_finite_differences() {
    for (s, t, h) in [
        (Complex64::new(2e-4, -3e-3), -600.0, 8.0),
        (Complex64::new(-1e-3, 2e-3), -3000.0, 400.0),
        (Complex64::new(1e-7, 1e-7), -10.0, 2.0),
        (Complex64::new(5e-4, 0.0), -1200.0, 0.0),
    ] {
        let d = 1e-7;
        let fd = (basis(s + d, t, h) - basis(s - d, t, h)) / (2.0 * d);
        let (_, an) = basis_d(s, t, h);
        assert!(
            (fd - an).norm() < 1e-6 * an.norm(),
            "{s} {t} {h}: {fd} {an}"
        );
    }
}

#[test]
fn recovers_noiseless_spiral() {
    let s_true = Complex64::new(3e-4, -2.0 * std::f64::consts::PI / 1800.0);
    let mut seed = 7;
    let series: Vec<Vec<Obs>> = (0..2)
        .map(|p| {
            let x0 = Complex64::new(40.0 + 10.0 * p as f64, -20.0);
            let b = Complex64::from_polar(8.0, p as f64);
            (0..200)
                .map(|k| {
                    let t = k as f64 * 20.0 + lcg(&mut seed);
                    Obs {
                        t,
                        h: 0.0,
                        y: x0 + b * (s_true * t).exp(),
                        n: 1.0,
                        u: [0.0; MAX_COV],
                    }
                })
                .collect()
        })
        .collect();
    let f = fit(&series, None, &FitOptions::default()).unwrap();
    assert!((f.s - s_true).norm() < 1e-8, "{}", f.s);
}

#[test]
fn integer_keys_order_as_total_cmp() {
    let mut seed = 11u64;
    let mut v: Vec<f64> = vec![
        0.0,
        -0.0,
        f64::NAN,
        -f64::NAN,
        f64::INFINITY,
        1e-310,
        -1e-310,
    ];
    for _ in 0..500 {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        v.push(f64::from_bits(seed) % 1e6);
    }
    let mut by_cmp = v.clone();
    by_cmp.sort_by(|a, b| a.total_cmp(b));
    let mut keys: Vec<i64> = v.iter().map(|&x| super::total_key(x)).collect();
    keys.sort();
    let back: Vec<u64> = keys
        .iter()
        .map(|&k| super::from_total_key(k).to_bits())
        .collect();
    let want: Vec<u64> = by_cmp.iter().map(|x| x.to_bits()).collect();
    assert_eq!(back, want);
    let mut keys: Vec<i64> = v.iter().map(|&x| super::total_key(x)).collect();
    let mid = by_cmp[by_cmp.len() / 2].to_bits();
    assert_eq!(super::median_of_keys(&mut keys).to_bits(), mid);
}

/// The search of `time_to_amplitude` with the exact test at every point of the scan
/// too (as it was before the scan by recurrence).
fn time_to_amplitude_exact(f: &SpiralFit, p: usize, level: f64, limit: f64) -> Option<f64> {
    let level2 = level * level;
    let exact = |t: f64| f.project(p, t).norm_sqr() >= level2;
    f.search(p, level, limit, |t, _| exact(t), &exact)
}

#[test]
fn the_scan_by_recurrence_finds_the_exact_scan_s_time() {
    let mut seed = 5u64;
    let mut found = 0;
    for _ in 0..3000 {
        let alpha = (lcg(&mut seed) - 0.3) * 4e-4;
        let rate = (lcg(&mut seed) - 0.5) * 2e-2;
        let s = Complex64::new(alpha, rate);
        let x0 = Complex64::from_polar(20.0 + 100.0 * lcg(&mut seed), 6.3 * lcg(&mut seed));
        let b = Complex64::from_polar(0.5 + 60.0 * lcg(&mut seed), 6.3 * lcg(&mut seed));
        let probe = ProbeSolution {
            x_now: x0 + b,
            v: b * s,
            ..ProbeSolution::default()
        };
        let f = SpiralFit {
            s,
            sigma_s: 1e-6,
            sigma: 1.0,
            probe_sigma: vec![1.0],
            probes: vec![probe],
            t_ref: 0.0,
            span: 7200.0,
            rss: 0.0,
            rss_const: 0.0,
            rss_null: 0.0,
            covariates: 0,
            n_obs: 100,
            samples: 100.0,
            iterations: 1,
        };
        let level = 50.0 + 200.0 * lcg(&mut seed);
        let limit = 72_000.0;
        let want = time_to_amplitude_exact(&f, 0, level, limit);
        let got = f.time_to_amplitude(0, level, limit);
        assert_eq!(
            got.map(f64::to_bits),
            want.map(f64::to_bits),
            "{s} {x0} {b} {level}"
        );
        found += usize::from(want.is_some_and(|t| t > 0.0));
    }
    assert!(found > 300, "{found}");
}
