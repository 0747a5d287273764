//! Damped natural modes at a speed (the paper's Fig. 12 table): frequency, damping
//! ratio, logarithmic decrement and dominant direction of each mode.

use num_complex::Complex64 as C64;

use super::dense::{dense_structure, quadratic_eigenvalues};
use super::modal::{MIN_DAMPED_HZ, ModalSolver, Whirl, whirl_of};
use super::structure::OperatingPoint;
use super::thermal::SolveError;
use crate::model::{CoefficientTable, RotorModel};

/// One natural mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// 1-based number in order of frequency (all modes from the lowest).
    pub number: usize,
    /// Eigenvalue, 1/s.
    pub eigenvalue: C64,
    /// Damped natural frequency `Im lambda / 2 pi`, Hz.
    pub frequency_hz: f64,
    /// Damping ratio `-Re lambda / |lambda|`, -.
    pub damping_ratio: f64,
    /// Logarithmic decrement `-2 pi Re lambda / Im lambda`, -.
    pub log_decrement: f64,
    /// Dominant direction of the shaft motion: `'h'` or `'v'`.
    pub direction: char,
    /// Share of the shaft's modal motion in h, 0..1.
    pub h_share: f64,
    /// Sense of whirl (see [`whirl_of`] for the rule).
    pub whirl: Whirl,
}

impl RotorModel {
    /// The same model with every damper, film damping and pedestal damping removed
    /// (for undamped natural frequencies).
    pub fn without_damping(&self) -> RotorModel {
        let mut m = self.clone();
        for s in &mut m.springs {
            s.ch = 0.0;
            s.cv = 0.0;
        }
        for b in &mut m.bearings {
            if let Some(p) = &mut b.pedestal {
                p.ch = 0.0;
                p.cv = 0.0;
            }
            let t: &mut CoefficientTable = &mut b.table;
            for v in t.values.iter_mut().skip(4) {
                v.iter_mut().for_each(|x| *x = 0.0);
            }
        }
        m
    }
}

/// Which solver finds the modes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// The structured solver on the block-tridiagonal `Z(lambda)` ([`super::modal`]).
    Structured,
    /// The dense eigen solve of the whole first-order system (the reference).
    Dense,
}

/// Natural modes of `model` at `op` up to `max_hz` (damping removed when `undamped`),
/// by the structured solver.
pub fn modes(
    model: &RotorModel,
    op: &OperatingPoint,
    undamped: bool,
    max_hz: f64,
) -> Result<Vec<Mode>, SolveError> {
    modes_with(model, op, undamped, max_hz, Method::Structured)
}

/// Natural modes of `model` at `op` with damped frequencies from
/// [`MIN_DAMPED_HZ`] up to `max_hz` (Hz), by `method`. Both methods list the same
/// modes; the dense one is the reference (O(N^3)).
pub fn modes_with(
    model: &RotorModel,
    op: &OperatingPoint,
    undamped: bool,
    max_hz: f64,
    method: Method,
) -> Result<Vec<Mode>, SolveError> {
    let owned;
    let model = if undamped {
        owned = model.without_damping();
        &owned
    } else {
        model
    };
    let mut solver = ModalSolver::new(model.clone());
    match method {
        Method::Structured => {
            let set = solver.solve(op, max_hz)?;
            Ok(set
                .eigenvalues
                .iter()
                .zip(&set.shapes)
                .enumerate()
                .map(|(i, (l, x))| mode_of(i + 1, *l, x))
                .collect())
        }
        Method::Dense => {
            let ev = dense_band(model, op, max_hz)?;
            solver.prepare(op);
            Ok(ev
                .iter()
                .enumerate()
                .map(|(i, l)| {
                    let x = solver.shape(*l);
                    mode_of(i + 1, *l, &x)
                })
                .collect())
        }
    }
}

/// The dense path's eigenvalues with `MIN_DAMPED_HZ <= Im lambda / 2 pi <= max_hz`,
/// ascending in Im lambda.
pub fn dense_band(
    model: &RotorModel,
    op: &OperatingPoint,
    max_hz: f64,
) -> Result<Vec<C64>, SolveError> {
    let ds = dense_structure(model, op);
    let ev = quadratic_eigenvalues(&ds.m, &ds.d, &ds.k)?;
    let lo = 2.0 * std::f64::consts::PI * MIN_DAMPED_HZ;
    let hi = 2.0 * std::f64::consts::PI * max_hz;
    let mut osc: Vec<C64> = ev
        .into_iter()
        .filter(|l| l.im >= lo && l.im <= hi && l.re.is_finite())
        .collect();
    osc.sort_by(|a, b| a.im.total_cmp(&b.im));
    Ok(osc)
}

/// A [`Mode`] from its eigenvalue and shaft shape.
pub fn mode_of(number: usize, l: C64, shape: &[C64]) -> Mode {
    let (whirl, h_share) = whirl_of(shape);
    Mode {
        number,
        eigenvalue: l,
        frequency_hz: l.im / (2.0 * std::f64::consts::PI),
        damping_ratio: -l.re / l.norm(),
        log_decrement: -2.0 * std::f64::consts::PI * l.re / l.im,
        direction: if h_share >= 0.5 { 'h' } else { 'v' },
        h_share,
        whirl,
    }
}
