//! `spiralwatch estimate`: q and c from a heat-up history (least squares and the
//! two-point formulas 23/24), then p (journal bearing, eqs. 25 and 29) or p*
//! (sliprings, eqs. 26 and 27).

use std::path::PathBuf;

use clap::Args as ClapArgs;
use serde_json::json;

use super::{CliError, CliResult, print_json, speed_arg};
use crate::sample::rpm_to_rad_s;
use crate::solve::estimate::*;

/// Which heat law the estimate is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Law {
    /// Journal bearing: p from eq. (25) with the orbit radius of (29).
    Displacement,
    /// Sliprings: p* from eq. (26) with the orbit radius of (27).
    Acceleration,
}

/// Arguments of `estimate`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Heat-up history CSV with header `time_s,deflection` (deflection in metres, or in the
    /// unit of the orbit radius), for constant heating from time 0.
    #[arg(long)]
    pub history: PathBuf,
    /// Heat law.
    #[arg(long, value_enum, default_value = "displacement")]
    pub law: Law,
    /// Shaft speed, rpm.
    #[arg(long)]
    pub speed_rpm: f64,
    /// Instant t1 for the two-point formula (24), s (default: the sample nearest 63 % of
    /// the final deflection).
    #[arg(long)]
    pub t1: Option<f64>,
    /// Stationary deflection rho_T(inf) for (23), same unit (default: the last sample).
    #[arg(long)]
    pub rho_inf: Option<f64>,
    /// Orbit radius rho directly, m (instead of eq. 27/29).
    #[arg(long)]
    pub orbit_radius_m: Option<f64>,
    /// Eq. (29)/(27): difference dQ of added and removed heat assumed in the history, W
    /// (per metre for sliprings).
    #[arg(long)]
    pub delta_q: Option<f64>,
    /// Eq. (29): bearing power loss P_L, W.
    #[arg(long)]
    pub power_loss_w: Option<f64>,
    /// Eq. (29): mean film thickness s0, m.
    #[arg(long)]
    pub film_thickness_m: Option<f64>,
    /// Eq. (27)/(29): distribution factor beta (0 < beta <= 1).
    #[arg(long, default_value_t = 1.0)]
    pub beta: f64,
    /// Eq. (27): brushes per circuit n.
    #[arg(long)]
    pub brushes_per_circuit: Option<f64>,
    /// Eq. (27): brushes per length n_L, 1/m.
    #[arg(long)]
    pub brushes_per_length: Option<f64>,
    /// Eq. (27): mass of one brush m_B, kg.
    #[arg(long)]
    pub brush_mass_kg: Option<f64>,
    /// Eq. (27): friction coefficient mu.
    #[arg(long)]
    pub friction: Option<f64>,
    /// Eq. (27): ring diameter d, m.
    #[arg(long)]
    pub ring_diameter_m: Option<f64>,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

fn need(v: Option<f64>, flag: &str, why: &str) -> Result<f64, CliError> {
    match v {
        Some(x) if x.is_finite() && x > 0.0 => Ok(x),
        Some(x) => Err(CliError::input(format!("{flag} must be positive, got {x}"))),
        None => Err(CliError::input(format!(
            "{flag} is needed for {why} (or give --orbit-radius-m)"
        ))),
    }
}

/// Read `time_s,deflection` rows.
fn read_history(path: &PathBuf) -> Result<(Vec<f64>, Vec<f64>), CliError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CliError::input(format!(
            "cannot read heat-up history '{}' ({e})",
            path.display()
        ))
    })?;
    let mut records = crate::model::csv_records(&text, None);
    let bad_csv = |e: csv::Error| {
        CliError::input(format!(
            "heat-up history '{}' is not valid CSV ({e})",
            path.display()
        ))
    };
    match records.next().transpose().map_err(bad_csv)? {
        Some(h) if h.iter().eq(["time_s", "deflection"]) => {}
        _ => {
            return Err(CliError::input(format!(
                "heat-up history '{}' must start with the header 'time_s,deflection'",
                path.display()
            )));
        }
    }
    let (mut t, mut r) = (Vec::new(), Vec::new());
    for rec in records {
        let rec = rec.map_err(bad_csv)?;
        let parse = |s: &str| s.parse::<f64>().ok().filter(|v| v.is_finite());
        match (
            rec.len(),
            rec.get(0).and_then(parse),
            rec.get(1).and_then(parse),
        ) {
            (2, Some(a), Some(b)) => {
                t.push(a);
                r.push(b);
            }
            _ => {
                return Err(CliError::input(format!(
                    "heat-up history '{}' line {}: expected two numbers 'time_s,deflection', got '{}'",
                    path.display(),
                    rec.position().map_or(0, |p| p.line()),
                    rec.iter().collect::<Vec<_>>().join(",")
                )));
            }
        }
    }
    Ok((t, r))
}

/// Run `estimate`.
pub fn run(a: Args) -> CliResult {
    let rpm = speed_arg(a.speed_rpm, "--speed-rpm")?;
    let omega = rpm_to_rad_s(rpm);
    let (t, rho) = read_history(&a.history)?;
    let fit = fit_heat_up(&t, &rho)
        .map_err(|e| CliError::input(format!("{}: {e}", a.history.display())))?;
    let rho_inf = a.rho_inf.unwrap_or(*rho.last().unwrap());
    let (t1, rho1) = match a.t1 {
        Some(t1) => {
            // Linear interpolation of the history at t1.
            let k = t.iter().position(|x| *x >= t1).ok_or_else(|| {
                CliError::input(format!("--t1 {t1} s lies after the history's end"))
            })?;
            let r = if k == 0 {
                rho[0]
            } else {
                rho[k - 1] + (rho[k] - rho[k - 1]) * (t1 - t[k - 1]) / (t[k] - t[k - 1])
            };
            (t1, r)
        }
        None => {
            let target = (1.0 - (-1.0f64).exp()) * rho_inf;
            let k = (0..t.len())
                .filter(|&k| t[k] > 0.0)
                .min_by(|&x, &y| (rho[x] - target).abs().total_cmp(&(rho[y] - target).abs()))
                .unwrap_or(0);
            (t[k], rho[k])
        }
    };
    let two = two_point(rho_inf, t1, rho1).map_err(|e| CliError::input(e.to_string()))?;
    let beta = a.beta;
    if !(beta > 0.0 && beta <= 1.0) {
        return Err(CliError::input(format!(
            "--beta must lie in (0, 1], got {beta}"
        )));
    }
    let orbit = match a.orbit_radius_m {
        Some(r) => need(Some(r), "--orbit-radius-m", "")?,
        None => match a.law {
            Law::Displacement => orbit_radius_journal(
                need(a.delta_q, "--delta-q", "eq. (29)")?,
                need(a.power_loss_w, "--power-loss-w", "eq. (29)")?,
                need(a.film_thickness_m, "--film-thickness-m", "eq. (29)")?,
                beta,
            ),
            Law::Acceleration => orbit_radius_slipring(
                need(a.delta_q, "--delta-q", "eq. (27)")?,
                need(a.brushes_per_circuit, "--brushes-per-circuit", "eq. (27)")?,
                need(a.brushes_per_length, "--brushes-per-length", "eq. (27)")?,
                need(a.brush_mass_kg, "--brush-mass-kg", "eq. (27)")?,
                omega,
                need(a.friction, "--friction", "eq. (27)")?,
                need(a.ring_diameter_m, "--ring-diameter-m", "eq. (27)")?,
                beta,
            ),
        },
    };
    let (name, from_ls, from_two) = match a.law {
        Law::Displacement => (
            "p",
            p_from_c(fit.c, omega, orbit),
            p_from_c(two.0, omega, orbit),
        ),
        Law::Acceleration => (
            "p_star",
            p_star_from_c(fit.c, omega, orbit),
            p_star_from_c(two.0, omega, orbit),
        ),
    };
    if a.json {
        print_json(&json!({
            "least_squares": {"c": fit.c, "q_per_s": fit.q_per_s, "rms": fit.rms, "samples": fit.samples, name: from_ls, "ratio_over_q": from_ls / fit.q_per_s},
            "two_point": {"c": two.0, "q_per_s": two.1, "t1_s": t1, "rho1": rho1, "rho_inf": rho_inf, name: from_two, "ratio_over_q": from_two / two.1},
            "orbit_radius_m": orbit,
            "speed_rpm": rpm,
            "law": match a.law { Law::Displacement => "displacement", Law::Acceleration => "acceleration" },
        }));
    } else {
        let label = if name == "p" { "p" } else { "p*" };
        println!(
            "heat-up history {} ({} samples), speed {rpm} rpm, orbit radius {orbit:.4e} m",
            a.history.display(),
            fit.samples
        );
        println!(
            "least squares (22): q = {:.4e} 1/s (1/q = {:.0} s), c = {:.4e} /s, rms residual {:.3e}; {label} = {:.4e}, {label}/q = {:.4e}",
            fit.q_per_s,
            1.0 / fit.q_per_s,
            fit.c,
            fit.rms,
            from_ls,
            from_ls / fit.q_per_s
        );
        println!(
            "two-point (23, 24) at t1 = {t1} s, rho_inf = {rho_inf:.4e}: q = {:.4e} 1/s, c = {:.4e} /s; {label} = {:.4e}, {label}/q = {:.4e}",
            two.1,
            two.0,
            from_two,
            from_two / two.1
        );
    }
    Ok(())
}
