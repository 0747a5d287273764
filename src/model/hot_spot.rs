//! Hot spots: where a thermal bow can arise, how its heat depends on the motion (the
//! heat law), its parameters p (or p*) and q, and the bow shape (the matrix `I` of
//! eq. 3, the same shape in both planes).

use crate::physics::HeatLaw;

/// Heat parameters, constant or tabulated against oil inlet temperature.
#[derive(Debug, Clone, PartialEq)]
pub struct HeatParams {
    /// Oil temperatures of the table, degC, ascending (one entry: constant).
    pub oil_c: Vec<f64>,
    /// The law's own parameter at each temperature: p [-], or p* [s^2] for the
    /// acceleration law.
    pub param: Vec<f64>,
    /// Heat removal q at each temperature, 1/s.
    pub q_per_s: Vec<f64>,
}

impl HeatParams {
    /// Constant parameters.
    pub fn constant(param: f64, q_per_s: f64) -> Self {
        HeatParams {
            oil_c: vec![0.0],
            param: vec![param],
            q_per_s: vec![q_per_s],
        }
    }

    /// (param, q) at `oil_c` (None: middle of the table), linear, clamped at the ends.
    pub fn at(&self, oil_c: Option<f64>) -> (f64, f64) {
        let n = self.oil_c.len();
        if n == 1 {
            return (self.param[0], self.q_per_s[0]);
        }
        let x = oil_c.unwrap_or(0.5 * (self.oil_c[0] + self.oil_c[n - 1]));
        if x <= self.oil_c[0] {
            return (self.param[0], self.q_per_s[0]);
        }
        if x >= self.oil_c[n - 1] {
            return (self.param[n - 1], self.q_per_s[n - 1]);
        }
        let mut i = 0;
        while self.oil_c[i + 1] < x {
            i += 1;
        }
        let w = (x - self.oil_c[i]) / (self.oil_c[i + 1] - self.oil_c[i]);
        (
            self.param[i] * (1.0 - w) + self.param[i + 1] * w,
            self.q_per_s[i] * (1.0 - w) + self.q_per_s[i + 1] * w,
        )
    }
}

/// The thermal bow shape: deflection and slope at every node for a unit bow at the
/// hot spot (normalised as PHYSICS.md §3: bow at the hot-spot node, measured from the
/// least-squares line through the bearing nodes, is 1).
#[derive(Debug, Clone, PartialEq)]
pub struct ThermalShape {
    /// Deflection per node, - (per unit bow).
    pub deflection: Vec<f64>,
    /// Slope per node, 1/m (per unit bow).
    pub slope: Vec<f64>,
}

/// A bow shape that does not deflect the hot spot relative to the bearing line cannot
/// be scaled to unit bow there (PHYSICS.md §3), so it cannot carry a thermal bend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "the bow shape has no deflection at the hot spot relative to the bearings, so it cannot be normalised"
)]
pub struct NoBowAtHotSpot;

impl ThermalShape {
    /// Normalise so that the deflection at `node`, measured from the least-squares
    /// straight line through `support_nodes` (at `z`), is 1. Err when that is zero.
    pub fn normalised(
        mut self,
        node: usize,
        support_nodes: &[usize],
        z: &[f64],
    ) -> Result<Self, NoBowAtHotSpot> {
        let (a, b) = line_fit(support_nodes.iter().map(|&n| (z[n], self.deflection[n])));
        let rel = self.deflection[node] - (a + b * z[node]);
        if !(rel.abs() > 1e-300) || !rel.is_finite() {
            return Err(NoBowAtHotSpot);
        }
        for d in &mut self.deflection {
            *d /= rel;
        }
        for s in &mut self.slope {
            *s /= rel;
        }
        Ok(self)
    }

    /// The free bow of the rotor for a curvature `kappa[e]` (1/m) on each element:
    /// slope and deflection integrated from node 0 (rigid-body parts do not matter,
    /// only `K_R I` enters the equations).
    pub fn from_curvature(lengths: &[f64], kappa: &[f64]) -> Self {
        let n = lengths.len() + 1;
        let mut deflection = vec![0.0; n];
        let mut slope = vec![0.0; n];
        for e in 0..lengths.len() {
            let l = lengths[e];
            slope[e + 1] = slope[e] + kappa[e] * l;
            deflection[e + 1] = deflection[e] + slope[e] * l + 0.5 * kappa[e] * l * l;
        }
        ThermalShape { deflection, slope }
    }
}

/// Least-squares line `a + b z` through points; one point gives a constant, none zero.
fn line_fit(points: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = points.collect();
    match pts.len() {
        0 => (0.0, 0.0),
        1 => (pts[0].1, 0.0),
        n => {
            let n = n as f64;
            let mz = pts.iter().map(|p| p.0).sum::<f64>() / n;
            let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
            let szz: f64 = pts.iter().map(|p| (p.0 - mz) * (p.0 - mz)).sum();
            let szy: f64 = pts.iter().map(|p| (p.0 - mz) * (p.1 - my)).sum();
            let b = if szz > 0.0 { szy / szz } else { 0.0 };
            (my - b * mz, b)
        }
    }
}

/// A hot-spot candidate of the model.
#[derive(Debug, Clone, PartialEq)]
pub struct HotSpot {
    /// Name, e.g. `"B8-journal"`.
    pub name: String,
    /// Shaft node of the hot spot.
    pub node: usize,
    /// Heat law.
    pub law: HeatLaw,
    /// p (or p*) and q, possibly against oil temperature.
    pub params: HeatParams,
    /// Index of the bearing whose oil inlet temperature governs the parameters.
    pub oil_bearing: Option<usize>,
    /// Normalised bow shape.
    pub shape: ThermalShape,
    /// Where the numbers come from (free text from the file).
    pub note: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_curvature_bow_is_a_parabola_normalised_at_midspan() {
        let lengths = vec![0.25; 4];
        let z = [0.0, 0.25, 0.5, 0.75, 1.0];
        let s = ThermalShape::from_curvature(&lengths, &[2.0; 4])
            .normalised(2, &[0, 4], &z)
            .unwrap();
        // Parabola through the supports: w = c z (1 - z) relative to the chord.
        assert!((s.deflection[2] - (s.deflection[0] + s.deflection[4]) / 2.0 - 1.0).abs() < 1e-12);
        let chord1 = s.deflection[0] + (s.deflection[4] - s.deflection[0]) * 0.25;
        assert!(((s.deflection[1] - chord1) - 0.75).abs() < 1e-12);
    }
}
