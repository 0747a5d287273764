//! The step test: has a probe's 1X vector jumped at some instant of the recent past?
//!
//! A load change, a heater trip or a change of field current moves the 1X vector in
//! seconds; a spiral moves it smoothly. Over the last `change.window_s` of a probe's
//! bins the test compares a smooth local trend (a complex quadratic in time) with the
//! same trend plus a jump at each bin boundary, a generalised likelihood-ratio test:
//! the jump's explained sum of squares, in units of the probe's noise, is
//! `|sum_{i >= j} w_i r_i|^2 / <J~, J~>` with `r` the smooth trend's residuals and
//! `J~` the jump's indicator made orthogonal to the trend (both weighted by the bin
//! counts over the noise variance). The largest over the admissible boundaries is the
//! statistic; the caller compares it, the jump and the misfit of trend-plus-jump with
//! `[change]`. A rub or a fast spiral is no quadratic over the window: its misfit is
//! large and it is never called a step.
//!
//! The noise is estimated from second differences of the bins (the middle bin of each
//! three against the chord of its neighbours: blind to a straight motion, a jump
//! touches two of them and the median ignores it), or taken from the latest spiral
//! fit's residual scale when that is smaller (a spiral's curvature inflates the local
//! estimate, and an inflated noise would let a spiral pass for a step).

use num_complex::Complex64;

use super::config::ChangeConfig;
use super::fit::{Obs, median_of_keys, total_key};

/// The median of a Rayleigh variable is sigma * sqrt(2 ln 2).
const RAYLEIGH_MEDIAN: f64 = 1.177_410_022_515_474_6;

/// The best step of one probe's recent bins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepTest {
    /// Time of the jump (between the last bin before and the first after it), in the
    /// bins' time base, s.
    pub at_t: f64,
    /// The jump, um pp (lead convention, after minus before).
    pub jump: Complex64,
    /// Likelihood-ratio statistic (chi-square units of the noise).
    pub statistic: f64,
    /// Residual chi-square per degree of freedom of trend plus jump.
    pub misfit: f64,
    /// Noise per sample and component the test assumed, um pp.
    pub sigma: f64,
}

/// The smooth local trend of the bins `obs` (weighted least squares in `1, x, x^2`,
/// with `x` the time scaled to the window), its residuals and the factors needed to
/// project a jump off it.
struct Local {
    w: Vec<f64>,
    f: Vec<[f64; 3]>,
    r: Vec<Complex64>,
    /// Inverse of the 3x3 normal matrix `F^T W F`.
    inv: [[f64; 3]; 3],
    rss: f64,
}

fn inverse3(a: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    let scale = a[0][0] * a[1][1] * a[2][2];
    if !det.is_finite() || det.abs() <= 1e-12 * scale.abs() {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            let (i1, i2) = ((j + 1) % 3, (j + 2) % 3);
            let (j1, j2) = ((i + 1) % 3, (i + 2) % 3);
            inv[i][j] = (a[i1][j1] * a[i2][j2] - a[i1][j2] * a[i2][j1]) / det;
        }
    }
    Some(inv)
}

fn quad(inv: &[[f64; 3]; 3], u: &[f64; 3], v: &[f64; 3]) -> f64 {
    let mut s = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            s += u[i] * inv[i][j] * v[j];
        }
    }
    s
}

/// Noise per sample and component from second differences of the bins, um pp.
pub fn noise_sigma(obs: &[Obs]) -> Option<f64> {
    let mut d: Vec<i64> = obs
        .windows(3)
        .filter_map(|p| {
            let span = p[2].t - p[0].t;
            if !(span > 0.0) {
                return None;
            }
            let a = (p[2].t - p[1].t) / span;
            let b = (p[1].t - p[0].t) / span;
            let dev = p[1].y - (p[0].y * a + p[2].y * b);
            let var = 1.0 / p[1].n + a * a / p[0].n + b * b / p[2].n;
            // Squared: the median of the squares is the square of the median.
            Some(total_key(dev.norm_sqr() / var))
        })
        .collect();
    if d.len() < 3 {
        return None;
    }
    let med = median_of_keys(&mut d);
    Some(med.sqrt() / RAYLEIGH_MEDIAN)
}

impl Local {
    fn new(obs: &[Obs], sigma: f64) -> Option<Local> {
        let t0 = obs.first()?.t;
        let t1 = obs.last()?.t;
        let half = 0.5 * (t1 - t0).max(1e-9);
        let mid = 0.5 * (t0 + t1);
        let inv_var = 1.0 / (sigma * sigma);
        let mut a = [[0.0; 3]; 3];
        let mut b = [Complex64::new(0.0, 0.0); 3];
        let mut w = Vec::with_capacity(obs.len());
        let mut f = Vec::with_capacity(obs.len());
        for o in obs {
            let x = (o.t - mid) / half;
            let xv = (o.h / half).powi(2) / 3.0;
            let fi = [1.0, x, x * x + xv];
            let wi = o.n * inv_var;
            for r in 0..3 {
                for c in 0..3 {
                    a[r][c] += wi * fi[r] * fi[c];
                }
                b[r] += o.y * (wi * fi[r]);
            }
            w.push(wi);
            f.push(fi);
        }
        let inv = inverse3(&a)?;
        let mut coef = [Complex64::new(0.0, 0.0); 3];
        for r in 0..3 {
            for c in 0..3 {
                coef[r] += b[c] * inv[r][c];
            }
        }
        let mut rss = 0.0;
        let r: Vec<Complex64> = obs
            .iter()
            .zip(&f)
            .zip(&w)
            .map(|((o, fi), &wi)| {
                let ri = o.y - (coef[0] * fi[0] + coef[1] * fi[1] + coef[2] * fi[2]);
                rss += wi * ri.norm_sqr();
                ri
            })
            .collect();
        Some(Local { w, f, r, inv, rss })
    }

    /// Statistic and jump of a step between bin `j - 1` and bin `j`, given the
    /// suffix sums from `j` of `w f` and of `w r`.
    fn jump(&self, sw: f64, swf: &[f64; 3], swr: Complex64) -> Option<(f64, Complex64)> {
        let norm = sw - quad(&self.inv, swf, swf);
        if !(norm > 1e-12 * sw) {
            return None;
        }
        Some((swr.norm_sqr() / norm, swr / norm))
    }
}

/// The best step among `obs` (one probe's bins in time order; only those within
/// `change.window_s` of `t_now` are looked at), with at least `change.min_before_s` of
/// data before it and `change.min_after_s` after it; `fitted_sigma`: the noise of the
/// latest spiral fit of the probe, um pp. None when there are too few bins.
pub fn best_step(
    obs: &[Obs],
    t_now: f64,
    change: &ChangeConfig,
    fitted_sigma: Option<f64>,
) -> Option<StepTest> {
    let (min_before_s, min_after_s) = (change.min_before_s, change.min_after_s);
    let first = obs.partition_point(|o| o.t < t_now - change.window_s);
    let obs = &obs[first..];
    if obs.len() < 8 {
        return None;
    }
    let local = noise_sigma(obs)?;
    let sigma = fitted_sigma
        .filter(|s| *s > 0.0)
        .map_or(local, |f| f.min(local))
        .max(1e-3);
    let local = Local::new(obs, sigma)?;
    let t_first = obs[0].t - obs[0].h;
    let t_last = obs[obs.len() - 1].t + obs[obs.len() - 1].h;
    let mut best: Option<(f64, usize, Complex64)> = None;
    let (mut sw, mut swf, mut swr) = (0.0, [0.0; 3], Complex64::new(0.0, 0.0));
    for j in (1..obs.len()).rev() {
        sw += local.w[j];
        for k in 0..3 {
            swf[k] += local.w[j] * local.f[j][k];
        }
        swr += local.r[j] * local.w[j];
        let at = 0.5 * (obs[j - 1].t + obs[j - 1].h + obs[j].t - obs[j].h);
        if t_last - at < min_after_s {
            continue;
        }
        if at - t_first < min_before_s {
            break;
        }
        if let Some((stat, d)) = local.jump(sw, &swf, swr)
            && best.is_none_or(|b| stat > b.0)
        {
            best = Some((stat, j, d));
        }
    }
    let (stat, j, jump) = best?;
    let dof = (2 * obs.len()).saturating_sub(8).max(1) as f64;
    let misfit = (local.rss - stat).max(0.0) / dof;
    Some(StepTest {
        at_t: 0.5 * (obs[j - 1].t + obs[j - 1].h + obs[j].t - obs[j].h),
        jump,
        statistic: stat,
        misfit,
        sigma,
    })
}

/// The jump of `obs` at time `at_t` (in the same local model as [`best_step`]): how
/// much another probe moved at a step found on one probe. None without data on both
/// sides.
pub fn jump_at(obs: &[Obs], t_now: f64, window_s: f64, at_t: f64) -> Option<Complex64> {
    let first = obs.partition_point(|o| o.t < t_now - window_s);
    let obs = &obs[first..];
    let j = obs.partition_point(|o| o.t < at_t);
    if obs.len() < 8 || j == 0 || j >= obs.len() {
        return None;
    }
    let sigma = noise_sigma(obs)?.max(1e-3);
    let local = Local::new(obs, sigma)?;
    let (mut sw, mut swf, mut swr) = (0.0, [0.0; 3], Complex64::new(0.0, 0.0));
    for i in j..obs.len() {
        sw += local.w[i];
        for k in 0..3 {
            swf[k] += local.w[i] * local.f[i][k];
        }
        swr += local.r[i] * local.w[i];
    }
    local.jump(sw, &swf, swr).map(|(_, d)| d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitor::fit::MAX_COV;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    }

    /// 15 s bins of one 10 s sample each over 15 min, noise 0.4 um per component.
    fn bins(f: impl Fn(f64) -> Complex64, seed: u64) -> Vec<Obs> {
        let mut s = seed;
        (0..60)
            .map(|i| {
                let t = i as f64 * 15.0;
                let noise = Complex64::new(lcg(&mut s), lcg(&mut s)) * (0.4 * 12f64.sqrt());
                Obs {
                    t,
                    h: 0.0,
                    y: f(t) + noise,
                    n: 1.0,
                    u: [0.0; MAX_COV],
                }
            })
            .collect()
    }

    #[test]
    fn a_load_step_is_found_where_it_happened() {
        let step = Complex64::new(12.0, -16.0);
        let obs = bins(
            |t| Complex64::new(60.0, 20.0) + if t >= 600.0 { step } else { 0.0.into() },
            3,
        );
        let c = ChangeConfig::default();
        let s = best_step(&obs, 885.0, &c, None).unwrap();
        assert!((s.at_t - 592.5).abs() < 10.0, "{s:?}");
        assert!((s.jump - step).norm() < 1.0, "{s:?}");
        assert!(s.statistic > 1000.0 && s.misfit < 2.0, "{s:?}");
        let other = jump_at(&obs, 885.0, 900.0, s.at_t).unwrap();
        assert!((other - step).norm() < 1.0);
    }

    #[test]
    fn a_fast_spiral_is_no_step() {
        // A rub-like spiral of a 6 min period and 10 um radius: the jump helps, but
        // trend plus jump does not fit.
        let w = std::f64::consts::TAU / 360.0;
        let obs = bins(
            |t| Complex64::new(50.0, 0.0) + Complex64::from_polar(10.0, w * t),
            5,
        );
        let s = best_step(&obs, 885.0, &ChangeConfig::default(), None).unwrap();
        assert!(s.misfit > 4.0, "{s:?}");
    }

    #[test]
    fn a_quiet_vector_gives_no_statistic_to_speak_of() {
        let obs = bins(
            |t| Complex64::new(50.0, 10.0) + Complex64::new(0.002, 0.001) * t,
            9,
        );
        let s = best_step(&obs, 885.0, &ChangeConfig::default(), None).unwrap();
        assert!(s.statistic < 25.0 && s.misfit < 2.0, "{s:?}");
    }
}
