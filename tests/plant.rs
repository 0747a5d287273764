//! Issue 21's acceptance matrix: ordinary plant behaviour raises no spiral alarm, and
//! spirals are still warned of early. Every scenario is built in code
//! (`spiralwatch::sim::catalog`), simulated in memory on the tg9 demo machine
//! (`spiralwatch::sim::simulate_samples`: no file) and run through the Monitor twice,
//! model-free (as `replay` without `--config`) and with the demo model (as `replay
//! --config config/machines/tg9.toml`); one simulation serves both runs.
//!
//! Quiet kinds, at low, middle and high magnitude and two seeds: never above watch, no
//! event that calls it an increasing spiral (kind "spiral" at warning or alarm, a
//! `trend` of "increasing_spiral", or a message saying "increasing spiral"), at most one
//! event per hour on average. Sensor faults: a `data_quality` event with reason
//! `probe_suspect` naming the probe within 30 min of the fault, `probe_healthy` within
//! 30 min of the recovery. Spiral kinds, two seeds: a warning at least 10 min before
//! the clean amplitude crosses the alert level (165 um pp at 3000 rpm), with the
//! direction and a period within 15 % of the model's known 10 min before the crossing.
//!
//! `cargo test --test plant -- --nocapture` prints a table per test (scenario,
//! magnitude, seed, mode, highest level, events/h, first warning vs alert crossing).

use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

use serde_json::Value;
use spiralwatch::config::{Files, load_machine};
use spiralwatch::model::RotorModel;
use spiralwatch::monitor::Monitor;
use spiralwatch::monitor::config::MachineConfig;
use spiralwatch::monitor::event::{Direction, Level};
use spiralwatch::replay::{Setup, load_setup, model_free};
use spiralwatch::sample::Sample;
use spiralwatch::sim::catalog::{Magnitude, QuietKind, SpiralKind, quiet, spiral};
use spiralwatch::sim::{SimulatedTrace, simulate_samples};

/// Alert amplitude of the 3000 rpm class, um pp (ISO 20816-2 zone B/C).
const ALERT_UM_PP: f64 = 165.0;
/// Lead a spiral warning must have over the alert crossing, s.
const MIN_LEAD_S: f64 = 600.0;
/// Relative tolerance on the measured spiral period.
const PERIOD_TOL: f64 = 0.15;
/// Most events per hour of trace on a quiet kind.
const MAX_EVENTS_PER_H: f64 = 1.0;
/// Longest delay of a probe_suspect / probe_healthy report, s.
const MAX_REPORT_DELAY_S: f64 = 1800.0;
/// Noise seeds of every scenario.
const SEEDS: [u64; 2] = [11, 12];

fn tg9_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/machines/tg9.toml")
}

/// The demo machine as a site monitoring the two simulated probes (B8X, B8Y) only.
fn tg9_b8_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/machines/tg9_b8.toml")
}

/// The tg9 machine and its model, loaded once.
fn tg9() -> &'static (MachineConfig, Arc<RotorModel>) {
    static M: OnceLock<(MachineConfig, Arc<RotorModel>)> = OnceLock::new();
    M.get_or_init(|| {
        let m = load_machine(Files::Disk, &tg9_path()).unwrap();
        (m.config, m.model.unwrap())
    })
}

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Mode {
    ModelFree,
    Model,
}

impl Mode {
    const ALL: [Mode; 2] = [Mode::ModelFree, Mode::Model];
    fn setup(self) -> Setup {
        match self {
            Mode::ModelFree => model_free(),
            Mode::Model => load_setup(&tg9_b8_path()).unwrap(),
        }
    }
    fn name(self) -> &'static str {
        match self {
            Mode::ModelFree => "model-free",
            Mode::Model => "tg9 model",
        }
    }
}

/// What one Monitor run gave.
struct Outcome {
    highest: Level,
    /// Every event of the run as JSON, with its time in s after the first sample.
    events: Vec<(f64, Value)>,
    hours: f64,
    first_warning_s: Option<f64>,
    /// Measured (direction, period s) in the status at `probe_at_s`.
    measured_at: Option<(Option<Direction>, Option<f64>)>,
}

impl Outcome {
    fn events_per_h(&self) -> f64 {
        self.events.len() as f64 / self.hours.max(1e-9)
    }

    /// Events that call the trend an increasing spiral (the event contract of issue 21).
    fn spiral_claims(&self) -> Vec<&Value> {
        self.events
            .iter()
            .map(|(_, e)| e)
            .filter(|e| {
                (e["kind"] == "spiral" && (e["level"] == "warning" || e["level"] == "alarm"))
                    || e["trend"] == "increasing_spiral"
                    || e["message"]
                        .as_str()
                        .is_some_and(|m| m.to_lowercase().contains("increasing spiral"))
            })
            .collect()
    }

    /// First `data_quality` event with `reason` naming `probe` in `[lo, hi]` s.
    fn quality_report(&self, reason: &str, probe: &str, lo: f64, hi: f64) -> Option<f64> {
        self.events
            .iter()
            .find(|(t, e)| {
                *t >= lo
                    && *t <= hi
                    && e["kind"] == "data_quality"
                    && e["reason"] == reason
                    && e["probes"]
                        .as_array()
                        .is_some_and(|ps| ps.iter().any(|p| p == probe))
            })
            .map(|(t, _)| *t)
    }
}

/// Runs the simulated samples through a Monitor of `mode`; reads the machine's
/// measured direction and period from its status right after the first sample at or
/// after `probe_at_s`.
fn run(mode: Mode, trace: &SimulatedTrace, probe_at_s: Option<f64>) -> Outcome {
    let setup = mode.setup();
    let mut mon = Monitor::new(setup.config, setup.predictors);
    let t0 = trace.samples[0].stamp_ns();
    let mut out = Vec::new();
    let mut events = Vec::new();
    let mut measured_at = None;
    let mut last = t0;
    for s in &trace.samples {
        mon.ingest(s, &mut out);
        let t = (s.stamp_ns() - t0) as f64 * 1e-9;
        last = last.max(s.stamp_ns());
        for e in out.drain(..) {
            events.push((e.level, t, serde_json::to_value(&e).unwrap()));
        }
        if let (Some(at), None, Sample::Vector(_)) = (probe_at_s, &measured_at, s) {
            if t >= at {
                let m = mon.status("tg1").and_then(|st| st.measured.clone());
                measured_at = Some(m.map_or((None, None), |m| (m.direction, m.spiral_period_s)));
            }
        }
    }
    let highest = events.iter().map(|e| e.0).max().unwrap_or(Level::Normal);
    let first_warning_s = events.iter().find(|e| e.0 >= Level::Warning).map(|e| e.1);
    Outcome {
        highest,
        events: events.into_iter().map(|(_, t, v)| (t, v)).collect(),
        hours: (last - t0) as f64 / 3.6e12,
        first_warning_s,
        measured_at,
    }
}

fn simulate(s: &spiralwatch::sim::Scenario) -> SimulatedTrace {
    let (machine, model) = tg9();
    simulate_samples(machine, model.clone(), s).unwrap()
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or("-".into(), |v| format!("{:.0}", v))
}

const HEADER: &str = "scenario                   magnitude              seed mode        highest  events/h  first warning s  alert crossing s";

fn row(name: &str, mag: &str, seed: u64, mode: Mode, o: &Outcome, cross: Option<f64>) -> String {
    format!(
        "{name:<26} {mag:<22} {seed:>4} {:<11} {:<8} {:>8.2}  {:>15}  {:>16}",
        mode.name(),
        o.highest.as_str(),
        o.events_per_h(),
        fmt_opt(o.first_warning_s),
        fmt_opt(cross),
    )
}

/// The quiet matrix of one kind: every magnitude, seed and mode. Returns the table
/// and the failures (empty when the kind passes).
fn quiet_matrix(kind: QuietKind, check_reports: bool) -> (String, Vec<String>) {
    let mut table = format!("{HEADER}\n");
    let mut failures = Vec::new();
    for m in Magnitude::ALL {
        for seed in SEEDS {
            let trace = simulate(&quiet(kind, m, seed));
            for mode in Mode::ALL {
                let o = run(mode, &trace, None);
                let label = kind.magnitude_label(m);
                table += &row(kind.name(), &label, seed, mode, &o, None);
                table.push('\n');
                let case = format!("{} {label} seed {seed} {}", kind.name(), mode.name());
                if check_reports {
                    failures.extend(check_fault_reports(kind, m, &o, &case));
                    continue;
                }
                if o.highest > Level::Watch {
                    failures.push(format!("{case}: highest level {}", o.highest.as_str()));
                }
                if let Some(e) = o.spiral_claims().first() {
                    failures.push(format!("{case}: calls it an increasing spiral: {e}"));
                }
                if o.events_per_h() > MAX_EVENTS_PER_H {
                    failures.push(format!(
                        "{case}: {:.2} events per hour ({} events)",
                        o.events_per_h(),
                        o.events.len()
                    ));
                }
            }
        }
    }
    (table, failures)
}

/// A sensor fault reported within 30 min of its start, and its recovery within 30 min
/// of the end.
fn check_fault_reports(kind: QuietKind, m: Magnitude, o: &Outcome, case: &str) -> Vec<String> {
    let probe = QuietKind::FAULTY_PROBE;
    let (start, end) = kind.fault_window_s(m).expect("a sensor-fault kind");
    let mut f = Vec::new();
    if o.quality_report("probe_suspect", probe, start, start + MAX_REPORT_DELAY_S)
        .is_none()
    {
        f.push(format!(
            "{case}: no probe_suspect for {probe} within 30 min of {start} s"
        ));
    }
    if let Some(end) = end {
        if o.quality_report("probe_healthy", probe, end, end + MAX_REPORT_DELAY_S)
            .is_none()
        {
            f.push(format!(
                "{case}: no probe_healthy for {probe} within 30 min of {end} s"
            ));
        }
    }
    f
}

fn assert_quiet(kind: QuietKind) {
    let (table, failures) = quiet_matrix(kind, false);
    println!("{}\n{table}", kind.name());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn assert_fault_reported(kind: QuietKind) {
    let (table, failures) = quiet_matrix(kind, true);
    println!("{} (probe reports)\n{table}", kind.name());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The spiral checks of one kind over both seeds and modes.
fn assert_spiral_warned_early(kind: SpiralKind) {
    let mut table = format!("{HEADER}\n");
    let mut failures = Vec::new();
    for seed in SEEDS {
        let trace = simulate(&spiral(kind, seed));
        let s = *trace
            .summary
            .first_exponents
            .iter()
            .max_by(|a, b| a.re.total_cmp(&b.re))
            .expect("the model's thermal exponent");
        assert!(
            s.re > 0.0,
            "{}: the model's spiral does not grow",
            kind.name()
        );
        let period = std::f64::consts::TAU / s.im.abs();
        let direction = if s.im > 0.0 {
            Direction::WithRotation
        } else {
            Direction::AgainstRotation
        };
        let cross = trace.first_crossing_s(ALERT_UM_PP).unwrap_or_else(|| {
            let max = trace
                .truth
                .iter()
                .flatten()
                .map(|t| t.clean.amplitude())
                .fold(0.0, f64::max);
            panic!(
                "{}: never reaches {ALERT_UM_PP} um pp (at most {max:.1})",
                kind.name()
            )
        });
        for mode in Mode::ALL {
            let o = run(mode, &trace, Some(cross - MIN_LEAD_S));
            table += &row(
                kind.name(),
                &format!("T {period:.0} s"),
                seed,
                mode,
                &o,
                Some(cross),
            );
            table.push('\n');
            let case = format!("{} seed {seed} {}", kind.name(), mode.name());
            match o.first_warning_s {
                Some(w) if w <= cross - MIN_LEAD_S => {}
                w => failures.push(format!(
                    "{case}: first warning {} s, alert crossing {cross:.0} s",
                    fmt_opt(w)
                )),
            }
            match o.measured_at {
                Some((Some(d), Some(p))) if d == direction && (p - period).abs() <= PERIOD_TOL * period => {}
                got => failures.push(format!(
                    "{case}: 10 min before the crossing measured {got:?}, true {direction:?} {period:.0} s"
                )),
            }
        }
    }
    println!("{}\n{table}", kind.name());
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn quiet_load_steps() {
    assert_quiet(QuietKind::LoadSteps);
}

#[test]
fn quiet_drift() {
    assert_quiet(QuietKind::Drift);
}

#[test]
fn quiet_oil_oscillation() {
    assert_quiet(QuietKind::OilOscillation);
}

#[test]
fn quiet_speed_wander() {
    assert_quiet(QuietKind::SpeedWander);
}

#[test]
fn quiet_speed_random_walk() {
    assert_quiet(QuietKind::SpeedRandomWalk);
}

#[test]
fn quiet_coastdown_slow_roll() {
    assert_quiet(QuietKind::CoastDownSlowRoll);
}

#[test]
fn quiet_steady() {
    assert_quiet(QuietKind::Steady);
}

#[test]
fn quiet_spikes() {
    assert_quiet(QuietKind::Spikes);
}

#[test]
fn quiet_frozen_probe() {
    assert_quiet(QuietKind::FrozenProbe);
}

#[test]
fn quiet_dead_probe() {
    assert_quiet(QuietKind::DeadProbe);
}

#[test]
fn quiet_dead_probe_constant_phase() {
    assert_quiet(QuietKind::DeadProbeConstantPhase);
}

#[test]
fn frozen_probe_reported_and_recovered() {
    assert_fault_reported(QuietKind::FrozenProbe);
}

#[test]
fn dead_probe_reported_and_recovered() {
    assert_fault_reported(QuietKind::DeadProbe);
}

#[test]
fn dead_probe_constant_phase_reported_and_recovered() {
    assert_fault_reported(QuietKind::DeadProbeConstantPhase);
}

#[test]
fn spiral_increasing_warned_early() {
    assert_spiral_warned_early(SpiralKind::Increasing);
}

#[test]
fn spiral_through_load_steps_warned_early() {
    assert_spiral_warned_early(SpiralKind::ThroughLoadSteps);
}

#[test]
fn spiral_low_snr_warned_early() {
    assert_spiral_warned_early(SpiralKind::LowSnr);
}

#[test]
fn spiral_frozen_second_probe_warned_early() {
    assert_spiral_warned_early(SpiralKind::FrozenSecondProbe);
}

#[test]
fn spiral_rub_warned_early() {
    assert_spiral_warned_early(SpiralKind::Rub);
}

/// The generator itself: the plant effects are what the catalogue says.
#[test]
fn catalogue_scenarios_carry_their_effects() {
    let s = quiet(QuietKind::LoadSteps, Magnitude::Mid, 1);
    let trace = simulate(&s);
    // The clean B8X vector just before and long after the first step differs by the
    // step's size (20 um pp); two thirds of it arrive at once.
    let clean_at = |t: f64| {
        trace
            .samples
            .iter()
            .zip(&trace.truth)
            .find_map(|(s, tr)| match (s, tr) {
                (Sample::Vector(v), Some(tr)) if v.probe == "B8X" && tr.t_s >= t => {
                    Some(tr.clean.0)
                }
                _ => None,
            })
            .unwrap()
    };
    // Settled long before the second step (at 4 h): the whole change.
    let settled = (clean_at(14390.0) - clean_at(5390.0)).norm();
    assert!((settled - 20.0).abs() < 0.5, "settled step {settled} um pp");
    let immediate = (clean_at(5400.0) - clean_at(5390.0)).norm();
    assert!(
        (immediate - 20.0 * 2.0 / 3.0).abs() < 0.5,
        "immediate part {immediate} um pp"
    );
    // A frozen probe repeats its value exactly.
    let trace = simulate(&quiet(QuietKind::FrozenProbe, Magnitude::Mid, 1));
    let frozen: Vec<(f64, f64)> = trace
        .samples
        .iter()
        .zip(&trace.truth)
        .filter_map(|(s, tr)| match (s, tr) {
            (Sample::Vector(v), Some(tr))
                if v.probe == "B8Y" && (7300.0..17900.0).contains(&tr.t_s) =>
            {
                Some((v.amplitude_um_pp, v.phase_lag_deg))
            }
            _ => None,
        })
        .collect();
    assert!(frozen.len() > 1000 && frozen.windows(2).all(|w| w[0] == w[1]));
}

/// The scenario files of `replay/`'s plant traces are the catalogue's, at the middle
/// magnitude (quiet kinds) with the file's seed.
#[test]
fn scenario_files_are_the_catalogue_scenarios() {
    use spiralwatch::sim::Scenario;
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/scenarios");
    let read = |name: &str| {
        let path = dir.join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).unwrap();
        Scenario::from_toml_str(&text, &path.display().to_string()).unwrap()
    };
    let same = |file: Scenario, mut built: Scenario| {
        built.description = file.description.clone();
        assert_eq!(file, built, "{}", file.name);
    };
    for kind in QuietKind::ALL {
        if kind == QuietKind::DeadProbeConstantPhase {
            continue;
        }
        let file = read(kind.name());
        let seed = file.seed;
        same(file, quiet(kind, Magnitude::Mid, seed));
    }
    for kind in SpiralKind::ALL {
        if kind == SpiralKind::Increasing {
            continue;
        }
        let file = read(kind.name());
        let seed = file.seed;
        same(file, spiral(kind, seed));
    }
}
