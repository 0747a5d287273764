//! The real roots of `f` (overdamped, aperiodic motion): the scan of the real axis and
//! the certified refinement of a real root.
//!
//! They are no modes, but they lie inside the symmetric contour of the count, and a
//! real root left in `f` makes every march near it costly; so the solver locates them
//! and divides them out ([`Divisors::real`]). A real root is taken only with a sign
//! change of `f` across a closed bracket: a point divided out that is not a root would
//! cancel a missing one in the count.
//!
//! [`Divisors::real`]: super::eval::Divisors

use num_complex::Complex64 as C64;

use super::count::{NEAR_U, U_STEP_FAR};
use super::eval::Evaluator;
use super::region::Region;
use super::secant::{Stop, secant_raw};

/// Grid step in `u` of the real-axis scan for `-`[`REAL_SCAN_LEFT_U`] `<= u <=` [`NEAR_U`], -.
const REAL_SCAN_STEP: f64 = 0.1;

/// The real-axis scan keeps its fine step on the left out to `u = -6`
/// (`Re lambda = -177 s`): overdamped roots of stiff, heavily damped supports lie there
/// (tg9 near standstill: a pair 4 % apart near -17000 1/s).
const REAL_SCAN_LEFT_U: f64 = 6.0;

/// Second difference of `ln |f|` on the real-axis grid above which a sample is taken
/// as the sign of a pair of real roots between grid points.
const CONVEX: f64 = 0.5;

/// Relative width to which the real-axis scan closes a sign-change bracket.
const REAL_SCAN_TOL: f64 = 1e-13;

/// Most steps of a real secant from a grid sample or a moment seed.
const REAL_SECANT_STEPS: usize = 20;

/// A sample of `f` on the real axis: `(x, sign of f, ln |f|)`.
pub(super) type Sample = (f64, f64, f64);

/// [`Sample`] of `f` deflated by `found` (and the divisors) at `x`; None on a root.
pub(super) fn sample(ev: &mut Evaluator, x: f64, found: &[C64]) -> Option<Sample> {
    ev.log_deflated(C64::new(x, 0.0), found)
        .map(|l| (x, l.im.cos().signum(), l.re))
}

/// Locate the real roots of `f` (deflated by the complex roots `found`) in
/// `x_lo..x_hi` of `region` at the prepared operating point, into the divisors (any
/// located before are forgotten).
///
/// `f` is sampled on a grid in the mapped abscissa ([`REAL_SCAN_STEP`] apart near
/// the band, [`U_STEP_FAR`] beyond). A sign change between neighbouring samples
/// brackets a root (refined by the Illinois method). Two roots within one grid step
/// (an isotropic bearing's pair) give no sign change, but make `ln |f|` convex there
/// (it is concave away from the real roots once the complex roots near the axis
/// are divided out): a real secant from such a sample finds one of them. Each root
/// located is divided out of the samples (no new evaluation), which turns the
/// partner of a pair into a sign change, and the grid is looked at again until it
/// shows nothing more. Roots it misses stay in `f`: the count then finds them
/// missing, and the search locates them at higher cost.
pub(super) fn scan(ev: &mut Evaluator, region: &Region, s: f64, found: &[C64]) {
    ev.divisors.real.clear();
    let samples = grid_samples(ev, region, s, found);
    locate(ev, &samples, found, true);
}

/// The grid samples of [`scan`], deflated by `found` (and the roots above the band;
/// positive on the real axis) but not by the real roots.
pub(super) fn grid_samples(
    ev: &mut Evaluator,
    region: &Region,
    s: f64,
    found: &[C64],
) -> Vec<Sample> {
    let real = std::mem::take(&mut ev.divisors.real);
    let (u_lo, u_hi) = ((region.x_lo / s).asinh(), (region.x_hi / s).asinh());
    let mut samples = Vec::new();
    let mut u = u_lo;
    loop {
        if let Some(c) = sample(ev, s * u.sinh(), found) {
            samples.push(c);
        }
        if u >= u_hi {
            break;
        }
        let du = if (-REAL_SCAN_LEFT_U..=NEAR_U).contains(&u) {
            REAL_SCAN_STEP
        } else {
            U_STEP_FAR
        };
        u = (u + du).min(u_hi);
    }
    ev.divisors.real = real;
    samples
}

/// The real roots that `samples` (of [`grid_samples`]) show, added to those located:
/// each sign change refined, and with `convex`, pairs within a grid step from the
/// convexity of `ln |f|` (which needs the complex roots near the axis divided out of
/// the samples, see [`scan`]).
pub(super) fn locate(ev: &mut Evaluator, samples: &[Sample], found: &[C64], convex: bool) {
    let mut tried = vec![false; samples.len()];
    // Each pass adds a root; there cannot be more than samples (a bound that only
    // matters if the samples were inconsistent).
    let mut passes = 0;
    'grid: loop {
        passes += 1;
        if passes > 2 * samples.len() + 2 {
            break;
        }
        // The samples with the roots located so far divided out.
        let view: Vec<Sample> = samples
            .iter()
            .map(|&(x, sign, l)| {
                ev.divisors
                    .real
                    .iter()
                    .fold((x, sign, l), |(x, sg, l), &r| {
                        (x, sg * (x - r).signum(), l - (x - r).abs().ln())
                    })
            })
            .collect();
        for w in view.windows(2) {
            if w[0].1 != w[1].1 {
                match illinois(ev, w[0], w[1], found, REAL_SCAN_TOL) {
                    Some(x) if !ev.divisors.real.contains(&x) => {
                        ev.divisors.real.push(x);
                        continue 'grid;
                    }
                    _ => {}
                }
            }
        }
        for (i, w) in view.windows(3).enumerate() {
            let (a, b, c) = (w[0], w[1], w[2]);
            if !convex || tried[i + 1] || !(a.1 == b.1 && b.1 == c.1) {
                continue;
            }
            // Second divided difference in x, made dimensionless by the spacing.
            let d2 = 2.0 * ((c.2 - b.2) / (c.0 - b.0) - (b.2 - a.2) / (b.0 - a.0)) / (c.0 - a.0);
            if d2 * 0.25 * (c.0 - a.0).powi(2) > CONVEX {
                tried[i + 1] = true;
                if add_near(ev, b.0, 1e-4, found) {
                    continue 'grid;
                }
            }
        }
        break;
    }
}

/// A real root of `f` (deflated by `found`) between `a` and `b` (signs differ), by the
/// Illinois method, safeguarded by bisection where it stalls; None unless the bracket
/// closes to `tol` relative. (The sign change is the certificate: a point returned
/// without a closed bracket would be divided out as a root that is not there and
/// cancel a missing one in the count.) With `ln |f|` differing by tens between the
/// ends, the false-position point sits next to one end for many steps; bisection then
/// halves the bracket instead. A loose `tol` (1e-10 or more) returns the
/// false-position point of the closed bracket, a tight one its end nearer the root.
pub(super) fn illinois(
    ev: &mut Evaluator,
    mut a: Sample,
    mut b: Sample,
    found: &[C64],
    tol: f64,
) -> Option<f64> {
    let mut side = 0i8;
    let (mut wa, mut wb) = (1.0, 1.0);
    let mut width = (b.0 - a.0).abs();
    let mut stalled = 0;
    for _ in 0..200 {
        let size = a.0.abs().max(b.0.abs()).max(1e-300);
        if (b.0 - a.0).abs() <= tol * size {
            if tol >= 1e-10 {
                // False position between the ends (ln |f|, kept in range).
                let m = a.2.max(b.2);
                let (fa, fb) = ((a.2 - m).exp(), (b.2 - m).exp());
                let r = (a.0 * fb + b.0 * fa) / (fa + fb);
                let (lo, hi) = (a.0.min(b.0), a.0.max(b.0));
                return Some(if r > lo && r < hi {
                    r
                } else {
                    0.5 * (a.0 + b.0)
                });
            }
            return Some(if a.2 <= b.2 { a.0 } else { b.0 });
        }
        let m = a.2.max(b.2);
        let fa = wa * a.1 * (a.2 - m).exp();
        let fb = wb * b.1 * (b.2 - m).exp();
        let mut x = (a.0 * fb - b.0 * fa) / (fb - fa);
        let (lo, hi) = (a.0.min(b.0), a.0.max(b.0));
        if !(x > lo && x < hi) || stalled >= 2 {
            x = 0.5 * (a.0 + b.0);
            stalled = 0;
        }
        let Some(c) = sample(ev, x, found) else {
            // Exactly singular: x is the root.
            return Some(x);
        };
        if c.1 == b.1 {
            b = c;
            wb = 1.0;
            if side == 1 {
                wa *= 0.5;
            }
            side = 1;
        } else {
            a = c;
            wa = 1.0;
            if side == -1 {
                wb *= 0.5;
            }
            side = -1;
        }
        let w = (b.0 - a.0).abs();
        if w > 0.5 * width {
            stalled += 1;
        } else {
            stalled = 0;
            width = w;
        }
    }
    None
}

/// Polish a real root of `f` near `x` (a grid sample, a moment seed, or the root at
/// the previous operating point) by the secant in real arithmetic, first step
/// `first_step |x|`, deflated by `found` and the real roots already located, and add
/// it to those when `f` changes sign across it (a simple real root, not one located
/// before); whether it was added.
pub(super) fn add_near(ev: &mut Evaluator, x: f64, first_step: f64, found: &[C64]) -> bool {
    let size = x.abs().max(1.0);
    let Some((r, _)) = secant_raw(
        ev,
        C64::new(x, 0.0),
        C64::new(first_step * size, 0.0),
        found,
        size,
        Stop::Polished(REAL_SECANT_STEPS),
    ) else {
        return false;
    };
    let x = r.re;
    if !(r.im.abs() <= 1e-9 * size)
        || ev
            .divisors
            .real
            .iter()
            .any(|&y| (y - x).abs() <= 1e-9 * size)
    {
        return false;
    }
    let h = 1e-9 * size;
    let sign = |ev: &mut Evaluator, x: f64| sample(ev, x, found).map(|c| c.1);
    match (sign(ev, x - h), sign(ev, x + h)) {
        (Some(a), Some(b)) if a != b => {
            ev.divisors.real.push(x);
            true
        }
        _ => false,
    }
}
