//! Tracking from one operating point to the next (the speeds of a Campbell diagram):
//! the roots of the previous solve are the starts of this one.
//!
//! A solve given guesses (the modes at a neighbouring speed) polishes them first. When
//! the previous solve left its real roots and its roots above the band in the
//! evaluator's divisors, those are followed too: each real root in a bracket that a
//! sign change certifies (extrapolated in speed where its match two solves back is
//! unambiguous), each root above the band by a loose secant. The [`Tracker`] owns the
//! one cache this needs beyond the divisors: the real roots of the solve before the
//! previous one. Whatever following misses or gains shows in the count.

use num_complex::Complex64 as C64;

use super::eval::Evaluator;
use super::real_axis::{Sample, add_near, illinois, sample};
use super::region::Region;
use super::secant::{Stop, first_step, keep, near_found, secant, secant_raw};

/// Roots above the band followed from one operating point to the next up to this
/// multiple of the band's top (those nearer the top edge make its march costly when
/// left in `f`).
const OUTSIDE_FOLLOWED: f64 = 1.5;

/// Half-width of the bracket, relative, in which a real root of the previous
/// operating point is looked for (see [`follow_real_roots`]).
const REAL_FOLLOW: f64 = 2e-3;

/// Widening factors of the [`REAL_FOLLOW`] bracket tried in turn (two evaluations
/// each) while `f` shows no sign change across it.
const REAL_FOLLOW_WIDEN: [f64; 3] = [1.0, 5.0, 25.0];

/// Grid step of [`local_real_scan`], relative to the lost root.
const LOCAL_SCAN_STEP: f64 = 5e-3;

/// Grid points of [`local_real_scan`] on either side of the lost root.
const LOCAL_SCAN_HALF: i32 = 10;

/// The memory of earlier solves that following needs beyond the evaluator's divisors.
#[derive(Debug, Clone)]
pub(super) struct Tracker {
    /// The real roots of the solve before the previous one and its shaft speed, rad/s:
    /// with the previous solve's, they give each real root's rate of change in speed.
    before: (f64, Vec<f64>),
}

/// What the previous solve left to follow, taken from the evaluator by
/// [`Tracker::begin`].
pub(super) struct Previous {
    /// Its real roots, each predicted at the new speed.
    pub predicted: Vec<f64>,
    /// Its roots above the band.
    pub outside: Vec<C64>,
}

impl Default for Tracker {
    fn default() -> Self {
        Tracker {
            before: (f64::NAN, Vec::new()),
        }
    }
}

impl Tracker {
    /// Start a solve at shaft speed `speed_rad_s`, before `ev` is prepared for it: take
    /// the previous solve's roots out of the divisors of `ev` (the new solve locates
    /// its own), and remember its real roots for the solve after this one.
    ///
    /// Each real root is extrapolated linearly in speed from the solve before, when its
    /// match there is unambiguous: the nearest root there (within 5 %), whose nearest
    /// root here it is, nearer than half the gap to its neighbour here (in a close
    /// pair, a match with the partner would send the prediction the wrong way).
    pub fn begin(&mut self, ev: &mut Evaluator, speed_rad_s: f64) -> Previous {
        let prev_real = std::mem::take(&mut ev.divisors.real);
        let outside = std::mem::take(&mut ev.divisors.outside);
        let prev_omega = ev.prepared().omega;
        let (w0, before) = &self.before;
        let dw = prev_omega - w0;
        let nearest = |list: &[f64], x: f64, skip: Option<usize>| {
            list.iter()
                .enumerate()
                .filter(|(i, _)| Some(*i) != skip)
                .map(|(i, &y)| (i, y))
                .min_by(|a, b| (a.1 - x).abs().total_cmp(&(b.1 - x).abs()))
        };
        let predicted = prev_real
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let gap =
                    nearest(&prev_real, x, Some(i)).map_or(f64::INFINITY, |(_, z)| (z - x).abs());
                match nearest(before, x, None) {
                    Some((_, y))
                        if dw != 0.0
                            && dw.is_finite()
                            && (y - x).abs() <= 0.05 * x.abs()
                            && (y - x).abs() < 0.5 * gap
                            && nearest(&prev_real, y, None).map(|(j, _)| j) == Some(i) =>
                    {
                        x + (x - y) * (speed_rad_s - prev_omega) / dw
                    }
                    _ => x,
                }
            })
            .collect();
        self.before = (prev_omega, prev_real);
        Previous { predicted, outside }
    }
}

/// Polish `guesses` (each deflated by the roots found so far) into `found` or the
/// roots outside.
pub(super) fn polish_guesses(
    ev: &mut Evaluator,
    guesses: &[C64],
    region: &Region,
    s: f64,
    found: &mut Vec<C64>,
) {
    for &g in guesses {
        if let Some(r) = secant(ev, g, first_step(g, 1e-7), found, 0.05 * g.norm().max(s)) {
            keep(ev, region, found, r);
        }
    }
}

/// Follow the roots `prev` of the previous operating point at the prepared one: its
/// roots above the band (into the divisors, or into `found` if one has come into the
/// band), its real roots (into the divisors), and the modes born from the real axis
/// in between (into `found`).
pub(super) fn follow(
    ev: &mut Evaluator,
    prev: &Previous,
    region: &Region,
    s: f64,
    found: &mut Vec<C64>,
) {
    // Roots above the band only smooth the top edge when divided out: any point
    // outside the region may be, root or not, so a loose polish will do; one that has
    // come into the band is polished in full.
    for &g in prev
        .outside
        .iter()
        .filter(|g| g.im <= OUTSIDE_FOLLOWED * region.y_hi)
    {
        let h = first_step(g, 1e-7);
        let Some((r, _)) = secant_raw(ev, g, h, found, 0.05 * g.norm().max(s), Stop::Loose) else {
            continue;
        };
        let r = if r.im < 0.0 { r.conj() } else { r };
        if region.contains(r) {
            if let Some(r) = secant(ev, r, h, found, 0.05 * g.norm().max(s)) {
                keep(ev, region, found, r);
            }
        } else if r.im >= region.y_lo && !near_found(&ev.divisors.outside, r) {
            ev.divisors.outside.push(r);
        }
    }
    // Modes born from the real axis since the previous operating point.
    for g in follow_real_roots(ev, &prev.predicted, found) {
        let h = C64::new(1e-4 * g.norm(), 0.7e-4 * g.norm());
        if let Some(r) = secant(ev, g, h, found, 0.5 * g.norm()) {
            keep(ev, region, found, r);
        }
    }
}

/// Follow the real roots `prev` of a neighbouring operating point (predicted at
/// this one): each is bracketed by `+-` [`REAL_FOLLOW`] of itself, widened by
/// [`REAL_FOLLOW_WIDEN`] while `f` shows no sign change but never past the midpoints
/// to its neighbours, and a sign change is narrowed to `REAL_FOLLOW` by the Illinois
/// method. The sign change certifies a root in the bracket, which is all the count
/// needs: a point divided out inside the contour cancels that root, and the bracket
/// is far narrower than the distance to the contour. A root still lost is looked
/// for on a fine grid around it ([`local_real_scan`]), then by the secant.
///
/// Returns starts for the secant where two neighbouring roots were both lost: a
/// pair of real roots that has merged into a complex pair (a mode born from the
/// real axis) lies near their midpoint, off the axis by about half their distance.
fn follow_real_roots(ev: &mut Evaluator, prev: &[f64], found: &[C64]) -> Vec<C64> {
    let mut sorted = prev.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.dedup();
    let mut retry = Vec::new();
    for (i, &x) in sorted.iter().enumerate() {
        if x == 0.0 {
            retry.push(x);
            continue;
        }
        // Each bracket stays between the midpoints to its neighbours' predictions,
        // so that no two brackets share a root.
        let lo_lim = if i > 0 {
            0.5 * (sorted[i - 1] + x)
        } else {
            f64::NEG_INFINITY
        };
        let hi_lim = if i + 1 < sorted.len() {
            0.5 * (x + sorted[i + 1])
        } else {
            f64::INFINITY
        };
        if !bracket_real_root(ev, x, lo_lim, hi_lim, found) {
            retry.push(x);
        }
    }
    let mut lost = Vec::new();
    for x in retry {
        if x != 0.0 && local_real_scan(ev, x, found) {
            continue;
        }
        if !add_near(ev, x, 1e-7, found) {
            lost.push(x);
        }
    }
    // Neighbours in `sorted` both lost: a merged pair.
    let mut born = Vec::new();
    for w in sorted.windows(2) {
        if lost.contains(&w[0]) && lost.contains(&w[1]) {
            let (a, b) = (w[0], w[1]);
            born.push(C64::new(0.5 * (a + b), 0.5 * (b - a).abs()));
        }
    }
    born
}

/// Look for the real root predicted at `x` in the widening brackets of
/// [`follow_real_roots`] within `lo_lim..hi_lim`; whether one was located.
fn bracket_real_root(ev: &mut Evaluator, x: f64, lo_lim: f64, hi_lim: f64, found: &[C64]) -> bool {
    for widen in REAL_FOLLOW_WIDEN {
        let w = widen * REAL_FOLLOW * x.abs();
        let (a, b) = ((x - w).max(lo_lim), (x + w).min(hi_lim));
        if !(a < b) {
            break;
        }
        let (Some(sa), Some(sb)) = (sample(ev, a, found), sample(ev, b, found)) else {
            break;
        };
        if sa.1 != sb.1 {
            // A sign change certifies a root in the bracket: narrowed to the first
            // bracket's width (the false-position point of which is good to a fraction
            // of the next operating point's bracket), the false-position point is
            // taken.
            if let Some(r) = illinois(ev, sa, sb, found, 2.5 * REAL_FOLLOW) {
                ev.divisors.real.push(r);
                return true;
            }
            return false;
        }
        if a == lo_lim && b == hi_lim {
            break;
        }
    }
    false
}

/// Look for real roots of `f` (deflated by `found` and the real roots located) on a
/// grid [`LOCAL_SCAN_STEP`] `|x|` apart within [`LOCAL_SCAN_HALF`] steps of `x`, for a
/// root that following lost (a close pair whose brackets shared it, or a root that
/// moved further than its bracket); each sign change is refined like a followed
/// root; whether any was added.
fn local_real_scan(ev: &mut Evaluator, x: f64, found: &[C64]) -> bool {
    let before = ev.divisors.real.len();
    let step = LOCAL_SCAN_STEP * x.abs();
    let mut prev: Option<Sample> = None;
    for k in -LOCAL_SCAN_HALF..=LOCAL_SCAN_HALF {
        let xk = x + k as f64 * step;
        // (The roots this scan adds are divided out of the later samples too.)
        let Some(mut c) = sample(ev, xk, found) else {
            prev = None;
            continue;
        };
        if let Some(p) = prev {
            if p.1 != c.1 {
                if let Some(r) = illinois(ev, p, c, found, REAL_FOLLOW) {
                    ev.divisors.real.push(r);
                    // Divided out of this sample too (it lies right of the root:
                    // the sign stays).
                    c.2 -= (xk - r).abs().ln();
                }
            }
        }
        prev = Some(c);
    }
    ev.divisors.real.len() > before
}
