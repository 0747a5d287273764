//! Stability thresholds (paper Fig. 10/11): the p/q (p*/q for the acceleration law) at
//! which a hot spot's thermal eigenvalue has alpha = 0, against speed. Exact (root of
//! the characteristic equation with Re lambda = 0 at fixed q), with the first-order
//! value `(p/q)_crit = 1 / (Omega Re h(Omega))` beside it (PHYSICS.md §4).

use num_complex::Complex64 as C64;

use super::structure::{OperatingPoint, bearing_states};
use super::thermal::{FastSolver, SolveError, ThermalSpec, circular_system};

/// The threshold at one speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Threshold {
    /// Shaft speed, rad/s.
    pub speed_rad_s: f64,
    /// Exact threshold of the law's parameter over q (p/q in s, p*/q in s^3); None where
    /// no threshold exists (the hot spot is stable for every physical parameter).
    pub exact: Option<f64>,
    /// First-order threshold, same units; None where none exists.
    pub first_order: Option<f64>,
    /// The spiral rate `nu - Omega` on the threshold, rad/s (None without threshold).
    pub spiral_rate_rad_s: Option<f64>,
}

/// Per-unit-p circular coupling (used by identification too) `B = Omega V^-1 R H V` of a single hot spot at exponent s.
pub fn coupling(
    solver: &mut FastSolver,
    bearings: &[super::structure::BearingState],
    spec: &ThermalSpec,
    omega: f64,
    s: C64,
) -> Result<[[C64; 2]; 2], SolveError> {
    let h = solver.receptance(bearings, omega, C64::new(0.0, omega) + s, &[spec.hot_spot])?;
    // circular_system with unit effective p and q = 0 gives B - diag(0, 2 i Omega).
    let unit = ThermalSpec {
        hot_spot: spec.hot_spot,
        law: unit_law(spec),
        param: 1.0,
        q_per_s: 0.0,
    };
    let a = circular_system(&[unit], omega, &h);
    Ok([
        [a[(0, 0)], a[(0, 1)]],
        [a[(1, 0)], a[(1, 1)] + C64::new(0.0, 2.0 * omega)],
    ])
}

/// The law with the same angle but p as its own parameter (so `param` is `p_eff`).
fn unit_law(spec: &ThermalSpec) -> crate::physics::HeatLaw {
    use crate::physics::HeatLaw;
    match spec.law {
        HeatLaw::Acceleration => HeatLaw::Displacement,
        l => l,
    }
}

/// Convert an effective p to the law's own parameter at speed omega.
fn to_param(spec: &ThermalSpec, p_eff: f64, omega: f64) -> f64 {
    match spec.law {
        crate::physics::HeatLaw::Acceleration => -p_eff / (omega * omega),
        _ => p_eff,
    }
}

/// Solve `(i w + q - p b00)(i w + q + 2 i Omega - p b11) - p^2 b01 b10 = 0` for real
/// (p, w) by Newton from the first-order point, B frozen.
fn frozen_root(b: &[[C64; 2]; 2], q: f64, omega: f64) -> Option<(f64, f64)> {
    if b[0][0].re.abs() < 1e-300 {
        return None;
    }
    let mut p = q / b[0][0].re;
    let mut w = p * b[0][0].im;
    let i = C64::new(0.0, 1.0);
    for _ in 0..50 {
        let e1 = i * w + q - p * b[0][0];
        let e2 = i * w + q + 2.0 * i * omega - p * b[1][1];
        let f = e1 * e2 - p * p * b[0][1] * b[1][0];
        let fp = -b[0][0] * e2 - b[1][1] * e1 - 2.0 * p * b[0][1] * b[1][0];
        let fw = i * e2 + i * e1;
        let det = fp.re * fw.im - fw.re * fp.im;
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let dp = (-f.re * fw.im + fw.re * f.im) / det;
        let dw = (-fp.re * f.im + fp.im * f.re) / det;
        p += dp;
        w += dw;
        if dp.abs() <= 1e-15 * p.abs() && dw.abs() <= 1e-15 * (w.abs() + q) {
            break;
        }
    }
    (p.is_finite() && w.is_finite()).then_some((p, w))
}

/// The stability threshold of hot spot `spec` (its q is kept) at operating point `op`.
pub fn threshold(
    solver: &mut FastSolver,
    op: &OperatingPoint,
    spec: &ThermalSpec,
) -> Result<Threshold, SolveError> {
    let omega = op.speed_rad_s;
    if !(omega.is_finite() && omega > 0.0) {
        return Err(SolveError::Input(format!(
            "a stability threshold needs a positive speed, got {omega} rad/s"
        )));
    }
    let (bearings, _) = bearing_states(solver.model(), op);
    let q = spec.q_per_s;
    let b0 = coupling(solver, &bearings, spec, omega, C64::new(0.0, 0.0))?;
    let physical = |param: f64| param.is_finite() && param > 0.0;
    let first = if b0[0][0].re != 0.0 {
        Some(to_param(spec, q / b0[0][0].re, omega) / q).filter(|v| physical(*v))
    } else {
        None
    };
    let mut s = C64::new(0.0, 0.0);
    let mut b = b0;
    let mut result = None;
    let mut last_change = f64::INFINITY;
    for _ in 0..30 {
        let Some((p, w)) = frozen_root(&b, q, omega) else {
            break;
        };
        let s_new = C64::new(0.0, w);
        // p depends on s only through H(i Omega + s), weakly, so the iteration contracts
        // fast (each change about the previous one times a small ratio): stop when the
        // change, or the next one predicted from it, is below 1e-11 relative, far below
        // the chart's resolution.
        let change = (s_new - s).norm();
        let tol = 1e-11 * (q + w.abs());
        let done =
            change <= tol || (last_change.is_finite() && change * change / last_change <= tol);
        last_change = change;
        s = s_new;
        result = Some((p, w));
        if done {
            break;
        }
        b = coupling(solver, &bearings, spec, omega, s)?;
    }
    let exact = result
        .map(|(p, w)| (to_param(spec, p, omega) / q, w))
        .filter(|(v, _)| physical(*v));
    Ok(Threshold {
        speed_rad_s: omega,
        exact: exact.map(|e| e.0),
        first_order: first,
        spiral_rate_rad_s: exact.map(|e| e.1),
    })
}

/// Thresholds at every speed of `speeds_rad_s` (oil temperature `oil_c`).
pub fn chart(
    solver: &mut FastSolver,
    speeds_rad_s: &[f64],
    oil_c: Option<f64>,
    spec: &ThermalSpec,
) -> Result<Vec<Threshold>, SolveError> {
    speeds_rad_s
        .iter()
        .map(|&w| {
            threshold(
                solver,
                &OperatingPoint {
                    speed_rad_s: w,
                    oil_c,
                },
                spec,
            )
        })
        .collect()
}
