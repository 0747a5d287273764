//! The Monitor's view of a rotor model ([`crate::physics::Predictor`]) on the
//! fast solver: thermal eigenvalues of each hot-spot candidate at the current speed and
//! oil state (cached per operating point), and p, q identified from a measured spiral
//! (PHYSICS.md §6, in the general 2x2 form).

use std::collections::BTreeMap;
use std::sync::Arc;

use num_complex::Complex64 as C64;

use super::advice::{AdviceRequest, Search, advise_with_margin};
use super::campbell::{
    CRITICAL_SEARCH_SPEEDS, Crossing, critical_search_top, critical_speeds, nearest_critical_in,
};
use super::chart::{coupling, threshold};
use super::shape::bow_pattern;
use super::slow::ProbeLocation;
use super::structure::{OperatingPoint, bearing_states};
use super::thermal::{FastSolver, SolveError, ThermalSpec};
use crate::model::{RotorModel, UnknownHotSpot};
use crate::physics::{
    Advice, AdviceOutcome, CandidatePattern, CandidatePrediction, Clamped, CriticalSpeed,
    Identified, PredictError, Predictor,
};
use crate::sample::rpm_to_rad_s;

/// Operating points are cached at this resolution: 0.5 rpm and 0.05 degC.
fn key(speed_rpm: f64, oil_c: Option<f64>) -> (i64, i64) {
    (
        (speed_rpm * 2.0).round() as i64,
        oil_c.map(|t| (t * 20.0).round() as i64).unwrap_or(i64::MIN),
    )
}

/// Critical speeds are cached per oil state at 1 degC: they move by well under 1 %
/// per degC of oil inlet temperature, and each search is a whole Campbell diagram.
/// Run the calling thread at the lowest scheduling priority (nice 19): the background
/// critical-speed search yields the CPU to ingest and to everything else.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    // SAFETY: setpriority on the calling thread's id (nice values are per thread on
    // Linux); no memory is involved, a failure only leaves the priority as it was.
    unsafe {
        let tid = libc::gettid();
        let _ = libc::setpriority(libc::PRIO_PROCESS, tid as libc::id_t, 19);
    }
}

/// A speed a critical-speed search can start from: zero or positive, rpm.
fn check_critical_speed(speed_rpm: f64) -> Result<(), PredictError> {
    if speed_rpm.is_finite() && speed_rpm >= 0.0 {
        Ok(())
    } else {
        Err(PredictError::CriticalSpeeds {
            speed_rpm,
            source: "the speed must be zero or positive".into(),
        })
    }
}

fn critical_key(oil_c: Option<f64>) -> i64 {
    oil_c.map(|t| t.round() as i64).unwrap_or(i64::MIN)
}

/// Bound on cached operating points; the cache is cleared when it is full (a machine
/// visits few operating points, so this is rare and keeps memory bounded).
const CACHE_LIMIT: usize = 512;

/// Why a predictor cannot be built on a model: one sentence naming the model and the
/// hot spot.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PredictorError {
    /// A configured hot spot is not in the model.
    #[error(transparent)]
    UnknownHotSpot(#[from] UnknownHotSpot),
    /// The model has no hot spots at all.
    #[error("model '{0}' has no hot spots to predict")]
    NoHotSpots(String),
}

/// A [`Predictor`] on a rotor model.
pub struct ModelPredictor {
    solver: FastSolver,
    candidates: Vec<usize>,
    cache: BTreeMap<(i64, i64), Vec<CandidatePrediction>>,
    /// The machine's probes (id, node, angle) the bow patterns are read at; empty: no
    /// patterns.
    probes: Vec<(String, ProbeLocation)>,
    /// Bow patterns per operating point (same keys as `cache`).
    patterns: BTreeMap<(i64, i64), Vec<CandidatePattern>>,
    /// Per oil-temperature key: the top of the searched speed range (rpm) and the
    /// crossings with 1X found below it. Critical speeds depend on the oil state, not
    /// on the current speed, so one search serves a whole run-up.
    criticals: BTreeMap<i64, (f64, Vec<Crossing>)>,
    /// Whether [`Predictor::nearest_critical_speed`] searches on a thread of its own
    /// (the default) rather than in the caller.
    background_criticals: bool,
    /// The critical-speed search running on its own thread, if any.
    job: Option<CriticalJob>,
    /// How long a background search waits before it starts.
    critical_delay: std::time::Duration,
}

/// How long a background critical-speed search waits before it starts: a daemon's
/// first minute (state restore, queued samples, the first predictions of every
/// machine) gets the CPU first. The search then takes a few seconds (tg9: 48 speeds).
pub const CRITICAL_SEARCH_DELAY: std::time::Duration = std::time::Duration::from_secs(30);

/// A critical-speed search on a thread of its own: oil key, top of the speed range
/// (rpm), and the thread, which returns the crossings.
struct CriticalJob {
    key: i64,
    top: f64,
    handle: std::thread::JoinHandle<Result<Vec<Crossing>, SolveError>>,
}

impl std::fmt::Debug for CriticalJob {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CriticalJob")
            .field("key", &self.key)
            .field("top", &self.top)
            .finish_non_exhaustive()
    }
}

impl ModelPredictor {
    /// A predictor for the hot spots `candidates` (names; empty: all of the model's).
    pub fn new(
        model: impl Into<Arc<RotorModel>>,
        candidates: &[String],
    ) -> Result<Self, PredictorError> {
        let model: Arc<RotorModel> = model.into();
        let idx = if candidates.is_empty() {
            (0..model.hot_spots.len()).collect()
        } else {
            candidates
                .iter()
                .map(|c| model.hot_spot_index(c))
                .collect::<Result<Vec<_>, _>>()?
        };
        if idx.is_empty() {
            return Err(PredictorError::NoHotSpots(model.name.clone()));
        }
        Ok(ModelPredictor {
            solver: FastSolver::new(model),
            candidates: idx,
            cache: BTreeMap::new(),
            probes: Vec::new(),
            patterns: BTreeMap::new(),
            criticals: BTreeMap::new(),
            background_criticals: true,
            job: None,
            critical_delay: CRITICAL_SEARCH_DELAY,
        })
    }

    /// The same predictor answering [`Predictor::nearest_critical_speed`] in the
    /// caller, blocking for the search (several seconds at a new oil state in a debug
    /// build). By default the search runs on a thread of its own and the answer is
    /// None until it is done, so the Monitor's ingest never waits for it.
    pub fn with_inline_critical_speeds(mut self) -> Self {
        self.background_criticals = false;
        self
    }

    /// The same predictor with background critical-speed searches starting `delay`
    /// after they are asked for (default [`CRITICAL_SEARCH_DELAY`]).
    pub fn with_critical_search_delay(mut self, delay: std::time::Duration) -> Self {
        self.critical_delay = delay;
        self
    }

    /// The same predictor reading the bow patterns ([`Predictor::patterns`]) at the
    /// machine's probes: `(probe id, node and angle in the model's frame)`, in the
    /// machine's configuration order. Without probes it gives no patterns.
    pub fn with_probes(mut self, probes: Vec<(String, ProbeLocation)>) -> Self {
        self.probes = probes;
        self.patterns.clear();
        self
    }

    /// The probes the bow patterns are read at.
    pub fn probes(&self) -> &[(String, ProbeLocation)] {
        &self.probes
    }

    fn patterns_uncached(
        &mut self,
        speed_rpm: f64,
        oil_c: Option<f64>,
    ) -> Result<Vec<CandidatePattern>, PredictError> {
        let predictions = self.predict(speed_rpm, oil_c)?;
        let op = OperatingPoint {
            speed_rad_s: rpm_to_rad_s(speed_rpm),
            oil_c,
        };
        let locations: Vec<ProbeLocation> = self.probes.iter().map(|(_, l)| *l).collect();
        let mut out = Vec::with_capacity(self.candidates.len());
        for (&c, pr) in self.candidates.clone().iter().zip(&predictions) {
            let spec = ThermalSpec::from_model(self.solver.model(), c, oil_c);
            let pattern = bow_pattern(
                &mut self.solver,
                &op,
                &spec,
                pr.phasor_exponent(),
                &locations,
            )
            .map_err(|e| PredictError::Solver {
                hot_spot: pr.hot_spot.clone(),
                source: Box::new(e),
            })?;
            out.push(CandidatePattern {
                hot_spot: pr.hot_spot.clone(),
                probes: self
                    .probes
                    .iter()
                    .map(|(id, _)| id.clone())
                    .zip(pattern)
                    .collect(),
            });
        }
        Ok(out)
    }

    /// The model.
    pub fn model(&self) -> &RotorModel {
        self.solver.model()
    }

    /// The critical speed nearest `speed_rpm` at oil inlet temperature `oil_c`
    /// (crossing of a mode with damping ratio below 0.2 with 1X, see
    /// [`super::campbell`]); None when the model has none between standstill and 25 %
    /// above the larger of its rated speed and `speed_rpm`. The crossings are computed
    /// once per oil state, rounded to 1 degC (the search runs at the rounded
    /// temperature, so the answer does not depend on which temperature came first),
    /// and kept; a speed above the searched range
    /// extends it.
    pub fn nearest_critical_speed(
        &mut self,
        speed_rpm: f64,
        oil_c: Option<f64>,
    ) -> Result<Option<Crossing>, PredictError> {
        check_critical_speed(speed_rpm)?;
        let k = critical_key(oil_c);
        if self.needs_search(k, speed_rpm) {
            let top = critical_search_top(self.solver.model(), speed_rpm);
            let c = critical_speeds(
                self.solver.model_arc(),
                oil_c.map(f64::round),
                top,
                CRITICAL_SEARCH_SPEEDS,
            )
            .map_err(|e| PredictError::CriticalSpeeds {
                speed_rpm,
                source: Box::new(e),
            })?;
            self.keep_criticals(k, top, c.crossings);
        }
        Ok(self.nearest_known(k, speed_rpm))
    }

    /// [`Self::nearest_critical_speed`] without waiting: the answer when the search for
    /// this oil state is done, else None, with the search started on a thread of its
    /// own (one at a time; a search for another oil state runs to its end first),
    /// after the delay of [`Self::with_critical_search_delay`].
    pub fn nearest_critical_speed_nowait(
        &mut self,
        speed_rpm: f64,
        oil_c: Option<f64>,
    ) -> Result<Option<Crossing>, PredictError> {
        check_critical_speed(speed_rpm)?;
        if self.job.as_ref().is_some_and(|j| j.handle.is_finished()) {
            let job = self.job.take().expect("checked above");
            match job.handle.join() {
                Ok(Ok(list)) => self.keep_criticals(job.key, job.top, list),
                Ok(Err(e)) => {
                    return Err(PredictError::CriticalSpeeds {
                        speed_rpm,
                        source: Box::new(e),
                    });
                }
                Err(_) => {
                    return Err(PredictError::CriticalSpeeds {
                        speed_rpm,
                        source: "the critical-speed search failed".into(),
                    });
                }
            }
        }
        let k = critical_key(oil_c);
        if !self.needs_search(k, speed_rpm) {
            return Ok(self.nearest_known(k, speed_rpm));
        }
        if self.job.is_none() {
            let top = critical_search_top(self.solver.model(), speed_rpm);
            let model = self.solver.model_arc();
            let oil = oil_c.map(f64::round);
            let delay = self.critical_delay;
            let handle = std::thread::Builder::new()
                .name("critical-speeds".into())
                .spawn(move || {
                    lower_priority();
                    std::thread::sleep(delay);
                    critical_speeds(model, oil, top, CRITICAL_SEARCH_SPEEDS).map(|c| c.crossings)
                })
                .map_err(|e| PredictError::CriticalSpeeds {
                    speed_rpm,
                    source: Box::new(e),
                })?;
            self.job = Some(CriticalJob {
                key: k,
                top,
                handle,
            });
        }
        Ok(None)
    }

    /// Whether the crossings known for oil key `k` do not cover `speed_rpm`.
    fn needs_search(&self, k: i64, speed_rpm: f64) -> bool {
        match self.criticals.get(&k) {
            Some((top, _)) => speed_rpm * 1.25 > *top,
            None => true,
        }
    }

    fn keep_criticals(&mut self, k: i64, top: f64, list: Vec<Crossing>) {
        if self.criticals.len() >= CACHE_LIMIT {
            self.criticals.clear();
        }
        self.criticals.insert(k, (top, list));
    }

    /// The critical crossing nearest `speed_rpm` among those known for oil key `k`.
    fn nearest_known(&self, k: i64, speed_rpm: f64) -> Option<Crossing> {
        self.criticals
            .get(&k)
            .and_then(|(_, list)| nearest_critical_in(list, speed_rpm))
    }

    fn predict_uncached(
        &mut self,
        speed_rpm: f64,
        oil_c: Option<f64>,
    ) -> Result<Vec<CandidatePrediction>, PredictError> {
        let op = OperatingPoint {
            speed_rad_s: rpm_to_rad_s(speed_rpm),
            oil_c,
        };
        let mut out = Vec::with_capacity(self.candidates.len());
        for &c in &self.candidates.clone() {
            let spec = ThermalSpec::from_model(self.solver.model(), c, oil_c);
            let solver_error = |e: SolveError, solver: &FastSolver| PredictError::Solver {
                hot_spot: solver.model().hot_spots[c].name.clone(),
                source: Box::new(e),
            };
            let ev = self
                .solver
                .eigenvalues(&op, &[spec])
                .map_err(|e| solver_error(e, &self.solver))?[0];
            let th = threshold(&mut self.solver, &op, &spec)
                .map_err(|e| solver_error(e, &self.solver))?;
            out.push(CandidatePrediction {
                hot_spot: self.solver.model().hot_spots[c].name.clone(),
                law: spec.law,
                alpha_per_s: ev.alpha_per_s,
                nu_rad_s: ev.nu_rad_s(),
                speed_rad_s: op.speed_rad_s,
                oil_inlet_c: oil_c,
                p: spec.param,
                q_per_s: spec.q_per_s,
                threshold_p_over_q: th.exact,
            });
        }
        Ok(out)
    }
}

/// The Monitor's form of one search outcome: the advised value and which way it moves.
fn outcome(search: &Search, from: Option<f64>) -> (Option<f64>, AdviceOutcome) {
    match search {
        Search::Found(t) => (
            Some(t.value),
            if from.is_some_and(|f| t.value < f) {
                AdviceOutcome::Lower
            } else {
                AdviceOutcome::Raise
            },
        ),
        Search::AlreadyStable => (None, AdviceOutcome::AlreadyStable),
        Search::NoneWithinTables => (None, AdviceOutcome::NoneWithinTables),
        Search::NotApplicable(_) => (None, AdviceOutcome::NotApplicable),
    }
}

impl Predictor for ModelPredictor {
    fn nearest_critical_speed(
        &mut self,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
    ) -> Result<Option<CriticalSpeed>, PredictError> {
        let c = if self.background_criticals {
            self.nearest_critical_speed_nowait(speed_rpm, oil_inlet_c)?
        } else {
            ModelPredictor::nearest_critical_speed(self, speed_rpm, oil_inlet_c)?
        };
        Ok(c.map(|c| CriticalSpeed {
            speed_rpm: c.speed_rpm,
            frequency_hz: c.frequency_hz,
            damping_ratio: c.damping_ratio,
            whirl: c.whirl.as_str().to_string(),
            oil_inlet_temperature_c: oil_inlet_c.map(f64::round),
        }))
    }

    fn advise(
        &mut self,
        identified: &Identified,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
        margin_per_s: f64,
    ) -> Result<Advice, PredictError> {
        let idx = self
            .solver
            .model()
            .hot_spot_index(&identified.hot_spot)
            .map_err(|e| PredictError::UnknownHotSpot(e.to_string()))?;
        let req = AdviceRequest {
            hot_spot: idx,
            speed_rpm,
            oil_c: oil_inlet_c,
            param: identified.p,
            q_per_s: identified.q_per_s,
        };
        let a = advise_with_margin(&mut self.solver, &req, margin_per_s).map_err(|e| {
            PredictError::Solver {
                hot_spot: identified.hot_spot.clone(),
                source: Box::new(e),
            }
        })?;
        let (oil_t, oil) = outcome(&a.oil, oil_inlet_c);
        let (speed, sp) = outcome(&a.speed, Some(speed_rpm));
        Ok(Advice {
            hot_spot: a.hot_spot,
            oil_bearing: a.oil_bearing,
            oil_inlet_temperature_c: oil_t,
            oil,
            speed_rpm: speed,
            speed: sp,
            from_oil_inlet_temperature_c: oil_inlet_c,
            from_speed_rpm: speed_rpm,
            margin_per_s: a.margin_per_s,
        })
    }

    fn clamped(&self, speed_rpm: f64, oil_inlet_c: Option<f64>) -> Vec<Clamped> {
        self.solver
            .model()
            .clamped(speed_rpm, oil_inlet_c, &self.candidates)
    }

    fn candidates(&self) -> Vec<String> {
        self.candidates
            .iter()
            .map(|&c| self.solver.model().hot_spots[c].name.clone())
            .collect()
    }

    fn predict(
        &mut self,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
    ) -> Result<Vec<CandidatePrediction>, PredictError> {
        if !(speed_rpm.is_finite() && speed_rpm > 0.0) {
            return Err(PredictError::NotTurning { speed_rpm });
        }
        let k = key(speed_rpm, oil_inlet_c);
        if let Some(v) = self.cache.get(&k) {
            return Ok(v.clone());
        }
        let v = self.predict_uncached(speed_rpm, oil_inlet_c)?;
        if self.cache.len() >= CACHE_LIMIT {
            self.cache.clear();
        }
        self.cache.insert(k, v.clone());
        Ok(v)
    }

    fn patterns(
        &mut self,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
    ) -> Result<Vec<CandidatePattern>, PredictError> {
        if self.probes.is_empty() {
            return Ok(Vec::new());
        }
        if !(speed_rpm.is_finite() && speed_rpm > 0.0) {
            return Err(PredictError::NotTurning { speed_rpm });
        }
        let k = key(speed_rpm, oil_inlet_c);
        if let Some(v) = self.patterns.get(&k) {
            return Ok(v.clone());
        }
        let v = self.patterns_uncached(speed_rpm, oil_inlet_c)?;
        if self.patterns.len() >= CACHE_LIMIT {
            self.patterns.clear();
        }
        self.patterns.insert(k, v.clone());
        Ok(v)
    }

    fn identify(
        &mut self,
        hot_spot: &str,
        speed_rpm: f64,
        oil_inlet_c: Option<f64>,
        measured_s: C64,
    ) -> Result<Identified, PredictError> {
        if !(speed_rpm.is_finite() && speed_rpm > 0.0) {
            return Err(PredictError::NotTurning { speed_rpm });
        }
        let idx = self
            .solver
            .model()
            .hot_spot_index(hot_spot)
            .map_err(|e| PredictError::UnknownHotSpot(e.to_string()))?;
        let solver_error = |source: SolveError| PredictError::Solver {
            hot_spot: hot_spot.to_string(),
            source: Box::new(source),
        };
        let op = OperatingPoint {
            speed_rad_s: rpm_to_rad_s(speed_rpm),
            oil_c: oil_inlet_c,
        };
        let spec = ThermalSpec::from_model(self.solver.model(), idx, oil_inlet_c);
        let (p_eff, q) =
            identify_pq(&mut self.solver, &op, &spec, measured_s).map_err(|e| match e {
                IdentifyError::Solve(s) => solver_error(s),
                other => PredictError::NotIdentifiable {
                    hot_spot: hot_spot.to_string(),
                    reason: other.to_string(),
                },
            })?;
        // A heat removal q <= 0 would mean the hot spot gains heat by itself: no heat
        // law of the model explains such a spiral, so it is no identification.
        if !(q > 0.0) {
            return Err(PredictError::NotIdentifiable {
                hot_spot: hot_spot.to_string(),
                reason: format!(
                    "the identified heat removal q = {q:.3e} 1/s is not physical (q must be positive), so this hot spot's heat law does not explain the spiral"
                ),
            });
        }
        let param = spec.law.effective_p(1.0, op.speed_rad_s);
        let param = p_eff / param;
        let th = threshold(
            &mut self.solver,
            &op,
            &ThermalSpec {
                q_per_s: q.max(1e-12),
                ..spec
            },
        )
        .map_err(solver_error)?;
        let margin = th.exact.map(|t| 1.0 - (param / q) / t);
        Ok(Identified {
            hot_spot: hot_spot.to_string(),
            p: param,
            q_per_s: q,
            threshold_p_over_q: th.exact,
            margin,
        })
    }
}

/// Why [`identify_pq`] cannot give p and q for a measured spiral.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentifyError {
    /// The operating point has a standing shaft.
    #[error("identification needs a turning shaft")]
    NotTurning,
    /// `Im b00 = 0`: the spiral's rotation rate carries no information on p.
    #[error(
        "the model's receptance at the hot spot has no imaginary part here, so the spiral rate does not determine p"
    )]
    NoImaginaryPart,
    /// Newton on `det(s + q - p B) = 0` did not converge.
    #[error("identification of p and q did not converge")]
    NoConvergence,
    /// The coupling could not be computed.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// Effective p and q of one hot spot such that the measured phasor exponent `s` is its
/// thermal exponent at `op`: `det(s + q - p B) = 0` with `B` the circular coupling at s
/// (2x2: forward and backward whirl), solved by Newton from the isotropic first-order
/// values `p = Im s / Im b00`, `q = p Re b00 - Re s`.
pub fn identify_pq(
    solver: &mut FastSolver,
    op: &OperatingPoint,
    spec: &ThermalSpec,
    s: C64,
) -> Result<(f64, f64), IdentifyError> {
    let omega = op.speed_rad_s;
    if !(omega > 0.0) {
        return Err(IdentifyError::NotTurning);
    }
    let (bearings, _) = bearing_states(solver.model(), op);
    let b = coupling(solver, &bearings, spec, omega, s)?;
    if b[0][0].im.abs() < 1e-300 {
        return Err(IdentifyError::NoImaginaryPart);
    }
    let mut p = s.im / b[0][0].im;
    let mut q = p * b[0][0].re - s.re;
    let i2w = C64::new(0.0, 2.0 * omega);
    for _ in 0..50 {
        let e1 = s + q - p * b[0][0];
        let e2 = s + q + i2w - p * b[1][1];
        let f = e1 * e2 - p * p * b[0][1] * b[1][0];
        let fp = -b[0][0] * e2 - b[1][1] * e1 - 2.0 * p * b[0][1] * b[1][0];
        let fq = e1 + e2;
        let det = fp.re * fq.im - fq.re * fp.im;
        if det == 0.0 || !det.is_finite() {
            break;
        }
        let dp = (-f.re * fq.im + fq.re * f.im) / det;
        let dq = (-fp.re * f.im + fp.im * f.re) / det;
        p += dp;
        q += dq;
        if dp.abs() <= 1e-14 * p.abs() && dq.abs() <= 1e-14 * q.abs().max(1e-300) {
            break;
        }
    }
    if !(p.is_finite() && q.is_finite()) {
        return Err(IdentifyError::NoConvergence);
    }
    Ok((p, q))
}
