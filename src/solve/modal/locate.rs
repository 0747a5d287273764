//! Locating the missing roots from the count's own moments: one contour around the
//! whole region (and its mirror image), counted; when a few roots are missing, the
//! moments of the same march seed the secant for them.
//!
//! This ends most solves without the splitting search: when the roots so located add
//! up to the number missing (each checked as a root), the tally is complete; a round
//! that finds some but not all is counted again, up to [`MOMENT_ROUNDS`] times.

use num_complex::Complex64 as C64;

use super::count::{Counter, EdgeTrouble, PHASE_STEP, wrap};
use super::eval::Evaluator;
use super::moments::{MOMENT_MAX, Moments, NEAR_REAL, symmetrised};
use super::parallel::Helper;
use super::real_axis::{self, add_near};
use super::region::{Rect, Region};
use super::secant::{is_root, keep, secant};

/// Rounds of count, moments and secant before the splitting search takes over.
const MOMENT_ROUNDS: usize = 3;

/// Count the roots of `f` deflated by `found` in `region` and its mirror image, and
/// locate the missing from the moments, in rounds; whether every root of the region
/// is then in `found` (else the splitting search takes over). With `rescan` (a solve
/// that followed the real roots instead of scanning for them), a round that locates
/// nothing scans the real axis once, then counts again.
pub(super) fn moment_rounds(
    ev: &mut Evaluator,
    helper: &mut Helper,
    counter: Counter,
    region: &Region,
    found: &mut Vec<C64>,
    mut rescan: bool,
) -> bool {
    let s = counter.s;
    let whole = region.rect(s);
    for _ in 0..MOMENT_ROUNDS {
        let mut mo = Moments::new(
            C64::new(-0.5 * s, 0.5 * region.y_hi),
            C64::new(-0.5 * s, -2.0 * region.y_hi),
            true,
        );
        let m = match count_whole(ev, helper, counter, &whole, found, &mut mo) {
            Ok(m) if m <= MOMENT_MAX => m,
            _ => break,
        };
        let before = found.len() + ev.divisors.real.len();
        let (found_before, real_before) = (found.len(), ev.divisors.real.len());
        for (z, spread, raw) in symmetrised(&mo.roots(m)) {
            if z.im.abs() <= NEAR_REAL * z.norm() && add_near(ev, z.re, 1e-4, found) {
                continue;
            }
            if z.im < 0.0 {
                continue;
            }
            seed_root(ev, region, found, z, spread, raw);
        }
        // The count said m were missing: when the roots just located add up to m (a
        // complex one with its conjugate, a real one once), the tally is complete
        // without counting again. Every one must be a distinct root (see `keep`; real
        // ones carry a sign change): the complex ones are checked as roots here even
        // where the secant converged cleanly.
        let new_real = ev.divisors.real[real_before..]
            .iter()
            .filter(|&&x| x >= region.x_lo && x <= region.x_hi)
            .count();
        let new_complex = found.len() - found_before;
        if 2 * new_complex + new_real == m {
            let fresh: Vec<C64> = found[found_before..].to_vec();
            if fresh.iter().all(|&r| is_root(ev, r)) {
                return true;
            }
        }
        if found.len() + ev.divisors.real.len() == before {
            if rescan {
                // Real roots lost in following (or born between the operating points)
                // are what the moments locate worst: scan for them.
                real_axis::scan(ev, region, s, found);
                rescan = false;
                continue;
            }
            break;
        }
    }
    false
}

/// The symmetric count of `whole`, its moments into `mo`, on two threads when the
/// helper is on.
fn count_whole(
    ev: &mut Evaluator,
    helper: &mut Helper,
    counter: Counter,
    whole: &Rect,
    found: &[C64],
    mo: &mut Moments,
) -> Result<usize, EdgeTrouble> {
    let mut second = helper.take(ev);
    let counted = {
        let mut mine = |z: C64| ev.log_deflated(z, found);
        match second.as_deref_mut() {
            None => counter.count_symmetric(&mut mine, None, whole, mo),
            Some(h) => {
                let mut theirs = |z: C64| h.log_deflated(z, found);
                counter.count_symmetric(&mut mine, Some(&mut theirs), whole, mo)
            }
        }
    };
    if let Some(h) = second {
        helper.put(ev, h);
    }
    counted
}

/// Find the root that the moment seed `raw` (paired into `z`, with `spread` as a
/// measure of its error) stands for, into `found` (or the roots outside): the secant
/// from the seed, from the mean with its mirror partner, then from the first moment
/// in a disc around `z`.
fn seed_root(
    ev: &mut Evaluator,
    region: &Region,
    found: &mut Vec<C64>,
    z: C64,
    spread: f64,
    raw: C64,
) {
    let h = C64::new(1e-4 * z.norm().max(1.0), 0.7e-4 * z.norm().max(1.0));
    let limit = 0.5 * region.y_hi + z.norm();
    if let Some(r) = secant(ev, raw, h, found, limit) {
        if keep(ev, region, found, r) {
            return;
        }
    }
    // The mean with its mirror partner, when the seed itself was not it.
    if raw != z {
        if let Some(r) = secant(ev, z, h, found, limit) {
            if keep(ev, region, found, r) {
                return;
            }
        }
    }
    // The secant from a seed some tens of 1/s off a heavily damped mode can run to
    // another root: then the disc around the seed locates it (one root inside: its
    // position is the first moment).
    let radius = (0.5 * spread).max(0.05 * z.norm());
    if let Some(start) = locate_in_disc(ev, z, radius, found) {
        if let Some(r) = secant(ev, start, h, found, limit) {
            keep(ev, region, found, r);
        }
    }
}

/// The root of the deflated `f` in the disc of `radius` around `centre`, when the
/// disc holds exactly one: its winding number on a circle of 32 samples (doubled
/// once to 64 while a phase step exceeds [`PHASE_STEP`]), and its position from the
/// first moment, `centre + (1 / 2 pi i) oint (lambda - centre) dg`, which the
/// midpoint sum on a circle gives to a small fraction of the radius.
fn locate_in_disc(ev: &mut Evaluator, centre: C64, radius: f64, found: &[C64]) -> Option<C64> {
    if !(radius > 0.0) || centre.im - radius <= 0.0 {
        return None;
    }
    let tau = 2.0 * std::f64::consts::PI;
    let mut n = 32;
    while n <= 64 {
        let point = |k: f64| centre + radius * C64::from_polar(1.0, tau * k / n as f64);
        let mut g = Vec::with_capacity(n + 1);
        for k in 0..n {
            g.push(ev.log_deflated(point(k as f64), found)?);
        }
        g.push(g[0]);
        let mut turns = 0.0;
        let mut first = C64::new(0.0, 0.0);
        let mut smooth = true;
        for k in 0..n {
            let d = C64::new(g[k + 1].re - g[k].re, wrap(g[k + 1].im - g[k].im));
            if d.im.abs() > PHASE_STEP {
                smooth = false;
                break;
            }
            turns += d.im;
            first += (point(k as f64 + 0.5) - centre) * d;
        }
        if smooth {
            let w = turns / tau;
            if (w - 1.0).abs() > 0.05 {
                return None;
            }
            return Some(centre + first / C64::new(0.0, tau));
        }
        n *= 2;
    }
    None
}
