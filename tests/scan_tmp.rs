//! Calibration scan (not committed).
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use spiralwatch::config::{Files, load_machine};
use spiralwatch::monitor::Monitor;
use spiralwatch::monitor::config::MonitorConfig;
use spiralwatch::monitor::event::{Event, EventKind, Level};
use spiralwatch::monitor::predict::Predictor;
use spiralwatch::sample::Sample;
use spiralwatch::sim::catalog::{self, Magnitude, QuietKind, SpiralKind};

fn run(samples: &[Sample], with_model: bool) -> Vec<Event> {
    let m = load_machine(Files::Disk, Path::new("config/machines/tg9.toml")).unwrap();
    let mut preds: HashMap<String, Box<dyn Predictor>> = HashMap::new();
    let mut cfg = MonitorConfig::default();
    let mut mc = m.config.clone();
    mc.probes.retain(|p| p.id == "B8X" || p.id == "B8Y");
    if !with_model {
        mc.model = None;
    } else if let Some(p) = m.predictor {
        preds.insert(mc.machine.clone(), Box::new(p));
    }
    cfg.machines = vec![mc];
    let mut mon = Monitor::new(cfg, preds);
    let mut out = Vec::new();
    let trace = std::env::var("SCAN_TRACE").is_ok();
    let mut next = 0i64;
    let t0 = samples.iter().map(stamp).min().unwrap();
    for s in samples {
        mon.ingest(s, &mut out);
        if trace && stamp(s) >= next {
            next = stamp(s) + 60_000_000_000;
            let st = mon.status("tg1").unwrap();
            let m = st.measured.as_ref();
            println!(
                "  t={:5.0}min lvl={} cond={} trend={:?} cov={:?} a={:?} per={:?} amp={:?} ttd={:?}",
                (stamp(s) - t0) as f64 / 6e10,
                st.level.as_str(),
                st.condition.as_str(),
                st.trend,
                st.covariates,
                m.map(|m| format!(
                    "{:.2e}[{:.1e},{:.1e}]",
                    m.growth_rate_per_s, m.growth_rate_ci95[0], m.growth_rate_ci95[1]
                )),
                m.and_then(|m| m.spiral_period_s).map(|p| p.round()),
                m.map(|m| m.amplitude_um_pp.round()),
                st.time_to_danger_s.map(|t| t.round())
            );
        }
    }
    out
}

fn stamp(s: &Sample) -> i64 {
    match s {
        Sample::Vector(v) => v.stamp_ns,
        Sample::Oil(o) => o.stamp_ns,
    }
}

fn summarize(name: &str, samples: &[Sample], events: &[Event], crossing: Option<f64>) {
    let t0 = samples.iter().map(stamp).min().unwrap();
    let t1 = samples.iter().map(stamp).max().unwrap();
    let hours = (t1 - t0) as f64 / 3.6e12;
    let highest = events
        .iter()
        .map(|e| e.level)
        .max()
        .unwrap_or(Level::Normal);
    let first_warn = events
        .iter()
        .find(|e| e.level >= Level::Warning)
        .map(|e| (e.stamp_ns - t0) as f64 / 1e9);
    let n_vc = events
        .iter()
        .filter(|e| e.kind == EventKind::VectorChange)
        .count();
    let n_dq = events
        .iter()
        .filter(|e| e.kind == EventKind::DataQuality)
        .count();
    let lead = match (first_warn, crossing) {
        (Some(w), Some(c)) => format!("lead {:.0} min", (c - w) / 60.0),
        _ => String::new(),
    };
    println!(
        "{name:40} hi={:8} ev/h={:.2} n={} vc={} dq={} warn={:?} cross={:?} {lead}",
        highest.as_str(),
        events.len() as f64 / hours,
        events.len(),
        n_vc,
        n_dq,
        first_warn.map(|w| (w / 60.0).round()),
        crossing.map(|c| (c / 60.0).round())
    );
    if std::env::var("SCAN_VERBOSE").is_ok() {
        for e in events {
            println!(
                "    {:7.0} min {} {} {}",
                (e.stamp_ns - t0) as f64 / 6e10,
                e.level.as_str(),
                e.kind.as_str(),
                e.message
            );
        }
    }
}

#[test]
fn scan() {
    let m = load_machine(Files::Disk, Path::new("config/machines/tg9.toml")).unwrap();
    let model: Arc<_> = m.model.clone().unwrap();
    let only = std::env::var("SCAN_ONLY").ok();
    for kind in QuietKind::ALL {
        if only.as_deref().is_some_and(|o| !kind.name().contains(o)) {
            continue;
        }
        for mag in Magnitude::ALL {
            let sc = catalog::quiet(kind, mag, 1);
            let mut tr = spiralwatch::sim::simulate_samples(&m.config, model.clone(), &sc).unwrap();
            tr.samples.sort_by_key(stamp);
            for with_model in [false, true] {
                let ev = run(&tr.samples, with_model);
                summarize(
                    &format!(
                        "{} {:?} {}",
                        kind.name(),
                        mag,
                        if with_model { "model" } else { "free" }
                    ),
                    &tr.samples,
                    &ev,
                    None,
                );
            }
        }
    }
    for kind in SpiralKind::ALL {
        if only.as_deref().is_some_and(|o| !kind.name().contains(o)) {
            continue;
        }
        let sc = catalog::spiral(kind, 1);
        let mut tr = spiralwatch::sim::simulate_samples(&m.config, model.clone(), &sc).unwrap();
        let cross = tr.first_crossing_s(165.0);
        tr.samples.sort_by_key(stamp);
        for with_model in [false, true] {
            let ev = run(&tr.samples, with_model);
            summarize(
                &format!(
                    "{} {}",
                    kind.name(),
                    if with_model { "model" } else { "free" }
                ),
                &tr.samples,
                &ev,
                cross,
            );
        }
    }
}
