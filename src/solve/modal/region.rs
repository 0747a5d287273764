//! The search region: the rectangle of the lambda plane that holds every mode of the
//! band, and the rectangles the search cuts it into.
//!
//! `R = { lambda : x_lo <= Re lambda <= x_hi, delta <= Im lambda <= 2 pi f_max }`, with
//! `delta` = [`MIN_DAMPED_HZ`] `* 2 pi` (oscillating modes; a root with a damped frequency
//! below 1e-4 Hz counts as aperiodic, in the dense path as well) and
//! `x_hi = -x_lo = X` from [`Region::for_model`]: 100 times the largest of
//! `|d_ii| / m_ii + sqrt(|k_ii| / m_ii)` over the DOFs that carry mass (shaft DOFs and
//! pedestals), at least `10 * 2 pi f_max`. That quantity bounds the size of the
//! modes a lumped system can have; the factor 100 leaves room for consistent mass
//! matrices, and the tests check on both shipped models, against the dense path, that
//! no mode of the band lies outside. The real axis (overdamped, aperiodic roots) and
//! the modes above `f_max` are outside the band by definition (the real roots are
//! inside the symmetric contour of the count, and located for it). Heavily damped
//! modes (tg9 has two with damping ratios 0.94-0.97, near `Re lambda = -1300 1/s`)
//! are well inside.
//!
//! The abscissa is sampled in `u = asinh(x / s)` (`s = 2 pi f_max`): even near the
//! origin, logarithmic far out, so the far parts of the region cost a few samples;
//! [`Rect`] is a rectangle in that mapped abscissa.

use num_complex::Complex64 as C64;

use super::super::structure::PreparedZ;

/// Damped frequencies below this (Hz) count as aperiodic roots, not modes (both paths).
pub const MIN_DAMPED_HZ: f64 = 1e-4;

/// The search region, a rectangle in the lambda plane (1/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Region {
    /// Left edge, Re lambda, 1/s.
    pub x_lo: f64,
    /// Right edge, Re lambda, 1/s.
    pub x_hi: f64,
    /// Bottom edge, Im lambda, rad/s.
    pub y_lo: f64,
    /// Top edge, Im lambda, rad/s.
    pub y_hi: f64,
}

impl Region {
    /// Whether `z` lies inside (edges included).
    pub fn contains(&self, z: C64) -> bool {
        z.re >= self.x_lo && z.re <= self.x_hi && z.im >= self.y_lo && z.im <= self.y_hi
    }

    /// The band `MIN_DAMPED_HZ <= Im lambda / 2 pi <= max_hz` of the prepared operating
    /// point, bounded in Re lambda by `+-X` (see the module docs).
    pub fn for_model(z: &PreparedZ, max_hz: f64) -> Region {
        let y_hi = 2.0 * std::f64::consts::PI * max_hz;
        let bound = size_bound(z);
        let x = (100.0 * bound).max(10.0 * y_hi).max(1.0);
        Region {
            x_lo: -x,
            x_hi: x,
            y_lo: 2.0 * std::f64::consts::PI * MIN_DAMPED_HZ,
            y_hi,
        }
    }

    /// The whole region as a [`Rect`] in the mapped abscissa of scale `s`.
    pub(super) fn rect(&self, s: f64) -> Rect {
        Rect {
            u0: (self.x_lo / s).asinh(),
            u1: (self.x_hi / s).asinh(),
            y0: self.y_lo,
            y1: self.y_hi,
        }
    }

    /// The region enlarged by the factor `f` (a retry that moves its edges off a root).
    pub(super) fn scaled(&mut self, f: f64) {
        self.y_hi *= f;
        self.y_lo *= f;
        self.x_lo *= f;
        self.x_hi *= f;
    }
}

/// `max |d_ii| / m_ii + sqrt(|k_ii| / m_ii)` over DOFs with mass: the scale of the
/// largest eigenvalues, 1/s.
fn size_bound(z: &PreparedZ) -> f64 {
    let mut b: f64 = 0.0;
    for (k, nc) in z.nodes.iter().enumerate() {
        for i in 0..4 {
            let m = nc.diag.m[i][i];
            if m > 0.0 {
                let mut d = (z.omega * nc.diag.g[i][i]).abs();
                let mut kk = nc.diag.k[i][i].abs();
                for e in z.extras.iter().filter(|e| e.node == k) {
                    d += e.c[i][i].abs();
                    kk += e.k[i][i].abs();
                }
                for p in z.pedestals.iter().filter(|p| p.node == k) {
                    if i < 2 {
                        d += p.film.c[i][i].abs();
                        kk += p.film.k[i][i].abs();
                    }
                }
                b = b.max(d / m + (kk / m).sqrt());
            }
        }
    }
    for p in &z.pedestals {
        let [pm, kh, kv, ch, cv] = p.pedestal;
        if pm > 0.0 {
            for i in 0..2 {
                let d = p.film.c[i][i].abs() + if i == 0 { ch } else { cv };
                let kk = p.film.k[i][i].abs() + if i == 0 { kh } else { kv };
                b = b.max(d / pm + (kk / pm).sqrt());
            }
        }
    }
    b
}

/// A rectangle of the search, in the mapped abscissa `u = asinh(Re lambda / s)` and
/// the ordinate `y = Im lambda`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Rect {
    pub u0: f64,
    pub u1: f64,
    pub y0: f64,
    pub y1: f64,
}

impl Rect {
    /// Whether `z` lies inside (lower edges included, upper ones not, so that the
    /// halves of a split share no point).
    pub fn holds(&self, s: f64, z: C64) -> bool {
        let u = (z.re / s).asinh();
        let (ua, ub) = (self.u0.min(self.u1), self.u0.max(self.u1));
        u >= ua && u < ub && z.im >= self.y0 && z.im < self.y1
    }

    /// The halves cut at fraction `f` of the longer side (the mapped abscissa counts
    /// `s` per unit).
    pub fn split_at(&self, s: f64, f: f64) -> (Rect, Rect) {
        let du = (self.u1 - self.u0).abs() * s;
        let dy = self.y1 - self.y0;
        if du >= dy {
            let um = self.u0 + f * (self.u1 - self.u0);
            (Rect { u1: um, ..*self }, Rect { u0: um, ..*self })
        } else {
            let ym = self.y0 + f * dy;
            (Rect { y1: ym, ..*self }, Rect { y0: ym, ..*self })
        }
    }
}
