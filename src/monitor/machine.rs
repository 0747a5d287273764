//! The state the Monitor keeps per machine ([`MachineState`]) and per probe
//! ([`ProbeState`]), grouped by what it is for: the time line, the operating state
//! (segment, oil), the fit, the comparison with the model, the level logic and the
//! data-quality rate limit. Everything here is serialised with the snapshot.

use serde::{Deserialize, Serialize};

use super::config::MachineConfig;
use super::counters::MachineCounters;
use super::detect::DetectState;
use super::diagnosis::DiagnosisState;
use super::finding::Finding;
use super::history::{History, Screen};
use super::levels::LevelState;
use super::predict::{
    Advice, CandidateMatch, CandidatePattern, CandidatePrediction, Clamped, CriticalSpeed,
    Identified,
};
use super::ratelimit::RateLimit;
use super::run_state::{RunTracker, SlowRoll};
use super::sensor::{SensorCheck, Suspect};
use crate::sample::StampNs;

/// One probe: its bounded history of the current segment and what the intake knows of
/// its time line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct ProbeState {
    /// Probe id.
    pub id: String,
    /// Multi-resolution history of the current segment (trace time from its start).
    pub history: History,
    /// Single-sample outlier screen.
    pub screen: Screen,
    /// Newest accepted stamp, ns.
    pub last_stamp: Option<StampNs>,
    /// Smoothed sample interval, s (0: not known yet).
    pub dt_ewma_s: f64,
    /// No samples for longer than `operating.stale_after_s`.
    pub stale: bool,
    /// Consecutive late (out-of-order) samples; a long run is a clock jump.
    pub ooo_run: u32,
    /// Sensor validation (`sensor.rs`): why the probe is suspect now (None: healthy).
    /// A suspect probe's samples stay out of its history and the probe out of the fit.
    #[serde(default)]
    pub suspect: Option<Suspect>,
    /// Sensor validation: the validator's state.
    #[serde(default)]
    pub sensor: SensorCheck,
    /// Its slow-roll (runout) vector (`run_state.rs`).
    #[serde(default)]
    pub slow_roll: SlowRoll,
    /// Taken out of service by an operator (`service.rs`): like a suspect probe, its
    /// samples stay out of its history and the probe out of the fit.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub out_of_service: bool,
}

impl ProbeState {
    /// A probe with no data yet.
    pub fn new(id: &str) -> Self {
        ProbeState {
            id: id.to_string(),
            history: History::default(),
            screen: Screen::default(),
            last_stamp: None,
            dt_ewma_s: 0.0,
            stale: false,
            ooo_run: 0,
            suspect: None,
            sensor: SensorCheck::default(),
            slow_roll: SlowRoll::default(),
            out_of_service: false,
        }
    }

    /// Bytes of state: the struct itself and everything it owns on the heap.
    pub fn state_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.id.capacity()
            + self.history.heap_bytes()
            + self.screen.heap_bytes()
            + self.sensor.heap_bytes()
    }
}

/// A steady-state segment: constant speed (within tolerance) and oil state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct Segment {
    /// First sample of the segment, ns.
    pub start_ns: StampNs,
    /// Speed that opened the segment, rpm (the tolerance is measured from it).
    pub ref_speed_rpm: f64,
    /// Sum of the speeds of its samples, rpm.
    pub speed_sum: f64,
    /// Number of speeds summed.
    pub speed_n: u64,
    /// Oil inlet temperature reference of the step test, degC: the temperature the
    /// segment started with, following the oil with the time constant
    /// `operating.oil_step_window_s`.
    pub oil_ref_c: Option<f64>,
    /// Stamp of the oil sample the reference last followed, ns.
    #[serde(default)]
    pub oil_ref_ns: Option<StampNs>,
    /// An unconfigured machine's speed class and limits were revised from this
    /// segment (once it had run steadily for `fit.min_fit_s`).
    #[serde(default)]
    pub class_learnt: bool,
}

impl Segment {
    /// Mean speed of the segment, rpm.
    pub fn mean_speed(&self) -> f64 {
        if self.speed_n > 0 {
            self.speed_sum / self.speed_n as f64
        } else {
            self.ref_speed_rpm
        }
    }
}

/// The machine's time line, from the sample stamps.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct Clock {
    /// First accepted stamp, ns (stale probes count from here).
    pub first_ns: Option<StampNs>,
    /// Newest accepted stamp, ns.
    pub latest_ns: Option<StampNs>,
    /// Time of the last evaluation, ns.
    pub last_eval_ns: Option<StampNs>,
    /// Where input resumed after a restore ([`super::Monitor::resume_at`]): stale probes
    /// count from here, not across the span the daemon did not see. Not persisted.
    #[serde(skip)]
    pub resumed_ns: Option<StampNs>,
}

/// Where the machine runs: the current segment and the oil state.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct Operating {
    /// The current steady-state segment (None while stopped).
    pub segment: Option<Segment>,
    /// Oil inlet temperature of the oil bearing, degC.
    pub oil_c: Option<f64>,
}

/// The fit of the current segment.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct FitState {
    /// Finding of the current segment's latest fit.
    pub finding: Option<Finding>,
    /// Latest finding of any segment (for status and overlays).
    pub last_finding: Option<Finding>,
    /// s of the last fit, `[re, im]` 1/s: the next fit starts from it.
    pub warm_s: Option<[f64; 2]>,
    /// Refits in the current segment.
    pub segment_fits: u64,
    /// The step test and the refit run at every evaluation until then, ns: the newest
    /// data left the last fit (see `schedule.rs`).
    #[serde(default)]
    pub active_until_ns: Option<StampNs>,
}

/// The rotor model's view of the operating point and its comparison with the fit.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub(super) struct Comparison {
    /// Thermal eigenvalue of each candidate at the operating point.
    pub predictions: Vec<CandidatePrediction>,
    /// Operating point of `predictions`: speed (rpm) and oil (degC).
    pub predicted_at: Option<(f64, Option<f64>)>,
    /// The model predicts an increasing spiral here.
    pub unstable: bool,
    /// What of `predicted_at` lies outside the model's tables (answered with the
    /// tables' edges); empty inside them.
    #[serde(default)]
    pub clamped: Vec<Clamped>,
    /// The model's bow pattern of each candidate at the machine's probes, at the
    /// operating point of `predictions` (empty: no probe positions known).
    #[serde(default)]
    pub patterns: Vec<CandidatePattern>,
    /// The model's critical speed nearest the speed of `predictions`, at their oil
    /// state (None: none in the range searched, or no model).
    #[serde(default)]
    pub critical: Option<CriticalSpeed>,
    /// Candidate with the highest match score (shape and eigenvalue).
    pub best_candidate: Option<String>,
    /// Eigenvalue distance of every candidate, in the order of `ranking`.
    pub candidate_distance: Vec<(String, f64)>,
    /// Every candidate's match with the measured spiral, best first.
    #[serde(default)]
    pub ranking: Vec<CandidateMatch>,
    /// p, q identified for the best candidate.
    pub identified: Option<Identified>,
    /// Why p and q could not be identified for the best candidate (one clause, e.g. an
    /// identified q that is not physical); None when identified or not tried.
    #[serde(default)]
    pub not_identified: Option<String>,
    /// Measured s the identification was made for, `[re, im]` 1/s.
    pub identified_s: Option<[f64; 2]>,
    /// The model's advice for the identified spiral (computed at watch or above).
    #[serde(default)]
    pub advice: Option<Advice>,
    /// `[p, q]` of the identification the advice was computed for.
    #[serde(default)]
    pub advice_for: Option<[f64; 2]>,
}

/// Everything the Monitor keeps about one machine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(super) struct MachineState {
    /// Its configuration (model-free default for learnt machines).
    pub config: MachineConfig,
    /// Learnt from the data (not configured).
    pub unconfigured: bool,
    /// Its probes, configured ones first in configuration order.
    pub probes: Vec<ProbeState>,
    /// Index of the probe of the last sample (a lookup hint, not state).
    #[serde(skip)]
    probe_hint: ProbeHint,
    /// The first grid time after the last evaluation (a cache, not state).
    #[serde(skip)]
    eval_grid: EvalGrid,
    /// Time line.
    pub clock: Clock,
    /// Segment and oil state.
    pub operating: Operating,
    /// Fit of the current segment.
    pub fit: FitState,
    /// Model predictions and their comparison with the fit.
    pub model: Comparison,
    /// Level logic.
    pub levels: LevelState,
    /// Rate limit of its data-quality events.
    pub quality: RateLimit,
    /// What the operator was last told, for diagnosis updates.
    #[serde(default)]
    pub diagnosis: DiagnosisState,
    /// Inputs, change points, trend and vector-change reporting.
    #[serde(default)]
    pub detect: DetectState,
    /// Machine state from the speed signal (`run_state.rs`).
    #[serde(default)]
    pub run: RunTracker,
    /// Its counters (a snapshot keeps them with the Monitor's, in `Counters`).
    #[serde(skip)]
    pub counts: MachineCounters,
}

/// Where the next sample's probe most likely is: acquisition systems send the
/// probes of a machine in a fixed round. A cache only, so equal whatever it holds.
#[derive(Debug, Clone, Default)]
struct ProbeHint(usize);

impl PartialEq for ProbeHint {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// `(last evaluation, grid step, first grid time after it)`, ns: the evaluation
/// schedule's test without a division per sample. A cache only, so equal whatever it
/// holds.
#[derive(Debug, Clone, Default)]
struct EvalGrid(Option<(StampNs, i64, StampNs)>);

impl PartialEq for EvalGrid {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl MachineState {
    /// A machine with no data yet; `unconfigured`: learnt from the data.
    pub fn new(config: MachineConfig, unconfigured: bool) -> Self {
        let probes = config
            .probes
            .iter()
            .map(|p| ProbeState::new(&p.id))
            .collect();
        MachineState {
            config,
            unconfigured,
            probes,
            probe_hint: ProbeHint::default(),
            eval_grid: EvalGrid::default(),
            clock: Clock::default(),
            operating: Operating::default(),
            fit: FitState::default(),
            model: Comparison::default(),
            levels: LevelState::default(),
            quality: RateLimit::default(),
            diagnosis: DiagnosisState::default(),
            detect: DetectState::default(),
            run: RunTracker::default(),
            counts: MachineCounters::default(),
        }
    }

    /// The index of probe `id`, trying the probe after the last one first.
    pub fn probe_index(&mut self, id: &str) -> Option<usize> {
        let n = self.probes.len();
        if n == 0 {
            return None;
        }
        let guess = (self.probe_hint.0 + 1) % n;
        let i = if self.probes[guess].id == id {
            guess
        } else {
            self.probes.iter().position(|p| p.id == id)?
        };
        self.probe_hint.0 = i;
        Some(i)
    }

    /// Whether an evaluation is due at `stamp`: [`super::time::evaluation_due`] of
    /// the last evaluation, with the next grid time kept between samples.
    pub fn evaluation_due(&mut self, stamp: StampNs) -> bool {
        let Some(t) = self.clock.last_eval_ns else {
            return true;
        };
        let step = super::time::to_ns(self.config.fit.refit_interval_s).max(1);
        if stamp < t {
            return true;
        }
        let next = match self.eval_grid.0 {
            Some((last, s, next)) if last == t && s == step => next,
            _ => {
                // The first multiple of the step after t's grid interval (floor
                // division: stamp's interval is later exactly when stamp reaches it).
                let Some(next) = t
                    .div_euclid(step)
                    .checked_add(1)
                    .and_then(|q| q.checked_mul(step))
                else {
                    return super::time::evaluation_due(
                        Some(t),
                        stamp,
                        self.config.fit.refit_interval_s,
                    );
                };
                self.eval_grid.0 = Some((t, step, next));
                next
            }
        };
        stamp >= next
    }

    /// Start a new segment at `stamp` (None speed: stopped, no segment): histories,
    /// screens and the fit of the old one are dropped.
    pub fn reset_segment(&mut self, stamp: StampNs, speed: Option<f64>) {
        for p in self.probes.iter_mut() {
            p.history.clear();
            p.screen.clear();
        }
        self.fit.warm_s = None;
        self.fit.segment_fits = 0;
        self.fit.finding = None;
        self.fit.active_until_ns = None;
        self.detect.reset_segment();
        self.operating.segment = speed.map(|s| Segment {
            start_ns: stamp,
            ref_speed_rpm: s,
            speed_sum: 0.0,
            speed_n: 0,
            oil_ref_c: self.operating.oil_c,
            oil_ref_ns: None,
            class_learnt: false,
        });
    }

    /// Mean speed of the current segment, rpm (None while stopped).
    pub fn speed_rpm(&self) -> Option<f64> {
        self.operating.segment.as_ref().map(Segment::mean_speed)
    }
}
