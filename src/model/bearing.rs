//! Bearing coefficient tables: 8 coefficients against speed and oil inlet temperature,
//! bilinear interpolation, clamped at the table's edges (and saying so).

/// The 8 linearised oil-film coefficients at one operating point. Index 0 = h (x),
/// 1 = v (y): `k[i][j]` is the force in i per unit displacement in j, N/m; `c` the
/// same per unit velocity, N s/m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BearingCoefficients {
    /// Stiffness, N/m.
    pub k: [[f64; 2]; 2],
    /// Damping, N s/m.
    pub c: [[f64; 2]; 2],
}

/// Coefficients tabulated on a grid of oil temperatures (rows) and speeds (columns).
#[derive(Debug, Clone, PartialEq)]
pub struct CoefficientTable {
    /// Column speeds, rpm, strictly ascending (at least one).
    pub speeds_rpm: Vec<f64>,
    /// Row oil inlet temperatures, degC, strictly ascending (at least one).
    pub oil_c: Vec<f64>,
    /// `values[n][r * speeds + c]` for coefficient n in the order
    /// kxx kxy kyx kyy cxx cxy cyx cyy.
    pub values: [Vec<f64>; 8],
}

/// Names of the 8 coefficients, in table order.
pub const COEFFICIENT_NAMES: [&str; 8] = ["kxx", "kxy", "kyx", "kyy", "cxx", "cxy", "cyx", "cyy"];

/// Where `x` falls in ascending `grid`: (lower index, weight of the upper point,
/// whether x lay outside and was clamped).
fn locate(grid: &[f64], x: f64) -> (usize, f64, bool) {
    let n = grid.len();
    if n == 1 {
        return (0, 0.0, x != grid[0]);
    }
    if x <= grid[0] {
        return (0, 0.0, x < grid[0]);
    }
    if x >= grid[n - 1] {
        return (n - 2, 1.0, x > grid[n - 1]);
    }
    // Tables are short (tens of points): a linear scan beats a binary search setup.
    let mut i = 0;
    while grid[i + 1] < x {
        i += 1;
    }
    (i, (x - grid[i]) / (grid[i + 1] - grid[i]), false)
}

impl CoefficientTable {
    /// A table with the same coefficients at every speed and temperature.
    pub fn constant(c: BearingCoefficients) -> Self {
        let v = [
            c.k[0][0], c.k[0][1], c.k[1][0], c.k[1][1], c.c[0][0], c.c[0][1], c.c[1][0], c.c[1][1],
        ];
        CoefficientTable {
            speeds_rpm: vec![0.0],
            oil_c: vec![0.0],
            values: v.map(|x| vec![x]),
        }
    }

    /// Whether the coefficients depend on oil temperature at all.
    pub fn depends_on_oil(&self) -> bool {
        self.oil_c.len() > 1
    }

    /// Coefficients at `speed_rpm` and `oil_c` (None: the table's first row when it has
    /// one row, else the middle of its temperature range). Returns whether the request
    /// lay outside the table (clamped: a constant table never extrapolates).
    pub fn at(&self, speed_rpm: f64, oil_c: Option<f64>) -> (BearingCoefficients, bool) {
        let ns = self.speeds_rpm.len();
        let (cs, ws, out_s) = locate(&self.speeds_rpm, speed_rpm);
        let oil = oil_c.unwrap_or_else(|| 0.5 * (self.oil_c[0] + self.oil_c[self.oil_c.len() - 1]));
        let (ro, wo, out_o) = locate(&self.oil_c, oil);
        let cs1 = (cs + 1).min(ns - 1);
        let ro1 = (ro + 1).min(self.oil_c.len() - 1);
        let mut v = [0.0; 8];
        for (n, out) in v.iter_mut().enumerate() {
            let t = &self.values[n];
            let a = t[ro * ns + cs] * (1.0 - ws) + t[ro * ns + cs1] * ws;
            let b = t[ro1 * ns + cs] * (1.0 - ws) + t[ro1 * ns + cs1] * ws;
            *out = a * (1.0 - wo) + b * wo;
        }
        let extrapolated = (ns > 1 && out_s) || (self.oil_c.len() > 1 && oil_c.is_some() && out_o);
        (
            BearingCoefficients {
                k: [[v[0], v[1]], [v[2], v[3]]],
                c: [[v[4], v[5]], [v[6], v[7]]],
            },
            extrapolated,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_interpolation_and_clamping() {
        let mut values: [Vec<f64>; 8] = Default::default();
        // kxx = speed + 10 * oil on a 2x2 grid; others zero.
        values[0] = vec![0.0 + 400.0, 1000.0 + 400.0, 0.0 + 500.0, 1000.0 + 500.0];
        for v in values.iter_mut().skip(1) {
            *v = vec![0.0; 4];
        }
        let t = CoefficientTable {
            speeds_rpm: vec![0.0, 1000.0],
            oil_c: vec![40.0, 50.0],
            values,
        };
        let (c, ex) = t.at(250.0, Some(42.0));
        assert!((c.k[0][0] - (250.0 + 420.0)).abs() < 1e-9);
        assert!(!ex);
        let (c, ex) = t.at(2000.0, Some(42.0));
        assert!((c.k[0][0] - (1000.0 + 420.0)).abs() < 1e-9);
        assert!(ex, "a speed beyond the table must be reported as clamped");
    }
}
