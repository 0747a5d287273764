//! Moments of the roots inside a contour (Delves and Lyness), accumulated by the
//! count's boundary march, and the approximate roots they give.
//!
//! When the count says a few roots are missing, the same march that counted them says
//! roughly where they are: `(1 / 2 pi i) oint w(lambda)^k dg = sum_roots w(r)^k`. Those
//! power sums give the polynomial whose roots are the missing ones, good enough as
//! secant starts, and far cheaper than splitting the region until each is isolated.

use num_complex::Complex64 as C64;

/// Most roots located from the boundary's moments (more go to the splitting search).
pub(super) const MOMENT_ROOTS: usize = 6;

/// Most roots located from the moments of a symmetric contour (a complex root and its
/// conjugate are two).
pub(super) const MOMENT_MAX: usize = 2 * MOMENT_ROOTS;

/// Moment seeds with `|Im z| <= NEAR_REAL |z|` are tried as real roots first.
pub(super) const NEAR_REAL: f64 = 0.05;

/// Moments of the roots inside a contour, from the boundary march of `g = ln f`,
/// with the Moebius map `w = (lambda - c) / (lambda - a)` (`a` outside the region),
/// which stays bounded on the far parts of the contour where `lambda^k` would not.
/// Summed by the midpoint rule over the march's accepted steps: approximate, good for
/// secant starts.
#[derive(Debug, Clone)]
pub(super) struct Moments {
    c: C64,
    a: C64,
    /// Whether the march runs along the upper half of a contour symmetric about the real
    /// axis (`Counter::count_symmetric`): each step then also adds its mirror image on
    /// the lower half.
    mirror: bool,
    /// `sum w^k dg`, k = 0..=MOMENT_MAX.
    sums: [C64; MOMENT_MAX + 1],
}

impl Moments {
    pub fn new(c: C64, a: C64, mirror: bool) -> Self {
        Moments {
            c,
            a,
            mirror,
            sums: [C64::new(0.0, 0.0); MOMENT_MAX + 1],
        }
    }

    /// The same accumulator with nothing added yet.
    pub fn empty_like(&self) -> Self {
        Moments::new(self.c, self.a, self.mirror)
    }

    /// Add what `other` (the same accumulator, over another part of the contour)
    /// accumulated.
    pub fn merge(&mut self, other: &Moments) {
        for (s, o) in self.sums.iter_mut().zip(&other.sums) {
            *s += o;
        }
    }

    /// A step of the march with midpoint `lambda` and change `dg` of `ln f`. Its
    /// mirror image runs from the conjugate of the step's end to that of its start, so
    /// `ln f` changes by `-conj(dg)` there (`f(conj l) = conj f(l)`).
    pub fn add(&mut self, lambda: C64, dg: C64) {
        let w = (lambda - self.c) / (lambda - self.a);
        let mut p = C64::new(1.0, 0.0);
        let (mut q, wm, dm) = if self.mirror {
            let l = lambda.conj();
            (C64::new(1.0, 0.0), (l - self.c) / (l - self.a), -dg.conj())
        } else {
            (C64::new(0.0, 0.0), C64::new(0.0, 0.0), C64::new(0.0, 0.0))
        };
        for s in self.sums.iter_mut() {
            *s += p * dg + q * dm;
            p *= w;
            q *= wm;
        }
    }

    /// Approximate locations of the `m` roots inside (`m <= MOMENT_MAX`): power sums
    /// to elementary symmetric functions (Newton's identities), the roots of that
    /// polynomial in `w` (Durand-Kerner), mapped back to lambda.
    pub fn roots(&self, m: usize) -> Vec<C64> {
        let m = m.min(MOMENT_MAX);
        let two_pi_i = C64::new(0.0, 2.0 * std::f64::consts::PI);
        let p: Vec<C64> = (0..=m).map(|k| self.sums[k] / two_pi_i).collect();
        // e_0 = 1, e_k = (1/k) sum_{i=1..k} (-1)^(i-1) e_{k-i} p_i.
        let mut e = vec![C64::new(1.0, 0.0)];
        for k in 1..=m {
            let mut acc = C64::new(0.0, 0.0);
            for i in 1..=k {
                let sign = if i % 2 == 1 { 1.0 } else { -1.0 };
                acc += sign * e[k - i] * p[i];
            }
            e.push(acc / k as f64);
        }
        // Monic polynomial w^m - e1 w^(m-1) + e2 w^(m-2) - ...: coefficients, highest first.
        let coef: Vec<C64> = (0..=m)
            .map(|k| if k % 2 == 0 { e[k] } else { -e[k] })
            .collect();
        let eval = |w: C64| coef.iter().fold(C64::new(0.0, 0.0), |acc, &c| acc * w + c);
        let mut z: Vec<C64> = (0..m)
            .map(|k| C64::new(0.4, 0.9).powu(k as u32) * 0.5)
            .collect();
        for _ in 0..200 {
            let mut moved: f64 = 0.0;
            for i in 0..m {
                let mut den = C64::new(1.0, 0.0);
                for j in 0..m {
                    if j != i {
                        den *= z[i] - z[j];
                    }
                }
                if den.norm() == 0.0 {
                    continue;
                }
                let step = eval(z[i]) / den;
                z[i] -= step;
                moved = moved.max(step.norm());
            }
            if moved < 1e-14 {
                break;
            }
        }
        // lambda = (a w - c) / (w - 1).
        z.into_iter()
            .map(|w| (self.a * w - self.c) / (w - 1.0))
            .collect()
    }
}

/// Secant starts from the moment seeds of a symmetric contour. The roots inside come
/// as conjugate pairs (and real roots), but the seeds do not quite (the moments are
/// approximate and the Moebius map is not symmetric): each seed above the real axis is
/// paired with the nearest conjugate of a seed below: `(mean, their distance as a
/// measure of its error, the seed)` (tg9 at 3600 rpm: seeds 120-150 1/s off two
/// heavily damped modes, their means 30-35 off). Seeds near the real axis are kept as
/// they are, for the real-root polish; seeds below without a partner give their
/// conjugates.
pub(super) fn symmetrised(seeds: &[C64]) -> Vec<(C64, f64, C64)> {
    let ok: Vec<C64> = seeds
        .iter()
        .copied()
        .filter(|z| z.re.is_finite() && z.im.is_finite())
        .collect();
    let near_real = |z: &C64| z.im.abs() <= NEAR_REAL * z.norm();
    let mut below: Vec<Option<C64>> = ok
        .iter()
        .map(|z| (z.im < 0.0 && !near_real(z)).then_some(z.conj()))
        .collect();
    let mut out = Vec::new();
    for z in &ok {
        if near_real(z) {
            out.push((*z, 0.0, *z));
            continue;
        }
        if z.im < 0.0 {
            continue;
        }
        let best = below
            .iter()
            .enumerate()
            .filter_map(|(i, b)| b.map(|b| (i, (b - z).norm())))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, d)) => {
                let b = below[i].take().expect("chosen among the present");
                out.push((0.5 * (z + b), d, *z));
            }
            None => out.push((*z, 0.0, *z)),
        }
    }
    // Seeds below without a partner above: their conjugates.
    out.extend(below.into_iter().flatten().map(|z| (z, 0.0, z)));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetrised_seeds_average_each_pair_and_keep_real_ones() {
        let r = C64::new(-900.0, 400.0);
        let seeds = [
            r + C64::new(-40.0, 60.0),
            C64::new(-500.0, 1.0),
            r.conj() + C64::new(40.0, 60.0),
        ];
        let out = symmetrised(&seeds);
        assert_eq!(out.len(), 2, "{out:?}");
        // The pair's mean is the root here (errors mirror each other), with their
        // distance as the spread.
        assert!((out[0].0 - r).norm() < 1e-12, "{out:?}");
        assert!((out[0].1 - (80.0f64.powi(2) + 120.0f64.powi(2)).sqrt()).abs() < 1e-12);
        assert_eq!(out[0].2, seeds[0]);
        assert_eq!(out[1], (C64::new(-500.0, 1.0), 0.0, C64::new(-500.0, 1.0)));
    }
}
