//! The spiral fit of PHYSICS.md §6: `X_p(t) = X0_p + B_p exp(s t)` for every probe p of
//! a machine, with one shared `s = alpha + i (nu - Omega)`.
//!
//! Parametrisation. With `t` measured back from the newest data (`t <= 0`), the model
//! is written `X_p(t) = x_p + v_p (exp(s t) - 1) / s`: `x_p` the current vector, `v_p`
//! its current velocity. It is the same family (`X0 = x - v/s`, `B = v/s`) but stays
//! regular as `s -> 0`, where it becomes a straight drift: no singularity between
//! "spiral" and "drift".
//!
//! Bins. Each observation is the mean of `n` samples whose times have mean `t` and
//! variance `tvar`. The mean of `exp(s t)` over such a bin is modelled as
//! `exp(s t) sinhc(s h)`, `h = sqrt(3 tvar)`: exact for evenly spread samples, right to
//! second order in the spread otherwise. Bins of different widths then share one
//! unbiased model.
//!
//! Method. Variable projection: for a given s the `x_p, v_p` are a weighted linear
//! least-squares solution (a 2x2 complex system per probe); s is found by Gauss-Newton
//! on the projected residual with a step-halving line search, the Jacobian column
//! `v_p dg/ds` eliminated against the linear parameters by a Schur complement (O(N)
//! per iteration). Weights are the sample counts over each probe's noise variance,
//! times Huber weights (IRLS, 2-3 rounds), both from median-based scales. Because the model is holomorphic in every
//! parameter, the complex normal equations are the real ones; alpha and the spiral
//! rate then have the same variance `sigma^2 / S` (S the Schur complement), which
//! gives the 95% intervals.
//!
//! Files. `basis.rs` the bin basis and its walk along a series by recurrence;
//! `linear.rs` the per-probe least squares and Gauss-Newton terms; `robust.rs` the
//! median scales and Huber weights; `reach.rs` the time a projected amplitude reaches
//! a level (the time to danger). A [`Workspace`] keeps the buffers from one fit to the
//! next.

use num_complex::Complex64;

mod basis;
mod linear;
mod reach;
mod robust;

pub(crate) use basis::BasisWalk;
pub use basis::{basis, basis_d};
pub use linear::MAX_COV;

use linear::Theta;
#[cfg(test)]
use robust::from_total_key;
use robust::{Buffers, reweight};
pub(crate) use robust::{median_of_keys, total_key};

/// One observation: a bin mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obs {
    /// Mean sample time, s (any origin; the fit measures back from the newest).
    pub t: f64,
    /// Spread of the sample times, `sqrt(3 * variance)`, s.
    pub h: f64,
    /// Mean phasor, um pp.
    pub y: Complex64,
    /// Number of samples (the weight).
    pub n: f64,
    /// Covariate values of the bin (e.g. oil inlet temperature, degC, and speed,
    /// rpm), as deviations from their newest values so that the fitted current
    /// vector is the vector at the current operating point; only the first
    /// [`FitOptions::covariates`] are used.
    pub u: [f64; MAX_COV],
}

/// Bounds and robustness settings of one fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Largest |spiral rate| considered, rad/s (alias limit of the finest bins).
    pub max_rate: f64,
    /// Largest |alpha| * span considered (e-folds over the data).
    pub max_efolds: f64,
    /// Huber threshold in units of the noise sigma (per component).
    pub huber_k: f64,
    /// Try the finite-difference start (both senses) besides the warm start; always
    /// done, with a grid of rates, when there is no warm start.
    pub explore: bool,
    /// Covariates in the model (0 to [`MAX_COV`]): a linear response of every
    /// probe's vector to each, `X(t) = x + v (exp(s t) - 1)/s + sum c_k u_k(t)`.
    pub covariates: usize,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            max_rate: 0.1,
            max_efolds: 12.0,
            huber_k: 3.0,
            explore: true,
            covariates: 0,
        }
    }
}

/// The fitted spiral of one probe, in the current-vector parametrisation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProbeSolution {
    /// Fitted vector at the newest time, um pp.
    pub x_now: Complex64,
    /// Fitted velocity at the newest time, um pp / s.
    pub v: Complex64,
    /// Response to each covariate, um pp per unit of it (zero where not fitted).
    pub cov: [Complex64; MAX_COV],
    /// Observations used.
    pub obs: usize,
}

/// A converged joint fit.
#[derive(Debug, Clone, PartialEq)]
pub struct SpiralFit {
    /// Shared exponent `alpha + i (nu - Omega)`, 1/s.
    pub s: Complex64,
    /// Standard deviation of Re s and of Im s (equal, independent), 1/s.
    pub sigma_s: f64,
    /// Residual scale relative to the per-probe noise scales (about 1 when the model
    /// fits; the intervals are scaled by it).
    pub sigma: f64,
    /// Noise sigma per component and sample of each fitted probe, um pp (aligned with
    /// the input; 0 for probes not fitted).
    pub probe_sigma: Vec<f64>,
    /// Per-probe solutions, aligned with the input.
    pub probes: Vec<ProbeSolution>,
    /// Newest data time (the origin of the parametrisation), input time units, s.
    pub t_ref: f64,
    /// Time span of the data, s.
    pub span: f64,
    /// Weighted residual sum of squares of the spiral model, um^2.
    pub rss: f64,
    /// Weighted residual sum of squares of a constant vector per probe, um^2.
    pub rss_const: f64,
    /// Weighted residual sum of squares of the null model, a constant vector plus
    /// the covariate responses (equal to `rss_const` without covariates), um^2.
    pub rss_null: f64,
    /// Covariates fitted.
    pub covariates: usize,
    /// Number of observations (bins).
    pub n_obs: usize,
    /// Number of samples behind them.
    pub samples: f64,
    /// Gauss-Newton iterations used.
    pub iterations: usize,
}

impl SpiralFit {
    /// Improvement of the spiral over a constant vector, in chi-square units
    /// (per-component noise variance): large means a spiral (or drift) is really there.
    pub fn significance(&self) -> f64 {
        if self.sigma > 0.0 {
            (self.rss_null - self.rss).max(0.0) / (self.sigma * self.sigma)
        } else {
            f64::INFINITY
        }
    }

    /// Improvement of the covariate responses over a constant vector, in chi-square
    /// units: large means the measured inputs explain the vector's motion (0 without
    /// covariates).
    pub fn covariate_significance(&self) -> f64 {
        if self.covariates == 0 {
            0.0
        } else if self.sigma > 0.0 {
            (self.rss_const - self.rss_null).max(0.0) / (self.sigma * self.sigma)
        } else {
            f64::INFINITY
        }
    }

    /// Threshold for [`SpiralFit::covariate_significance`]: the chi-square of the
    /// covariate coefficients (2 per probe and covariate) plus five sigmas.
    pub fn covariate_threshold(&self) -> f64 {
        let df = (2 * self.probes.len() * self.covariates.max(1)) as f64;
        df + 5.0 * (2.0 * df).sqrt()
    }

    /// Threshold for [`SpiralFit::significance`]: the chi-square of the extra
    /// parameters (2 per probe, 2 for s) plus five sigmas and an allowance for the
    /// search over s.
    pub fn significance_threshold(&self) -> f64 {
        let df = 2.0 * self.probes.len() as f64 + 2.0;
        df + 5.0 * (2.0 * df).sqrt() + 15.0
    }

    /// Fixed point `X0` and current spiral radius vector `B` of a probe (None for a
    /// pure drift, |s| ~ 0).
    pub fn centre_and_radius(&self, p: usize) -> Option<(Complex64, Complex64)> {
        let sol = &self.probes[p];
        if self.s.norm() * self.span < 1e-6 {
            return None;
        }
        let b = sol.v / self.s;
        Some((sol.x_now - b, b))
    }

    /// Fitted vector of probe `p` at `tau` seconds after the newest data.
    pub fn project(&self, p: usize, tau: f64) -> Complex64 {
        let sol = &self.probes[p];
        sol.x_now + sol.v * basis(self.s, tau, 0.0)
    }
}

/// Bins of two probes whose mean times and spreads agree within this, s, share their
/// basis values: the channels of one acquisition unit are stamped a few microseconds
/// apart, and a millisecond moves a basis value by `|s|` x 1 ms, at most 1.6e-4 of it
/// at the fastest rate a fit may take with 10 s bins and 3e-6 of it for a spiral of a
/// 40 min period, far below the noise of a 1X vector.
const SAME_TIME_S: f64 = 1e-3;

/// Basis values (and derivatives) and the linear solution of every probe at one s.
#[derive(Default)]
struct Eval {
    s: Complex64,
    /// Active covariates.
    k: usize,
    g: Vec<Vec<Complex64>>,
    dg: Vec<Vec<Complex64>>,
    /// `dg` holds the derivatives at `s` (then `gn` is filled by each solve).
    deriv: bool,
    sol: Vec<Theta>,
    /// Per probe, the gradient and Schur complement of the Gauss-Newton step at the
    /// latest solve (with derivatives only).
    gn: Vec<(Complex64, f64)>,
    cost: f64,
}

impl Eval {
    /// As new for `probes` probes and `k` covariates, keeping the buffers' capacity
    /// (the basis vectors of earlier fits stay allocated: they are refilled before
    /// any read).
    fn reset(&mut self, probes: usize, k: usize) {
        self.s = Complex64::new(0.0, 0.0);
        self.k = k;
        if self.g.len() < probes {
            self.g.resize_with(probes, Vec::new);
            self.dg.resize_with(probes, Vec::new);
        }
        self.deriv = false;
        self.sol.clear();
        self.sol
            .resize(probes, [Complex64::new(0.0, 0.0); linear::MAX_N]);
        self.gn.clear();
        self.gn.resize(probes, (Complex64::new(0.0, 0.0), 0.0));
        self.cost = f64::INFINITY;
    }

    /// Residual of observation `i` of probe `p` under the current solution.
    #[inline]
    fn resid(&self, p: usize, i: usize, o: &Obs) -> Complex64 {
        o.y - linear::value(&self.sol[p], self.g[p][i], o, self.k)
    }

    /// Fill bases at s (with derivatives if asked) and solve; false if singular.
    fn compute(
        &mut self,
        series: &[Vec<Obs>],
        t_ref: f64,
        s: Complex64,
        weights: &[Vec<f64>],
        deriv: bool,
    ) -> bool {
        self.s = s;
        self.deriv = deriv;
        let mut walk = BasisWalk::new(s);
        for (p, obs) in series.iter().enumerate() {
            // Probes sampled together (one acquisition unit) have bins with the same
            // times and spreads, to within the stamps' skew between channels: their
            // bases are the previous probe's (see `SAME_TIME_S`).
            let (done, rest) = self.g.split_at_mut(p);
            let (done_d, rest_d) = self.dg.split_at_mut(p);
            let g = &mut rest[0];
            let dg = &mut rest_d[0];
            let same = p.checked_sub(1).is_some_and(|q| {
                let po = &series[q];
                po.len() == obs.len()
                    && done[q].len() == obs.len()
                    && (!deriv || done_d[q].len() == obs.len())
                    && po.iter().zip(obs).all(|(a, b)| {
                        (a.t - b.t).abs() <= SAME_TIME_S && (a.h - b.h).abs() <= SAME_TIME_S
                    })
            });
            g.clear();
            dg.clear();
            if same {
                g.extend_from_slice(&done[p - 1]);
                if deriv {
                    dg.extend_from_slice(&done_d[p - 1]);
                }
                continue;
            }
            g.resize(obs.len(), Complex64::new(0.0, 0.0));
            if deriv {
                dg.resize(obs.len(), Complex64::new(0.0, 0.0));
            }
            walk.restart();
            for (i, o) in obs.iter().enumerate().rev() {
                let (a, b) = walk.next(o.t - t_ref, o.h);
                g[i] = a;
                if deriv {
                    dg[i] = b;
                }
            }
        }
        self.solve(series, weights)
    }

    /// Linear solve with the current bases (after a reweighting too).
    fn solve(&mut self, series: &[Vec<Obs>], weights: &[Vec<f64>]) -> bool {
        let mut cost = 0.0;
        for (p, obs) in series.iter().enumerate() {
            let solved = if self.deriv {
                linear::solve_probe_gn(obs, &weights[p], &self.g[p], &self.dg[p], self.k).map(
                    |(theta, r, gn)| {
                        self.gn[p] = gn;
                        (theta, r)
                    },
                )
            } else {
                linear::solve_probe(obs, &weights[p], &self.g[p], self.k, true)
            };
            match solved {
                Some((theta, r)) => {
                    self.sol[p] = theta;
                    cost += r;
                }
                None => {
                    self.cost = f64::INFINITY;
                    return false;
                }
            }
        }
        self.cost = cost;
        true
    }

    /// Gauss-Newton step for s at the projected optimum, and the Schur complement, from
    /// the terms of the latest solve (which took the current weights: every reweight
    /// is followed by a solve).
    fn gn_step(&self) -> Option<(Complex64, f64)> {
        if !self.deriv {
            return None;
        }
        let mut grad = Complex64::new(0.0, 0.0);
        let mut schur = 0.0;
        for &(gp, sp) in &self.gn {
            grad += gp;
            schur += sp;
        }
        if !schur.is_finite() || schur <= 0.0 {
            return None;
        }
        Some((grad / schur, schur))
    }
}

fn clamp_s(s: Complex64, opt: &FitOptions, span: f64) -> Complex64 {
    let a = opt.max_efolds / span;
    Complex64::new(s.re.clamp(-a, a), s.im.clamp(-opt.max_rate, opt.max_rate))
}

/// Initial s from finite differences: dX/dt = s X + c_p, c_p eliminated by centring.
fn derivative_guess(series: &[Vec<Obs>]) -> Option<Complex64> {
    let mut num = Complex64::new(0.0, 0.0);
    let mut den = 0.0;
    for obs in series {
        if obs.len() < 3 {
            continue;
        }
        // Two passes over consecutive pairs: weighted means, then the regression.
        let (mut sw, mut md, mut mm) = (0.0, Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
        let pair = |a: &Obs, b: &Obs| -> Option<(Complex64, Complex64, f64)> {
            let dt = b.t - a.t;
            (dt > 0.0).then(|| {
                (
                    (b.y - a.y) / dt,
                    (b.y + a.y) * 0.5,
                    dt * dt / (1.0 / a.n + 1.0 / b.n),
                )
            })
        };
        for w in obs.windows(2) {
            if let Some((d, m, wt)) = pair(&w[0], &w[1]) {
                sw += wt;
                md += d * wt;
                mm += m * wt;
            }
        }
        if sw <= 0.0 {
            continue;
        }
        md /= sw;
        mm /= sw;
        for w in obs.windows(2) {
            if let Some((d, m, wt)) = pair(&w[0], &w[1]) {
                num += (m - mm).conj() * (d - md) * wt;
                den += wt * (m - mm).norm_sqr();
            }
        }
    }
    (den > 0.0).then(|| num / den)
}

/// The buffers of [`fit_in`], kept from one fit to the next: a Monitor refits at
/// every evaluation, and once they have grown to the window's size a fit allocates
/// only the [`SpiralFit`] it returns.
#[derive(Default)]
pub struct Workspace {
    cur: Eval,
    cand: Eval,
    weights: Vec<Vec<f64>>,
    scales: Vec<f64>,
    buffers: Buffers,
}

/// Fit one shared spiral to the probes' observation series (each in time order).
/// `warm` is the previous fit's s, if any. None when the data cannot support a fit
/// (too few observations, singular at every start).
pub fn fit(series: &[Vec<Obs>], warm: Option<Complex64>, opt: &FitOptions) -> Option<SpiralFit> {
    fit_in(&mut Workspace::default(), series, warm, opt)
}

/// [`fit`] in the buffers of `ws` (the same result, bit for bit).
pub fn fit_in(
    ws: &mut Workspace,
    series: &[Vec<Obs>],
    warm: Option<Complex64>,
    opt: &FitOptions,
) -> Option<SpiralFit> {
    let used: Vec<usize> = (0..series.len())
        .filter(|&p| series[p].len() >= 4)
        .collect();
    if used.is_empty() {
        return None;
    }
    let owned: Vec<Vec<Obs>>;
    let series_used: &[Vec<Obs>] = if used.len() == series.len() {
        series
    } else {
        owned = used.iter().map(|&p| series[p].clone()).collect();
        &owned
    };
    let n_obs: usize = series_used.iter().map(|s| s.len()).sum();
    let k = opt.covariates.min(MAX_COV);
    let n_par = (2 + k) * series_used.len() + 1;
    if n_obs < n_par + 3 {
        return None;
    }
    let t_ref = series_used
        .iter()
        .map(|s| s.last().map_or(f64::MIN, |o| o.t + o.h))
        .fold(f64::MIN, f64::max);
    let t_first = series_used
        .iter()
        .map(|s| s.first().map_or(f64::MAX, |o| o.t - o.h))
        .fold(f64::MAX, f64::min);
    let span = (t_ref - t_first).max(1e-9);
    let p = series_used.len();
    let Workspace {
        cur,
        cand,
        weights,
        scales,
        buffers,
    } = ws;
    if weights.len() < p {
        weights.resize_with(p, Vec::new);
    }
    let weights = &mut weights[..p];
    for (w, s) in weights.iter_mut().zip(series_used) {
        w.clear();
        w.extend(s.iter().map(|o| o.n));
    }
    cur.reset(p, k);
    cand.reset(p, k);
    scales.clear();
    let starts = starts(series_used, warm, opt, span);
    let s0 = if let [only] = starts[..] {
        // A refinement of the last s: nothing to compare it with.
        clamp_s(only, opt, span)
    } else {
        let mut best: Option<(f64, Complex64)> = None;
        for s0 in starts {
            let s0 = clamp_s(s0, opt, span);
            if cand.compute(series_used, t_ref, s0, weights, false)
                && best.is_none_or(|b| cand.cost < b.0)
            {
                best = Some((cand.cost, s0));
            }
        }
        best?.1
    };
    if !cur.compute(series_used, t_ref, s0, weights, true) {
        return None;
    }

    let gn = GaussNewton {
        series: series_used,
        t_ref,
        span,
        warm: warm.is_some(),
        opt,
        n_obs,
        n_par,
    };
    let iterations = gn.run(cur, cand, weights, scales, buffers)?;
    let fit = Converged {
        cur,
        weights,
        scales,
        t_ref,
        span,
        n_obs,
        n_par,
        iterations,
    };
    fit.finish(series.len(), &used, series_used)
}

/// Starting points: the previous fit and the finite-difference estimate (both
/// senses); without a previous fit also a small grid of spiral rates in both senses
/// (no phase unwrapping anywhere).
fn starts(
    series: &[Vec<Obs>],
    warm: Option<Complex64>,
    opt: &FitOptions,
    span: f64,
) -> Vec<Complex64> {
    let mut starts: Vec<Complex64> = Vec::with_capacity(12);
    if let Some(w) = warm {
        starts.push(w);
    }
    if (opt.explore || warm.is_none())
        && let Some(d) = derivative_guess(series)
    {
        starts.push(d);
        starts.push(Complex64::new(d.re, -d.im));
    }
    if warm.is_none() {
        let base = std::f64::consts::PI / span;
        for k in [0.25, 1.0, 2.0, 4.0] {
            starts.push(Complex64::new(0.0, k * base));
            starts.push(Complex64::new(0.0, -k * base));
        }
    }
    starts
}

/// The iteration of [`fit`] from its best starting point.
struct GaussNewton<'a> {
    series: &'a [Vec<Obs>],
    t_ref: f64,
    span: f64,
    warm: bool,
    opt: &'a FitOptions,
    /// Observations and parameters of the fit.
    n_obs: usize,
    n_par: usize,
}

impl GaussNewton<'_> {
    /// Gauss-Newton with a step-halving line search; Huber reweighting on the first
    /// iterations (3 rounds from a cold start, 2 from a warm one, which starts near
    /// the optimum), then iterate to convergence under fixed weights. Returns the
    /// iterations made (None: singular).
    fn run(
        &self,
        cur: &mut Eval,
        cand: &mut Eval,
        weights: &mut [Vec<f64>],
        scales: &mut Vec<f64>,
        scratch: &mut Buffers,
    ) -> Option<usize> {
        let (series_used, t_ref, span, opt) = (self.series, self.t_ref, self.span, self.opt);
        let (n_obs, n_par) = (self.n_obs, self.n_par);
        let warm = self.warm;
        let mut iterations = 0;
        let mut reweights = 0;
        let rounds = if warm { 2 } else { 3 };
        let dof = (2 * n_obs).saturating_sub(2 * n_par).max(1) as f64;
        for it in 0..40 {
            iterations += 1;
            let due = if warm { it < 2 } else { it % 2 == 1 };
            if reweights < rounds && due {
                reweight(series_used, cur, opt.huber_k, weights, scales, scratch);
                reweights += 1;
                if !cur.solve(series_used, weights) {
                    return None;
                }
            }
            let (step, schur) = cur.gn_step()?;
            // Converged when the step is a hundredth of the standard deviation of s
            // (or below a 1e-7 rad turn over the data): what is left is far below what
            // the data can tell.
            let sigma_s = (cur.cost / dof).sqrt() / schur.sqrt();
            let tol = (1e-7 / span).max(0.01 * sigma_s);
            if step.norm() < tol {
                if reweights >= rounds {
                    break;
                }
                continue;
            }
            let mut lambda = 1.0;
            let mut accepted = false;
            for _ in 0..10 {
                let s_new = clamp_s(cur.s + step * lambda, opt, span);
                if cand.compute(series_used, t_ref, s_new, weights, true) && cand.cost <= cur.cost {
                    std::mem::swap(cur, cand);
                    accepted = true;
                    break;
                }
                lambda *= 0.5;
            }
            let small = (step * lambda).norm() < tol;
            if (!accepted || small) && reweights >= rounds {
                break;
            }
        }
        Some(iterations)
    }
}

/// The converged iteration of [`fit`], turned into a [`SpiralFit`].
struct Converged<'a> {
    cur: &'a Eval,
    weights: &'a [Vec<f64>],
    scales: &'a [f64],
    t_ref: f64,
    span: f64,
    n_obs: usize,
    n_par: usize,
    iterations: usize,
}

impl Converged<'_> {
    /// Final quantities under the final weights; `n_series` probes in, `used` of
    /// them fitted (`series_used`). None when the interval is not defined.
    fn finish(
        &self,
        n_series: usize,
        used: &[usize],
        series_used: &[Vec<Obs>],
    ) -> Option<SpiralFit> {
        let (cur, weights, scales) = (self.cur, self.weights, self.scales);
        let (t_ref, span, n_obs, n_par) = (self.t_ref, self.span, self.n_obs, self.n_par);
        let iterations = self.iterations;
        let (_, schur) = cur.gn_step()?;
        let mut probes = vec![ProbeSolution::default(); n_series];
        let mut rss_const = 0.0;
        let mut rss_null = 0.0;
        let mut samples = 0.0;
        let k = cur.k;
        for (p, obs) in series_used.iter().enumerate() {
            let theta = cur.sol[p];
            // The null model: a constant vector plus the covariate responses.
            rss_null += if k > 0 {
                linear::solve_probe(obs, &weights[p], &[], k, false)?.1
            } else {
                f64::NAN
            };
            let sw: f64 = weights[p].iter().sum();
            let mean: Complex64 = obs
                .iter()
                .zip(&weights[p])
                .map(|(o, &w)| o.y * w)
                .sum::<Complex64>()
                / sw;
            rss_const += obs
                .iter()
                .zip(&weights[p])
                .map(|(o, &w)| w * (o.y - mean).norm_sqr())
                .sum::<f64>();
            samples += obs.iter().map(|o| o.n).sum::<f64>();
            let mut cov = [Complex64::new(0.0, 0.0); MAX_COV];
            cov[..k].copy_from_slice(&theta[2..2 + k]);
            probes[used[p]] = ProbeSolution {
                x_now: theta[0],
                v: theta[1],
                cov,
                obs: obs.len(),
            };
        }
        let mut probe_sigma = vec![0.0; n_series];
        for (p, &u) in used.iter().enumerate() {
            probe_sigma[u] = scales.get(p).copied().unwrap_or(0.0);
        }
        let rss = cur.cost;
        let dof = (2 * n_obs - 2 * n_par) as f64;
        let sigma_r = (rss / dof).sqrt();
        if !schur.is_finite() || schur <= 0.0 || !sigma_r.is_finite() {
            return None;
        }
        Some(SpiralFit {
            s: cur.s,
            sigma_s: sigma_r / schur.sqrt(),
            sigma: sigma_r,
            probe_sigma,
            probes,
            t_ref,
            span,
            rss,
            rss_const,
            rss_null: if k > 0 { rss_null } else { rss_const },
            covariates: k,
            n_obs,
            samples,
            iterations,
        })
    }
}

#[cfg(test)]
mod tests;
