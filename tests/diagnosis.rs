//! Diagnosis (issue 12): the model's advice (oil inlet temperature, speed) for an
//! identified hot spot, and attribution by the shape of the bow across the probes.

#[allow(dead_code)] // each test file uses part of the shared harness
mod common;

use std::path::PathBuf;
use std::sync::Arc;

use num_complex::Complex64 as C64;
use spiralwatch::model::RotorModel;
use spiralwatch::solve::advice::{AdviceRequest, Search, advise, scaled_params};
use spiralwatch::solve::predictor::identify_pq;
use spiralwatch::solve::shape::{bow_pattern, correlation, match_score};
use spiralwatch::solve::slow::{ProbeLocation, SlowModel};
use spiralwatch::solve::{FastSolver, OperatingPoint, ThermalSpec};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tg9() -> RotorModel {
    RotorModel::load(&root().join("config/models/tg9.toml")).unwrap()
}

fn rad(rpm: f64) -> f64 {
    rpm * std::f64::consts::TAU / 60.0
}

/// Alpha of hot spot `k` at (rpm, oil) with parameters (param, q), by the `eigen`
/// command (the advice fed back to the tool an engineer would use).
fn eigen_alpha(model: &str, hot_spot: &str, rpm: f64, oil: f64, param: f64, q: f64) -> f64 {
    let out = common::succeeded(std::process::Command::new(common::BIN).args([
        "eigen",
        "--model",
        model,
        "--speed-rpm",
        &format!("{rpm}"),
        "--oil-c",
        &format!("{oil}"),
        "--hot-spot",
        hot_spot,
        "--p",
        &format!("{param:e}"),
        "--q",
        &format!("{q:e}"),
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["alpha_per_s"].as_f64().unwrap()
}

#[test]
fn oil_advice_for_the_b8_spiral_makes_it_decay_in_eigen() {
    let model = tg9();
    let k = model.hot_spot_index("B8-journal").unwrap();
    let mut solver = FastSolver::new(model.clone());
    // "Identified" values 10% above the model's at 40 degC: warmer oil is needed than
    // the model's own values would ask for.
    let (p40, q40) = model.hot_spots[k].params.at(Some(40.0));
    let req = AdviceRequest {
        hot_spot: k,
        speed_rpm: 3000.0,
        oil_c: Some(40.0),
        param: 1.1 * p40,
        q_per_s: q40,
    };
    let adv = advise(&mut solver, &req).unwrap();
    assert!(adv.alpha_now_per_s > 0.0, "{adv:?}");
    assert_eq!(adv.oil_bearing.as_deref(), Some("B8"));
    assert_eq!(adv.oil_range_c, Some([35.0, 60.0]));
    let Search::Found(t) = adv.oil else {
        panic!("no oil advice: {adv:?}")
    };
    assert!(t.value > 40.0 && t.value < 60.0, "{t:?}");
    assert!(t.alpha_per_s <= 0.0);
    // Rounded to 0.1 degC.
    assert!(((t.value * 10.0).round() - t.value * 10.0).abs() < 1e-6);
    // Fed back to `eigen` with p and q scaled as the advice does: decaying; 0.2 degC
    // colder it still grows (the advice is the nearest such temperature).
    let path = root().join("config/models/tg9.toml");
    let path = path.to_str().unwrap();
    let (p, q) = scaled_params(&model, &req, Some(t.value));
    assert!((p / model.hot_spots[k].params.at(Some(t.value)).0 - 1.1).abs() < 1e-12);
    let a = eigen_alpha(path, "B8-journal", 3000.0, t.value, p, q);
    assert!(a <= 0.0, "alpha {a} at the advised {} degC", t.value);
    let (p2, q2) = scaled_params(&model, &req, Some(t.value - 0.2));
    let a2 = eigen_alpha(path, "B8-journal", 3000.0, t.value - 0.2, p2, q2);
    assert!(a2 > 0.0, "alpha {a2} 0.2 degC below the advice");
    // With the model's own values the threshold is nearer (between 40 and 45 degC).
    let own = advise(&mut solver, &AdviceRequest { param: p40, ..req }).unwrap();
    let t_own = own.oil.value().unwrap();
    assert!(t_own > 40.0 && t_own < 45.0 && t_own < t.value, "{own:?}");
    // The speed advice: a nearest speed with alpha <= 0 at 40 degC, checked by eigen.
    let Search::Found(sp) = adv.speed else {
        panic!("no speed advice: {adv:?}")
    };
    assert!(sp.value != 3000.0 && sp.alpha_per_s <= 0.0, "{sp:?}");
    assert!(eigen_alpha(path, "B8-journal", sp.value, 40.0, req.param, req.q_per_s) <= 0.0);
}

#[test]
fn advice_says_already_stable_or_none_within_the_tables() {
    let model = tg9();
    let k = model.hot_spot_index("B8-journal").unwrap();
    let mut solver = FastSolver::new(model.clone());
    let (p45, q45) = model.hot_spots[k].params.at(Some(45.0));
    let stable = advise(
        &mut solver,
        &AdviceRequest {
            hot_spot: k,
            speed_rpm: 3000.0,
            oil_c: Some(45.0),
            param: p45,
            q_per_s: q45,
        },
    )
    .unwrap();
    assert_eq!(stable.oil, Search::AlreadyStable);
    assert_eq!(stable.speed, Search::AlreadyStable);
    // Four times the heat input: warming to 60 degC is not enough.
    let hot = advise(
        &mut solver,
        &AdviceRequest {
            hot_spot: k,
            speed_rpm: 3000.0,
            oil_c: Some(40.0),
            param: 4.0 * model.hot_spots[k].params.at(Some(40.0)).0,
            q_per_s: q45,
        },
    )
    .unwrap();
    assert_eq!(hot.oil, Search::NoneWithinTables, "{hot:?}");
    // No oil reading: no oil advice, but speed advice still.
    let blind = advise(
        &mut solver,
        &AdviceRequest {
            hot_spot: k,
            speed_rpm: 3000.0,
            oil_c: None,
            param: 2.0 * p45,
            q_per_s: q45,
        },
    )
    .unwrap();
    assert!(matches!(blind.oil, Search::NotApplicable(_)), "{blind:?}");
    // Bad input is one sentence, not a panic.
    let e = advise(
        &mut solver,
        &AdviceRequest {
            hot_spot: k,
            speed_rpm: 3000.0,
            oil_c: Some(40.0),
            param: p45,
            q_per_s: -1.0,
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("q > 0"), "{e}");
}

/// tg9 with more journal hot spots `(name, bearing tag, node)`, the heated length of
/// B8's; p and q are set per test.
pub fn tg9_with_spots(spots: &[(String, String, usize)]) -> RotorModel {
    let with: Vec<_> = spots
        .iter()
        .map(|(n, t, k)| (n.clone(), t.clone(), *k, 1.0e-4, 0.003))
        .collect();
    tg9_with_spots_pq(&with)
}

/// tg9 with more journal hot spots `(name, bearing tag, node, p, q)` (p [-], q 1/s,
/// independent of the oil temperature), the heated length of B8's.
pub fn tg9_with_spots_pq(spots: &[(String, String, usize, f64, f64)]) -> RotorModel {
    let mut text = std::fs::read_to_string(root().join("config/models/tg9.toml")).unwrap();
    for (name, tag, node, p, q) in spots {
        text += &format!(
            r#"
[[hot_spots]]
name = "{name}"
node = {node}
law = "displacement"
oil_bearing = "{tag}"
p = {p:e}
q = {q:e}
[hot_spots.shape]
kind = "thermal"
delta_t_k = 10.0
heated_length_m = 0.5
"#
        );
    }
    RotorModel::from_toml_str(
        &text,
        "tg9 + second hot spot",
        Some(&root().join("config/models")),
    )
    .unwrap()
}

/// The two-candidate train of the shape tests: tg9 with journal hot spots at B4 (LP1)
/// and B2 (HP) as well. B4's p = 1.376e-4, q = 2e-3 1/s give an increasing spiral
/// against rotation at 3000 rpm and 45 degC; B2's p, q are identified from B4's
/// exponent, so both candidates predict the same eigenvalue.
pub fn two_candidate_train() -> (Arc<RotorModel>, [ThermalSpec; 2], OperatingPoint) {
    let m0 = tg9();
    let node = |t: &str| m0.bearings.iter().find(|b| b.tag == t).unwrap().node;
    let model = Arc::new(tg9_with_spots(&[
        ("B4-journal".into(), "B4".into(), node("B4")),
        ("B2-journal".into(), "B2".into(), node("B2")),
    ]));
    let op = OperatingPoint {
        speed_rad_s: rad(3000.0),
        oil_c: Some(45.0),
    };
    let mut solver = FastSolver::new(model.clone());
    let k4 = model.hot_spot_index("B4-journal").unwrap();
    let k2 = model.hot_spot_index("B2-journal").unwrap();
    let s4 = ThermalSpec {
        param: 1.376e-4,
        q_per_s: 2e-3,
        ..ThermalSpec::from_model(&model, k4, Some(45.0))
    };
    let e4 = solver.eigenvalues(&op, &[s4]).unwrap()[0].phasor_exponent();
    let s2 = ThermalSpec::from_model(&model, k2, Some(45.0));
    let (p2, q2) = identify_pq(&mut solver, &op, &s2, e4).unwrap();
    (
        model,
        [
            s4,
            ThermalSpec {
                param: p2,
                q_per_s: q2,
                ..s2
            },
        ],
        op,
    )
}

#[test]
fn the_bow_pattern_tells_apart_two_hot_spots_with_equal_eigenvalues() {
    let (model, [s4, s2], op) = two_candidate_train();
    assert!(s2.param > 0.0 && s2.q_per_s > 0.0, "{s2:?}");
    let mut solver = FastSolver::new(model.clone());
    let e4 = solver.eigenvalues(&op, &[s4]).unwrap()[0].phasor_exponent();
    let e2 = solver.eigenvalues(&op, &[s2]).unwrap()[0].phasor_exponent();
    assert!((e4 - e2).norm() < 1e-6 * e4.norm(), "{e4} vs {e2}");
    assert!(
        e4.re > 0.0 && e4.im < 0.0,
        "increasing, against rotation: {e4}"
    );
    let probes: Vec<ProbeLocation> = model
        .bearings
        .iter()
        .flat_map(|b| {
            [45.0, 135.0].map(|a| ProbeLocation {
                node: b.node,
                angle_deg: a,
            })
        })
        .collect();
    let pat4 = bow_pattern(&mut solver, &op, &s4, e4, &probes).unwrap();
    let pat2 = bow_pattern(&mut solver, &op, &s2, e2, &probes).unwrap();
    let cross = correlation(&pat4, &pat2.iter().map(|z| Some(*z)).collect::<Vec<_>>()).unwrap();
    assert!(cross < 0.9, "patterns too alike: {cross}");
    // Spiral radii as the simulator makes them (its slow model, one hot spot active),
    // with a common bow of 10 um at 40 deg and noise of 3% of the largest radius per
    // probe: each picks its own pattern.
    for (spec, mine, other) in [(s4, &pat4, &pat2), (s2, &pat2, &pat4)] {
        let slow = SlowModel::new(&mut solver, &op, &[spec], &[], &probes).unwrap();
        let bow = C64::from_polar(10e-6, 40f64.to_radians());
        let b: Vec<C64> = slow.probe_gain.iter().map(|g| g[0] * bow * 2e6).collect();
        let big = b.iter().map(|z| z.norm()).fold(0.0, f64::max);
        let noisy: Vec<Option<C64>> = b
            .iter()
            .enumerate()
            .map(|(i, z)| Some(z + C64::from_polar(0.03 * big, 2.399 * i as f64)))
            .collect();
        let c_mine = correlation(mine, &noisy).unwrap();
        let c_other = correlation(other, &noisy).unwrap();
        assert!(c_mine > 0.97, "own pattern {c_mine}");
        assert!(c_mine > c_other + 0.05, "{c_mine} vs {c_other}");
        // Equal eigenvalue distance: the score follows the shape.
        assert!(match_score(Some(c_mine), 1.0) > match_score(Some(c_other), 1.0));
    }
}

/// What the Monitor made of a simulated trace: its status at the end, and the best
/// candidate of every spiral event that names one.
struct Attribution {
    status: spiralwatch::monitor::MachineStatus,
    named: Vec<String>,
}

/// Simulates `hours` of the two-candidate train at 3000 rpm and 45 degC with only
/// `truth` active (its bow offset by 8 um, 0.5 um pp noise), on the 18 probes of the
/// tg9 machine, and runs the Monitor over it with `model`'s predictor for both
/// candidates; `shape`: the predictor knows the probes (bow patterns), else it ranks
/// by eigenvalue alone.
fn attribute(model: &Arc<RotorModel>, truth: &str, hours: f64, shape: bool) -> Attribution {
    attribute_with(model, truth, hours, shape, false)
}

/// [`attribute`]; `old_state`: half way through, the Monitor's state is saved,
/// stripped of the bow patterns and the ranking (as a build before shape attribution
/// saved it: same snapshot version, fields absent) and restored into a new Monitor,
/// which runs the rest.
fn attribute_with(
    model: &Arc<RotorModel>,
    truth: &str,
    hours: f64,
    shape: bool,
    old_state: bool,
) -> Attribution {
    use spiralwatch::config::machine::probe_location;
    use spiralwatch::monitor::Monitor;
    use spiralwatch::monitor::config::{MachineConfig, MonitorConfig};
    use spiralwatch::monitor::predict::Predictor;
    use spiralwatch::solve::ModelPredictor;

    let path = root().join("config/machines/tg9.toml");
    let mut cfg =
        MachineConfig::from_toml_str(&std::fs::read_to_string(&path).unwrap(), "tg9").unwrap();
    cfg.hot_spots = vec!["B4-journal".into(), "B2-journal".into()];
    let scenario: spiralwatch::sim::Scenario = toml::from_str(&format!(
        r#"
name = "two candidates, {truth} active"
start = "2026-03-01T06:00:00Z"
sample_interval_s = 10.0
seed = 7
hot_spots = ["{truth}"]
[[unbalance]]
node = 200
magnitude_kg_m = 0.02
angle_deg = 30.0
[[initial_bow]]
hot_spot = "{truth}"
offset_um = 8.0
angle_deg = 0.0
[[profile]]
duration_s = {:.1}
speed_rpm = 3000.0
oil_c = 45.0
[noise]
sigma_um_pp = 0.5
oil_sigma_c = 0.05
"#,
        hours * 3600.0
    ))
    .unwrap();
    let mut samples = Vec::new();
    spiralwatch::sim::simulate(&cfg, model.clone(), &scenario, |s| {
        samples.push(s);
        Ok::<(), std::io::Error>(())
    })
    .unwrap();
    let predictors = || {
        let mut pred = ModelPredictor::new(model.clone(), &cfg.hot_spots).unwrap();
        if shape {
            let probes = cfg
                .probes
                .iter()
                .map(|p| {
                    (
                        p.id.clone(),
                        probe_location(p, cfg.rotation, model).unwrap(),
                    )
                })
                .collect();
            pred = pred.with_probes(probes);
        }
        let mut preds: std::collections::HashMap<String, Box<dyn Predictor>> = Default::default();
        preds.insert(cfg.machine.clone(), Box::new(pred));
        preds
    };
    let machine = cfg.machine.clone();
    let config = MonitorConfig::new(vec![cfg.clone()]).unwrap();
    let mut mon = Monitor::new(config.clone(), predictors());
    let mut events = Vec::new();
    let half = samples.len() / 2;
    for (i, s) in samples.iter().enumerate() {
        if old_state && i == half {
            let mut snap = mon.snapshot();
            let mut state: ciborium::Value = ciborium::from_reader(snap.state.as_slice()).unwrap();
            let mut stripped = 0;
            for (k, machines) in state.as_map_mut().unwrap() {
                if k.as_text() != Some("machines") {
                    continue;
                }
                for m in machines.as_array_mut().unwrap() {
                    for (k, model) in m.as_map_mut().unwrap() {
                        if k.as_text() == Some("model") {
                            let fields = model.as_map_mut().unwrap();
                            let n = fields.len();
                            fields.retain(|(k, _)| {
                                !matches!(k.as_text(), Some("patterns" | "ranking"))
                            });
                            stripped += n - fields.len();
                        }
                    }
                }
            }
            assert_eq!(stripped, 2, "the saved state has patterns and ranking");
            snap.state.clear();
            ciborium::into_writer(&state, &mut snap.state).unwrap();
            mon = Monitor::restore(config.clone(), predictors(), snap).unwrap();
        }
        mon.ingest(s, &mut events);
    }
    Attribution {
        status: mon.status(&machine).unwrap(),
        named: events
            .iter()
            .filter_map(|e| e.spiral().and_then(|d| d.best_candidate.clone()))
            .collect(),
    }
}

/// tg9 with the two journal hot spots of [`two_candidate_train`] (B4 and B2, p and q
/// chosen for equal eigenvalues), and the operating point they were matched at.
fn two_candidate_model() -> (Arc<RotorModel>, OperatingPoint) {
    let (m, [s4, s2], op) = two_candidate_train();
    let node = |t: &str| m.bearings.iter().find(|b| b.tag == t).unwrap().node;
    let model = Arc::new(tg9_with_spots_pq(&[
        (
            "B4-journal".into(),
            "B4".into(),
            node("B4"),
            s4.param,
            s4.q_per_s,
        ),
        (
            "B2-journal".into(),
            "B2".into(),
            node("B2"),
            s2.param,
            s2.q_per_s,
        ),
    ]));
    (model, op)
}

/// Attribution by shape on simulated traces (issue 12, Deliver 3): two candidate hot
/// spots at different bearings (B4 on LP1, B2 on HP) whose p and q make their
/// predicted eigenvalues equal, so the eigenvalue distance cannot tell them apart;
/// the simulator makes a trace of each with only that hot spot active (its probe
/// radii follow the model's bow response), and the Monitor's ranking by match score
/// names the right one for each, while by eigenvalue alone both score the same.
#[test]
fn the_monitor_attributes_by_shape_two_candidates_with_equal_eigenvalues() {
    let (model, op) = two_candidate_model();
    let mut solver = FastSolver::new(model.clone());
    let spec =
        |name: &str| ThermalSpec::from_model(&model, model.hot_spot_index(name).unwrap(), op.oil_c);
    let e4 = solver.eigenvalues(&op, &[spec("B4-journal")]).unwrap()[0].phasor_exponent();
    let e2 = solver.eigenvalues(&op, &[spec("B2-journal")]).unwrap()[0].phasor_exponent();
    println!(
        "B4 {e4}, B2 {e2} 1/s: e-folding {:.0} min, period {:.0} min",
        1.0 / e4.re / 60.0,
        std::f64::consts::TAU / e4.im.abs() / 60.0
    );
    assert!((e4 - e2).norm() < 1e-4 * e4.norm(), "{e4} vs {e2}");
    let hours = 2.5;
    for (truth, other) in [("B4-journal", "B2-journal"), ("B2-journal", "B4-journal")] {
        let a = attribute(&model, truth, hours, true);
        let st = &a.status;
        let r = |h: &str| st.ranking.iter().find(|r| r.hot_spot == h).unwrap().clone();
        let (mine, theirs) = (r(truth), r(other));
        println!("{truth} active: {:?}", st.ranking);
        assert_eq!(
            st.best_candidate.as_deref(),
            Some(truth),
            "{:?}",
            st.ranking
        );
        assert_eq!(st.ranking[0].hot_spot, truth);
        // The eigenvalue cannot decide: both are as far from the measured exponent
        // (well within the fit's uncertainty of each other).
        assert!(
            (mine.eigenvalue_distance - theirs.eigenvalue_distance).abs() < 0.1,
            "{mine:?} {theirs:?}"
        );
        // The shape does.
        let (c_mine, c_theirs) = (
            mine.shape_correlation.unwrap(),
            theirs.shape_correlation.unwrap(),
        );
        assert!(c_mine > 0.95, "own pattern {c_mine}");
        assert!(c_mine > c_theirs + 0.05, "{c_mine} vs {c_theirs}");
        assert!(mine.match_score > theirs.match_score);
        // Every event that names a candidate names the right one.
        assert!(!a.named.is_empty(), "no event named a candidate");
        assert!(a.named.iter().all(|n| n == truth), "{:?}", a.named);
        // By eigenvalue alone (no probe positions) the two score the same, so the
        // ranking cannot tell which bearing it is.
        let blind = attribute(&model, truth, hours, false);
        let b = &blind.status.ranking;
        assert!(b.iter().all(|r| r.shape_correlation.is_none()), "{b:?}");
        assert!(
            (b[0].match_score - b[1].match_score).abs() < 0.01,
            "eigenvalue alone separates them: {b:?}"
        );
    }
}

/// A Monitor restored from a state saved before it compared shapes (no patterns in
/// it) asks the predictor for the patterns again and ranks by shape from there on.
#[test]
fn a_state_saved_without_patterns_is_ranked_by_shape_after_restore() {
    let (model, _) = two_candidate_model();
    let a = attribute_with(&model, "B4-journal", 2.5, true, true);
    let r = &a.status.ranking;
    assert_eq!(
        a.status.best_candidate.as_deref(),
        Some("B4-journal"),
        "{r:?}"
    );
    assert!(r.iter().all(|c| c.shape_correlation.is_some()), "{r:?}");
    assert!(a.named.iter().all(|n| n == "B4-journal"), "{:?}", a.named);
}

/// Events of a replay of `trace` with `config` (JSON values).
fn replay_events(trace: &str, config: &str) -> Vec<serde_json::Value> {
    let setup = spiralwatch::replay::load_setup(&root().join(config)).unwrap();
    let mut reader = spiralwatch::io::trace::TraceReader::open(&[root().join(trace)]).unwrap();
    let mut out = Vec::new();
    spiralwatch::replay::replay(setup, &mut reader, &mut out, None, |_, _| {}).unwrap();
    String::from_utf8(out)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn the_demo_tells_direction_period_hot_spot_margin_and_oil_advice_soon_after_the_warning() {
    let events = replay_events("replay/b8_increasing.mcap", "config/machines/tg9.toml");
    let level = |e: &serde_json::Value| e["level"].as_str().unwrap().to_string();
    let first_warning = events
        .iter()
        .find(|e| level(e) == "warning" || level(e) == "alarm")
        .expect("a warning")["stamp_ns"]
        .as_i64()
        .unwrap();
    let within = 15 * 60 * 1_000_000_000i64;
    let told = events
        .iter()
        .filter(|e| {
            let t = e["stamp_ns"].as_i64().unwrap();
            t >= first_warning && t <= first_warning + within
        })
        .find(|e| {
            e["measured"]["direction"].is_string()
                && e["measured"]["spiral_period_s"].is_number()
                && e["best_candidate"] == "B8-journal"
                && e["stability_margin"].is_number()
                && e["advice"]["oil_inlet_temperature_c"].is_number()
        })
        .unwrap_or_else(|| panic!("nothing complete within 15 min of the warning: {events:#?}"));
    let msg = told["message"].as_str().unwrap();
    for word in [
        "with rotation",
        "period",
        "B8-journal",
        "stability margin",
        "oil inlet temperature",
    ] {
        assert!(msg.contains(word), "{word:?} missing from {msg:?}");
    }
    // A diagnosis update is one of the events, and never changes the level.
    let diag: Vec<_> = events
        .iter()
        .filter(|e| e["reason"] == "diagnosis")
        .collect();
    assert!(!diag.is_empty());
    for d in &diag {
        assert_eq!(d["level"], d["previous_level"]);
        assert!(d["changes"].as_array().is_some_and(|c| !c.is_empty()));
    }
    // The advice fed back to `eigen`, p and q scaled as the advice does: decaying.
    let model = tg9();
    let k = model.hot_spot_index("B8-journal").unwrap();
    let t_adv = told["advice"]["oil_inlet_temperature_c"].as_f64().unwrap();
    let t0 = told["advice"]["from_oil_inlet_temperature_c"]
        .as_f64()
        .unwrap();
    let rpm = told["advice"]["from_speed_rpm"].as_f64().unwrap();
    let req = AdviceRequest {
        hot_spot: k,
        speed_rpm: rpm,
        oil_c: Some(t0),
        param: told["identified"]["p"].as_f64().unwrap(),
        q_per_s: told["identified"]["q_per_s"].as_f64().unwrap(),
    };
    assert!(t_adv > t0, "warmer oil stabilises: {t_adv} vs {t0}");
    let (p, q) = scaled_params(&model, &req, Some(t_adv));
    let path = root().join("config/models/tg9.toml");
    let a = eigen_alpha(path.to_str().unwrap(), "B8-journal", rpm, t_adv, p, q);
    assert!(a <= 0.0, "alpha {a} at the advised {t_adv} degC");
}

/// A steady spiral: constant radius, one turn in 2 h, noise 1 um pp, 24 h at 10 s, on a
/// model-free machine with `levels.growth_horizon_s` set to `growth_horizon_s`: the
/// events and the time of the first sample, ns.
fn a_day_of_steady_spiral(growth_horizon_s: f64) -> (Vec<spiralwatch::monitor::event::Event>, i64) {
    use spiralwatch::monitor::Monitor;
    use spiralwatch::monitor::config::{MachineConfig, MonitorConfig};
    use spiralwatch::sample::{Sample, Vector1X};
    let mut cfg = MachineConfig::model_free("m1", 3000.0);
    cfg.levels.growth_horizon_s = growth_horizon_s;
    cfg.probes = (0..2)
        .map(|i| spiralwatch::monitor::config::ProbeConfig {
            id: format!("P{i}"),
            bearing: None,
            node: None,
            angle_deg: 45.0 + 90.0 * i as f64,
        })
        .collect();
    let mut mon = Monitor::new(
        MonitorConfig::new(vec![cfg]).unwrap(),
        std::collections::HashMap::new(),
    );
    let t0 = 1_765_584_000_000_000_000i64;
    let rate = -std::f64::consts::TAU / 7200.0;
    let mut state = 12345u64;
    let mut noise = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0
    };
    let mut events = Vec::new();
    for k in 0..(24 * 360) {
        let t = k as f64 * 10.0;
        for p in 0..2 {
            let x0 = C64::new(60.0, -20.0 + 30.0 * p as f64);
            let b = C64::from_polar(25.0 - 8.0 * p as f64, 0.3 + 1.7 * p as f64);
            let x = x0 + b * C64::new(0.0, rate * t).exp() + C64::new(noise(), noise());
            let s = Sample::Vector(Vector1X {
                stamp_ns: t0 + (t * 1e9) as i64,
                machine: "m1".into(),
                probe: format!("P{p}"),
                speed_rpm: 3000.0,
                amplitude_um_pp: x.norm(),
                phase_lag_deg: -x.arg().to_degrees(),
            });
            mon.ingest(&s, &mut events);
        }
    }
    (events, t0)
}

/// Level changes of `events`: (s after `t0`, from, to).
fn level_changes(
    events: &[spiralwatch::monitor::event::Event],
    t0: i64,
) -> Vec<(
    i64,
    spiralwatch::monitor::event::Level,
    spiralwatch::monitor::event::Level,
)> {
    events
        .iter()
        .filter(|e| e.level != e.previous_level)
        .map(|e| ((e.stamp_ns - t0) / 1_000_000_000, e.previous_level, e.level))
        .collect()
}

#[test]
fn a_day_of_steady_spiral_stays_at_watch_with_at_most_one_event_per_ten_minutes() {
    use spiralwatch::monitor::event::Level;
    // Without the physical floor on growth (a growth horizon no rate falls short of)
    // the statistically significant but tiny fitted rates used to chatter into
    // warning. The materiality gate of the trend (the spiral's radius must grow by a
    // stated margin within the window, docs/trends.md) now keeps them out by itself.
    let (unfloored, t0) = a_day_of_steady_spiral(1e30);
    let before = level_changes(&unfloored, t0);
    let warnings = before.iter().filter(|c| c.2 == Level::Warning).count();
    eprintln!("steady spiral, 24 h, no floor: {warnings} warnings, level changes {before:?}");
    assert_eq!(warnings, 0, "{before:?}");

    let (events, t0) = a_day_of_steady_spiral(
        spiralwatch::monitor::config::LevelConfig::default().growth_horizon_s,
    );
    assert!(!events.is_empty(), "the spiral is seen");
    // No false warning on a spiral that does not grow (EEMUA 191 / ISA-18.2: no
    // chattering): the fitted growth rates of order 1e-6 1/s (doubling in days) are
    // below the physical floor levels.growth_horizon_s, so the level never leaves
    // watch, and it changes once (normal -> watch).
    let highest = events.iter().map(|e| e.level).max().unwrap();
    let changes = level_changes(&events, t0);
    eprintln!("steady spiral, 24 h: highest {highest:?}, level changes {changes:?}");
    assert!(highest <= Level::Watch, "false warning: {changes:?}");
    assert_eq!(changes.len(), 1, "level changes (s, from, to): {changes:?}");
    // The watch says what is seen: a steady rotating vector (watch needs the rotation
    // established, so it is told with the level change, not by a later update).
    let watch = events
        .iter()
        .find(|e| e.level == Level::Watch)
        .and_then(|e| e.spiral())
        .and_then(|d| d.trend);
    assert_eq!(
        watch,
        Some(spiralwatch::monitor::trend::Trend::SteadyRotating),
        "{events:#?}"
    );
    let stamps: Vec<i64> = events.iter().map(|e| e.stamp_ns).collect();
    for w in stamps.windows(2) {
        assert!(
            w[1] - w[0] >= 600_000_000_000,
            "two events {} s apart: {:#?}",
            (w[1] - w[0]) / 1_000_000_000,
            events
        );
    }
}

/// A model-free machine first seen during a run-up to `rated` rpm (from 10 % of it, in
/// 20 min), then 3 h of an increasing spiral at rated speed with +-4 rpm of speed
/// noise: (rejected samples, alert, danger, level) at the end.
fn run_up_then_spiral(rated: f64) -> (u64, f64, f64, spiralwatch::monitor::event::Level) {
    use spiralwatch::monitor::Monitor;
    use spiralwatch::monitor::config::MonitorConfig;
    use spiralwatch::sample::{Sample, Vector1X};
    let mut mon = Monitor::new(
        MonitorConfig {
            accept_unconfigured: true,
            ..MonitorConfig::default()
        },
        std::collections::HashMap::new(),
    );
    let t0 = 1_765_584_000_000_000_000i64;
    let mut state = 99u64;
    let mut noise = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0
    };
    let mut events = Vec::new();
    let ramp_s = 1200.0;
    let rate = std::f64::consts::TAU / 5400.0;
    for k in 0..((ramp_s + 3.0 * 3600.0) / 10.0) as usize {
        let t = k as f64 * 10.0;
        let (speed, x) = if t < ramp_s {
            let f = t / ramp_s;
            (
                rated * (0.1 + 0.9 * f),
                C64::from_polar(20.0 + 20.0 * f, 0.5),
            )
        } else {
            let ts = t - ramp_s;
            let b = C64::from_polar(10.0, 0.2) * C64::new(1.5e-4 * ts, rate * ts).exp();
            (rated + 4.0 * noise(), C64::new(40.0, 10.0) + b)
        };
        for p in ["P1", "P2"] {
            let x = if p == "P2" { x * C64::new(0.0, 0.8) } else { x };
            let x = x + C64::new(0.3 * noise(), 0.3 * noise());
            let s = Sample::Vector(Vector1X {
                stamp_ns: t0 + (t * 1e9) as i64,
                machine: "m1".into(),
                probe: p.into(),
                speed_rpm: speed,
                amplitude_um_pp: x.norm(),
                phase_lag_deg: -x.arg().to_degrees(),
            });
            mon.ingest(&s, &mut events);
        }
    }
    let st = mon.status("m1").unwrap();
    (
        mon.counters().rejected,
        st.alert_um_pp,
        st.danger_um_pp,
        st.level,
    )
}

#[test]
fn a_model_free_machine_learns_its_speed_class_from_steady_running_not_the_run_up() {
    use spiralwatch::monitor::config::{ISO_20816_2_SHAFT_ZONES, iso_defaults};
    use spiralwatch::monitor::event::Level;
    for rated in [3000.0, 3600.0] {
        let (rejected, alert, danger, level) = run_up_then_spiral(rated);
        assert_eq!(rejected, 0, "{rated} rpm: samples rejected");
        let (a, d) = iso_defaults(rated).unwrap();
        assert_eq!((alert, danger), (a, d), "{rated} rpm: ISO class");
        // The run-up started at 10 % of rated, nearest class 1500 rpm: not kept.
        assert_ne!(
            (alert, danger),
            (ISO_20816_2_SHAFT_ZONES[0].2, ISO_20816_2_SHAFT_ZONES[0].3)
        );
        assert!(
            level >= Level::Warning,
            "{rated} rpm: the spiral is seen ({level:?})"
        );
    }
}
