//! What the Monitor tells about a machine now: its status (the status queryable's
//! JSON), the latest fitted spiral per probe, and the history the fit sees (for live
//! pictures).

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::Monitor;
use super::evaluate::{identification, predicted_list};
use super::event::{Level, Measured, Predicted};
use super::finding::ProbeFit;
use super::predict::{Advice, CandidateMatch, Clamped, CriticalSpeed, Identified};
use super::run_state::{RunState, SlowRollVector};
use super::sensor::SuspectReason;
use super::time::to_ns;
use super::trend::Trend;
use crate::sample::StampNs;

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
    /// Sensor validation found it implausible; it is left out of the fit.
    #[serde(default)]
    pub suspect: bool,
    /// Why it is suspect (`frozen`, `dead`, `spikes`, `jump`; None: healthy).
    #[serde(default)]
    pub suspect_reason: Option<SuspectReason>,
    /// Since when what made it suspect was seen, ns.
    #[serde(default)]
    pub suspect_since_ns: Option<StampNs>,
    /// Its slow-roll (runout) vector, learnt in the latest slow roll with enough
    /// samples (None: none yet).
    #[serde(default)]
    pub slow_roll: Option<SlowRollVector>,
    /// An operator took it out of service: it is left out of the fit and the level
    /// (its samples are still taken and counted). Absent when in service.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub out_of_service: bool,
}

/// A critical speed seen from the current speed: the separation an operator keeps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NearestCritical {
    /// The critical speed (crossing of a mode with damping ratio below 0.2 with 1X).
    #[serde(flatten)]
    pub critical: CriticalSpeed,
    /// Critical speed minus the current mean speed, rpm (negative: below it).
    pub separation_rpm: f64,
    /// `|separation| / current speed`, percent (the separation margin of API 684).
    pub separation_percent: f64,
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
    /// Machine state from the speed signal: `stopped`, `slow_roll`, `run_up`,
    /// `coast_down`, `at_speed` or `off_speed` (the spiral is fitted only at a steady
    /// speed: `at_speed`, `off_speed`).
    #[serde(default)]
    pub machine_state: RunState,
    /// When the machine state was entered, ns.
    #[serde(default)]
    pub machine_state_since_ns: Option<StampNs>,
    /// Robust speed slope over the last minute, rpm/min.
    #[serde(default)]
    pub speed_slope_rpm_per_min: Option<f64>,
    /// The probes' slow-roll vectors are subtracted before the history
    /// (`operating.slow_roll_compensation`).
    #[serde(default)]
    pub slow_roll_compensation: bool,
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
    /// Hot-spot candidate with the highest match score (shape and eigenvalue).
    pub best_candidate: Option<String>,
    /// Eigenvalue distance of every candidate from the measured spiral, in standard
    /// deviations (the ranking behind `best_candidate`; empty without a finding).
    #[serde(default)]
    pub candidate_distance: std::collections::BTreeMap<String, f64>,
    /// Every candidate's match with the measured spiral, best first: match score,
    /// shape correlation and eigenvalue distance (empty without a finding).
    #[serde(default)]
    pub ranking: Vec<CandidateMatch>,
    /// p, q identified for the best candidate.
    pub identified: Option<Identified>,
    /// Why p and q were not identified for the best candidate (one clause; None when
    /// identified or not tried).
    #[serde(default)]
    pub not_identified: Option<String>,
    /// What of the operating point lies outside the model's tables, where the
    /// predictions are the tables' edge values (empty inside them).
    #[serde(default)]
    pub clamped: Vec<Clamped>,
    /// The model's advice for the identified spiral (computed at watch or above).
    #[serde(default)]
    pub advice: Option<Advice>,
    /// The model's critical speed nearest the current speed, at the oil state of the
    /// latest predictions (None: no model, no critical speed in the range searched, or
    /// not computed yet).
    #[serde(default)]
    pub nearest_critical_speed: Option<NearestCritical>,
    /// Alert and danger amplitudes in force, um pp.
    pub alert_um_pp: f64,
    /// Danger amplitude, um pp.
    pub danger_um_pp: f64,
    /// Probes.
    pub probes: Vec<ProbeStatus>,
    /// What the trend is doing now (`monitor::trend`).
    #[serde(default)]
    pub trend: Trend,
    /// The measured inputs the latest fit took as covariates.
    #[serde(default)]
    pub covariates: Vec<String>,
    /// Start of the last change point (step) of the segment, ns.
    #[serde(default)]
    pub last_change_ns: Option<StampNs>,
    /// Change points found since the start.
    #[serde(default)]
    pub change_points: u64,
    /// Vector-change events emitted since the start.
    #[serde(default)]
    pub vector_changes: u64,
}

impl Monitor {
    /// Current status of one machine.
    pub fn status(&self, machine: &str) -> Option<MachineStatus> {
        let m = self.machines.get(machine)?;
        let fit = &m.fit;
        let finding = fit.finding.as_ref().or(fit.last_finding.as_ref());
        // The model's identification, told as the level events tell it.
        let id = identification(&m.model);
        Some(MachineStatus {
            machine: m.config.machine.clone(),
            level: m.levels.level,
            condition: m.levels.raw,
            acknowledged: m.levels.acknowledged,
            stamp_ns: m.clock.latest_ns,
            model_free: !self.predictors.contains_key(machine),
            unconfigured: m.unconfigured,
            speed_rpm: m.speed_rpm(),
            machine_state: m.run.state,
            machine_state_since_ns: m.run.since_ns,
            speed_slope_rpm_per_min: m.run.slope_rpm_per_min,
            slow_roll_compensation: m.config.operating.slow_roll_compensation,
            oil_inlet_temperature_c: m.operating.oil_c,
            segment_start_ns: m.operating.segment.as_ref().map(|s| s.start_ns),
            measured: finding.map(|f| f.measured.clone()),
            finding_current: fit.finding.is_some(),
            time_to_danger_s: fit.finding.as_ref().and_then(|f| f.time_to_danger_s),
            predicted: predicted_list(m),
            model_advisory: m.model.unstable,
            best_candidate: id.best_candidate,
            candidate_distance: id.candidate_distance,
            ranking: id.ranking,
            identified: id.identified,
            not_identified: id.not_identified,
            clamped: id.clamped,
            advice: m.model.advice.clone(),
            nearest_critical_speed: match (&m.model.critical, m.speed_rpm()) {
                (Some(c), Some(speed)) if speed > 0.0 => Some(NearestCritical {
                    critical: c.clone(),
                    separation_rpm: c.speed_rpm - speed,
                    separation_percent: 100.0 * (c.speed_rpm - speed).abs() / speed,
                }),
                _ => None,
            },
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
                    suspect: p.suspect.is_some(),
                    suspect_reason: p.suspect.map(|s| s.reason),
                    suspect_since_ns: p.suspect.map(|s| s.since_ns),
                    slow_roll: p.slow_roll.learnt,
                    out_of_service: p.out_of_service,
                })
                .collect(),
            trend: m.detect.trend,
            covariates: finding.map(|f| f.covariates.clone()).unwrap_or_default(),
            last_change_ns: m.detect.last_change_ns,
            change_points: m.detect.change_points,
            vector_changes: m.detect.vector_changes,
        })
    }

    /// The level of a machine and whether its alarm is acknowledged (what
    /// [`Monitor::status`] says, without building the whole status).
    pub fn level_of(&self, machine: &str) -> Option<(Level, bool)> {
        let m = self.machines.get(machine)?;
        Some((m.levels.level, m.levels.acknowledged))
    }

    /// The machine state of a machine (cheap: the daemon's alarm management asks after
    /// every sample).
    pub fn run_state(&self, machine: &str) -> Option<RunState> {
        self.machines.get(machine).map(|m| m.run.state)
    }

    /// The probe ids of a machine, configured and learnt.
    pub fn probe_ids(&self, machine: &str) -> Vec<String> {
        self.machines
            .get(machine)
            .map(|m| m.probes.iter().map(|p| p.id.clone()).collect())
            .unwrap_or_default()
    }

    /// Status of every machine, in machine-id order.
    pub fn statuses(&self) -> Vec<MachineStatus> {
        self.machines
            .keys()
            .filter_map(|k| self.status(k))
            .collect()
    }

    /// Latest fitted spiral per probe (for `replay --report` overlays): X0, B, s, t0.
    pub fn fits(&self, machine: &str) -> Vec<ProbeFit> {
        self.machines
            .get(machine)
            .and_then(|m| m.fit.finding.as_ref().or(m.fit.last_finding.as_ref()))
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
        let Some(seg) = m.operating.segment.as_ref() else {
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
            .values()
            .flat_map(|m| {
                let id = &m.config.machine;
                m.probes.iter().map(move |p| (id.clone(), p.id.clone()))
            })
            .collect()
    }

    /// Bytes of state held for one probe (history, screen, id), for the memory
    /// benchmark.
    pub fn probe_state_bytes(&self, machine: &str, probe: &str) -> Option<usize> {
        let m = self.machines.get(machine)?;
        let p = m.probes.iter().find(|p| p.id == probe)?;
        Some(p.state_bytes())
    }
}
