//! Where a model is asked outside its tables. Bearing coefficients (against speed and
//! oil inlet temperature) and hot-spot heat parameters (against oil inlet temperature)
//! are interpolated and clamped at the tables' edges (`bearing.rs`, `hot_spot.rs`): an
//! answer beyond an edge is the edge's. [`RotorModel::clamped`] names each quantity so
//! clamped, the value asked and the value used, so a command or an event can say so
//! instead of answering silently.

use super::RotorModel;
use crate::physics::Clamped;

/// The edge `x` is clamped to on ascending `grid`, None inside it (or when the grid is
/// a single point: a constant table does not depend on `x`).
fn edge(grid: &[f64], x: f64) -> Option<f64> {
    let (first, last) = (*grid.first()?, *grid.last()?);
    if grid.len() < 2 {
        None
    } else if x < first {
        Some(first)
    } else if x > last {
        Some(last)
    } else {
        None
    }
}

const OIL: &str = "oil_inlet_temperature_c";
const SPEED: &str = "speed_rpm";

impl RotorModel {
    /// The quantities of the operating point (`speed_rpm`, `oil_c`: degC, None for the
    /// tables' reference state, which is inside them) that lie outside the bearing
    /// tables, and outside the heat-parameter tables of the hot spots `hot_spots`
    /// (indices; empty for a structural question such as the natural modes). One entry
    /// per quantity and value used, naming the tables; empty when nothing is clamped.
    pub fn clamped(&self, speed_rpm: f64, oil_c: Option<f64>, hot_spots: &[usize]) -> Vec<Clamped> {
        let mut out: Vec<Clamped> = Vec::new();
        let mut add = |quantity: &str, asked: f64, used: f64, table: &str| match out
            .iter_mut()
            .find(|c| c.quantity == quantity && c.used == used)
        {
            Some(c) => c.tables.push(table.to_string()),
            None => out.push(Clamped {
                asked,
                quantity: quantity.to_string(),
                tables: vec![table.to_string()],
                used,
            }),
        };
        for b in &self.bearings {
            if let Some(used) = edge(&b.table.speeds_rpm, speed_rpm) {
                add(SPEED, speed_rpm, used, &b.tag);
            }
            if let Some(t) = oil_c
                && let Some(used) = edge(&b.table.oil_c, t)
            {
                add(OIL, t, used, &b.tag);
            }
        }
        for &h in hot_spots {
            let Some(hs) = self.hot_spots.get(h) else {
                continue;
            };
            if let Some(t) = oil_c
                && let Some(used) = edge(&hs.params.oil_c, t)
            {
                add(OIL, t, used, &hs.name);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edges_clamp_outside_only() {
        assert_eq!(edge(&[35.0, 60.0], 90.0), Some(60.0));
        assert_eq!(edge(&[35.0, 60.0], 20.0), Some(35.0));
        assert_eq!(edge(&[35.0, 60.0], 35.0), None);
        assert_eq!(edge(&[35.0, 60.0], 47.0), None);
        assert_eq!(edge(&[0.0], 5000.0), None);
        assert_eq!(edge(&[], 1.0), None);
    }
}
