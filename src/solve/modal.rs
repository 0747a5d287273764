//! The structured modal solver: damped modes of
//! `(lambda^2 M + lambda (C + Omega G) + K) x = 0` in a frequency band, from the
//! block-tridiagonal form of `Z(lambda)` (pedestals condensed exactly), without the
//! dense first-order eigen solve.
//!
//! # Method
//!
//! The eigenvalues are the roots of the polynomial
//! `f(lambda) = det Z_full(lambda) = det Z(lambda) * prod_p det A_p(lambda)`, where `Z` is
//! the condensed node-block matrix of [`PreparedZ`] and `A_p = Zb + Zp` the 2x2 film plus
//! pedestal block that the condensation divides out (so `f` has no poles). `ln f` costs
//! one twisted block LU ([`BlockLu`], O(nodes)). Massless DOFs need nothing special: they
//! only lower the degree of `f`.
//!
//! 1. **Find** roots: secant iteration on `f` deflated by the roots already found
//!    (`f / prod (lambda - r)(lambda - conj r)`), from seeds spread over the band, or,
//!    following a neighbouring operating point (a Campbell diagram), from its modes,
//!    its real roots and the roots just above its band. The real roots of `f`
//!    (overdamped, aperiodic) are located too: sign changes on a grid of the real
//!    axis, pairs within one grid step from the convexity of `ln |f|`, or followed in
//!    a bracket that certifies each by a sign change (widened while it shows none; a
//!    root still lost is looked for on a fine local grid). Roots found above the band are
//!    kept and divided out like the others (a point outside a contour changes no
//!    count).
//! 2. **Count** what is still missing by the argument principle, along one contour
//!    around `R` and its mirror image below the real axis (`f` is real on the real
//!    axis, so only the upper half is sampled, and no edge runs along the real axis
//!    where the real roots are): sampled adaptively until the phase changes by less
//!    than [`MAX_PHASE_STEP`] and `ln f` departs from a quadratic by less than [`BEND`]
//!    between samples. Zero missing ends the search. A few missing are located from
//!    the same march's moments (Delves-Lyness; a disc around a seed when the secant
//!    runs off it); when the roots so located add up to the number missing (each
//!    checked as a root) the tally is complete, else the region is counted again.
//!    Otherwise the upper half of `R` is cut into
//!    pieces and rectangles whose count is not matched by found roots are split in two
//!    (counting one half, the other gets the rest) until every root is isolated.
//!    Repeated roots (isotropic supports) are found by deflation, not by splitting.
//!    Every point divided out inside the contour must be a distinct root (a secant
//!    stop that is not one would cancel a missing root in the count): complex roots
//!    pass a root check unless the secant converged superlinearly, real roots carry a
//!    sign change across a closed bracket.
//! 3. **Polish** each root to `1e-13` relative (the secant stops at the rounding level of
//!    `det Z`), then take its shape by two steps of inverse iteration on `Z`.
//!
//! # Search region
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
//! inside the symmetric contour of the count, and located for it). Heavily damped modes (tg9 has two
//! with damping ratios 0.94-0.97, near `Re lambda = -1300 1/s`) are well inside.
//!
//! The abscissa is sampled in `u = asinh(x / s)` (`s = 2 pi f_max`): even near the
//! origin, logarithmic far out, so the far parts of the region cost a few samples.
//!
//! # Threads
//!
//! Where the machine has two cores, a solve uses a second solver on a second thread
//! ([`ModalSolver::set_parallel`]): from nothing, it scans the real axis while this
//! one starts the seeds, then both take the remaining seeds in turn (each secant divides
//! out every root either has filed); every count marches the two halves of its top
//! edge side by side and adds their phases and moments. The roots are the same on one
//! thread (to rounding: which seed finds which root may differ).

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use num_complex::Complex64 as C64;

use super::blocklu::{BlockLu, ilogb, pow2};
use super::structure::{BearingState, OperatingPoint, PreparedZ, Structure, bearing_states};
use super::thermal::SolveError;
use crate::model::{DOF_PER_NODE, RotorModel};

/// Damped frequencies below this (Hz) count as aperiodic roots, not modes (both paths).
pub const MIN_DAMPED_HZ: f64 = 1e-4;

/// Largest phase change (rad) accepted on the first step along an edge, where there is
/// no predicted increment yet to unwrap it against.
pub const PHASE_STEP: f64 = 0.8;

/// Largest phase change (rad) accepted in any later step along an edge: the increment
/// is unwrapped next to the one predicted from the previous steps, and accepted only
/// within [`BEND`] of it, so it may be larger than [`PHASE_STEP`] where the phase turns
/// steadily (the far field of many distant roots).
pub const MAX_PHASE_STEP: f64 = 2.0;

/// Largest departure of `ln f` (complex) from the line through the previous boundary
/// step accepted in one step; see `edge_phase`.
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

/// Grid step in `u` of the real-axis scan for `-`[`REAL_SCAN_LEFT_U`] `<= u <=` [`NEAR_U`], -.
const REAL_SCAN_STEP: f64 = 0.1;

/// Second difference of `ln |f|` on the real-axis grid above which a sample is taken
/// as the sign of a pair of real roots between grid points.
const CONVEX: f64 = 0.5;

/// Roots above the band followed from one operating point to the next up to this
/// multiple of the band's top (those nearer the top edge make its march costly when
/// left in `f`).
const OUTSIDE_FOLLOWED: f64 = 1.5;

/// Half-width of the bracket, relative, in which a real root of the previous
/// operating point is looked for (see `follow_real_roots`).
const REAL_FOLLOW: f64 = 2e-3;

/// Grid step of [`ModalSolver::local_real_scan`], relative to the lost root.
const LOCAL_SCAN_STEP: f64 = 5e-3;

/// Grid points of [`ModalSolver::local_real_scan`] on either side of the lost root.
const LOCAL_SCAN_HALF: i32 = 10;

/// Widening factors of the [`REAL_FOLLOW`] bracket tried in turn (two evaluations
/// each) while `f` shows no sign change across it.
const REAL_FOLLOW_WIDEN: [f64; 3] = [1.0, 5.0, 25.0];

/// Relative width to which the real-axis scan closes a sign-change bracket.
const REAL_SCAN_TOL: f64 = 1e-13;

/// Most steps of a real secant from a grid sample or a moment seed.
const REAL_SECANT_STEPS: usize = 20;

/// Moment seeds with `|Im z| <= NEAR_REAL |z|` are tried as real roots first.
const NEAR_REAL: f64 = 0.05;

/// The real-axis scan keeps its fine step on the left out to `u = -6`
/// (`Re lambda = -177 s`): overdamped roots of stiff, heavily damped supports lie there
/// (tg9 near standstill: a pair 4 % apart near -17000 1/s).
const REAL_SCAN_LEFT_U: f64 = 6.0;

/// How much smaller `|f|` must be at an accepted root than `1e-5 |r|` away.
const ROOT_DIP: f64 = 100.0;

/// Points of the polynomial that predicts the next step along an edge (4: cubic).
const PREDICTOR_POINTS: usize = 4;

/// The first step along an edge is the largest step divided by this (it gives the
/// slope the next steps are predicted from; they grow by 1.5 from there).
const FIRST_STEP_DIVISOR: f64 = 8.0;

/// Fewest samples along any edge (before step control refines).
const MIN_SAMPLES: f64 = 8.0;

/// Relative size below which a secant step means convergence.
const STEP_TOL: f64 = 1e-13;

/// Relative step at which [`ModalSolver::secant_loose`] stops: a root above the band
/// divided out this near its place leaves the top edge as smooth as the root itself.
const LOOSE_TOL: f64 = 1e-6;

/// Secant starts spread over the band when no guesses are given.
const SEEDS: usize = 24;

/// Deepest bisection of a boundary segment before the edge is declared to touch a root.
const MAX_DEPTH: usize = 52;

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

/// Why the boundary phase could not be tracked.
#[derive(Debug, Clone, Copy, PartialEq)]
enum EdgeTrouble {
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

/// A rectangle of the search, in the mapped abscissa `u` and the ordinate `y`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rect {
    u0: f64,
    u1: f64,
    y0: f64,
    y1: f64,
}

/// The modes found in a region, with their shapes.
#[derive(Debug, Clone)]
pub struct ModalSet {
    /// Eigenvalues in the region, ascending in Im lambda, 1/s.
    pub eigenvalues: Vec<C64>,
    /// Shaft shapes (node layout, 4 entries per node, unit 2-norm), one per eigenvalue.
    pub shapes: Vec<Vec<C64>>,
    /// Number of roots the argument principle counted in the region (equal to
    /// `eigenvalues.len()`, or the solve fails).
    pub counted: usize,
    /// The region searched.
    pub region: Region,
    /// Evaluations of `det Z` used (factorisations).
    pub evaluations: usize,
}

/// The structured modal solver for one model; holds the factorisation storage.
pub struct ModalSolver {
    model: Arc<RotorModel>,
    structure: Structure,
    prepared: PreparedZ,
    lu: BlockLu,
    evaluations: usize,
    /// Sampling refinement of the boundary (1 normally; raised for a retry).
    fine: usize,
    /// Moments accumulated by the boundary march while set (see [`Moments`]).
    moments: Option<Moments>,
    /// Real roots of `f` located at the prepared operating point (see
    /// [`Self::scan_real_axis`]), divided out of `f` by every deflated evaluation.
    real: Vec<f64>,
    /// Roots of `f` found outside the region (above the band, mostly), divided out of
    /// every deflated evaluation as well: a point outside a contour changes no count,
    /// and with them divided out, the secant does not find them again and the top edge
    /// passes them smoothly.
    outside: Vec<C64>,
    /// The real roots of the solve before the previous one and its shaft speed, rad/s:
    /// with the previous solve's, they give each real root's rate of change in speed.
    real_before: (f64, Vec<f64>),
    /// Whether the last secant stopped on superlinearly falling steps (see
    /// [`Self::secant`]).
    clean_stop: bool,
    /// Whether a solve splits its independent parts over two threads (see
    /// [`Self::set_parallel`]).
    parallel: bool,
    /// The solver for the second thread (same model, prepared like this one before each
    /// use), made on first use.
    helper: Option<Box<ModalSolver>>,
}

impl ModalSolver {
    /// Prepare the solver for `model` (assembles the speed-independent matrices).
    pub fn new(model: impl Into<Arc<RotorModel>>) -> Self {
        let model: Arc<RotorModel> = model.into();
        let structure = Structure::new(&model);
        let (bearings, _) = bearing_states(
            &model,
            &OperatingPoint {
                speed_rad_s: 0.0,
                oil_c: None,
            },
        );
        let prepared = PreparedZ::new(&structure, &bearings, 0.0);
        let lu = BlockLu::new(structure.nodes);
        ModalSolver {
            model,
            structure,
            prepared,
            lu,
            evaluations: 0,
            fine: 1,
            real: Vec::new(),
            outside: Vec::new(),
            clean_stop: false,
            real_before: (f64::NAN, Vec::new()),
            moments: None,
            parallel: std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2),
            helper: None,
        }
    }

    /// Split each solve over two threads (the default where the machine has two cores
    /// or more) or keep it on the caller's: a solve from nothing runs its seeds and the
    /// real-axis scan side by side, and every count samples the two halves of its top
    /// edge side by side. The roots are the same either way; callers that already
    /// keep every core busy (the chunks of a Campbell diagram) turn it off.
    pub fn set_parallel(&mut self, on: bool) {
        self.parallel = on;
        if !on {
            self.helper = None;
        }
    }

    /// The helper solver, prepared at this one's operating point with its real roots,
    /// roots above the band and sampling refinement; None when solves do not split.
    /// Hand it back with [`Self::put_helper`].
    fn take_helper(&mut self) -> Option<Box<ModalSolver>> {
        if !self.parallel {
            return None;
        }
        let mut h = self.helper.take().unwrap_or_else(|| {
            let mut h = Box::new(ModalSolver::new(self.model.clone()));
            h.parallel = false;
            h
        });
        let bearings = self.prepared.bearings.clone();
        h.prepare_bearings(&bearings, self.prepared.omega);
        h.real.clone_from(&self.real);
        h.outside.clone_from(&self.outside);
        h.fine = self.fine;
        h.moments = None;
        h.evaluations = 0;
        Some(h)
    }

    /// Take back the helper of [`Self::take_helper`], counting its evaluations.
    fn put_helper(&mut self, h: Box<ModalSolver>) {
        self.evaluations += h.evaluations;
        self.helper = Some(h);
    }

    /// The model.
    pub fn model(&self) -> &RotorModel {
        &self.model
    }

    /// The assembled structure.
    pub fn structure(&self) -> &Structure {
        &self.structure
    }

    /// Evaluations of `det Z` so far (for benchmarks).
    pub fn evaluations(&self) -> usize {
        self.evaluations
    }

    /// Set the operating point (speed and bearing states).
    pub fn prepare(&mut self, op: &OperatingPoint) {
        let (bearings, _) = bearing_states(&self.model, op);
        self.prepare_bearings(&bearings, op.speed_rad_s);
    }

    fn prepare_bearings(&mut self, bearings: &[BearingState], omega: f64) {
        if !self.prepared.is_for(bearings, omega) {
            self.prepared.refill(&self.structure, bearings, omega);
            self.real.clear();
        }
    }

    /// The default search region at the prepared operating point.
    pub fn region(&self, max_hz: f64) -> Region {
        Region::for_model(&self.prepared, max_hz)
    }

    /// `ln det Z_full(lambda)` at the prepared operating point (complex logarithm; its
    /// imaginary part is the phase of the determinant modulo 2 pi).
    pub fn log_det(&mut self, lambda: C64) -> Option<C64> {
        self.log_det_twist(lambda, usize::MAX)
    }

    /// [`Self::log_det`] with the block LU twisted at node `twist` (`usize::MAX`: the
    /// forward sweep only, 0: the backward sweep only). The sweeps eliminate in
    /// different orders, so a point where one sweep's Schur complements are nearly
    /// singular (and its determinant is inaccurate) is an ordinary point for another.
    fn log_det_twist(&mut self, lambda: C64, twist: usize) -> Option<C64> {
        self.evaluations += 1;
        self.lu.factor(&self.prepared, lambda, twist).ok()?;
        let mut acc = self.lu.log_det();
        let l2 = lambda * lambda;
        for p in &self.prepared.pedestals {
            let [m, kh, kv, ch, cv] = p.pedestal;
            let zb = |i: usize, j: usize| p.film.k[i][j] + lambda * p.film.c[i][j];
            let a00 = zb(0, 0) + l2 * m + lambda * ch + kh;
            let a11 = zb(1, 1) + l2 * m + lambda * cv + kv;
            let det = a00 * a11 - zb(0, 1) * zb(1, 0);
            if det.norm() == 0.0 {
                return None;
            }
            acc += det.ln();
        }
        if acc.re.is_finite() && acc.im.is_finite() {
            Some(acc)
        } else {
            None
        }
    }

    /// `ln` of `f` deflated by `roots` and their conjugates, and by the real roots
    /// located by [`Self::scan_real_axis`].
    ///
    /// The real roots lie outside every rectangle of the search (`Im lambda >= delta > 0`),
    /// so dividing them out changes no count, whether or not a located point is exactly
    /// a root (a point outside adds no winding either way). What it changes is the
    /// boundary's cost: a real root sits `delta` below the bottom edge and turns the
    /// phase by `pi` within a few `delta`, which the step control otherwise resolves by
    /// some 50 bisections per root.
    fn log_deflated(&mut self, lambda: C64, roots: &[C64]) -> Option<C64> {
        let v = self.log_det(lambda)?;
        // The divisor as one product (rescaled by powers of two) and one logarithm: a
        // logarithm per root would cost a tenth of the factorisation.
        let mut p = ScaledProduct::new();
        for r in roots.iter().chain(&self.outside) {
            p.mul(lambda - r);
            p.mul(lambda - r.conj());
        }
        for &x in &self.real {
            p.mul(lambda - x);
        }
        Some(v - p.ln()?)
    }

    /// Locate the real roots of `f` (deflated by the complex roots `found`) in
    /// `x_lo..x_hi` of `region` at the prepared operating point, into the list that the
    /// deflated evaluations divide out.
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
    fn scan_real_axis(&mut self, region: &Region, s: f64, found: &[C64]) {
        self.real.clear();
        let samples = self.real_axis_samples(region, s, found);
        self.locate_real_roots(&samples, found, true);
    }

    /// The grid samples of [`Self::scan_real_axis`]: (x, sign of f, ln |f|), deflated
    /// by `found` (and the roots above the band; positive on the real axis) but not by
    /// the real roots.
    fn real_axis_samples(
        &mut self,
        region: &Region,
        s: f64,
        found: &[C64],
    ) -> Vec<(f64, f64, f64)> {
        let real = std::mem::take(&mut self.real);
        let (u_lo, u_hi) = ((region.x_lo / s).asinh(), (region.x_hi / s).asinh());
        // (x, sign of f, ln |f|), deflated by `found` (positive on the real axis).
        let mut samples = Vec::new();
        let mut u = u_lo;
        loop {
            let x = s * u.sinh();
            if let Some(l) = self.log_deflated(C64::new(x, 0.0), found) {
                samples.push((x, l.im.cos().signum(), l.re));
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
        self.real = real;
        samples
    }

    /// The real roots that `samples` (of [`Self::real_axis_samples`]) show, added to
    /// those located: each sign change refined, and with `convex`, pairs within a grid
    /// step from the convexity of `ln |f|` (which needs the complex roots near the axis
    /// divided out of the samples, see [`Self::scan_real_axis`]).
    fn locate_real_roots(&mut self, samples: &[(f64, f64, f64)], found: &[C64], convex: bool) {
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
            let view: Vec<(f64, f64, f64)> = samples
                .iter()
                .map(|&(x, sign, l)| {
                    self.real.iter().fold((x, sign, l), |(x, sg, l), &r| {
                        (x, sg * (x - r).signum(), l - (x - r).abs().ln())
                    })
                })
                .collect();
            for w in view.windows(2) {
                if w[0].1 != w[1].1 {
                    match self.illinois(w[0], w[1], found, REAL_SCAN_TOL) {
                        Some(x) if !self.real.contains(&x) => {
                            self.real.push(x);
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
                let d2 =
                    2.0 * ((c.2 - b.2) / (c.0 - b.0) - (b.2 - a.2) / (b.0 - a.0)) / (c.0 - a.0);
                if d2 * 0.25 * (c.0 - a.0).powi(2) > CONVEX {
                    tried[i + 1] = true;
                    if self.add_real_root_near(b.0, 1e-4, found) {
                        continue 'grid;
                    }
                }
            }
            break;
        }
    }

    /// A real root of `f` (deflated by `found`) between `a` and `b` (x, sign, ln |f|;
    /// signs differ), by the Illinois method, safeguarded by bisection where it
    /// stalls; None unless the bracket closes to `1e-13` relative. (The sign change
    /// is the certificate: a point returned without a closed bracket would be divided
    /// out as a root that is not there and cancel a missing one in the count.) With
    /// `ln |f|` differing by tens between the ends, the false-position point sits next
    /// to one end for many steps; bisection then halves the bracket instead.
    fn illinois(
        &mut self,
        mut a: (f64, f64, f64),
        mut b: (f64, f64, f64),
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
            let Some(l) = self.log_deflated(C64::new(x, 0.0), found) else {
                // Exactly singular: x is the root.
                return Some(x);
            };
            let c = (x, l.im.cos().signum(), l.re);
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
    fn add_real_root_near(&mut self, x: f64, first_step: f64, found: &[C64]) -> bool {
        let size = x.abs().max(1.0);
        let Some(r) = self.secant_raw(
            C64::new(x, 0.0),
            C64::new(first_step * size, 0.0),
            found,
            size,
            REAL_SECANT_STEPS,
        ) else {
            return false;
        };
        let x = r.re;
        if !(r.im.abs() <= 1e-9 * size) || self.real.iter().any(|&y| (y - x).abs() <= 1e-9 * size) {
            return false;
        }
        let h = 1e-9 * size;
        let sign = |me: &mut Self, x: f64| {
            me.log_deflated(C64::new(x, 0.0), found)
                .map(|l| l.im.cos().signum())
        };
        match (sign(self, x - h), sign(self, x + h)) {
            (Some(a), Some(b)) if a != b => {
                self.real.push(x);
                true
            }
            _ => false,
        }
    }

    /// Follow the real roots `prev` of a neighbouring operating point (predicted at
    /// this one): each is bracketed by `+-` [`REAL_FOLLOW`] of itself, widened by
    /// [`REAL_FOLLOW_WIDEN`] while `f` shows no sign change but never past the midpoints
    /// to its neighbours, and a sign change is narrowed to `REAL_FOLLOW` by the Illinois
    /// method. The sign change certifies a root in the bracket, which is all the count
    /// needs: a point divided out inside the contour cancels that root, and the bracket
    /// is far narrower than the distance to the contour. A root still lost is looked
    /// for on a fine grid around it ([`Self::local_real_scan`]), then by the secant.
    ///
    /// Returns starts for the secant where two neighbouring roots were both lost: a
    /// pair of real roots that has merged into a complex pair (a mode born from the
    /// real axis) lies near their midpoint, off the axis by about half their distance.
    fn follow_real_roots(&mut self, prev: &[f64], found: &[C64]) -> Vec<C64> {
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
            let mut located = false;
            for widen in REAL_FOLLOW_WIDEN {
                let w = widen * REAL_FOLLOW * x.abs();
                let (a, b) = ((x - w).max(lo_lim), (x + w).min(hi_lim));
                if !(a < b) {
                    break;
                }
                let sample = |me: &mut Self, x: f64| {
                    me.log_deflated(C64::new(x, 0.0), found)
                        .map(|l| (x, l.im.cos().signum(), l.re))
                };
                let (Some(sa), Some(sb)) = (sample(self, a), sample(self, b)) else {
                    break;
                };
                if sa.1 != sb.1 {
                    // A sign change certifies a root in the bracket: narrowed to the
                    // first bracket's width (the false-position point of which is
                    // good to a fraction of the next operating point's bracket), the
                    // false-position point is taken.
                    if let Some(r) = self.illinois(sa, sb, found, 2.5 * REAL_FOLLOW) {
                        self.real.push(r);
                        located = true;
                    }
                    break;
                }
                if a == lo_lim && b == hi_lim {
                    break;
                }
            }
            if !located {
                retry.push(x);
            }
        }
        let mut lost = Vec::new();
        for x in retry {
            if x != 0.0 && self.local_real_scan(x, found) {
                continue;
            }
            if !self.add_real_root_near(x, 1e-7, found) {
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

    /// Look for real roots of `f` (deflated by `found` and the real roots located) on a
    /// grid [`LOCAL_SCAN_STEP`] `|x|` apart within [`LOCAL_SCAN_HALF`] steps of `x`, for a
    /// root that following lost (a close pair whose brackets shared it, or a root that
    /// moved further than its bracket); each sign change is refined like a followed
    /// root; whether any was added.
    fn local_real_scan(&mut self, x: f64, found: &[C64]) -> bool {
        let before = self.real.len();
        let step = LOCAL_SCAN_STEP * x.abs();
        let mut prev: Option<(f64, f64, f64)> = None;
        for k in -LOCAL_SCAN_HALF..=LOCAL_SCAN_HALF {
            let xk = x + k as f64 * step;
            let Some(l) = self.log_deflated(C64::new(xk, 0.0), found) else {
                prev = None;
                continue;
            };
            // (The roots this scan adds are divided out of the later samples too.)
            let mut c = (xk, l.im.cos().signum(), l.re);
            if let Some(p) = prev {
                if p.1 != c.1 {
                    if let Some(r) = self.illinois(p, c, found, REAL_FOLLOW) {
                        self.real.push(r);
                        // Divided out of this sample too (it lies right of the root:
                        // the sign stays).
                        c.2 -= (xk - r).abs().ln();
                    }
                }
            }
            prev = Some(c);
        }
        self.real.len() > before
    }

    /// [`Self::secant`] stopped at [`LOOSE_TOL`] relative steps, without the root check: for
    /// roots outside the region, which only need to be near.
    fn secant_loose(&mut self, start: C64, h: C64, roots: &[C64], limit: f64) -> Option<C64> {
        let mut z0 = start;
        let mut l0 = self.log_deflated(z0, roots)?;
        let mut z1 = start + h;
        let mut l1 = self.log_deflated(z1, roots)?;
        for _ in 0..20 {
            let step = secant_step(l0, l1, z1 - z0, limit)?;
            z0 = z1;
            l0 = l1;
            z1 += step;
            if step.norm() <= LOOSE_TOL * z1.norm() {
                return Some(z1);
            }
            l1 = self.log_deflated(z1, roots)?;
        }
        None
    }

    /// The root of the deflated `f` in the disc of `radius` around `centre`, when the
    /// disc holds exactly one: its winding number on a circle of 32 samples (doubled
    /// once to 64 while a phase step exceeds [`PHASE_STEP`]), and its position from the
    /// first moment, `centre + (1 / 2 pi i) oint (lambda - centre) dg`, which the
    /// midpoint sum on a circle gives to a small fraction of the radius.
    fn locate_in_disc(&mut self, centre: C64, radius: f64, found: &[C64]) -> Option<C64> {
        if !(radius > 0.0) || centre.im - radius <= 0.0 {
            return None;
        }
        let mut n = 32;
        while n <= 64 {
            let point = |k: usize| {
                centre
                    + radius
                        * C64::from_polar(1.0, 2.0 * std::f64::consts::PI * k as f64 / n as f64)
            };
            let mut g = Vec::with_capacity(n + 1);
            for k in 0..n {
                g.push(self.log_deflated(point(k), found)?);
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
                let mid = centre
                    + radius
                        * C64::from_polar(
                            1.0,
                            2.0 * std::f64::consts::PI * (k as f64 + 0.5) / n as f64,
                        );
                first += (mid - centre) * d;
            }
            if smooth {
                let w = turns / (2.0 * std::f64::consts::PI);
                if (w - 1.0).abs() > 0.05 {
                    return None;
                }
                return Some(centre + first / C64::new(0.0, 2.0 * std::f64::consts::PI));
            }
            n *= 2;
        }
        None
    }

    /// Phase change of the deflated `f` along `edge` from `t = 0` to `t = 1`, by
    /// marching `g = ln f` with step control. A step is accepted when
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
    fn edge_phase(&mut self, edge: Edge, roots: &[C64]) -> Result<f64, EdgeTrouble> {
        let eval = |s: &mut Self, t: f64| -> Result<C64, EdgeTrouble> {
            s.log_deflated(edge.point(t), roots)
                .ok_or(EdgeTrouble::OnRoot)
        };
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
        let mut g = eval(self, 0.0)?;
        // The last accepted points (t, ln f with the phase unwrapped), newest last.
        let mut hist: Vec<(f64, C64)> = vec![(0.0, g)];
        while t < 1.0 {
            let tb = (t + if hist.len() < 2 { 0.5 * h } else { h }).min(1.0);
            let hb = tb - t;
            let gb = eval(self, tb)?;
            // The increment predicted by the polynomial through the last accepted points
            // (up to PREDICTOR_POINTS of them: the line through two after the first
            // step).
            let pred = (hist.len() >= 2).then(|| {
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
            });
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
            if let Some(m) = self.moments.as_mut() {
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

    /// Number of roots of the deflated `f` inside `rect` (argument principle).
    fn count(&mut self, rect: &Rect, s: f64, roots: &[C64]) -> Result<usize, EdgeTrouble> {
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
        let mut total = 0.0;
        for e in edges {
            total += self.edge_phase(e, roots)?;
        }
        let turns = total / (2.0 * std::f64::consts::PI);
        let r = turns.round();
        if (turns - r).abs() > 0.05 || r < 0.0 {
            return Err(EdgeTrouble::NotWhole);
        }
        Ok(r as usize)
    }

    /// Number of roots of the deflated `f` inside the rectangle symmetric about the real
    /// axis, `u0 <= asinh(Re lambda / s) <= u1`, `|Im lambda| <= y_top` (argument
    /// principle): real roots once, complex ones with their conjugates.
    ///
    /// `f` is real on the real axis (`Z` has real coefficients), so the winding along
    /// the lower half is that along the upper half (the lower half is the mirror image,
    /// traversed the other way): only the right edge from the real axis up, the top edge
    /// and the left edge down to the real axis are sampled, and the phase change along
    /// them is a whole multiple of `pi`. No edge runs along the real axis, where the real
    /// roots are (the bottom edge of the upper-half rectangle of [`Self::count`] passes
    /// `delta` above each real root that is not divided out, which costs some 50
    /// evaluations per root).
    fn count_symmetric(
        &mut self,
        u0: f64,
        u1: f64,
        y_top: f64,
        s: f64,
        roots: &[C64],
    ) -> Result<usize, EdgeTrouble> {
        let (x0, x1) = (s * u0.sinh(), s * u1.sinh());
        // The top edge in two halves, at the imaginary axis (or the middle, if the
        // rectangle does not reach across it): one per thread when the solve splits.
        let um = if u0 < 0.0 && u1 > 0.0 {
            0.0
        } else {
            0.5 * (u0 + u1)
        };
        let right = [
            Edge::Vertical {
                x: x1,
                y0: 0.0,
                y1: y_top,
            },
            Edge::Horizontal {
                y: y_top,
                u0: u1,
                u1: um,
                s,
            },
        ];
        let left = [
            Edge::Horizontal {
                y: y_top,
                u0: um,
                u1: u0,
                s,
            },
            Edge::Vertical {
                x: x0,
                y0: y_top,
                y1: 0.0,
            },
        ];
        let march = |me: &mut Self, edges: &[Edge]| -> Result<f64, EdgeTrouble> {
            let mut total = 0.0;
            for &e in edges {
                total += me.edge_phase(e, roots)?;
            }
            Ok(total)
        };
        let total = match self.take_helper() {
            // On one thread, the top edge in one march (no second start-up).
            None => march(
                self,
                &[
                    right[0],
                    Edge::Horizontal {
                        y: y_top,
                        u0: u1,
                        u1: u0,
                        s,
                    },
                    left[1],
                ],
            )?,
            Some(mut helper) => {
                helper.moments = self.moments.as_ref().map(Moments::empty_like);
                let (mine, theirs) = std::thread::scope(|scope| {
                    let h = scope.spawn(|| march(&mut helper, &left));
                    let mine = march(self, &right);
                    (
                        mine,
                        h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)),
                    )
                });
                if let (Some(m), Some(hm)) = (self.moments.as_mut(), helper.moments.take()) {
                    m.merge(&hm);
                }
                self.put_helper(helper);
                mine? + theirs?
            }
        };
        let halves = total / std::f64::consts::PI;
        let r = halves.round();
        if (halves - r).abs() > 0.05 || r < 0.0 {
            return Err(EdgeTrouble::NotWhole);
        }
        Ok(r as usize)
    }

    /// A root of `f` deflated by `roots`, by the secant method from `start` with a
    /// first step of `h`; None if it does not converge, runs away, or stops at a point
    /// that is not a root (see [`Self::is_root`]).
    ///
    /// A stop where the steps fell superlinearly to the rounding level (the secant's
    /// convergence to a simple root) needs no check; a stagnating one does.
    fn secant(&mut self, start: C64, h: C64, roots: &[C64], limit: f64) -> Option<C64> {
        self.clean_stop = false;
        let r = self.secant_raw(start, h, roots, limit, 80)?;
        (self.clean_stop || self.is_root(r)).then_some(r)
    }

    /// Whether `r`, where a secant stopped, is a root of `f`: evaluated with the
    /// backward sweep (or twisted in the middle, if that is singular there), `|f|` at
    /// `r` is at least [`ROOT_DIP`] times smaller than `1e-5 |r|` away. The secant also
    /// stops where its steps stagnate, which happens next to a root polished to the
    /// rounding level, but also next to a point where a Schur complement of the
    /// forward sweep is singular: there the forward determinant is noise. Such a point
    /// taken as a root would be divided out and cancel a missing mode in the count.
    fn is_root(&mut self, r: C64) -> bool {
        let h = 1e-5 * r.norm();
        if !(h > 0.0) {
            return true;
        }
        let nodes = self.structure.nodes;
        for twist in [0, nodes / 2] {
            match (
                self.log_det_twist(r, twist),
                self.log_det_twist(r + C64::new(h, 0.6 * h), twist),
            ) {
                (Some(a), Some(b)) => return b.re - a.re >= ROOT_DIP.ln(),
                (Some(_), None) => return false,
                (None, _) => continue,
            }
        }
        // Singular in every sweep: r is on the root.
        true
    }

    fn secant_raw(
        &mut self,
        start: C64,
        h: C64,
        roots: &[C64],
        limit: f64,
        max_iter: usize,
    ) -> Option<C64> {
        let mut z0 = start;
        let mut l0 = self.log_deflated(z0, roots)?;
        let mut z1 = start + h;
        let mut l1 = match self.log_deflated(z1, roots) {
            Some(v) => v,
            None => return Some(z1),
        };
        let mut last = f64::INFINITY;
        for _ in 0..max_iter {
            let step = secant_step(l0, l1, z1 - z0, limit)?;
            z0 = z1;
            l0 = l1;
            z1 += step;
            let size = z1.norm().max(1e-300);
            if step.norm() <= STEP_TOL * size || (step.norm() <= 1e-9 * size && step.norm() >= last)
            {
                self.clean_stop = step.norm() <= STEP_TOL * size
                    && last <= 1e-5 * size
                    && step.norm() <= 1e-3 * last;
                return Some(z1);
            }
            last = step.norm();
            l1 = match self.log_deflated(z1, roots) {
                Some(v) => v,
                // Landing exactly on the root makes Z singular: that is convergence.
                None => return Some(z1),
            };
        }
        None
    }

    /// Whether a square of half-width `1e-6 |r|` around `r` holds a root of `f`
    /// deflated by `found` (so that `r` repeats a root of `found`).
    fn repeated(&mut self, r: C64, s: f64, found: &[C64]) -> bool {
        let a = 1e-6 * r.norm();
        let rect = Rect {
            u0: ((r.re - a) / s).asinh(),
            u1: ((r.re + a) / s).asinh(),
            y0: r.im - a,
            y1: r.im + a,
        };
        matches!(self.count(&rect, s, found), Ok(c) if c >= 1)
    }

    /// Shaft shape at eigenvalue `lambda`: two steps of inverse iteration on `Z` at a
    /// shift `1e-10` away, normalised to unit 2-norm with its largest entry real.
    pub fn shape(&mut self, lambda: C64) -> Vec<C64> {
        let n = self.structure.nodes * DOF_PER_NODE;
        let mut x: Vec<C64> = (0..n)
            .map(|k| C64::new(1.0 + (k % 7) as f64 * 0.1, (k % 3) as f64 * 0.2))
            .collect();
        for k in 0..n {
            if self.structure.is_fixed(k) {
                x[k] = C64::new(0.0, 0.0);
            }
        }
        let mut shift = lambda * C64::new(1.0 + 1e-10, 1e-10);
        let mut ok = false;
        for _ in 0..4 {
            self.evaluations += 1;
            if self.lu.factor(&self.prepared, shift, usize::MAX).is_ok() {
                ok = true;
                break;
            }
            shift *= C64::new(1.0 + 1e-9, 1e-9);
        }
        if !ok {
            return x;
        }
        for _ in 0..2 {
            self.lu.solve_in_place(&mut x);
            for k in 0..n {
                if self.structure.is_fixed(k) {
                    x[k] = C64::new(0.0, 0.0);
                }
            }
            normalise(&mut x);
        }
        x
    }

    /// The root of `det Z` nearest `start` at `op` (secant; None if it does not
    /// converge within `|start|` of it). For following one mode, e.g. to a crossing.
    pub fn root_near(&mut self, op: &OperatingPoint, start: C64) -> Option<C64> {
        self.prepare(op);
        let a = 1e-7 * start.norm().max(1.0);
        self.secant(start, C64::new(a, a), &[], start.norm().max(1.0))
    }

    /// All modes in the band `MIN_DAMPED_HZ..=max_hz` at `op`.
    pub fn solve(&mut self, op: &OperatingPoint, max_hz: f64) -> Result<ModalSet, SolveError> {
        self.solve_from(op, max_hz, &[])
    }

    /// [`Self::solve`], trying `guesses` (e.g. the modes at a neighbouring speed) as
    /// secant starts before searching; the count decides what is still missing.
    ///
    /// When the search fails (a count that the roots found cannot match, or halves of a
    /// rectangle whose counts do not add up to its own, which means a boundary step
    /// skipped a turn of the phase), it is redone with the boundary sampled four, then
    /// sixteen times as finely; a search that still fails is an error, never a
    /// partial list.
    pub fn solve_from(
        &mut self,
        op: &OperatingPoint,
        max_hz: f64,
        guesses: &[C64],
    ) -> Result<ModalSet, SolveError> {
        let mut result = Err(SolveError::Modal(String::new()));
        for fine in [1, 4, 16] {
            self.fine = fine;
            result = self.solve_once(op, max_hz, guesses);
            if !matches!(result, Err(SolveError::Modal(_))) {
                break;
            }
        }
        self.fine = 1;
        result
    }

    fn solve_once(
        &mut self,
        op: &OperatingPoint,
        max_hz: f64,
        guesses: &[C64],
    ) -> Result<ModalSet, SolveError> {
        if !(max_hz.is_finite() && max_hz > 0.0) {
            return Err(SolveError::Input(format!(
                "the highest frequency must be positive, got {max_hz} Hz"
            )));
        }
        if !(op.speed_rad_s.is_finite() && op.speed_rad_s >= 0.0) {
            return Err(SolveError::Input(format!(
                "the shaft speed must be zero or positive, got {} rad/s",
                op.speed_rad_s
            )));
        }
        let e0 = self.evaluations;
        // The real roots and the roots above the band of the previous solve: with
        // guesses (a neighbouring operating point), they are followed as well.
        let prev_real = std::mem::take(&mut self.real);
        let prev_outside = std::mem::take(&mut self.outside);
        let prev_omega = self.prepared.omega;
        // Each real root extrapolated linearly in speed from the solve before (matched to
        // the nearest root there, within 5 %).
        // Each real root extrapolated linearly in speed from the solve before, when its
        // match there is unambiguous: the nearest root there (within 5 %), whose nearest
        // root here it is, nearer than half the gap to its neighbour here (in a close
        // pair, a match with the partner would send the prediction the wrong way).
        let predicted: Vec<f64> = {
            let (w0, before) = &self.real_before;
            let dw = prev_omega - w0;
            let nearest = |list: &[f64], x: f64, skip: Option<usize>| {
                list.iter()
                    .enumerate()
                    .filter(|(i, _)| Some(*i) != skip)
                    .map(|(i, &y)| (i, y))
                    .min_by(|a, b| (a.1 - x).abs().total_cmp(&(b.1 - x).abs()))
            };
            prev_real
                .iter()
                .enumerate()
                .map(|(i, &x)| {
                    let gap = nearest(&prev_real, x, Some(i))
                        .map_or(f64::INFINITY, |(_, z)| (z - x).abs());
                    match nearest(before, x, None) {
                        Some((_, y))
                            if dw != 0.0
                                && dw.is_finite()
                                && (y - x).abs() <= 0.05 * x.abs()
                                && (y - x).abs() < 0.5 * gap
                                && nearest(&prev_real, y, None).map(|(j, _)| j) == Some(i) =>
                        {
                            x + (x - y) * (op.speed_rad_s - prev_omega) / dw
                        }
                        _ => x,
                    }
                })
                .collect()
        };
        self.real_before = (prev_omega, prev_real.clone());
        self.prepare(op);
        let mut region = self.region(max_hz);
        let s = region.y_hi.max(1.0);
        let mut found: Vec<C64> = Vec::new();
        // Continuation: polish the guesses first (each deflated by those found).
        for &g in guesses {
            let h = C64::new(1e-7 * g.norm().max(1.0), 1e-7 * g.norm().max(1.0));
            if let Some(r) = self.secant(g, h, &found, 0.05 * g.norm().max(s)) {
                self.keep(&region, &mut found, r);
            }
        }
        let follow = !guesses.is_empty() && !prev_real.is_empty();
        if follow {
            // Roots above the band only smooth the top edge when divided out: any point
            // outside the region may be, root or not, so a loose polish will do; one
            // that has come into the band is polished in full.
            for &g in prev_outside
                .iter()
                .filter(|g| g.im <= OUTSIDE_FOLLOWED * region.y_hi)
            {
                let h = C64::new(1e-7 * g.norm().max(1.0), 1e-7 * g.norm().max(1.0));
                let Some(r) = self.secant_loose(g, h, &found, 0.05 * g.norm().max(s)) else {
                    continue;
                };
                let r = if r.im < 0.0 { r.conj() } else { r };
                if region.contains(r) {
                    if let Some(r) = self.secant(r, h, &found, 0.05 * g.norm().max(s)) {
                        self.keep(&region, &mut found, r);
                    }
                } else if r.im >= region.y_lo && !near_found(&self.outside, r) {
                    self.outside.push(r);
                }
            }
            // Modes born from the real axis since the previous operating point.
            for g in self.follow_real_roots(&predicted, &found) {
                let h = C64::new(1e-4 * g.norm(), 0.7e-4 * g.norm());
                if let Some(r) = self.secant(g, h, &found, 0.5 * g.norm()) {
                    self.keep(&region, &mut found, r);
                }
            }
        }
        // Without guesses, seed the secant along the band: lightly damped modes sit
        // near the imaginary axis, a few starts further left catch the heavily damped.
        // Then the real roots, with the complex roots found divided out (see
        // `scan_real_axis`). Followed from the previous solve, they need no scan: one
        // that is gone, or new, shows in the count, and the moments locate what is
        // missing.
        let mut scanned = !follow;
        if guesses.is_empty() {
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
            let limit = |g: C64| 0.5 * region.y_hi + g.norm();
            let step = |g: C64| C64::new(1e-4 * g.norm(), 0.7e-4 * g.norm());
            match self.take_helper() {
                None => {
                    for g in seeds {
                        if let Some(r) = self.secant(g, step(g), &found, limit(g)) {
                            self.keep(&region, &mut found, r);
                        }
                    }
                    self.scan_real_axis(&region, s, &found);
                }
                Some(mut helper) => {
                    // The helper samples the real axis and refines its sign changes
                    // (neither needs the complex roots: they are positive factors on
                    // the axis), then joins this thread in taking the seeds in turn.
                    // Each secant divides out every root either thread has filed when
                    // it starts (a seed's secant without them finds them again).
                    let next = AtomicUsize::new(0);
                    let filed = Mutex::new((found.clone(), self.outside.clone()));
                    let run = |me: &mut ModalSolver| loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&g) = seeds.get(i) else {
                            break;
                        };
                        let (now, outside) = {
                            let f = filed.lock().unwrap_or_else(|e| e.into_inner());
                            (f.0.clone(), f.1.clone())
                        };
                        me.outside = outside;
                        if let Some(r) = me.secant(g, step(g), &now, limit(g)) {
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
                    };
                    let samples = std::thread::scope(|scope| {
                        let h = scope.spawn(|| {
                            helper.real.clear();
                            let samples = helper.real_axis_samples(&region, s, &[]);
                            helper.locate_real_roots(&samples, &[], false);
                            run(&mut helper);
                            samples
                        });
                        run(self);
                        h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))
                    });
                    let (f, outside) = filed.into_inner().unwrap_or_else(|e| e.into_inner());
                    found = f;
                    self.outside = outside;
                    self.real.clone_from(&helper.real);
                    self.put_helper(helper);
                    // The samples with the complex roots divided out; then what the
                    // sign changes did not show (pairs within a grid step).
                    let samples: Vec<(f64, f64, f64)> = samples
                        .into_iter()
                        .map(|(x, sign, l)| {
                            let mut p = ScaledProduct::new();
                            for r in found.iter().chain(&self.outside) {
                                p.mul(x - r);
                                p.mul(x - r.conj());
                            }
                            (x, sign, l - p.ln().map_or(0.0, |v| v.re))
                        })
                        .collect();
                    self.locate_real_roots(&samples, &found, true);
                }
            }
        }
        // Count in the region, as a chain of pieces along Re lambda (a piece's edges are
        // sampled relative to its own width, so the band near the imaginary axis is not
        // sampled as coarsely as the far parts); nudge the pieces off a root if an edge
        // touches one.
        //
        // First one contour around the whole region: when the roots found already
        // account for everything in it (the deflated count is zero), there is nothing
        // left to search and the pieces are not needed.
        let whole = Rect {
            u0: (region.x_lo / s).asinh(),
            u1: (region.x_hi / s).asinh(),
            y0: region.y_lo,
            y1: region.y_hi,
        };
        if !found.is_empty() {
            // One contour around the region and its mirror image below the real axis:
            // when the roots found (and the real roots located) account for everything
            // in it, the deflated count is zero and there is nothing left to search. The
            // same march gives the moments of the roots still missing: when a few are,
            // they seed the secant directly (cheaper than splitting the region); a round
            // that finds some is counted again, up to MOMENT_ROUNDS times.
            for _ in 0..MOMENT_ROUNDS {
                self.moments = Some(Moments::new(
                    C64::new(-0.5 * s, 0.5 * region.y_hi),
                    C64::new(-0.5 * s, -2.0 * region.y_hi),
                    true,
                ));
                let counted = self.count_symmetric(whole.u0, whole.u1, whole.y1, s, &found);
                let moments = self.moments.take();
                let (m, mo) = match (counted, moments) {
                    (Ok(m), Some(mo)) if m <= MOMENT_MAX => (m, mo),
                    _ => break,
                };
                let before = found.len() + self.real.len();
                let (found_before, real_before) = (found.len(), self.real.len());
                for (z, spread, raw) in symmetrised(&mo.roots(m)) {
                    if z.im.abs() <= NEAR_REAL * z.norm()
                        && self.add_real_root_near(z.re, 1e-4, &found)
                    {
                        continue;
                    }
                    if z.im < 0.0 {
                        continue;
                    }
                    let h = C64::new(1e-4 * z.norm().max(1.0), 0.7e-4 * z.norm().max(1.0));
                    let limit = 0.5 * region.y_hi + z.norm();
                    if let Some(r) = self.secant(raw, h, &found, limit) {
                        if self.keep(&region, &mut found, r) {
                            continue;
                        }
                    }
                    // The mean with its mirror partner, when the seed itself was not it.
                    if raw != z {
                        if let Some(r) = self.secant(z, h, &found, limit) {
                            if self.keep(&region, &mut found, r) {
                                continue;
                            }
                        }
                    }
                    // The secant from a seed some tens of 1/s off a heavily damped mode
                    // can run to another root: then the disc around the seed locates it
                    // (one root inside: its position is the first moment).
                    let radius = (0.5 * spread).max(0.05 * z.norm());
                    if let Some(start) = self.locate_in_disc(z, radius, &found) {
                        if let Some(r) = self.secant(start, h, &found, limit) {
                            self.keep(&region, &mut found, r);
                        }
                    }
                }
                // The count said m were missing: when the roots just located add up to
                // m (a complex one with its conjugate, a real one once), the tally is
                // complete without counting again. Every one must be a distinct root
                // (see `keep`; real ones carry a sign change): the complex ones are
                // checked as roots here even where the secant converged cleanly.
                let new_real = self.real[real_before..]
                    .iter()
                    .filter(|&&x| x >= region.x_lo && x <= region.x_hi)
                    .count();
                let new_complex = found.len() - found_before;
                if 2 * new_complex + new_real == m {
                    let fresh: Vec<C64> = found[found_before..].to_vec();
                    if fresh.iter().all(|&r| self.is_root(r)) {
                        return Ok(self.finish(found, region, e0));
                    }
                }
                if found.len() + self.real.len() == before {
                    if follow && !scanned {
                        // Real roots lost in following (or born between the operating
                        // points) are what the moments locate worst: scan for them.
                        self.scan_real_axis(&region, s, &found);
                        scanned = true;
                        continue;
                    }
                    break;
                }
            }
        }
        let mut pieces = None;
        for attempt in 0..6 {
            match self.count_pieces(&region, s, &found, attempt) {
                Ok(p) => {
                    pieces = Some(p);
                    break;
                }
                Err(_) => {
                    let f = 1.0 + 1e-9 * (attempt + 1) as f64;
                    region.y_hi *= f;
                    region.y_lo *= f;
                    region.x_lo *= f;
                    region.x_hi *= f;
                }
            }
        }
        let pieces = pieces.ok_or_else(|| {
            SolveError::Modal("the boundary of the search region keeps touching a root".into())
        })?;
        let missing: usize = pieces.iter().map(|(_, c)| c).sum();
        let counted = found.len() + missing;
        for (rect, c) in pieces {
            if c > 0 {
                self.search(rect, c, s, &mut found)?;
            }
        }
        if found.len() != counted {
            return Err(SolveError::Modal(format!(
                "the argument principle counts {counted} modes in the band but {} were found",
                found.len()
            )));
        }
        Ok(self.finish(found, region, e0))
    }

    /// File a root `r` (or its conjugate) that a secant found: into `found` when it lies
    /// in `region` and is new, else into the roots outside when it lies above the real
    /// axis by at least the band's lower edge and is new; whether it went into `found`.
    /// (A root closer to the real axis is not divided out: taken for a complex pair, a
    /// real root would be divided out twice.)
    fn keep(&mut self, region: &Region, found: &mut Vec<C64>, r: C64) -> bool {
        let r = if r.im < 0.0 { r.conj() } else { r };
        if near_found(found, r) || near_found(&self.outside, r) {
            return false;
        }
        if region.contains(r) {
            found.push(r);
            true
        } else {
            if r.im >= region.y_lo {
                self.outside.push(r);
            }
            false
        }
    }

    /// The modal set of the roots `found` (all of the region's), sorted, with shapes.
    fn finish(&mut self, mut found: Vec<C64>, region: Region, e0: usize) -> ModalSet {
        found.sort_by(|a, b| a.im.total_cmp(&b.im));
        let shapes = found.iter().map(|&l| self.shape(l)).collect();
        ModalSet {
            counted: found.len(),
            eigenvalues: found,
            shapes,
            region,
            evaluations: self.evaluations - e0,
        }
    }

    /// Counts of the roots of `f` deflated by `found` in the pieces of `region`:
    /// Re lambda cut at `+-20 s` and `+-200 s` (`s = 2 pi f_max`) and just right of 0
    /// (at `0.0123 s (1 + attempt)`, so that undamped modes, Re lambda = 0, are not on
    /// the cut; a retry moves it).
    fn count_pieces(
        &mut self,
        region: &Region,
        s: f64,
        found: &[C64],
        attempt: usize,
    ) -> Result<Vec<(Rect, usize)>, EdgeTrouble> {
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
            let c = self.count(&rect, s, found)?;
            out.push((rect, c));
        }
        Ok(out)
    }

    /// Find the `want` roots of `f` (deflated by `found`) in `rect`, appending them.
    fn search(
        &mut self,
        rect0: Rect,
        want: usize,
        s: f64,
        found: &mut Vec<C64>,
    ) -> Result<(), SolveError> {
        // Each entry: a rectangle and how many roots not yet found lie in it (as counted
        // with the roots found when it was counted deflated).
        let mut queue = vec![(rect0, want, found.len())];
        let mut budget = 4000usize;
        while let Some((rect, c, known)) = queue.pop() {
            // Roots found since this rectangle was counted, inside it.
            let inside = |z: &C64| in_rect(&rect, s, *z);
            let new_here = found[known..].iter().filter(|z| inside(z)).count();
            if new_here >= c {
                if new_here > c {
                    return Err(SolveError::Modal(
                        "more roots found in a sub-rectangle than it holds".into(),
                    ));
                }
                continue;
            }
            budget = budget.checked_sub(1).ok_or_else(|| {
                SolveError::Modal("modal search did not isolate the roots".into())
            })?;
            let (x0, x1) = (s * rect.u0.sinh(), s * rect.u1.sinh());
            let width = (x1 - x0).abs().max(rect.y1 - rect.y0);
            let size = (rect.u1 - rect.u0).abs() * s + (rect.y1 - rect.y0);
            // Try the secant from the centre (in the mapped abscissa) while it finds roots
            // inside this rectangle; small rectangles hold isolated or repeated roots.
            let centre = C64::new(
                s * (0.5 * (rect.u0 + rect.u1)).sinh(),
                0.5 * (rect.y0 + rect.y1),
            );
            let mut progress = true;
            let mut remaining = c - new_here;
            while progress && remaining > 0 {
                progress = false;
                let scale = centre.norm() + (rect.y1 - rect.y0);
                let h = C64::new(1e-4 * scale, 0.7e-4 * scale);
                if let Some(r) = self.secant(centre, h, found, 4.0 * width) {
                    // A root next to a found one is taken only when a small square
                    // around it still holds a root after deflation (a repeated root,
                    // not the found one again).
                    if in_rect(&rect, s, r) && (!near_found(found, r) || self.repeated(r, s, found))
                    {
                        found.push(r);
                        remaining -= 1;
                        progress = true;
                    }
                }
            }
            if remaining == 0 {
                continue;
            }
            if size <= 1e-12 * centre.norm() {
                return Err(SolveError::Modal(format!(
                    "roots near {centre} could not be resolved"
                )));
            }
            // Split the longer side (in the mapped metric) a little off centre, so that
            // symmetric spectra (Re lambda = 0 when undamped) do not sit on the cut.
            let (a, b) = split(&rect, s);
            let mut done = false;
            let mut mismatch = None;
            for shift in [0.0, 0.037, -0.061, 0.113] {
                let (a, b) = if shift == 0.0 {
                    (a, b)
                } else {
                    split_at(&rect, s, 0.5 + 0.0137 + shift)
                };
                // Both halves are counted: their counts must add up to what the
                // rectangle holds, or some boundary was sampled too coarsely (the
                // solve is then redone with finer sampling, never accepted).
                let (ca, cb) = match (self.count(&a, s, found), self.count(&b, s, found)) {
                    (Ok(ca), Ok(cb)) => (ca, cb),
                    _ => continue,
                };
                if ca + cb != remaining {
                    mismatch = Some((ca, cb));
                    continue;
                }
                let k = found.len();
                queue.push((b, cb, k));
                queue.push((a, ca, k));
                done = true;
                break;
            }
            if !done {
                return Err(SolveError::Modal(match mismatch {
                    Some((ca, cb)) => format!(
                        "a rectangle near {centre} counts {remaining} modes but its halves {ca} and {cb}"
                    ),
                    None => "the modal search could not split a rectangle cleanly".into(),
                }));
            }
        }
        Ok(())
    }
}

/// Most roots located from the boundary's moments (more go to the splitting search).
const MOMENT_ROOTS: usize = 6;

/// Most roots located from the moments of a symmetric contour (a complex root and its
/// conjugate are two).
const MOMENT_MAX: usize = 2 * MOMENT_ROOTS;

/// Rounds of count, moments and secant before the splitting search takes over.
const MOMENT_ROUNDS: usize = 3;

/// Moments of the roots inside a contour, from the boundary march of `g = ln f`
/// (Delves and Lyness): `(1 / 2 pi i) oint w(lambda)^k dg = sum_roots w(r)^k`, with the
/// Moebius map `w = (lambda - c) / (lambda - a)` (`a` outside the region), which stays
/// bounded on the far parts of the contour where `lambda^k` would not. Summed by the
/// midpoint rule over the march's accepted steps: approximate, good for secant starts.
#[derive(Debug, Clone)]
struct Moments {
    c: C64,
    a: C64,
    /// Whether the march runs along the upper half of a contour symmetric about the real
    /// axis ([`ModalSolver::count_symmetric`]): each step then also adds its mirror
    /// image on the lower half.
    mirror: bool,
    /// `sum w^k dg`, k = 0..=MOMENT_MAX.
    sums: [C64; MOMENT_MAX + 1],
}

impl Moments {
    fn new(c: C64, a: C64, mirror: bool) -> Self {
        Moments {
            c,
            a,
            mirror,
            sums: [C64::new(0.0, 0.0); MOMENT_MAX + 1],
        }
    }

    /// The same accumulator with nothing added yet.
    fn empty_like(&self) -> Self {
        Moments::new(self.c, self.a, self.mirror)
    }

    /// Add what `other` (the same accumulator, over another part of the contour)
    /// accumulated.
    fn merge(&mut self, other: &Moments) {
        for (s, o) in self.sums.iter_mut().zip(&other.sums) {
            *s += o;
        }
    }

    /// A step of the march with midpoint `lambda` and change `dg` of `ln f`. Its
    /// mirror image runs from the conjugate of the step's end to that of its start, so
    /// `ln f` changes by `-conj(dg)` there (`f(conj l) = conj f(l)`).
    fn add(&mut self, lambda: C64, dg: C64) {
        let w = (lambda - self.c) / (lambda - self.a);
        let mut p = C64::new(1.0, 0.0);
        let (mut q, wm, dm) = if self.mirror {
            let l = lambda.conj();
            (C64::new(1.0, 0.0), (l - self.c) / (l - self.a), -dg.conj())
        } else {
            (C64::new(0.0, 0.0), C64::new(0.0, 0.0), C64::new(0.0, 0.0))
        };
        for s in self.sums.iter_mut() {
            *s += p * dg + q * dm;
            p *= w;
            q *= wm;
        }
    }

    /// Approximate locations of the `m` roots inside (`m <= MOMENT_ROOTS`): power sums
    /// to elementary symmetric functions (Newton's identities), the roots of that
    /// polynomial in `w` (Durand-Kerner), mapped back to lambda.
    fn roots(&self, m: usize) -> Vec<C64> {
        let m = m.min(MOMENT_MAX);
        let two_pi_i = C64::new(0.0, 2.0 * std::f64::consts::PI);
        let p: Vec<C64> = (0..=m).map(|k| self.sums[k] / two_pi_i).collect();
        // e_0 = 1, e_k = (1/k) sum_{i=1..k} (-1)^(i-1) e_{k-i} p_i.
        let mut e = vec![C64::new(1.0, 0.0)];
        for k in 1..=m {
            let mut acc = C64::new(0.0, 0.0);
            for i in 1..=k {
                let sign = if i % 2 == 1 { 1.0 } else { -1.0 };
                acc += sign * e[k - i] * p[i];
            }
            e.push(acc / k as f64);
        }
        // Monic polynomial w^m - e1 w^(m-1) + e2 w^(m-2) - ...: coefficients, highest first.
        let coef: Vec<C64> = (0..=m)
            .map(|k| if k % 2 == 0 { e[k] } else { -e[k] })
            .collect();
        let eval = |w: C64| coef.iter().fold(C64::new(0.0, 0.0), |acc, &c| acc * w + c);
        let mut z: Vec<C64> = (0..m)
            .map(|k| C64::new(0.4, 0.9).powu(k as u32) * 0.5)
            .collect();
        for _ in 0..200 {
            let mut moved: f64 = 0.0;
            for i in 0..m {
                let mut den = C64::new(1.0, 0.0);
                for j in 0..m {
                    if j != i {
                        den *= z[i] - z[j];
                    }
                }
                if den.norm() == 0.0 {
                    continue;
                }
                let step = eval(z[i]) / den;
                z[i] -= step;
                moved = moved.max(step.norm());
            }
            if moved < 1e-14 {
                break;
            }
        }
        // lambda = (a w - c) / (w - 1).
        z.into_iter()
            .map(|w| (self.a * w - self.c) / (w - 1.0))
            .collect()
    }
}

/// Secant starts from the moment seeds of a symmetric contour. The roots inside come
/// as conjugate pairs (and real roots), but the seeds do not quite (the moments are
/// approximate and the Moebius map is not symmetric): each seed above the real axis is
/// paired with the nearest conjugate of a seed below: `(mean, their distance as a
/// measure of its error, the seed)` (tg9 at 3600 rpm: seeds 120-150 1/s off two
/// heavily damped modes, their means 30-35 off). Seeds near the real axis are kept as
/// they are, for the real-root polish; seeds below without a partner give their
/// conjugates.
fn symmetrised(seeds: &[C64]) -> Vec<(C64, f64, C64)> {
    let ok: Vec<C64> = seeds
        .iter()
        .copied()
        .filter(|z| z.re.is_finite() && z.im.is_finite())
        .collect();
    let near_real = |z: &C64| z.im.abs() <= NEAR_REAL * z.norm();
    let mut below: Vec<Option<C64>> = ok
        .iter()
        .map(|z| (z.im < 0.0 && !near_real(z)).then_some(z.conj()))
        .collect();
    let mut out = Vec::new();
    for z in &ok {
        if near_real(z) {
            out.push((*z, 0.0, *z));
            continue;
        }
        if z.im < 0.0 {
            continue;
        }
        let best = below
            .iter()
            .enumerate()
            .filter_map(|(i, b)| b.map(|b| (i, (b - z).norm())))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((i, d)) => {
                let b = below[i].take().expect("chosen among the present");
                out.push((0.5 * (z + b), d, *z));
            }
            None => out.push((*z, 0.0, *z)),
        }
    }
    // Seeds below without a partner above: their conjugates.
    out.extend(below.into_iter().flatten().map(|z| (z, 0.0, z)));
    out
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

/// A product of complex factors kept as `prod 2^exp2` (the exponent taken out after
/// each factor, exactly), so that a product of hundreds of factors of any size neither
/// overflows nor underflows.
struct ScaledProduct {
    prod: C64,
    exp2: i64,
    zero: bool,
}

impl ScaledProduct {
    fn new() -> Self {
        ScaledProduct {
            prod: C64::new(1.0, 0.0),
            exp2: 0,
            zero: false,
        }
    }

    #[inline]
    fn mul(&mut self, z: C64) {
        self.prod *= z;
        let big = self.prod.re.abs().max(self.prod.im.abs());
        if !(big > 0.0 && big.is_finite()) {
            self.zero = true;
            self.prod = C64::new(1.0, 0.0);
            return;
        }
        let e = ilogb(big).clamp(-1022, 1022);
        if e != 0 {
            self.prod *= pow2(-e);
            self.exp2 += e as i64;
        }
    }

    /// `ln` of the product (imaginary part in `(-pi, pi]`); None if a factor was zero
    /// or not finite.
    fn ln(&self) -> Option<C64> {
        (!self.zero)
            .then(|| self.prod.ln() + C64::new(self.exp2 as f64 * std::f64::consts::LN_2, 0.0))
    }
}

/// Whether `r` is within `1e-8 |r|` of a root in `found`.
fn near_found(found: &[C64], r: C64) -> bool {
    found.iter().any(|f| (f - r).norm() <= 1e-8 * r.norm())
}

fn in_rect(rect: &Rect, s: f64, z: C64) -> bool {
    let u = (z.re / s).asinh();
    let (ua, ub) = (rect.u0.min(rect.u1), rect.u0.max(rect.u1));
    u >= ua && u < ub && z.im >= rect.y0 && z.im < rect.y1
}

fn split(rect: &Rect, s: f64) -> (Rect, Rect) {
    split_at(rect, s, 0.5 + 0.0137)
}

/// Split at fraction `f` of the longer side; the mapped abscissa counts `s` per unit.
fn split_at(rect: &Rect, s: f64, f: f64) -> (Rect, Rect) {
    let du = (rect.u1 - rect.u0).abs() * s;
    let dy = rect.y1 - rect.y0;
    if du >= dy {
        let um = rect.u0 + f * (rect.u1 - rect.u0);
        (Rect { u1: um, ..*rect }, Rect { u0: um, ..*rect })
    } else {
        let ym = rect.y0 + f * dy;
        (Rect { y1: ym, ..*rect }, Rect { y0: ym, ..*rect })
    }
}

/// Wrap a phase difference into (-pi, pi].
fn wrap(d: f64) -> f64 {
    let tau = 2.0 * std::f64::consts::PI;
    let mut d = d % tau;
    if d > std::f64::consts::PI {
        d -= tau;
    } else if d <= -std::f64::consts::PI {
        d += tau;
    }
    d
}

/// Unit 2-norm, largest entry real positive.
fn normalise(x: &mut [C64]) {
    let norm = x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
    if !(norm > 0.0) || !norm.is_finite() {
        return;
    }
    let big = x
        .iter()
        .copied()
        .max_by(|a, b| a.norm_sqr().total_cmp(&b.norm_sqr()))
        .unwrap_or(C64::new(1.0, 0.0));
    let phase = big.conj() / big.norm();
    x.iter_mut().for_each(|v| *v = *v * phase / norm);
}

/// Sense of whirl of a mode's orbit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Whirl {
    /// The orbit turns from +h toward +v, the sense of positive shaft rotation.
    Forward,
    /// The orbit turns from +v toward +h, against rotation.
    Backward,
}

impl Whirl {
    /// `"forward"` or `"backward"`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Whirl::Forward => "forward",
            Whirl::Backward => "backward",
        }
    }
}

/// Whirl of a shaft shape (node layout): at the node of largest translational
/// amplitude, the orbit `(h, v)(t) = Re((H, V) exp(lambda t))` with `Im lambda > 0`
/// turns from +h toward +v (forward, the sense of positive rotation) when
/// `Im(H conj(V)) > 0`, else backward. Also returns the share of the shaft's
/// translational motion in h, 0..1.
pub fn whirl_of(shape: &[C64]) -> (Whirl, f64) {
    let nodes = shape.len() / DOF_PER_NODE;
    let (mut eh, mut ev) = (0.0, 0.0);
    let mut best = (0.0, C64::new(0.0, 0.0), C64::new(0.0, 0.0));
    for k in 0..nodes {
        let (h, v) = (shape[DOF_PER_NODE * k], shape[DOF_PER_NODE * k + 1]);
        eh += h.norm_sqr();
        ev += v.norm_sqr();
        let a = h.norm_sqr() + v.norm_sqr();
        if a > best.0 {
            best = (a, h, v);
        }
    }
    let sense = (best.1 * best.2.conj()).im;
    let whirl = if sense > 0.0 {
        Whirl::Forward
    } else {
        Whirl::Backward
    };
    let share = if eh + ev > 0.0 { eh / (eh + ev) } else { 0.5 };
    (whirl, share)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetrised_seeds_average_each_pair_and_keep_real_ones() {
        let r = C64::new(-900.0, 400.0);
        let seeds = [
            r + C64::new(-40.0, 60.0),
            C64::new(-500.0, 1.0),
            r.conj() + C64::new(40.0, 60.0),
        ];
        let out = symmetrised(&seeds);
        assert_eq!(out.len(), 2, "{out:?}");
        // The pair's mean is the root here (errors mirror each other), with their
        // distance as the spread.
        assert!((out[0].0 - r).norm() < 1e-12, "{out:?}");
        assert!((out[0].1 - (80.0f64.powi(2) + 120.0f64.powi(2)).sqrt()).abs() < 1e-12);
        assert_eq!(out[0].2, seeds[0]);
        assert_eq!(out[1], (C64::new(-500.0, 1.0), 0.0, C64::new(-500.0, 1.0)));
    }

    #[test]
    fn wrap_keeps_phase_in_range() {
        assert!((wrap(3.5) - (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-15);
        assert!((wrap(-3.5) - (-3.5 + 2.0 * std::f64::consts::PI)).abs() < 1e-15);
        assert_eq!(wrap(0.25), 0.25);
    }

    #[test]
    fn whirl_rule_follows_the_orbit() {
        // H = 1, V = -i: h = cos(w t), v = sin(w t), turning from +h toward +v.
        let fwd = vec![
            C64::new(1.0, 0.0),
            C64::new(0.0, -1.0),
            C64::new(0.0, 0.0),
            C64::new(0.0, 0.0),
        ];
        assert_eq!(whirl_of(&fwd).0, Whirl::Forward);
        let bwd = vec![
            C64::new(1.0, 0.0),
            C64::new(0.0, 1.0),
            C64::new(0.0, 0.0),
            C64::new(0.0, 0.0),
        ];
        assert_eq!(whirl_of(&bwd).0, Whirl::Backward);
    }
}
