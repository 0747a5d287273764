//! A solve from nothing: secant starts spread over the band, and the real-axis scan.
//!
//! Lightly damped modes sit near the imaginary axis, so most starts lie there; a few
//! further left catch the heavily damped. The real roots are located after (on one
//! thread) or beside the seeds (on two, the helper scans the real axis first, then
//! both threads take the remaining seeds in turn). Whatever the seeds miss, the count
//! finds missing.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use num_complex::Complex64 as C64;

use super::eval::{Evaluator, ScaledProduct};
use super::parallel::side_by_side;
use super::real_axis::{self, Sample};
use super::region::Region;
use super::secant::{keep, near_found, secant};

/// Secant starts spread over the band when no guesses are given.
const SEEDS: usize = 24;

/// The secant starts: [`SEEDS`] heights over the band near the imaginary axis
/// (damping ratio about 0.03), and every fourth also far to the left (about 3).
fn starts(region: &Region) -> Vec<C64> {
    let mut seeds = Vec::new();
    for i in 0..SEEDS {
        let y = region.y_hi * (i as f64 + 0.5) / SEEDS as f64;
        for zeta_like in [0.03, 3.0] {
            if zeta_like > 1.0 && i % 4 != 0 {
                continue;
            }
            seeds.push(C64::new(-zeta_like * y, y));
        }
    }
    seeds
}

/// Run the seeds into `found` (and the roots outside) and locate the real roots, with
/// the complex roots found divided out (see [`real_axis::scan`]); on two threads
/// with `helper`.
pub(super) fn seed_band(
    ev: &mut Evaluator,
    helper: Option<&mut Evaluator>,
    region: &Region,
    s: f64,
    found: &mut Vec<C64>,
) {
    let seeds = starts(region);
    let limit = |g: C64| 0.5 * region.y_hi + g.norm();
    let step = |g: C64| C64::new(1e-4 * g.norm(), 0.7e-4 * g.norm());
    let Some(helper) = helper else {
        for g in seeds {
            if let Some(r) = secant(ev, g, step(g), found, limit(g)) {
                keep(ev, region, found, r);
            }
        }
        real_axis::scan(ev, region, s, found);
        return;
    };
    // The helper samples the real axis and refines its sign changes (neither needs the
    // complex roots: they are positive factors on the axis), then joins this thread in
    // taking the seeds in turn. Each secant divides out every root either thread has
    // filed when it starts (a seed's secant without them finds them again).
    let next = AtomicUsize::new(0);
    let filed = Mutex::new((found.clone(), ev.divisors.outside.clone()));
    let run = |me: &mut Evaluator| {
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(&g) = seeds.get(i) else {
                break;
            };
            let (now, outside) = {
                let f = filed.lock().unwrap_or_else(|e| e.into_inner());
                (f.0.clone(), f.1.clone())
            };
            me.divisors.outside = outside;
            if let Some(r) = secant(me, g, step(g), &now, limit(g)) {
                let r = if r.im < 0.0 { r.conj() } else { r };
                let mut f = filed.lock().unwrap_or_else(|e| e.into_inner());
                if near_found(&f.0, r) || near_found(&f.1, r) {
                    continue;
                }
                if region.contains(r) {
                    f.0.push(r);
                } else if r.im >= region.y_lo {
                    f.1.push(r);
                }
            }
        }
    };
    let (samples, ()) = side_by_side(
        || {
            helper.divisors.real.clear();
            let samples = real_axis::grid_samples(helper, region, s, &[]);
            real_axis::locate(helper, &samples, &[], false);
            run(helper);
            samples
        },
        || run(ev),
    );
    let (f, outside) = filed.into_inner().unwrap_or_else(|e| e.into_inner());
    *found = f;
    ev.divisors.outside = outside;
    ev.divisors.real.clone_from(&helper.divisors.real);
    // The samples with the complex roots divided out; then what the sign changes did
    // not show (pairs within a grid step).
    let samples: Vec<Sample> = samples
        .into_iter()
        .map(|(x, sign, l)| {
            let mut p = ScaledProduct::new();
            p.mul_pairs(C64::new(x, 0.0), found.iter().chain(&ev.divisors.outside));
            (x, sign, l - p.ln().map_or(0.0, |v| v.re))
        })
        .collect();
    real_axis::locate(ev, &samples, found, true);
}
