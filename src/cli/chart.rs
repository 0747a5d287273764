//! `spiralwatch chart`: the stability chart (threshold p/q, or p*/q for the acceleration
//! law, against speed), as CSV and as an SVG picture like the paper's Fig. 10/11.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args as ClapArgs;
use serde_json::json;

use super::campbell::{grid_clamped, parse_speeds};
use super::eigen::{clamped_json, note_clamped, select_specs};
use super::progress::wrote;
use super::{CliError, CliResult, load_model, print_json};
use crate::physics::HeatLaw;
use crate::report::chart::{Marker, render};
use crate::sample::rpm_to_rad_s;
use crate::solve::FastSolver;
use crate::solve::chart::{Threshold, chart};

/// Arguments of `chart`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Rotor model file (TOML).
    #[arg(long)]
    pub model: PathBuf,
    /// Hot spot (may be left out when the model has one).
    #[arg(long = "hot-spot")]
    pub hot_spot: Option<String>,
    /// Speeds FROM:TO:COUNT in rpm, e.g. 500:3600:400.
    #[arg(long)]
    pub speeds: String,
    /// Oil inlet temperature, degC.
    #[arg(long)]
    pub oil_c: Option<f64>,
    /// Heat removal q, 1/s (default: the model's).
    #[arg(long)]
    pub q: Option<f64>,
    /// Write the SVG picture here.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// Write the CSV here (default: stdout when neither --svg nor --json is given).
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Mark operating points `RPM:VALUE[:LABEL]` (VALUE in the chart's unit); repeatable.
    #[arg(long = "point")]
    pub points: Vec<String>,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

/// The chart as CSV text: `speed_rpm,p_over_q_threshold,first_order` (empty cells where
/// no threshold exists).
pub fn to_csv(speeds_rpm: &[f64], pts: &[Threshold]) -> String {
    let mut out = String::from("speed_rpm,p_over_q_threshold,first_order\n");
    let cell = |v: Option<f64>| v.map(|x| format!("{x:.9e}")).unwrap_or_default();
    for (r, p) in speeds_rpm.iter().zip(pts) {
        let _ = writeln!(out, "{r},{},{}", cell(p.exact), cell(p.first_order));
    }
    out
}

/// Run `chart`.
pub fn run(a: Args) -> CliResult {
    let model = load_model(&a.model)?;
    let names: Vec<String> = match &a.hot_spot {
        Some(n) => vec![n.clone()],
        None if model.hot_spots.len() == 1 => vec![],
        None => {
            return Err(CliError::input(format!(
                "model '{}' has {} hot spots; name one with --hot-spot ({})",
                model.name,
                model.hot_spots.len(),
                model
                    .hot_spots
                    .iter()
                    .map(|h| h.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    };
    let spec = select_specs(&model, &names, a.oil_c, None, a.q)?[0];
    let speeds = parse_speeds(&a.speeds)?;
    if speeds[0] == 0.0 {
        // The grid rule admits a standing shaft (the Campbell diagram starts there); a
        // stability threshold does not exist at 0 rpm.
        return Err(CliError::input(format!(
            "--speeds '{}' starts at 0 rpm, but a stability chart needs FROM > 0 (a standing shaft has no threshold)",
            a.speeds
        )));
    }
    let mut markers = Vec::new();
    for p in &a.points {
        let parts: Vec<&str> = p.splitn(3, ':').collect();
        let bad = || CliError::input(format!("--point '{p}' must be RPM:VALUE[:LABEL]"));
        if parts.len() < 2 {
            return Err(bad());
        }
        let speed_rpm: f64 = parts[0].parse().map_err(|_| bad())?;
        let value: f64 = parts[1].parse().map_err(|_| bad())?;
        if !(value.is_finite() && value > 0.0 && speed_rpm.is_finite()) {
            return Err(bad());
        }
        markers.push(Marker {
            speed_rpm,
            value,
            label: parts
                .get(2)
                .map(|s| s.to_string())
                .unwrap_or_else(|| format!("{value:.3e}")),
        });
    }
    let hs_name = model.hot_spots[spec.hot_spot].name.clone();
    // p, and q unless given, come from the hot spot's table.
    let clamped = grid_clamped(&model, &speeds, a.oil_c, &[spec.hot_spot]);
    let mut solver = FastSolver::new(model.clone());
    let rad: Vec<f64> = speeds.iter().map(|r| rpm_to_rad_s(*r)).collect();
    let pts =
        chart(&mut solver, &rad, a.oil_c, &spec).map_err(|e| CliError::failure(e.to_string()))?;
    let (label, unit) = if spec.law == HeatLaw::Acceleration {
        ("p*/q", "p*/q [s^3]")
    } else {
        ("p/q", "p/q [s]")
    };
    if let Some(path) = &a.svg {
        let title = format!(
            "Stability chart: {} of model {} (q = {:.3e} 1/s{})",
            hs_name,
            model.name,
            spec.q_per_s,
            a.oil_c
                .map(|t| format!(", oil {t} degC"))
                .unwrap_or_default()
        );
        std::fs::write(path, render(&title, unit, &pts, &markers))
            .map_err(|e| CliError::failure(format!("cannot write '{}': {e}", path.display())))?;
        wrote(
            "chart",
            path,
            &format!("stability chart of {hs_name}, {} speeds", speeds.len()),
        );
    }
    let csv = to_csv(&speeds, &pts);
    if let Some(path) = &a.csv {
        std::fs::write(path, &csv)
            .map_err(|e| CliError::failure(format!("cannot write '{}': {e}", path.display())))?;
        wrote("chart", path, &format!("CSV, {} rows", speeds.len()));
    }
    if a.json {
        let rows: Vec<_> = speeds.iter().zip(&pts).map(|(r, p)| json!({"speed_rpm": r, "threshold": p.exact, "first_order": p.first_order, "spiral_rate_rad_s": p.spiral_rate_rad_s})).collect();
        print_json(
            &json!({"model": model.name, "hot_spot": hs_name, "quantity": label, "q_per_s": spec.q_per_s, "oil_inlet_temperature_c": a.oil_c, "clamped": clamped_json(&clamped), "points": rows}),
        );
    } else {
        if a.csv.is_none() && a.svg.is_none() {
            print!("{csv}");
        }
        note_clamped("chart", &clamped);
    }
    Ok(())
}
