//! The slow thermal dynamics at one operating point, for making physically consistent
//! 1X trends (`simulate`).
//!
//! At constant speed the structure follows the slowly varying bow quasi-statically, so
//! with the bow of hot spot k written as a stationary phasor `u_k` (`x_T = Re(u e^{i
//! Omega t})`, 2 complex components h, v) eqs. (9)-(11) become
//! `u' = (Omega Pi R H(lambda) - Q - i Omega) u + Omega Pi R X_unb`, with `X_unb` the
//! unbalance response at the hot spots. In circular components the backward part sits
//! near `-q - 2 i Omega` (fast) and is eliminated quasi-statically; what remains is the
//! forward bow `f` (one complex number per hot spot, m) with
//! `f' = F f + g` — whose eigenvalues are the thermal exponents `s = alpha + i (nu -
//! Omega)` — and probe phasors linear in f. H is taken at `lambda = i Omega + s` of the
//! first hot spot, so a single hot spot's simulated spiral has the model's thermal
//! eigenvalue to solver precision.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64 as C64;

use super::structure::{OperatingPoint, bearing_states};
use super::thermal::{
    FastSolver, SolveError, ThermalSpec, circular_system, forward_block, kr_times_shape,
};
use crate::model::DOF_PER_NODE;

/// A mass unbalance on the rotor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unbalance {
    /// Node index.
    pub node: usize,
    /// Mass times eccentricity, kg m.
    pub magnitude_kg_m: f64,
    /// Angular position on the rotor, degrees, measured like the probe angles at the
    /// keyphasor instant (from +h toward +v).
    pub angle_deg: f64,
}

/// Where a probe reads the shaft.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeLocation {
    /// Node index.
    pub node: usize,
    /// Angle from +h toward +v, degrees (reads `cos(a) h + sin(a) v`).
    pub angle_deg: f64,
}

/// The slow model at one operating point.
#[derive(Debug, Clone)]
pub struct SlowModel {
    /// Shaft speed, rad/s.
    pub speed_rad_s: f64,
    /// `F` of `f' = F f + g`, 1/s (n x n).
    pub f: DMatrix<C64>,
    /// `g`, m/s (n).
    pub g: DVector<C64>,
    /// Probe phasors without bow (unbalance response), m 0-pk, lead convention.
    pub probe_offset: Vec<C64>,
    /// Probe phasor per unit forward bow of each hot spot, [probe][hot spot], m/m.
    pub probe_gain: Vec<Vec<C64>>,
}

impl SlowModel {
    /// Build the slow model for `specs` acting together, with `unbalances` and `probes`.
    pub fn new(
        solver: &mut FastSolver,
        op: &OperatingPoint,
        specs: &[ThermalSpec],
        unbalances: &[Unbalance],
        probes: &[ProbeLocation],
    ) -> Result<Self, SolveError> {
        let omega = op.speed_rad_s;
        let n = specs.len();
        if n == 0 {
            return Err(SolveError::Input(
                "a slow model needs at least one hot spot".into(),
            ));
        }
        let s_ref = solver.eigenvalues(op, &specs[..1])?[0].phasor_exponent();
        let lambda = C64::new(0.0, omega) + s_ref;
        let (bearings, _) = bearing_states(solver.model(), op);
        let spots: Vec<usize> = specs.iter().map(|s| s.hot_spot).collect();
        let h = solver.receptance(&bearings, omega, lambda, &spots)?;
        let model = solver.model().clone();
        let nodes = model.node_count();
        // Responses (factorisation of Z(lambda) is current after `receptance`).
        let solve = |rhs: Vec<C64>| -> Vec<C64> {
            let mut x = rhs;
            solver.solve_in_place(&mut x);
            x
        };
        // Unbalance: force phasor (1, -i) U Omega^2 e^{i beta} at the node.
        let mut fu = vec![C64::new(0.0, 0.0); nodes * DOF_PER_NODE];
        for u in unbalances {
            let a = C64::from_polar(u.magnitude_kg_m * omega * omega, u.angle_deg.to_radians());
            fu[DOF_PER_NODE * u.node] += a;
            fu[DOF_PER_NODE * u.node + 1] += a * C64::new(0.0, -1.0);
        }
        let xu = solve(fu);
        // Bow columns: response to a unit stationary bow phasor in h and in v.
        let mut bow: Vec<[Vec<C64>; 2]> = Vec::new();
        for &k in &spots {
            let hs = &model.hot_spots[k];
            let cols = kr_times_shape(solver.structure(), &hs.shape.deflection, &hs.shape.slope);
            bow.push([solve(cols[0].clone()), solve(cols[1].clone())]);
        }
        let read = |x: &[C64], p: &ProbeLocation| {
            let (s, c) = p.angle_deg.to_radians().sin_cos();
            x[DOF_PER_NODE * p.node] * c + x[DOF_PER_NODE * p.node + 1] * s
        };
        // Thermal system in circular coordinates (forward 2k, backward 2k+1).
        let a = circular_system(specs, omega, &h);
        let sq = std::f64::consts::FRAC_1_SQRT_2;
        let i = C64::new(0.0, 1.0);
        // Forcing: Omega Pi R X_unb at each hot spot, to circular: V^-1 = [[1, i],[1, -i]]/sqrt 2.
        let mut gc = DVector::<C64>::zeros(2 * n);
        for (k, sp) in specs.iter().enumerate() {
            let node = model.hot_spots[sp.hot_spot].node;
            let x = [xu[DOF_PER_NODE * node], xu[DOF_PER_NODE * node + 1]];
            let (sn, cs) = sp.law.angle_rad().sin_cos();
            let pe = sp.effective_p(omega) * omega;
            let r = [pe * (cs * x[0] - sn * x[1]), pe * (sn * x[0] + cs * x[1])];
            gc[2 * k] = sq * (r[0] + i * r[1]);
            gc[2 * k + 1] = sq * (r[0] - i * r[1]);
        }
        let f = forward_block(&a, C64::new(0.0, 0.0)).ok_or(SolveError::Singular)?;
        // Backward parts follow quasi-statically: b = -(A_bb)^-1 (A_bf f + g_b).
        let fwd: Vec<usize> = (0..n).map(|k| 2 * k).collect();
        let bwd: Vec<usize> = (0..n).map(|k| 2 * k + 1).collect();
        let sub = |rows: &[usize], cols: &[usize]| {
            DMatrix::<C64>::from_fn(rows.len(), cols.len(), |r, c| a[(rows[r], cols[c])])
        };
        let abb_lu = sub(&bwd, &bwd).lu();
        let abf = sub(&bwd, &fwd);
        let afb = sub(&fwd, &bwd);
        let gb = DVector::<C64>::from_fn(n, |k, _| gc[2 * k + 1]);
        let gf = DVector::<C64>::from_fn(n, |k, _| gc[2 * k]);
        let t_bf = abb_lu.solve(&abf).ok_or(SolveError::Singular)?; // A_bb^-1 A_bf
        let t_b = abb_lu.solve(&gb).ok_or(SolveError::Singular)?; // A_bb^-1 g_b
        let g = gf - &afb * &t_b;
        // u_k = V (f_k, b_k), V = [[1, 1], [-i, i]] / sqrt 2; probe = sum over h, v columns.
        let mut probe_offset = Vec::new();
        let mut probe_gain = Vec::new();
        for p in probes {
            let resp: Vec<[C64; 2]> = bow
                .iter()
                .map(|cols| [read(&cols[0], p), read(&cols[1], p)])
                .collect();
            // Probe reading of a unit forward / backward circular bow of hot spot k.
            let fw: Vec<C64> = resp.iter().map(|r| sq * (r[0] - i * r[1])).collect();
            let bw: Vec<C64> = resp.iter().map(|r| sq * (r[0] + i * r[1])).collect();
            let mut off = read(&xu, p);
            let mut gain = vec![C64::new(0.0, 0.0); n];
            for k in 0..n {
                off -= bw[k] * t_b[k];
                gain[k] += fw[k];
                for j in 0..n {
                    gain[j] -= bw[k] * t_bf[(k, j)];
                }
            }
            probe_offset.push(off);
            probe_gain.push(gain);
        }
        Ok(SlowModel {
            speed_rad_s: omega,
            f,
            g,
            probe_offset,
            probe_gain,
        })
    }

    /// Advance the forward bow `state` (m, one per hot spot) by `dt` seconds exactly:
    /// `f(t + dt) = e^{F dt} f + F^-1 (e^{F dt} - I) g`.
    pub fn step(&self, state: &mut [C64], dt: f64) {
        let n = state.len();
        let f0 = DVector::<C64>::from_column_slice(state);
        // Augmented exponential [[F, g], [0, 0]] gives both terms without inverting F.
        let mut aug = DMatrix::<C64>::zeros(n + 1, n + 1);
        for r in 0..n {
            for c in 0..n {
                aug[(r, c)] = self.f[(r, c)] * dt;
            }
            aug[(r, n)] = self.g[r] * dt;
        }
        let e = expm(&aug);
        for r in 0..n {
            let mut v = e[(r, n)];
            for c in 0..n {
                v += e[(r, c)] * f0[c];
            }
            state[r] = v;
        }
    }

    /// The settled bow, `-F^-1 g` (the fixed point X0 of the spiral), m.
    pub fn fixed_point(&self) -> Option<Vec<C64>> {
        let x = self.f.clone().lu().solve(&self.g)?;
        Some(x.iter().map(|v| -v).collect())
    }

    /// Probe phasors for the bow `state`, m 0-pk (lead convention).
    pub fn probes(&self, state: &[C64]) -> Vec<C64> {
        self.probe_offset
            .iter()
            .zip(&self.probe_gain)
            .map(|(off, gain)| gain.iter().zip(state).fold(*off, |acc, (g, f)| acc + g * f))
            .collect()
    }

    /// Eigenvalues of F: the thermal exponents seen in the 1X trend, 1/s.
    pub fn exponents(&self) -> Vec<C64> {
        let m = self.f.map(|z| nalgebra::Complex::new(z.re, z.im));
        m.schur()
            .eigenvalues()
            .map(|v| v.iter().map(|z| C64::new(z.re, z.im)).collect())
            .unwrap_or_default()
    }
}

/// Matrix exponential of a small complex matrix by scaling and squaring with a Taylor
/// series (the slow models are 2x2 to 5x5; accuracy near machine precision).
pub fn expm(a: &DMatrix<C64>) -> DMatrix<C64> {
    let n = a.nrows();
    let norm = a.iter().map(|z| z.norm()).fold(0.0, f64::max) * n as f64;
    let mut k = 0;
    let mut scale = 1.0;
    while norm * scale > 0.25 {
        scale *= 0.5;
        k += 1;
    }
    let x = a * C64::new(scale, 0.0);
    let mut term = DMatrix::<C64>::identity(n, n);
    let mut sum = term.clone();
    for j in 1..=18 {
        term = &term * &x * C64::new(1.0 / j as f64, 0.0);
        sum += &term;
    }
    for _ in 0..k {
        sum = &sum * &sum;
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_of_a_scalar_and_a_rotation() {
        let a = DMatrix::from_row_slice(1, 1, &[C64::new(-0.3, 2.0)]);
        let e = expm(&a);
        assert!((e[(0, 0)] - C64::new(-0.3, 2.0).exp()).norm() < 1e-14);
        let r = DMatrix::from_row_slice(
            2,
            2,
            &[
                C64::new(0.0, 0.0),
                C64::new(-1.0, 0.0),
                C64::new(1.0, 0.0),
                C64::new(0.0, 0.0),
            ],
        );
        let e = expm(&(r * C64::new(std::f64::consts::FRAC_PI_2, 0.0)));
        assert!((e[(0, 1)] - C64::new(-1.0, 0.0)).norm() < 1e-14 && e[(0, 0)].norm() < 1e-14);
    }
}
