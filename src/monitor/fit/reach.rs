//! When a fitted spiral's projected amplitude reaches a level: the time to danger.

use num_complex::Complex64;

use super::SpiralFit;

impl SpiralFit {
    /// First time after the newest data at which probe `p`'s projected amplitude
    /// reaches `level` (um pp), searched up to `limit` s; Some(0) if already there.
    ///
    /// With `X(tau) = X0 + B exp(s tau)`, `|B| e^(alpha tau) - |X0| <= |X| <=
    /// |X0| + |B| e^(alpha tau)`: the crossing lies between the times those bounds
    /// reach the level, so only that bracket is scanned (steps of 1/32 turn), and the
    /// crossing found to 1 ms.
    pub fn time_to_amplitude(&self, p: usize, level: f64, limit: f64) -> Option<f64> {
        let level2 = level * level;
        let exact = |t: f64| self.project(p, t).norm_sqr() >= level2;
        let mut scan: Option<Scan> = None;
        self.search(
            p,
            level,
            limit,
            |t, step| {
                scan.get_or_insert_with(|| Scan::new(self.s, step))
                    .above(self, p, t, level2, &exact)
            },
            &exact,
        )
    }

    /// The search of [`SpiralFit::time_to_amplitude`] with `scan(t, step)` the test
    /// at the scan's points (`step` the scan's step, s) and `exact` the test at the
    /// bisection's.
    pub(super) fn search(
        &self,
        p: usize,
        level: f64,
        limit: f64,
        mut scan: impl FnMut(f64, f64) -> bool,
        exact: &impl Fn(f64) -> bool,
    ) -> Option<f64> {
        if exact(0.0) {
            return Some(0.0);
        }
        let (mut t_lo, mut t_hi) = (0.0, limit);
        if let Some((x0, b)) = self.centre_and_radius(p) {
            let (r0, rb, a) = (x0.norm_sqr().sqrt(), b.norm_sqr().sqrt(), self.s.re);
            if a <= 0.0 {
                // Decaying or neutral: bounded by |X0| + |B| from now on.
                if r0 + rb < level {
                    return None;
                }
            } else if rb > 0.0 {
                if level > r0 {
                    t_lo = ((level - r0) / rb).ln().max(0.0) / a;
                }
                t_hi = (((level + r0) / rb).ln().max(0.0) / a).min(limit);
                if t_lo > limit {
                    return None;
                }
            }
        }
        let rate = self.s.im.abs().max(1e-12);
        let step = (std::f64::consts::TAU / rate / 32.0)
            .min((t_hi - t_lo).max(1.0) / 16.0)
            .max(0.5);
        let mut prev = t_lo;
        let mut t = t_lo;
        loop {
            if scan(t, step) {
                // Bisected to a millisecond: a time to danger is told in minutes.
                let (mut lo, mut hi) = (prev, t);
                while hi - lo > 1e-3 {
                    let mid = 0.5 * (lo + hi);
                    if exact(mid) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return Some(hi);
            }
            if t >= t_hi {
                return None;
            }
            prev = t;
            t = (t + step).min(t_hi);
        }
    }
}

/// The scan of [`SpiralFit::time_to_amplitude`] without an exponential per point:
/// `exp(s t)` follows the scan's steps by recurrence (afresh every 32 points and
/// after a step that is not the scan's own), and the amplitude from it decides a point
/// only when it is further from the level than its rounding could ever take it (a
/// relative 1e-10 of the terms, hundreds of times that rounding): otherwise the exact
/// test decides. So every point's answer, and the time found, is the exact test's.
struct Scan {
    s: Complex64,
    step: f64,
    /// `exp(s step)`.
    f: Complex64,
    /// The previous point and its `exp(s t)`, and points since a fresh one.
    prev: Option<(f64, Complex64)>,
    since: usize,
}

impl Scan {
    fn new(s: Complex64, step: f64) -> Self {
        Scan {
            s,
            step,
            f: (s * step).exp(),
            prev: None,
            since: 0,
        }
    }

    /// Whether probe `p`'s projected amplitude reaches the level at `t` (`level2` its
    /// square), as `exact` says.
    fn above(
        &mut self,
        fit: &SpiralFit,
        p: usize,
        t: f64,
        level2: f64,
        exact: &impl Fn(f64) -> bool,
    ) -> bool {
        let s = self.s;
        let e = match self.prev {
            Some((tp, ep)) if self.since < 32 && t == tp + self.step => {
                self.since += 1;
                ep * self.f
            }
            _ => {
                self.since = 0;
                (s * t).exp()
            }
        };
        self.prev = Some((t, e));
        // Near s t = 0 the basis is a series: leave it to the exact test.
        if (s * t).norm_sqr() < 1e-4 {
            return exact(t);
        }
        let sol = &fit.probes[p];
        let x = sol.x_now + sol.v * ((e - 1.0) / s);
        let size = sol.x_now.norm() + (sol.v / s).norm() * (e.norm() + 1.0);
        let d = 1e-10 * size;
        let q = x.norm();
        if (q + d) * (q + d) * (1.0 + 1e-12) < level2 {
            return false;
        }
        if q > d && (q - d) * (q - d) * (1.0 - 1e-12) > level2 {
            return true;
        }
        exact(t)
    }
}
