//! Diagnosis (issue 12): the model's advice (oil inlet temperature, speed) for an
//! identified hot spot, and attribution by the shape of the bow across the probes.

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
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_spiralwatch"))
        .args([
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
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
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
    let mut text = std::fs::read_to_string(root().join("config/models/tg9.toml")).unwrap();
    for (name, tag, node) in spots {
        text += &format!(
            r#"
[[hot_spots]]
name = "{name}"
node = {node}
law = "displacement"
oil_bearing = "{tag}"
p = 1.0e-4
q = 0.003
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
