//! The structured modal solver against the dense reference (every mode of the band, to
//! 1e-9, counted), the Campbell diagram (tracking, whirl, critical speeds) and the
//! `modes` / `campbell` commands.

use std::path::Path;

use num_complex::Complex64 as C64;
use spiralwatch::model::RotorModel;
use spiralwatch::sample::rpm_to_rad_s;
use spiralwatch::solve::OperatingPoint;
use spiralwatch::solve::campbell::{campbell, campbell_in_chunks, critical_speeds};
use spiralwatch::solve::modal::{ModalSolver, Whirl};
use spiralwatch::solve::modes::{self, Method, dense_band};
use spiralwatch::solve::structure::{Structure, ZBlocks, bearing_states};

fn kellenberger() -> RotorModel {
    RotorModel::load(Path::new("config/models/kellenberger.toml")).unwrap()
}

fn tg9() -> RotorModel {
    RotorModel::load(Path::new("config/models/tg9.toml")).unwrap()
}

/// The operating point at `rpm` with the oil at 45 degC.
fn at_45c(rpm: f64) -> OperatingPoint {
    OperatingPoint {
        speed_rad_s: rpm_to_rad_s(rpm),
        oil_c: Some(45.0),
    }
}

/// Structured and dense eigenvalues agree one to one, to `tol` relative; returns the
/// number of modes.
fn assert_same_modes(model: &RotorModel, op: &OperatingPoint, max_hz: f64, tol: f64) -> usize {
    let dense = dense_band(model, op, max_hz).unwrap();
    let mut solver = ModalSolver::new(model.clone());
    let set = solver.solve(op, max_hz).unwrap();
    assert_eq!(
        set.counted,
        set.eigenvalues.len(),
        "counted vs found at {} rad/s",
        op.speed_rad_s
    );
    assert_eq!(
        set.eigenvalues.len(),
        dense.len(),
        "{} at {} rad/s: structured {:?}\ndense {:?}",
        model.name,
        op.speed_rad_s,
        set.eigenvalues,
        dense
    );
    // One-to-one: each dense eigenvalue has its own structured partner.
    let mut taken = vec![false; dense.len()];
    for l in &set.eigenvalues {
        let (j, d) = dense
            .iter()
            .enumerate()
            .filter(|(j, _)| !taken[*j])
            .map(|(j, x)| (j, (x - l).norm() / x.norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        taken[j] = true;
        assert!(
            d <= tol,
            "{} at {} rad/s: {l} vs dense {} ({d:e})",
            model.name,
            op.speed_rad_s,
            dense[j]
        );
    }
    dense.len()
}

#[test]
fn kellenberger_structured_modes_equal_dense_at_several_speeds() {
    let m = kellenberger();
    for rpm in [0.0, 400.0, 1000.0, 1200.0] {
        let op = OperatingPoint {
            speed_rad_s: rpm_to_rad_s(rpm),
            oil_c: None,
        };
        let n = assert_same_modes(&m, &op, 100.0, 1e-9);
        // Two masses, two planes: four damped modes.
        assert_eq!(n, 4, "at {rpm} rpm");
    }
}

#[test]
fn kellenberger_undamped_double_roots_are_each_found() {
    let m = kellenberger().without_damping();
    let op = OperatingPoint {
        speed_rad_s: 0.0,
        oil_c: None,
    };
    let n = assert_same_modes(&m, &op, 100.0, 1e-9);
    assert_eq!(n, 4);
    let list = modes::modes(&m, &op, false, 100.0).unwrap();
    // Each frequency twice (h and v planes), purely imaginary.
    assert!((list[0].eigenvalue - list[1].eigenvalue).norm() <= 1e-9 * list[0].eigenvalue.norm());
    assert!(list.iter().all(|x| x.damping_ratio.abs() < 1e-9));
}

#[test]
fn tg9_structured_modes_equal_dense_below_70_hz() {
    let m = tg9();
    for (rpm, oil) in [(3000.0, Some(45.0)), (1000.0, None), (300.0, Some(50.0))] {
        let op = OperatingPoint {
            speed_rad_s: rpm_to_rad_s(rpm),
            oil_c: oil,
        };
        let n = assert_same_modes(&m, &op, 70.0, 1e-9);
        assert!(n >= 15, "{n} modes at {rpm} rpm");
    }
}

/// Structured = dense across the speed range, and at 2369.1 rpm, where the real-axis
/// refinement once returned an unconverged point that was divided out as a real root:
/// the symmetric count then came out zero with a heavily damped mode (39.5 Hz,
/// damping ratio 0.96) still missing.
#[test]
fn tg9_structured_modes_equal_dense_across_the_speed_range() {
    let m = tg9();
    for rpm in [0.0, 700.0, 1600.0, 2369.1074424246635, 3600.0] {
        let op = at_45c(rpm);
        let n = assert_same_modes(&m, &op, 70.0, 1e-9);
        assert!(n >= 15, "{n} modes at {rpm} rpm");
    }
}

#[test]
fn tg9_heavily_damped_modes_are_found() {
    let m = tg9();
    let op = at_45c(3000.0);
    let list = modes::modes_with(&m, &op, false, 70.0, Method::Structured).unwrap();
    let heavy: Vec<_> = list.iter().filter(|x| x.damping_ratio > 0.9).collect();
    assert!(heavy.len() >= 2, "{list:?}");
    let dense = modes::modes_with(&m, &op, false, 70.0, Method::Dense).unwrap();
    assert_eq!(
        heavy.len(),
        dense.iter().filter(|x| x.damping_ratio > 0.9).count()
    );
}

#[test]
fn tg9_modes_near_a_critical_speed_equal_dense() {
    let m = tg9();
    let c = critical_speeds(m.clone(), Some(45.0), 3600.0, 24).unwrap();
    let crit: Vec<_> = c.crossings.iter().filter(|x| x.critical).collect();
    assert!(!crit.is_empty(), "tg9 has critical speeds below 3600 rpm");
    for x in crit.iter().take(3) {
        // At the critical speed itself and just beside it.
        for rpm in [x.speed_rpm, x.speed_rpm * 1.002] {
            let op = at_45c(rpm);
            assert_same_modes(&m, &op, 70.0, 1e-9);
        }
    }
}

#[test]
fn critical_speeds_are_crossings_with_1x() {
    let m = tg9();
    let c = critical_speeds(m.clone(), Some(45.0), 3600.0, 30).unwrap();
    assert!(c.crossings.iter().any(|x| x.critical));
    let mut solver = ModalSolver::new(m);
    for x in &c.crossings {
        let w = rpm_to_rad_s(x.speed_rpm);
        let op = OperatingPoint {
            speed_rad_s: w,
            oil_c: Some(45.0),
        };
        // At the crossing speed some mode's damped frequency is the speed itself.
        let set = solver.solve(&op, 70.0).unwrap();
        let best = set
            .eigenvalues
            .iter()
            .map(|l| (l.im - w).abs() / w)
            .fold(f64::INFINITY, f64::min);
        assert!(best <= 1e-8, "crossing at {} rpm: {best:e}", x.speed_rpm);
        assert!((x.frequency_hz * 60.0 - x.speed_rpm).abs() <= 1e-6 * x.speed_rpm);
        assert_eq!(x.critical, x.damping_ratio < 0.2);
    }
}

/// A small gyroscopic rotor: overhung-ish disk on a shaft in isotropic bearings.
const GYRO: &str = r#"name = "gyro"
[materials.steel]
e_pa = 2.1e11
poisson = 0.3
density_kg_m3 = 7850.0
[[shaft]]
length_m = 0.25
od_m = 0.08
count = 6
[[disks]]
node = 5
mass_kg = 40.0
ip_kg_m2 = 1.6
id_kg_m2 = 0.8
[[bearings]]
tag = "B1"
node = 0
kxx = 5e7
kxy = 0.0
kyx = 0.0
kyy = 5e7
cxx = 2e3
cxy = 0.0
cyx = 0.0
cyy = 2e3
[[bearings]]
tag = "B2"
node = 4
kxx = 5e7
kxy = 0.0
kyx = 0.0
kyy = 5e7
cxx = 2e3
cxy = 0.0
cyx = 0.0
cyy = 2e3
"#;

#[test]
fn gyroscopic_split_forward_stiffens_backward_softens() {
    let m = RotorModel::from_toml_str(GYRO, "gyro.toml", None).unwrap();
    // From 400 rpm: at standstill the isotropic pairs are repeated roots whose shapes
    // are any combination of the two planes, so no shape continuity defines them.
    let speeds: Vec<f64> = (1..25).map(|i| rpm_to_rad_s(400.0 * i as f64)).collect();
    let c = campbell(m.clone(), &speeds, None, 150.0).unwrap();
    // The same modes as the dense path at each speed (counted).
    for &w in [speeds[0], speeds[12], speeds[23]].iter() {
        let op = OperatingPoint {
            speed_rad_s: w,
            oil_c: None,
        };
        assert_same_modes(&m, &op, 150.0, 1e-9);
    }
    let mut seen = [false; 2];
    for t in &c.tracks {
        assert_eq!(t.points.len(), speeds.len(), "track {} is broken", t.number);
        // Whirl does not flip along a track once the shaft turns.
        let w0 = t.points[0].whirl;
        assert!(t.points.iter().all(|p| p.whirl == w0), "track {}", t.number);
        let (f0, f1) = (
            t.points[0].frequency_hz,
            t.points.last().unwrap().frequency_hz,
        );
        if (f1 - f0).abs() > 0.02 * f0 {
            match w0 {
                Whirl::Forward => {
                    assert!(f1 > f0, "forward track {} softens", t.number);
                    seen[0] = true;
                }
                Whirl::Backward => {
                    assert!(f1 < f0, "backward track {} stiffens", t.number);
                    seen[1] = true;
                }
            }
        }
    }
    assert!(
        seen[0] && seen[1],
        "a split pair is expected: {:?}",
        c.tracks
    );
}

#[test]
fn campbell_tracks_follow_shapes_not_sorting() {
    let m = tg9();
    let speeds: Vec<f64> = (0..21).map(|i| rpm_to_rad_s(180.0 * i as f64)).collect();
    let c = campbell(m, &speeds, Some(45.0), 70.0).unwrap();
    assert_eq!(c.counts.len(), speeds.len());
    // Every mode at every speed is on exactly one track.
    let on_tracks: usize = c.tracks.iter().map(|t| t.points.len()).sum();
    assert_eq!(on_tracks, c.counts.iter().sum::<usize>());
    // Tracks move smoothly: no jump larger than 15 % of the eigenvalue between speeds
    // for the lightly damped modes. Heavily damped ones (damping ratio near 1) are born
    // from a pair of real roots and move like sqrt(Omega - Omega_0) just after, i.e. fast
    // by nature; they are held to continuity of the whirl sense and the plane.
    let mut light = 0;
    for t in &c.tracks {
        for w in t.points.windows(2) {
            assert_eq!(w[1].speed_index, w[0].speed_index + 1);
            let d = (w[1].eigenvalue - w[0].eigenvalue).norm() / w[0].eigenvalue.norm();
            if w[0].damping_ratio < 0.5 && w[1].damping_ratio < 0.5 {
                light += 1;
                assert!(d < 0.15, "track {} jumps by {d}", t.number);
            } else if w[0].damping_ratio > 0.9 && w[1].damping_ratio > 0.9 {
                assert_eq!(w[0].whirl, w[1].whirl, "track {}", t.number);
                assert!(
                    (w[0].h_share - w[1].h_share).abs() < 0.2,
                    "track {} changes plane",
                    t.number
                );
            }
        }
    }
    assert!(light > 200, "{light} lightly damped steps");
}

#[test]
fn bad_requests_are_one_sentence() {
    let m = tg9();
    let e = campbell(m.clone(), &[100.0, 50.0], None, 70.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("ascending"), "{e}");
    let mut s = ModalSolver::new(m);
    let e = s
        .solve(
            &OperatingPoint {
                speed_rad_s: 100.0,
                oil_c: None,
            },
            -3.0,
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("positive") && !e.contains('\n'), "{e}");
}

#[test]
fn modes_command_methods_agree_and_campbell_command_writes_files() {
    let bin = env!("CARGO_BIN_EXE_spiralwatch");
    let run = |args: &[&str]| std::process::Command::new(bin).args(args).output().unwrap();
    let get = |method: &str| -> Vec<f64> {
        let out = run(&[
            "modes",
            "--model",
            "config/models/kellenberger.toml",
            "--speed-rpm",
            "400",
            "--method",
            method,
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["modes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["eigenvalue_im_rad_s"].as_f64().unwrap())
            .collect()
    };
    let (a, b) = (get("structured"), get("dense"));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() <= 1e-9 * y.abs());
    }
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("c.svg");
    let csv = dir.path().join("c.csv");
    let out = run(&[
        "campbell",
        "--model",
        "config/models/kellenberger.toml",
        "--speeds",
        "0:2000:11",
        "--max-hz",
        "30",
        "--svg",
        svg.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["modes_per_speed"].as_array().unwrap().len(), 11);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
    let rows = std::fs::read_to_string(&csv).unwrap().lines().count();
    assert_eq!(rows, 1 + 4 * 11);
    // Bad input: one sentence, exit status 2.
    let out = run(&[
        "campbell",
        "--model",
        "config/models/kellenberger.toml",
        "--speeds",
        "2000:0:11",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn shapes_are_eigenvectors() {
    // ||Z(lambda) x|| is at the rounding level of ||Z|| ||x|| for every found mode.
    let m = tg9();
    let op = at_45c(3000.0);
    let st = Structure::new(&m);
    let (b, _) = bearing_states(&m, &op);
    let mut s = ModalSolver::new(m);
    let set = s.solve(&op, 70.0).unwrap();
    for (l, x) in set.eigenvalues.iter().zip(&set.shapes) {
        let mut z = ZBlocks::new(st.nodes);
        z.fill(&st, &b, op.speed_rad_s, *l);
        let n = st.nodes;
        let mut y = vec![C64::new(0.0, 0.0); 4 * n];
        let mut scale: f64 = 0.0;
        for k in 0..n {
            for i in 0..4 {
                for j in 0..4 {
                    y[4 * k + i] += z.diag[k][i][j] * x[4 * k + j];
                    scale = scale.max(z.diag[k][i][j].norm());
                    if k + 1 < n {
                        y[4 * k + i] += z.upper[k][i][j] * x[4 * (k + 1) + j];
                        y[4 * (k + 1) + i] += z.lower[k][i][j] * x[4 * k + j];
                    }
                }
            }
        }
        let r = y.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
        assert!(r <= 1e-8 * scale, "{l}: residual {r:e} of {scale:e}");
    }
}

/// Regression: at these tg9 speeds pairs of nearly equal real (overdamped) roots sit
/// just below the band's bottom edge (Im lambda = 2 pi 1e-4 Hz); a boundary step over
/// both turned the phase by -2 pi, read as no change, and counted a mode too many.
#[test]
fn tg9_real_root_pairs_below_the_band_are_not_counted() {
    let m = tg9();
    for rpm in [3600.0 * 3.0 / 29.0, 3600.0 * 4.0 / 23.0] {
        let op = at_45c(rpm);
        assert_same_modes(&m, &op, 70.0, 1e-9);
    }
}

/// The solve-side predictor gives the same nearest critical speed as the free function
/// (same search: 0 to 25 % above the rated speed, oil rounded to 1 degC), and a bad
/// speed is one sentence.
#[test]
fn predictor_nearest_critical_speed_matches_the_search() {
    use spiralwatch::solve::ModelPredictor;
    use spiralwatch::solve::campbell::nearest_critical_speed;
    let m = tg9();
    let mut p = ModelPredictor::new(m.clone(), &[]).unwrap();
    let got = p
        .nearest_critical_speed(3000.0, Some(45.0))
        .unwrap()
        .unwrap();
    let want = nearest_critical_speed(m, 3000.0, Some(45.0))
        .unwrap()
        .unwrap();
    assert!((got.speed_rpm - want.speed_rpm).abs() <= 1e-9 * want.speed_rpm);
    assert!(got.critical && got.damping_ratio < 0.2);
    let e = p
        .nearest_critical_speed(f64::NAN, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("zero or positive") && !e.contains('\n'), "{e}");
}

/// The Monitor reports the model's critical speed nearest the running speed in the
/// status (Deliver 3), the same one `eigen` names (the predictor's search), with the
/// separation from the current speed; a model-free Monitor reports none. (The search
/// runs in the caller here, so the status has it when the trace ends; the daemon's
/// predictor searches on a thread of its own, see the next test.)
#[test]
fn the_monitor_reports_the_nearest_critical_speed() {
    use std::collections::HashMap;
    use std::sync::Arc;

    use spiralwatch::monitor::Monitor;
    use spiralwatch::monitor::config::{MachineConfig, MonitorConfig};
    use spiralwatch::monitor::predict::Predictor;
    use spiralwatch::solve::ModelPredictor;
    use spiralwatch::solve::campbell::nearest_critical_speed;

    let model = Arc::new(tg9());
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/machines/tg9.toml");
    let cfg =
        MachineConfig::from_toml_str(&std::fs::read_to_string(&path).unwrap(), "tg9").unwrap();
    let scenario: spiralwatch::sim::Scenario = toml::from_str(
        r#"
name = "steady at 3000 rpm"
start = "2026-03-01T06:00:00Z"
sample_interval_s = 10.0
seed = 3
[[unbalance]]
node = 200
magnitude_kg_m = 0.02
angle_deg = 30.0
[[profile]]
duration_s = 2400.0
speed_rpm = 3000.0
oil_c = 45.0
[noise]
sigma_um_pp = 0.5
oil_sigma_c = 0.05
"#,
    )
    .unwrap();
    let mut samples = Vec::new();
    spiralwatch::sim::simulate(&cfg, model.clone(), &scenario, |s| {
        samples.push(s);
        Ok::<(), std::io::Error>(())
    })
    .unwrap();
    let config = MonitorConfig::new(vec![cfg.clone()]).unwrap();
    let run = |preds: HashMap<String, Box<dyn Predictor>>| {
        let mut mon = Monitor::new(config.clone(), preds);
        let mut events = Vec::new();
        for s in &samples {
            mon.ingest(s, &mut events);
        }
        mon.status(&cfg.machine).unwrap()
    };
    let mut preds: HashMap<String, Box<dyn Predictor>> = HashMap::new();
    preds.insert(
        cfg.machine.clone(),
        Box::new(
            ModelPredictor::new(model.clone(), &cfg.hot_spots)
                .unwrap()
                .with_inline_critical_speeds(),
        ),
    );
    let st = run(preds);
    let speed = st.speed_rpm.expect("a steady segment");
    let got = st
        .nearest_critical_speed
        .clone()
        .expect("tg9 has a critical speed near 3000 rpm");
    let want = nearest_critical_speed(model.clone(), speed, Some(45.0))
        .unwrap()
        .expect("the search finds it");
    assert!(
        (got.critical.speed_rpm - want.speed_rpm).abs() <= 1e-6 * want.speed_rpm,
        "{got:?} vs {want:?}"
    );
    assert_eq!(got.critical.whirl, want.whirl.as_str());
    // The separation is that of the critical speed reported.
    let c = got.critical.speed_rpm;
    assert!((got.separation_rpm - (c - speed)).abs() < 1e-9);
    assert!((got.separation_percent - 100.0 * (c - speed).abs() / speed).abs() < 1e-9);
    assert_eq!(got.critical.oil_inlet_temperature_c, Some(45.0));
    // And in the status JSON, under its documented names.
    let json = serde_json::to_value(&st).unwrap();
    let c = &json["nearest_critical_speed"];
    assert!(
        c["speed_rpm"].as_f64().is_some() && c["separation_percent"].as_f64().is_some(),
        "{c}"
    );
    // Without a model there is none.
    let st = run(HashMap::new());
    assert!(st.model_free && st.nearest_critical_speed.is_none());
}

/// By default the predictor searches for critical speeds on a thread of its own: the
/// first asks answer None at once, and once the search is done the answer is the one
/// the blocking search gives.
#[test]
fn the_predictor_searches_critical_speeds_without_blocking_the_caller() {
    use spiralwatch::monitor::predict::Predictor;
    use spiralwatch::solve::ModelPredictor;

    let model = std::sync::Arc::new(tg9());
    let mut bg = ModelPredictor::new(model.clone(), &[])
        .unwrap()
        .with_critical_search_delay(std::time::Duration::from_millis(200));
    let t = std::time::Instant::now();
    let first = Predictor::nearest_critical_speed(&mut bg, 3000.0, Some(45.2)).unwrap();
    // The first answer does not wait for the search (which takes seconds).
    assert!(first.is_none(), "{first:?} after {:?}", t.elapsed());
    let got = loop {
        if let Some(c) = Predictor::nearest_critical_speed(&mut bg, 3000.0, Some(45.2)).unwrap() {
            break c;
        }
        assert!(t.elapsed().as_secs() < 300, "the search did not finish");
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    let mut inline = ModelPredictor::new(model, &[]).unwrap();
    let want = inline
        .nearest_critical_speed(3000.0, Some(45.2))
        .unwrap()
        .unwrap();
    // The same search (to rounding: on two threads, which seed finds which root, and
    // so the last digits, may differ between runs).
    assert!(
        (got.speed_rpm - want.speed_rpm).abs() <= 1e-9 * want.speed_rpm,
        "{} vs {}",
        got.speed_rpm,
        want.speed_rpm
    );
    assert_eq!(got.whirl, want.whirl.as_str());
    assert_eq!(got.oil_inlet_temperature_c, Some(45.0));
}

#[test]
fn structured_modes_are_the_same_on_one_thread_and_two() {
    let m = tg9();
    for rpm in [700.0, 3000.0] {
        let op = at_45c(rpm);
        let mut one = ModalSolver::new(m.clone());
        one.set_parallel(false);
        let a = one.solve(&op, 70.0).unwrap();
        let mut two = ModalSolver::new(m.clone());
        two.set_parallel(true);
        let b = two.solve(&op, 70.0).unwrap();
        assert_eq!(a.counted, b.counted, "{rpm} rpm");
        assert_eq!(a.eigenvalues.len(), b.eigenvalues.len(), "{rpm} rpm");
        for (x, y) in a.eigenvalues.iter().zip(&b.eigenvalues) {
            assert!((x - y).norm() <= 1e-10 * x.norm(), "{rpm} rpm: {x} vs {y}");
        }
    }
}

#[test]
fn campbell_chunks_join_into_the_same_diagram() {
    // Two chunks meet between 900 and 1000 rpm of the 40 speeds; the tracks must run
    // through as they do in one chunk.
    let m = kellenberger();
    let speeds: Vec<f64> = (0..40).map(|i| rpm_to_rad_s(50.0 * i as f64)).collect();
    let one = campbell_in_chunks(m.clone(), &speeds, None, 100.0, 1).unwrap();
    let two = campbell_in_chunks(m, &speeds, None, 100.0, 2).unwrap();
    assert_eq!(one.counts, two.counts);
    assert_eq!(one.tracks.len(), two.tracks.len());
    for (a, b) in one.tracks.iter().zip(&two.tracks) {
        assert_eq!(a.points.len(), b.points.len(), "track {}", a.number);
        for (p, q) in a.points.iter().zip(&b.points) {
            assert_eq!(p.speed_index, q.speed_index);
            assert!(
                (p.eigenvalue - q.eigenvalue).norm() <= 1e-9 * p.eigenvalue.norm(),
                "track {} at speed {}: {} vs {}",
                a.number,
                p.speed_index,
                p.eigenvalue,
                q.eigenvalue
            );
        }
    }
    assert_eq!(one.crossings.len(), two.crossings.len());
    for (a, b) in one.crossings.iter().zip(&two.crossings) {
        assert_eq!(a.track, b.track);
        assert!((a.speed_rpm - b.speed_rpm).abs() <= 1e-6 * a.speed_rpm);
    }
}
