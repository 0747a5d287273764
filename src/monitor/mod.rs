//! The Monitor: 1X samples and oil state in, events out. Pure, synchronous and
//! deterministic (time comes from the samples), so the daemon, `replay` and the tests
//! share one code path.
//!
//! Per machine it tracks the operating state (steady-speed segments, oil steps), keeps
//! a bounded multi-resolution history per probe ([`history`]), refits the shared
//! spiral on a trace-time schedule ([`fit`]), asks the rotor model for the thermal
//! eigenvalue of each hot-spot candidate when the operating point moves
//! ([`predict`]), and runs the level logic of INTERFACES.md ([`levels`]).
//! Outputs are built from `Vec`s and `BTreeMap`s only, so the same input gives
//! byte-identical events.
//!
//! # What the shell can rely on
//!
//! - Samples are validated here too: non-finite values (`non_finite`), amplitudes,
//!   speeds or oil temperatures out of range (`out_of_range`), unknown machines
//!   (`unknown_machine`, unless `accept_unconfigured`) and probes (`unknown_probe`),
//!   learnt machines/probes beyond their bound (`too_many_machines`,
//!   `too_many_probes`), repeated stamps (`duplicate`) and samples older than the
//!   probe's open history bin (`out_of_order`; 30 in a row are taken as a backward
//!   clock jump and restart the time line). Each is counted under that key in
//!   [`Counters`] and reported by a `data_quality` event at most once per
//!   `data_quality_interval_s` and machine. Shell rejections go through
//!   [`Monitor::reject`], keyed by the text of the reason before its first ':'.
//! - `extra["reason"]` of an event says why it was emitted: `level` (level change),
//!   `realarm`, `acknowledged`, `advisory` (the model's stability verdict changed),
//!   or a data-quality reason (`stale_probe`, `probe_resumed`, `clock_jump`,
//!   `model_error`, or a rejection key). Spiral events also carry `condition` (the
//!   level the evaluation called for), `acknowledged`, `segment_start_ns`,
//!   `significant`, `growth_z`, and with a model `best_candidate`,
//!   `candidate_distance`, `identified` and `stability_margin`.
//! - A fit runs every `fit.refit_interval_s` of trace time once a steady segment has
//!   `fit.min_fit_s` of data; a new segment starts on a speed change beyond
//!   `operating.speed_tolerance_rpm`, a stop (below `min_speed_rpm`), an oil step
//!   beyond `operating.oil_step_c`, or a silence longer than the fit window.

pub mod config;
pub mod event;
pub mod fit;
pub mod history;
pub mod levels;
pub mod predict;

use std::collections::{BTreeMap, HashMap};

use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

use crate::sample::{OilState, Phasor, Sample, StampNs, Vector1X, rad_s_to_rpm};
use config::{MachineConfig, MonitorConfig};
use event::{Direction, Event, EventKind, Level, Measured, Predicted};
use fit::{FitOptions, Obs, SpiralFit};
use history::{Bin, History, Screen};
use levels::{LevelInputs, LevelState};
use predict::{CandidatePrediction, Identified, Predictor};

pub use config::ConfigError;

const NS: f64 = 1e-9;
const SNAPSHOT_VERSION: u32 = 1;
/// This many consecutive late samples of one probe are taken as a backward clock jump.
const CLOCK_JUMP_RUN: u32 = 30;
/// Bound on the data-quality rate-limit table for unknown machines.
const MAX_UNKNOWN_KEYS: usize = 256;

fn secs(ns: i64) -> f64 {
    ns as f64 * NS
}

fn to_ns(s: f64) -> i64 {
    (s * 1e9).round() as i64
}

/// The fitted spiral of one probe (for polar overlays):
/// `X(t) = x0 + b exp(s (t - t0))`, t in seconds, phasors in the lead convention
/// (`[re, im]`, um pp).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeFit {
    /// Probe id.
    pub probe: String,
    /// Fixed point X0 of the spiral, um pp (None for a pure drift).
    pub x0_um_pp: Option<[f64; 2]>,
    /// Spiral radius vector B at t0, um pp (None for a pure drift).
    pub b_um_pp: Option<[f64; 2]>,
    /// Fitted vector at t0, um pp.
    pub x_now_um_pp: [f64; 2],
    /// Fitted velocity at t0, um pp / s (`X(t) = x_now + v (exp(s (t-t0)) - 1)/s`).
    pub velocity_um_pp_per_s: [f64; 2],
    /// Shared exponent s = alpha + i (nu - Omega), 1/s.
    pub s_per_s: [f64; 2],
    /// Reference time of the fit (newest data), ns since the Unix epoch.
    pub t0_ns: StampNs,
    /// Oldest data in the fit, ns since the Unix epoch.
    pub start_ns: StampNs,
}

/// One probe's history as the fit sees it ([`Monitor::trends`]).
#[derive(Debug, Clone, PartialEq)]
pub struct LiveTrend {
    /// Probe id.
    pub probe: String,
    /// Mean shaft speed of the current segment, rpm.
    pub speed_rpm: f64,
    /// History bins, oldest first (recent ones fine, older ones coarser).
    pub bins: Vec<TrendBin>,
}

/// One history bin of a [`LiveTrend`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrendBin {
    /// Mean sample time, ns since the epoch.
    pub stamp_ns: StampNs,
    /// Mean 1X phasor, um pp (Bently convention of [`crate::sample::Phasor`]).
    pub x_um_pp: Complex64,
    /// Samples averaged in the bin.
    pub samples: u32,
}

/// The assessment of one refit (kept for status and the level logic).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finding {
    /// Evaluation time, ns.
    pub stamp_ns: StampNs,
    /// Start of the segment the fit rests on, ns.
    pub segment_start_ns: StampNs,
    /// The measured spiral.
    pub measured: Measured,
    /// s = alpha + i (nu - Omega), 1/s.
    pub s_per_s: [f64; 2],
    /// Standard deviation of alpha and of the spiral rate, 1/s.
    pub sigma_s_per_s: f64,
    /// alpha / sigma.
    pub growth_z: f64,
    /// Spiral-versus-constant improvement (chi-square units) and its threshold.
    pub significance: f64,
    /// Threshold for `significance`.
    pub significance_threshold: f64,
    /// Whether rotation (period, direction) is established (enough arc, rate clear
    /// of zero).
    pub rotation: bool,
    /// Projected time to the danger amplitude, s.
    pub time_to_danger_s: Option<f64>,
    /// Probes in the fit.
    pub probes: Vec<String>,
    /// Per-probe spirals.
    pub fits: Vec<ProbeFit>,
}

impl Finding {
    /// A spiral (or drift) is really there, beyond noise.
    pub fn significant(&self) -> bool {
        self.significance > self.significance_threshold
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ProbeState {
    id: String,
    history: History,
    screen: Screen,
    last_stamp: Option<StampNs>,
    dt_ewma_s: f64,
    stale: bool,
    /// Consecutive late (out-of-order) samples; a long run is a clock jump.
    ooo_run: u32,
}

impl ProbeState {
    /// Bytes of state: the struct itself and everything it owns on the heap.
    fn state_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.id.capacity()
            + self.history.heap_bytes()
            + self.screen.heap_bytes()
    }

    fn new(id: &str) -> Self {
        ProbeState {
            id: id.to_string(),
            history: History::default(),
            screen: Screen::default(),
            last_stamp: None,
            dt_ewma_s: 0.0,
            stale: false,
            ooo_run: 0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Segment {
    start_ns: StampNs,
    ref_speed_rpm: f64,
    speed_sum: f64,
    speed_n: u64,
    oil_ref_c: Option<f64>,
}

impl Segment {
    fn mean_speed(&self) -> f64 {
        if self.speed_n > 0 {
            self.speed_sum / self.speed_n as f64
        } else {
            self.ref_speed_rpm
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct MachineState {
    config: MachineConfig,
    unconfigured: bool,
    probes: Vec<ProbeState>,
    segment: Option<Segment>,
    first_ns: Option<StampNs>,
    clock_ns: Option<StampNs>,
    last_eval_ns: Option<StampNs>,
    oil_c: Option<f64>,
    finding: Option<Finding>,
    last_finding: Option<Finding>,
    warm_s: Option<[f64; 2]>,
    segment_fits: u64,
    predictions: Vec<CandidatePrediction>,
    predicted_at: Option<(f64, Option<f64>)>,
    model_unstable: bool,
    best_candidate: Option<String>,
    candidate_distance: Vec<(String, f64)>,
    identified: Option<Identified>,
    identified_s: Option<[f64; 2]>,
    levels: LevelState,
    dq_last: BTreeMap<String, StampNs>,
    /// Index of the probe of the last sample (a lookup hint, not state).
    #[serde(skip)]
    probe_hint: ProbeHint,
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

impl MachineState {
    /// The index of probe `id`, trying the probe after the last one first.
    fn probe_index(&mut self, id: &str) -> Option<usize> {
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
}

/// Per-machine counters.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MachineCounters {
    /// Samples accepted (vectors and oil).
    pub accepted: u64,
    /// Samples rejected.
    pub rejected: u64,
    /// Rejections by reason key.
    pub rejected_by_reason: BTreeMap<String, u64>,
    /// Accepted vectors screened out of the fit as single-sample outliers.
    pub outliers: u64,
    /// Steady-state segments started.
    pub segments: u64,
    /// Refits performed.
    pub fits: u64,
    /// Events emitted.
    pub events: u64,
}

/// Counters of the whole Monitor: accepted, rejected by reason, per machine.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    /// Samples accepted.
    pub accepted: u64,
    /// Samples rejected (by the shell through `reject`, or by the Monitor).
    pub rejected: u64,
    /// Rejections by reason key (`non_finite`, `duplicate`, `unknown_machine`, ...;
    /// for shell rejections, the text before the first ':' of the reason).
    pub rejected_by_reason: BTreeMap<String, u64>,
    /// Per-machine counters (known machines only).
    pub machines: BTreeMap<String, MachineCounters>,
}

/// Status of one probe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeStatus {
    /// Probe id.
    pub probe: String,
    /// Stamp of its newest sample, ns.
    pub last_stamp_ns: Option<StampNs>,
    /// No samples for longer than `operating.stale_after_s`.
    pub stale: bool,
    /// Samples held in its history (current segment, within the window).
    pub samples: u64,
    /// Bytes of state it holds.
    pub state_bytes: usize,
}

/// Current status of one machine (the status queryable's JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MachineStatus {
    /// Machine id.
    pub machine: String,
    /// Current level.
    pub level: Level,
    /// The level the latest evaluation called for, before delays and latching.
    pub condition: Level,
    /// An alarm is latched and has been acknowledged.
    pub acknowledged: bool,
    /// Newest sample time, ns.
    pub stamp_ns: Option<StampNs>,
    /// Monitored from the data alone (no model).
    pub model_free: bool,
    /// Learnt from the data (not configured).
    pub unconfigured: bool,
    /// Mean speed of the current segment, rpm.
    pub speed_rpm: Option<f64>,
    /// Oil inlet temperature of the oil bearing, degC.
    pub oil_inlet_temperature_c: Option<f64>,
    /// Start of the current steady-state segment, ns.
    pub segment_start_ns: Option<StampNs>,
    /// The latest finding (possibly from the previous segment; see `finding_current`).
    pub measured: Option<Measured>,
    /// Whether `measured` rests on the current segment.
    pub finding_current: bool,
    /// Projected time to danger, s.
    pub time_to_danger_s: Option<f64>,
    /// Model predictions at the current operating point.
    pub predicted: Vec<Predicted>,
    /// The model predicts an increasing spiral here.
    pub model_advisory: bool,
    /// Hot-spot candidate nearest the measured spiral.
    pub best_candidate: Option<String>,
    /// p, q identified for the best candidate.
    pub identified: Option<Identified>,
    /// Alert and danger amplitudes in force, um pp.
    pub alert_um_pp: f64,
    /// Danger amplitude, um pp.
    pub danger_um_pp: f64,
    /// Probes.
    pub probes: Vec<ProbeStatus>,
}

/// The whole Monitor state, for persistence (serde). Restore with
/// [`Monitor::restore`], giving the configuration and the predictors again.
///
/// Floats inside are stored as `{"$f64": "<16 hex digits of the IEEE bits>"}` so that
/// a round trip through any JSON text is bit-exact (serde_json's default float parser
/// may be 1 ulp off), which is what makes a restored Monitor emit byte-identical
/// events.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MonitorSnapshot {
    /// Snapshot format version.
    pub version: u32,
    /// The state, floats encoded exactly.
    pub state: Value,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SnapshotState {
    machines: Vec<MachineState>,
    counters: Counters,
    unknown_dq: BTreeMap<String, StampNs>,
}

const FLOAT_KEY: &str = "$f64";

fn encode_floats(v: Value) -> Value {
    match v {
        Value::Number(n) if !(n.is_i64() || n.is_u64()) => {
            let bits = n.as_f64().unwrap_or(0.0).to_bits();
            let mut m = serde_json::Map::new();
            m.insert(FLOAT_KEY.into(), Value::String(format!("{bits:016x}")));
            Value::Object(m)
        }
        Value::Array(a) => Value::Array(a.into_iter().map(encode_floats).collect()),
        Value::Object(o) => {
            Value::Object(o.into_iter().map(|(k, v)| (k, encode_floats(v))).collect())
        }
        other => other,
    }
}

fn decode_floats(v: Value) -> Result<Value, String> {
    match v {
        Value::Object(o) => {
            if o.len() == 1
                && let Some(Value::String(hex)) = o.get(FLOAT_KEY)
            {
                let bits = u64::from_str_radix(hex, 16).map_err(|_| {
                    format!("The monitor snapshot holds a bad float encoding {hex:?}.")
                })?;
                let f = f64::from_bits(bits);
                return serde_json::Number::from_f64(f)
                    .map(Value::Number)
                    .ok_or_else(|| "The monitor snapshot holds a non-finite float.".to_string());
            }
            let mut out = serde_json::Map::new();
            for (k, v) in o {
                out.insert(k, decode_floats(v)?);
            }
            Ok(Value::Object(out))
        }
        Value::Array(a) => a
            .into_iter()
            .map(decode_floats)
            .collect::<Result<Vec<_>, _>>()
            .map(Value::Array),
        other => Ok(other),
    }
}

/// The Monitor (see the module docs).
pub struct Monitor {
    config: MonitorConfig,
    predictors: HashMap<String, Box<dyn Predictor>>,
    machines: BTreeMap<String, MachineState>,
    counters: Counters,
    unknown_dq: BTreeMap<String, StampNs>,
    scratch: Vec<Bin>,
    /// Probes learnt from the data so far (not state: a change tells the shell).
    learnt_probes: u64,
}

fn new_machine(config: MachineConfig, unconfigured: bool) -> MachineState {
    let probes = config
        .probes
        .iter()
        .map(|p| ProbeState::new(&p.id))
        .collect();
    MachineState {
        config,
        unconfigured,
        probes,
        segment: None,
        first_ns: None,
        clock_ns: None,
        last_eval_ns: None,
        oil_c: None,
        finding: None,
        last_finding: None,
        warm_s: None,
        segment_fits: 0,
        predictions: Vec::new(),
        predicted_at: None,
        model_unstable: false,
        best_candidate: None,
        candidate_distance: Vec::new(),
        identified: None,
        identified_s: None,
        levels: LevelState::default(),
        dq_last: BTreeMap::new(),
        probe_hint: ProbeHint::default(),
    }
}

fn reason_key(reason: &str) -> String {
    let head = reason.split(':').next().unwrap_or("").trim();
    let key: String = head
        .chars()
        .take(48)
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if key.is_empty() {
        "rejected".into()
    } else {
        key
    }
}

fn fmt_dur(s: f64) -> String {
    if s < 120.0 {
        format!("{s:.0} s")
    } else if s < 7200.0 {
        format!("{:.0} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

impl Monitor {
    /// A Monitor for the configured machines; `predictors` maps machine id to its
    /// rotor model (machines without one are monitored model-free).
    pub fn new(config: MonitorConfig, predictors: HashMap<String, Box<dyn Predictor>>) -> Self {
        let mut machines = BTreeMap::new();
        let mut counters = Counters::default();
        for m in &config.machines {
            machines.insert(m.machine.clone(), new_machine(m.clone(), false));
            counters
                .machines
                .insert(m.machine.clone(), MachineCounters::default());
        }
        Monitor {
            config,
            predictors,
            machines,
            counters,
            unknown_dq: BTreeMap::new(),
            scratch: Vec::new(),
            learnt_probes: 0,
        }
    }

    /// One sample in; events (level changes, advisories, data-quality) appended to `out`.
    pub fn ingest(&mut self, sample: &Sample, out: &mut Vec<Event>) {
        match sample {
            Sample::Vector(v) => self.ingest_vector(v, out),
            Sample::Oil(o) => self.ingest_oil(o, out),
        }
    }

    fn count_reject(&mut self, machine: Option<&str>, key: &str) {
        self.counters.rejected += 1;
        *self
            .counters
            .rejected_by_reason
            .entry(key.to_string())
            .or_default() += 1;
        if let Some(m) = machine
            && let Some(c) = self.counters.machines.get_mut(m)
        {
            c.rejected += 1;
            *c.rejected_by_reason.entry(key.to_string()).or_default() += 1;
        }
    }

    fn count_accept(&mut self, machine: &str) {
        self.counters.accepted += 1;
        if let Some(c) = self.counters.machines.get_mut(machine) {
            c.accepted += 1;
        }
    }

    /// Reject an input: count it and emit a rate-limited data_quality event.
    #[allow(clippy::too_many_arguments)]
    fn reject_inner(
        &mut self,
        stamp_ns: StampNs,
        machine: Option<&str>,
        probe: Option<&str>,
        key: &str,
        message: String,
        out: &mut Vec<Event>,
    ) {
        let known = machine.filter(|m| self.machines.contains_key(*m));
        self.count_reject(known, key);
        let probes: Vec<String> = probe.map(|p| vec![p.to_string()]).unwrap_or_default();
        let mut extra = serde_json::Map::new();
        extra.insert("reason".into(), Value::String(key.to_string()));
        match known {
            Some(m) => {
                let interval = self.config.data_quality_interval_s;
                let ms = self.machines.get_mut(m).expect("known machine");
                if let Some(ev) = dq_event(ms, stamp_ns, key, probes, message, extra, interval) {
                    self.emit(ev, out);
                }
            }
            None => {
                let name = machine.unwrap_or("unknown").to_string();
                let k = format!("{name}/{key}");
                let interval = to_ns(self.config.data_quality_interval_s);
                let due = match self.unknown_dq.get(&k) {
                    Some(&last) => stamp_ns.saturating_sub(last) >= interval || stamp_ns < last,
                    None => self.unknown_dq.len() < MAX_UNKNOWN_KEYS,
                };
                if due {
                    self.unknown_dq.insert(k, stamp_ns);
                    out.push(Event {
                        stamp_ns,
                        machine: name,
                        level: Level::Normal,
                        previous_level: Level::Normal,
                        kind: EventKind::DataQuality,
                        probes,
                        measured: None,
                        predicted: Vec::new(),
                        time_to_danger_s: None,
                        message,
                        extra,
                    });
                }
            }
        }
    }

    fn emit(&mut self, ev: Event, out: &mut Vec<Event>) {
        if let Some(c) = self.counters.machines.get_mut(&ev.machine) {
            c.events += 1;
        }
        out.push(ev);
    }

    /// Input the shell could not decode (bad JSON/CDR, NaN...): counted, and a
    /// data_quality event when an operator needs to know. machine may be unknown.
    /// The counter key is the text of `reason` before its first ':'.
    pub fn reject(
        &mut self,
        stamp_ns: StampNs,
        machine: Option<&str>,
        probe: Option<&str>,
        reason: &str,
        out: &mut Vec<Event>,
    ) {
        let key = reason_key(reason);
        let who = match (machine, probe) {
            (Some(m), Some(p)) => format!("{m}/{p}"),
            (Some(m), None) => m.to_string(),
            _ => "an unknown source".into(),
        };
        let msg = format!(
            "Input from {who} was rejected: {}.",
            reason.trim_end_matches('.')
        );
        self.reject_inner(stamp_ns, machine, probe, &key, msg, out);
    }

    /// Find or create (model-free) the machine of a sample; None if rejected.
    fn machine_for(
        &mut self,
        stamp_ns: StampNs,
        machine: &str,
        speed_rpm: f64,
        out: &mut Vec<Event>,
    ) -> bool {
        if self.machines.contains_key(machine) {
            return true;
        }
        if !self.config.accept_unconfigured {
            self.reject_inner(
                stamp_ns,
                Some(machine),
                None,
                "unknown_machine",
                format!("Samples for machine {machine:?} were rejected: it is not configured."),
                out,
            );
            return false;
        }
        let learnt = self.machines.values().filter(|m| m.unconfigured).count();
        let valid_id = !machine.is_empty() && machine.len() <= 64 && !machine.contains('/');
        if learnt >= self.config.max_unconfigured_machines || !valid_id {
            self.reject_inner(
                stamp_ns,
                Some(machine),
                None,
                "too_many_machines",
                format!(
                    "Samples for unconfigured machine {machine:?} were rejected: the id is invalid or {} unconfigured machines are already monitored.",
                    self.config.max_unconfigured_machines
                ),
                out,
            );
            return false;
        }
        let cfg = MachineConfig::model_free(machine, speed_rpm);
        self.machines
            .insert(machine.to_string(), new_machine(cfg, true));
        self.counters
            .machines
            .insert(machine.to_string(), MachineCounters::default());
        true
    }

    fn ingest_vector(&mut self, v: &Vector1X, out: &mut Vec<Event>) {
        let stamp = v.stamp_ns;
        if !(v.speed_rpm.is_finite()
            && v.amplitude_um_pp.is_finite()
            && v.phase_lag_deg.is_finite())
        {
            let known = self.machines.contains_key(&v.machine);
            let m = known.then_some(v.machine.as_str());
            self.reject_inner(
                stamp,
                m.or(Some(&v.machine)),
                Some(&v.probe),
                "non_finite",
                format!(
                    "A 1X sample of {}/{} was rejected: speed_rpm, amplitude_um_pp and phase_lag_deg must be finite (got {}, {}, {}).",
                    v.machine, v.probe, v.speed_rpm, v.amplitude_um_pp, v.phase_lag_deg
                ),
                out,
            );
            return;
        }
        if !self.machine_for(stamp, &v.machine, v.speed_rpm, out) {
            return;
        }
        let max_probes = self.config.max_unconfigured_probes;
        let (range_msg, probe_msg, probe_at) = {
            let m = self.machines.get_mut(&v.machine).expect("machine exists");
            let probe_at = m.probe_index(&v.probe);
            let c = &m.config;
            let range = if v.amplitude_um_pp < 0.0
                || v.amplitude_um_pp > c.operating.max_amplitude_um_pp
            {
                Some(format!(
                    "A 1X sample of {}/{} was rejected: amplitude_um_pp {} is outside [0, {}] um pp.",
                    v.machine, v.probe, v.amplitude_um_pp, c.operating.max_amplitude_um_pp
                ))
            } else if v.speed_rpm < 0.0 || v.speed_rpm > 2.0 * c.speed_class_rpm.max(1000.0) {
                Some(format!(
                    "A 1X sample of {}/{} was rejected: speed_rpm {} is outside [0, {}] rpm.",
                    v.machine,
                    v.probe,
                    v.speed_rpm,
                    2.0 * c.speed_class_rpm.max(1000.0)
                ))
            } else {
                None
            };
            let probe = if probe_at.is_some() {
                None
            } else if !m.unconfigured {
                Some((
                    "unknown_probe",
                    format!(
                        "A 1X sample of {}/{} was rejected: probe {:?} is not configured for machine {}.",
                        v.machine, v.probe, v.probe, v.machine
                    ),
                ))
            } else if m.probes.len() >= max_probes
                || v.probe.is_empty()
                || v.probe.len() > 64
                || v.probe.contains('/')
            {
                Some((
                    "too_many_probes",
                    format!(
                        "A 1X sample of {}/{} was rejected: the probe id is invalid or the machine already has {} probes.",
                        v.machine, v.probe, max_probes
                    ),
                ))
            } else {
                None
            };
            (range, probe, probe_at)
        };
        if let Some(msg) = range_msg {
            self.reject_inner(
                stamp,
                Some(&v.machine),
                Some(&v.probe),
                "out_of_range",
                msg,
                out,
            );
            return;
        }
        if let Some((key, msg)) = probe_msg {
            self.reject_inner(stamp, Some(&v.machine), Some(&v.probe), key, msg, out);
            return;
        }
        let m = self.machines.get_mut(&v.machine).expect("machine exists");
        let pi = match probe_at {
            Some(i) => i,
            None => {
                m.probes.push(ProbeState::new(&v.probe));
                self.learnt_probes += 1;
                m.probes.len() - 1
            }
        };
        // Stamp order per probe.
        let mut pending: Vec<Event> = Vec::new();
        if let Some(last) = m.probes[pi].last_stamp {
            if stamp == last {
                let msg = format!(
                    "A 1X sample of {}/{} was rejected: its stamp {} repeats the previous one (duplicate).",
                    v.machine, v.probe, stamp
                );
                self.reject_inner(
                    stamp,
                    Some(&v.machine),
                    Some(&v.probe),
                    "duplicate",
                    msg,
                    out,
                );
                return;
            }
            if stamp < last {
                let late = match &m.segment {
                    Some(seg) => !m.probes[pi]
                        .history
                        .accepts(secs(stamp.saturating_sub(seg.start_ns))),
                    None => true,
                };
                let late = late || m.segment.as_ref().is_some_and(|s| stamp < s.start_ns);
                if late && m.probes[pi].ooo_run + 1 >= CLOCK_JUMP_RUN {
                    // The source's clock went back for good: restart on its new time
                    // line instead of rejecting it forever.
                    let msg = format!(
                        "The clock of {}/{} jumped back by {}: {} samples in a row were older than the newest one, so the machine's history restarts on the new time line.",
                        v.machine,
                        v.probe,
                        fmt_dur(secs(last.saturating_sub(stamp))),
                        CLOCK_JUMP_RUN
                    );
                    reset_segment(m, stamp, None);
                    for p in m.probes.iter_mut() {
                        p.last_stamp = None;
                        p.ooo_run = 0;
                    }
                    m.clock_ns = None;
                    m.last_eval_ns = None;
                    if let Some(ev) = dq_event(
                        m,
                        stamp,
                        "clock_jump",
                        vec![v.probe.clone()],
                        msg,
                        extra_reason("clock_jump"),
                        0.0,
                    ) {
                        pending.push(ev);
                    }
                } else if late {
                    m.probes[pi].ooo_run += 1;
                    let msg = format!(
                        "A 1X sample of {}/{} was rejected: its stamp {} is {:.3} s older than the probe's newest sample (out of order).",
                        v.machine,
                        v.probe,
                        stamp,
                        secs(last.saturating_sub(stamp))
                    );
                    self.reject_inner(
                        stamp,
                        Some(&v.machine),
                        Some(&v.probe),
                        "out_of_order",
                        msg,
                        out,
                    );
                    return;
                }
            }
        }
        self.count_accept(&v.machine);
        let m = self.machines.get_mut(&v.machine).expect("machine exists");
        m.first_ns.get_or_insert(stamp);
        let prev_clock = m.clock_ns;
        m.clock_ns = Some(prev_clock.map_or(stamp, |c| c.max(stamp)));

        m.probes[pi].ooo_run = 0;
        // Resumed probe.
        if m.probes[pi].stale {
            m.probes[pi].stale = false;
            let msg = format!("Probe {}/{} delivers samples again.", v.machine, v.probe);
            let key = format!("resumed:{}", v.probe);
            if let Some(ev) = dq_event(
                m,
                stamp,
                &key,
                vec![v.probe.clone()],
                msg,
                extra_reason("probe_resumed"),
                0.0,
            ) {
                pending.push(ev);
            }
        }

        // Operating state: segments on speed, a long silence or a stop.
        let min_speed = m.config.min_speed();
        let tol = m.config.operating.speed_tolerance_rpm;
        let window_ns = to_ns(m.config.fit.window_s);
        let gap_reset = prev_clock.is_some_and(|c| stamp.saturating_sub(c) > window_ns);
        let running = v.speed_rpm >= min_speed;
        let new_seg = match &m.segment {
            None => running,
            Some(seg) => !running || (v.speed_rpm - seg.ref_speed_rpm).abs() > tol || gap_reset,
        };
        if new_seg {
            reset_segment(m, stamp, running.then_some(v.speed_rpm));
            if running && let Some(c) = self.counters.machines.get_mut(&v.machine) {
                c.segments += 1;
            }
        }
        let m = self.machines.get_mut(&v.machine).expect("machine exists");
        let mut screened = false;
        if let Some(seg) = m.segment.as_mut() {
            seg.speed_sum += v.speed_rpm;
            seg.speed_n += 1;
            let t = secs(stamp.saturating_sub(seg.start_ns));
            let res = m.config.fit.resolution_s;
            let per_level = m.config.fit.bins_per_level;
            let k = m.config.fit.outlier_sigma;
            let y = Phasor::from_lag(v.amplitude_um_pp, v.phase_lag_deg).0;
            let p = &mut m.probes[pi];
            if let Some(last) = p.last_stamp {
                let dt = secs(stamp.saturating_sub(last)).max(0.0);
                if p.dt_ewma_s > 0.0 && dt > 10.0 * p.dt_ewma_s {
                    p.screen.clear();
                }
                p.dt_ewma_s = if p.dt_ewma_s == 0.0 {
                    dt
                } else {
                    p.dt_ewma_s + 0.1 * (dt.min(10.0 * p.dt_ewma_s) - p.dt_ewma_s)
                };
            }
            if p.screen.is_outlier(y, k) {
                screened = true;
            } else {
                p.history.push(t, y, res, per_level);
            }
        }
        let p = &mut m.probes[pi];
        p.last_stamp = Some(p.last_stamp.map_or(stamp, |l| l.max(stamp)));
        if screened && let Some(c) = self.counters.machines.get_mut(&v.machine) {
            c.outliers += 1;
        }
        for ev in pending {
            self.emit(ev, out);
        }
        let m = &self.machines[&v.machine];
        let due = match m.last_eval_ns {
            None => true,
            Some(t) => stamp.saturating_sub(t) >= to_ns(m.config.fit.refit_interval_s) || stamp < t,
        };
        if due {
            self.evaluate(&v.machine.clone(), stamp, out);
        }
    }

    fn ingest_oil(&mut self, o: &OilState, out: &mut Vec<Event>) {
        let stamp = o.stamp_ns;
        let bad_flow = !o.flow_l_min.is_nan() && (o.flow_l_min.is_infinite() || o.flow_l_min < 0.0);
        if !o.inlet_temperature_c.is_finite()
            || !(-40.0..=200.0).contains(&o.inlet_temperature_c)
            || bad_flow
        {
            let key = if o.inlet_temperature_c.is_finite() && !o.flow_l_min.is_infinite() {
                "out_of_range"
            } else {
                "non_finite"
            };
            self.reject_inner(
                stamp,
                Some(&o.machine),
                None,
                key,
                format!(
                    "An oil-state sample of {}/{} was rejected: inlet_temperature_c must be finite in [-40, 200] degC and flow_l_min NaN or >= 0 (got {}, {}).",
                    o.machine, o.bearing, o.inlet_temperature_c, o.flow_l_min
                ),
                out,
            );
            return;
        }
        if !self.machine_for(stamp, &o.machine, 3000.0, out) {
            return;
        }
        self.count_accept(&o.machine);
        let m = self.machines.get_mut(&o.machine).expect("machine exists");
        if m.config.oil_bearing.is_none() && m.unconfigured {
            m.config.oil_bearing = Some(o.bearing.clone());
        }
        if m.config.oil_bearing.as_deref() != Some(o.bearing.as_str()) {
            return;
        }
        m.oil_c = Some(o.inlet_temperature_c);
        let step = m.config.operating.oil_step_c;
        let mut reset = None;
        if let Some(seg) = m.segment.as_mut() {
            match seg.oil_ref_c {
                None => seg.oil_ref_c = Some(o.inlet_temperature_c),
                Some(r) if (o.inlet_temperature_c - r).abs() > step => {
                    reset = Some(seg.mean_speed());
                }
                _ => {}
            }
        }
        if let Some(speed) = reset {
            reset_segment(m, stamp, Some(speed));
            if let Some(seg) = m.segment.as_mut() {
                seg.oil_ref_c = Some(o.inlet_temperature_c);
            }
            if let Some(c) = self.counters.machines.get_mut(&o.machine) {
                c.segments += 1;
            }
        }
    }

    /// Advance time without samples (stale-probe detection); called by the daemon's timer.
    pub fn tick(&mut self, now_ns: StampNs, out: &mut Vec<Event>) {
        let ids: Vec<String> = self.machines.keys().cloned().collect();
        for id in ids {
            let m = self.machines.get_mut(&id).expect("machine exists");
            let evs = stale_check(m, now_ns);
            for ev in evs {
                self.emit(ev, out);
            }
        }
    }

    /// Operator acknowledges the machine's alarm (latched until then).
    pub fn acknowledge(&mut self, machine: &str, stamp_ns: StampNs, out: &mut Vec<Event>) {
        let Some(m) = self.machines.get_mut(machine) else {
            return;
        };
        let amp = m
            .finding
            .as_ref()
            .map_or(0.0, |f| f.measured.amplitude_um_pp);
        let ttd = m.finding.as_ref().and_then(|f| f.time_to_danger_s);
        m.levels.note_ack_state(amp, ttd);
        if let Some(prev) = m.levels.acknowledge(stamp_ns) {
            let ev = level_event(m, stamp_ns, prev, "acknowledged");
            self.emit(ev, out);
        }
    }

    /// Current status of one machine.
    pub fn status(&self, machine: &str) -> Option<MachineStatus> {
        let m = self.machines.get(machine)?;
        let finding = m.finding.as_ref().or(m.last_finding.as_ref());
        Some(MachineStatus {
            machine: m.config.machine.clone(),
            level: m.levels.level,
            condition: m.levels.raw,
            acknowledged: m.levels.acknowledged,
            stamp_ns: m.clock_ns,
            model_free: !self.predictors.contains_key(machine),
            unconfigured: m.unconfigured,
            speed_rpm: m.segment.as_ref().map(|s| s.mean_speed()),
            oil_inlet_temperature_c: m.oil_c,
            segment_start_ns: m.segment.as_ref().map(|s| s.start_ns),
            measured: finding.map(|f| f.measured.clone()),
            finding_current: m.finding.is_some(),
            time_to_danger_s: m.finding.as_ref().and_then(|f| f.time_to_danger_s),
            predicted: predicted_list(m),
            model_advisory: m.model_unstable,
            best_candidate: m.best_candidate.clone(),
            identified: m.identified.clone(),
            alert_um_pp: m.config.alert(),
            danger_um_pp: m.config.danger(),
            probes: m
                .probes
                .iter()
                .map(|p| ProbeStatus {
                    probe: p.id.clone(),
                    last_stamp_ns: p.last_stamp,
                    stale: p.stale,
                    samples: p.history.samples(),
                    state_bytes: p.state_bytes(),
                })
                .collect(),
        })
    }

    /// Status of every machine, in machine-id order.
    pub fn statuses(&self) -> Vec<MachineStatus> {
        self.machines
            .keys()
            .filter_map(|k| self.status(k))
            .collect()
    }

    /// Counters: accepted, rejected by reason, per machine.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Whole state (serde) for persistence; restore needs the predictors again.
    pub fn snapshot(&self) -> MonitorSnapshot {
        let state = SnapshotState {
            machines: self.machines.values().cloned().collect(),
            counters: self.counters.clone(),
            unknown_dq: self.unknown_dq.clone(),
        };
        // Serialising plain data into a Value cannot fail (string keys only).
        let value = serde_json::to_value(&state).unwrap_or(Value::Null);
        MonitorSnapshot {
            version: SNAPSHOT_VERSION,
            state: encode_floats(value),
        }
    }

    /// Rebuild a Monitor from a snapshot. Configured machines take the (possibly
    /// reloaded) configuration; their probes keep their history where the id is still
    /// configured. Unconfigured machines survive if `accept_unconfigured` is on.
    pub fn restore(
        config: MonitorConfig,
        predictors: HashMap<String, Box<dyn Predictor>>,
        snap: MonitorSnapshot,
    ) -> Result<Self, String> {
        if snap.version != SNAPSHOT_VERSION {
            return Err(format!(
                "The monitor snapshot has version {}, this build reads version {}.",
                snap.version, SNAPSHOT_VERSION
            ));
        }
        let state: SnapshotState = serde_json::from_value(decode_floats(snap.state)?)
            .map_err(|e| format!("The monitor snapshot does not match this build's state: {e}."))?;
        let mut mon = Monitor::new(config, predictors);
        for mut ms in state.machines {
            let id = ms.config.machine.clone();
            if let Some(fresh) = mon.machines.get(&id) {
                let cfg = fresh.config.clone();
                let mut probes = Vec::with_capacity(cfg.probes.len());
                for pc in &cfg.probes {
                    match ms.probes.iter().position(|p| p.id == pc.id) {
                        Some(i) => probes.push(ms.probes.swap_remove(i)),
                        None => probes.push(ProbeState::new(&pc.id)),
                    }
                }
                ms.probes = probes;
                ms.config = cfg;
                ms.unconfigured = false;
                mon.machines.insert(id, ms);
            } else if ms.unconfigured && mon.config.accept_unconfigured {
                mon.machines.insert(id, ms);
            }
        }
        let mut counters = state.counters;
        counters
            .machines
            .retain(|k, _| mon.machines.contains_key(k));
        for k in mon.machines.keys() {
            counters.machines.entry(k.clone()).or_default();
        }
        mon.counters = counters;
        mon.unknown_dq = state.unknown_dq;
        Ok(mon)
    }

    /// Latest fitted spiral per probe (for `replay --report` overlays): X0, B, s, t0.
    pub fn fits(&self, machine: &str) -> Vec<ProbeFit> {
        self.machines
            .get(machine)
            .and_then(|m| m.finding.as_ref().or(m.last_finding.as_ref()))
            .map(|f| f.fits.clone())
            .unwrap_or_default()
    }

    /// What the fit sees of each probe of a machine now: the history bins of the
    /// current segment, oldest first. Empty while the machine has no segment (stopped).
    /// For live pictures.
    pub fn trends(&self, machine: &str) -> Vec<LiveTrend> {
        let Some(m) = self.machines.get(machine) else {
            return Vec::new();
        };
        let Some(seg) = m.segment.as_ref() else {
            return Vec::new();
        };
        let mut bins = Vec::new();
        m.probes
            .iter()
            .map(|p| {
                p.history.bins(&mut bins);
                LiveTrend {
                    probe: p.id.clone(),
                    speed_rpm: seg.mean_speed(),
                    bins: bins
                        .iter()
                        .map(|b| TrendBin {
                            stamp_ns: seg.start_ns.saturating_add(to_ns(b.t)),
                            x_um_pp: b.y(),
                            samples: b.n,
                        })
                        .collect(),
                }
            })
            .collect()
    }

    /// Counts the probes learnt from the data (unconfigured machines and probes) since
    /// this Monitor was built: when it changes, [`Monitor::vector_inputs`] has grown.
    pub fn learnt_probes(&self) -> u64 {
        self.learnt_probes
    }

    /// Every (machine, probe) the Monitor takes 1X vectors from, configured or learnt.
    pub fn vector_inputs(&self) -> Vec<(String, String)> {
        self.machines
            .iter()
            .flat_map(|(id, m)| m.probes.iter().map(move |p| (id.clone(), p.id.clone())))
            .collect()
    }

    /// Bytes of state held for one probe (history, screen, id), for the memory
    /// benchmark.
    pub fn probe_state_bytes(&self, machine: &str, probe: &str) -> Option<usize> {
        let m = self.machines.get(machine)?;
        let p = m.probes.iter().find(|p| p.id == probe)?;
        Some(p.state_bytes())
    }

    /// Refit, predict and run the level logic for one machine at `now`.
    fn evaluate(&mut self, id: &str, now: StampNs, out: &mut Vec<Event>) {
        let mut evs: Vec<Event> = Vec::new();
        let mut fitted = false;
        {
            let m = self.machines.get_mut(id).expect("machine exists");
            m.last_eval_ns = Some(now);
            evs.extend(stale_check(m, now));

            // No operating point while stopped: no thermal eigenvalue either.
            if m.segment.is_none() && !m.predictions.is_empty() {
                m.predictions.clear();
                m.predicted_at = None;
            }
            // Model predictions when the operating point moved.
            if let (Some(pred), Some(seg)) = (self.predictors.get_mut(id), m.segment.as_ref()) {
                let speed = seg.mean_speed();
                let oil = m.oil_c;
                let op = &m.config.operating;
                let moved = match m.predicted_at {
                    None => true,
                    Some((s0, o0)) => {
                        (speed - s0).abs() > op.predict_speed_tolerance_rpm
                            || match (oil, o0) {
                                (Some(a), Some(b)) => (a - b).abs() > op.predict_oil_tolerance_c,
                                (None, None) => false,
                                _ => true,
                            }
                    }
                };
                if moved {
                    m.predicted_at = Some((speed, oil));
                    m.identified_s = None;
                    match pred.predict(speed, oil) {
                        Ok(mut list) => {
                            if !m.config.hot_spots.is_empty() {
                                list.retain(|c| m.config.hot_spots.contains(&c.hot_spot));
                            }
                            m.predictions = list;
                        }
                        Err(e) => {
                            m.predictions.clear();
                            let msg = format!(
                                "The rotor model of {id} could not predict the thermal eigenvalue at {speed:.0} rpm: {}.",
                                e.trim_end_matches('.')
                            );
                            let interval = self.config.data_quality_interval_s;
                            if let Some(ev) = dq_event(
                                m,
                                now,
                                "model_error",
                                Vec::new(),
                                msg,
                                extra_reason("model_error"),
                                interval,
                            ) {
                                evs.push(ev);
                            }
                        }
                    }
                }
            }

            // The fit.
            let mut finding = None;
            if let Some(seg) = m.segment.as_ref() {
                let t_now = secs(now.saturating_sub(seg.start_ns));
                let window = m.config.fit.window_s;
                let mut series: Vec<Vec<Obs>> = Vec::with_capacity(m.probes.len());
                let mut ids: Vec<String> = Vec::new();
                let mut t_min = f64::MAX;
                for p in m.probes.iter_mut() {
                    p.history.forget_before(t_now - window);
                    p.history.bins(&mut self.scratch);
                    if self.scratch.len() >= 8 {
                        t_min = t_min.min(self.scratch[0].t);
                        series.push(
                            self.scratch
                                .iter()
                                .map(|b| Obs {
                                    t: b.t,
                                    h: (3.0 * b.tvar as f64).sqrt(),
                                    y: b.y(),
                                    n: b.n as f64,
                                })
                                .collect(),
                        );
                        ids.push(p.id.clone());
                    }
                }
                let span_ok = t_min < f64::MAX && t_now - t_min >= m.config.fit.min_fit_s;
                if span_ok && !series.is_empty() {
                    // Explore other starting points on every 8th refit of a segment (and
                    // whenever there is no previous fit); otherwise refine the last s.
                    m.segment_fits += 1;
                    let opt = FitOptions {
                        max_rate: std::f64::consts::PI / (2.0 * m.config.fit.resolution_s),
                        explore: m.segment_fits % 8 == 1,
                        ..FitOptions::default()
                    };
                    let warm = m.warm_s.map(|w| Complex64::new(w[0], w[1]));
                    let mut f = fit::fit(&series, warm, &opt);
                    if f.is_none() && series.len() > 1 {
                        // Fallback: the probe with the largest spread on its own.
                        let best = (0..series.len())
                            .max_by(|&a, &b| spread(&series[a]).total_cmp(&spread(&series[b])))
                            .unwrap_or(0);
                        let one = vec![series[best].clone()];
                        f = fit::fit(&one, warm, &opt);
                        if f.is_some() {
                            ids = vec![ids[best].clone()];
                        }
                    }
                    fitted = true;
                    if let Some(f) = f {
                        m.warm_s = Some([f.s.re, f.s.im]);
                        finding = Some(assess(m, seg.start_ns, now, &f, &ids));
                    }
                }
            }
            m.finding = finding.clone();
            if let Some(f) = finding {
                m.last_finding = Some(f);
            }

            // Comparison with the model.
            compare(m, self.predictors.get_mut(id));
        }
        if fitted && let Some(c) = self.counters.machines.get_mut(id) {
            c.fits += 1;
        }

        // Levels.
        let m = self.machines.get_mut(id).expect("machine exists");
        let unstable = m.predictions.iter().any(|c| c.alpha_per_s > 0.0);
        let advisory_changed = unstable != m.model_unstable;
        m.model_unstable = unstable;
        let inputs = level_inputs(m);
        let step = m.levels.update(now, &inputs, &m.config.levels);
        if let Some(prev) = step.changed_from {
            let ev = level_event(m, now, prev, if step.realarm { "realarm" } else { "level" });
            evs.push(ev);
        } else if advisory_changed {
            let ev = level_event(m, now, m.levels.level, "advisory");
            evs.push(ev);
        }
        for ev in evs {
            self.emit(ev, out);
        }
    }
}

fn spread(obs: &[Obs]) -> f64 {
    let n: f64 = obs.iter().map(|o| o.n).sum();
    let mean: Complex64 = obs.iter().map(|o| o.y * o.n).sum::<Complex64>() / n;
    obs.iter()
        .map(|o| o.n * (o.y - mean).norm_sqr())
        .sum::<f64>()
        / n
}

fn extra_reason(r: &str) -> serde_json::Map<String, Value> {
    let mut m = serde_json::Map::new();
    m.insert("reason".into(), Value::String(r.into()));
    m
}

fn reset_segment(m: &mut MachineState, stamp: StampNs, speed: Option<f64>) {
    for p in m.probes.iter_mut() {
        p.history.clear();
        p.screen.clear();
    }
    m.warm_s = None;
    m.segment_fits = 0;
    m.finding = None;
    m.segment = speed.map(|s| Segment {
        start_ns: stamp,
        ref_speed_rpm: s,
        speed_sum: 0.0,
        speed_n: 0,
        oil_ref_c: m.oil_c,
    });
}

/// A data-quality event, rate-limited per machine and key (interval in s; 0: always).
fn dq_event(
    m: &mut MachineState,
    stamp: StampNs,
    key: &str,
    probes: Vec<String>,
    message: String,
    extra: serde_json::Map<String, Value>,
    interval_s: f64,
) -> Option<Event> {
    let interval = to_ns(interval_s);
    if let Some(&last) = m.dq_last.get(key)
        && stamp >= last
        && stamp.saturating_sub(last) < interval
    {
        return None;
    }
    m.dq_last.insert(key.to_string(), stamp);
    Some(Event {
        stamp_ns: stamp,
        machine: m.config.machine.clone(),
        level: m.levels.level,
        previous_level: m.levels.level,
        kind: EventKind::DataQuality,
        probes,
        measured: None,
        predicted: Vec::new(),
        time_to_danger_s: None,
        message,
        extra,
    })
}

fn stale_check(m: &mut MachineState, now: StampNs) -> Vec<Event> {
    let mut evs = Vec::new();
    let Some(first) = m.first_ns else {
        return evs;
    };
    let limit = to_ns(m.config.operating.stale_after_s);
    for i in 0..m.probes.len() {
        let p = &m.probes[i];
        let last = p.last_stamp.unwrap_or(first);
        if !p.stale && now.saturating_sub(last) > limit {
            let id = p.id.clone();
            m.probes[i].stale = true;
            let msg = match m.probes[i].last_stamp {
                Some(_) => format!(
                    "Probe {}/{} is stale: no samples for {}.",
                    m.config.machine,
                    id,
                    fmt_dur(secs(now.saturating_sub(last)))
                ),
                None => format!(
                    "Probe {}/{} is stale: it has not delivered any sample.",
                    m.config.machine, id
                ),
            };
            let key = format!("stale:{id}");
            if let Some(ev) = dq_event(
                m,
                now,
                &key,
                vec![id],
                msg,
                extra_reason("stale_probe"),
                0.0,
            ) {
                evs.push(ev);
            }
        }
    }
    evs
}

/// Turn a fit into a finding: measured spiral, intervals, rotation, time to danger.
fn assess(
    m: &MachineState,
    seg_start: StampNs,
    now: StampNs,
    f: &SpiralFit,
    ids: &[String],
) -> Finding {
    let cfg = &m.config;
    let alpha = f.s.re;
    let beta = f.s.im;
    let half = 1.96 * f.sigma_s;
    let arc = beta.abs() * f.span;
    let rotation = arc >= cfg.fit.min_arc_deg.to_radians() && beta.abs() > 1.96 * f.sigma_s;
    let t0_ns = seg_start.saturating_add(to_ns(f.t_ref));
    let start_ns = seg_start.saturating_add(to_ns(f.t_ref - f.span));
    let mut lead_amp = -1.0;
    let mut fits = Vec::new();
    let mut ttd: Option<f64> = None;
    let limit = 10.0 * cfg.levels.horizon_s;
    for (i, id) in ids.iter().enumerate() {
        let sol = f.probes[i];
        let amp = sol.x_now.norm();
        if amp > lead_amp {
            lead_amp = amp;
        }
        let cr = f.centre_and_radius(i);
        fits.push(ProbeFit {
            probe: id.clone(),
            x0_um_pp: cr.map(|(x0, _)| [x0.re, x0.im]),
            b_um_pp: cr.map(|(_, b)| [b.re, b.im]),
            x_now_um_pp: [sol.x_now.re, sol.x_now.im],
            velocity_um_pp_per_s: [sol.v.re, sol.v.im],
            s_per_s: [alpha, beta],
            t0_ns,
            start_ns,
        });
        if alpha > 0.0
            && let Some(t) = f.time_to_amplitude(i, cfg.danger(), limit)
        {
            ttd = Some(ttd.map_or(t, |x: f64| x.min(t)));
        }
    }
    let measured = Measured {
        growth_rate_per_s: alpha,
        growth_rate_ci95: [alpha - half, alpha + half],
        spiral_period_s: rotation.then_some(std::f64::consts::TAU / beta.abs()),
        direction: rotation.then_some(if beta < 0.0 {
            Direction::AgainstRotation
        } else {
            Direction::WithRotation
        }),
        amplitude_um_pp: lead_amp.max(0.0),
        fit_window_s: f.span,
        samples: f.samples.round() as usize,
    };
    Finding {
        stamp_ns: now,
        segment_start_ns: seg_start,
        measured,
        s_per_s: [alpha, beta],
        sigma_s_per_s: f.sigma_s,
        growth_z: if f.sigma_s > 0.0 {
            alpha / f.sigma_s
        } else {
            0.0
        },
        significance: f.significance().min(1e300),
        significance_threshold: f.significance_threshold(),
        rotation,
        time_to_danger_s: ttd,
        probes: ids.to_vec(),
        fits,
    }
}

/// Best candidate and identified p, q. The distance of candidate c is
/// `|s_measured - s_c| / sqrt(sigma_s^2 + (0.1 |s_c|)^2)`: the measured uncertainty
/// and a 10% model uncertainty, combined; the nearest candidate is the best.
fn compare(m: &mut MachineState, pred: Option<&mut Box<dyn Predictor>>) {
    let Some(f) = m.finding.as_ref() else {
        return;
    };
    if m.predictions.is_empty() || !f.significant() {
        return;
    }
    let s = Complex64::new(f.s_per_s[0], f.s_per_s[1]);
    let sig = f.sigma_s_per_s;
    let mut dist: Vec<(String, f64)> = m
        .predictions
        .iter()
        .map(|c| {
            let sc = c.phasor_exponent();
            let d = (s - sc).norm() / (sig * sig + (0.1 * sc.norm()).powi(2)).sqrt();
            (c.hot_spot.clone(), d)
        })
        .collect();
    dist.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    let best = dist[0].0.clone();
    m.candidate_distance = dist;
    let rotation = f.rotation;
    let changed_best = m.best_candidate.as_deref() != Some(best.as_str());
    m.best_candidate = Some(best.clone());
    let Some(pred) = pred else {
        return;
    };
    if !rotation {
        return;
    }
    // Identify again only when s moved by more than 5% (or the operating point or
    // the candidate changed): identification solves the model and is not free.
    let redo = changed_best
        || match m.identified_s {
            None => true,
            Some(prev) => {
                let p = Complex64::new(prev[0], prev[1]);
                (s - p).norm() > 0.05 * p.norm()
            }
        };
    if !redo {
        return;
    }
    let speed = m.segment.as_ref().map_or(0.0, |g| g.mean_speed());
    match pred.identify(&best, speed, m.oil_c, s) {
        Ok(id) => {
            m.identified = Some(id);
            m.identified_s = Some([s.re, s.im]);
        }
        Err(_) => {
            m.identified = None;
            m.identified_s = Some([s.re, s.im]);
        }
    }
}

fn level_inputs(m: &MachineState) -> LevelInputs {
    match &m.finding {
        Some(f) => LevelInputs {
            significant: f.significant(),
            growth_z: f.growth_z,
            amplitude_um_pp: f.measured.amplitude_um_pp,
            time_to_danger_s: f.time_to_danger_s,
            model_unstable: m.model_unstable,
            alert_um_pp: m.config.alert(),
            danger_um_pp: m.config.danger(),
        },
        None => LevelInputs {
            significant: false,
            growth_z: 0.0,
            amplitude_um_pp: 0.0,
            time_to_danger_s: None,
            model_unstable: m.model_unstable,
            alert_um_pp: m.config.alert(),
            danger_um_pp: m.config.danger(),
        },
    }
}

fn predicted_list(m: &MachineState) -> Vec<Predicted> {
    m.predictions
        .iter()
        .map(|c| {
            let rate = c.nu_rad_s - c.speed_rad_s;
            Predicted {
                hot_spot: c.hot_spot.clone(),
                alpha_per_s: c.alpha_per_s,
                spiral_period_s: if rate != 0.0 {
                    std::f64::consts::TAU / rate.abs()
                } else {
                    f64::MAX
                },
                direction: if rate < 0.0 {
                    Direction::AgainstRotation
                } else {
                    Direction::WithRotation
                },
                speed_rpm: rad_s_to_rpm(c.speed_rad_s),
                oil_inlet_temperature_c: c.oil_inlet_c,
            }
        })
        .collect()
}

/// The event for a level change (or re-alarm, acknowledgement, advisory change).
fn level_event(m: &MachineState, now: StampNs, prev: Level, why: &str) -> Event {
    let level = m.levels.level;
    let f = m.finding.as_ref();
    let id = &m.config.machine;
    let model_only = m.model_unstable && !f.is_some_and(|f| f.significant());
    let kind = if why == "advisory" || (model_only && level == Level::Watch) {
        EventKind::ModelAdvisory
    } else {
        EventKind::Spiral
    };
    let describe = |f: &Finding| -> String {
        let me = &f.measured;
        let ci = me.growth_rate_ci95;
        let turn = match (me.spiral_period_s, me.direction) {
            (Some(p), Some(d)) => {
                format!(", period {} {}", fmt_dur(p), d.as_str().replace('_', " "))
            }
            _ => ", no rotation established (drift)".into(),
        };
        format!(
            "growth rate {:.2e} 1/s (95% {:.2e} to {:.2e}){turn}, {:.0} um pp",
            me.growth_rate_per_s, ci[0], ci[1], me.amplitude_um_pp
        )
    };
    let message = match (why, level) {
        ("advisory", _) if m.model_unstable => format!(
            "The rotor model of {id} predicts an increasing spiral at the current operating point ({})",
            m.predictions
                .iter()
                .filter(|c| c.alpha_per_s > 0.0)
                .map(|c| c.hot_spot.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        ("advisory", _) => format!(
            "The rotor model of {id} no longer predicts an increasing spiral at the current operating point"
        ),
        ("acknowledged", _) => format!(
            "The alarm of {id} was acknowledged; level now {}",
            level.as_str()
        ),
        ("realarm", _) => format!(
            "Re-alarm on {id}: the acknowledged spiral has worsened{}",
            f.map(|f| format!(" ({})", describe(f))).unwrap_or_default()
        ),
        (_, Level::Alarm) => format!(
            "Alarm on {id}: increasing spiral{}{}",
            f.map(|f| format!(" ({})", describe(f))).unwrap_or_default(),
            f.and_then(|f| f.time_to_danger_s)
                .map(|t| format!(
                    ", danger amplitude {:.0} um pp projected in {}",
                    m.config.danger(),
                    fmt_dur(t)
                ))
                .unwrap_or_default()
        ),
        (_, Level::Warning) => format!(
            "Warning on {id}: increasing spiral{}",
            f.map(|f| format!(" ({})", describe(f))).unwrap_or_default()
        ),
        (_, Level::Watch) if model_only => format!(
            "Watch on {id}: the rotor model predicts an increasing spiral at the current operating point"
        ),
        (_, Level::Watch) => format!(
            "Watch on {id}: a spiral is seen but not confidently growing{}",
            f.map(|f| format!(" ({})", describe(f))).unwrap_or_default()
        ),
        (_, Level::Normal) => format!("{id} is back to normal"),
    } + ".";
    let mut extra = serde_json::Map::new();
    extra.insert("reason".into(), Value::String(why.to_string()));
    extra.insert("acknowledged".into(), Value::Bool(m.levels.acknowledged));
    extra.insert("condition".into(), json!(m.levels.raw));
    if let Some(seg) = &m.segment {
        extra.insert("segment_start_ns".into(), json!(seg.start_ns));
    }
    if let Some(b) = &m.best_candidate {
        extra.insert("best_candidate".into(), Value::String(b.clone()));
        let d: serde_json::Map<String, Value> = m
            .candidate_distance
            .iter()
            .map(|(k, v)| (k.clone(), json!(v)))
            .collect();
        extra.insert("candidate_distance".into(), Value::Object(d));
    }
    if let Some(i) = &m.identified {
        extra.insert("identified".into(), json!(i));
        if let Some(mg) = i.margin {
            extra.insert("stability_margin".into(), json!(mg));
        }
    }
    if let Some(f) = f {
        extra.insert("significant".into(), Value::Bool(f.significant()));
        extra.insert("growth_z".into(), json!(f.growth_z));
    }
    Event {
        stamp_ns: now,
        machine: id.clone(),
        level,
        previous_level: prev,
        kind,
        probes: f.map(|f| f.probes.clone()).unwrap_or_default(),
        measured: f.map(|f| f.measured.clone()),
        predicted: predicted_list(m),
        time_to_danger_s: f.and_then(|f| f.time_to_danger_s),
        message,
        extra,
    }
}
