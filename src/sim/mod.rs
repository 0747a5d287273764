//! Physically consistent traces from a machine, its rotor model and a scenario
//! (`spiralwatch simulate`). The bow of each active hot spot evolves by the slow
//! thermal dynamics of the model ([`crate::solve::slow`]: exact matrix exponential per
//! step, coefficients re-evaluated as speed and oil temperature move); the structure's
//! 1X response to unbalance and bow is read at each probe; measurement noise, outliers,
//! gaps, jitter and duplicates are added as the scenario says; so are ordinary plant
//! behaviour ([`plant`]: load steps, drifts, runout, the oil-temperature control loop,
//! speed wander) and sensor faults ([`faults`]: frozen and dead probes, spikes,
//! bursts). [`catalog`] builds the scenarios of issue 21's acceptance matrix at chosen
//! magnitudes, and [`simulate_samples`] runs one in memory, with the noise-free truth
//! of every sample.

pub mod catalog;
pub mod faults;
pub mod plant;
pub mod scenario;

use std::collections::BTreeMap;
use std::sync::Arc;

use num_complex::Complex64 as C64;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

pub use scenario::Scenario;

use crate::config::machine::probe_location;
use crate::model::RotorModel;
use crate::monitor::config::{MachineConfig, Rotation};
use crate::sample::{OilState, Phasor, Sample, Vector1X, rpm_to_rad_s};
use crate::solve::slow::{SlowModel, Unbalance};
use crate::solve::{FastSolver, OperatingPoint, ThermalSpec};
use faults::{FaultSpec, Faults};
use plant::{Plant, PlantSpec, ProbeSite};

/// Below this speed a monitoring system gives no 1X vectors, rpm.
pub const MIN_SPEED_RPM: f64 = 60.0;

/// What a simulation produced.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Summary {
    /// 1X samples emitted.
    pub vectors: usize,
    /// Oil-state samples emitted.
    pub oil_states: usize,
    /// Distinct operating points evaluated.
    pub operating_points: usize,
    /// Thermal exponents (alpha, nu - Omega; 1/s) at the first steady operating point.
    pub first_exponents: Vec<C64>,
}

/// Why a simulation could not run or stopped: one sentence.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario does not fit the machine or the model, or an operating point is one
    /// the solver cannot do (the sentence names it): bad input.
    #[error("{0}")]
    Scenario(String),
    /// The consumer of the samples (e.g. the trace writer) failed.
    #[error("{0}")]
    Emit(#[source] Box<dyn std::error::Error + Send + Sync + 'static>),
}

impl SimError {
    /// True when the scenario, machine or model is at fault (exit status 2), false when
    /// writing the samples failed (exit status 1).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, SimError::Scenario(_))
    }
}

impl From<String> for SimError {
    fn from(s: String) -> Self {
        SimError::Scenario(s)
    }
}

impl From<crate::model::UnknownHotSpot> for SimError {
    fn from(e: crate::model::UnknownHotSpot) -> Self {
        SimError::Scenario(e.to_string())
    }
}

impl From<&str> for SimError {
    fn from(s: &str) -> Self {
        SimError::Scenario(s.to_string())
    }
}

/// The noise-free truth behind one simulated 1X sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth {
    /// Time of the sample, s after the scenario's start (before stamp jitter).
    pub t_s: f64,
    /// The probe's 1X vector without noise and sensor faults: the model's response to
    /// unbalance and bow plus the plant effects, um pp (`X = A exp(-i lag)`).
    pub clean: Phasor,
    /// Shaft speed of the sample, rpm.
    pub speed_rpm: f64,
}

/// A simulated trace in memory: the samples in order of generation, the truth of
/// each (`None` for oil states), and the summary.
#[derive(Debug, Clone, Default)]
pub struct SimulatedTrace {
    /// The samples, as [`simulate`] hands them to its consumer.
    pub samples: Vec<Sample>,
    /// Per sample: the truth of a 1X vector, `None` for an oil state.
    pub truth: Vec<Option<Truth>>,
    /// What the simulation produced.
    pub summary: Summary,
}

impl SimulatedTrace {
    /// First time (s after the start) the clean 1X amplitude of any probe reaches
    /// `level_um_pp`, e.g. the alert amplitude a spiral must be warned of before.
    pub fn first_crossing_s(&self, level_um_pp: f64) -> Option<f64> {
        self.truth
            .iter()
            .flatten()
            .find(|t| t.clean.amplitude() >= level_um_pp)
            .map(|t| t.t_s)
    }
}

/// Run `scenario` in memory: every sample and its truth (tests and benchmarks need no
/// trace file; `simulate` writes the same samples).
pub fn simulate_samples(
    machine: &MachineConfig,
    model: Arc<RotorModel>,
    scenario: &Scenario,
) -> Result<SimulatedTrace, SimError> {
    let mut out = SimulatedTrace::default();
    out.summary = simulate_with_truth(machine, model, scenario, |s, t| {
        out.samples.push(s);
        out.truth.push(t);
        Ok::<(), std::convert::Infallible>(())
    })?;
    Ok(out)
}

/// Run `scenario` on `machine` with rotor `model`, handing every sample to `emit` in
/// time order of generation; an error of `emit` stops the run as [`SimError::Emit`].
pub fn simulate<E>(
    machine: &MachineConfig,
    model: Arc<RotorModel>,
    scenario: &Scenario,
    mut emit: impl FnMut(Sample) -> Result<(), E>,
) -> Result<Summary, SimError>
where
    E: std::error::Error + Send + Sync + 'static,
{
    simulate_with_truth(machine, model, scenario, |s, _| emit(s))
}

/// [`simulate`], handing `emit` the truth of each 1X sample beside it (`None` for an
/// oil state).
pub fn simulate_with_truth<E>(
    machine: &MachineConfig,
    model: Arc<RotorModel>,
    scenario: &Scenario,
    mut emit: impl FnMut(Sample, Option<Truth>) -> Result<(), E>,
) -> Result<Summary, SimError>
where
    E: std::error::Error + Send + Sync + 'static,
{
    let mut emit =
        |s: Sample, t: Option<Truth>| emit(s, t).map_err(|e| SimError::Emit(Box::new(e)));
    let mirror = if machine.rotation == Rotation::VToH {
        -1.0
    } else {
        1.0
    };
    // Probes: node from the model's bearing tag (or the node given), angle mirrored for
    // machines turning the other way.
    let wanted: Vec<&crate::monitor::config::ProbeConfig> = if scenario.probes.is_empty() {
        machine.probes.iter().collect()
    } else {
        scenario
            .probes
            .iter()
            .map(|id| {
                machine.probes.iter().find(|p| &p.id == id).ok_or_else(|| {
                    format!(
                        "scenario probe '{id}' is not a probe of machine '{}'",
                        machine.machine
                    )
                })
            })
            .collect::<Result<_, _>>()?
    };
    let mut probes = Vec::new();
    let mut sites = Vec::new();
    for p in &wanted {
        let loc = probe_location(p, machine.rotation, &model).ok_or_else(|| match &p.bearing {
            Some(tag) => format!(
                "probe '{}' sits at bearing '{tag}', which model '{}' lacks",
                p.id, model.name
            ),
            None => format!(
                "probe '{}' names no bearing or node of model '{}'",
                p.id, model.name
            ),
        })?;
        sites.push(ProbeSite {
            id: p.id.clone(),
            bearing: p.bearing.clone(),
            angle_deg: loc.angle_deg,
        });
        probes.push(loc);
    }
    let plant = Plant::new(
        &PlantSpec {
            runout: &scenario.runout,
            load_step: &scenario.load_step,
            drift: &scenario.drift,
            oil_oscillation: &scenario.oil_oscillation,
            speed_wander: &scenario.speed_wander,
            sample_interval_s: scenario.sample_interval_s,
            duration_s: scenario.duration_s(),
            seed: scenario.seed,
        },
        &sites,
    )?;
    let mut faults = Faults::new(
        &FaultSpec {
            freeze: &scenario.freeze,
            dead: &scenario.dead,
            spikes: &scenario.spikes,
            burst: &scenario.burst,
            seed: scenario.seed,
        },
        &sites,
    )?;
    let min_speed = scenario.min_speed_rpm.unwrap_or(MIN_SPEED_RPM);
    // The operating point: the profile's, moved by speed wander and the oil loop.
    let state_at = |t: f64| -> (f64, f64) {
        let (rpm, oil) = scenario.state_at(t);
        if plant.moves_operating_point() {
            ((rpm + plant.speed_dev(t)).max(0.0), oil + plant.oil_dev(t))
        } else {
            (rpm, oil)
        }
    };
    let names: Vec<String> = if !scenario.hot_spots.is_empty() {
        scenario.hot_spots.clone()
    } else if !machine.hot_spots.is_empty() {
        machine.hot_spots.clone()
    } else {
        model.hot_spots.iter().map(|h| h.name.clone()).collect()
    };
    let spots: Vec<usize> = names
        .iter()
        .map(|n| model.hot_spot_index(n))
        .collect::<Result<_, _>>()?;
    for o in &scenario.hot_spot_params {
        if !names.contains(&o.name) {
            return Err(SimError::Scenario(format!(
                "scenario sets parameters of hot spot '{}', which is not active (active: {})",
                o.name,
                names.join(", ")
            )));
        }
    }
    let unbalances: Vec<Unbalance> = scenario
        .unbalance
        .iter()
        .map(|u| {
            if u.node >= model.node_count() {
                Err(format!(
                    "unbalance node {} is off the shaft (0 to {})",
                    u.node,
                    model.node_count() - 1
                ))
            } else {
                Ok(Unbalance {
                    node: u.node,
                    magnitude_kg_m: u.magnitude_kg_m,
                    angle_deg: mirror * u.angle_deg,
                })
            }
        })
        .collect::<Result<_, _>>()?;
    let specs_at = |oil: f64| -> Vec<ThermalSpec> {
        spots
            .iter()
            .map(|&k| {
                let mut s = ThermalSpec::from_model(&model, k, Some(oil));
                if let Some(o) = scenario
                    .hot_spot_params
                    .iter()
                    .find(|o| o.name == model.hot_spots[k].name)
                {
                    if let Some(f) = o.p_scale {
                        s.param *= f;
                    }
                    if let Some(p) = o.p {
                        s.param = p;
                    }
                    if let Some(q) = o.q {
                        s.q_per_s = q;
                    }
                }
                s
            })
            .collect()
    };
    let mut solver = FastSolver::new(model.clone());
    let mut cache: BTreeMap<(i64, i64), SlowModel> = BTreeMap::new();
    let mut slow_at = |rpm: f64, oil: f64, solver: &mut FastSolver| -> Result<SlowModel, String> {
        // Steady speeds are exact; ramps are evaluated every 0.5 rpm and 0.05 degC.
        let key = ((rpm * 2.0).round() as i64, (oil * 20.0).round() as i64);
        if let Some(m) = cache.get(&key) {
            return Ok(m.clone());
        }
        let (r, o) = (key.0 as f64 / 2.0, key.1 as f64 / 20.0);
        let op = OperatingPoint {
            speed_rad_s: rpm_to_rad_s(r),
            oil_c: Some(o),
        };
        let m = SlowModel::new(solver, &op, &specs_at(o), &unbalances, &probes)
            .map_err(|e| format!("at {r} rpm and {o} degC: {e}"))?;
        if cache.len() > 20_000 {
            cache.clear();
        }
        cache.insert(key, m.clone());
        Ok(m)
    };
    let start_ns = chrono::DateTime::parse_from_rfc3339(&scenario.start)
        .map_err(|e| format!("scenario start: {e}"))?
        .timestamp_nanos_opt()
        .ok_or("scenario start is out of range")?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(scenario.seed);
    let noise = Normal::new(0.0, scenario.noise.sigma_um_pp.max(0.0)).map_err(|e| e.to_string())?;
    let oil_noise =
        Normal::new(0.0, scenario.noise.oil_sigma_c.max(0.0)).map_err(|e| e.to_string())?;
    let oil_bearing = machine.oil_bearing.clone().or_else(|| {
        model
            .bearings
            .iter()
            .find(|b| b.table.depends_on_oil())
            .map(|b| b.tag.clone())
    });
    // Initial bow: settled at the first running operating point, plus the offsets.
    let mut summary = Summary::default();
    let first_running = (0..)
        .map(|k| k as f64 * scenario.sample_interval_s)
        .take_while(|t| *t < scenario.duration_s())
        .find(|t| state_at(*t).0 >= min_speed);
    let mut bow = vec![C64::new(0.0, 0.0); spots.len()];
    if let Some(t) = first_running {
        let (rpm, oil) = state_at(t);
        let m = slow_at(rpm, oil, &mut solver)?;
        bow = m
            .fixed_point()
            .ok_or("the bow has no settled state at the first operating point")?;
        summary.first_exponents = m.exponents();
    }
    for b in &scenario.initial_bow {
        let k = names.iter().position(|n| n == &b.hot_spot).ok_or_else(|| {
            format!(
                "initial_bow names hot spot '{}', which is not active",
                b.hot_spot
            )
        })?;
        bow[k] += C64::from_polar(b.offset_um * 1e-6, mirror * b.angle_deg.to_radians());
    }
    let ids: Vec<String> = wanted.iter().map(|p| p.id.clone()).collect();
    let dt = scenario.sample_interval_s;
    let steps = (scenario.duration_s() / dt).floor() as usize;
    let mut next_oil = 0.0;
    let mut t_prev = 0.0;
    for k in 0..=steps {
        let t = k as f64 * dt;
        let (rpm, oil) = state_at(t);
        // Advance the bow from t_prev to t at the current operating point.
        let h = t - t_prev;
        t_prev = t;
        let running = rpm >= min_speed;
        let model_now = if running {
            Some(slow_at(rpm, oil, &mut solver)?)
        } else {
            None
        };
        if h > 0.0 {
            match &model_now {
                Some(m) => m.step(&mut bow, h),
                // At standstill the bow only cools: u' = -q u.
                None => {
                    let specs = specs_at(oil);
                    for (b, s) in bow.iter_mut().zip(&specs) {
                        *b *= (-s.q_per_s * h).exp();
                    }
                }
            }
        }
        if scenario.in_gap(t) {
            continue;
        }
        let stamp = |rng: &mut rand::rngs::StdRng| -> i64 {
            let j = if scenario.noise.jitter_s > 0.0 {
                rng.random_range(-scenario.noise.jitter_s..=scenario.noise.jitter_s)
            } else {
                0.0
            };
            start_ns + ((t + j) * 1e9).round() as i64
        };
        if t >= next_oil {
            if let Some(bearing) = &oil_bearing {
                let s = Sample::Oil(OilState {
                    stamp_ns: stamp(&mut rng),
                    machine: machine.machine.clone(),
                    bearing: bearing.clone(),
                    inlet_temperature_c: oil + oil_noise.sample(&mut rng),
                    flow_l_min: f64::NAN,
                });
                emit(s, None)?;
                summary.oil_states += 1;
            }
            next_oil = t + scenario.oil_sample_interval_s - 1e-9;
        }
        let Some(m) = model_now else { continue };
        let phasors = m.probes(&bow);
        for (k, (id, x)) in ids.iter().zip(phasors).enumerate() {
            // m 0-pk -> um pp, the plant's effects, then measurement noise and outliers.
            let mut clean = x * 2e6;
            if !plant.is_empty() {
                clean += plant.vector(k, t);
            }
            let mut z = clean;
            z += C64::new(noise.sample(&mut rng), noise.sample(&mut rng));
            if scenario.noise.outlier_fraction > 0.0
                && rng.random::<f64>() < scenario.noise.outlier_fraction
            {
                z += C64::from_polar(
                    scenario.noise.outlier_um_pp,
                    rng.random_range(0.0..std::f64::consts::TAU),
                );
            }
            if !faults.is_empty() {
                z = faults.report(k, t, dt, clean, z);
            }
            let truth = Some(Truth {
                t_s: t,
                clean: Phasor(clean),
                speed_rpm: rpm,
            });
            let ph = Phasor(z);
            let v = Vector1X {
                stamp_ns: stamp(&mut rng),
                machine: machine.machine.clone(),
                probe: id.clone(),
                speed_rpm: rpm,
                amplitude_um_pp: ph.amplitude(),
                phase_lag_deg: ph.lag_deg(),
            };
            let dup = scenario.noise.duplicate_fraction > 0.0
                && rng.random::<f64>() < scenario.noise.duplicate_fraction;
            if dup {
                emit(Sample::Vector(v.clone()), truth)?;
                summary.vectors += 1;
            }
            emit(Sample::Vector(v), truth)?;
            summary.vectors += 1;
        }
    }
    summary.operating_points = cache.len();
    Ok(summary)
}
