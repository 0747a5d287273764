//! Sensor faults of a simulated probe (issue 21): a frozen signal, a dead probe,
//! spikes and bursts. They act on what the probe reports, after the plant and the
//! measurement noise, never on the machine: the truth of a sample stays the clean
//! 1X vector.

use num_complex::Complex64 as C64;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use serde::Deserialize;

use super::plant::ProbeSite;

/// A frozen probe: from `start_s` it repeats the last value it reported before
/// (amplitude and phase identical, stamps and speed still moving), until `end_s`
/// if given (then it recovers).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Freeze {
    /// Probe id.
    pub probe: String,
    /// Start, s after the trace start.
    pub start_s: f64,
    /// Recovery, s after the trace start (absent: frozen to the end).
    #[serde(default)]
    pub end_s: Option<f64>,
}

/// How a dead probe reads.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeadMode {
    /// Amplitude implausibly near zero: `residual_um_pp`, at a random phase per sample
    /// (the 1X filter of the monitoring system on a flat signal); the noise is gone.
    #[default]
    NearZero,
    /// Constant phase: the phase is stuck at the last reported lag, the amplitude is
    /// the clean 1X amplitude without noise.
    ConstantPhase,
}

/// A dead probe (broken cable, failed driver) from `start_s`, until `end_s` if given.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dead {
    /// Probe id.
    pub probe: String,
    /// Start, s after the trace start.
    pub start_s: f64,
    /// Recovery, s after the trace start (absent: dead to the end).
    #[serde(default)]
    pub end_s: Option<f64>,
    /// How it reads.
    #[serde(default)]
    pub mode: DeadMode,
    /// Amplitude of a `near_zero` probe, um pp (default 0.05).
    #[serde(default = "default_residual")]
    pub residual_um_pp: f64,
}

fn default_residual() -> f64 {
    0.05
}

/// Spikes: single samples of a probe off by `size_um_pp` at a random angle, at a
/// mean rate of `rate_per_h` (a Bernoulli draw per sample).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spikes {
    /// Probe id (absent: every simulated probe, each on its own).
    #[serde(default)]
    pub probe: Option<String>,
    /// Mean number of spikes per hour and probe.
    pub rate_per_h: f64,
    /// Size of a spike's error, um pp.
    pub size_um_pp: f64,
}

/// A burst: from `start_s` for `duration_s`, a probe's noise is `sigma_um_pp` on each
/// phasor component on top of the scenario's (electrical interference, a loose
/// connector).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Burst {
    /// Probe id (absent: every simulated probe).
    #[serde(default)]
    pub probe: Option<String>,
    /// Start, s after the trace start.
    pub start_s: f64,
    /// Length, s.
    pub duration_s: f64,
    /// Extra Gaussian noise per phasor component, um pp.
    pub sigma_um_pp: f64,
}

fn active(t: f64, start: f64, end: Option<f64>) -> bool {
    t >= start && end.is_none_or(|e| t < e)
}

/// The sensor faults of a scenario for its probes, with their own random generator
/// (seeded from the scenario's seed, so faults never change the measurement noise of
/// a scenario), and each probe's last reported phasor.
pub(super) struct Faults {
    freeze: Vec<(usize, Freeze)>,
    dead: Vec<(usize, Dead)>,
    spikes: Vec<(Option<usize>, Spikes)>,
    bursts: Vec<(Option<usize>, Burst)>,
    last: Vec<Option<C64>>,
    rng: rand::rngs::StdRng,
}

fn probe_index(what: &str, id: &str, sites: &[ProbeSite]) -> Result<usize, String> {
    sites
        .iter()
        .position(|s| s.id == id)
        .ok_or_else(|| format!("{what} names probe '{id}', which is not simulated"))
}

/// The sensor faults of a scenario, as the simulator hands them over (the scenario
/// file's sections; this file knows nothing else of the scenario).
pub(super) struct FaultSpec<'a> {
    /// `[[freeze]]`.
    pub freeze: &'a [Freeze],
    /// `[[dead]]`.
    pub dead: &'a [Dead],
    /// `[[spikes]]`.
    pub spikes: &'a [Spikes],
    /// `[[burst]]`.
    pub burst: &'a [Burst],
    /// The scenario's seed.
    pub seed: u64,
}

impl Faults {
    /// Resolves the scenario's faults for `sites`.
    pub(super) fn new(s: &FaultSpec<'_>, sites: &[ProbeSite]) -> Result<Faults, String> {
        let opt = |what: &str, p: &Option<String>| -> Result<Option<usize>, String> {
            p.as_deref()
                .map(|id| probe_index(what, id, sites))
                .transpose()
        };
        Ok(Faults {
            freeze: s
                .freeze
                .iter()
                .enumerate()
                .map(|(i, f)| {
                    Ok((
                        probe_index(&format!("freeze[{i}]"), &f.probe, sites)?,
                        f.clone(),
                    ))
                })
                .collect::<Result<_, String>>()?,
            dead: s
                .dead
                .iter()
                .enumerate()
                .map(|(i, d)| {
                    Ok((
                        probe_index(&format!("dead[{i}]"), &d.probe, sites)?,
                        d.clone(),
                    ))
                })
                .collect::<Result<_, String>>()?,
            spikes: s
                .spikes
                .iter()
                .enumerate()
                .map(|(i, x)| Ok((opt(&format!("spikes[{i}]"), &x.probe)?, x.clone())))
                .collect::<Result<_, String>>()?,
            bursts: s
                .burst
                .iter()
                .enumerate()
                .map(|(i, x)| Ok((opt(&format!("burst[{i}]"), &x.probe)?, x.clone())))
                .collect::<Result<_, String>>()?,
            last: vec![None; sites.len()],
            rng: rand::rngs::StdRng::seed_from_u64(s.seed ^ 0x9e37_79b9_7f4a_7c15),
        })
    }

    /// Whether the scenario has any fault at all (then the noise path is untouched).
    pub(super) fn is_empty(&self) -> bool {
        self.freeze.is_empty()
            && self.dead.is_empty()
            && self.spikes.is_empty()
            && self.bursts.is_empty()
    }

    /// What probe `k` reports at `t` (sample interval `dt`, s), given its `clean` 1X
    /// phasor and the `noisy` one it would report when healthy (um pp).
    pub(super) fn report(&mut self, k: usize, t: f64, dt: f64, clean: C64, noisy: C64) -> C64 {
        let mut z = noisy;
        for (p, b) in &self.bursts {
            if p.is_none_or(|p| p == k) && t >= b.start_s && t < b.start_s + b.duration_s {
                let n = Normal::new(0.0, b.sigma_um_pp.max(0.0)).expect("finite sigma");
                z += C64::new(n.sample(&mut self.rng), n.sample(&mut self.rng));
            }
        }
        for (p, x) in &self.spikes {
            if p.is_none_or(|p| p == k) && self.rng.random::<f64>() < x.rate_per_h * dt / 3600.0 {
                let a = self.rng.random_range(0.0..std::f64::consts::TAU);
                z += C64::from_polar(x.size_um_pp, a);
            }
        }
        let last = self.last[k];
        if let Some((_, d)) = self
            .dead
            .iter()
            .find(|(p, d)| *p == k && active(t, d.start_s, d.end_s))
        {
            z = match d.mode {
                DeadMode::NearZero => {
                    let a = self.rng.random_range(0.0..std::f64::consts::TAU);
                    C64::from_polar(d.residual_um_pp, a)
                }
                DeadMode::ConstantPhase => {
                    let arg = last.map_or(clean.arg(), |l| l.arg());
                    C64::from_polar(clean.norm(), arg)
                }
            };
            // A dead probe keeps its stuck phase: remember what it reported.
            self.last[k] = Some(z);
            return z;
        }
        if self
            .freeze
            .iter()
            .any(|(p, f)| *p == k && active(t, f.start_s, f.end_s))
        {
            if let Some(l) = last {
                return l;
            }
        }
        self.last[k] = Some(z);
        z
    }
}
