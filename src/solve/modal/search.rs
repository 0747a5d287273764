//! The splitting search, for what the moments did not locate: the region cut into
//! pieces along Re lambda, each counted, and every rectangle whose count the roots
//! found do not match split in two until each root is isolated and the secant from
//! its centre finds it.
//!
//! Both halves of a split are counted, and their counts must add up to the
//! rectangle's: a mismatch means a boundary was sampled too coarsely, and the solve
//! fails (to be redone with finer sampling), never returning a partial list.

use num_complex::Complex64 as C64;

use super::count::{Counter, EdgeTrouble};
use super::eval::Evaluator;
use super::region::{Rect, Region};
use super::secant::{near_found, secant};
use crate::solve::thermal::SolveError;

/// Most rectangles the search may look at before it gives up.
const BUDGET: usize = 4000;

/// Fraction of the longer side at which a rectangle is split (a little off centre,
/// so that symmetric spectra, Re lambda = 0 when undamped, do not sit on the cut).
const SPLIT: f64 = 0.5 + 0.0137;

/// Shifts of the split tried in turn when the halves' counts do not add up.
const SPLIT_SHIFTS: [f64; 4] = [0.0, 0.037, -0.061, 0.113];

/// Number of roots of `f` deflated by `roots` in `rect`.
fn count_in(
    ev: &mut Evaluator,
    counter: Counter,
    rect: &Rect,
    roots: &[C64],
) -> Result<usize, EdgeTrouble> {
    counter.count(&mut |z| ev.log_deflated(z, roots), rect)
}

/// Find every root of `region` that `found` lacks, appending them: the pieces counted
/// (the region enlarged by a few 1e-9 and counted again while an edge touches a
/// root), then each piece with roots missing searched. An error when the roots found
/// do not add up to the count.
pub(super) fn split_search(
    ev: &mut Evaluator,
    counter: Counter,
    region: &mut Region,
    found: &mut Vec<C64>,
) -> Result<(), SolveError> {
    let mut pieces = None;
    for attempt in 0..6 {
        match count_pieces(ev, counter, region, found, attempt) {
            Ok(p) => {
                pieces = Some(p);
                break;
            }
            Err(_) => region.scaled(1.0 + 1e-9 * (attempt + 1) as f64),
        }
    }
    let pieces = pieces.ok_or_else(|| {
        SolveError::Modal("the boundary of the search region keeps touching a root".into())
    })?;
    let missing: usize = pieces.iter().map(|(_, c)| c).sum();
    let counted = found.len() + missing;
    for (rect, c) in pieces {
        if c > 0 {
            search(ev, counter, rect, c, found)?;
        }
    }
    if found.len() != counted {
        return Err(SolveError::Modal(format!(
            "the argument principle counts {counted} modes in the band but {} were found",
            found.len()
        )));
    }
    Ok(())
}

/// Counts of the roots of `f` deflated by `found` in the pieces of `region`, as a
/// chain along Re lambda (a piece's edges are sampled relative to its own width, so
/// the band near the imaginary axis is not sampled as coarsely as the far parts):
/// Re lambda cut at `+-20 s` and `+-200 s` (`s = 2 pi f_max`) and just right of 0
/// (at `0.0123 s (1 + attempt)`, so that undamped modes, Re lambda = 0, are not on
/// the cut; a retry moves it).
fn count_pieces(
    ev: &mut Evaluator,
    counter: Counter,
    region: &Region,
    found: &[C64],
    attempt: usize,
) -> Result<Vec<(Rect, usize)>, EdgeTrouble> {
    let s = counter.s;
    let mut cuts = vec![region.x_lo];
    let c0 = 0.0123 * s * (1 + attempt) as f64;
    for c in [-200.0 * s, -20.0 * s, c0, 20.0 * s, 200.0 * s] {
        if c > region.x_lo && c < region.x_hi {
            cuts.push(c);
        }
    }
    cuts.push(region.x_hi);
    let mut out = Vec::new();
    for w in cuts.windows(2) {
        let rect = Rect {
            u0: (w[0] / s).asinh(),
            u1: (w[1] / s).asinh(),
            y0: region.y_lo,
            y1: region.y_hi,
        };
        let c = count_in(ev, counter, &rect, found)?;
        out.push((rect, c));
    }
    Ok(out)
}

/// Find the `want` roots of `f` (deflated by `found`) in `rect0`, appending them.
fn search(
    ev: &mut Evaluator,
    counter: Counter,
    rect0: Rect,
    want: usize,
    found: &mut Vec<C64>,
) -> Result<(), SolveError> {
    let s = counter.s;
    // Each entry: a rectangle and how many roots not yet found lie in it (as counted
    // with the roots found when it was counted deflated).
    let mut queue = vec![(rect0, want, found.len())];
    let mut budget = BUDGET;
    while let Some((rect, c, known)) = queue.pop() {
        // Roots found since this rectangle was counted, inside it.
        let new_here = found[known..].iter().filter(|z| rect.holds(s, **z)).count();
        if new_here >= c {
            if new_here > c {
                return Err(SolveError::Modal(
                    "more roots found in a sub-rectangle than it holds".into(),
                ));
            }
            continue;
        }
        budget = budget
            .checked_sub(1)
            .ok_or_else(|| SolveError::Modal("modal search did not isolate the roots".into()))?;
        let centre = C64::new(
            s * (0.5 * (rect.u0 + rect.u1)).sinh(),
            0.5 * (rect.y0 + rect.y1),
        );
        let remaining = secant_from_centre(ev, counter, &rect, centre, c - new_here, found);
        if remaining == 0 {
            continue;
        }
        let size = (rect.u1 - rect.u0).abs() * s + (rect.y1 - rect.y0);
        if size <= 1e-12 * centre.norm() {
            return Err(SolveError::Modal(format!(
                "roots near {centre} could not be resolved"
            )));
        }
        // Both halves are counted: their counts must add up to what the rectangle
        // holds, or some boundary was sampled too coarsely (the solve is then redone
        // with finer sampling, never accepted).
        let mut mismatch = None;
        let mut halves = None;
        for shift in SPLIT_SHIFTS {
            let (a, b) = rect.split_at(s, SPLIT + shift);
            let (ca, cb) = match (
                count_in(ev, counter, &a, found),
                count_in(ev, counter, &b, found),
            ) {
                (Ok(ca), Ok(cb)) => (ca, cb),
                _ => continue,
            };
            if ca + cb != remaining {
                mismatch = Some((ca, cb));
                continue;
            }
            halves = Some(((a, ca), (b, cb)));
            break;
        }
        let Some(((a, ca), (b, cb))) = halves else {
            return Err(SolveError::Modal(match mismatch {
                Some((ca, cb)) => format!(
                    "a rectangle near {centre} counts {remaining} modes but its halves {ca} and {cb}"
                ),
                None => "the modal search could not split a rectangle cleanly".into(),
            }));
        };
        let k = found.len();
        queue.push((b, cb, k));
        queue.push((a, ca, k));
    }
    Ok(())
}

/// The secant from the centre of `rect` (in the mapped abscissa) while it finds roots
/// inside, up to `remaining` of them, into `found` (small rectangles hold isolated or
/// repeated roots); how many are still missing.
fn secant_from_centre(
    ev: &mut Evaluator,
    counter: Counter,
    rect: &Rect,
    centre: C64,
    mut remaining: usize,
    found: &mut Vec<C64>,
) -> usize {
    let s = counter.s;
    let (x0, x1) = (s * rect.u0.sinh(), s * rect.u1.sinh());
    let width = (x1 - x0).abs().max(rect.y1 - rect.y0);
    let scale = centre.norm() + (rect.y1 - rect.y0);
    let h = C64::new(1e-4 * scale, 0.7e-4 * scale);
    while remaining > 0 {
        let Some(r) = secant(ev, centre, h, found, 4.0 * width) else {
            break;
        };
        // A root next to a found one is taken only when a small square around it still
        // holds a root after deflation (a repeated root, not the found one again).
        if !(rect.holds(s, r) && (!near_found(found, r) || repeated(ev, counter, r, found))) {
            break;
        }
        found.push(r);
        remaining -= 1;
    }
    remaining
}

/// Whether a square of half-width `1e-6 |r|` around `r` holds a root of `f`
/// deflated by `found` (so that `r` repeats a root of `found`).
fn repeated(ev: &mut Evaluator, counter: Counter, r: C64, found: &[C64]) -> bool {
    let s = counter.s;
    let a = 1e-6 * r.norm();
    let rect = Rect {
        u0: ((r.re - a) / s).asinh(),
        u1: ((r.re + a) / s).asinh(),
        y0: r.im - a,
        y1: r.im + a,
    };
    matches!(count_in(ev, counter, &rect, found), Ok(c) if c >= 1)
}
