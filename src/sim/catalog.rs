//! The scenarios of issue 21's acceptance matrix, built in code at a chosen magnitude
//! and seed, for the tg9 demo machine (`config/machines/tg9.toml`, machine `tg1`): two
//! probes (B8X, B8Y), 10 s samples, 0.4 um pp noise, 3000 rpm. `config/scenarios/`
//! holds one file of each kind at its middle magnitude (the traces of `replay/`).
//!
//! Quiet kinds ([`QuietKind`]) are ordinary plant behaviour with the B8 journal hot
//! spot *stable* (oil at 48 degC, model alpha about -5e-4 1/s: a disturbance spirals
//! back): a monitor must not call any of them an increasing spiral. Spiral kinds
//! ([`SpiralKind`]) are thermal instabilities it must warn of early; their true
//! period and direction are the model's thermal eigenvalue at the operating point
//! (the summary's `first_exponents`).

use super::faults::{Burst, Dead, DeadMode, Freeze, Spikes};
use super::plant::{Drift, LoadStep, OilOscillation, PlantVector, SpeedWander, WanderShape};
use super::scenario::{HotSpotParams, InitialBow, Noise, Phase, Scenario, UnbalanceFile};

/// Where in its range a quiet kind's magnitude lies (the ranges of issue 21).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Magnitude {
    /// The low end of the range.
    Low,
    /// The middle (the example figures).
    Mid,
    /// The high end.
    High,
}

impl Magnitude {
    /// Every magnitude, low to high.
    pub const ALL: [Magnitude; 3] = [Magnitude::Low, Magnitude::Mid, Magnitude::High];

    fn pick<T>(self, low: T, mid: T, high: T) -> T {
        match self {
            Magnitude::Low => low,
            Magnitude::Mid => mid,
            Magnitude::High => high,
        }
    }
}

/// Ordinary plant behaviour and sensor faults: no thermal instability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QuietKind {
    /// Three load steps (at 1.5, 4 and 6.5 h) of 5 / 20 / 40 um pp at bearing B8, a
    /// third of each settling with a 15-min thermal lag.
    LoadSteps,
    /// A straight drift of 2 / 10 / 20 um pp per hour at B8 for 3 h from 1 h, then
    /// holding.
    Drift,
    /// Oil inlet 48 degC +- 0.5 / 1.5 / 3 degC with a period of 5 / 30 / 60 min, the 1X
    /// vector at B8 following by 1 / 4 / 8 um pp.
    OilOscillation,
    /// Speed 3000 +- 5 / 30 / 50 rpm, sinusoidal with a 90-min period, the 1X vector
    /// following by 0.5 / 1.5 / 3 um pp.
    SpeedWander,
    /// The same amplitudes as a random walk (correlation time 20 min).
    SpeedRandomWalk,
    /// 1 h at speed, coast-down in 20 min, 2 h of slow roll at 50 / 150 / 300 rpm,
    /// run-up in 40 min through the critical speeds, 3 h at speed; 8 um pp runout at B8
    /// (1X vectors are given from 30 rpm).
    CoastDownSlowRoll,
    /// A steady 1X vector: no hot spot (p = 0) and a small unbalance / the stable hot
    /// spot at 48 degC / the hot spot at 45 degC (90 % of its threshold) with twice the
    /// unbalance.
    Steady,
    /// Spikes of 20 / 50 / 100 um pp at 2 / 6 / 20 per hour on each probe, and noise
    /// bursts of 10 / 20 / 40 um pp for 2 / 5 / 10 min on B8X at 3 h and B8Y at 6 h.
    Spikes,
    /// B8Y frozen from 2 h, recovering at 3 h / 5 h / never.
    FrozenProbe,
    /// B8Y dead (0.05 um pp at random phase) from 2 h, recovering at 3 h / 5 h / never.
    DeadProbe,
    /// B8Y dead with its phase stuck and the noise gone from 2 h, recovering at 3 h /
    /// 5 h / never.
    DeadProbeConstantPhase,
}

impl QuietKind {
    /// Every quiet kind.
    pub const ALL: [QuietKind; 11] = [
        QuietKind::LoadSteps,
        QuietKind::Drift,
        QuietKind::OilOscillation,
        QuietKind::SpeedWander,
        QuietKind::SpeedRandomWalk,
        QuietKind::CoastDownSlowRoll,
        QuietKind::Steady,
        QuietKind::Spikes,
        QuietKind::FrozenProbe,
        QuietKind::DeadProbe,
        QuietKind::DeadProbeConstantPhase,
    ];

    /// Short name (the scenario's name, the file stem in `config/scenarios/`).
    pub fn name(self) -> &'static str {
        match self {
            QuietKind::LoadSteps => "load_steps",
            QuietKind::Drift => "drift",
            QuietKind::OilOscillation => "oil_oscillation",
            QuietKind::SpeedWander => "speed_wander",
            QuietKind::SpeedRandomWalk => "speed_random_walk",
            QuietKind::CoastDownSlowRoll => "coastdown_slow_roll",
            QuietKind::Steady => "steady",
            QuietKind::Spikes => "spikes",
            QuietKind::FrozenProbe => "frozen_probe",
            QuietKind::DeadProbe => "dead_probe",
            QuietKind::DeadProbeConstantPhase => "dead_probe_constant_phase",
        }
    }

    /// The magnitude in words, e.g. "20 um pp".
    pub fn magnitude_label(self, m: Magnitude) -> String {
        match self {
            QuietKind::LoadSteps => format!("{} um pp", m.pick(5, 20, 40)),
            QuietKind::Drift => format!("{} um pp/h", m.pick(2, 10, 20)),
            QuietKind::OilOscillation => m
                .pick(
                    "+-0.5 C 5 min 1 um",
                    "+-1.5 C 30 min 4 um",
                    "+-3 C 60 min 8 um",
                )
                .into(),
            QuietKind::SpeedWander | QuietKind::SpeedRandomWalk => m
                .pick("+-5 rpm 0.5 um", "+-30 rpm 1.5 um", "+-50 rpm 3 um")
                .into(),
            QuietKind::CoastDownSlowRoll => format!("slow roll {} rpm", m.pick(50, 150, 300)),
            QuietKind::Steady => m
                .pick("no hot spot", "stable hot spot", "hot spot at 90 %")
                .into(),
            QuietKind::Spikes => m.pick("20 um 2/h", "50 um 6/h", "100 um 20/h").into(),
            QuietKind::FrozenProbe | QuietKind::DeadProbe | QuietKind::DeadProbeConstantPhase => {
                m.pick("2-3 h", "2-5 h", "from 2 h").into()
            }
        }
    }

    /// When the faulty probe of a sensor-fault kind fails and recovers, s after the
    /// start (`None` for the other kinds; the recovery `None` when it never does).
    pub fn fault_window_s(self, m: Magnitude) -> Option<(f64, Option<f64>)> {
        match self {
            QuietKind::FrozenProbe | QuietKind::DeadProbe | QuietKind::DeadProbeConstantPhase => {
                Some((7200.0, m.pick(Some(10800.0), Some(18000.0), None)))
            }
            _ => None,
        }
    }

    /// The probe a sensor-fault kind breaks.
    pub const FAULTY_PROBE: &'static str = "B8Y";
}

/// Thermal instabilities a monitor must warn of early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpiralKind {
    /// The increasing B8 spiral of `b8_increasing.toml` (oil 40 degC, model alpha
    /// +1.93e-4 1/s, period 5395 s, with rotation) on two probes.
    Increasing,
    /// The same spiral through two load steps of 20 um pp (at 1 h and 2.5 h, a third
    /// settling in 15 min).
    ThroughLoadSteps,
    /// The same spiral at 3 um pp noise.
    LowSnr,
    /// The same spiral with B8Y frozen from 1 h.
    FrozenSecondProbe,
    /// A rub: the B8 hot spot with a strong, fast heat input (p = 1.6e-3, q = 5.25e-2
    /// 1/s), so the model gives an increasing spiral of about a 6-min period.
    Rub,
}

impl SpiralKind {
    /// Every spiral kind.
    pub const ALL: [SpiralKind; 5] = [
        SpiralKind::Increasing,
        SpiralKind::ThroughLoadSteps,
        SpiralKind::LowSnr,
        SpiralKind::FrozenSecondProbe,
        SpiralKind::Rub,
    ];

    /// Short name (the scenario's name).
    pub fn name(self) -> &'static str {
        match self {
            SpiralKind::Increasing => "spiral_increasing",
            SpiralKind::ThroughLoadSteps => "spiral_load_steps",
            SpiralKind::LowSnr => "spiral_low_snr",
            SpiralKind::FrozenSecondProbe => "spiral_frozen_probe",
            SpiralKind::Rub => "spiral_rub",
        }
    }
}

fn at_bearing(bearing: &str, size_um_pp: f64, angle_deg: f64) -> PlantVector {
    PlantVector {
        probe: None,
        bearing: Some(bearing.into()),
        size_um_pp,
        angle_deg,
    }
}

fn steady(duration_s: f64, rpm: f64, oil_c: f64) -> Phase {
    Phase {
        duration_s,
        speed_rpm: Some(rpm),
        oil_c: Some(oil_c),
        ..Default::default()
    }
}

fn ramp(duration_s: f64, from_rpm: f64, to_rpm: f64, oil_c: f64) -> Phase {
    Phase {
        duration_s,
        from_rpm: Some(from_rpm),
        to_rpm: Some(to_rpm),
        oil_c: Some(oil_c),
        ..Default::default()
    }
}

/// The common base: tg9, B8X and B8Y, 10 s samples, 0.4 um pp noise, the B8 hot spot,
/// 0.02 kg m unbalance at node 200, `hours` at 3000 rpm and `oil_c`.
fn base(name: &str, description: String, seed: u64, hours: f64, oil_c: f64) -> Scenario {
    Scenario {
        name: name.into(),
        description,
        start: "2026-04-01T00:00:00Z".into(),
        sample_interval_s: 10.0,
        oil_sample_interval_s: 60.0,
        seed,
        probes: vec!["B8X".into(), "B8Y".into()],
        hot_spots: vec!["B8-journal".into()],
        unbalance: vec![UnbalanceFile {
            node: 200,
            magnitude_kg_m: 0.02,
            angle_deg: 30.0,
        }],
        profile: vec![steady(hours * 3600.0, 3000.0, oil_c)],
        noise: Noise {
            sigma_um_pp: 0.4,
            oil_sigma_c: 0.05,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// Oil inlet temperature of the quiet kinds, degC (the B8 hot spot is stable there).
pub const QUIET_OIL_C: f64 = 48.0;

/// The quiet scenario `kind` at magnitude `m` with noise seed `seed`: 8 h (7 h for the
/// coast-down), as [`QuietKind`] describes.
pub fn quiet(kind: QuietKind, m: Magnitude, seed: u64) -> Scenario {
    let desc = format!("{} ({})", kind.name(), kind.magnitude_label(m));
    let mut s = base(kind.name(), desc, seed, 8.0, QUIET_OIL_C);
    match kind {
        QuietKind::LoadSteps => {
            let size = m.pick(5.0, 20.0, 40.0);
            for (at_s, angle_deg) in [(5400.0, 130.0), (14400.0, 250.0), (23400.0, 310.0)] {
                s.load_step.push(LoadStep {
                    at_s,
                    probe: None,
                    bearing: Some("B8".into()),
                    size_um_pp: size,
                    angle_deg,
                    settling_fraction: 1.0 / 3.0,
                    settling_tau_s: 900.0,
                });
            }
        }
        QuietKind::Drift => s.drift.push(Drift {
            start_s: 3600.0,
            duration_s: 3.0 * 3600.0,
            probe: None,
            bearing: Some("B8".into()),
            rate_um_pp_per_h: m.pick(2.0, 10.0, 20.0),
            angle_deg: 200.0,
        }),
        QuietKind::OilOscillation => {
            let (a, period_min, r) = m.pick((0.5, 5.0, 1.0), (1.5, 30.0, 4.0), (3.0, 60.0, 8.0));
            s.oil_sample_interval_s = 30.0;
            s.oil_oscillation = Some(OilOscillation {
                amplitude_c: a,
                period_s: period_min * 60.0,
                start_s: 0.0,
                end_s: None,
                response: vec![at_bearing("B8", r, 70.0)],
            });
        }
        QuietKind::SpeedWander | QuietKind::SpeedRandomWalk => {
            let (a, r) = m.pick((5.0, 0.5), (30.0, 1.5), (50.0, 3.0));
            let random = kind == QuietKind::SpeedRandomWalk;
            s.speed_wander = Some(SpeedWander {
                amplitude_rpm: a,
                period_s: if random { 1200.0 } else { 5400.0 },
                shape: if random {
                    WanderShape::RandomWalk
                } else {
                    WanderShape::Sine
                },
                start_s: 0.0,
                end_s: None,
                response: vec![at_bearing("B8", r, 300.0)],
            });
        }
        QuietKind::CoastDownSlowRoll => {
            let slow = m.pick(50.0, 150.0, 300.0);
            let oil = QUIET_OIL_C;
            s.min_speed_rpm = Some(30.0);
            s.runout = vec![at_bearing("B8", 8.0, 40.0)];
            s.profile = vec![
                steady(3600.0, 3000.0, oil),
                ramp(1200.0, 3000.0, slow, oil),
                steady(7200.0, slow, oil),
                ramp(2400.0, slow, 3000.0, oil),
                steady(3.0 * 3600.0, 3000.0, oil),
            ];
        }
        QuietKind::Steady => match m {
            Magnitude::Low => {
                s.unbalance[0].magnitude_kg_m = 0.01;
                s.hot_spot_params.push(HotSpotParams {
                    name: "B8-journal".into(),
                    p: Some(0.0),
                    ..Default::default()
                });
            }
            Magnitude::Mid => {}
            Magnitude::High => {
                s.unbalance[0].magnitude_kg_m = 0.04;
                s.profile = vec![steady(8.0 * 3600.0, 3000.0, 45.0)];
            }
        },
        QuietKind::Spikes => {
            let (rate, size, sigma, len_min) = m.pick(
                (2.0, 20.0, 10.0, 2.0),
                (6.0, 50.0, 20.0, 5.0),
                (20.0, 100.0, 40.0, 10.0),
            );
            s.spikes.push(Spikes {
                probe: None,
                rate_per_h: rate,
                size_um_pp: size,
            });
            for (probe, start_s) in [("B8X", 3.0 * 3600.0), ("B8Y", 6.0 * 3600.0)] {
                s.burst.push(Burst {
                    probe: Some(probe.into()),
                    start_s,
                    duration_s: len_min * 60.0,
                    sigma_um_pp: sigma,
                });
            }
        }
        QuietKind::FrozenProbe => {
            let (start_s, end_s) = kind.fault_window_s(m).expect("a fault kind");
            s.freeze.push(Freeze {
                probe: QuietKind::FAULTY_PROBE.into(),
                start_s,
                end_s,
            });
        }
        QuietKind::DeadProbe | QuietKind::DeadProbeConstantPhase => {
            let (start_s, end_s) = kind.fault_window_s(m).expect("a fault kind");
            s.dead.push(Dead {
                probe: QuietKind::FAULTY_PROBE.into(),
                start_s,
                end_s,
                mode: if kind == QuietKind::DeadProbe {
                    DeadMode::NearZero
                } else {
                    DeadMode::ConstantPhase
                },
                residual_um_pp: 0.05,
            });
        }
    }
    s
}

/// Oil inlet temperature of the spiral kinds, degC (the B8 hot spot is past its
/// threshold there).
pub const SPIRAL_OIL_C: f64 = 40.0;

/// The spiral scenario `kind` with noise seed `seed`, as [`SpiralKind`] describes.
pub fn spiral(kind: SpiralKind, seed: u64) -> Scenario {
    let mut s = base(
        kind.name(),
        format!("{}: increasing B8 spiral", kind.name()),
        seed,
        8.0,
        SPIRAL_OIL_C,
    );
    s.initial_bow.push(InitialBow {
        hot_spot: "B8-journal".into(),
        offset_um: 40.0,
        angle_deg: 0.0,
    });
    match kind {
        SpiralKind::Increasing => {}
        SpiralKind::ThroughLoadSteps => {
            for (at_s, angle_deg) in [(3600.0, 130.0), (9000.0, 250.0)] {
                s.load_step.push(LoadStep {
                    at_s,
                    probe: None,
                    bearing: Some("B8".into()),
                    size_um_pp: 20.0,
                    angle_deg,
                    settling_fraction: 1.0 / 3.0,
                    settling_tau_s: 900.0,
                });
            }
        }
        SpiralKind::LowSnr => s.noise.sigma_um_pp = 3.0,
        SpiralKind::FrozenSecondProbe => s.freeze.push(Freeze {
            probe: "B8Y".into(),
            start_s: 3600.0,
            end_s: None,
        }),
        SpiralKind::Rub => {
            s.profile = vec![steady(4.0 * 3600.0, 3000.0, SPIRAL_OIL_C)];
            s.hot_spot_params.push(HotSpotParams {
                name: "B8-journal".into(),
                p: Some(RUB_P),
                q: Some(RUB_Q_PER_S),
                ..Default::default()
            });
            s.initial_bow[0].offset_um = 30.0;
        }
    }
    s
}

/// p of the rub's hot spot [-] (15 times the B8 journal's at 40 degC: a 6-min period).
pub const RUB_P: f64 = 1.6e-3;
/// q of the rub's hot spot, 1/s (a small, fast-cooling contact zone).
pub const RUB_Q_PER_S: f64 = 5.25e-2;
