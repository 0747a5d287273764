//! The deflated secant and its root check: how a start becomes a root.
//!
//! The secant runs on `f` divided by every root found so far (and the [`Divisors`]),
//! so a start near a found root does not find it again. A point it stops at is only
//! divided out in turn when it is a root: a stop that is not one, divided out inside a
//! contour, would cancel a missing root in the count. Hence [`is_root`], and [`keep`],
//! which files each root as in the band or outside it.
//!
//! [`Divisors`]: super::eval::Divisors

use num_complex::Complex64 as C64;

use super::eval::Evaluator;
use super::region::Region;

/// How much smaller `|f|` must be at an accepted root than `1e-5 |r|` away.
const ROOT_DIP: f64 = 100.0;

/// Relative size below which a secant step means convergence.
const STEP_TOL: f64 = 1e-13;

/// Relative step at which [`Stop::Loose`] stops: a root above the band divided out
/// this near its place leaves the top edge as smooth as the root itself.
const LOOSE_TOL: f64 = 1e-6;

/// Most steps of the checked secant.
const SECANT_STEPS: usize = 80;

/// A root of `f` deflated by `roots`, by the secant method from `start` with a first
/// step of `h`; None if it does not converge, runs away (a step longer than `limit`),
/// or stops at a point that is not a root (see [`is_root`]).
///
/// A stop where the steps fell superlinearly to the rounding level (the secant's
/// convergence to a simple root) needs no check; a stagnating one does.
pub(super) fn secant(
    ev: &mut Evaluator,
    start: C64,
    h: C64,
    roots: &[C64],
    limit: f64,
) -> Option<C64> {
    let (r, clean) = secant_raw(ev, start, h, roots, limit, Stop::Polished(SECANT_STEPS))?;
    (clean || is_root(ev, r)).then_some(r)
}

/// Whether `r`, where a secant stopped, is a root of `f`: evaluated with the
/// backward sweep (or twisted in the middle, if that is singular there), `|f|` at
/// `r` is at least [`ROOT_DIP`] times smaller than `1e-5 |r|` away. The secant also
/// stops where its steps stagnate, which happens next to a root polished to the
/// rounding level, but also next to a point where a Schur complement of the
/// forward sweep is singular: there the forward determinant is noise. Such a point
/// taken as a root would be divided out and cancel a missing mode in the count.
pub(super) fn is_root(ev: &mut Evaluator, r: C64) -> bool {
    let h = 1e-5 * r.norm();
    if !(h > 0.0) {
        return true;
    }
    let nodes = ev.structure().nodes;
    for twist in [0, nodes / 2] {
        match (
            ev.log_det_twist(r, twist),
            ev.log_det_twist(r + C64::new(h, 0.6 * h), twist),
        ) {
            (Some(a), Some(b)) => return b.re - a.re >= ROOT_DIP.ln(),
            (Some(_), None) => return false,
            (None, _) => continue,
        }
    }
    // Singular in every sweep: r is on the root.
    true
}

/// How a secant run stops.
#[derive(Debug, Clone, Copy)]
pub(super) enum Stop {
    /// At a step below [`STEP_TOL`] relative, or one below `1e-9` relative that is no
    /// shorter than the last (stagnation), within this many steps; landing on a
    /// singular point is convergence.
    Polished(usize),
    /// At a step below [`LOOSE_TOL`] relative, within 20 steps; a singular point ends
    /// the run without a root: for roots outside the region, which only need to be
    /// near.
    Loose,
}

/// The secant without the root check: where it stopped, and whether that stop was
/// clean (steps falling superlinearly to the rounding level; never for
/// [`Stop::Loose`]).
pub(super) fn secant_raw(
    ev: &mut Evaluator,
    start: C64,
    h: C64,
    roots: &[C64],
    limit: f64,
    stop: Stop,
) -> Option<(C64, bool)> {
    let (max_iter, loose) = match stop {
        Stop::Polished(n) => (n, false),
        Stop::Loose => (20, true),
    };
    // Landing exactly on the root makes Z singular: that is convergence (unless loose).
    let singular = |z: C64| (!loose).then_some((z, false));
    let mut z0 = start;
    let mut l0 = ev.log_deflated(z0, roots)?;
    let mut z1 = start + h;
    let Some(mut l1) = ev.log_deflated(z1, roots) else {
        return singular(z1);
    };
    let mut last = f64::INFINITY;
    for _ in 0..max_iter {
        let step = secant_step(l0, l1, z1 - z0, limit)?;
        z0 = z1;
        l0 = l1;
        z1 += step;
        if loose {
            if step.norm() <= LOOSE_TOL * z1.norm() {
                return Some((z1, false));
            }
        } else {
            let size = z1.norm().max(1e-300);
            if step.norm() <= STEP_TOL * size || (step.norm() <= 1e-9 * size && step.norm() >= last)
            {
                let clean = step.norm() <= STEP_TOL * size
                    && last <= 1e-5 * size
                    && step.norm() <= 1e-3 * last;
                return Some((z1, clean));
            }
            last = step.norm();
        }
        let Some(l) = ev.log_deflated(z1, roots) else {
            return singular(z1);
        };
        l1 = l;
    }
    None
}

/// The secant step from `z1` (`dz = z1 - z0`) on `g = exp(ln f)` given `l0 = ln f(z0)`
/// and `l1 = ln f(z1)`, with `g1 / g0` kept in range; None if it is degenerate or longer
/// than `limit`.
fn secant_step(l0: C64, l1: C64, dz: C64, limit: f64) -> Option<C64> {
    let mut d = l1 - l0;
    d.re = d.re.clamp(-700.0, 700.0);
    let r = d.exp();
    let den = r - 1.0;
    if den.norm() == 0.0 || !den.norm().is_finite() {
        return None;
    }
    let step = -r * dz / den;
    if !step.norm().is_finite() || step.norm() > limit {
        return None;
    }
    Some(step)
}

/// The first secant step from a start `g`, relative `rel` in both parts (at least
/// `rel` in absolute terms near the origin).
pub(super) fn first_step(g: C64, rel: f64) -> C64 {
    let a = rel * g.norm().max(1.0);
    C64::new(a, a)
}

/// File a root `r` (or its conjugate) that a secant found: into `found` when it lies
/// in `region` and is new, else into the roots outside (the divisors of `ev`) when it
/// lies above the real axis by at least the band's lower edge and is new; whether it
/// went into `found`. (A root closer to the real axis is not divided out: taken for a
/// complex pair, a real root would be divided out twice.)
pub(super) fn keep(ev: &mut Evaluator, region: &Region, found: &mut Vec<C64>, r: C64) -> bool {
    let r = if r.im < 0.0 { r.conj() } else { r };
    let outside = &mut ev.divisors.outside;
    if near_found(found, r) || near_found(outside, r) {
        return false;
    }
    if region.contains(r) {
        found.push(r);
        true
    } else {
        if r.im >= region.y_lo {
            outside.push(r);
        }
        false
    }
}

/// Whether `r` is within `1e-8 |r|` of a root in `found`.
pub(super) fn near_found(found: &[C64], r: C64) -> bool {
    found.iter().any(|f| (f - r).norm() <= 1e-8 * r.norm())
}
