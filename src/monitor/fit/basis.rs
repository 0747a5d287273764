//! The fit's basis function: the bin mean of `(exp(s t) - 1) / s`, regular at s = 0,
//! with its derivative in s (see the parent module for the model it serves).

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
fn sinhc_all(w: Complex64) -> (Complex64, Complex64, Complex64, Complex64) {
    let one = Complex64::new(1.0, 0.0);
    if w.norm_sqr() < 1e-2 {
        let w2 = w * w;
        let s = one + w2 * (1.0 / 6.0 + w2 * (1.0 / 120.0 + w2 / 5040.0));
        let sd = w * (1.0 / 3.0 + w2 * (1.0 / 30.0 + w2 / 840.0));
        let s2 = Complex64::new(1.0 / 6.0, 0.0)
            + w2 * (1.0 / 120.0 + w2 * (1.0 / 5040.0 + w2 / 362_880.0));
        let s2d = w * (1.0 / 60.0 + w2 * (1.0 / 1260.0 + w2 * (1.0 / 60_480.0 + w2 / 4_989_600.0)));
        (s, sd, s2, s2d)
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
        (s, sd, s2, s2d)
    }
}

/// The basis `(mean over the bin of exp(s t) - 1) / s` for a bin at `t` (relative to
/// the newest data) with spread `h`; regular at s = 0 (where it is `t`).
pub fn basis(s: Complex64, t: f64, h: f64) -> Complex64 {
    basis_d(s, t, h).0
}

/// The basis and its derivative with respect to s. Written as
/// `t E1(s t) S(s h) + s h^2 S2(s h)` (E1 = expm1(z)/z, S = sinhc, S2 = (S-1)/z^2),
/// which equals `(exp(s t) S(s h) - 1)/s` without its cancellation near s = 0.
pub fn basis_d(s: Complex64, t: f64, h: f64) -> (Complex64, Complex64) {
    let z = s * t;
    let e = z.exp();
    let ez = e1(z, e);
    let ezd = e1_d(z, e, ez);
    if h == 0.0 {
        return (ez * t, ezd * (t * t));
    }
    let w = s * h;
    let (sh, shd, s2, s2d) = sinhc_all(w);
    let g = ez * sh * t + s * (h * h) * s2;
    let dg = ezd * sh * (t * t) + ez * shd * (t * h) + s2 * (h * h) + s * s2d * (h * h * h);
    (g, dg)
}
