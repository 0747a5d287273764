//! Damped natural modes at a speed (the paper's Fig. 12 table): frequency, damping
//! ratio, logarithmic decrement and dominant direction of each mode.

use num_complex::Complex64 as C64;

use super::dense::{dense_structure, quadratic_eigenvalues};
use super::structure::{OperatingPoint, bearing_states};
use super::thermal::{FastSolver, SolveError};
use crate::model::{CoefficientTable, DOF_PER_NODE, RotorModel};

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

/// Natural modes of `model` at `op` up to `max_hz` (damping removed when `undamped`).
pub fn modes(
    model: &RotorModel,
    op: &OperatingPoint,
    undamped: bool,
    max_hz: f64,
) -> Result<Vec<Mode>, SolveError> {
    let owned;
    let model = if undamped {
        owned = model.without_damping();
        &owned
    } else {
        model
    };
    let ds = dense_structure(model, op);
    let ev = quadratic_eigenvalues(&ds.m, &ds.d, &ds.k)?;
    let mut osc: Vec<C64> = ev
        .into_iter()
        .filter(|l| l.im > 1e-9 * l.norm().max(1e-300) && l.im.is_finite())
        .collect();
    osc.sort_by(|a, b| a.im.total_cmp(&b.im));
    let mut solver = FastSolver::new(model.clone());
    let (bearings, _) = bearing_states(model, op);
    let n = solver.structure().nodes;
    let mut out = Vec::new();
    for (i, l) in osc.iter().enumerate() {
        let f = l.im / (2.0 * std::f64::consts::PI);
        if f > max_hz {
            break;
        }
        // Dominant direction by inverse iteration on Z near the eigenvalue.
        let shift = *l * C64::new(1.0 + 1e-9, 1e-9);
        let mut x: Vec<C64> = (0..n * DOF_PER_NODE)
            .map(|k| C64::new(1.0 + (k % 7) as f64 * 0.1, (k % 3) as f64 * 0.2))
            .collect();
        let h_share = match solver.factor(&bearings, op.speed_rad_s, shift) {
            Ok(()) => {
                for _ in 0..2 {
                    solver.solve_in_place(&mut x);
                    let norm = x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
                    x.iter_mut().for_each(|v| *v /= norm);
                }
                let (mut eh, mut evv) = (0.0, 0.0);
                for k in 0..n {
                    eh += x[DOF_PER_NODE * k].norm_sqr();
                    evv += x[DOF_PER_NODE * k + 1].norm_sqr();
                }
                eh / (eh + evv)
            }
            Err(_) => 0.5,
        };
        out.push(Mode {
            number: i + 1,
            eigenvalue: *l,
            frequency_hz: f,
            damping_ratio: -l.re / l.norm(),
            log_decrement: -2.0 * std::f64::consts::PI * l.re / l.im,
            direction: if h_share >= 0.5 { 'h' } else { 'v' },
            h_share,
        });
    }
    Ok(out)
}
