//! Acceptance tests of the Monitor (issue 3): synthetic spirals made from the formula
//! `X(t) = X0 + B exp(s t)` with noise (not from the fitter), driven through the
//! public `Monitor` API exactly as the daemon and `replay` drive it.

use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

use num_complex::Complex64;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use spiralwatch::monitor::config::{MachineConfig, MonitorConfig};
use spiralwatch::monitor::event::{Direction, Event, EventKind, EventReason, Level};
use spiralwatch::monitor::predict::{
    CandidatePrediction, HeatLaw, Identified, PredictError, Predictor,
};
use spiralwatch::monitor::{Monitor, MonitorSnapshot, RejectReason};
use spiralwatch::sample::{OilState, Sample, Vector1X, rpm_to_rad_s};

const T0: i64 = 1_765_584_000_000_000_000;
const SEC: i64 = 1_000_000_000;

/// One synthetic spiral, shared s, per-probe X0 and B (um pp, lead convention).
#[derive(Clone)]
struct Spiral {
    s: Complex64,
    x0: Vec<Complex64>,
    b0: Vec<Complex64>,
    noise: f64,
    dt_s: f64,
    duration_s: f64,
    speed_rpm: f64,
}

impl Spiral {
    fn new(alpha: f64, period_s: f64, against: bool) -> Self {
        let rate = TAU / period_s * if against { -1.0 } else { 1.0 };
        Spiral {
            s: Complex64::new(alpha, rate),
            x0: vec![Complex64::new(60.0, -20.0), Complex64::new(-30.0, 45.0)],
            b0: vec![
                Complex64::from_polar(20.0, 0.3),
                Complex64::from_polar(15.0, 2.0),
            ],
            noise: 1.5,
            dt_s: 5.0,
            duration_s: 3600.0,
            speed_rpm: 3000.0,
        }
    }

    fn truth(&self, p: usize, t: f64) -> Complex64 {
        self.x0[p] + self.b0[p] * (self.s * t).exp()
    }

    fn samples(&self, seed: u64) -> Vec<(f64, Sample)> {
        let mut rng = StdRng::seed_from_u64(seed);
        let n = Normal::new(0.0, self.noise).unwrap();
        let mut out = Vec::new();
        let steps = (self.duration_s / self.dt_s) as usize;
        for k in 0..=steps {
            let t = k as f64 * self.dt_s;
            for p in 0..self.x0.len() {
                let x = self.truth(p, t) + Complex64::new(n.sample(&mut rng), n.sample(&mut rng));
                out.push((t, vec1x("m1", &format!("P{p}"), t, self.speed_rpm, x)));
            }
        }
        out
    }
}

fn vec1x(machine: &str, probe: &str, t: f64, speed: f64, x: Complex64) -> Sample {
    Sample::Vector(Vector1X {
        stamp_ns: T0 + (t * 1e9).round() as i64,
        machine: machine.into(),
        probe: probe.into(),
        speed_rpm: speed,
        amplitude_um_pp: x.norm(),
        phase_lag_deg: -x.arg().to_degrees(),
    })
}

fn machine_cfg(probes: usize) -> MachineConfig {
    let mut text =
        String::from("machine = \"m1\"\nrotation = \"h_to_v\"\nspeed_class_rpm = 3000\n");
    for p in 0..probes {
        text.push_str(&format!(
            "[[probes]]\nid = \"P{p}\"\nbearing = \"B1\"\nangle_deg = {}\n",
            45 + 90 * p
        ));
    }
    MachineConfig::from_toml_str(&text, "test.toml").unwrap()
}

fn monitor(probes: usize) -> Monitor {
    Monitor::new(
        MonitorConfig::new(vec![machine_cfg(probes)]).unwrap(),
        HashMap::new(),
    )
}

/// Run samples through, calling `each` after every sample with its time.
fn run(
    mon: &mut Monitor,
    samples: &[(f64, Sample)],
    mut each: impl FnMut(&Monitor, f64),
) -> Vec<Event> {
    let mut events = Vec::new();
    for (t, s) in samples {
        mon.ingest(s, &mut events);
        each(mon, *t);
    }
    events
}

fn max_level(events: &[Event]) -> Level {
    events
        .iter()
        .map(|e| e.level)
        .max()
        .unwrap_or(Level::Normal)
}

/// Check every current finding after half a turn: growth within 20%, period within
/// 5%, direction right whenever one is claimed. Returns the number of findings checked.
fn check_accuracy(spiral: &Spiral, samples: &[(f64, Sample)], mon: &mut Monitor) -> usize {
    let half_turn = PI / spiral.s.im.abs();
    let mut checked = 0;
    let mut last_eval = -1.0;
    run(mon, samples, |m, t| {
        let st = m.status("m1").unwrap();
        if !st.finding_current {
            return;
        }
        let me = st.measured.unwrap();
        if let Some(d) = me.direction {
            let want = if spiral.s.im < 0.0 {
                Direction::AgainstRotation
            } else {
                Direction::WithRotation
            };
            assert_eq!(d, want, "direction at t = {t}");
        }
        if me.fit_window_s >= half_turn && t > last_eval + 59.0 {
            last_eval = t;
            checked += 1;
            let a = spiral.s.re;
            assert!(
                (me.growth_rate_per_s - a).abs() <= 0.2 * a.abs(),
                "growth {} vs {a} at t = {t}",
                me.growth_rate_per_s
            );
            let period = TAU / spiral.s.im.abs();
            let got = me.spiral_period_s.expect("rotation after half a turn");
            assert!(
                (got - period).abs() <= 0.05 * period,
                "period {got} vs {period} at t = {t}"
            );
        }
    });
    checked
}

#[test]
fn spirals_are_measured_within_tolerance_in_every_sense() {
    for (i, (alpha, period, against)) in [
        (1.0 / 3600.0, 2400.0, true),
        (1.0 / 3600.0, 2400.0, false),
        (-1.0 / 3600.0, 3000.0, true),
        (-1.0 / 2400.0, 1800.0, false),
    ]
    .into_iter()
    .enumerate()
    {
        let mut sp = Spiral::new(alpha, period, against);
        sp.duration_s = 1.2 * period;
        let samples = sp.samples(100 + i as u64);
        let mut mon = monitor(2);
        let n = check_accuracy(&sp, &samples, &mut mon);
        assert!(n >= 5, "case {i}: only {n} findings after half a turn");
    }
}

#[test]
fn intervals_cover_the_truth_at_their_stated_rate() {
    // Many seeds of one spiral; the 95% interval of the growth rate (and of the spiral
    // rate, same sigma) should contain the truth about 95% of the time.
    let mut sp = Spiral::new(1.0 / 3000.0, 1800.0, true);
    sp.duration_s = 1500.0;
    sp.dt_s = 10.0;
    sp.noise = 3.0;
    let seeds = 200;
    let mut cover_alpha = 0;
    let mut cover_rate = 0;
    for seed in 0..seeds {
        let samples = sp.samples(1000 + seed);
        let mut mon = monitor(2);
        run(&mut mon, &samples, |_, _| {});
        let st = mon.status("m1").unwrap();
        let me = st.measured.expect("a finding");
        let [lo, hi] = me.growth_rate_ci95;
        if lo <= sp.s.re && sp.s.re <= hi {
            cover_alpha += 1;
        }
        let half = 0.5 * (hi - lo);
        let fit = &mon.fits("m1")[0];
        if (fit.s_per_s[1] - sp.s.im).abs() <= half {
            cover_rate += 1;
        }
    }
    let ca = cover_alpha as f64 / seeds as f64;
    let cr = cover_rate as f64 / seeds as f64;
    println!(
        "coverage of the 95% intervals over {seeds} seeds: growth {ca:.3}, spiral rate {cr:.3}"
    );
    assert!((0.88..=0.995).contains(&ca), "growth-rate coverage {ca}");
    assert!((0.88..=0.995).contains(&cr), "spiral-rate coverage {cr}");
}

#[test]
fn increasing_spiral_warns_well_before_the_alert_amplitude() {
    // From 10 um around a 40 um fixed point, noise 2 um; (e-folding, period) in min.
    for (efold_min, period_min, against) in
        [(30.0, 40.0, true), (60.0, 20.0, false), (120.0, 90.0, true)]
    {
        let mut sp = Spiral::new(1.0 / (efold_min * 60.0), period_min * 60.0, against);
        sp.x0 = vec![Complex64::new(40.0, 0.0), Complex64::new(0.0, -35.0)];
        sp.b0 = vec![
            Complex64::from_polar(10.0, 1.0),
            Complex64::from_polar(8.0, -0.5),
        ];
        sp.noise = 2.0;
        sp.duration_s = 3.0 * efold_min * 60.0 + 3600.0;
        let samples = sp.samples(7);
        let mut mon = monitor(2);
        let events = run(&mut mon, &samples, |_, _| {});
        let crossing = samples
            .iter()
            .find(|(t, _)| (0..2).any(|p| sp.truth(p, *t).norm() >= 165.0))
            .map(|(t, _)| *t)
            .expect("the spiral crosses the alert amplitude");
        let warning = events
            .iter()
            .find(|e| e.level >= Level::Warning && e.kind == EventKind::Spiral)
            .expect("a warning");
        let t_warn = (warning.stamp_ns - T0) as f64 / 1e9;
        let lead = crossing - t_warn;
        println!(
            "lead time (e-folding {efold_min} min, period {period_min} min): warning at {:.1} min, alert amplitude crossed at {:.1} min: {:.1} min ahead",
            t_warn / 60.0,
            crossing / 60.0,
            lead / 60.0
        );
        assert!(lead >= 30.0 * 60.0, "lead time only {lead} s");
        let m = warning.measured.as_ref().unwrap();
        assert!(m.growth_rate_ci95[0] > 0.0);
        // An alarm follows (danger projected within the horizon) before the alert
        // amplitude is reached, and is latched.
        let alarm = events
            .iter()
            .find(|e| e.level == Level::Alarm)
            .expect("an alarm");
        assert!(alarm.time_to_danger_s.is_some());
        assert!(alarm.stamp_ns - T0 < (crossing * 1e9) as i64);
        assert_eq!(mon.status("m1").unwrap().level, Level::Alarm);
    }
}

#[test]
fn decreasing_spirals_and_constant_vectors_never_exceed_watch() {
    for seed in 0..4 {
        let mut sp = Spiral::new(-1.0 / 2400.0, 1800.0 + 600.0 * seed as f64, seed % 2 == 0);
        sp.duration_s = 6.0 * 3600.0;
        let ev = run(&mut monitor(2), &sp.samples(seed), |_, _| {});
        assert!(max_level(&ev) <= Level::Watch, "decreasing, seed {seed}");

        let mut flat = sp.clone();
        flat.b0 = vec![Complex64::new(0.0, 0.0); 2];
        flat.noise = 2.0;
        let ev = run(&mut monitor(2), &flat.samples(50 + seed), |_, _| {});
        assert!(max_level(&ev) <= Level::Watch, "constant, seed {seed}");
    }
}

#[test]
fn run_up_through_a_resonance_raises_nothing() {
    // Single-mode unbalance response, critical at 1800 rpm, 3% damping: the phase
    // swings by ~180 degrees during a 30 min run-up to 3000 rpm, then 2 h steady.
    let mut rng = StdRng::seed_from_u64(3);
    let n = Normal::new(0.0, 1.0).unwrap();
    let mut samples = Vec::new();
    let mut t = 0.0;
    while t <= 3.0 * 3600.0 {
        let speed = if t < 1800.0 {
            300.0 + 2700.0 * t / 1800.0
        } else {
            3000.0
        };
        let r = speed / 1800.0;
        let resp = Complex64::new(40.0 * r * r, 0.0) / Complex64::new(1.0 - r * r, 2.0 * 0.03 * r);
        for p in 0..2 {
            let x = resp * Complex64::from_polar(1.0, p as f64 * 1.2)
                + Complex64::new(n.sample(&mut rng), n.sample(&mut rng));
            samples.push((t, vec1x("m1", &format!("P{p}"), t, speed, x)));
        }
        t += 2.0;
    }
    let mut mon = monitor(2);
    let events = run(&mut mon, &samples, |_, _| {});
    let raised: Vec<&Event> = events
        .iter()
        .filter(|e| e.kind != EventKind::DataQuality)
        .collect();
    assert!(
        raised.is_empty(),
        "raised: {:?}",
        raised.first().map(|e| &e.message)
    );
    assert!(mon.counters().machines["m1"].segments > 10);
}

fn final_measured(sp: &Spiral, samples: &[(f64, Sample)]) -> (f64, f64, Direction) {
    let mut mon = monitor(2);
    run(&mut mon, samples, |_, _| {});
    let _ = sp;
    let me = mon.status("m1").unwrap().measured.unwrap();
    (
        me.growth_rate_per_s,
        me.spiral_period_s.unwrap(),
        me.direction.unwrap(),
    )
}

#[test]
fn outliers_gaps_duplicates_and_jitter_stay_within_tolerance() {
    let mut sp = Spiral::new(1.0 / 4000.0, 2400.0, true);
    sp.duration_s = 5400.0;
    let clean = sp.samples(11);
    let period = 2400.0;
    let check = |name: &str, samples: &[(f64, Sample)]| {
        let (a, p, d) = final_measured(&sp, samples);
        println!(
            "{name}: growth {a:.3e} (true {:.3e}), period {p:.0} s (true {period})",
            sp.s.re
        );
        assert!((a - sp.s.re).abs() <= 0.2 * sp.s.re, "{name}: growth {a}");
        assert!((p - period).abs() <= 0.05 * period, "{name}: period {p}");
        assert_eq!(d, Direction::AgainstRotation, "{name}");
    };
    check("clean", &clean);

    let mut rng = StdRng::seed_from_u64(99);
    // 2% outliers: random vectors up to 4x the signal.
    let outliers: Vec<(f64, Sample)> = clean
        .iter()
        .map(|(t, s)| {
            let mut s = s.clone();
            if rng.random::<f64>() < 0.02
                && let Sample::Vector(v) = &mut s
            {
                v.amplitude_um_pp = rng.random_range(0.0..400.0);
                v.phase_lag_deg = rng.random_range(0.0..360.0);
            }
            (*t, s)
        })
        .collect();
    check("2% outliers", &outliers);

    // A 20-minute gap in the middle.
    let gap: Vec<(f64, Sample)> = clean
        .iter()
        .filter(|(t, _)| !(2400.0..3600.0).contains(t))
        .cloned()
        .collect();
    check("20-min gap", &gap);

    // Every tenth sample delivered twice.
    let mut dup = Vec::new();
    for (i, x) in clean.iter().enumerate() {
        dup.push(x.clone());
        if i % 10 == 0 {
            dup.push(x.clone());
        }
    }
    let mut mon = monitor(2);
    run(&mut mon, &dup, |_, _| {});
    assert!(mon.counters().rejected_by_reason["duplicate"] > 100);
    check("duplicates", &dup);

    // Stamps jittered by up to +-1.5 s (some arrive out of order).
    let jitter: Vec<(f64, Sample)> = clean
        .iter()
        .map(|(t, s)| {
            let mut s = s.clone();
            if let Sample::Vector(v) = &mut s {
                v.stamp_ns += (rng.random_range(-1.5..1.5) * 1e9) as i64;
            }
            (*t, s)
        })
        .collect();
    check("jittered stamps", &jitter);
}

#[test]
fn snapshot_restore_mid_spiral_gives_the_same_events() {
    let mut sp = Spiral::new(1.0 / 3600.0, 2400.0, false);
    sp.x0 = vec![Complex64::new(40.0, 0.0), Complex64::new(0.0, -35.0)];
    sp.b0 = vec![
        Complex64::from_polar(10.0, 1.0),
        Complex64::from_polar(8.0, -0.5),
    ];
    sp.duration_s = 3.0 * 3600.0;
    let samples = sp.samples(5);
    let mut full = monitor(2);
    let all = run(&mut full, &samples, |_, _| {});
    assert!(max_level(&all) >= Level::Warning);

    // Split between the first and the last event, in the middle of the spiral.
    let split = split_between(&all, &samples);
    let mut first = monitor(2);
    let before = run(&mut first, &samples[..split], |_, _| {});
    let json = serde_json::to_string(&first.snapshot()).unwrap();
    drop(first);
    let snap: MonitorSnapshot = serde_json::from_str(&json).unwrap();
    let mut second = Monitor::restore(
        MonitorConfig::new(vec![machine_cfg(2)]).unwrap(),
        HashMap::new(),
        snap,
    )
    .unwrap();
    let after = run(&mut second, &samples[split..], |_, _| {});
    let joined: Vec<String> = before
        .iter()
        .chain(after.iter())
        .map(|e| serde_json::to_string(e).unwrap())
        .collect();
    let reference: Vec<String> = all
        .iter()
        .map(|e| serde_json::to_string(e).unwrap())
        .collect();
    assert!(!after.is_empty(), "events after the restore");
    assert_eq!(joined, reference);
    assert_eq!(second.counters(), full.counters());
}

#[test]
fn same_input_gives_byte_identical_events() {
    let mut sp = Spiral::new(1.0 / 1800.0, 2400.0, true);
    sp.duration_s = 2.0 * 3600.0;
    let samples = sp.samples(21);
    let a: Vec<String> = run(&mut monitor(2), &samples, |_, _| {})
        .iter()
        .map(|e| serde_json::to_string(e).unwrap())
        .collect();
    let b: Vec<String> = run(&mut monitor(2), &samples, |_, _| {})
        .iter()
        .map(|e| serde_json::to_string(e).unwrap())
        .collect();
    assert!(!a.is_empty());
    assert_eq!(a, b);
}

/// A stand-in rotor model: two candidates with fixed isotropic receptances `h`, the
/// first-order forms of PHYSICS.md §3/§6 (alpha = -q + p Omega Re h,
/// nu - Omega = p Omega Im h).
struct FakeModel {
    cands: Vec<(String, Complex64, f64, f64)>, // name, h, p, q (at 45 degC)
    q_per_degc: f64,
}

impl FakeModel {
    fn s_of(&self, i: usize, speed_rpm: f64, oil: Option<f64>) -> (f64, f64) {
        let (_, h, p, q) = &self.cands[i];
        let om = rpm_to_rad_s(speed_rpm);
        let q = q + self.q_per_degc * (oil.unwrap_or(45.0) - 45.0);
        (-q + p * om * h.re, p * om * h.im)
    }
}

impl Predictor for FakeModel {
    fn candidates(&self) -> Vec<String> {
        self.cands.iter().map(|c| c.0.clone()).collect()
    }
    fn predict(
        &mut self,
        speed_rpm: f64,
        oil: Option<f64>,
    ) -> Result<Vec<CandidatePrediction>, PredictError> {
        let om = rpm_to_rad_s(speed_rpm);
        Ok((0..self.cands.len())
            .map(|i| {
                let (a, rate) = self.s_of(i, speed_rpm, oil);
                let (name, h, p, q) = &self.cands[i];
                CandidatePrediction {
                    hot_spot: name.clone(),
                    law: HeatLaw::Displacement,
                    alpha_per_s: a,
                    nu_rad_s: om + rate,
                    speed_rad_s: om,
                    oil_inlet_c: oil,
                    p: *p,
                    q_per_s: *q,
                    threshold_p_over_q: (h.re > 0.0).then(|| 1.0 / (om * h.re)),
                }
            })
            .collect())
    }
    fn identify(
        &mut self,
        hot_spot: &str,
        speed_rpm: f64,
        _oil: Option<f64>,
        s: Complex64,
    ) -> Result<Identified, PredictError> {
        let (_, h, _, _) = self
            .cands
            .iter()
            .find(|c| c.0 == hot_spot)
            .ok_or_else(|| PredictError::UnknownHotSpot(format!("no hot spot {hot_spot}")))?;
        let om = rpm_to_rad_s(speed_rpm);
        let p = s.im / (om * h.im);
        let q = p * om * h.re - s.re;
        let thr = (h.re > 0.0).then(|| 1.0 / (om * h.re));
        Ok(Identified {
            hot_spot: hot_spot.into(),
            p,
            q_per_s: q,
            threshold_p_over_q: thr,
            margin: thr.map(|t| 1.0 - (p / q) / t),
        })
    }
}

fn fake_model() -> FakeModel {
    // At 3000 rpm and 45 degC: B8 grows (alpha 3.3e-4 1/s, period 72 min against
    // rotation), the sliprings decay (period 8 min); 1/q of 20 and 8 min.
    FakeModel {
        cands: vec![
            (
                "B8-journal".into(),
                Complex64::new(2.0e-3, -2.5e-3),
                1.86e-3,
                1.0 / 1200.0,
            ),
            (
                "sliprings".into(),
                Complex64::new(-1.0e-3, 2.0e-3),
                2.0e-2,
                1.0 / 480.0,
            ),
        ],
        q_per_degc: 1.0e-4,
    }
}

/// Two hours of the spiral `model` predicts for its B8 candidate at 45 degC on m1
/// (after an oil inlet reading of 45 degC), noise seed 8.
fn fake_model_spiral(model: &FakeModel) -> Vec<(f64, Sample)> {
    let (alpha, rate) = model.s_of(0, 3000.0, Some(45.0));
    let mut sp = Spiral::new(alpha, TAU / rate.abs(), rate < 0.0);
    sp.duration_s = 2.0 * 3600.0;
    let mut samples = vec![(
        0.0,
        Sample::Oil(OilState {
            stamp_ns: T0,
            machine: "m1".into(),
            bearing: "B8".into(),
            inlet_temperature_c: 45.0,
            flow_l_min: f64::NAN,
        }),
    )];
    samples.extend(sp.samples(8));
    samples
}

/// Machine m1 (two probes) with the fake model and its oil on bearing B8.
fn fake_model_machine() -> MachineConfig {
    let mut cfg = machine_cfg(2);
    cfg.model = Some("../models/fake.toml".into());
    cfg.oil_bearing = Some("B8".into());
    cfg
}

#[test]
fn model_comparison_attributes_the_spiral_and_identifies_p_q() {
    let model = fake_model();
    let (alpha, _) = model.s_of(0, 3000.0, Some(45.0));
    assert!(alpha > 0.0, "the B8 candidate grows at 45 degC: {alpha}");
    let samples = fake_model_spiral(&model);
    let cfg = fake_model_machine();
    let mut preds: HashMap<String, Box<dyn Predictor>> = HashMap::new();
    preds.insert("m1".into(), Box::new(fake_model()));
    let mut mon = Monitor::new(MonitorConfig::new(vec![cfg]).unwrap(), preds);
    let events = run(&mut mon, &samples, |_, _| {});

    // The advisory is announced at once, and raises watch after the on-delay.
    let first = events
        .iter()
        .find(|e| e.kind == EventKind::ModelAdvisory)
        .expect("model advisory: the model predicts growth at 45 degC");
    assert!(first.message.contains("B8-journal"), "{}", first.message);
    let adv = events
        .iter()
        .find(|e| e.kind == EventKind::ModelAdvisory && e.level == Level::Watch)
        .expect("watch from the model advisory");
    assert_eq!(adv.predicted.len(), 2);
    assert_eq!(adv.predicted[0].oil_inlet_temperature_c, Some(45.0));

    let st = mon.status("m1").unwrap();
    assert_eq!(st.best_candidate.as_deref(), Some("B8-journal"));
    let id = st.identified.expect("identified p, q");
    let (_, _, p_true, q_true) = model.cands[0].clone();
    println!(
        "identified p = {:.4e} (true {p_true:.4e}), q = {:.4e} (true {q_true:.4e}), margin {:?}",
        id.p, id.q_per_s, id.margin
    );
    assert!((id.p - p_true).abs() <= 0.1 * p_true);
    assert!((id.q_per_s - q_true).abs() <= 0.1 * q_true);
    assert!(id.margin.unwrap() < 0.0, "growing spiral: negative margin");

    let warn = events
        .iter()
        .find(|e| e.level >= Level::Warning)
        .expect("warning");
    let details = warn.spiral().expect("spiral details");
    assert_eq!(details.best_candidate.as_deref(), Some("B8-journal"));
    assert!(details.identified.is_some());
    assert_eq!(warn.predicted.len(), 2);
    // Required JSON fields of INTERFACES.md.
    let v = serde_json::to_value(warn).unwrap();
    for f in [
        "stamp_ns",
        "machine",
        "level",
        "previous_level",
        "kind",
        "probes",
        "measured",
        "predicted",
        "time_to_danger_s",
        "message",
    ] {
        assert!(v.get(f).is_some(), "field {f}");
    }
}

#[test]
fn oil_step_starts_a_new_segment_and_moves_the_prediction() {
    let mut cfg = machine_cfg(2);
    cfg.model = Some("m.toml".into());
    cfg.oil_bearing = Some("B8".into());
    let mut preds: HashMap<String, Box<dyn Predictor>> = HashMap::new();
    preds.insert("m1".into(), Box::new(fake_model()));
    let mut mon = Monitor::new(MonitorConfig::new(vec![cfg]).unwrap(), preds);
    let mut out = Vec::new();
    let oil = |t: f64, c: f64| {
        Sample::Oil(OilState {
            stamp_ns: T0 + (t * 1e9) as i64,
            machine: "m1".into(),
            bearing: "B8".into(),
            inlet_temperature_c: c,
            flow_l_min: 120.0,
        })
    };
    mon.ingest(&oil(0.0, 45.0), &mut out);
    for k in 0..200 {
        let t = k as f64 * 5.0;
        if k == 100 {
            // +10 degC: q rises by 1e-3 1/s, the B8 candidate becomes stable.
            mon.ingest(&oil(t, 55.0), &mut out);
        }
        mon.ingest(
            &vec1x("m1", "P0", t, 3000.0, Complex64::new(50.0, 0.0)),
            &mut out,
        );
    }
    assert_eq!(mon.counters().machines["m1"].segments, 2);
    let st = mon.status("m1").unwrap();
    assert_eq!(st.oil_inlet_temperature_c, Some(55.0));
    assert!(st.predicted.iter().all(|p| p.alpha_per_s < 0.0));
    assert!(!st.model_advisory);
    let advisories: Vec<&Event> = out
        .iter()
        .filter(|e| e.kind == EventKind::ModelAdvisory && e.reason() == EventReason::Advisory)
        .collect();
    assert_eq!(advisories.len(), 2, "raised at 45 degC, cleared at 55 degC");
    assert!(advisories[1].message.contains("no longer"));
}

#[test]
fn bad_input_is_counted_and_reported_never_fatal() {
    let mut mon = monitor(2);
    let mut out = Vec::new();
    let good = vec1x("m1", "P0", 0.0, 3000.0, Complex64::new(50.0, 0.0));
    mon.ingest(&good, &mut out);
    let mut nan = good.clone();
    if let Sample::Vector(v) = &mut nan {
        v.stamp_ns += SEC;
        v.amplitude_um_pp = f64::NAN;
    }
    mon.ingest(&nan, &mut out);
    mon.ingest(
        &vec1x("m1", "Q9", 1.0, 3000.0, Complex64::new(5.0, 0.0)),
        &mut out,
    );
    mon.ingest(
        &vec1x("m2", "P0", 1.0, 3000.0, Complex64::new(5.0, 0.0)),
        &mut out,
    );
    mon.ingest(
        &vec1x("m1", "P0", 2.0, 3000.0, Complex64::new(1e6, 0.0)),
        &mut out,
    );
    mon.reject(
        T0 + 3 * SEC,
        Some("m1"),
        Some("P1"),
        RejectReason::Malformed,
        "bad JSON: expected value at line 1",
        &mut out,
    );
    mon.reject(
        T0 + 3 * SEC,
        None,
        None,
        RejectReason::UnsupportedEncoding,
        "\"image/png\" (expected application/json or application/cdr)",
        &mut out,
    );
    let c = mon.counters();
    assert_eq!(c.accepted, 1);
    assert_eq!(c.rejected, 6);
    for key in [
        "non_finite",
        "unknown_probe",
        "unknown_machine",
        "out_of_range",
        "malformed",
        "unsupported_encoding",
    ] {
        assert_eq!(
            c.rejected_by_reason.get(key),
            Some(&1),
            "{key}: {:?}",
            c.rejected_by_reason
        );
    }
    assert_eq!(c.machines["m1"].rejected, 4);
    let dq: Vec<&Event> = out
        .iter()
        .filter(|e| e.kind == EventKind::DataQuality)
        .collect();
    assert_eq!(dq.len(), 6);
    assert!(
        dq.iter()
            .all(|e| e.message.ends_with('.') && !e.message.contains('\n'))
    );
    assert!(dq[1].message.contains("Q9"), "{}", dq[1].message);
    assert!(dq[2].message.contains("m2"), "{}", dq[2].message);
    // Rate limit: the same reason again within 10 min gives no second event.
    mon.reject(
        T0 + 4 * SEC,
        Some("m1"),
        Some("P1"),
        RejectReason::Malformed,
        "bad JSON: again",
        &mut out,
    );
    assert_eq!(out.len(), 6);
    assert_eq!(mon.counters().rejected_by_reason["malformed"], 2);
}

#[test]
fn stale_probes_are_reported_by_tick_and_resume() {
    let mut mon = monitor(2);
    let mut out = Vec::new();
    for k in 0..10 {
        let t = k as f64;
        mon.ingest(
            &vec1x("m1", "P0", t, 3000.0, Complex64::new(50.0, 0.0)),
            &mut out,
        );
    }
    mon.tick(T0 + 200 * SEC, &mut out);
    let stale: Vec<&Event> = out
        .iter()
        .filter(|e| e.kind == EventKind::DataQuality)
        .collect();
    assert_eq!(stale.len(), 2, "both probes stale (P1 never reported)");
    assert!(mon.status("m1").unwrap().probes.iter().all(|p| p.stale));
    mon.tick(T0 + 300 * SEC, &mut out);
    assert_eq!(out.len(), 2, "reported once");
    mon.ingest(
        &vec1x("m1", "P0", 301.0, 3000.0, Complex64::new(50.0, 0.0)),
        &mut out,
    );
    assert!(out.last().unwrap().message.contains("again"));
    assert!(!mon.status("m1").unwrap().probes[0].stale);
}

#[test]
fn unconfigured_machines_are_monitored_model_free() {
    let mut sp = Spiral::new(1.0 / 1800.0, 2400.0, true);
    sp.x0 = vec![Complex64::new(40.0, 0.0), Complex64::new(0.0, -35.0)];
    sp.b0 = vec![
        Complex64::from_polar(10.0, 1.0),
        Complex64::from_polar(8.0, -0.5),
    ];
    sp.duration_s = 2.0 * 3600.0;
    let mut mon = Monitor::new(MonitorConfig::default(), HashMap::new());
    let events = run(&mut mon, &sp.samples(4), |_, _| {});
    let st = mon.status("m1").unwrap();
    assert!(st.unconfigured && st.model_free);
    assert_eq!(st.danger_um_pp, 240.0);
    assert_eq!(st.probes.len(), 2);
    let w = events
        .iter()
        .find(|e| e.level >= Level::Warning)
        .expect("warning");
    assert!(w.predicted.is_empty());
    assert_eq!(w.probes, vec!["P0".to_string(), "P1".to_string()]);
}

#[test]
fn alarm_is_latched_until_acknowledged() {
    let mut sp = Spiral::new(1.0 / 1500.0, 2400.0, true);
    sp.x0 = vec![Complex64::new(40.0, 0.0), Complex64::new(0.0, -35.0)];
    sp.b0 = vec![
        Complex64::from_polar(10.0, 1.0),
        Complex64::from_polar(8.0, -0.5),
    ];
    sp.duration_s = 3.0 * 3600.0;
    let mut samples = sp.samples(9);
    // Then the machine trips: speed falls to zero (no fit), vector small.
    let t_end = sp.duration_s;
    for k in 1..=400 {
        let t = t_end + k as f64 * 5.0;
        for p in 0..2 {
            samples.push((
                t,
                vec1x("m1", &format!("P{p}"), t, 0.0, Complex64::new(5.0, 0.0)),
            ));
        }
    }
    let mut mon = monitor(2);
    let events = run(&mut mon, &samples, |_, _| {});
    assert_eq!(max_level(&events), Level::Alarm);
    let st = mon.status("m1").unwrap();
    assert_eq!(st.level, Level::Alarm, "latched after the trip");
    assert_eq!(st.condition, Level::Normal);
    let mut out = Vec::new();
    let t_ack = T0 + ((t_end + 2001.0) * 1e9) as i64;
    mon.acknowledge("m1", t_ack, &mut out);
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].previous_level, Level::Alarm);
    assert_eq!(out[0].level, Level::Normal);
    assert_eq!(mon.status("m1").unwrap().level, Level::Normal);
}

#[test]
fn tg9_machine_file_is_valid() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/machines/tg9.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let cfg = MachineConfig::from_toml_str(&text, path).unwrap();
    assert_eq!(cfg.machine, "tg1");
    assert_eq!(cfg.probes.len(), 18);
    assert_eq!(cfg.probes[14].id, "B8X");
    assert_eq!(cfg.probes[14].bearing.as_deref(), Some("B8"));
    assert_eq!(cfg.probes[15].angle_deg, 135.0);
    assert_eq!((cfg.alert(), cfg.danger()), (165.0, 240.0));
    assert_eq!(cfg.hot_spots, vec!["B8-journal", "sliprings"]);
    assert_eq!(
        cfg.model.as_deref(),
        Some(std::path::Path::new("../models/tg9.toml"))
    );
}

/// The acceptance test with the real model: with `config/models/tg9.toml`, a spiral
/// made from the model's own thermal eigenvalue of the B8 journal at 3000 rpm and
/// 40 degC (where it grows) is attributed to that candidate, and identify() returns
/// the model's p and q within 10%.
#[test]
fn tg9_spiral_from_the_models_eigenvalue_is_attributed_and_identified() {
    use spiralwatch::model::RotorModel;
    use spiralwatch::solve::ModelPredictor;

    let root = env!("CARGO_MANIFEST_DIR");
    let machine_path = format!("{root}/config/machines/tg9.toml");
    let cfg = MachineConfig::from_toml_str(
        &std::fs::read_to_string(&machine_path).unwrap(),
        &machine_path,
    )
    .unwrap();
    let model_path = std::path::Path::new(&machine_path)
        .parent()
        .unwrap()
        .join(cfg.model.as_ref().unwrap());
    let model = RotorModel::load(&model_path).unwrap();
    let oil = 40.0;
    let mut truth_model = ModelPredictor::new(model.clone(), &cfg.hot_spots).unwrap();
    let preds = truth_model.predict(3000.0, Some(oil)).unwrap();
    let b8 = preds
        .iter()
        .find(|c| c.hot_spot == "B8-journal")
        .unwrap()
        .clone();
    let s = b8.phasor_exponent();
    println!(
        "tg9 B8-journal at 3000 rpm, {oil} degC: alpha {:.3e} 1/s, period {:.2} h, p {:.4e}, q {:.4e}",
        s.re,
        TAU / s.im.abs() / 3600.0,
        b8.p,
        b8.q_per_s
    );
    assert!(s.re > 0.0);

    // 1X vectors of four probes at B7 and B8, 3 h of the spiral, 1.5 um noise.
    let probes = ["B7X", "B7Y", "B8X", "B8Y"];
    let mut rng = StdRng::seed_from_u64(40);
    let n = Normal::new(0.0, 1.5).unwrap();
    let mut samples = vec![Sample::Oil(OilState {
        stamp_ns: T0,
        machine: "tg1".into(),
        bearing: "B8".into(),
        inlet_temperature_c: oil,
        flow_l_min: f64::NAN,
    })];
    let mut t = 0.0;
    while t <= 3.0 * 3600.0 {
        for (i, p) in probes.iter().enumerate() {
            let x0 = Complex64::from_polar(35.0 + 5.0 * i as f64, 0.7 * i as f64);
            let b = Complex64::from_polar(6.0 + 2.0 * i as f64, 1.1 + 0.5 * i as f64);
            let x = x0 + b * (s * t).exp() + Complex64::new(n.sample(&mut rng), n.sample(&mut rng));
            let mut v = vec1x("tg1", p, t, 3000.0, x);
            if let Sample::Vector(v) = &mut v {
                v.speed_rpm = 3000.0 + rng.random_range(-2.0..2.0);
            }
            samples.push(v);
        }
        t += 5.0;
    }
    let mut predictors: HashMap<String, Box<dyn Predictor>> = HashMap::new();
    predictors.insert(
        "tg1".into(),
        Box::new(ModelPredictor::new(model, &cfg.hot_spots).unwrap()),
    );
    let mut mon = Monitor::new(MonitorConfig::new(vec![cfg]).unwrap(), predictors);
    let mut events = Vec::new();
    for smp in &samples {
        mon.ingest(smp, &mut events);
    }
    let st = mon.status("tg1").unwrap();
    assert_eq!(st.best_candidate.as_deref(), Some("B8-journal"));
    let id = st.identified.expect("identified");
    println!(
        "identified p {:.4e} (model {:.4e}), q {:.4e} (model {:.4e}), margin {:?}",
        id.p, b8.p, id.q_per_s, b8.q_per_s, id.margin
    );
    assert!((id.p - b8.p).abs() <= 0.1 * b8.p.abs());
    assert!((id.q_per_s - b8.q_per_s).abs() <= 0.1 * b8.q_per_s);
    assert!(
        id.margin.is_some_and(|m| m < 0.0),
        "past the threshold at 40 degC"
    );
    let warn = events
        .iter()
        .find(|e| e.kind == EventKind::Spiral && e.level >= Level::Warning)
        .expect("a warning");
    assert_eq!(warn.predicted.len(), 2);
    assert!(warn.predicted.iter().any(|p| p.hot_spot == "sliprings"));
    assert_eq!(
        warn.spiral().and_then(|d| d.best_candidate.as_deref()),
        Some("B8-journal")
    );
}

#[test]
fn a_backward_clock_jump_restarts_instead_of_stalling() {
    let mut mon = monitor(1);
    let mut out = Vec::new();
    for k in 0..100 {
        let t = 7200.0 + k as f64;
        mon.ingest(
            &vec1x("m1", "P0", t, 3000.0, Complex64::new(50.0, 0.0)),
            &mut out,
        );
    }
    // The source's clock is set back by two hours and stays there.
    for k in 0..100 {
        let t = k as f64;
        mon.ingest(
            &vec1x("m1", "P0", t, 3000.0, Complex64::new(50.0, 0.0)),
            &mut out,
        );
    }
    let c = &mon.counters().machines["m1"];
    assert_eq!(c.rejected_by_reason["out_of_order"], 29);
    assert_eq!(c.accepted, 171);
    let jump: Vec<&Event> = out
        .iter()
        .filter(|e| e.reason() == EventReason::ClockJump)
        .collect();
    assert_eq!(jump.len(), 1);
    assert!(
        jump[0].message.contains("jumped back"),
        "{}",
        jump[0].message
    );
    assert_eq!(
        mon.status("m1").unwrap().probes[0].last_stamp_ns,
        Some(T0 + 99 * SEC)
    );
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
    /// Arbitrary values and stamps never panic, and every sample is either accepted
    /// or rejected with a reason.
    #[test]
    fn arbitrary_samples_never_panic(
        wild in proptest::bool::ANY,
        rows in proptest::collection::vec(
            (proptest::num::i64::ANY, proptest::num::f64::ANY, proptest::num::f64::ANY, proptest::num::f64::ANY, 0usize..4, proptest::bool::ANY),
            1..300,
        )
    ) {
        let mut mon = Monitor::new(
            MonitorConfig { accept_unconfigured: true, ..MonitorConfig::new(vec![machine_cfg(2)]).unwrap() },
            HashMap::new(),
        );
        let mut out = Vec::new();
        for (dt, speed, amp, lag, probe, oil) in &rows {
            // Mostly a plausible time line; sometimes any i64 at all.
            let stamp = if wild { *dt } else { T0 + (dt % 5_000).abs() * SEC };
            let s = if *oil {
                Sample::Oil(OilState {
                    stamp_ns: stamp,
                    machine: ["m1", "mx"][probe % 2].into(),
                    bearing: "B8".into(),
                    inlet_temperature_c: *amp,
                    flow_l_min: *lag,
                })
            } else {
                Sample::Vector(Vector1X {
                    stamp_ns: stamp,
                    machine: ["m1", "mx"][probe / 2].into(),
                    probe: format!("P{probe}"),
                    speed_rpm: *speed,
                    amplitude_um_pp: *amp,
                    phase_lag_deg: *lag,
                })
            };
            mon.ingest(&s, &mut out);
            mon.tick(stamp, &mut out);
        }
        let c = mon.counters();
        proptest::prop_assert_eq!(c.accepted + c.rejected, rows.len() as u64);
        let snap = serde_json::to_string(&mon.snapshot()).unwrap();
        let back: MonitorSnapshot = serde_json::from_str(&snap).unwrap();
        let cfg = MonitorConfig { accept_unconfigured: true, ..MonitorConfig::new(vec![machine_cfg(2)]).unwrap() };
        proptest::prop_assert!(Monitor::restore(cfg, HashMap::new(), back).is_ok());
    }
}

#[test]
fn restore_follows_a_reloaded_configuration() {
    let mut sp = Spiral::new(1.0 / 3600.0, 2400.0, true);
    sp.duration_s = 1800.0;
    let mut mon = monitor(2);
    run(&mut mon, &sp.samples(2), |_, _| {});
    let held = mon.status("m1").unwrap().probes[0].samples;
    assert!(held > 300);
    let snap: MonitorSnapshot =
        serde_json::from_str(&serde_json::to_string(&mon.snapshot()).unwrap()).unwrap();
    // P1 removed from the machine file; P0 keeps its history.
    let restored = Monitor::restore(
        MonitorConfig::new(vec![machine_cfg(1)]).unwrap(),
        HashMap::new(),
        snap.clone(),
    )
    .unwrap();
    let st = restored.status("m1").unwrap();
    assert_eq!(st.probes.len(), 1);
    assert_eq!(st.probes[0].samples, held);
    // A machine no longer configured is dropped (unconfigured machines refused).
    let other = {
        let mut c = machine_cfg(1);
        c.machine = "m9".into();
        c
    };
    let restored = Monitor::restore(
        MonitorConfig::new(vec![other]).unwrap(),
        HashMap::new(),
        snap.clone(),
    )
    .unwrap();
    assert!(restored.status("m1").is_none());
    // A snapshot of another version is refused with a sentence.
    let mut bad = snap;
    bad.version = 99;
    let e = Monitor::restore(
        MonitorConfig::new(vec![machine_cfg(2)]).unwrap(),
        HashMap::new(),
        bad,
    )
    .err()
    .unwrap();
    assert!(e.to_string().contains("version 99"), "{e}");
}

#[test]
fn probes_of_unequal_noise_are_weighted_by_their_own_noise() {
    // P1 is ten times noisier than P0: the joint fit must still meet the tolerances
    // and its interval must stay honest (cover the truth).
    let mut covered = 0;
    let runs = 40;
    for seed in 0..runs {
        let mut sp = Spiral::new(1.0 / 3000.0, 1800.0, true);
        sp.duration_s = 1500.0;
        sp.dt_s = 10.0;
        sp.noise = 1.0;
        let mut samples = sp.samples(300 + seed);
        let mut rng = StdRng::seed_from_u64(seed);
        let n = Normal::new(0.0, 10.0).unwrap();
        for (t, s) in samples.iter_mut() {
            if let Sample::Vector(v) = s
                && v.probe == "P1"
            {
                let x = sp.truth(1, *t) + Complex64::new(n.sample(&mut rng), n.sample(&mut rng));
                v.amplitude_um_pp = x.norm();
                v.phase_lag_deg = -x.arg().to_degrees();
            }
        }
        let mut mon = monitor(2);
        run(&mut mon, &samples, |_, _| {});
        let me = mon.status("m1").unwrap().measured.unwrap();
        let [lo, hi] = me.growth_rate_ci95;
        if lo <= sp.s.re && sp.s.re <= hi {
            covered += 1;
        }
        assert!(
            (me.growth_rate_per_s - sp.s.re).abs() <= 0.2 * sp.s.re,
            "seed {seed}"
        );
    }
    let c = covered as f64 / runs as f64;
    println!("coverage with unequal probe noise: {c:.3}");
    assert!(c >= 0.85, "coverage {c}");
}

#[test]
fn live_trends_are_the_fit_window_in_time_order() {
    // One probe at 1 Hz for 3 h with a 2 h fit window (the default): the trend the live
    // report draws covers the window, oldest bin first, and follows the vector.
    let mut mon = monitor(1);
    let mut events = Vec::new();
    let x = |t: f64| Complex64::from_polar(40.0 + t / 720.0, -t / 3600.0);
    let n = 3 * 3600;
    for k in 0..n {
        let t = k as f64;
        mon.ingest(&vec1x("m1", "P0", t, 3000.0, x(t)), &mut events);
    }
    assert!(mon.trends("nope").is_empty());
    let trends = mon.trends("m1");
    assert_eq!(trends.len(), 1);
    let tr = &trends[0];
    assert_eq!(tr.probe, "P0");
    assert!((tr.speed_rpm - 3000.0).abs() < 1e-9);
    let bins = &tr.bins;
    assert!(bins.len() >= 8, "{} bins", bins.len());
    assert!(bins.windows(2).all(|w| w[0].stamp_ns < w[1].stamp_ns));
    let last = T0 + (n as i64 - 1) * 1_000_000_000;
    let first_s = (last - bins[0].stamp_ns) as f64 / 1e9;
    assert!(
        (6000.0..=8000.0).contains(&first_s),
        "oldest bin {first_s} s back, the window is 7200 s"
    );
    assert!((last - bins.last().unwrap().stamp_ns) as f64 / 1e9 < 60.0);
    let samples: u64 = bins.iter().map(|b| b.samples as u64).sum();
    assert!(
        (6000..=8000).contains(&samples),
        "{samples} samples in the bins"
    );
    // Each bin's mean phasor is the vector at (about) its mean time.
    for b in bins {
        let t = (b.stamp_ns - T0) as f64 / 1e9;
        assert!(
            (b.x_um_pp - x(t)).norm() < 0.5,
            "bin at {t} s: {}",
            b.x_um_pp
        );
    }
}

#[test]
fn learnt_probes_are_counted_and_listed_as_inputs() {
    let mut cfg = MonitorConfig::new(vec![machine_cfg(1)]).unwrap();
    cfg.accept_unconfigured = true;
    let mut mon = Monitor::new(cfg, HashMap::new());
    assert_eq!(mon.learnt_probes(), 0);
    assert_eq!(
        mon.vector_inputs(),
        vec![("m1".to_string(), "P0".to_string())]
    );
    let mut events = Vec::new();
    let x = Complex64::new(30.0, 10.0);
    for k in 0..3 {
        for p in ["A", "B"] {
            mon.ingest(&vec1x("m9", p, k as f64, 3000.0, x), &mut events);
        }
        mon.ingest(&vec1x("m1", "P0", k as f64, 3000.0, x), &mut events);
    }
    // A configured machine's unknown probe is rejected, not learnt.
    mon.ingest(&vec1x("m1", "Q", 5.0, 3000.0, x), &mut events);
    assert_eq!(mon.learnt_probes(), 2);
    let mut inputs = mon.vector_inputs();
    inputs.sort();
    let want: Vec<(String, String)> = [("m1", "P0"), ("m9", "A"), ("m9", "B")]
        .iter()
        .map(|(m, p)| (m.to_string(), p.to_string()))
        .collect();
    assert_eq!(inputs, want);
}

/// The index of the first sample stamped after the middle between the first and the
/// last of `events` (there must be two at least).
fn split_between(events: &[Event], samples: &[(f64, Sample)]) -> usize {
    assert!(events.len() >= 2);
    let mid = (events[0].stamp_ns + events[events.len() - 1].stamp_ns) / 2;
    samples
        .iter()
        .position(|(_, s)| s.stamp_ns() > mid)
        .unwrap()
}

/// The daemon's carrier: the snapshot as CBOR bytes (what `daemon::state` writes).
fn through_cbor(snap: &MonitorSnapshot) -> MonitorSnapshot {
    let mut bytes = Vec::new();
    ciborium::into_writer(snap, &mut bytes).unwrap();
    ciborium::from_reader(bytes.as_slice()).unwrap()
}

#[test]
fn snapshot_through_cbor_with_a_model_continues_exactly() {
    let samples = fake_model_spiral(&fake_model());
    let cfg = || MonitorConfig::new(vec![fake_model_machine()]).unwrap();
    let preds = || {
        let mut p: HashMap<String, Box<dyn Predictor>> = HashMap::new();
        p.insert("m1".into(), Box::new(fake_model()));
        p
    };
    let mut full = Monitor::new(cfg(), preds());
    let all = run(&mut full, &samples, |_, _| {});
    assert!(max_level(&all) >= Level::Warning);
    // Split between the first and the last event, while the model comparison runs.
    let split = split_between(&all, &samples);
    let mut first = Monitor::new(cfg(), preds());
    let before = run(&mut first, &samples[..split], |_, _| {});
    let snap = first.snapshot();
    let mut second = Monitor::restore(cfg(), preds(), through_cbor(&snap)).unwrap();
    // The restored state is the saved one, bit for bit.
    assert_eq!(second.snapshot(), snap);
    let after = run(&mut second, &samples[split..], |_, _| {});
    assert!(!after.is_empty(), "events after the restore");
    let text = |e: &Event| serde_json::to_string(e).unwrap();
    let joined: Vec<String> = before.iter().chain(after.iter()).map(text).collect();
    let reference: Vec<String> = all.iter().map(text).collect();
    assert_eq!(joined, reference);
    assert_eq!(second.counters(), full.counters());
    // Equal status, but for the heap capacity behind `state_bytes` (not state).
    let status = |m: &Monitor| {
        let mut st = m.status("m1").unwrap();
        st.probes.iter_mut().for_each(|p| p.state_bytes = 0);
        st
    };
    assert_eq!(status(&second), status(&full));
}

/// A model that hands the Monitor awkward but legal floats: -0.0, a subnormal, an
/// infinity and a NaN with a payload.
struct OddModel;

const ODD_NAN: u64 = 0x7ff8_0000_dead_beef;

impl Predictor for OddModel {
    fn candidates(&self) -> Vec<String> {
        vec!["odd".into()]
    }
    fn predict(
        &mut self,
        speed_rpm: f64,
        oil: Option<f64>,
    ) -> Result<Vec<CandidatePrediction>, PredictError> {
        let om = rpm_to_rad_s(speed_rpm);
        Ok(vec![CandidatePrediction {
            hot_spot: "odd".into(),
            law: HeatLaw::Angle(-0.0),
            alpha_per_s: -0.0,
            nu_rad_s: om - 1e-3,
            speed_rad_s: om,
            oil_inlet_c: oil,
            p: f64::from_bits(ODD_NAN),
            q_per_s: 5e-324,
            threshold_p_over_q: Some(f64::INFINITY),
        }])
    }
    fn identify(
        &mut self,
        hot_spot: &str,
        _speed_rpm: f64,
        _oil: Option<f64>,
        _s: Complex64,
    ) -> Result<Identified, PredictError> {
        Err(PredictError::NotIdentifiable {
            hot_spot: hot_spot.to_string(),
            reason: "the odd model identifies nothing".into(),
        })
    }
}

#[test]
fn nan_infinity_subnormal_and_negative_zero_survive_the_snapshot() {
    let cfg = || {
        let mut c = machine_cfg(1);
        c.model = Some("odd.toml".into());
        c.oil_bearing = Some("B1".into());
        MonitorConfig::new(vec![c]).unwrap()
    };
    let preds = || {
        let mut p: HashMap<String, Box<dyn Predictor>> = HashMap::new();
        p.insert("m1".into(), Box::new(OddModel));
        p
    };
    let mut mon = Monitor::new(cfg(), preds());
    let mut out = Vec::new();
    mon.ingest(
        &Sample::Oil(OilState {
            stamp_ns: T0,
            machine: "m1".into(),
            bearing: "B1".into(),
            inlet_temperature_c: -0.0,
            flow_l_min: f64::NAN,
        }),
        &mut out,
    );
    for k in 0..120 {
        let x = Complex64::new(if k == 7 { 5e-324 } else { 40.0 }, -0.0);
        mon.ingest(&vec1x("m1", "P0", k as f64, 3000.0, x), &mut out);
    }
    let snap = mon.snapshot();
    for carrier in ["cbor", "json"] {
        let back = match carrier {
            "cbor" => through_cbor(&snap),
            _ => serde_json::from_str(&serde_json::to_string(&snap).unwrap()).unwrap(),
        };
        let restored = Monitor::restore(cfg(), preds(), back).unwrap();
        // Re-encoding gives the same bytes only if every float came back bit for bit
        // (a NaN payload, the sign of zero, the subnormal, the infinity).
        assert_eq!(restored.snapshot(), snap, "{carrier}");
        let st = restored.status("m1").unwrap();
        let oil = st.oil_inlet_temperature_c.unwrap();
        assert_eq!(oil.to_bits(), (-0.0f64).to_bits(), "{carrier}");
        assert_eq!(st.predicted.len(), 1);
        assert_eq!(st.predicted[0].alpha_per_s.to_bits(), (-0.0f64).to_bits());
    }
}

#[test]
fn shell_rejections_are_keyed_by_their_reason() {
    let mut mon = monitor(1);
    let mut out = Vec::new();
    for (i, r) in RejectReason::ALL.into_iter().enumerate() {
        mon.reject(
            T0 + i as i64 * SEC,
            Some("m1"),
            Some("P0"),
            r,
            "it is bad.",
            &mut out,
        );
    }
    let c = mon.counters();
    assert_eq!(c.rejected, RejectReason::ALL.len() as u64);
    for r in RejectReason::ALL {
        assert_eq!(c.machines["m1"].rejected_by_reason[r.as_str()], 1, "{r}");
    }
    assert_eq!(out.len(), RejectReason::ALL.len());
    for (e, r) in out.iter().zip(RejectReason::ALL) {
        assert_eq!(e.reason(), EventReason::Rejected(r));
        assert_eq!(
            e.message,
            format!("Input from m1/P0 was rejected: {r}: it is bad.")
        );
        let v = serde_json::to_value(e).unwrap();
        assert_eq!(v["reason"], r.as_str());
    }
}

// ---------------------------------------------------------------------------------
// Sensor validation and machine state (issue 21, deliverables 5 and 6).

/// Two probes of bearing B1 at 10 s, 0.4 um pp noise per component, on a slowly
/// turning vector (no spiral growth); `speed(t)` rpm, and `edit(p, t, x)` may change a
/// probe's phasor. Returns the samples with their times.
fn plant(
    duration_s: f64,
    seed: u64,
    speed: impl Fn(f64) -> f64,
    mut edit: impl FnMut(usize, f64, Complex64) -> Complex64,
) -> Vec<(f64, Sample)> {
    let mut rng = StdRng::seed_from_u64(seed);
    let n = Normal::new(0.0, 0.4).unwrap();
    let mut out = Vec::new();
    let mut t = 0.0;
    while t <= duration_s {
        let turn = Complex64::from_polar(12.0, TAU * t / 7200.0);
        for p in 0..2 {
            let base = [Complex64::new(50.0, -20.0), Complex64::new(-25.0, 40.0)][p];
            let x = base + turn + Complex64::new(n.sample(&mut rng), n.sample(&mut rng));
            let x = edit(p, t, x);
            out.push((t, vec1x("m1", &format!("P{p}"), t, speed(t), x)));
        }
        t += 10.0;
    }
    out
}

fn at_3000(_: f64) -> f64 {
    3000.0
}

/// The events of `reason` for probe `probe`.
fn reasons<'a>(events: &'a [Event], reason: EventReason, probe: &str) -> Vec<&'a Event> {
    events
        .iter()
        .filter(|e| e.reason() == reason && e.probes == [probe])
        .collect()
}

#[test]
fn a_frozen_probe_is_reported_within_30_min_left_out_and_healthy_again() {
    // P1 repeats its sample of t = 3600 s until t = 5400 s, then lives again.
    let mut held = None;
    let samples = plant(9000.0, 21, at_3000, |p, t, x| {
        if p == 1 && (3600.0..5400.0).contains(&t) {
            *held.get_or_insert(x)
        } else {
            x
        }
    });
    let mut mon = monitor(2);
    let mut fitted_during_freeze = Vec::new();
    let mut samples_during_freeze = Vec::new();
    let events = run(&mut mon, &samples, |m, t| {
        if (4200.0..5400.0).contains(&t) {
            let probes: Vec<String> = m.fits("m1").iter().map(|f| f.probe.clone()).collect();
            fitted_during_freeze.push(probes);
            samples_during_freeze.push(m.status("m1").unwrap().probes[1].samples);
        }
        if (t - 4000.0).abs() < 1.0 {
            let st = m.status("m1").unwrap();
            assert!(st.probes[1].suspect && !st.probes[0].suspect);
            let reason = serde_json::to_value(st.probes[1].suspect_reason).unwrap();
            assert_eq!(reason, "frozen");
            assert_eq!(st.probes[1].suspect_since_ns, Some(T0 + 3600 * SEC));
        }
    });
    let suspect = reasons(&events, EventReason::ProbeSuspect, "P1");
    assert_eq!(suspect.len(), 1, "{suspect:?}");
    let ev = suspect[0];
    assert_eq!(ev.kind, EventKind::DataQuality);
    assert!(ev.stamp_ns <= T0 + (3600 + 1800) * SEC, "{}", ev.message);
    assert!(
        ev.message.contains("frozen signal") && ev.message.contains("for 20 samples"),
        "{}",
        ev.message
    );
    let json = serde_json::to_value(ev).unwrap();
    assert_eq!(json["reason"], "probe_suspect");
    // Left out of the fit, its frozen samples forgotten and no new ones kept.
    assert!(
        fitted_during_freeze.iter().all(|p| p == &["P0"]),
        "{fitted_during_freeze:?}"
    );
    assert!(samples_during_freeze.windows(2).all(|w| w[1] <= w[0]));
    let healthy = reasons(&events, EventReason::ProbeHealthy, "P1");
    assert_eq!(healthy.len(), 1);
    assert!(healthy[0].stamp_ns > T0 + 5400 * SEC && healthy[0].stamp_ns <= T0 + 6000 * SEC);
    let st = mon.status("m1").unwrap();
    assert!(!st.probes[1].suspect && st.probes[1].suspect_reason.is_none());
    let probes: Vec<String> = mon.fits("m1").iter().map(|f| f.probe.clone()).collect();
    assert_eq!(probes, ["P0", "P1"]);
    assert_eq!(mon.counters().machines["m1"].probes_suspect, 1);
    assert!(max_level(&events) <= Level::Watch);
}

#[test]
fn a_dead_probe_is_reported() {
    let samples = plant(7200.0, 22, at_3000, |p, t, x| {
        if p == 0 && t >= 3600.0 {
            // An open transducer: a few tenths of a micrometre of pick-up.
            Complex64::new(0.08, 0.04) + Complex64::new((t * 0.37).sin(), (t * 0.91).cos()) * 0.03
        } else {
            x
        }
    });
    let mut mon = monitor(2);
    let events = run(&mut mon, &samples, |_, _| {});
    let suspect = reasons(&events, EventReason::ProbeSuspect, "P0");
    assert_eq!(suspect.len(), 1);
    assert!(suspect[0].stamp_ns <= T0 + (3600 + 1800) * SEC);
    assert!(
        suspect[0].message.contains("dead probe"),
        "{}",
        suspect[0].message
    );
    assert!(reasons(&events, EventReason::ProbeHealthy, "P0").is_empty());
    assert!(mon.status("m1").unwrap().probes[0].suspect);
}

#[test]
fn a_burst_of_spikes_is_reported_but_scattered_outliers_are_not() {
    let samples = plant(7200.0, 23, at_3000, |p, t, x| {
        let k = (t / 10.0).round() as i64;
        let burst = (3600.0..4200.0).contains(&t) && k % 2 == 0;
        let scattered = k % 97 == 5;
        if p == 1 && (burst || scattered) {
            x + Complex64::new(60.0, 0.0)
        } else {
            x
        }
    });
    let mut mon = monitor(2);
    let events = run(&mut mon, &samples, |_, _| {});
    let suspect = reasons(&events, EventReason::ProbeSuspect, "P1");
    assert_eq!(suspect.len(), 1, "{suspect:?}");
    let at = (suspect[0].stamp_ns - T0) / SEC;
    assert!(at > 3600 && at <= 4200, "{at}: {}", suspect[0].message);
    assert!(
        suspect[0].message.contains("burst of spikes"),
        "{}",
        suspect[0].message
    );
    assert_eq!(reasons(&events, EventReason::ProbeHealthy, "P1").len(), 1);
    assert!(reasons(&events, EventReason::ProbeSuspect, "P0").is_empty());
}

#[test]
fn a_jump_of_one_probe_is_a_probe_fault_but_a_step_of_both_is_not() {
    let step = Complex64::new(0.0, 15.0);
    let one = plant(7200.0, 24, at_3000, |p, t, x| {
        if p == 1 && t >= 3600.0 { x + step } else { x }
    });
    let mut mon = monitor(2);
    let mut samples_after = None;
    let events = run(&mut mon, &one, |m, t| {
        if (t - 3900.0).abs() < 1.0 {
            samples_after = Some(m.status("m1").unwrap().probes[1].samples);
        }
    });
    let suspect = reasons(&events, EventReason::ProbeSuspect, "P1");
    assert_eq!(
        suspect.len(),
        1,
        "{:?}",
        events.iter().map(|e| &e.message).collect::<Vec<_>>()
    );
    assert!(
        suspect[0].stamp_ns <= T0 + 3720 * SEC,
        "{}",
        suspect[0].stamp_ns
    );
    let msg = &suspect[0].message;
    assert!(
        msg.contains("jumped 1") && msg.contains("while P0"),
        "{msg}"
    );
    // Its history restarted at the jump: nothing from before it is kept.
    assert_eq!(samples_after, Some(0));
    assert_eq!(reasons(&events, EventReason::ProbeHealthy, "P1").len(), 1);

    let both = plant(
        7200.0,
        24,
        at_3000,
        |_, t, x| if t >= 3600.0 { x + step } else { x },
    );
    let mut mon = monitor(2);
    let events = run(&mut mon, &both, |_, _| {});
    assert!(
        events
            .iter()
            .all(|e| e.reason() != EventReason::ProbeSuspect),
        "{:?}",
        events.iter().map(|e| &e.message).collect::<Vec<_>>()
    );
}

/// Turning gear at 200 rpm for 10 min, a run-up at 300 rpm/min, at speed with
/// +-`wander` rpm (15 min period) until `down_s`, a coast-down at 300 rpm/min, 10 min
/// slow roll, then stopped; a restart at `restart_s` (if given) runs up again.
fn start_run_stop(down_s: f64, restart_s: Option<f64>, wander: f64) -> impl Fn(f64) -> f64 + Copy {
    let ramp = (3000.0 - 200.0) / 300.0 * 60.0;
    move |t: f64| {
        let t = match restart_s {
            Some(r) if t >= r => t - r,
            _ => t,
        };
        if t < 600.0 {
            200.0
        } else if t < 600.0 + ramp {
            200.0 + 300.0 * (t - 600.0) / 60.0
        } else if t < down_s {
            3000.0 + wander * (TAU * (t - 600.0 - ramp) / 900.0).sin()
        } else if t < down_s + ramp {
            3000.0 - 300.0 * (t - down_s) / 60.0
        } else if t < down_s + ramp + 600.0 {
            200.0
        } else {
            0.0
        }
    }
}

/// The runout of each probe (um pp), present at every speed.
fn runout(p: usize) -> Complex64 {
    [
        Complex64::from_polar(6.0, 0.5),
        Complex64::from_polar(4.0, -2.0),
    ][p]
}

/// `plant` along a speed profile, with runout at every speed and the running
/// vector scaled in with the speed squared.
fn plant_with_runout(duration_s: f64, speed: impl Fn(f64) -> f64 + Copy) -> Vec<(f64, Sample)> {
    plant(duration_s, 31, speed, move |p, t, x| {
        let r = (speed(t) / 3000.0).powi(2);
        runout(p) + x * r
    })
}

fn state_of(m: &Monitor) -> String {
    let st = m.status("m1").unwrap();
    serde_json::to_value(st.machine_state)
        .unwrap()
        .as_str()
        .unwrap()
        .to_string()
}

#[test]
fn the_machine_state_follows_start_running_with_wander_coast_down_slow_roll_and_stop() {
    let speed = start_run_stop(8000.0, None, 50.0);
    let samples = plant_with_runout(10_000.0, speed);
    let mut mon = monitor(2);
    let mut seen: Vec<(f64, String)> = Vec::new();
    let mut fits_outside_at_speed = 0;
    let mut last_fits = 0;
    run(&mut mon, &samples, |m, t| {
        let s = state_of(m);
        if seen.last().is_none_or(|l| l.1 != s) {
            seen.push((t, s.clone()));
        }
        let fits = m.counters().machines["m1"].fits;
        if fits > last_fits && s != "at_speed" {
            fits_outside_at_speed += 1;
        }
        last_fits = fits;
    });
    let names: Vec<&str> = seen.iter().map(|s| s.1.as_str()).collect();
    assert_eq!(
        names,
        [
            "slow_roll",
            "run_up",
            "at_speed",
            "coast_down",
            "slow_roll",
            "stopped"
        ],
        "{seen:?}"
    );
    assert!(seen[1].0 <= 660.0 && seen[3].0 <= 8060.0, "{seen:?}");
    assert_eq!(fits_outside_at_speed, 0);
    let st = mon.status("m1").unwrap();
    assert_eq!(
        st.machine_state_since_ns,
        Some(T0 + (8000 + 560 + 600) * SEC)
    );
    // The slow-roll vectors of the second slow roll, reported per probe.
    for (p, ps) in st.probes.iter().enumerate() {
        let v = ps.slow_roll.expect("slow-roll vector");
        let y = Complex64::from_polar(v.amplitude_um_pp, -v.phase_lag_deg.to_radians());
        assert!((y - runout(p)).norm() < 0.5, "{p}: {v:?}");
        assert!(
            v.samples >= 50 && (v.speed_rpm - 200.0).abs() < 10.0,
            "{v:?}"
        );
    }
    assert!(!st.slow_roll_compensation);
}

#[test]
fn slow_roll_compensation_subtracts_the_runout_only_when_configured() {
    // Stop the trace at speed, after the fit window has filled.
    let speed = start_run_stop(1e9, None, 0.0);
    let samples = plant_with_runout(5000.0, speed);
    let mean_of_trend = |compensate: bool| {
        let mut cfg = machine_cfg(2);
        cfg.operating.slow_roll_compensation = compensate;
        let mut mon = Monitor::new(MonitorConfig::new(vec![cfg]).unwrap(), HashMap::new());
        run(&mut mon, &samples, |_, _| {});
        let st = mon.status("m1").unwrap();
        assert!(st.finding_current && mon.counters().machines["m1"].fits > 0);
        assert_eq!(st.slow_roll_compensation, compensate);
        assert!(st.probes[0].slow_roll.is_some());
        mon.trends("m1")
            .iter()
            .map(|tr| {
                let n: f64 = tr.bins.iter().map(|b| b.samples as f64).sum();
                tr.bins
                    .iter()
                    .map(|b| b.x_um_pp * b.samples as f64)
                    .sum::<Complex64>()
                    / n
            })
            .collect::<Vec<_>>()
    };
    let raw = mean_of_trend(false);
    let comp = mean_of_trend(true);
    for p in 0..2 {
        assert!(
            (raw[p] - comp[p] - runout(p)).norm() < 0.3,
            "{p}: {} {}",
            raw[p],
            comp[p]
        );
    }
}

#[test]
fn a_restart_starts_the_spiral_history_fresh() {
    let speed = start_run_stop(6000.0, Some(8000.0), 0.0);
    let samples = plant_with_runout(13_000.0, speed);
    let mut mon = monitor(2);
    let mut before_stop = None;
    run(&mut mon, &samples, |m, t| {
        if (t - 5990.0).abs() < 1.0 {
            before_stop = m.status("m1").unwrap().segment_start_ns;
        }
    });
    let st = mon.status("m1").unwrap();
    assert_eq!(state_of(&mon), "at_speed");
    let restart_at_speed = T0 + (8000 + 600 + 560) * SEC;
    let seg = st.segment_start_ns.unwrap();
    assert!(before_stop.unwrap() < T0 + 6000 * SEC);
    assert!(seg >= T0 + 8000 * SEC, "segment from {seg}");
    for tr in mon.trends("m1") {
        assert!(
            tr.bins
                .iter()
                .all(|b| b.stamp_ns >= restart_at_speed - 120 * SEC)
        );
    }
    assert!(st.finding_current);
    let finding = st.measured.unwrap();
    assert!(
        finding.fit_window_s <= 13_000.0 - 8000.0 - 600.0 - 560.0,
        "{finding:?}"
    );
    let held = st.probes[0].samples as f64;
    assert!(held <= (13_000.0 - 9150.0) / 10.0 + 1.0, "{held}");
}

#[test]
fn the_new_state_survives_a_snapshot_round_trip() {
    // A frozen P1 (suspect at the split) during running after a slow roll, with
    // slow-roll compensation on.
    let speed = start_run_stop(1e9, None, 0.0);
    let mut held = None;
    let samples = plant(9000.0, 41, speed, |p, t, x| {
        let x = runout(p) + x * (speed(t) / 3000.0).powi(2);
        if p == 1 && (4000.0..6000.0).contains(&t) {
            *held.get_or_insert(x)
        } else {
            x
        }
    });
    let cfg = || {
        let mut c = machine_cfg(2);
        c.operating.slow_roll_compensation = true;
        MonitorConfig::new(vec![c]).unwrap()
    };
    let mut full = Monitor::new(cfg(), HashMap::new());
    let all = run(&mut full, &samples, |_, _| {});
    let split = samples.iter().position(|(t, _)| *t >= 5000.0).unwrap();
    let mut first = Monitor::new(cfg(), HashMap::new());
    let before = run(&mut first, &samples[..split], |_, _| {});
    let st = first.status("m1").unwrap();
    assert!(st.probes[1].suspect && st.probes[0].slow_roll.is_some());
    let json = serde_json::to_string(&first.snapshot()).unwrap();
    let snap: MonitorSnapshot = serde_json::from_str(&json).unwrap();
    let mut second = Monitor::restore(cfg(), HashMap::new(), snap).unwrap();
    // Heap capacities (state_bytes) need not survive; the state does.
    let state = |m: &Monitor| {
        let mut st = m.status("m1").unwrap();
        st.probes.iter_mut().for_each(|p| p.state_bytes = 0);
        st
    };
    assert_eq!(state(&second), state(&first));
    let after = run(&mut second, &samples[split..], |_, _| {});
    let joined: Vec<&Event> = before.iter().chain(after.iter()).collect();
    assert_eq!(joined, all.iter().collect::<Vec<_>>());
    assert_eq!(state(&second), state(&full));
    assert_eq!(second.counters(), full.counters());
    assert!(
        after
            .iter()
            .any(|e| e.reason() == EventReason::ProbeHealthy)
    );
}
