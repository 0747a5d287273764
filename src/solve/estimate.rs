//! Estimating p, p* and q (paper §6, eqs. 21-29): fit the heat-up history of the bow
//! under constant heating, `rho_T(t) = c/q (1 - exp(-q t))` (22), then turn the heating
//! rate c into p (displacement law, 25) or p* (acceleration law, 26) with the orbit
//! radius of (27) (sliprings) or (29) (journal bearing).

/// A least-squares fit of eq. (22).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeatUpFit {
    /// Heating rate c, deflection unit per second.
    pub c: f64,
    /// Heat removal q, 1/s.
    pub q_per_s: f64,
    /// Root-mean-square residual, deflection unit.
    pub rms: f64,
    /// Samples used.
    pub samples: usize,
}

fn shape(q: f64, t: f64) -> f64 {
    // (1 - exp(-q t)) / q, accurate for small q t.
    if q * t < 1e-8 {
        t
    } else {
        -(-q * t).exp_m1() / q
    }
}

fn best_c(q: f64, t: &[f64], rho: &[f64]) -> (f64, f64) {
    let (mut sfr, mut sff) = (0.0, 0.0);
    for (ti, ri) in t.iter().zip(rho) {
        let f = shape(q, *ti);
        sfr += f * ri;
        sff += f * f;
    }
    let c = if sff > 0.0 { sfr / sff } else { 0.0 };
    let rss: f64 = t
        .iter()
        .zip(rho)
        .map(|(ti, ri)| (ri - c * shape(q, *ti)).powi(2))
        .sum();
    (c, rss)
}

/// Why a heat-up history gives no estimate: one sentence saying what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct EstimateError(pub String);

/// Least-squares fit of c and q to a heat-up history (`t` in s from the start of
/// heating, `rho` the bow deflection in any unit). Err names what is wrong.
pub fn fit_heat_up(t: &[f64], rho: &[f64]) -> Result<HeatUpFit, EstimateError> {
    if t.len() != rho.len() || t.len() < 3 {
        return Err(EstimateError(format!(
            "a heat-up fit needs at least 3 samples, got {}",
            t.len().min(rho.len())
        )));
    }
    if t.iter().chain(rho).any(|v| !v.is_finite()) || t.iter().any(|v| *v < 0.0) {
        return Err(EstimateError(
            "heat-up history has a negative time or a non-finite value".into(),
        ));
    }
    let t_max = t.iter().cloned().fold(0.0, f64::max);
    let t_min = t
        .iter()
        .cloned()
        .filter(|v| *v > 0.0)
        .fold(f64::INFINITY, f64::min);
    if !(t_max > 0.0) || !t_min.is_finite() {
        return Err(EstimateError("heat-up history spans no time".into()));
    }
    // Coarse log-spaced scan of q, then golden-section refinement around the best.
    let (lo, hi) = ((0.01 / t_max).ln(), (100.0 / t_min).ln());
    let n = 400;
    let at = |k: f64| (lo + (hi - lo) * k / n as f64).exp();
    let mut best = (0usize, f64::INFINITY);
    for k in 0..=n {
        let (_, rss) = best_c(at(k as f64), t, rho);
        if rss < best.1 {
            best = (k, rss);
        }
    }
    let (mut a, mut b) = (
        (best.0 as f64 - 1.0).max(0.0),
        (best.0 as f64 + 1.0).min(n as f64),
    );
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..100 {
        let x1 = b - g * (b - a);
        let x2 = a + g * (b - a);
        if best_c(at(x1), t, rho).1 <= best_c(at(x2), t, rho).1 {
            b = x2;
        } else {
            a = x1;
        }
    }
    let q = at(0.5 * (a + b));
    let (c, rss) = best_c(q, t, rho);
    Ok(HeatUpFit {
        c,
        q_per_s: q,
        rms: (rss / t.len() as f64).sqrt(),
        samples: t.len(),
    })
}

/// The paper's two-point values: `c = q rho_inf` (23) and
/// `q = -ln(1 - rho_1 / rho_inf) / t_1` (24). Returns (c, q).
pub fn two_point(rho_inf: f64, t1: f64, rho1: f64) -> Result<(f64, f64), EstimateError> {
    if !(t1 > 0.0) {
        return Err(EstimateError(format!(
            "the two-point formula needs t1 > 0, got {t1} s"
        )));
    }
    let r = rho1 / rho_inf;
    if !(r > 0.0 && r < 1.0) {
        return Err(EstimateError(format!(
            "the two-point formula needs 0 < rho1/rho_inf < 1, got {r}"
        )));
    }
    let q = -(1.0 - r).ln() / t1;
    Ok((q * rho_inf, q))
}

/// Orbit radius for a journal bearing, eq. (29): `rho = pi dQ s0 / (2 P_L beta)`, in the
/// unit of `film_thickness` (m). `delta_q_w` and `power_loss_w` in W.
pub fn orbit_radius_journal(
    delta_q_w: f64,
    power_loss_w: f64,
    film_thickness_m: f64,
    beta: f64,
) -> f64 {
    std::f64::consts::PI * delta_q_w * film_thickness_m / (2.0 * power_loss_w * beta)
}

/// Orbit radius for sliprings, eq. (27):
/// `rho = pi (dQ/l) / (beta n n_L m_B Omega^3 mu d)`, m.
#[allow(clippy::too_many_arguments)]
pub fn orbit_radius_slipring(
    delta_q_per_length_w_m: f64,
    brushes_per_circuit: f64,
    brushes_per_length_per_m: f64,
    brush_mass_kg: f64,
    omega: f64,
    friction: f64,
    ring_diameter_m: f64,
    beta: f64,
) -> f64 {
    std::f64::consts::PI * delta_q_per_length_w_m
        / (beta
            * brushes_per_circuit
            * brushes_per_length_per_m
            * brush_mass_kg
            * omega.powi(3)
            * friction
            * ring_diameter_m)
}

/// p from c, eq. (25): `p = c / (Omega rho)`.
pub fn p_from_c(c: f64, omega: f64, rho: f64) -> f64 {
    c / (omega * rho)
}

/// p* from c, eq. (26): `c = -p* Omega^3 rho` with c taken along the deflection; the
/// slipring's heated side lies opposite the deflection, so a heating rate c measured at
/// the hot spot gives `p* = c / (Omega^3 rho)` > 0.
pub fn p_star_from_c(c: f64, omega: f64, rho: f64) -> f64 {
    c / (omega.powi(3) * rho)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_a_known_heat_up_curve() {
        let (c, q) = (2.0e-6, 1.0 / 600.0);
        let t: Vec<f64> = (0..120).map(|k| k as f64 * 30.0).collect();
        let rho: Vec<f64> = t.iter().map(|t| c / q * (1.0 - (-q * t).exp())).collect();
        let f = fit_heat_up(&t, &rho).unwrap();
        assert!((f.q_per_s - q).abs() < 1e-6 * q, "{f:?}");
        assert!((f.c - c).abs() < 1e-6 * c);
        let (c2, q2) = two_point(c / q, 600.0, c / q * (1.0 - (-1.0f64).exp())).unwrap();
        assert!((q2 - q).abs() < 1e-12 && (c2 - c).abs() < 1e-15);
    }
}
