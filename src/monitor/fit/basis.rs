//! The fit's basis function: the bin mean of `(exp(s t) - 1) / s`, regular at s = 0,
//! with its derivative in s (see the parent module for the model it serves), and
//! [`BasisWalk`], which evaluates it along a time-ordered series at the cost of a few
//! complex multiplications per bin.

use num_complex::Complex64;

/// `expm1(z) / z` given `e = exp(z)`, accurate near 0.
fn e1(z: Complex64, e: Complex64) -> Complex64 {
    if z.norm_sqr() < 1e-4 {
        Complex64::new(1.0, 0.0) + z * (0.5 + z * (1.0 / 6.0 + z * (1.0 / 24.0 + z / 120.0)))
    } else {
        (e - 1.0) / z
    }
}

/// d/dz of `expm1(z) / z`, given `e = exp(z)` and `e1(z)`.
fn e1_d(z: Complex64, e: Complex64, e1z: Complex64) -> Complex64 {
    if z.norm_sqr() < 1e-4 {
        Complex64::new(0.5, 0.0) + z * (1.0 / 3.0 + z * (1.0 / 8.0 + z / 30.0))
    } else {
        (e - e1z) / z
    }
}

/// `sinhc(w) = sinh(w)/w`, `S2(w) = (sinhc(w) - 1)/w^2`, and their derivatives.
fn sinhc_all(w: Complex64) -> [Complex64; 4] {
    let one = Complex64::new(1.0, 0.0);
    if w.norm_sqr() < 1e-2 {
        let w2 = w * w;
        let s = one + w2 * (1.0 / 6.0 + w2 * (1.0 / 120.0 + w2 / 5040.0));
        let sd = w * (1.0 / 3.0 + w2 * (1.0 / 30.0 + w2 / 840.0));
        let s2 = Complex64::new(1.0 / 6.0, 0.0)
            + w2 * (1.0 / 120.0 + w2 * (1.0 / 5040.0 + w2 / 362_880.0));
        let s2d = w * (1.0 / 60.0 + w2 * (1.0 / 1260.0 + w2 * (1.0 / 60_480.0 + w2 / 4_989_600.0)));
        [s, sd, s2, s2d]
    } else {
        let ep = w.exp();
        let em = 1.0 / ep;
        let sinh = (ep - em) * 0.5;
        let cosh = (ep + em) * 0.5;
        let s = sinh / w;
        let sd = (cosh - s) / w;
        let w2 = w * w;
        let s2 = (s - 1.0) / w2;
        let s2d = (sd * w - (s - 1.0) * 2.0) / (w2 * w);
        [s, sd, s2, s2d]
    }
}

/// The basis and its derivative from `e = exp(s t)` and the bin's sinhc terms.
#[inline]
fn from_parts(
    s: Complex64,
    t: f64,
    h: f64,
    e: Complex64,
    sh: Option<&[Complex64; 4]>,
) -> (Complex64, Complex64) {
    let z = s * t;
    let ez = e1(z, e);
    let ezd = e1_d(z, e, ez);
    let Some(&[sh, shd, s2, s2d]) = sh else {
        return (ez * t, ezd * (t * t));
    };
    let g = ez * sh * t + s * (h * h) * s2;
    let dg = ezd * sh * (t * t) + ez * shd * (t * h) + s2 * (h * h) + s * s2d * (h * h * h);
    (g, dg)
}

/// The basis alone, as [`from_parts`] computes it (the same operations, bit for bit),
/// without the derivative.
#[inline]
fn value_from_parts(
    s: Complex64,
    t: f64,
    h: f64,
    e: Complex64,
    sh: Option<&[Complex64; 4]>,
) -> Complex64 {
    let z = s * t;
    let ez = e1(z, e);
    let Some(&[sh, _, s2, _]) = sh else {
        return ez * t;
    };
    ez * sh * t + s * (h * h) * s2
}

/// The basis `(mean over the bin of exp(s t) - 1) / s` for a bin at `t` (relative to
/// the newest data) with spread `h`; regular at s = 0 (where it is `t`). The first
/// value of [`basis_d`], bit for bit.
pub fn basis(s: Complex64, t: f64, h: f64) -> Complex64 {
    let sh = (h != 0.0).then(|| sinhc_all(s * h));
    value_from_parts(s, t, h, (s * t).exp(), sh.as_ref())
}

/// The basis and its derivative with respect to s. Written as
/// `t E1(s t) S(s h) + s h^2 S2(s h)` (E1 = expm1(z)/z, S = sinhc, S2 = (S-1)/z^2),
/// which equals `(exp(s t) S(s h) - 1)/s` without its cancellation near s = 0.
pub fn basis_d(s: Complex64, t: f64, h: f64) -> (Complex64, Complex64) {
    let sh = (h != 0.0).then(|| sinhc_all(s * h));
    from_parts(s, t, h, (s * t).exp(), sh.as_ref())
}

/// Entries of each small cache of a [`BasisWalk`].
const CACHE: usize = 12;

/// The basis at one s along a series of bins, newest first: `exp(s t)` by recurrence
/// from the next newer bin (`exp(s t_i) = exp(s t_j) exp(s (t_i - t_j))`, the step's
/// exponential cached by its exact value: regularly sampled data repeat a handful of
/// steps) and the sinhc terms cached by the bin's spread. A bin whose step or spread
/// is not cached costs what [`basis_d`] costs. Every `RESYNC` bins the exponential is
/// computed afresh, so rounding cannot build up along long series.
#[derive(Clone)]
pub(crate) struct BasisWalk {
    s: Complex64,
    steps: [(u64, Complex64); CACHE],
    n_steps: usize,
    spreads: [(u64, [Complex64; 4]); CACHE],
    n_spreads: usize,
    prev: Option<(f64, Complex64)>,
    since: usize,
}

/// Bins between fresh exponentials in a [`BasisWalk`].
const RESYNC: usize = 64;

impl BasisWalk {
    /// A walk at `s`; start each series with [`BasisWalk::restart`].
    pub(crate) fn new(s: Complex64) -> Self {
        BasisWalk {
            s,
            steps: [(0, Complex64::new(0.0, 0.0)); CACHE],
            n_steps: 0,
            spreads: [(0, [Complex64::new(0.0, 0.0); 4]); CACHE],
            n_spreads: 0,
            prev: None,
            since: 0,
        }
    }

    /// Forget the previous bin (a new series begins; the caches stay).
    pub(crate) fn restart(&mut self) {
        self.prev = None;
    }

    fn exp_at(&mut self, t: f64) -> Complex64 {
        let s = self.s;
        let e = match self.prev {
            Some((tp, ep)) if self.since < RESYNC => {
                let dt = t - tp;
                let key = dt.to_bits();
                let hit = self.steps[..self.n_steps].iter().find(|(k, _)| *k == key);
                let f = match hit {
                    Some(&(_, f)) => f,
                    None => {
                        let f = (s * dt).exp();
                        if self.n_steps < CACHE {
                            self.steps[self.n_steps] = (key, f);
                            self.n_steps += 1;
                        }
                        f
                    }
                };
                self.since += 1;
                ep * f
            }
            _ => {
                self.since = 0;
                (s * t).exp()
            }
        };
        self.prev = Some((t, e));
        e
    }

    fn spread(&mut self, h: f64) -> [Complex64; 4] {
        let key = h.to_bits();
        if let Some(&(_, v)) = self.spreads[..self.n_spreads]
            .iter()
            .find(|(k, _)| *k == key)
        {
            return v;
        }
        let v = sinhc_all(self.s * h);
        if self.n_spreads < CACHE {
            self.spreads[self.n_spreads] = (key, v);
            self.n_spreads += 1;
        }
        v
    }

    /// The basis and its derivative at the next bin (`t` relative to the newest data,
    /// spread `h`), the bins taken newest first.
    #[inline]
    pub(crate) fn next(&mut self, t: f64, h: f64) -> (Complex64, Complex64) {
        let e = self.exp_at(t);
        if h == 0.0 {
            return from_parts(self.s, t, h, e, None);
        }
        let sh = self.spread(h);
        from_parts(self.s, t, h, e, Some(&sh))
    }

    /// The basis alone at the next bin: the first value of [`BasisWalk::next`], bit
    /// for bit (the walk advances the same way).
    #[inline]
    pub(crate) fn next_value(&mut self, t: f64, h: f64) -> Complex64 {
        let e = self.exp_at(t);
        if h == 0.0 {
            return value_from_parts(self.s, t, h, e, None);
        }
        let sh = self.spread(h);
        value_from_parts(self.s, t, h, e, Some(&sh))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_walk_matches_the_direct_basis() {
        for s in [
            Complex64::new(2e-4, -3e-3),
            Complex64::new(-1e-3, 2e-3),
            Complex64::new(1e-9, 1e-9),
        ] {
            let mut w = BasisWalk::new(s);
            // Regular steps, then irregular ones, over more than RESYNC bins.
            let mut t = -1.0;
            for k in 0..300 {
                let h = if k % 3 == 0 {
                    0.0
                } else {
                    8.66 * (k % 4) as f64
                };
                let mut w2 = w.clone();
                let (g, dg) = w.next(t, h);
                assert_eq!(w2.next_value(t, h), g);
                let (g0, dg0) = basis_d(s, t, h);
                assert_eq!(basis(s, t, h), g0);
                assert!(
                    (g - g0).norm() <= 1e-10 * g0.norm().max(1.0),
                    "{s} {t}: {g} {g0}"
                );
                assert!(
                    (dg - dg0).norm() <= 1e-10 * dg0.norm().max(1.0),
                    "{s} {t}: {dg} {dg0}"
                );
                t -= if k < 150 {
                    15.0
                } else {
                    15.0 + (k as f64 * 0.37).sin()
                };
            }
        }
    }
}
