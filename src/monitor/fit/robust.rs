//! Robust scales of the fit: medians selected on integer keys that sort as
//! `f64::total_cmp` does, and the Huber weights over per-probe noise scales (IRLS).

use super::{Eval, Obs};

/// The median of a Rayleigh variable is sigma * sqrt(2 ln 2).
const RAYLEIGH_MEDIAN: f64 = 1.177_410_022_515_474_6;

/// The key of `x` in the order of [`f64::total_cmp`] (the transform it applies), as
/// an integer: integers compare faster than the closure, and the element selected is
/// the same.
#[inline]
pub(crate) fn total_key(x: f64) -> i64 {
    let b = x.to_bits() as i64;
    b ^ ((((b >> 63) as u64) >> 1) as i64)
}

/// The number whose [`total_key`] is `k`.
#[inline]
pub(crate) fn from_total_key(k: i64) -> f64 {
    f64::from_bits((k ^ ((((k >> 63) as u64) >> 1) as i64)) as u64)
}

/// The upper median of the numbers whose [`total_key`]s are `keys` (reordered), in the
/// order of `total_cmp`.
pub(crate) fn median_of_keys(keys: &mut [i64]) -> f64 {
    let mid = keys.len() / 2;
    from_total_key(*keys.select_nth_unstable(mid).1)
}

/// Huber weights over a per-probe noise scale (probes at different bearings are not
/// equally noisy): weight `n / sigma_p^2`, times `k sigma / r` beyond the Huber
/// threshold. Each `sigma_p` is the median-based scale of that probe's
/// sqrt(n)-normalised residuals (the pooled one for probes with few bins), floored at
/// 5% of the pooled scale. Returns the per-probe scales, um pp.
pub(super) fn reweight(
    series: &[Vec<Obs>],
    ev: &Eval,
    huber_k: f64,
    weights: &mut [Vec<f64>],
    scales: &mut Vec<f64>,
    buf: &mut Buffers,
) {
    // The sqrt(n)-normalised residuals once (every use below reads these values).
    let res = &mut buf.resid;
    res.clear();
    for (p, obs) in series.iter().enumerate() {
        for (i, o) in obs.iter().enumerate() {
            res.push((ev.resid(p, i, o).norm_sqr() * o.n).sqrt());
        }
    }
    let scratch = &mut buf.select;
    scratch.clear();
    scratch.extend(res.iter().map(|&r| total_key(r)));
    let pooled = median_of_keys(scratch) / RAYLEIGH_MEDIAN;
    if pooled <= 0.0 || !pooled.is_finite() {
        return;
    }
    scales.clear();
    let mut at = 0;
    for (p, obs) in series.iter().enumerate() {
        let rp = &res[at..at + obs.len()];
        at += obs.len();
        let sigma = if rp.len() >= 8 {
            scratch.clear();
            scratch.extend(rp.iter().map(|&r| total_key(r)));
            (median_of_keys(scratch) / RAYLEIGH_MEDIAN).max(0.05 * pooled)
        } else {
            pooled
        };
        scales.push(sigma);
        let k = huber_k * sigma;
        let inv = 1.0 / (sigma * sigma);
        for ((o, &ri), wi) in obs.iter().zip(rp).zip(weights[p].iter_mut()) {
            *wi = inv * if ri <= k { o.n } else { o.n * k / ri };
        }
    }
}

/// Reusable buffers of [`reweight`].
#[derive(Default)]
pub(super) struct Buffers {
    /// Residual norms of every bin, probe after probe.
    pub(super) resid: Vec<f64>,
    /// The [`total_key`]s the medians select in.
    pub(super) select: Vec<i64>,
}
