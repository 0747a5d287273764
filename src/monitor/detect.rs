//! What the Monitor keeps per machine to tell a spiral from ordinary plant behaviour:
//! the history of the measured inputs (oil inlet temperature and speed, the fit's
//! covariates), the last change point and the level hold after it, the trend, and the
//! vector-change reporting state. Data and its small helpers only: `evaluate.rs` and
//! `vector_change.rs` act on it.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::config::TrendConfig;
use super::fit::{MAX_COV, Obs};
use super::history::{Bin, History};
use super::trend::Trend;
use crate::sample::StampNs;

/// Names of the covariates, in the order they enter the fit when active.
pub const COVARIATE_NAMES: [&str; MAX_COV] = ["oil_inlet_temperature", "speed"];

/// Per probe: where its vector was when a vector change was last told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Reference {
    /// Probe id.
    pub probe: String,
    /// Fitted vector then, `[re, im]` um pp (lead convention).
    pub vector_um_pp: [f64; 2],
    /// When, ns.
    pub since_ns: StampNs,
}

/// The detection state of one machine (serialised with the snapshot).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct DetectState {
    /// Machine-level history of the inputs: real part the oil inlet temperature
    /// (degC, NaN when not measured), imaginary part the speed (rpm), binned on the
    /// probes' grid (the same trace time from the segment start).
    pub inputs: History,
    /// The last change point of the current segment, ns.
    pub last_change_ns: Option<StampNs>,
    /// Until then the spiral level may rise but not fall, ns.
    pub hold_until_ns: Option<StampNs>,
    /// The trend of the latest evaluation.
    pub trend: Trend,
    /// Per probe: the vector when a change was last told (or first fitted).
    pub references: Vec<Reference>,
    /// A change point happened since the references were set (the next report is a
    /// step, not a drift).
    pub stepped_since_reference: bool,
    /// When the last vector-change event went out, ns.
    pub last_report_ns: Option<StampNs>,
    /// Change points found.
    pub change_points: u64,
    /// Vector-change events emitted.
    pub vector_changes: u64,
    /// Per probe, the noise per sample and component of the latest fit, um pp (the
    /// step test's noise when it is below the test's own estimate).
    #[serde(default)]
    pub noise: Vec<(String, f64)>,
}

impl DetectState {
    /// Forget the segment: inputs, change point, hold and references.
    pub fn reset_segment(&mut self) {
        self.inputs.clear();
        self.last_change_ns = None;
        self.hold_until_ns = None;
        self.references.clear();
        self.stepped_since_reference = false;
    }
}

/// Reads one input from an input bin.
type Pick = fn(&Bin) -> f64;

/// The active covariates of a window of input bins and each bin's values.
pub(super) struct Covariates {
    /// How many are active (the first `k` of `names`).
    pub k: usize,
    /// Their names.
    pub names: Vec<&'static str>,
    /// Per input bin: time (s) and the active covariates' values.
    series: Vec<(f64, [f64; MAX_COV])>,
    /// The newest values (what the fitted current vector refers to).
    newest: [f64; MAX_COV],
}

/// Weighted standard deviation of one input over the bins (None: not all finite).
fn spread(bins: &[Bin], pick: impl Fn(&Bin) -> f64) -> Option<f64> {
    let n: f64 = bins.iter().map(|b| b.n as f64).sum();
    if n <= 0.0 {
        return None;
    }
    let mut mean = 0.0;
    for b in bins {
        let v = pick(b);
        if !v.is_finite() {
            return None;
        }
        mean += v * b.n as f64;
    }
    mean /= n;
    let var = bins
        .iter()
        .map(|b| b.n as f64 * (pick(b) - mean).powi(2))
        .sum::<f64>()
        / n;
    Some(var.sqrt())
}

impl Covariates {
    /// The covariates of the input bins `bins` (time order, this window): oil inlet
    /// temperature and speed each enter when their spread reaches the configured
    /// minimum.
    pub fn of(bins: &[Bin], cfg: &TrendConfig) -> Covariates {
        let mut pick: Vec<(&'static str, Pick)> = Vec::new();
        let oil: fn(&Bin) -> f64 = |b| b.re as f64;
        let speed: fn(&Bin) -> f64 = |b| b.im as f64;
        if spread(bins, oil).is_some_and(|s| s >= cfg.oil_covariate_min_c) {
            pick.push((COVARIATE_NAMES[0], oil));
        }
        if spread(bins, speed).is_some_and(|s| s >= cfg.speed_covariate_min_rpm) {
            pick.push((COVARIATE_NAMES[1], speed));
        }
        let k = pick.len();
        let series: Vec<(f64, [f64; MAX_COV])> = if k == 0 {
            Vec::new()
        } else {
            bins.iter()
                .map(|b| {
                    let mut u = [0.0; MAX_COV];
                    for (c, (_, f)) in pick.iter().enumerate() {
                        u[c] = f(b);
                    }
                    (b.t, u)
                })
                .collect()
        };
        let newest = series.last().map_or([0.0; MAX_COV], |s| s.1);
        Covariates {
            k,
            names: pick.iter().map(|p| p.0).collect(),
            series,
            newest,
        }
    }

    /// Fill the covariate values of a probe's observations (time order): the inputs
    /// interpolated linearly in time at each bin's mean time, as deviations from the
    /// newest values.
    pub fn fill(&self, obs: &mut [Obs]) {
        if self.k == 0 || self.series.is_empty() {
            return;
        }
        let s = &self.series;
        let mut j = 0;
        for o in obs.iter_mut() {
            while j + 1 < s.len() && s[j + 1].0 <= o.t {
                j += 1;
            }
            let u = if o.t <= s[0].0 {
                s[0].1
            } else if j + 1 >= s.len() {
                s[s.len() - 1].1
            } else {
                let (t0, u0) = s[j];
                let (t1, u1) = s[j + 1];
                let a = ((o.t - t0) / (t1 - t0).max(1e-9)).clamp(0.0, 1.0);
                let mut u = [0.0; MAX_COV];
                for c in 0..MAX_COV {
                    u[c] = u0[c] + a * (u1[c] - u0[c]);
                }
                u
            };
            for c in 0..self.k {
                o.u[c] = u[c] - self.newest[c];
            }
        }
    }
}

/// A complex phasor's change as the plant reads it: size (um pp) and direction as a
/// phase lag (degrees in [0, 360)).
pub(super) fn size_and_lag(d: Complex64) -> (f64, f64) {
    let lag = (-d.arg().to_degrees()).rem_euclid(360.0);
    (d.norm(), lag)
}
