//! Acceptance tests of the physics engine (issue 2): the paper's verification case
//! (PHYSICS.md §7) with both solvers, fast-vs-dense agreement on the shipped models,
//! stability charts, natural frequencies against independent computations, and bad
//! model files.

use std::path::Path;

use num_complex::Complex64 as C64;
use spiralwatch::model::RotorModel;
use spiralwatch::monitor::predict::{HeatLaw, Predictor};
use spiralwatch::solve::chart::threshold;
use spiralwatch::solve::{FastSolver, ModelPredictor, OperatingPoint, ThermalSpec, dense, modes};

const W0: f64 = 2.0 * std::f64::consts::PI * 1000.0 / 60.0;

fn kellenberger() -> RotorModel {
    RotorModel::load(Path::new("config/models/kellenberger.toml")).unwrap()
}

fn tg9() -> RotorModel {
    RotorModel::load(Path::new("config/models/tg9.toml")).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

#[test]
fn table1_reference_values_with_both_solvers() {
    let m = kellenberger();
    let data: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string("tests/data/kellenberger_table1.json").unwrap(),
    )
    .unwrap();
    let mut fast = FastSolver::new(m.clone());
    for ex in data["examples"].as_array().unwrap() {
        let om = ex["Omega"].as_f64().unwrap();
        let op = OperatingPoint {
            speed_rad_s: om * W0,
            oil_c: None,
        };
        let mut spec = ThermalSpec::from_model(&m, 0, None);
        spec.param = ex["p"].as_f64().unwrap();
        spec.q_per_s = data["q_over_omega0"].as_f64().unwrap() * W0;
        let f = fast.eigenvalues(&op, &[spec]).unwrap()[0];
        let d = dense::thermal_eigenvalues(&m, &op, &[spec]).unwrap();
        for (name, ev) in [("fast", f), ("dense", d.eigenvalues[0])] {
            let alpha = ev.alpha_per_s / W0 * 1e5;
            let nu = ev.nu_rad_s() / W0;
            let r = &ex["reference"];
            let p = &ex["paper"];
            // The reference to the digits shown in PHYSICS.md (6 and 8 decimals).
            assert!(
                (alpha - r["alpha_1e5"].as_f64().unwrap()).abs() <= 0.5e-6,
                "{name} ex {}: alpha {alpha}",
                ex["ex"]
            );
            assert!(
                (nu - r["nu"].as_f64().unwrap()).abs() <= 0.5e-8,
                "{name} ex {}: nu {nu}",
                ex["ex"]
            );
            // The paper's tolerances and signs.
            assert!(
                (alpha - p["alpha_1e5"].as_f64().unwrap()).abs() <= 0.3,
                "{name}: alpha {alpha} vs paper"
            );
            assert!(
                (nu - p["nu"].as_f64().unwrap()).abs() <= 1e-5,
                "{name}: nu {nu} vs paper"
            );
            assert_eq!(alpha.signum(), p["alpha_1e5"].as_f64().unwrap().signum());
            let t_h = ev.period_s() / 3600.0;
            assert!(
                (t_h - r["T_h"].as_f64().unwrap()).abs() <= 0.5e-5,
                "{name}: T {t_h}"
            );
            assert!(nu < om, "the paper's spirals turn against rotation");
        }
        // The unpolished dense root is already close: the balancing works.
        assert!(
            (d.raw[0].re - f.alpha_per_s).abs() <= 1e-6 * W0 * 1e-5,
            "raw dense root {:?}",
            d.raw[0]
        );
    }
}

#[test]
fn verify_command_logic_passes() {
    let (rows, freqs, nat) = spiralwatch::cli::verify::compute(&kellenberger()).unwrap();
    let failures: Vec<_> = rows
        .iter()
        .flat_map(|r| r.failures.clone())
        .chain(nat)
        .collect();
    assert!(failures.is_empty(), "{failures:?}");
    assert!(
        (freqs[0] - 0.4714045).abs() < 1e-6 && (freqs[1] - 1.3333333).abs() < 1e-6,
        "{freqs:?}"
    );
}

#[test]
fn kellenberger_natural_frequencies_eq17() {
    let m = kellenberger();
    let list = modes::modes(
        &m,
        &OperatingPoint {
            speed_rad_s: 0.0,
            oil_c: None,
        },
        true,
        100.0,
    )
    .unwrap();
    let f: Vec<f64> = list.iter().map(|x| x.eigenvalue.im / W0).collect();
    // Each frequency twice (h and v planes).
    assert_eq!(f.len(), 4, "{f:?}");
    for (k, want) in [(48.0f64 / 216.0).sqrt(), (384.0f64 / 216.0).sqrt()]
        .iter()
        .enumerate()
    {
        assert!(
            rel(f[2 * k], *want) < 1e-9 && rel(f[2 * k + 1], *want) < 1e-9,
            "{f:?}"
        );
    }
}

/// A Kellenberger variant with a second hot spot at the right mass (velocity law).
fn kellenberger_two_hot_spots() -> RotorModel {
    let text = std::fs::read_to_string("config/models/kellenberger.toml").unwrap()
        + r#"
[[hot_spots]]
name = "right-mass"
node = 3
law = "velocity"
p = 4e-4
q = 0.2
[hot_spots.shape]
kind = "vector"
nodes = [1, 3]
deflection = [0.5, 1.0]
"#;
    RotorModel::from_toml_str(&text, "kellenberger+right", None).unwrap()
}

fn assert_agree(m: &RotorModel, op: &OperatingPoint, specs: &[ThermalSpec], fast: &mut FastSolver) {
    let f = fast.eigenvalues(op, specs).unwrap();
    let d = dense::thermal_eigenvalues(m, op, specs).unwrap();
    for (a, b) in f.iter().zip(&d.eigenvalues) {
        let la = C64::new(a.alpha_per_s, a.nu_rad_s());
        let lb = C64::new(b.alpha_per_s, b.nu_rad_s());
        assert!((la - lb).norm() <= 1e-9 * la.norm(), "lambda {la} vs {lb}");
        assert!(
            rel(a.alpha_per_s, b.alpha_per_s) <= 1e-9,
            "alpha {} vs {} ({} at {} rad/s)",
            a.alpha_per_s,
            b.alpha_per_s,
            m.name,
            op.speed_rad_s
        );
        assert!(
            (a.spiral_rate_rad_s - b.spiral_rate_rad_s).abs()
                <= 1e-9 * a.spiral_rate_rad_s.abs().max(a.alpha_per_s.abs())
        );
        // The dense root before polishing is the same root.
        let raw = d
            .raw
            .iter()
            .map(|r| (r - lb).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(
            raw <= 1e-6 * lb.norm().max(1.0),
            "raw dense root off by {raw}"
        );
    }
}

#[test]
fn fast_matches_dense_on_kellenberger_for_laws_speeds_and_two_hot_spots() {
    let m = kellenberger_two_hot_spots();
    let mut fast = FastSolver::new(m.clone());
    // Speeds below, near (0.4714) and between the criticals, and above the second.
    for om in [0.3, 0.46, 0.4714, 0.9, 1.3, 1.6] {
        let op = OperatingPoint {
            speed_rad_s: om * W0,
            oil_c: None,
        };
        for (law, p, q) in [
            (HeatLaw::Displacement, 1.2e-3, 0.1),
            (HeatLaw::Velocity, 5e-4, 0.3),
            (HeatLaw::Angle(45.0), 2e-3, 0.05),
            (HeatLaw::Acceleration, 1e-7, 0.2),
        ] {
            let spec = ThermalSpec {
                hot_spot: 0,
                law,
                param: p,
                q_per_s: q,
            };
            assert_agree(&m, &op, &[spec], &mut fast);
        }
        let two = [
            ThermalSpec::from_model(&m, 0, None),
            ThermalSpec::from_model(&m, 1, None),
        ];
        assert_agree(&m, &op, &two, &mut fast);
    }
}

#[test]
fn fast_matches_dense_on_tg9() {
    let m = tg9();
    let mut fast = FastSolver::new(m.clone());
    // Rated speed at two oil temperatures, and 780 rpm next to the threshold peak of a
    // critical speed; both hot spots alone and together, other laws and parameters.
    let rpm = |r: f64| r * std::f64::consts::PI / 30.0;
    let b8 = ThermalSpec::from_model(&m, 0, Some(40.0));
    let sr = ThermalSpec::from_model(&m, 1, Some(40.0));
    let cases: Vec<(OperatingPoint, Vec<ThermalSpec>)> = vec![
        (
            OperatingPoint {
                speed_rad_s: rpm(3000.0),
                oil_c: Some(40.0),
            },
            vec![b8, sr],
        ),
        (
            OperatingPoint {
                speed_rad_s: rpm(780.0),
                oil_c: Some(52.0),
            },
            vec![ThermalSpec {
                law: HeatLaw::Velocity,
                param: 3e-4,
                q_per_s: 2e-3,
                ..b8
            }],
        ),
        (
            OperatingPoint {
                speed_rad_s: rpm(2350.0),
                oil_c: None,
            },
            vec![ThermalSpec {
                param: 2e-10,
                q_per_s: 5e-3,
                ..sr
            }],
        ),
    ];
    for (op, specs) in cases {
        assert_agree(&m, &op, &specs, &mut fast);
    }
}

#[test]
fn chart_threshold_gives_alpha_zero_and_matches_first_order_for_small_p() {
    for (m, hs, speeds) in [
        (
            kellenberger(),
            0usize,
            vec![0.2 * W0, 0.4 * W0, 1.0 * W0, 1.2 * W0],
        ),
        (tg9(), 0usize, vec![104.7, 200.0, 314.159]),
    ] {
        let mut fast = FastSolver::new(m.clone());
        for w in speeds {
            let op = OperatingPoint {
                speed_rad_s: w,
                oil_c: Some(45.0),
            };
            let spec = ThermalSpec::from_model(&m, hs, Some(45.0));
            let t = threshold(&mut fast, &op, &spec).unwrap();
            let exact = t.exact.expect("a threshold exists here");
            // Fed back: p = threshold * q gives alpha = 0.
            let on = ThermalSpec {
                param: exact * spec.q_per_s,
                ..spec
            };
            let ev = fast.eigenvalues(&op, &[on]).unwrap()[0];
            assert!(
                ev.alpha_per_s.abs() <= 1e-9 * spec.q_per_s,
                "alpha {} on the threshold of {} at {w}",
                ev.alpha_per_s,
                m.name
            );
            // Just above the threshold the spiral increases, just below it decreases.
            let mut scaled = |k: f64| {
                let spec = ThermalSpec {
                    param: k * on.param,
                    ..on
                };
                fast.eigenvalues(&op, &[spec]).unwrap()[0]
            };
            let up = scaled(1.01);
            let down = scaled(0.99);
            assert!(up.alpha_per_s > 0.0 && down.alpha_per_s < 0.0);
            // First order agrees where p is small: within 1 % here, and ten times closer
            // (the error is of order p) when q, and with it the threshold p, is ten
            // times smaller.
            let err = rel(t.first_order.unwrap(), exact);
            assert!(
                err < 1e-2,
                "first order {:?} vs exact {exact} for {} at {w}",
                t.first_order,
                m.name
            );
            let small = threshold(
                &mut fast,
                &op,
                &ThermalSpec {
                    q_per_s: spec.q_per_s / 10.0,
                    ..spec
                },
            )
            .unwrap();
            let err_small = rel(small.first_order.unwrap(), small.exact.unwrap());
            assert!(
                err_small < err / 5.0 || err_small < 1e-7,
                "first-order error {err_small} at q/10 vs {err} at q ({} at {w})",
                m.name
            );
        }
    }
}

#[test]
fn slipring_acceleration_law_has_no_threshold_where_re_h_is_positive() {
    let m = tg9();
    let mut fast = FastSolver::new(m.clone());
    let spec = ThermalSpec::from_model(&m, 1, Some(45.0));
    let t = threshold(
        &mut fast,
        &OperatingPoint {
            speed_rad_s: 314.159,
            oil_c: Some(45.0),
        },
        &spec,
    )
    .unwrap();
    assert_eq!(t.exact, None);
    // And indeed a large p* does not destabilise it there.
    let ev = fast
        .eigenvalues(
            &OperatingPoint {
                speed_rad_s: 314.159,
                oil_c: Some(45.0),
            },
            &[ThermalSpec {
                param: 1e-9,
                ..spec
            }],
        )
        .unwrap()[0];
    assert!(ev.alpha_per_s < 0.0);
}

#[test]
fn identification_recovers_the_models_p_and_q() {
    let mut pred = ModelPredictor::new(tg9(), &[]).unwrap();
    for oil in [40.0, 45.0, 50.0] {
        let preds = pred.predict(3000.0, Some(oil)).unwrap();
        for c in &preds {
            let id = pred
                .identify(&c.hot_spot, 3000.0, Some(oil), c.phasor_exponent())
                .unwrap();
            assert!(
                rel(id.p, c.p) < 1e-6 && rel(id.q_per_s, c.q_per_s) < 1e-6,
                "{} at {oil}: {id:?} vs p {} q {}",
                c.hot_spot,
                c.p,
                c.q_per_s
            );
        }
        // B8's margin changes sign between 45 and 40 degC, as the model file says.
        let b8 = &preds[0];
        let id = pred
            .identify(&b8.hot_spot, 3000.0, Some(oil), b8.phasor_exponent())
            .unwrap();
        let margin = id.margin.unwrap();
        assert_eq!(
            margin > 0.0,
            b8.alpha_per_s < 0.0,
            "margin {margin} at {oil} degC"
        );
    }
}

/// A uniform simply supported Euler-Bernoulli beam of `n` elements.
fn uniform_beam(n: usize) -> RotorModel {
    let text = format!(
        r#"name = "beam"
[options]
shear = false
rotary_inertia = false
gyroscopic = false
[materials.steel]
e_pa = 2.1e11
poisson = 0.3
density_kg_m3 = 7850.0
[[shaft]]
length_m = {}
od_m = 0.1
count = {n}
[[supports]]
node = 0
[[supports]]
node = {n}
"#,
        2.0 / n as f64
    );
    RotorModel::from_toml_str(&text, "beam", None).unwrap()
}

#[test]
fn uniform_beam_frequencies_converge_to_the_closed_form() {
    let (e, rho, d, l) = (2.1e11f64, 7850.0f64, 0.1f64, 2.0f64);
    let (i, a) = (
        std::f64::consts::PI * d.powi(4) / 64.0,
        std::f64::consts::PI * d * d / 4.0,
    );
    let exact: Vec<f64> = (1..=3)
        .map(|k| {
            (k as f64 * std::f64::consts::PI / l).powi(2) * (e * i / (rho * a)).sqrt()
                / (2.0 * std::f64::consts::PI)
        })
        .collect();
    let mut last_err = [f64::INFINITY; 3];
    for n in [4, 8, 16] {
        let list = modes::modes(
            &uniform_beam(n),
            &OperatingPoint {
                speed_rad_s: 0.0,
                oil_c: None,
            },
            true,
            1e4,
        )
        .unwrap();
        for k in 0..3 {
            let f = list[2 * k].frequency_hz;
            let err = rel(f, exact[k]);
            assert!(
                err < last_err[k],
                "mode {} does not converge: {err} after {}",
                k + 1,
                last_err[k]
            );
            last_err[k] = err;
        }
    }
    assert!(last_err.iter().all(|e| *e < 1e-4), "{last_err:?}");
}

/// tg9 with every element split into `k` equal parts (nodes renumbered).
fn refined(m: &RotorModel, k: usize) -> RotorModel {
    let mut r = m.clone();
    r.elements = m
        .elements
        .iter()
        .flat_map(|e| {
            std::iter::repeat_n(
                spiralwatch::model::Element {
                    length_m: e.length_m / k as f64,
                    ..e.clone()
                },
                k,
            )
        })
        .collect();
    r.node_z_m = vec![0.0];
    for e in &r.elements {
        r.node_z_m.push(r.node_z_m.last().unwrap() + e.length_m);
    }
    for d in &mut r.disks {
        d.node *= k;
    }
    for b in &mut r.bearings {
        b.node *= k;
    }
    r.hot_spots.clear();
    r
}

#[test]
fn tg9_modes_are_roots_of_det_z_and_converge_under_refinement() {
    let m = tg9();
    let op = OperatingPoint {
        speed_rad_s: 314.159,
        oil_c: Some(45.0),
    };
    let list = modes::modes(&m, &op, false, 50.0).unwrap();
    assert!(list.len() >= 10, "{} modes below 50 Hz", list.len());
    let mut base = FastSolver::new(m.clone());
    let mut fine2 = FastSolver::new(refined(&m, 2));
    let mut fine4 = FastSolver::new(refined(&m, 4));
    for mode in list.iter().filter(|x| x.damping_ratio < 0.3) {
        // Independent: Newton on det Z(lambda) by block LU lands on the dense eigenvalue.
        let root = base
            .structural_root(&op, mode.eigenvalue * C64::new(1.0 + 2e-4, 1e-4))
            .unwrap();
        assert!(
            (root - mode.eigenvalue).norm() <= 1e-7 * mode.eigenvalue.norm(),
            "mode {}: {root} vs {}",
            mode.number,
            mode.eigenvalue
        );
        // Refinement: the change from 1x to 2x elements is small and larger than 2x to 4x.
        let r2 = fine2.structural_root(&op, root).unwrap();
        let r4 = fine4.structural_root(&op, r2).unwrap();
        let (d12, d24) = (
            (r2 - root).norm() / root.norm(),
            (r4 - r2).norm() / root.norm(),
        );
        assert!(d12 < 1e-3, "mode {} moves {d12} when refined", mode.number);
        assert!(
            d24 < d12 || d24 < 1e-7,
            "mode {}: no convergence ({d12} then {d24})",
            mode.number
        );
    }
}

fn load_err(text: &str) -> String {
    RotorModel::from_toml_str(text, "bad.toml", None)
        .unwrap_err()
        .to_string()
}

const GOOD: &str = r#"name = "m"
[materials.steel]
e_pa = 2.1e11
poisson = 0.3
density_kg_m3 = 7850.0
[[shaft]]
length_m = 0.5
od_m = 0.1
count = 4
[[bearings]]
tag = "B1"
node = 0
speeds_rpm = [0.0, 3000.0]
kxx = [1e8, 2e8]
kxy = 0.0
kyx = 0.0
kyy = [1e8, 2e8]
cxx = 1e5
cxy = 0.0
cyx = 0.0
cyy = 1e5
[[bearings]]
tag = "B2"
node = 4
kxx = 1e8
kxy = 0.0
kyx = 0.0
kyy = 1e8
cxx = 1e5
cxy = 0.0
cyx = 0.0
cyy = 1e5
[[hot_spots]]
name = "h"
node = 2
law = "displacement"
p = 1e-4
q = 1e-3
[hot_spots.shape]
kind = "vector"
nodes = [2]
deflection = [1.0]
"#;

#[test]
fn bad_model_files_give_one_clear_error_each() {
    assert!(RotorModel::from_toml_str(GOOD, "good.toml", None).is_ok());
    // (what is replaced, by what, what the error must name)
    let cases: [(&str, &str, &[&str]); 7] = [
        ("name = \"m\"\n", "", &["bad.toml", "name", "missing"]),
        (
            "length_m = 0.5",
            "length_m = -0.5",
            &["shaft[0].length_m", "positive"],
        ),
        (
            "od_m = 0.1\n",
            "od_m = 0.1\nmaterial = \"brass\"\n",
            &["shaft[0].material", "brass"],
        ),
        (
            "speeds_rpm = [0.0, 3000.0]",
            "speeds_rpm = [3000.0, 0.0]",
            &["bearings[0].speeds_rpm", "increasing"],
        ),
        (
            "node = 2\nlaw",
            "node = 9\nlaw",
            &["hot_spots[0].node", "off the shaft"],
        ),
        (
            "kxx = [1e8, 2e8]",
            "kxx = [1e8]",
            &["bearings[0].kxx", "speeds_rpm has 2"],
        ),
        (
            "law = \"displacement\"",
            "law = \"magic\"",
            &["hot_spots[0].law", "magic"],
        ),
    ];
    for (from, to, named) in cases {
        assert!(GOOD.contains(from), "{from:?} is not in GOOD");
        let e = load_err(&GOOD.replace(from, to));
        assert!(named.iter().all(|n| e.contains(n)), "{e}");
    }
    for e in [
        load_err(&GOOD.replace("length_m = 0.5", "length_m = -0.5")),
        load_err(&GOOD.replace("law = \"displacement\"", "law = \"magic\"")),
    ] {
        assert_eq!(e.lines().count(), 1, "one sentence: {e}");
    }
}

#[test]
fn bad_model_file_exits_with_status_2() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, GOOD.replace("length_m = 0.5", "length_m = -0.5")).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_spiralwatch"))
        .args([
            "eigen",
            "--model",
            p.to_str().unwrap(),
            "--speed-rpm",
            "3000",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("shaft[0].length_m") && err.lines().count() == 1,
        "{err}"
    );
}

#[test]
fn tg9_toml_carries_the_reference_numbers() {
    let m = tg9();
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("tests/data/tg9_reference.json").unwrap())
            .unwrap();
    assert_eq!(m.elements.len(), r["shaft"].as_array().unwrap().len());
    let total: f64 = m.elements.iter().map(|e| e.length_m).sum();
    assert!((total - 41.8).abs() < 1e-9, "{total}");
    for (b, rb) in m.bearings.iter().zip(r["bearings"].as_array().unwrap()) {
        assert_eq!(b.node as u64, rb["node"].as_u64().unwrap());
        // At the tables' own oil state (45 degC for B8) the coefficients are the reference's.
        let speeds: Vec<f64> = rb["speeds"]
            .as_array()
            .map(|a| a.iter().map(|v| v.as_f64().unwrap()).collect())
            .unwrap_or_else(|| vec![314.159]);
        for (k, s) in speeds.iter().enumerate() {
            let (c, _) = b.table.at(s * 30.0 / std::f64::consts::PI, Some(45.0));
            let want = rb["kxy"]
                .as_array()
                .map(|a| a[k].as_f64().unwrap())
                .unwrap_or_else(|| rb["kxy"].as_f64().unwrap());
            assert!(
                (c.k[0][1] - want).abs() <= 1e-6 * want.abs().max(1.0),
                "{} kxy",
                b.tag
            );
        }
    }
    assert_eq!(m.hot_spots[0].node, 215);
    assert_eq!(m.hot_spots[1].node, 222);
}

#[test]
fn estimate_command_recovers_q_and_p_from_a_heat_up_history() {
    // A bow heated at c = 2e-7 m/s, removed at q = 1/600 1/s, seen every 30 s for 2 h.
    let (c, q) = (2e-7f64, 1.0 / 600.0);
    let dir = tempfile::tempdir().unwrap();
    let hist = dir.path().join("heatup.csv");
    let mut text = String::from("time_s,deflection\n");
    for k in 0..=240 {
        let t = 30.0 * k as f64;
        text.push_str(&format!("{t},{}\n", c / q * (1.0 - (-q * t).exp())));
    }
    std::fs::write(&hist, text).unwrap();
    // Orbit radius 10 um at 3000 rpm: p = c / (Omega rho), eq. (25).
    let estimate = |more: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_spiralwatch"))
            .args(["estimate", "--history", hist.to_str().unwrap()])
            .args(["--speed-rpm", "3000", "--orbit-radius-m", "1e-5"])
            .args(more)
            .output()
            .unwrap()
    };
    let out = estimate(&["--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let ls = &v["least_squares"];
    assert!(rel(ls["q_per_s"].as_f64().unwrap(), q) < 1e-4, "{v}");
    let p = c / (100.0 * std::f64::consts::PI * 1e-5);
    assert!(rel(ls["p"].as_f64().unwrap(), p) < 1e-4, "{v}");
    // The two-point formulas (23, 24) with rho_inf taken as the last sample are close
    // but biased, the history having reached 1 - e^-12 of its final value.
    assert!(
        rel(v["two_point"]["q_per_s"].as_f64().unwrap(), q) < 1e-2,
        "{v}"
    );
    // A history with a bad row is bad input.
    std::fs::write(&hist, "time_s,deflection\n0,0\n30,abc\n").unwrap();
    let out = estimate(&[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("line 3"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn verify_command_exits_zero_and_prints_table1() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_spiralwatch"))
        .args(["verify", "--json"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["pass"], true);
    assert_eq!(v["table1"].as_array().unwrap().len(), 4);
}
