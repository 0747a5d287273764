//! `spiralwatch campbell`: damped natural frequencies and damping ratios against speed
//! (modes tracked by shape continuity), whirl sense, the 1X line and the critical
//! speeds, as a table, CSV, SVG or JSON.

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::Args as ClapArgs;
use serde_json::json;

use super::{CliError, CliResult, load_model, print_json};
use crate::sample::{rad_s_to_rpm, rpm_to_rad_s};
use crate::solve::SolveError;
use crate::solve::campbell::{CRITICAL_DAMPING_MAX, Campbell, campbell};
use crate::solve::campbell_svg::render;

/// Arguments of `campbell`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Rotor model file (TOML).
    #[arg(long)]
    pub model: PathBuf,
    /// Speeds FROM:TO:COUNT in rpm (FROM may be 0), e.g. 0:3600:200.
    #[arg(long)]
    pub speeds: String,
    /// Oil inlet temperature, degC (default: each table's reference state).
    #[arg(long)]
    pub oil_c: Option<f64>,
    /// Highest damped frequency of the band, Hz.
    #[arg(long, default_value_t = 70.0)]
    pub max_hz: f64,
    /// Write the SVG picture here.
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// Write the CSV (one row per tracked mode and speed) here.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

/// Parse FROM:TO:COUNT (rpm) with `0 <= FROM < TO` and `COUNT >= 2`.
pub fn parse_speeds(s: &str) -> Result<Vec<f64>, CliError> {
    let parts: Vec<&str> = s.split(':').collect();
    let bad = || {
        CliError::input(format!(
            "--speeds '{s}' must be FROM:TO:COUNT in rpm, e.g. 0:3600:200"
        ))
    };
    if parts.len() != 3 {
        return Err(bad());
    }
    let from: f64 = parts[0].trim().parse().map_err(|_| bad())?;
    let to: f64 = parts[1].trim().parse().map_err(|_| bad())?;
    let count: usize = parts[2].trim().parse().map_err(|_| bad())?;
    if !(from.is_finite() && to.is_finite() && from >= 0.0 && to > from && count >= 2) {
        return Err(CliError::input(format!(
            "--speeds '{s}': need 0 <= FROM < TO and COUNT >= 2"
        )));
    }
    if count > 100_000 {
        return Err(CliError::input(format!(
            "--speeds '{s}': COUNT must be at most 100000"
        )));
    }
    Ok((0..count)
        .map(|i| from + (to - from) * i as f64 / (count - 1) as f64)
        .collect())
}

/// The diagram as CSV: one row per tracked mode and speed.
pub fn to_csv(c: &Campbell) -> String {
    let mut out = String::from(
        "track,speed_rpm,frequency_hz,damping_ratio,whirl,eigenvalue_re_per_s,eigenvalue_im_rad_s\n",
    );
    for t in &c.tracks {
        for p in &t.points {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{}",
                t.number,
                rad_s_to_rpm(c.speeds_rad_s[p.speed_index]),
                p.frequency_hz,
                p.damping_ratio,
                p.whirl.as_str(),
                p.eigenvalue.re,
                p.eigenvalue.im
            );
        }
    }
    out
}

fn write_file(path: &std::path::Path, text: &str, flag: &str) -> Result<(), CliError> {
    std::fs::write(path, text)
        .map_err(|e| CliError::input(format!("{flag} {}: {e}", path.display())))
}

/// Run `campbell`.
pub fn run(a: Args) -> CliResult {
    let model = load_model(&a.model)?;
    let rpm = parse_speeds(&a.speeds)?;
    if !(a.max_hz.is_finite() && a.max_hz > 0.0) {
        return Err(CliError::input(format!(
            "--max-hz must be positive, got {}",
            a.max_hz
        )));
    }
    if let Some(t) = a.oil_c {
        if !t.is_finite() {
            return Err(CliError::input(format!("--oil-c must be finite, got {t}")));
        }
    }
    let speeds: Vec<f64> = rpm.iter().map(|r| rpm_to_rad_s(*r)).collect();
    let name = model.name.clone();
    let c = campbell(model, &speeds, a.oil_c, a.max_hz).map_err(|e| match e {
        SolveError::Input(m) => CliError::input(m),
        other => CliError::failure(other.to_string()),
    })?;
    if let Some(p) = &a.svg {
        let title = format!(
            "Campbell diagram: {name}{}",
            a.oil_c
                .map(|t| format!(", oil {t} degC"))
                .unwrap_or_default()
        );
        write_file(p, &render(&title, &c), "--svg")?;
    }
    if let Some(p) = &a.csv {
        write_file(p, &to_csv(&c), "--csv")?;
    }
    if a.json {
        let tracks: Vec<_> = c
            .tracks
            .iter()
            .map(|t| {
                let pts: Vec<_> = t
                    .points
                    .iter()
                    .map(|p| {
                        json!({"speed_rpm": rad_s_to_rpm(c.speeds_rad_s[p.speed_index]),
                               "frequency_hz": p.frequency_hz, "damping_ratio": p.damping_ratio,
                               "whirl": p.whirl.as_str(), "h_share": p.h_share,
                               "eigenvalue_re_per_s": p.eigenvalue.re, "eigenvalue_im_rad_s": p.eigenvalue.im})
                    })
                    .collect();
                json!({"track": t.number, "points": pts})
            })
            .collect();
        let crossings: Vec<_> = c
            .crossings
            .iter()
            .map(|x| {
                json!({"track": x.track, "speed_rpm": x.speed_rpm, "frequency_hz": x.frequency_hz,
                       "damping_ratio": x.damping_ratio, "whirl": x.whirl.as_str(), "critical": x.critical})
            })
            .collect();
        print_json(&json!({
            "model": name, "oil_inlet_temperature_c": a.oil_c, "max_hz": a.max_hz,
            "speeds_rpm": rpm, "modes_per_speed": c.counts, "tracks": tracks,
            "crossings_1x": crossings, "critical_damping_ratio_max": CRITICAL_DAMPING_MAX,
        }));
        return Ok(());
    }
    if a.svg.is_some() || a.csv.is_some() {
        // Files written; a short summary on stdout.
        eprintln!(
            "{} speeds, {} tracked modes, {} critical speeds",
            c.speeds_rad_s.len(),
            c.tracks.len(),
            c.crossings.iter().filter(|x| x.critical).count()
        );
    }
    println!(
        "{name}: {} speeds {:.0}..{:.0} rpm, modes up to {} Hz ({}..{} per speed), {} tracks",
        rpm.len(),
        rpm[0],
        rpm[rpm.len() - 1],
        a.max_hz,
        c.counts.iter().min().unwrap_or(&0),
        c.counts.iter().max().unwrap_or(&0),
        c.tracks.len()
    );
    println!("crossings with 1X (critical: damping ratio < {CRITICAL_DAMPING_MAX}):");
    println!(
        "{:>6}  {:>10}  {:>7}  {:>8}  critical",
        "track", "n [rpm]", "D", "whirl"
    );
    for x in &c.crossings {
        println!(
            "{:>6}  {:>10.1}  {:>7.3}  {:>8}  {}",
            x.track,
            x.speed_rpm,
            x.damping_ratio,
            x.whirl.as_str(),
            if x.critical { "yes" } else { "no" }
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_parse_and_reject() {
        let v = parse_speeds("0:3000:4").unwrap();
        assert_eq!(v, vec![0.0, 1000.0, 2000.0, 3000.0]);
        assert_eq!(parse_speeds("10:5:3").unwrap_err().status, 2);
        assert_eq!(parse_speeds("a:5:3").unwrap_err().status, 2);
        assert_eq!(parse_speeds("0:5:1").unwrap_err().status, 2);
        assert_eq!(parse_speeds("-1:5:3").unwrap_err().status, 2);
    }
}
