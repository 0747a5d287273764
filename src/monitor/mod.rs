//! The Monitor: 1X samples and oil state in, events out. Pure, synchronous and
//! deterministic (time comes from the samples), so the daemon, `replay` and the tests
//! share one code path. Outputs are built from `Vec`s and `BTreeMap`s only, so the
//! same input gives byte-identical events.
//!
//! # Map
//!
//! A 1X sample goes validate -> order -> segment -> push -> evaluate:
//!
//! - [`Monitor`] (this file): the facade; each sample's machine is resolved once.
//! - `intake`: where samples are validated (finite, in range, known or learnable
//!   machine and probe) and their stamp order checked (duplicates, late samples,
//!   backward clock jumps).
//! - [`run_state`]: the machine state from the speed signal (stopped, slow roll,
//!   run-up, coast-down, at speed, off speed; the spiral is fitted only at a steady
//!   speed) and the slow-roll (runout) vector learnt per probe.
//! - `segment`: the operating state (steady-speed segments, oil steps, stops,
//!   silences), the push into the probe's history (slow-roll compensated when
//!   configured) and the glue of the machine state.
//! - [`sensor`] and `probe_check`: sensor validation per probe (frozen, dead, spikes,
//!   a jump the bearing partner does not show); a suspect probe leaves the fit.
//! - `service`: probes an operator took out of service leave the fit the same way
//!   ([`Monitor::set_probe_out_of_service`]).
//! - [`history`]: the bounded multi-resolution history per probe.
//! - [`evaluate`]: where the spiral is assessed and compared with the model: refit on
//!   a trace-time schedule ([`fit`]), the model's thermal eigenvalues when the
//!   operating point moves ([`predict`]), the best candidate, and the level logic
//!   ([`levels`]).
//! - `message`: where the warning text is written.
//! - `quality`: data-quality events (rate limit, stale probes, unknown sources).
//! - [`event`] and [`reason`]: what comes out (the event JSON; typed reasons).
//! - [`status`], [`counters`], [`snapshot`]: status, counters, persistence.
//! - `machine`: the per-machine and per-probe state (with the machine's counters);
//!   `machines`: the machines in id order, looked up by a sample's machine id.
//! - [`config`]: machine and Monitor configuration.
//!
//! # What the shell can rely on
//!
//! - Samples are validated here too: non-finite values (`non_finite`), amplitudes,
//!   speeds or oil temperatures out of range (`out_of_range`), unknown machines
//!   (`unknown_machine`, unless `accept_unconfigured`) and probes (`unknown_probe`),
//!   learnt machines/probes beyond their bound (`too_many_machines`,
//!   `too_many_probes`), repeated stamps (`duplicate`) and samples older than the
//!   probe's open history bin (`out_of_order`; 30 in a row are taken as a backward
//!   clock jump and restart the time line). Each is counted under its
//!   [`RejectReason`] key in [`Counters`] and reported by a `data_quality` event at
//!   most once per `data_quality_interval_s` and machine. Shell rejections go through
//!   [`Monitor::reject`] with their [`RejectReason`].
//! - The `reason` of an event ([`EventReason`]) says why it was emitted: `level`
//!   (level change), `realarm`, `acknowledged`, `advisory` (the model's stability
//!   verdict changed), or a data-quality reason (`stale_probe`, `probe_resumed`,
//!   `clock_jump`, `model_error`, `probe_suspect`, `probe_healthy`, or a rejection
//!   key). Spiral events also carry
//!   [`event::SpiralDetails`]: `condition` (the level the evaluation called for),
//!   `acknowledged`, `segment_start_ns`, `significant`, `growth_z`, and with a model
//!   `best_candidate`, `candidate_distance`, `ranking` (match score, shape
//!   correlation, eigenvalue distance per candidate), `identified`,
//!   `stability_margin`, `advice` and, for diagnosis updates, `changes`.
//! - A fit runs every `fit.refit_interval_s` of trace time once a steady segment has
//!   `fit.min_fit_s` of data; a new segment starts on a speed change beyond
//!   `operating.speed_tolerance_rpm`, a stop (below `min_speed_rpm`), an oil step
//!   beyond `operating.oil_step_c`, or a silence longer than the fit window.

pub mod changepoint;
pub mod config;
pub mod counters;
mod detect;
pub mod diagnosis;
pub mod evaluate;
pub mod event;
pub mod finding;
pub mod fit;
pub mod history;
mod intake;
pub mod levels;
mod machine;
mod machines;
mod message;
pub mod predict;
mod probe_check;
mod quality;
mod ratelimit;
pub mod reason;
mod refit;
pub mod run_state;
mod schedule;
mod segment;
pub mod sensor;
mod service;
mod shard;
pub mod snapshot;
pub mod status;
mod time;
pub mod trend;
mod vector_change;

use std::collections::HashMap;

use crate::sample::{OilState, Sample, StampNs, Vector1X};
use config::MonitorConfig;
use event::{Event, EventReason};
use intake::Rejection;
use machine::MachineState;
use predict::Predictor;
use quality::UnknownSources;

pub use config::ConfigError;
pub use counters::{Counters, MachineCounters};
pub use finding::{Finding, ProbeFit};
pub use reason::RejectReason;
pub use snapshot::{MonitorSnapshot, SnapshotError};
pub use status::{LiveTrend, MachineStatus, NearestCritical, ProbeStatus, TrendBin};

/// The Monitor (see the module docs).
pub struct Monitor {
    config: MonitorConfig,
    predictors: HashMap<String, Box<dyn Predictor>>,
    machines: machines::Machines,
    /// The whole-Monitor counters; the per-machine ones are in each machine's state
    /// (one lookup a sample), put together by [`Monitor::counters`].
    counters: Counters,
    unknown_dq: UnknownSources,
    scratch: refit::Scratch,
    /// Probes learnt from the data so far (not state: a change tells the shell).
    learnt_probes: u64,
}

impl Monitor {
    /// A Monitor for the configured machines; `predictors` maps machine id to its
    /// rotor model (machines without one are monitored model-free).
    pub fn new(config: MonitorConfig, predictors: HashMap<String, Box<dyn Predictor>>) -> Self {
        let mut machines = machines::Machines::default();
        for m in &config.machines {
            machines.insert(MachineState::new(m.clone(), false));
        }
        Monitor {
            config,
            predictors,
            machines,
            counters: Counters::default(),
            unknown_dq: UnknownSources::default(),
            scratch: refit::Scratch::default(),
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

    /// Input the shell could not use (bad JSON/CDR, too large, a key mismatch...):
    /// counted under `reason`, and a data_quality event when an operator needs to know.
    /// `detail` is the decoder's sentence; `machine` and `probe` may be unknown.
    pub fn reject(
        &mut self,
        stamp_ns: StampNs,
        machine: Option<&str>,
        probe: Option<&str>,
        reason: RejectReason,
        detail: &str,
        out: &mut Vec<Event>,
    ) {
        let message = message::shell_rejection(machine, probe, reason.as_str(), detail);
        self.refuse(stamp_ns, machine, probe, Rejection { reason, message }, out);
    }

    /// Counts a refused input and emits its rate-limited data_quality event: on the
    /// machine when it is monitored, else on the table of unknown sources.
    fn refuse(
        &mut self,
        stamp_ns: StampNs,
        machine: Option<&str>,
        probe: Option<&str>,
        r: Rejection,
        out: &mut Vec<Event>,
    ) {
        let interval = self.config.data_quality_interval_s;
        let probes: Vec<String> = probe.map(|p| vec![p.to_string()]).unwrap_or_default();
        let reason = EventReason::Rejected(r.reason);
        match machine.and_then(|id| self.machines.get_mut(id)) {
            Some(m) => {
                self.counters.reject(r.reason);
                m.counts.reject(r.reason);
                let key = r.reason.as_str();
                if let Some(ev) =
                    quality::event(m, stamp_ns, key, probes, r.message, reason, interval)
                {
                    m.counts.events += 1;
                    out.push(ev);
                }
            }
            None => {
                // Counted in total only; the events of unknown sources are not a
                // machine's.
                self.counters.reject(r.reason);
                out.extend(
                    self.unknown_dq
                        .event(stamp_ns, machine, probes, reason, r.message, interval),
                );
            }
        }
    }

    /// One 1X vector: validate -> order -> segment -> push, then evaluate when due.
    fn ingest_vector(&mut self, v: &Vector1X, out: &mut Vec<Event>) {
        let stamp = v.stamp_ns;
        if let Err(r) = intake::check_vector(v) {
            return self.refuse(stamp, Some(&v.machine), Some(&v.probe), r, out);
        }
        // One map lookup for a known machine; an unknown one is admitted (or refused).
        let m = match self.machines.get_mut(&v.machine) {
            Some(m) => m,
            None => {
                if let Err(r) = self.admit(&v.machine, v.speed_rpm) {
                    return self.refuse(stamp, Some(&v.machine), None, r, out);
                }
                let Some(m) = self.machines.get_mut(&v.machine) else {
                    return; // admitted just above
                };
                m
            }
        };
        let mut evs = Vec::new();
        let max_probes = self.config.max_unconfigured_probes;
        let checked = intake::probe_for(m, v, max_probes, &mut self.learnt_probes)
            .and_then(|pi| intake::check_order(m, pi, v, &mut evs).map(|()| pi));
        let pi = match checked {
            Ok(pi) => pi,
            Err(r) => return self.refuse(stamp, Some(&v.machine), Some(&v.probe), r, out),
        };
        let prev_clock = intake::note_stamp(m, pi, v, &mut evs);
        segment::track_run_state(m, pi, v);
        let new_segment = segment::track_speed(m, v, prev_clock);
        // The phasor once (a sincos per sample is a good part of the per-sample cost).
        let y = crate::sample::Phasor::from_lag(v.amplitude_um_pp, v.phase_lag_deg).0;
        let screened = segment::push(m, pi, v, y);
        segment::push_inputs(m, v);
        // Sensor validation (probe_check.rs): a suspect probe leaves the fit.
        let steady = m.run.state.allows_spiral_fit();
        let dq = self.config.data_quality_interval_s;
        let suspect = probe_check::check(m, pi, v, y, screened, steady, dq, &mut evs);
        let due = m.evaluation_due(stamp);
        let mut fitted = false;
        if due {
            let pred = self.predictors.get_mut(&v.machine);
            let interval = self.config.data_quality_interval_s;
            let e = evaluate::evaluate(m, pred, &mut self.scratch, interval, stamp);
            fitted = e.fitted;
            evs.extend(e.events);
        }
        self.counters.accepted += 1;
        let c = &mut m.counts;
        c.accepted += 1;
        c.segments += u64::from(new_segment);
        c.outliers += u64::from(screened);
        c.fits += u64::from(fitted);
        c.probes_suspect += u64::from(suspect);
        c.events += evs.len() as u64;
        out.extend(evs);
    }

    /// One oil-state sample: validate, then follow the oil state (a step starts a
    /// new segment).
    fn ingest_oil(&mut self, o: &OilState, out: &mut Vec<Event>) {
        let stamp = o.stamp_ns;
        if let Err(r) = intake::check_oil(o).and_then(|()| self.admit(&o.machine, 3000.0)) {
            return self.refuse(stamp, Some(&o.machine), None, r, out);
        }
        let Some(m) = self.machines.get_mut(&o.machine) else {
            return; // admitted just above
        };
        let new_segment = segment::track_oil(m, o);
        self.counters.accepted += 1;
        m.counts.accepted += 1;
        m.counts.segments += u64::from(new_segment);
    }

    /// Advance time without samples (stale-probe detection); called by the daemon's timer.
    pub fn tick(&mut self, now_ns: StampNs, out: &mut Vec<Event>) {
        for m in self.machines.values_mut() {
            let before = out.len();
            quality::stale_check(m, now_ns, out);
            m.counts.events += (out.len() - before) as u64;
        }
    }

    /// Input resumes at `stamp_ns` after a restore (the daemon's first live sample):
    /// from here on every probe's silence is judged from `stamp_ns` at the earliest, so
    /// the span the daemon did not see does not make every probe stale at once.
    pub fn resume_at(&mut self, stamp_ns: StampNs) {
        for m in self.machines.values_mut() {
            m.clock.resumed_ns = Some(stamp_ns);
        }
    }

    /// Operator acknowledges the machine's alarm (latched until then).
    pub fn acknowledge(&mut self, machine: &str, stamp_ns: StampNs, out: &mut Vec<Event>) {
        let Some(m) = self.machines.get_mut(machine) else {
            return;
        };
        let finding = m.fit.finding.as_ref();
        let amp = finding.map_or(0.0, |f| f.measured.amplitude_um_pp);
        let ttd = finding.and_then(|f| f.time_to_danger_s);
        m.levels.note_ack_state(amp, ttd);
        if let Some(prev) = m.levels.acknowledge(stamp_ns) {
            let ev = evaluate::level_event(m, stamp_ns, prev, EventReason::Acknowledged);
            m.counts.events += 1;
            out.push(ev);
        }
    }

    /// Whether the Monitor watches `machine` (configured or learnt).
    pub fn watches(&self, machine: &str) -> bool {
        self.machines.contains_key(machine)
    }

    /// The counters of one watched machine.
    pub fn machine_counters(&self, machine: &str) -> Option<&MachineCounters> {
        self.machines.get(machine).map(|m| &m.counts)
    }

    /// Counters: accepted, rejected by reason, per machine (put together on each
    /// call: a status's worth of work, not a sample's).
    pub fn counters(&self) -> Counters {
        let mut c = self.counters.clone();
        c.machines = self
            .machines
            .values()
            .map(|m| (m.config.machine.clone(), m.counts.clone()))
            .collect();
        c
    }
}
