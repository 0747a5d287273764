//! Mode shapes and their sense of whirl: what a mode looks like once its eigenvalue
//! is known.
//!
//! The shape is the null vector of `Z(lambda)`, by inverse iteration on the same
//! block LU the determinant uses; the whirl is read off the orbit at the node that
//! moves most.

use num_complex::Complex64 as C64;

use super::eval::Evaluator;
use crate::model::DOF_PER_NODE;

/// Shaft shape at eigenvalue `lambda`: two steps of inverse iteration on `Z` at a
/// shift `1e-10` away, normalised to unit 2-norm with its largest entry real.
pub(super) fn shape(ev: &mut Evaluator, lambda: C64) -> Vec<C64> {
    let n = ev.structure().nodes * DOF_PER_NODE;
    let mut x: Vec<C64> = (0..n)
        .map(|k| C64::new(1.0 + (k % 7) as f64 * 0.1, (k % 3) as f64 * 0.2))
        .collect();
    clear_fixed(ev, &mut x);
    let mut shift = lambda * C64::new(1.0 + 1e-10, 1e-10);
    let mut ok = false;
    for _ in 0..4 {
        if ev.factor_at(shift) {
            ok = true;
            break;
        }
        shift *= C64::new(1.0 + 1e-9, 1e-9);
    }
    if !ok {
        return x;
    }
    for _ in 0..2 {
        ev.solve_in_place(&mut x);
        clear_fixed(ev, &mut x);
        normalise(&mut x);
    }
    x
}

/// Zero the entries of the fixed DOFs.
fn clear_fixed(ev: &Evaluator, x: &mut [C64]) {
    for (k, v) in x.iter_mut().enumerate() {
        if ev.structure().is_fixed(k) {
            *v = C64::new(0.0, 0.0);
        }
    }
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
