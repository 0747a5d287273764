//! The log-det evaluator: `ln f(lambda)` for the polynomial `f = det Z_full` at one
//! prepared operating point, plain or deflated by the roots located so far.
//!
//! Every other part of the solver sees the rotor only through this: it owns the
//! prepared `Z` and the factorisation storage, counts the evaluations (the figure the
//! benchmarks report), and holds the [`Divisors`], the roots that every deflated
//! evaluation divides out. Counting, the secant and the real-axis scan are written as
//! functions of an `&mut Evaluator`, so each can be changed without the others.

use num_complex::Complex64 as C64;

use crate::model::RotorModel;
use crate::solve::blocklu::{BlockLu, ilogb, pow2};
use crate::solve::structure::{BearingState, OperatingPoint, PreparedZ, Structure, bearing_states};

/// Roots of `f` at the prepared operating point that every deflated evaluation divides
/// out besides those it is given.
///
/// After a solve they are its real roots and its roots above the band, which is also
/// what the next solve follows from (see [`super::track`]).
#[derive(Debug, Clone, Default)]
pub(super) struct Divisors {
    /// Real roots of `f` located at the prepared operating point (see
    /// [`super::real_axis`]); cleared when the operating point changes.
    pub real: Vec<f64>,
    /// Roots of `f` found outside the region (above the band, mostly): a point outside
    /// a contour changes no count, and with them divided out, the secant does not find
    /// them again and the top edge passes them smoothly.
    pub outside: Vec<C64>,
}

/// `ln det Z_full` at the prepared operating point, with its factorisation storage.
pub(super) struct Evaluator {
    structure: Structure,
    prepared: PreparedZ,
    lu: BlockLu,
    /// Factorisations so far.
    pub evaluations: usize,
    /// The roots divided out of every deflated evaluation.
    pub divisors: Divisors,
}

impl Evaluator {
    /// The evaluator for `model`, prepared at standstill without oil temperature.
    pub fn new(model: &RotorModel) -> Self {
        let structure = Structure::new(model);
        let (bearings, _) = bearing_states(
            model,
            &OperatingPoint {
                speed_rad_s: 0.0,
                oil_c: None,
            },
        );
        let prepared = PreparedZ::new(&structure, &bearings, 0.0);
        let lu = BlockLu::new(structure.nodes);
        Evaluator {
            structure,
            prepared,
            lu,
            evaluations: 0,
            divisors: Divisors::default(),
        }
    }

    /// The assembled structure.
    pub fn structure(&self) -> &Structure {
        &self.structure
    }

    /// The prepared `Z`.
    pub fn prepared(&self) -> &PreparedZ {
        &self.prepared
    }

    /// Prepare `Z` for `bearings` at shaft speed `omega` (rad/s); the real roots
    /// located are forgotten when that changes the operating point.
    pub fn prepare(&mut self, bearings: &[BearingState], omega: f64) {
        if !self.prepared.is_for(bearings, omega) {
            self.prepared.refill(&self.structure, bearings, omega);
            self.divisors.real.clear();
        }
    }

    /// Prepared like `other`, with its divisors and no evaluations counted yet (a
    /// helper for a second thread).
    pub fn prepare_like(&mut self, other: &Evaluator) {
        let bearings = other.prepared.bearings.clone();
        self.prepare(&bearings, other.prepared.omega);
        self.divisors.clone_from(&other.divisors);
        self.evaluations = 0;
    }

    /// `ln det Z_full(lambda)` with the block LU twisted at node `twist` (`usize::MAX`:
    /// the forward sweep only, 0: the backward sweep only). The sweeps eliminate in
    /// different orders, so a point where one sweep's Schur complements are nearly
    /// singular (and its determinant is inaccurate) is an ordinary point for another.
    pub fn log_det_twist(&mut self, lambda: C64, twist: usize) -> Option<C64> {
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

    /// `ln det Z_full(lambda)` (forward sweep).
    pub fn log_det(&mut self, lambda: C64) -> Option<C64> {
        self.log_det_twist(lambda, usize::MAX)
    }

    /// `ln` of `f` deflated by `roots` and their conjugates, and by the [`Divisors`].
    ///
    /// The real roots lie outside every rectangle of the search (`Im lambda >= delta > 0`),
    /// so dividing them out changes no count, whether or not a located point is exactly
    /// a root (a point outside adds no winding either way). What it changes is the
    /// boundary's cost: a real root sits `delta` below the bottom edge and turns the
    /// phase by `pi` within a few `delta`, which the step control otherwise resolves by
    /// some 50 bisections per root.
    pub fn log_deflated(&mut self, lambda: C64, roots: &[C64]) -> Option<C64> {
        let v = self.log_det(lambda)?;
        // The divisor as one product (rescaled by powers of two) and one logarithm: a
        // logarithm per root would cost a tenth of the factorisation.
        let mut p = ScaledProduct::new();
        p.mul_pairs(lambda, roots.iter().chain(&self.divisors.outside));
        for &x in &self.divisors.real {
            p.mul(lambda - x);
        }
        Some(v - p.ln()?)
    }

    /// Factor `Z` at `shift` for solves (not `ln det`); whether it is regular there.
    pub fn factor_at(&mut self, shift: C64) -> bool {
        self.evaluations += 1;
        self.lu.factor(&self.prepared, shift, usize::MAX).is_ok()
    }

    /// Solve with the factorisation of the last successful [`Self::factor_at`].
    pub fn solve_in_place(&mut self, x: &mut [C64]) {
        self.lu.solve_in_place(x);
    }
}

/// A product of complex factors kept as `prod 2^exp2` (the exponent taken out after
/// each factor, exactly), so that a product of hundreds of factors of any size neither
/// overflows nor underflows.
pub(super) struct ScaledProduct {
    prod: C64,
    exp2: i64,
    zero: bool,
}

impl ScaledProduct {
    pub fn new() -> Self {
        ScaledProduct {
            prod: C64::new(1.0, 0.0),
            exp2: 0,
            zero: false,
        }
    }

    #[inline]
    pub fn mul(&mut self, z: C64) {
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

    /// Multiply by `(lambda - r)(lambda - conj r)` for each of `roots`.
    pub fn mul_pairs<'a>(&mut self, lambda: C64, roots: impl Iterator<Item = &'a C64>) {
        for r in roots {
            self.mul(lambda - r);
            self.mul(lambda - r.conj());
        }
    }

    /// `ln` of the product (imaginary part in `(-pi, pi]`); None if a factor was zero
    /// or not finite.
    pub fn ln(&self) -> Option<C64> {
        (!self.zero)
            .then(|| self.prod.ln() + C64::new(self.exp2 as f64 * std::f64::consts::LN_2, 0.0))
    }
}
