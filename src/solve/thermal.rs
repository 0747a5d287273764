//! The thermal eigenvalue of eqs. (11)-(14) by elimination of the structure
//! (PHYSICS.md §4): with `Z(l) = l^2 M + l (C + Omega G) + K` and the thermal receptance
//! `H(l) = S Z(l)^-1 K_R I`, the thermal eigenvalue solves
//! `det(l I + Q - Omega Pi R H(l)) = 0`.
//!
//! We write `l = i Omega + s` and use circular coordinates per hot spot (forward and
//! backward whirl, `v = (1, -i)/sqrt 2`, `w = (1, i)/sqrt 2`), where `Q + i Omega` is
//! diagonal, `diag(q, q + 2 i Omega)`. The thermal exponent s (alpha + i (nu - Omega),
//! exactly what the 1X phasor shows) is then the eigenvalue near `-q` of a small matrix,
//! found without the cancellation that computing `alpha` from `lambda ~ i Omega` costs.

use std::sync::Arc;

use nalgebra::{Complex, DMatrix};
use num_complex::Complex64 as C64;

use super::blocklu::BlockLu;
use super::structure::{BearingState, OperatingPoint, PreparedZ, Structure, bearing_states};
use crate::model::{DOF_PER_NODE, RotorModel};
use crate::physics::Direction;
use crate::physics::HeatLaw;

/// One hot spot taking part in a thermal eigenvalue problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalSpec {
    /// Index into `model.hot_spots`.
    pub hot_spot: usize,
    /// Heat law.
    pub law: HeatLaw,
    /// The law's own parameter: p [-], or p* [s^2] for the acceleration law.
    pub param: f64,
    /// Heat removal q, 1/s.
    pub q_per_s: f64,
}

impl ThermalSpec {
    /// The model's own parameters of hot spot `index` at oil temperature `oil_c`.
    pub fn from_model(model: &RotorModel, index: usize, oil_c: Option<f64>) -> Self {
        let h = &model.hot_spots[index];
        let (param, q) = h.params.at(oil_c);
        ThermalSpec {
            hot_spot: index,
            law: h.law,
            param,
            q_per_s: q,
        }
    }

    /// `p` of `P = -p Omega R(phi)` at speed `omega` (rad/s).
    pub fn effective_p(&self, omega: f64) -> f64 {
        self.law.effective_p(self.param, omega)
    }
}

/// A thermal eigenvalue `lambda = alpha + i nu` at one operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThermalEigenvalue {
    /// Real part alpha, 1/s (positive: increasing spiral).
    pub alpha_per_s: f64,
    /// `nu - Omega`, rad/s: the spiral's angular rate on the polar plot (negative:
    /// against rotation).
    pub spiral_rate_rad_s: f64,
    /// Shaft speed Omega, rad/s.
    pub speed_rad_s: f64,
    /// Index of the hot spot whose eigenvalue this is (the one it tends to at p -> 0).
    pub hot_spot: usize,
    /// Iterations (fast) or polishing steps (dense) used.
    pub iterations: usize,
}

impl ThermalEigenvalue {
    /// Imaginary part nu, rad/s.
    pub fn nu_rad_s(&self) -> f64 {
        self.speed_rad_s + self.spiral_rate_rad_s
    }
    /// The 1X-phasor exponent `s = alpha + i (nu - Omega)`, 1/s.
    pub fn phasor_exponent(&self) -> C64 {
        C64::new(self.alpha_per_s, self.spiral_rate_rad_s)
    }
    /// Spiral period `2 pi / |nu - Omega|` (eq. 13), s; infinite when nu = Omega.
    pub fn period_s(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.spiral_rate_rad_s.abs()
    }
    /// Sense of the spiral (eq. 13's rule).
    pub fn direction(&self) -> Direction {
        if self.spiral_rate_rad_s < 0.0 {
            Direction::AgainstRotation
        } else {
            Direction::WithRotation
        }
    }
}

/// Why a thermal eigenvalue could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// `Z(lambda)` was singular at an iterate.
    #[error(
        "the structure's dynamic stiffness is singular at the thermal eigenvalue (a structural eigenvalue coincides with it)"
    )]
    Singular,
    /// The iteration did not converge.
    #[error("the thermal eigenvalue iteration did not converge ({0})")]
    NoConvergence(String),
    /// The structured modal search could not account for every mode it counted (the
    /// count and the roots found disagree even with the finest boundary sampling).
    #[error("the modal search failed ({0})")]
    Modal(String),
    /// The request itself is unusable (one sentence).
    #[error("{0}")]
    Input(String),
}

/// Transformation to circular coordinates: `V = [[1, 1], [-i, i]] / sqrt 2`.
fn to_circular(b: [[C64; 2]; 2]) -> [[C64; 2]; 2] {
    // V^-1 B V with V^-1 = [[1, i], [1, -i]] / sqrt 2.
    let i = C64::new(0.0, 1.0);
    let v = [[C64::new(1.0, 0.0), C64::new(1.0, 0.0)], [-i, i]];
    let vi = [[C64::new(1.0, 0.0), i], [C64::new(1.0, 0.0), -i]];
    let mut bv = [[C64::new(0.0, 0.0); 2]; 2];
    for r in 0..2 {
        for c in 0..2 {
            bv[r][c] = b[r][0] * v[0][c] + b[r][1] * v[1][c];
        }
    }
    let mut out = [[C64::new(0.0, 0.0); 2]; 2];
    for r in 0..2 {
        for c in 0..2 {
            out[r][c] = 0.5 * (vi[r][0] * bv[0][c] + vi[r][1] * bv[1][c]);
        }
    }
    out
}

/// Rotation by the heat-law angle phi (from +h toward +v).
fn rotation(phi: f64) -> [[f64; 2]; 2] {
    let (s, c) = phi.sin_cos();
    [[c, -s], [s, c]]
}

/// The thermal system in circular coordinates at exponent s:
/// `A(s) = diag(-q_k, -q_k - 2 i Omega) + V^-1 Omega Pi R H(i Omega + s) V`, whose
/// eigenvalues are the thermal exponents.
pub fn circular_system(specs: &[ThermalSpec], omega: f64, h: &DMatrix<C64>) -> DMatrix<C64> {
    let n = specs.len();
    let mut a = DMatrix::<C64>::zeros(2 * n, 2 * n);
    for (i, si) in specs.iter().enumerate() {
        let rot = rotation(si.law.angle_rad());
        let pe = si.effective_p(omega) * omega;
        for j in 0..n {
            let hij = [
                [h[(2 * i, 2 * j)], h[(2 * i, 2 * j + 1)]],
                [h[(2 * i + 1, 2 * j)], h[(2 * i + 1, 2 * j + 1)]],
            ];
            let bc = coupling_block(pe, &rot, &hij);
            for r in 0..2 {
                for c in 0..2 {
                    a[(2 * i + r, 2 * j + c)] = bc[r][c];
                }
            }
        }
        a[(2 * i, 2 * i)] -= si.q_per_s;
        a[(2 * i + 1, 2 * i + 1)] -= C64::new(si.q_per_s, 2.0 * omega);
    }
    a
}

/// `V^-1 pe R H V`: one hot-spot pair's block of the circular system.
#[inline]
fn coupling_block(pe: f64, rot: &[[f64; 2]; 2], h: &[[C64; 2]; 2]) -> [[C64; 2]; 2] {
    let mut b = [[C64::new(0.0, 0.0); 2]; 2];
    for r in 0..2 {
        for c in 0..2 {
            b[r][c] = pe * (rot[r][0] * h[0][c] + rot[r][1] * h[1][c]);
        }
    }
    to_circular(b)
}

/// One hot spot alone: the forward-whirl exponent `F(s)` of [`forward_block`] for the
/// 2x2 receptance `h` (no allocation; the same arithmetic as
/// [`circular_system`] + [`forward_block`] + [`nearest_eigenvalue`]).
fn single_exponent(spec: &ThermalSpec, omega: f64, h: &[[C64; 2]; 2], s: C64) -> Option<C64> {
    let rot = rotation(spec.law.angle_rad());
    let pe = spec.effective_p(omega) * omega;
    let mut a = coupling_block(pe, &rot, h);
    a[0][0] -= spec.q_per_s;
    a[1][1] -= C64::new(spec.q_per_s, 2.0 * omega);
    let abb = a[1][1] - s;
    if abb.norm() == 0.0 || !abb.norm().is_finite() {
        return None;
    }
    Some(a[0][0] - a[0][1] * (a[1][0] / abb))
}

/// The eigenvalue of the small matrix `a` nearest `target` (closed form up to 2x2).
pub fn nearest_eigenvalue(a: &DMatrix<C64>, target: C64) -> Option<C64> {
    match a.nrows() {
        0 => None,
        1 => Some(a[(0, 0)]),
        2 => {
            let (p, q, r, s) = (a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
            let half = 0.5 * (p - s);
            let mut root = (half * half + q * r).sqrt();
            if (root.conj() * half).re < 0.0 {
                root = -root;
            }
            // Stable forms of the two roots: p + qr/(root + half) and s - qr/(root + half).
            let den = root + half;
            let (e1, e2) = if den.norm() > 0.0 {
                (p + q * r / den, s - q * r / den)
            } else {
                (p, s)
            };
            Some(if (e1 - target).norm() <= (e2 - target).norm() {
                e1
            } else {
                e2
            })
        }
        _ => {
            let m: DMatrix<Complex<f64>> = a.map(|z| Complex::new(z.re, z.im));
            let ev = m.schur().eigenvalues()?;
            ev.iter()
                .map(|z| C64::new(z.re, z.im))
                .min_by(|x, y| (x - target).norm().total_cmp(&(y - target).norm()))
        }
    }
}

/// The thermal exponents near `-q_k` are the eigenvalues of the forward-whirl block
/// after eliminating the backward-whirl components (which sit near `-q - 2 i Omega`):
/// `F(s) = A_ff - A_fb (A_bb - s)^-1 A_bf`. Its entries are of the size of q and
/// `p Omega H`, so its eigenvalues carry no rounding of order `Omega`.
pub fn forward_block(a: &DMatrix<C64>, s: C64) -> Option<DMatrix<C64>> {
    let n = a.nrows() / 2;
    let f: Vec<usize> = (0..n).map(|k| 2 * k).collect();
    let b: Vec<usize> = (0..n).map(|k| 2 * k + 1).collect();
    let sub = |rows: &[usize], cols: &[usize]| {
        DMatrix::<C64>::from_fn(rows.len(), cols.len(), |i, j| a[(rows[i], cols[j])])
    };
    let mut abb = sub(&b, &b);
    for k in 0..n {
        abb[(k, k)] -= s;
    }
    let x = abb.lu().solve(&sub(&b, &f))?;
    Some(sub(&f, &f) - sub(&f, &b) * x)
}

/// Solve the thermal exponent of hot spot `k` (index into `specs`) by secant-accelerated
/// fixed-point iteration `s <- eig_near(F(s))`, with `receptance(s)` giving
/// `H(i Omega + s)`. Shared by the fast and the dense solver (they differ in H).
pub fn solve_exponent(
    specs: &[ThermalSpec],
    k: usize,
    omega: f64,
    mut receptance: impl FnMut(C64) -> Result<DMatrix<C64>, SolveError>,
    start: C64,
) -> Result<(C64, usize), SolveError> {
    let g = |s: C64| -> Result<C64, SolveError> {
        let h = receptance(s)?;
        let a = circular_system(specs, omega, &h);
        let mu = forward_block(&a, s)
            .and_then(|f| nearest_eigenvalue(&f, s))
            .ok_or_else(|| SolveError::NoConvergence("eigenvalues of the thermal block".into()))?;
        Ok(mu - s)
    };
    secant(g, specs[k].q_per_s.abs(), start)
}

/// Secant-accelerated fixed-point iteration on `g(s) = mu(s) - s` from `start`; `q`
/// (1/s) sets the scale of the convergence test. Returns the root and the number of
/// evaluations of `g`.
fn secant(
    mut g: impl FnMut(C64) -> Result<C64, SolveError>,
    q: f64,
    start: C64,
) -> Result<(C64, usize), SolveError> {
    let mut s0 = start;
    let mut g0 = g(s0)?;
    let mut s1 = s0 + g0;
    let mut iterations = 1;
    let mut last_step = g0.norm();
    loop {
        let g1 = g(s1)?;
        iterations += 1;
        if !g1.re.is_finite() || !g1.im.is_finite() {
            return Err(SolveError::NoConvergence("non-finite iterate".into()));
        }
        let den = g1 - g0;
        // Secant on g(s) = mu(s) - s; the plain fixed-point step when the secant
        // denominator is unusable or the secant step is wild.
        let step = if den.norm() > 0.0 {
            -g1 * (s1 - s0) / den
        } else {
            g1
        };
        let step = if step.norm().is_finite() && step.norm() <= 10.0 * g1.norm() {
            step
        } else {
            g1
        };
        s0 = s1;
        g0 = g1;
        s1 += step;
        let size = s1.norm().max(q);
        // The secant converges superlinearly (error of the new iterate about
        // step^2 / previous step); the coupling is weak (p small), so this estimate is
        // reliable and saves the confirming evaluation. Also stop when stagnant at the
        // rounding level of the receptance.
        let predicted_error = step.norm() * step.norm() / last_step;
        if step.norm() <= 1e-13 * size
            || g1.norm() == 0.0
            || predicted_error <= 1e-14 * size
            || (iterations > 6 && step.norm() <= 1e-10 * size && step.norm() >= last_step)
        {
            return Ok((s1, iterations));
        }
        last_step = step.norm();
        if iterations > 60 {
            return Err(SolveError::NoConvergence(format!(
                "60 iterations, last step {:.3e} 1/s",
                step.norm()
            )));
        }
    }
}

/// The thermal exponent of hot spot `k` when several hot spots act together: followed
/// by continuation from p = 0 (where it is `-q_k`), scaling every heat parameter by
/// t = 1/8, 2/8, ..., 1, so that "the eigenvalue of hot spot k" is well defined even when
/// the hot spots couple strongly. With one hot spot this is [`solve_exponent`].
pub fn track_exponent(
    specs: &[ThermalSpec],
    k: usize,
    omega: f64,
    mut receptance: impl FnMut(C64) -> Result<DMatrix<C64>, SolveError>,
    start: C64,
) -> Result<(C64, usize), SolveError> {
    // `start` is used with a single hot spot only; several are followed from p = 0.
    if specs.len() == 1 {
        return solve_exponent(specs, k, omega, receptance, start);
    }
    const STEPS: usize = 8;
    let mut s = C64::new(-specs[k].q_per_s, 0.0);
    let mut total = 0;
    for step in 1..=STEPS {
        let t = step as f64 / STEPS as f64;
        let scaled: Vec<ThermalSpec> = specs
            .iter()
            .map(|x| ThermalSpec {
                param: x.param * t,
                ..*x
            })
            .collect();
        let (sn, it) = solve_exponent(&scaled, k, omega, &mut receptance, s)?;
        s = sn;
        total += it;
    }
    Ok((s, total))
}

/// The fast solver: block-tridiagonal factorisations of `Z(lambda)` along the train.
/// Holds all storage, so repeated solves do not allocate per factorisation.
pub struct FastSolver {
    model: Arc<RotorModel>,
    structure: Structure,
    /// `K_R I` per hot spot, two columns (unit bow in h, unit bow in v), node layout.
    kri: Vec<[Vec<C64>; 2]>,
    /// Per hot spot and column, the first and last node where `K_R I` is nonzero
    /// (the bow's thermal moments sit at the ends of the heated length).
    kri_support: Vec<[(usize, usize); 2]>,
    /// `Z` at the operating point of the last factorisation.
    prepared: Option<PreparedZ>,
    /// The last complete factorisation (by [`Self::factor`] or [`Self::receptance`]).
    lu: BlockLu,
    /// The eigenvalue iteration's factorisations (kept apart, so that
    /// [`Self::solve_in_place`] and [`Self::log_det`] mean the last `factor` or
    /// `receptance` whatever eigenvalues were computed since).
    hot: BlockLu,
    work: Vec<C64>,
    factorisations: usize,
}

impl FastSolver {
    /// Prepare the solver for `model` (assembles the speed-independent matrices).
    pub fn new(model: impl Into<Arc<RotorModel>>) -> Self {
        let model: Arc<RotorModel> = model.into();
        let structure = Structure::new(&model);
        let kri: Vec<[Vec<C64>; 2]> = model
            .hot_spots
            .iter()
            .map(|h| kr_times_shape(&structure, &h.shape.deflection, &h.shape.slope))
            .collect();
        let n = structure.nodes;
        let kri_support = kri
            .iter()
            .map(|cols| cols.each_ref().map(|c| support(c)))
            .collect();
        FastSolver {
            model,
            prepared: None,
            lu: BlockLu::new(n),
            hot: BlockLu::new(n),
            work: vec![C64::new(0.0, 0.0); n * DOF_PER_NODE],
            structure,
            kri,
            kri_support,
            factorisations: 0,
        }
    }

    /// The model this solver works on.
    pub fn model(&self) -> &RotorModel {
        &self.model
    }

    /// The shared model.
    pub fn model_arc(&self) -> Arc<RotorModel> {
        self.model.clone()
    }

    /// The assembled speed-independent structure.
    pub fn structure(&self) -> &Structure {
        &self.structure
    }

    /// Number of factorisations of `Z` done so far (for benchmarks).
    pub fn factorisations(&self) -> usize {
        self.factorisations
    }

    /// Factorise `Z(lambda)` for `bearings` at speed `omega`.
    pub fn factor(
        &mut self,
        bearings: &[BearingState],
        omega: f64,
        lambda: C64,
    ) -> Result<(), SolveError> {
        self.factor_at(bearings, omega, lambda, usize::MAX, true)
    }

    /// [`Self::factor`] twisted at node `twist` (see `blocklu`), into the current
    /// factorisation when `complete`, else into the eigenvalue iteration's. The real coefficient
    /// blocks of the operating point are kept for the next call with the same speed
    /// and bearing states.
    fn factor_at(
        &mut self,
        bearings: &[BearingState],
        omega: f64,
        lambda: C64,
        twist: usize,
        complete: bool,
    ) -> Result<(), SolveError> {
        match &mut self.prepared {
            Some(p) if p.is_for(bearings, omega) => {}
            Some(p) => p.refill(&self.structure, bearings, omega),
            None => self.prepared = Some(PreparedZ::new(&self.structure, bearings, omega)),
        }
        let z = self.prepared.as_ref().expect("prepared above");
        self.factorisations += 1;
        let lu = if complete {
            &mut self.lu
        } else {
            &mut self.hot
        };
        lu.factor(z, lambda, twist)
            .map_err(|_| SolveError::Singular)
    }

    /// `ln det Z(lambda)` of the last factorisation.
    pub fn log_det(&self) -> C64 {
        self.lu.log_det()
    }

    /// A natural frequency (root of `det Z`) near `start`, by Newton's method on
    /// `det Z` with the logarithmic derivative taken by a complex finite difference.
    /// Independent of the dense eigen solve; used to check and refine modes.
    pub fn structural_root(&mut self, op: &OperatingPoint, start: C64) -> Result<C64, SolveError> {
        let (bearings, _) = bearing_states(&self.model, op);
        // Secant on det Z normalised by its value at the start (log-det keeps it in range).
        self.factor(&bearings, op.speed_rad_s, start)?;
        let reference = self.lu.log_det();
        let det = |s: &mut Self, l: C64| -> Result<C64, SolveError> {
            s.factor(&bearings, op.speed_rad_s, l)?;
            Ok((s.lu.log_det() - reference).exp())
        };
        let mut l0 = start;
        let mut f0 = C64::new(1.0, 0.0);
        let mut l1 = start * C64::new(1.0 + 1e-6, 1e-6);
        let mut f1 = det(self, l1)?;
        let mut last = f64::INFINITY;
        for _ in 0..60 {
            let den = f1 - f0;
            if den.norm() == 0.0 || !den.norm().is_finite() {
                break;
            }
            let step = -f1 * (l1 - l0) / den;
            l0 = l1;
            f0 = f1;
            l1 += step;
            // Converged, or rattling at the rounding level of det Z.
            if step.norm() <= 1e-12 * l1.norm()
                || (step.norm() <= 1e-9 * l1.norm() && step.norm() >= last)
            {
                return Ok(l1);
            }
            last = step.norm();
            f1 = match det(self, l1) {
                Ok(f) => f,
                // Landing exactly on the root makes Z singular: that is convergence.
                Err(SolveError::Singular) => return Ok(l1),
                Err(e) => return Err(e),
            };
        }
        Err(SolveError::NoConvergence(format!(
            "no root of det Z near {start}"
        )))
    }

    /// Solve `Z x = b` with the last factorisation (b in node layout, overwritten).
    pub fn solve_in_place(&self, b: &mut [C64]) {
        self.lu.solve_in_place(b)
    }

    /// Thermal receptance `H(lambda)` (2n x 2n for the hot spots `spots`): row `2i + r`
    /// is translation r (h, v) at hot spot i's node, column `2j + c` a unit bow of hot
    /// spot j in plane c. Dimensionless (m per m of bow).
    pub fn receptance(
        &mut self,
        bearings: &[BearingState],
        omega: f64,
        lambda: C64,
        spots: &[usize],
    ) -> Result<DMatrix<C64>, SolveError> {
        let n = spots.len();
        let mut h = DMatrix::<C64>::zeros(2 * n, 2 * n);
        self.receptance_with(bearings, omega, lambda, spots, true, |i, j, v| {
            h[(i, j)] = v
        })?;
        Ok(h)
    }

    /// The 2x2 receptance of one hot spot (as [`Self::receptance`], without allocation
    /// and without replacing the factorisation [`Self::solve_in_place`] uses).
    pub fn receptance_one(
        &mut self,
        bearings: &[BearingState],
        omega: f64,
        lambda: C64,
        spot: usize,
    ) -> Result<[[C64; 2]; 2], SolveError> {
        let mut h = [[C64::new(0.0, 0.0); 2]; 2];
        self.receptance_with(bearings, omega, lambda, &[spot], false, |i, j, v| {
            h[i][j] = v
        })?;
        Ok(h)
    }

    /// Factorise `Z(lambda)` twisted at the first hot spot's node and hand each entry
    /// `(row, column, value)` of the receptance to `put`. `K_R I` is zero outside a few
    /// nodes and only hot-spot nodes are wanted, so the solves touch only the nodes
    /// between those and the twist. With `complete`, the factorisation becomes the
    /// current one for [`Self::solve_in_place`]; without, it goes to separate storage
    /// and the current one is untouched.
    fn receptance_with(
        &mut self,
        bearings: &[BearingState],
        omega: f64,
        lambda: C64,
        spots: &[usize],
        complete: bool,
        mut put: impl FnMut(usize, usize, C64),
    ) -> Result<(), SolveError> {
        let node_of = |k: usize| self.model.hot_spots[k].node;
        let twist = spots.first().map_or(usize::MAX, |&k| node_of(k));
        let lo = spots.iter().map(|&k| node_of(k)).min().unwrap_or(0);
        let hi = spots.iter().map(|&k| node_of(k)).max().unwrap_or(0);
        self.factor_at(bearings, omega, lambda, twist, complete)?;
        let lu = if complete { &self.lu } else { &self.hot };
        let t = lu.twist();
        for (j, &sj) in spots.iter().enumerate() {
            for c in 0..2 {
                let (first, last) = self.kri_support[sj][c];
                // `work` is all zero between calls; the solve writes only inside
                // `a..=b` (in nodes), cleared again below.
                let a = first.min(lo).min(t);
                let b = last.max(hi).max(t);
                let range = DOF_PER_NODE * first..DOF_PER_NODE * (last + 1);
                self.work[range.clone()].copy_from_slice(&self.kri[sj][c][range]);
                lu.solve_sparse(&mut self.work, first, last, lo, hi);
                for (i, &si) in spots.iter().enumerate() {
                    let node = self.model.hot_spots[si].node;
                    put(2 * i, 2 * j + c, self.work[DOF_PER_NODE * node]);
                    put(2 * i + 1, 2 * j + c, self.work[DOF_PER_NODE * node + 1]);
                }
                self.work[DOF_PER_NODE * a..DOF_PER_NODE * (b + 1)].fill(C64::new(0.0, 0.0));
            }
        }
        Ok(())
    }

    /// Thermal eigenvalues at `op` for the hot spots `specs` acting together: one per
    /// hot spot (the one that tends to `-q + i Omega` of that hot spot as p -> 0),
    /// in the order of `specs`.
    pub fn eigenvalues(
        &mut self,
        op: &OperatingPoint,
        specs: &[ThermalSpec],
    ) -> Result<Vec<ThermalEigenvalue>, SolveError> {
        check_specs(&self.model, op, specs)?;
        let (bearings, _) = bearing_states(&self.model, op);
        let spots: Vec<usize> = specs.iter().map(|s| s.hot_spot).collect();
        let omega = op.speed_rad_s;
        let mut out = Vec::with_capacity(specs.len());
        for k in 0..specs.len() {
            if specs.len() == 1 {
                // One hot spot: the same iteration as `solve_exponent`, on stack arrays.
                let spec = specs[0];
                let (s, it) = secant(
                    |s| {
                        let h = self.receptance_one(
                            &bearings,
                            omega,
                            C64::new(0.0, omega) + s,
                            spec.hot_spot,
                        )?;
                        let mu = single_exponent(&spec, omega, &h, s).ok_or_else(|| {
                            SolveError::NoConvergence("eigenvalues of the thermal block".into())
                        })?;
                        Ok(mu - s)
                    },
                    spec.q_per_s.abs(),
                    C64::new(-spec.q_per_s, 0.0),
                )?;
                out.push(ThermalEigenvalue {
                    alpha_per_s: s.re,
                    spiral_rate_rad_s: s.im,
                    speed_rad_s: omega,
                    hot_spot: spec.hot_spot,
                    iterations: it,
                });
                continue;
            }
            let (s, it) = track_exponent(
                specs,
                k,
                omega,
                |s| self.receptance(&bearings, omega, C64::new(0.0, omega) + s, &spots),
                C64::new(-specs[k].q_per_s, 0.0),
            )?;
            out.push(ThermalEigenvalue {
                alpha_per_s: s.re,
                spiral_rate_rad_s: s.im,
                speed_rad_s: omega,
                hot_spot: specs[k].hot_spot,
                iterations: it,
            });
        }
        Ok(out)
    }
}

/// Reject requests no solver can answer, with one sentence.
pub fn check_specs(
    model: &RotorModel,
    op: &OperatingPoint,
    specs: &[ThermalSpec],
) -> Result<(), SolveError> {
    if !(op.speed_rad_s.is_finite() && op.speed_rad_s > 0.0) {
        return Err(SolveError::Input(format!(
            "the thermal eigenvalue needs a positive shaft speed, got {} rad/s",
            op.speed_rad_s
        )));
    }
    if specs.is_empty() {
        return Err(SolveError::Input(format!(
            "model '{}' has no hot spot to evaluate",
            model.name
        )));
    }
    for s in specs {
        if s.hot_spot >= model.hot_spots.len() {
            return Err(SolveError::Input(format!(
                "hot spot index {} is out of range",
                s.hot_spot
            )));
        }
        if !(s.q_per_s.is_finite() && s.q_per_s > 0.0) {
            return Err(SolveError::Input(format!(
                "q of hot spot '{}' must be positive, got {} 1/s",
                model.hot_spots[s.hot_spot].name, s.q_per_s
            )));
        }
        if !s.param.is_finite() {
            return Err(SolveError::Input(format!(
                "{} of hot spot '{}' must be finite",
                s.law.param_name(),
                model.hot_spots[s.hot_spot].name
            )));
        }
    }
    Ok(())
}

/// First and last node where the node-layout vector `v` is nonzero ((0, 0) if none).
fn support(v: &[C64]) -> (usize, usize) {
    let nz = |x: &C64| x.re != 0.0 || x.im != 0.0;
    let first = v.iter().position(nz).unwrap_or(0) / DOF_PER_NODE;
    let last = v.iter().rposition(nz).unwrap_or(0) / DOF_PER_NODE;
    (first, last.max(first))
}

/// `K_R I` for one hot spot's shape, two columns (bow in h, bow in v), node layout with
/// support rows zeroed (those DOFs are held).
pub fn kr_times_shape(s: &Structure, deflection: &[f64], slope: &[f64]) -> [Vec<C64>; 2] {
    let n = s.nodes;
    let mut cols: [Vec<C64>; 2] = [Vec::new(), Vec::new()];
    for (c, col) in cols.iter_mut().enumerate() {
        let mut x = vec![0.0; n * DOF_PER_NODE];
        for k in 0..n {
            x[DOF_PER_NODE * k + c] = deflection[k];
            x[DOF_PER_NODE * k + 2 + c] = slope[k];
        }
        let y = s.kr.mul_vec(&x);
        *col = y
            .iter()
            .enumerate()
            .map(|(d, v)| {
                if s.is_fixed(d) {
                    C64::new(0.0, 0.0)
                } else {
                    C64::new(*v, 0.0)
                }
            })
            .collect();
    }
    cols
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tg9 solver, an operating point at `speed_rad_s` with 45 C oil, and its
    /// bearing states.
    fn tg9_at(speed_rad_s: f64) -> (FastSolver, OperatingPoint, Vec<BearingState>) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/models/tg9.toml");
        let fast = FastSolver::new(RotorModel::load(&path).expect("tg9 model"));
        let op = OperatingPoint {
            speed_rad_s,
            oil_c: Some(45.0),
        };
        let (b, _) = bearing_states(fast.model(), &op);
        (fast, op, b)
    }

    #[test]
    fn one_hot_spot_receptance_matches_the_general_one() {
        let (mut fast, _, b) = tg9_at(250.0);
        let lambda = C64::new(-1e-3, 250.0);
        for spot in 0..fast.model().hot_spots.len() {
            let h = fast.receptance(&b, 250.0, lambda, &[spot]).unwrap();
            let h1 = fast.receptance_one(&b, 250.0, lambda, spot).unwrap();
            let scale = h.iter().map(|v| v.norm()).fold(0.0, f64::max);
            assert!(scale > 0.0);
            for i in 0..2 {
                for j in 0..2 {
                    assert!((h[(i, j)] - h1[i][j]).norm() <= 1e-12 * scale);
                }
            }
        }
    }

    #[test]
    fn eigenvalues_leave_the_current_factorisation_alone() {
        let (mut fast, op, b) = tg9_at(314.159);
        fast.factor(&b, 314.159, C64::new(-0.5, 100.0)).unwrap();
        let n = fast.structure().nodes * DOF_PER_NODE;
        let rhs: Vec<C64> = (0..n).map(|i| C64::new((i % 7) as f64, 1.0)).collect();
        let mut x0 = rhs.clone();
        fast.solve_in_place(&mut x0);
        let spec = ThermalSpec::from_model(fast.model(), 0, Some(45.0));
        fast.eigenvalues(&op, &[spec]).unwrap();
        let mut x1 = rhs;
        fast.solve_in_place(&mut x1);
        assert_eq!(x0, x1);
    }
}
