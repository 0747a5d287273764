//! The argument-principle count: how many roots of a (deflated) `f` lie inside a
//! rectangle, from the change of `ln f` along its boundary.
//!
//! A pure march over a log-det evaluator, a closure `lambda -> ln f(lambda)` ([`LogF`]):
//! it knows nothing of the roots divided out, of the operating point or of earlier
//! solves, so the sampling can be changed here alone. The march is adaptive: a step
//! is accepted when the phase changes by less than [`MAX_PHASE_STEP`] and `ln f`
//! departs from the polynomial through the previous steps by less than [`BEND`], which
//! holds the steps to a fraction of the distance to any root near the edge. The march
//! can also accumulate the moments of the roots inside ([`Moments`]) on the way.

use num_complex::Complex64 as C64;

use super::moments::Moments;
use super::parallel::side_by_side;
use super::region::Rect;

/// Largest phase change (rad) accepted on the first step along an edge, where there is
/// no predicted increment yet to unwrap it against.
pub const PHASE_STEP: f64 = 0.8;

/// Largest phase change (rad) accepted in any later step along an edge: the increment
/// is unwrapped next to the one predicted from the previous steps, and accepted only
/// within [`BEND`] of it, so it may be larger than [`PHASE_STEP`] where the phase turns
/// steadily (the far field of many distant roots).
pub const MAX_PHASE_STEP: f64 = 2.0;

/// Largest departure of `ln f` (complex) from the line through the previous boundary
/// step accepted in one step; see `Counter::edge_phase`.
pub const BEND: f64 = 0.4;

/// Largest step along a horizontal edge in the mapped abscissa `u = asinh(x / s)` where
/// `|u| <=` [`NEAR_U`] (the part of the plane where the band's modes lie), -.
/// At `u = 0` it is `0.1 s` in Re lambda (`s = 2 pi f_max`: 0.7 Hz per step for a
/// 70 Hz band), a backstop to the bend test, which holds the steps to a fraction of the
/// distance to any root near the edge.
pub const U_STEP_NEAR: f64 = 0.1;

/// Largest step in `u` along a horizontal edge beyond [`NEAR_U`], -.
pub const U_STEP_FAR: f64 = 0.4;

/// Mapped abscissa bounding the near part, `|Re lambda| <= s sinh(4) = 27.3 s`, -.
pub const NEAR_U: f64 = 4.0;

/// Points of the polynomial that predicts the next step along an edge (4: cubic).
const PREDICTOR_POINTS: usize = 4;

/// The first step along an edge is the largest step divided by this (it gives the
/// slope the next steps are predicted from; they grow by 1.5 from there).
const FIRST_STEP_DIVISOR: f64 = 8.0;

/// Fewest samples along any edge (before step control refines).
const MIN_SAMPLES: f64 = 8.0;

/// Deepest bisection of a boundary segment before the edge is declared to touch a root.
const MAX_DEPTH: usize = 52;

/// `ln f` at a point, None where it cannot be evaluated (on a root): what the count
/// marches over. `Send` so that two halves of a contour can be marched side by side.
pub(super) type LogF<'a> = dyn FnMut(C64) -> Option<C64> + Send + 'a;

/// Why the boundary phase could not be tracked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum EdgeTrouble {
    /// A sample or a refinement came (numerically) onto a root.
    OnRoot,
    /// The total phase was not a whole number of turns.
    NotWhole,
}

/// One straight edge of a rectangle, parametrised by `t` in 0..1.
#[derive(Debug, Clone, Copy)]
enum Edge {
    /// `Im = y`, `Re = s sinh(u)` with `u` from `u0` to `u1`.
    Horizontal { y: f64, u0: f64, u1: f64, s: f64 },
    /// `Re = x`, `Im` from `y0` to `y1`.
    Vertical { x: f64, y0: f64, y1: f64 },
}

impl Edge {
    /// Largest step in `t` at `t` (before the retry refinement `fine`): at most
    /// `1 / MIN_SAMPLES` of the edge, and along horizontal edges at most
    /// [`U_STEP_NEAR`] / [`U_STEP_FAR`] in `u`.
    fn max_step(&self, t: f64) -> f64 {
        let floor = 1.0 / MIN_SAMPLES;
        match *self {
            Edge::Horizontal { u0, u1, .. } => {
                let len = (u1 - u0).abs();
                if len == 0.0 {
                    return floor;
                }
                let u = u0 + t * (u1 - u0);
                let du = if u.abs() <= NEAR_U {
                    U_STEP_NEAR
                } else {
                    U_STEP_FAR
                };
                floor.min(du / len)
            }
            Edge::Vertical { .. } => floor,
        }
    }

    fn point(&self, t: f64) -> C64 {
        match *self {
            Edge::Horizontal { y, u0, u1, s } => C64::new(s * (u0 + t * (u1 - u0)).sinh(), y),
            Edge::Vertical { x, y0, y1 } => C64::new(x, y0 + t * (y1 - y0)),
        }
    }
}

/// How the boundary is sampled: the scale `s` of the mapped abscissa (`2 pi f_max`)
/// and the refinement `fine` (1 normally; raised when a solve is retried).
#[derive(Debug, Clone, Copy)]
pub(super) struct Counter {
    pub s: f64,
    pub fine: usize,
}

impl Counter {
    /// Phase change of `f` along `edge` from `t = 0` to `t = 1`, by marching `g = ln f`
    /// with step control, adding each accepted step to `moments` when given. A step is
    /// accepted when
    ///
    /// * `g` stays on the quadratic extrapolated from the previous steps to within
    ///   [`BEND`] (complex: modulus and phase; the phase increment is unwrapped next to
    ///   the predicted one, so the wrapped difference is the true one), and
    /// * the phase moves by at most [`MAX_PHASE_STEP`] ([`PHASE_STEP`] on the first
    ///   step, which has no prediction).
    ///
    /// The second test is what makes the count safe next to roots: near a root at
    /// distance `d`, `g'' ~ 1/d^2`, so accepted steps shrink to a fraction of the
    /// distance to the nearest root and no step can jump over a cluster of roots close
    /// to the edge (a pair of nearly equal real roots just below the bottom edge turns
    /// the phase by `-2 pi` in a short stretch, which the phase test alone would read
    /// as no change). The trend of `ln |f|` along long edges (the degree of `f` times
    /// `ln |lambda|`) is close to linear in the mapped abscissa, so it costs few steps.
    fn edge_phase(
        &self,
        f: &mut LogF<'_>,
        edge: Edge,
        mut moments: Option<&mut Moments>,
    ) -> Result<f64, EdgeTrouble> {
        let mut eval =
            |t: f64| -> Result<C64, EdgeTrouble> { f(edge.point(t)).ok_or(EdgeTrouble::OnRoot) };
        let fine = self.fine as f64;
        let h_max = |t: f64| edge.max_step(t) / fine;
        let step = PHASE_STEP / fine;
        let step_max = MAX_PHASE_STEP / fine;
        let bend = BEND / fine;
        let h_min = h_max(0.0) * 0.5f64.powi(MAX_DEPTH as i32);
        // A first small step gives the slope that the first full step is checked
        // against.
        let mut h = h_max(0.0) / FIRST_STEP_DIVISOR;
        let mut total = 0.0;
        let mut t = 0.0;
        let mut g = eval(0.0)?;
        // The last accepted points (t, ln f with the phase unwrapped), newest last.
        let mut hist: Vec<(f64, C64)> = vec![(0.0, g)];
        while t < 1.0 {
            let tb = (t + if hist.len() < 2 { 0.5 * h } else { h }).min(1.0);
            let hb = tb - t;
            let gb = eval(tb)?;
            // The increment predicted by the polynomial through the last accepted points
            // (up to PREDICTOR_POINTS of them: the line through two after the first
            // step).
            let pred = (hist.len() >= 2).then(|| predicted_increment(&hist, tb));
            // The phase increment is unwrapped next to the predicted one (next to zero
            // on the first step, which alone is held to PHASE_STEP).
            let raw = gb.im - g.im;
            let (dg, bent, phase_ok) = match pred {
                Some(p) => {
                    let dg = C64::new(gb.re - g.re, p.im + wrap(raw - p.im));
                    (dg, (dg - p).norm(), dg.im.abs() <= step_max)
                }
                None => {
                    let dg = C64::new(gb.re - g.re, wrap(raw));
                    (dg, 0.0, dg.im.abs() <= step)
                }
            };
            if !phase_ok || bent > bend || !dg.re.is_finite() {
                h = 0.5 * hb;
                if h < h_min {
                    return Err(EdgeTrouble::OnRoot);
                }
                continue;
            }
            total += dg.im;
            if let Some(m) = moments.as_deref_mut() {
                m.add(edge.point(t + 0.5 * hb), dg);
            }
            t = tb;
            g = gb;
            let last = hist[hist.len() - 1].1;
            hist.push((tb, last + dg));
            if hist.len() > PREDICTOR_POINTS {
                hist.remove(0);
            }
            h = if bent < 0.5 * bend {
                (hb * 1.5).min(h_max(t))
            } else {
                hb.min(h_max(t))
            };
        }
        Ok(total)
    }

    /// The phase change along `edges` in turn.
    fn march(
        &self,
        f: &mut LogF<'_>,
        edges: &[Edge],
        mut moments: Option<&mut Moments>,
    ) -> Result<f64, EdgeTrouble> {
        let mut total = 0.0;
        for &e in edges {
            total += self.edge_phase(f, e, moments.as_deref_mut())?;
        }
        Ok(total)
    }

    /// Number of roots of `f` inside `rect` (argument principle).
    pub fn count(&self, f: &mut LogF<'_>, rect: &Rect) -> Result<usize, EdgeTrouble> {
        let s = self.s;
        let (x0, x1) = (s * rect.u0.sinh(), s * rect.u1.sinh());
        let edges = [
            Edge::Horizontal {
                y: rect.y0,
                u0: rect.u0,
                u1: rect.u1,
                s,
            },
            Edge::Vertical {
                x: x1,
                y0: rect.y0,
                y1: rect.y1,
            },
            Edge::Horizontal {
                y: rect.y1,
                u0: rect.u1,
                u1: rect.u0,
                s,
            },
            Edge::Vertical {
                x: x0,
                y0: rect.y1,
                y1: rect.y0,
            },
        ];
        let total = self.march(f, &edges, None)?;
        whole(total / (2.0 * std::f64::consts::PI))
    }

    /// Number of roots of `f` inside the rectangle symmetric about the real axis,
    /// `u0 <= asinh(Re lambda / s) <= u1`, `|Im lambda| <= y1` of `rect` (argument
    /// principle): real roots once, complex ones with their conjugates; the march's
    /// moments go into `moments` (with their mirror images).
    ///
    /// `f` is real on the real axis (`Z` has real coefficients), so the winding along
    /// the lower half is that along the upper half (the lower half is the mirror image,
    /// traversed the other way): only the right edge from the real axis up, the top edge
    /// and the left edge down to the real axis are sampled, and the phase change along
    /// them is a whole multiple of `pi`. No edge runs along the real axis, where the real
    /// roots are (the bottom edge of the upper-half rectangle of [`Self::count`] passes
    /// `delta` above each real root that is not divided out, which costs some 50
    /// evaluations per root).
    ///
    /// With `helper` (the same `f` on an evaluator of its own), the two halves of the
    /// top edge are marched side by side on two threads.
    pub fn count_symmetric(
        &self,
        f: &mut LogF<'_>,
        helper: Option<&mut LogF<'_>>,
        rect: &Rect,
        moments: &mut Moments,
    ) -> Result<usize, EdgeTrouble> {
        let s = self.s;
        let (u0, u1, y_top) = (rect.u0, rect.u1, rect.y1);
        let (x0, x1) = (s * u0.sinh(), s * u1.sinh());
        // The top edge in two halves, at the imaginary axis (or the middle, if the
        // rectangle does not reach across it): one per thread when the solve splits.
        let um = if u0 < 0.0 && u1 > 0.0 {
            0.0
        } else {
            0.5 * (u0 + u1)
        };
        let up = Edge::Vertical {
            x: x1,
            y0: 0.0,
            y1: y_top,
        };
        let down = Edge::Vertical {
            x: x0,
            y0: y_top,
            y1: 0.0,
        };
        let top = |from: f64, to: f64| Edge::Horizontal {
            y: y_top,
            u0: from,
            u1: to,
            s,
        };
        let total = match helper {
            // On one thread, the top edge in one march (no second start-up).
            None => self.march(f, &[up, top(u1, u0), down], Some(moments))?,
            Some(theirs) => {
                let mut their_moments = moments.empty_like();
                let (their_total, mine) = side_by_side(
                    || self.march(theirs, &[top(um, u0), down], Some(&mut their_moments)),
                    || self.march(f, &[up, top(u1, um)], Some(&mut *moments)),
                );
                moments.merge(&their_moments);
                mine? + their_total?
            }
        };
        whole(total / std::f64::consts::PI)
    }
}

/// The increment of `ln f` from the newest point of `hist` to `tb`, predicted by the
/// polynomial through the last [`PREDICTOR_POINTS`] points of `hist`.
fn predicted_increment(hist: &[(f64, C64)], tb: f64) -> C64 {
    let pts = &hist[hist.len().saturating_sub(PREDICTOR_POINTS)..];
    let mut v = C64::new(0.0, 0.0);
    for (i, &(ti, gi)) in pts.iter().enumerate() {
        let mut w = 1.0;
        for (j, &(tj, _)) in pts.iter().enumerate() {
            if i != j {
                w *= (tb - tj) / (ti - tj);
            }
        }
        v += gi * w;
    }
    v - hist[hist.len() - 1].1
}

/// `units` (turns, or half turns on a symmetric contour) as a count, when it is a
/// whole number (to 0.05) and not negative.
fn whole(units: f64) -> Result<usize, EdgeTrouble> {
    let r = units.round();
    if (units - r).abs() > 0.05 || r < 0.0 {
        return Err(EdgeTrouble::NotWhole);
    }
    Ok(r as usize)
}

/// Wrap a phase difference into (-pi, pi].
pub(super) fn wrap(d: f64) -> f64 {
    let tau = 2.0 * std::f64::consts::PI;
    let mut d = d % tau;
    if d > std::f64::consts::PI {
        d -= tau;
    } else if d <= -std::f64::consts::PI {
        d += tau;
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_phase_in_range() {
        assert!((wrap(3.5) - (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-15);
        assert!((wrap(-3.5) - (-3.5 + 2.0 * std::f64::consts::PI)).abs() < 1e-15);
        assert_eq!(wrap(0.25), 0.25);
    }

    #[test]
    fn counts_the_roots_of_a_polynomial() {
        // f = (z - (1 + 2i)) (z - (-3 + 5i)) (z - 40i): two inside the rectangle.
        let roots = [C64::new(1.0, 2.0), C64::new(-3.0, 5.0), C64::new(0.0, 40.0)];
        let mut f = |z: C64| {
            let v: C64 = roots.iter().map(|r| z - r).product();
            (v.norm() > 0.0).then(|| v.ln())
        };
        let counter = Counter { s: 10.0, fine: 1 };
        let rect = Rect {
            u0: (-10.0f64 / 10.0).asinh(),
            u1: (10.0f64 / 10.0).asinh(),
            y0: 0.5,
            y1: 20.0,
        };
        assert_eq!(counter.count(&mut f, &rect), Ok(2));
    }
}
