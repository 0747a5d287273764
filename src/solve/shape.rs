//! Attribution by shape: the pattern a hot spot's thermal mode makes across the probes
//! of a machine, and how well a fitted spiral matches it.
//!
//! A thermal mode with exponent s is a forward-whirling bow (plus the small backward
//! part the coupling drags along) at the hot spot; the structure answers it with
//! `x = Z(i Omega + s)^-1 K_R I u` along the whole train. A probe at node n and angle
//! theta reads `cos(theta) x_h + sin(theta) x_v` there, a 1X phasor in the lead
//! convention of PHYSICS.md §1. So the spiral radius vectors B of the probes
//! (`X(t) = X0 + B exp(s t)`, one complex number per probe) are proportional to this
//! pattern, with one complex factor (the bow's size and angle) common to all probes.
//! Two candidates whose eigenvalues coincide still differ here: a bow at the
//! generator's bearing and one at the HP rotor move the probes along the train
//! differently in magnitude and phase.
//!
//! The match of a fitted B to a pattern b is the normalised complex correlation
//! `c = |sum conj(b_k) B_k| / (|b| |B|)` in [0, 1], blind to the common factor; `c^2`
//! is the share of the fitted spiral's energy over the probes that the pattern
//! explains. It is combined with the eigenvalue distance d (the measured exponent's
//! distance from the candidate's, in combined standard deviations) into the
//! **match score** `c^2 exp(-(d/3)^2 / 2)` in [0, 1]: a candidate three standard
//! deviations off in eigenvalue keeps 61 % of its shape score, six off 14 %.

use num_complex::Complex64 as C64;

use super::slow::ProbeLocation;
use super::structure::{OperatingPoint, bearing_states};
use super::thermal::{FastSolver, SolveError, ThermalSpec, circular_system, kr_times_shape};
use crate::model::DOF_PER_NODE;

/// Eigenvalue distance (standard deviations) at which the match score falls to
/// `exp(-1/2)` of the shape's.
pub const DISTANCE_SCALE: f64 = 3.0;

/// The model's pattern of hot spot `spec` at the probes: the 1X phasor each probe
/// reads per unit forward bow of the thermal mode with exponent `s` (1/s) at `op`,
/// normalised to unit length with its largest entry real and positive.
/// Probes at a node the bow does not move read zero.
pub fn bow_pattern(
    solver: &mut FastSolver,
    op: &OperatingPoint,
    spec: &ThermalSpec,
    s: C64,
    probes: &[ProbeLocation],
) -> Result<Vec<C64>, SolveError> {
    let raw = bow_response(solver, op, spec, s, probes)?;
    normalise(raw).ok_or_else(|| {
        SolveError::NoConvergence(format!(
            "the bow of hot spot '{}' moves none of the probes",
            solver.model().hot_spots[spec.hot_spot].name
        ))
    })
}

/// [`bow_pattern`] before normalisation: probe phasors per unit forward bow, m/m.
pub fn bow_response(
    solver: &mut FastSolver,
    op: &OperatingPoint,
    spec: &ThermalSpec,
    s: C64,
    probes: &[ProbeLocation],
) -> Result<Vec<C64>, SolveError> {
    let omega = op.speed_rad_s;
    super::thermal::check_specs(solver.model(), op, std::slice::from_ref(spec))?;
    let nodes = solver.model().node_count();
    if let Some(p) = probes.iter().find(|p| p.node >= nodes) {
        return Err(SolveError::Input(format!(
            "a probe at node {} is off the shaft (0 to {})",
            p.node,
            nodes - 1
        )));
    }
    let (bearings, _) = bearing_states(solver.model(), op);
    // The receptance leaves Z(i Omega + s) factorised for the solves below.
    let h = solver.receptance(&bearings, omega, C64::new(0.0, omega) + s, &[spec.hot_spot])?;
    let a = circular_system(std::slice::from_ref(spec), omega, &h);
    // Eigenvector of the thermal block at s: forward part 1, backward part from
    // (A_bb - s) b + A_bf = 0.
    let den = a[(1, 1)] - s;
    if den.norm() == 0.0 || !den.norm().is_finite() {
        return Err(SolveError::Singular);
    }
    let f = C64::new(1.0, 0.0);
    let b = -a[(1, 0)] * f / den;
    // Bow phasor in h and v: u = V (f, b), V = [[1, 1], [-i, i]] / sqrt 2.
    let sq = std::f64::consts::FRAC_1_SQRT_2;
    let i = C64::new(0.0, 1.0);
    let u = [sq * (f + b), sq * (-i * f + i * b)];
    let hs = &solver.model().hot_spots[spec.hot_spot];
    let cols = kr_times_shape(solver.structure(), &hs.shape.deflection, &hs.shape.slope);
    let mut x: Vec<C64> = cols[0]
        .iter()
        .zip(&cols[1])
        .map(|(ch, cv)| ch * u[0] + cv * u[1])
        .collect();
    solver.solve_in_place(&mut x);
    Ok(probes
        .iter()
        .map(|p| {
            let (sn, cs) = p.angle_deg.to_radians().sin_cos();
            x[DOF_PER_NODE * p.node] * cs + x[DOF_PER_NODE * p.node + 1] * sn
        })
        .collect())
}

/// Unit length, largest entry real and positive; None for a zero vector.
fn normalise(v: Vec<C64>) -> Option<Vec<C64>> {
    let norm = v.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
    if !(norm > 0.0 && norm.is_finite()) {
        return None;
    }
    let big = v
        .iter()
        .copied()
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))?;
    let turn = big.conj() / big.norm() / norm;
    Some(v.into_iter().map(|z| z * turn).collect())
}

/// The normalised complex correlation `|<b, B>| / (|b| |B|)` in [0, 1] of a pattern
/// `b` with fitted spiral radii `B` (None where a probe has no fitted spiral), over the
/// probes that have both. None with fewer than two such probes (one probe matches any
/// pattern) or when either side is zero there.
pub fn correlation(pattern: &[C64], measured: &[Option<C64>]) -> Option<f64> {
    let mut dot = C64::new(0.0, 0.0);
    let (mut nb, mut nm) = (0.0, 0.0);
    let mut used = 0;
    for (b, m) in pattern.iter().zip(measured) {
        let Some(m) = m else { continue };
        if !(m.re.is_finite() && m.im.is_finite() && b.re.is_finite() && b.im.is_finite()) {
            continue;
        }
        dot += b.conj() * m;
        nb += b.norm_sqr();
        nm += m.norm_sqr();
        used += 1;
    }
    if used < 2 || !(nb > 0.0 && nm > 0.0) {
        return None;
    }
    Some((dot.norm() / (nb.sqrt() * nm.sqrt())).clamp(0.0, 1.0))
}

/// The match score `c^2 exp(-(d / DISTANCE_SCALE)^2 / 2)` of a candidate with shape
/// correlation `c` (None: no shape information, counted as 1) and eigenvalue distance
/// `d` (standard deviations), in [0, 1].
pub fn match_score(correlation: Option<f64>, distance: f64) -> f64 {
    let c2 = correlation.map_or(1.0, |c| c * c);
    let d = if distance.is_finite() {
        distance / DISTANCE_SCALE
    } else {
        f64::INFINITY
    };
    c2 * (-0.5 * d * d).exp()
}

/// Ratios `|B_k| / |B_ref|` and phases `arg B_k - arg B_ref` (degrees, lead
/// convention, in (-180, 180]) of a vector of probe phasors against its largest entry:
/// how magnitudes and relative phases are shown beside a pattern.
pub fn relative(v: &[C64]) -> Vec<(f64, f64)> {
    let Some(big) = v
        .iter()
        .copied()
        .max_by(|a, b| a.norm().total_cmp(&b.norm()))
    else {
        return Vec::new();
    };
    if big.norm() == 0.0 {
        return v.iter().map(|_| (0.0, 0.0)).collect();
    }
    v.iter()
        .map(|z| {
            let r = z / big;
            (r.norm(), r.arg().to_degrees())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlation_is_blind_to_a_common_factor_and_sees_a_phase_pattern() {
        let b = vec![C64::new(1.0, 0.0), C64::new(0.0, -0.5), C64::new(0.2, 0.1)];
        let k = C64::from_polar(37.0, 1.2);
        let m: Vec<Option<C64>> = b.iter().map(|z| Some(z * k)).collect();
        assert!((correlation(&b, &m).unwrap() - 1.0).abs() < 1e-12);
        // The same magnitudes with the second probe's phase flipped: a worse match.
        let mut m2 = m.clone();
        m2[1] = m2[1].map(|z| -z);
        let c2 = correlation(&b, &m2).unwrap();
        assert!(c2 < 0.8, "{c2}");
        // One probe alone says nothing about shape.
        assert!(correlation(&b, &[Some(k), None, None]).is_none());
        assert!(match_score(Some(1.0), 0.0) == 1.0);
        assert!(match_score(Some(0.5), 0.0) < match_score(Some(0.9), 3.0));
        assert!((match_score(None, 3.0) - (-0.5f64).exp()).abs() < 1e-12);
        let n = normalise(vec![C64::new(0.0, 2.0), C64::new(1.0, 0.0)]).unwrap();
        assert!((n[0] - C64::new(2.0 / 5f64.sqrt(), 0.0)).norm() < 1e-12);
        let r = relative(&n);
        assert!((r[1].0 - 0.5).abs() < 1e-12 && (r[1].1 + 90.0).abs() < 1e-9);
    }
}
