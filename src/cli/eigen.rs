//! `spiralwatch eigen`: the thermal eigenvalue at one speed and oil state (about a
//! tenth of a millisecond of solve on tg9; the process is mostly loading the model).
//! `--critical` adds the critical speed nearest the operating point, a whole Campbell
//! diagram (seconds). An operating point outside the model's tables is said, in the
//! text on stderr and as `clamped` in the JSON.

use clap::Args as ClapArgs;
use serde_json::json;

use super::{CliError, CliResult, PointArgs, load_model, print_json, speed_arg};
use crate::model::RotorModel;
use crate::physics::Clamped;
use crate::sample::rpm_to_rad_s;
use crate::solve::campbell::{CRITICAL_DAMPING_MAX, nearest_critical_speed};
use crate::solve::{FastSolver, OperatingPoint, ThermalEigenvalue, ThermalSpec, dense};

/// Solver selection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Block-tridiagonal elimination of the structure (docs/physics.md §4, default).
    Fast,
    /// Dense eigen solve of the whole first-order system (reference; slow on big models).
    Dense,
}

/// Arguments of `eigen`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    #[command(flatten)]
    pub at: PointArgs,
    /// Hot spot(s) to evaluate; repeat to let several act together. Default: each of
    /// the model's hot spots on its own.
    #[arg(long = "hot-spot")]
    pub hot_spot: Vec<String>,
    /// Override the heat parameter: p [-], or p* [s^2] for the acceleration law.
    #[arg(long, alias = "p-star")]
    pub p: Option<f64>,
    /// Override the heat removal q, 1/s.
    #[arg(long)]
    pub q: Option<f64>,
    /// Solver.
    #[arg(long, value_enum, default_value = "fast")]
    pub method: Method,
    /// Also find the critical speed nearest the operating point (a Campbell diagram
    /// from standstill to 1.25 x rated speed: seconds, not milliseconds).
    #[arg(long)]
    pub critical: bool,
    /// Machine-readable output (one JSON object per eigenvalue).
    #[arg(long)]
    pub json: bool,
}

/// The clamped quantities as JSON (the `clamped` field of every command that asks the
/// model at an operating point).
pub fn clamped_json(c: &[Clamped]) -> serde_json::Value {
    serde_json::to_value(c).unwrap_or_default()
}

/// Says on stderr, one line each, what the model was asked outside its tables.
pub fn note_clamped(command: &str, c: &[Clamped]) {
    for x in c {
        eprintln!("spiralwatch {command}: note: {}.", x.sentence());
    }
}

/// The specs a command asks for: named hot spots (or all), with overrides.
pub fn select_specs(
    model: &RotorModel,
    names: &[String],
    oil_c: Option<f64>,
    p: Option<f64>,
    q: Option<f64>,
) -> Result<Vec<ThermalSpec>, CliError> {
    let idx: Vec<usize> = if names.is_empty() {
        if model.hot_spots.is_empty() {
            return Err(CliError::input(format!(
                "model '{}' defines no hot spots",
                model.name
            )));
        }
        (0..model.hot_spots.len()).collect()
    } else {
        names
            .iter()
            .map(|n| model.hot_spot_index(n))
            .collect::<Result<_, _>>()
            .map_err(|e| CliError::input(e.to_string()))?
    };
    if let Some(q) = q {
        if !(q.is_finite() && q > 0.0) {
            return Err(CliError::input(format!(
                "--q must be a positive heat-removal rate in 1/s, got {q}"
            )));
        }
    }
    if let Some(p) = p {
        if !p.is_finite() {
            return Err(CliError::input(format!(
                "--p must be a finite number, got {p}"
            )));
        }
    }
    Ok(idx
        .into_iter()
        .map(|i| {
            let mut s = ThermalSpec::from_model(model, i, oil_c);
            if let Some(p) = p {
                s.param = p;
            }
            if let Some(q) = q {
                s.q_per_s = q;
            }
            s
        })
        .collect())
}

/// Run `eigen`.
pub fn run(a: Args) -> CliResult {
    let model = load_model(&a.at.model)?;
    let rpm = speed_arg(a.at.speed_rpm, "--speed-rpm")?;
    let specs = select_specs(&model, &a.hot_spot, a.at.oil_c, a.p, a.q)?;
    let op = OperatingPoint {
        speed_rad_s: rpm_to_rad_s(rpm),
        oil_c: a.at.oil_c,
    };
    // Without --hot-spot each hot spot is evaluated alone; with names, they act together.
    let groups: Vec<Vec<ThermalSpec>> = if a.hot_spot.is_empty() {
        specs.iter().map(|s| vec![*s]).collect()
    } else {
        vec![specs]
    };
    // The critical speed nearest the operating point (paper section 7 reasons with it),
    // only when asked: it is a Campbell diagram, seconds against the eigenvalue's
    // fraction of a millisecond.
    let critical = if a.critical {
        match nearest_critical_speed(model.clone(), rpm, a.at.oil_c) {
            Ok(c) => Some(c),
            Err(e) => {
                eprintln!("spiralwatch eigen: no nearest critical speed ({e})");
                Some(None)
            }
        }
    } else {
        None
    };
    if !a.json
        && let Some(critical) = critical
    {
        match critical {
            Some(c) => println!(
                "nearest critical speed: {:.1} rpm ({:+.1} rpm from here; track {}, {} whirl, damping ratio {:.3})",
                c.speed_rpm,
                c.speed_rpm - rpm,
                c.track,
                c.whirl.as_str(),
                c.damping_ratio
            ),
            None => println!(
                "nearest critical speed: none up to {:.0} rpm (damping ratio < {CRITICAL_DAMPING_MAX})",
                crate::solve::campbell::critical_search_top(&model, rpm)
            ),
        }
    }
    // The heat parameters come from the hot spots' tables unless both are given.
    let table_params = a.p.is_none() || a.q.is_none();
    let used: Vec<usize> = if table_params {
        groups.iter().flatten().map(|s| s.hot_spot).collect()
    } else {
        Vec::new()
    };
    let noted = model.clamped(rpm, a.at.oil_c, &used);
    let mut fast = FastSolver::new(model.clone());
    for group in groups {
        let evs: Vec<ThermalEigenvalue> = match a.method {
            Method::Fast => fast.eigenvalues(&op, &group),
            Method::Dense => dense::thermal_eigenvalues(&model, &op, &group).map(|r| r.eigenvalues),
        }
        .map_err(|e| CliError::failure(e.to_string()))?;
        let together: Vec<&str> = group
            .iter()
            .map(|s| model.hot_spots[s.hot_spot].name.as_str())
            .collect();
        let idx: Vec<usize> = if table_params {
            group.iter().map(|s| s.hot_spot).collect()
        } else {
            Vec::new()
        };
        let clamped = model.clamped(rpm, a.at.oil_c, &idx);
        for (ev, spec) in evs.iter().zip(group.iter()) {
            let name = &model.hot_spots[ev.hot_spot].name;
            if a.json {
                let mut v = json!({
                    "hot_spot": name,
                    "acting_together": together,
                    "method": match a.method { Method::Fast => "fast", Method::Dense => "dense" },
                    "speed_rpm": rpm,
                    "oil_inlet_temperature_c": a.at.oil_c,
                    "law": spec.law,
                    "q_per_s": spec.q_per_s,
                    "alpha_per_s": ev.alpha_per_s,
                    "nu_rad_s": ev.nu_rad_s(),
                    "spiral_rate_rad_s": ev.spiral_rate_rad_s,
                    "spiral_period_s": ev.period_s(),
                    "direction": ev.direction().as_str(),
                    "increasing": ev.alpha_per_s > 0.0,
                    "iterations": ev.iterations,
                    "clamped": clamped_json(&clamped),
                });
                if let Some(critical) = critical {
                    v["nearest_critical_speed_rpm"] = json!(critical.map(|c| c.speed_rpm));
                    v["nearest_critical_damping_ratio"] = json!(critical.map(|c| c.damping_ratio));
                    v["nearest_critical_whirl"] = json!(critical.map(|c| c.whirl.as_str()));
                }
                let key = if spec.law.param_name() == "p*" {
                    "p_star"
                } else {
                    "p"
                };
                v[key] = json!(spec.param);
                print_json(&v);
            } else {
                println!(
                    "{name}: alpha = {:+.6e} 1/s ({}), nu = {:.9} rad/s, spiral period T = {:.1} s ({:.3} h), turning {} [{} = {:.4e}, q = {:.4e} 1/s, {:.1} rpm]",
                    ev.alpha_per_s,
                    if ev.alpha_per_s > 0.0 {
                        "increasing spiral"
                    } else {
                        "decreasing spiral"
                    },
                    ev.nu_rad_s(),
                    ev.period_s(),
                    ev.period_s() / 3600.0,
                    ev.direction().as_str().replace('_', " "),
                    spec.law.param_name(),
                    spec.param,
                    spec.q_per_s,
                    rpm
                );
            }
        }
    }
    note_clamped("eigen", &noted);
    Ok(())
}
