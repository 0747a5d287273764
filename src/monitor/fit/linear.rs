//! The linear part of the fit: for a given exponent s, each probe's current vector x,
//! velocity v and covariate coefficients c_k solve a small weighted least-squares
//! problem in the regressors `(1, g(s, t), u_1(t), .., u_K(t))`. With at most two
//! covariates the normal matrix is at most 4x4 (complex Hermitian), solved by Cholesky.
//! The same matrix gives the Schur complement of the Gauss-Newton step for s.

use num_complex::Complex64;

use super::Obs;

/// Most covariates a fit takes (oil inlet temperature and speed).
pub const MAX_COV: usize = 2;

/// Most linear parameters per probe: x, v and the covariate coefficients.
pub(super) const MAX_N: usize = 2 + MAX_COV;

const ZERO: Complex64 = Complex64::new(0.0, 0.0);

/// Linear parameters of one probe: `[x, v, c_1, .., c_K]`, unused entries zero.
pub(super) type Theta = [Complex64; MAX_N];

/// A small Hermitian positive definite matrix (upper triangle used) of order `n`.
#[derive(Clone, Copy)]
pub(super) struct Hpd {
    n: usize,
    a: [[Complex64; MAX_N]; MAX_N],
}

impl Hpd {
    fn zero(n: usize) -> Self {
        Hpd {
            n,
            a: [[ZERO; MAX_N]; MAX_N],
        }
    }

    /// Cholesky factor in place (`A = L L^H`, L stored in the lower triangle); false
    /// when a pivot is not clearly positive (relative to the matrix's diagonal).
    fn factor(&mut self) -> bool {
        let n = self.n;
        // Mirror the upper triangle into the lower one first.
        for i in 0..n {
            for j in 0..i {
                self.a[i][j] = self.a[j][i].conj();
            }
        }
        for j in 0..n {
            let diag = self.a[j][j].re;
            let mut d = diag;
            for k in 0..j {
                d -= self.a[j][k].norm_sqr();
            }
            if !d.is_finite() || d <= 1e-12 * diag.abs() || d <= 0.0 {
                return false;
            }
            let l = d.sqrt();
            self.a[j][j] = Complex64::new(l, 0.0);
            for i in j + 1..n {
                let mut s = self.a[i][j];
                for k in 0..j {
                    s -= self.a[i][k] * self.a[j][k].conj();
                }
                self.a[i][j] = s / l;
            }
        }
        true
    }

    /// Solves `A z = b` with the factor of [`Hpd::factor`].
    fn solve(&self, b: &Theta) -> Theta {
        let n = self.n;
        let mut z = *b;
        for i in 0..n {
            let mut s = z[i];
            for k in 0..i {
                s -= self.a[i][k] * z[k];
            }
            z[i] = s / self.a[i][i].re;
        }
        for i in (0..n).rev() {
            let mut s = z[i];
            for k in i + 1..n {
                s -= self.a[k][i].conj() * z[k];
            }
            z[i] = s / self.a[i][i].re;
        }
        z
    }
}

/// The regressors of one observation: `(1, g, u_1, .., u_K)` with `g` skipped when
/// `with_g` is false (the null model of a constant vector plus covariates).
#[inline]
fn regressors(g: Complex64, o: &Obs, k: usize, with_g: bool) -> (Theta, usize) {
    let mut phi = [ZERO; MAX_N];
    phi[0] = Complex64::new(1.0, 0.0);
    let mut n = 1;
    if with_g {
        phi[1] = g;
        n = 2;
    }
    for c in 0..k {
        phi[n] = Complex64::new(o.u[c], 0.0);
        n += 1;
    }
    (phi, n)
}

/// The fitted value of one observation.
#[inline]
pub(super) fn value(theta: &Theta, g: Complex64, o: &Obs, k: usize) -> Complex64 {
    let mut y = theta[0] + theta[1] * g;
    for c in 0..k {
        y += theta[2 + c] * o.u[c];
    }
    y
}

/// The weighted normal equations of order `N` of one probe: `A = sum w conj(phi)
/// phi^T` (upper triangle) and `b = sum w conj(phi) y`.
fn normal<const N: usize>(
    obs: &[Obs],
    w: &[f64],
    g: &[Complex64],
    k: usize,
    with_g: bool,
) -> (Hpd, Theta) {
    let mut a = Hpd::zero(N);
    let mut b = [ZERO; MAX_N];
    for (i, (o, &wk)) in obs.iter().zip(w).enumerate() {
        let gi = if with_g { g[i] } else { ZERO };
        let (phi, _) = regressors(gi, o, k, with_g);
        for r in 0..N {
            let pr = phi[r].conj() * wk;
            for c in r..N {
                a.a[r][c] += pr * phi[c];
            }
            b[r] += pr * o.y;
        }
    }
    (a, b)
}

/// Weighted least squares of one probe in `(1, g, u..)` (or `(1, u..)` without g):
/// the parameters (in the `Theta` layout: x, v, c..; v zero without g) and the
/// weighted residual sum of squares; None when singular.
pub(super) fn solve_probe(
    obs: &[Obs],
    w: &[f64],
    g: &[Complex64],
    k: usize,
    with_g: bool,
) -> Option<(Theta, f64)> {
    let n = 1 + usize::from(with_g) + k;
    // The order as a constant, so the per-bin loops unroll (this is the fit's hot path).
    let (mut a, b) = match n {
        1 => normal::<1>(obs, w, g, k, with_g),
        2 => normal::<2>(obs, w, g, k, with_g),
        3 => normal::<3>(obs, w, g, k, with_g),
        _ => normal::<MAX_N>(obs, w, g, k, with_g),
    };
    if !a.factor() {
        return None;
    }
    let z = a.solve(&b);
    // Back to the (x, v, c..) layout.
    let mut theta = [ZERO; MAX_N];
    theta[0] = z[0];
    let off = if with_g {
        theta[1] = z[1];
        2
    } else {
        1
    };
    theta[2..2 + k].copy_from_slice(&z[off..off + k]);
    // rss from the sums would cancel badly; do the pass.
    let mut rss = 0.0;
    for (i, (o, &wk)) in obs.iter().zip(w).enumerate() {
        let gi = if with_g { g[i] } else { ZERO };
        rss += wk * (o.y - value(&theta, gi, o, k)).norm_sqr();
    }
    Some((theta, rss))
}

/// [`solve_probe`] with g, and in the same residual pass the terms of [`gn_terms`] at
/// the solution (`dg` the derivative of the basis): the normal matrix of the
/// Gauss-Newton step is the one just factored, and every sum takes the same terms
/// in the same order as [`gn_terms`] would, so the results are the same, bit for
/// bit, for one pass over the bins instead of two. Returns the parameters, the rss
/// and `(grad, schur)`; None when singular.
pub(super) fn solve_probe_gn(
    obs: &[Obs],
    w: &[f64],
    g: &[Complex64],
    dg: &[Complex64],
    k: usize,
) -> Option<(Theta, f64, (Complex64, f64))> {
    match 2 + k {
        2 => solve_gn::<2>(obs, w, g, dg, k),
        3 => solve_gn::<3>(obs, w, g, dg, k),
        _ => solve_gn::<MAX_N>(obs, w, g, dg, k),
    }
}

/// [`normal`] with g, of order `N = 2 + k`, with the real regressors (the 1 and the
/// covariates) multiplied as reals: a complex product with a real factor differs
/// from the real one only in the sign of zero parts, which no sum started at +0 can
/// tell, so the matrix and right-hand side are [`normal`]'s, bit for bit, for about
/// half the multiplications (this is the fit's innermost loop).
fn normal_g<const N: usize>(obs: &[Obs], w: &[f64], g: &[Complex64]) -> (Hpd, Theta) {
    let k = N - 2;
    // The sums by entry: 1.1 = sum w, 1.g = sum w g, 1.u = sum w u, g.g = sum w
    // conj(g) g, g.u = sum w conj(g) u, u.u = sum w u u (upper triangle).
    let mut s11 = 0.0;
    let mut s1g = ZERO;
    let mut s1u = [0.0; MAX_COV];
    let mut sgg = ZERO;
    let mut sgu = [ZERO; MAX_COV];
    let mut suu = [[0.0; MAX_COV]; MAX_COV];
    let mut b = [ZERO; MAX_N];
    for ((o, &wk), &gi) in obs.iter().zip(w).zip(g) {
        s11 += wk;
        s1g += gi * wk;
        b[0] += o.y * wk;
        let pg = gi.conj() * wk;
        sgg += pg * gi;
        b[1] += pg * o.y;
        for c in 0..k {
            let u = o.u[c];
            s1u[c] += wk * u;
            sgu[c] += pg * u;
            let pu = u * wk;
            for d in c..k {
                suu[c][d] += pu * o.u[d];
            }
            b[2 + c] += o.y * pu;
        }
    }
    let mut a = Hpd::zero(N);
    let re = |x: f64| Complex64::new(x, 0.0);
    a.a[0][0] = re(s11);
    a.a[0][1] = s1g;
    a.a[1][1] = sgg;
    for c in 0..k {
        a.a[0][2 + c] = re(s1u[c]);
        a.a[1][2 + c] = sgu[c];
        for d in c..k {
            a.a[2 + c][2 + d] = re(suu[c][d]);
        }
    }
    (a, b)
}

fn solve_gn<const N: usize>(
    obs: &[Obs],
    w: &[f64],
    g: &[Complex64],
    dg: &[Complex64],
    k: usize,
) -> Option<(Theta, f64, (Complex64, f64))> {
    let (mut a, b) = normal_g::<N>(obs, w, g);
    if !a.factor() {
        return None;
    }
    let z = a.solve(&b);
    let mut theta = [ZERO; MAX_N];
    theta[0] = z[0];
    theta[1] = z[1];
    theta[2..2 + k].copy_from_slice(&z[2..2 + k]);
    let v = theta[1];
    let mut rss = 0.0;
    let mut c = [ZERO; MAX_N];
    let mut grad = ZERO;
    let mut d = 0.0;
    for (i, (o, &wk)) in obs.iter().zip(w).enumerate() {
        let r = o.y - value(&theta, g[i], o, k);
        rss += wk * r.norm_sqr();
        let j = v * dg[i];
        // conj(phi) w j with the real regressors multiplied as reals (see `normal_g`).
        c[0] += j * wk;
        c[1] += g[i].conj() * wk * j;
        for cc in 0..k {
            c[2 + cc] += j * (o.u[cc] * wk);
        }
        d += wk * j.norm_sqr();
        grad += j.conj() * r * wk;
    }
    let zc = a.solve(&c);
    let mut proj = 0.0;
    for r in 0..N {
        proj += (c[r].conj() * zc[r]).re;
    }
    Some((theta, rss, (grad, d - proj)))
}

#[cfg(test)]
/// The sums of [`gn_terms`] for order `N`: the normal matrix, `c`, the gradient and
/// `sum w |J|^2`.
fn gn_sums<const N: usize>(
    obs: &[Obs],
    w: &[f64],
    g: &[Complex64],
    dg: &[Complex64],
    theta: &Theta,
    k: usize,
) -> (Hpd, Theta, Complex64, f64) {
    let mut a = Hpd::zero(N);
    let mut c = [ZERO; MAX_N];
    let mut grad = ZERO;
    let mut d = 0.0;
    let v = theta[1];
    for (i, (o, &wk)) in obs.iter().zip(w).enumerate() {
        let (phi, _) = regressors(g[i], o, k, true);
        let j = v * dg[i];
        let r = o.y - value(theta, g[i], o, k);
        for rr in 0..N {
            let pr = phi[rr].conj() * wk;
            for cc in rr..N {
                a.a[rr][cc] += pr * phi[cc];
            }
            c[rr] += pr * j;
        }
        d += wk * j.norm_sqr();
        grad += j.conj() * r * wk;
    }
    (a, c, grad, d)
}

/// Gradient and Schur complement of one probe for the Gauss-Newton step in s: with
/// the model's derivative `J_i = v dg_i`, `grad = sum w conj(J) r` and
/// `schur = sum w |J|^2 - c^H A^-1 c`, `c = sum w conj(phi) J` (the derivative
/// projected off the linear parameters). None when singular. The fit takes these
/// terms from [`solve_probe_gn`]; this separate pass is the reference its test
/// compares with.
#[cfg(test)]
fn gn_terms(
    obs: &[Obs],
    w: &[f64],
    g: &[Complex64],
    dg: &[Complex64],
    theta: &Theta,
    k: usize,
) -> Option<(Complex64, f64)> {
    let n = 2 + k;
    let (mut a, c, grad, d) = match n {
        2 => gn_sums::<2>(obs, w, g, dg, theta, k),
        3 => gn_sums::<3>(obs, w, g, dg, theta, k),
        _ => gn_sums::<MAX_N>(obs, w, g, dg, theta, k),
    };
    if !a.factor() {
        return None;
    }
    let z = a.solve(&c);
    let mut proj = 0.0;
    for r in 0..n {
        proj += (c[r].conj() * z[r]).re;
    }
    Some((grad, d - proj))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_hermitian_system() {
        let mut a = Hpd::zero(3);
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]];
        for r in 0..3 {
            for c in r..3 {
                a.a[r][c] = Complex64::new(m[r][c], 0.1 * (c as f64 - r as f64));
            }
        }
        let full = a;
        assert!(a.factor());
        let b = [
            Complex64::new(1.0, 2.0),
            Complex64::new(-1.0, 0.5),
            Complex64::new(0.3, -0.7),
            ZERO,
        ];
        let z = a.solve(&b);
        for r in 0..3 {
            let mut s = ZERO;
            for c in 0..3 {
                let arc = if c >= r {
                    full.a[r][c]
                } else {
                    full.a[c][r].conj()
                };
                s += arc * z[c];
            }
            assert!((s - b[r]).norm() < 1e-12, "{r}: {s} vs {}", b[r]);
        }
    }

    /// `n` bins `dt` s apart back from 0, spread `h` s and `dt` samples each, with the
    /// phasor and covariates `f(i, t)`.
    fn series(
        n: usize,
        dt: f64,
        h: f64,
        f: impl Fn(usize, f64) -> (Complex64, [f64; 2]),
    ) -> Vec<Obs> {
        (0..n)
            .map(|i| {
                let t = -(i as f64) * dt;
                let (y, u) = f(i, t);
                Obs { t, h, y, n: dt, u }
            })
            .collect()
    }

    #[test]
    fn the_fused_pass_gives_the_separate_passes_bit_for_bit() {
        for k in 0..=MAX_COV {
            let obs = series(40, 15.0, 4.3, |_, t| {
                let y = Complex64::new(40.0 + (t * 0.01).sin(), (t * 0.013).cos());
                (y, [(t * 0.002).sin(), (t * 0.003).cos()])
            });
            let s = Complex64::new(1e-4, -2e-3);
            let (g, dg): (Vec<Complex64>, Vec<Complex64>) = obs
                .iter()
                .map(|o| super::super::basis_d(s, o.t, o.h))
                .unzip();
            let w: Vec<f64> = (0..40).map(|i| 1.0 + 0.01 * i as f64).collect();
            let (theta, rss) = solve_probe(&obs, &w, &g, k, true).unwrap();
            let gn = gn_terms(&obs, &w, &g, &dg, &theta, k).unwrap();
            let (theta2, rss2, gn2) = solve_probe_gn(&obs, &w, &g, &dg, k).unwrap();
            assert_eq!(theta, theta2);
            assert_eq!(rss.to_bits(), rss2.to_bits());
            assert_eq!(gn.0.re.to_bits(), gn2.0.re.to_bits());
            assert_eq!(gn.0.im.to_bits(), gn2.0.im.to_bits());
            assert_eq!(gn.1.to_bits(), gn2.1.to_bits());
        }
    }

    #[test]
    fn the_real_products_give_the_complex_normal_equations_bit_for_bit() {
        for k in 0..=MAX_COV {
            // Covariates of both signs and zero, zero weights, a basis through zero.
            let obs = series(60, 7.0, 2.0, |i, t| {
                let y = Complex64::new(-3.0 + (t * 0.02).sin(), 1.5 * (t * 0.011).cos());
                (
                    y,
                    [(t * 0.05).sin() * f64::from(i % 5 != 0), -(t * 0.3).cos()],
                )
            });
            let w: Vec<f64> = (0..60)
                .map(|i| f64::from(i % 7 != 3) * (0.5 + 0.1 * i as f64))
                .collect();
            let g: Vec<Complex64> = (0..60)
                .map(|i| {
                    Complex64::new((i as f64 * 0.4).cos(), -(i as f64 * 0.4).sin()) * (i % 9) as f64
                })
                .collect();
            let want = match 2 + k {
                2 => normal::<2>(&obs, &w, &g, k, true),
                3 => normal::<3>(&obs, &w, &g, k, true),
                _ => normal::<MAX_N>(&obs, &w, &g, k, true),
            };
            let got = match 2 + k {
                2 => normal_g::<2>(&obs, &w, &g),
                3 => normal_g::<3>(&obs, &w, &g),
                _ => normal_g::<MAX_N>(&obs, &w, &g),
            };
            let bits = |z: Complex64| (z.re.to_bits(), z.im.to_bits());
            for r in 0..2 + k {
                for c in r..2 + k {
                    assert_eq!(
                        bits(got.0.a[r][c]),
                        bits(want.0.a[r][c]),
                        "k {k}: A[{r}][{c}]"
                    );
                }
                assert_eq!(bits(got.1[r]), bits(want.1[r]), "k {k}: b[{r}]");
            }
        }
    }

    #[test]
    fn a_covariate_response_is_recovered() {
        // y = 10 + 2i + (1.5 - 0.5i) u with u a sine: no spiral (g unused).
        let obs: Vec<Obs> = (0..50)
            .map(|i| {
                let u = (i as f64 * 0.3).sin();
                Obs {
                    t: i as f64,
                    h: 0.0,
                    y: Complex64::new(10.0, 2.0) + Complex64::new(1.5, -0.5) * u,
                    n: 1.0,
                    u: [u, 0.0],
                }
            })
            .collect();
        let w = vec![1.0; 50];
        let (theta, rss) = solve_probe(&obs, &w, &[], 1, false).unwrap();
        assert!((theta[0] - Complex64::new(10.0, 2.0)).norm() < 1e-10);
        assert!((theta[2] - Complex64::new(1.5, -0.5)).norm() < 1e-10);
        assert!(rss < 1e-18);
    }
}
