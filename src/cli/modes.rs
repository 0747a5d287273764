//! `spiralwatch modes`: damped natural frequencies, damping and dominant direction at a
//! speed (the paper's Fig. 12 table).

use clap::Args as ClapArgs;
use serde_json::json;

use super::eigen::{clamped_json, note_clamped};
use super::{CliError, CliResult, PointArgs, load_model, print_json};
use crate::sample::rpm_to_rad_s;
use crate::solve::modes::Method as SolveMethod;
use crate::solve::{OperatingPoint, SolveError, modes};

/// Solver selection.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// The structured solver on the block-tridiagonal Z(lambda) (default).
    Structured,
    /// Dense eigen solve of the whole first-order system (reference; slow on big models).
    Dense,
}

/// Arguments of `modes`.
#[derive(Debug, ClapArgs)]
#[command(mut_arg("speed_rpm", |a| a.help("Shaft speed, rpm (0 allowed: standstill)")))]
pub struct Args {
    #[command(flatten)]
    pub at: PointArgs,
    /// Highest frequency to list, Hz.
    #[arg(long, default_value_t = 60.0)]
    pub max_hz: f64,
    /// Lowest frequency to list, Hz (modes keep their numbers from the lowest mode).
    #[arg(long, default_value_t = 0.0)]
    pub min_hz: f64,
    /// Remove all damping (undamped natural frequencies).
    #[arg(long)]
    pub undamped: bool,
    /// Solver.
    #[arg(long, value_enum, default_value = "structured")]
    pub method: Method,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

/// Run `modes`.
pub fn run(a: Args) -> CliResult {
    let model = load_model(&a.at.model)?;
    if !(a.at.speed_rpm.is_finite() && a.at.speed_rpm >= 0.0) {
        return Err(CliError::input(format!(
            "--speed-rpm must be zero or positive, got {}",
            a.at.speed_rpm
        )));
    }
    if !(a.max_hz.is_finite() && a.max_hz > 0.0) {
        return Err(CliError::input(format!(
            "--max-hz must be positive, got {}",
            a.max_hz
        )));
    }
    let op = OperatingPoint {
        speed_rad_s: rpm_to_rad_s(a.at.speed_rpm),
        oil_c: a.at.oil_c,
    };
    if let Some(t) = a.at.oil_c {
        if !t.is_finite() {
            return Err(CliError::input(format!("--oil-c must be finite, got {t}")));
        }
    }
    let method = match a.method {
        Method::Structured => SolveMethod::Structured,
        Method::Dense => SolveMethod::Dense,
    };
    let list =
        modes::modes_with(&model, &op, a.undamped, a.max_hz, method).map_err(|e| match e {
            SolveError::Input(m) => CliError::input(m),
            other => CliError::failure(other.to_string()),
        })?;
    let list: Vec<_> = list
        .into_iter()
        .filter(|m| m.frequency_hz >= a.min_hz)
        .collect();
    let clamped = model.clamped(a.at.speed_rpm, a.at.oil_c, &[]);
    if a.json {
        let rows: Vec<_> = list
            .iter()
            .map(|m| {
                json!({"number": m.number, "frequency_hz": m.frequency_hz, "damping_ratio": m.damping_ratio,
                       "log_decrement": m.log_decrement, "direction": m.direction.to_string(), "h_share": m.h_share, "whirl": m.whirl.as_str(),
                       "eigenvalue_re_per_s": m.eigenvalue.re, "eigenvalue_im_rad_s": m.eigenvalue.im})
            })
            .collect();
        print_json(
            &json!({"model": model.name, "method": match a.method { Method::Structured => "structured", Method::Dense => "dense" }, "speed_rpm": a.at.speed_rpm, "oil_inlet_temperature_c": a.at.oil_c, "undamped": a.undamped, "clamped": clamped_json(&clamped), "modes": rows}),
        );
        return Ok(());
    }
    note_clamped("modes", &clamped);
    println!(
        "{} at {} rpm{}{}",
        model.name,
        a.at.speed_rpm,
        a.at.oil_c
            .map(|t| format!(", oil {t} degC"))
            .unwrap_or_default(),
        if a.undamped { ", undamped" } else { "" }
    );
    println!(
        "{:>4}  {:>10}  {:>7}  {:>8}  {:>8}  dominating direction",
        "No.", "f [Hz]", "D", "log dec", "whirl"
    );
    for m in &list {
        println!(
            "{:>4}  {:>10.3}  {:>7.3}  {:>8.3}  {:>8}  {} ({:.0} % h)",
            m.number,
            m.frequency_hz,
            m.damping_ratio,
            m.log_decrement,
            m.whirl.as_str(),
            m.direction,
            100.0 * m.h_share
        );
    }
    Ok(())
}
