//! The structured modal solver: damped modes of
//! `(lambda^2 M + lambda (C + Omega G) + K) x = 0` in a frequency band, from the
//! block-tridiagonal form of `Z(lambda)` (pedestals condensed exactly), without the
//! dense first-order eigen solve.
//!
//! # Files
//!
//! - `mod.rs`: [`ModalSolver`], the coordinator: it runs the steps below in turn,
//!   handing each the `&mut` evaluator of `eval.rs`; and [`ModalSet`], the result.
//! - `eval.rs`: `ln det Z_full` at the prepared operating point, plain or deflated by
//!   the roots found; the evaluation count; the roots every evaluation divides out.
//! - `region.rs`: [`Region`], the rectangle that holds the band's modes, and the
//!   rectangles of the search in the mapped abscissa.
//! - `count.rs`: the argument-principle count, a pure march over a `ln f` closure.
//! - `moments.rs`: the Delves-Lyness moments that march gathers, and their roots.
//! - `locate.rs`: rounds of one count of the whole region whose moments seed the
//!   secant for what is missing.
//! - `search.rs`: the splitting search, for what the moments did not locate.
//! - `secant.rs`: the deflated secant, its root check, and filing a root found.
//! - `real_axis.rs`: the real roots (aperiodic motion): the scan, certified brackets.
//! - `seeds.rs`: a solve from nothing: starts spread over the band, the real-axis scan.
//! - `track.rs`: a solve from a neighbouring operating point: its roots followed.
//! - `parallel.rs`: the helper evaluator for a second thread.
//! - `shape.rs`: mode shapes and their whirl.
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
//! The search region `R` and its mapped abscissa are described in `region.rs`
//! ([`Region`]).
//!
//! # Threads
//!
//! Where the machine has two cores, a solve uses a second evaluator on a second thread
//! ([`ModalSolver::set_parallel`]): from nothing, it scans the real axis while this
//! one starts the seeds, then both take the remaining seeds in turn (each secant divides
//! out every root either has filed); every count marches the two halves of its top
//! edge side by side and adds their phases and moments. The roots are the same on one
//! thread (to rounding: which seed finds which root may differ).
//!
//! [`PreparedZ`]: super::structure::PreparedZ
//! [`BlockLu`]: super::blocklu::BlockLu

mod count;
mod eval;
mod locate;
mod moments;
mod parallel;
mod real_axis;
mod region;
mod search;
mod secant;
mod seeds;
mod shape;
mod track;

use std::sync::Arc;

use num_complex::Complex64 as C64;

use super::structure::{OperatingPoint, Structure, bearing_states};
use super::thermal::SolveError;
use crate::model::RotorModel;
use count::Counter;
use eval::Evaluator;
use parallel::Helper;
use track::Tracker;

pub use count::{BEND, MAX_PHASE_STEP, NEAR_U, PHASE_STEP, U_STEP_FAR, U_STEP_NEAR};
pub use region::{MIN_DAMPED_HZ, Region};
pub use shape::{Whirl, whirl_of};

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

/// The structured modal solver for one model: the evaluator (prepared `Z`,
/// factorisation storage, the roots divided out), the memory of earlier solves for
/// following, and the helper for a second thread.
pub struct ModalSolver {
    model: Arc<RotorModel>,
    ev: Evaluator,
    tracker: Tracker,
    helper: Helper,
}

impl ModalSolver {
    /// Prepare the solver for `model` (assembles the speed-independent matrices).
    pub fn new(model: impl Into<Arc<RotorModel>>) -> Self {
        let model: Arc<RotorModel> = model.into();
        ModalSolver {
            ev: Evaluator::new(&model),
            tracker: Tracker::default(),
            helper: Helper::new(model.clone()),
            model,
        }
    }

    /// Split each solve over two threads (the default where the machine has two cores
    /// or more) or keep it on the caller's: a solve from nothing runs its seeds and the
    /// real-axis scan side by side, and every count samples the two halves of its top
    /// edge side by side. The roots are the same either way; callers that already
    /// keep every core busy (the chunks of a Campbell diagram) turn it off.
    pub fn set_parallel(&mut self, on: bool) {
        self.helper.set(on);
    }

    /// The model.
    pub fn model(&self) -> &RotorModel {
        &self.model
    }

    /// The assembled structure.
    pub fn structure(&self) -> &Structure {
        self.ev.structure()
    }

    /// Evaluations of `det Z` so far (for benchmarks).
    pub fn evaluations(&self) -> usize {
        self.ev.evaluations
    }

    /// Set the operating point (speed and bearing states).
    pub fn prepare(&mut self, op: &OperatingPoint) {
        let (bearings, _) = bearing_states(&self.model, op);
        self.ev.prepare(&bearings, op.speed_rad_s);
    }

    /// The default search region at the prepared operating point.
    pub fn region(&self, max_hz: f64) -> Region {
        Region::for_model(self.ev.prepared(), max_hz)
    }

    /// `ln det Z_full(lambda)` at the prepared operating point (complex logarithm; its
    /// imaginary part is the phase of the determinant modulo 2 pi).
    pub fn log_det(&mut self, lambda: C64) -> Option<C64> {
        self.ev.log_det(lambda)
    }

    /// Shaft shape at eigenvalue `lambda`: two steps of inverse iteration on `Z` at a
    /// shift `1e-10` away, normalised to unit 2-norm with its largest entry real.
    pub fn shape(&mut self, lambda: C64) -> Vec<C64> {
        shape::shape(&mut self.ev, lambda)
    }

    /// The root of `det Z` nearest `start` at `op` (secant; None if it does not
    /// converge within `|start|` of it). For following one mode, e.g. to a crossing.
    pub fn root_near(&mut self, op: &OperatingPoint, start: C64) -> Option<C64> {
        self.prepare(op);
        let h = secant::first_step(start, 1e-7);
        secant::secant(&mut self.ev, start, h, &[], start.norm().max(1.0))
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
            result = self.solve_once(op, max_hz, guesses, fine);
            if !matches!(result, Err(SolveError::Modal(_))) {
                break;
            }
        }
        result
    }

    /// One search with the boundary sampling refined by `fine`: the guesses and the
    /// previous point's roots followed (or the seeds and the real-axis scan, from
    /// nothing), then the count with its moments, then the splitting search.
    fn solve_once(
        &mut self,
        op: &OperatingPoint,
        max_hz: f64,
        guesses: &[C64],
        fine: usize,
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
        let e0 = self.ev.evaluations;
        let prev = self.tracker.begin(&mut self.ev, op.speed_rad_s);
        self.prepare(op);
        let mut region = self.region(max_hz);
        let s = region.y_hi.max(1.0);
        let counter = Counter { s, fine };
        let mut found: Vec<C64> = Vec::new();
        let ev = &mut self.ev;
        // Continuation: polish the guesses first (each deflated by those found); with
        // the previous point's real roots, follow those and its roots above the band.
        // Followed, the real roots need no scan: one that is gone, or new, shows in the
        // count, and the moments locate what is missing.
        track::polish_guesses(ev, guesses, &region, s, &mut found);
        let follow = !guesses.is_empty() && !prev.predicted.is_empty();
        if follow {
            track::follow(ev, &prev, &region, s, &mut found);
        }
        if guesses.is_empty() {
            let mut second = self.helper.take(ev);
            seeds::seed_band(ev, second.as_deref_mut(), &region, s, &mut found);
            if let Some(h) = second {
                self.helper.put(ev, h);
            }
        }
        // When the roots found (and the real roots located) account for everything in
        // the region, or the moments locate the rest, the pieces are not needed.
        let complete = !found.is_empty()
            && locate::moment_rounds(ev, &mut self.helper, counter, &region, &mut found, follow);
        if !complete {
            search::split_search(ev, counter, &mut region, &mut found)?;
        }
        Ok(self.finish(found, region, e0))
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
            evaluations: self.ev.evaluations - e0,
        }
    }
}
