//! `spiralwatch campbell`: damped natural frequencies and damping ratios against speed
//! (modes tracked by shape continuity), whirl sense, the 1X line and the critical
//! speeds, as a table, CSV, SVG or JSON.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use clap::Args as ClapArgs;
use serde_json::json;

use super::eigen::{clamped_json, note_clamped};
use super::progress::{Progress, Unit, wrote};
use super::{CliError, CliResult, load_model, print_json};
use crate::physics::Clamped;
use crate::report::campbell::render;
use crate::sample::{rad_s_to_rpm, rpm_to_rad_s};
use crate::solve::SolveError;
use crate::solve::campbell::{CRITICAL_DAMPING_MAX, Campbell, campbell, campbell_with_progress};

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

/// Most speeds of one `--speeds` grid.
pub const MAX_SPEED_COUNT: usize = 100_000;

/// Parses `--speeds FROM:TO:COUNT` (rpm), the one rule of every command that sweeps the
/// speed (`campbell`, `chart`): `0 <= FROM < TO` and `2 <= COUNT <= 100000`, COUNT
/// speeds evenly spaced from FROM to TO inclusive. A command that cannot start at a
/// standing shaft says so itself. Err: one sentence naming the value.
pub fn parse_speeds(s: &str) -> Result<Vec<f64>, CliError> {
    let bad = |why: &str| CliError::input(format!("--speeds '{s}' {why}"));
    let parts: Vec<&str> = s.split(':').collect();
    let [from, to, count] = parts[..] else {
        return Err(bad("must be FROM:TO:COUNT in rpm, e.g. 0:3600:200"));
    };
    let number = |p: &str| p.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    let (Some(from), Some(to), Ok(count)) =
        (number(from), number(to), count.trim().parse::<usize>())
    else {
        return Err(bad("must be FROM:TO:COUNT in rpm, e.g. 0:3600:200"));
    };
    if !(from >= 0.0 && to > from) {
        return Err(bad("needs 0 <= FROM < TO"));
    }
    if !(2..=MAX_SPEED_COUNT).contains(&count) {
        return Err(bad(&format!("needs a COUNT from 2 to {MAX_SPEED_COUNT}")));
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

/// What a speed grid asks outside the model's tables: the clamped quantities at its
/// lowest and highest speed (each entry names the farthest value asked).
pub fn grid_clamped(
    model: &crate::model::RotorModel,
    rpm: &[f64],
    oil_c: Option<f64>,
    hot_spots: &[usize],
) -> Vec<Clamped> {
    let mut out: Vec<Clamped> = Vec::new();
    for r in [rpm.first(), rpm.last()].into_iter().flatten() {
        for c in model.clamped(*r, oil_c, hot_spots) {
            if !out.contains(&c) {
                out.push(c);
            }
        }
    }
    out
}

/// The diagram, with a progress bar of the speeds solved on a terminal (a diagram of
/// a few hundred speeds takes seconds).
fn solve_with_progress(
    model: crate::model::RotorModel,
    speeds: &[f64],
    oil_c: Option<f64>,
    max_hz: f64,
) -> Result<Campbell, SolveError> {
    let progress = Progress::new(speeds.len() as u64, Unit::Items, "campbell", true);
    if !progress.is_drawn() {
        return campbell(model, speeds, oil_c, max_hz);
    }
    let done = AtomicUsize::new(0);
    let finished = AtomicBool::new(false);
    let c = std::thread::scope(|scope| {
        scope.spawn(|| {
            while !finished.load(Ordering::Relaxed) {
                let n = done.load(Ordering::Relaxed);
                progress.set(n as u64);
                progress.message(|| {
                    if n == speeds.len() {
                        "speeds solved, refining the critical speeds".into()
                    } else {
                        "speeds solved".into()
                    }
                });
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
        });
        let c = campbell_with_progress(model, speeds, oil_c, max_hz, &done);
        finished.store(true, Ordering::Relaxed);
        c
    });
    progress.finish();
    c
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
    let rated_rpm = model.rated_speed_rpm;
    let clamped = grid_clamped(&model, &rpm, a.oil_c, &[]);
    let c = solve_with_progress(model, &speeds, a.oil_c, a.max_hz).map_err(|e| match e {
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
        // The model's rated speed is the operating speed the picture marks.
        write_file(p, &render(&title, &c, rated_rpm), "--svg")?;
        wrote(
            "campbell",
            p,
            &format!(
                "Campbell diagram, {} speeds, {} tracks",
                rpm.len(),
                c.tracks.len()
            ),
        );
    }
    if let Some(p) = &a.csv {
        write_file(p, &to_csv(&c), "--csv")?;
        wrote(
            "campbell",
            p,
            &format!(
                "CSV, {} rows",
                c.tracks.iter().map(|t| t.points.len()).sum::<usize>()
            ),
        );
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
            "clamped": clamped_json(&clamped),
        }));
        return Ok(());
    }
    note_clamped("campbell", &clamped);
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
        assert_eq!(
            parse_speeds(" 500 : 3600 : 2 ").unwrap(),
            vec![500.0, 3600.0]
        );
        assert_eq!(parse_speeds("0:3600:100000").unwrap().len(), 100_000);
        for (bad, why) in [
            ("10:5:3", "needs 0 <= FROM < TO"),
            ("5:5:3", "needs 0 <= FROM < TO"),
            ("-1:5:3", "needs 0 <= FROM < TO"),
            ("0:5:1", "needs a COUNT from 2 to 100000"),
            ("0:5:100001", "needs a COUNT from 2 to 100000"),
            ("a:5:3", "must be FROM:TO:COUNT in rpm, e.g. 0:3600:200"),
            ("0:inf:3", "must be FROM:TO:COUNT in rpm, e.g. 0:3600:200"),
            ("0:5:-3", "must be FROM:TO:COUNT in rpm, e.g. 0:3600:200"),
            ("0:5", "must be FROM:TO:COUNT in rpm, e.g. 0:3600:200"),
        ] {
            let e = parse_speeds(bad).unwrap_err();
            assert_eq!(e.status, 2, "{bad}");
            assert_eq!(e.message, format!("--speeds '{bad}' {why}"), "{bad}");
        }
    }
}
