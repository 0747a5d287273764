//! `spiralwatch verify`: the paper's Table 1 (PHYSICS.md §7) with both solvers, beside
//! the paper's values and an independent double-precision reference; exits non-zero if
//! any value is out of tolerance.

use std::path::PathBuf;

use clap::Args as ClapArgs;
use serde_json::json;

use super::{CliError, CliResult, print_json};
use crate::model::RotorModel;
use crate::solve::{FastSolver, OperatingPoint, ThermalSpec, dense, modes};

/// The verification rotor, shipped in the binary so `verify` runs anywhere.
pub const KELLENBERGER_TOML: &str = include_str!("../../config/models/kellenberger.toml");

/// One row of Table 1: (example, Omega/omega0, p, paper alpha in 1e-5 omega0, paper nu
/// in omega0, paper T in h, reference alpha, reference nu).
pub type Table1Row = (u32, f64, f64, f64, f64, f64, f64, f64);

/// What `compute` finds: the rows, the undamped natural frequencies (omega0) and the
/// failed checks of the natural frequencies.
pub type Verification = (Vec<Row>, Vec<f64>, Vec<String>);

/// Table 1 (PHYSICS.md §7).
pub const TABLE1: [Table1Row; 4] = [
    (
        1, 0.4, 1.15e-3, -5.7339, 0.39950, 0.033, -5.763219, 0.39950257,
    ),
    (
        2, 0.4, 1.235e-3, 1.1499, 0.39947, 0.031, 1.119714, 0.39946594,
    ),
    (
        3, 1.2, 0.57e-3, -1.6850, 1.19961, 0.043, -1.903906, 1.19961537,
    ),
    (
        4, 1.2, 0.59e-3, 1.7338, 1.19960, 0.042, 1.512320, 1.19960173,
    ),
];

/// Undamped natural frequencies of eq. (17), in omega0.
pub const NATURAL: [f64; 2] = [0.4714045, 1.3333333];

/// Arguments of `verify`.
#[derive(Debug, ClapArgs)]
pub struct Args {
    /// Use this model file instead of the shipped `config/models/kellenberger.toml`
    /// (its rated speed is taken as n_s = omega0 60 / 2 pi).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Machine-readable output.
    #[arg(long)]
    pub json: bool,
}

/// One computed row.
#[derive(Debug, Clone)]
pub struct Row {
    /// Example number.
    pub ex: u32,
    /// alpha in 1e-5 omega0 (fast, dense).
    pub alpha: [f64; 2],
    /// nu in omega0 (fast, dense).
    pub nu: [f64; 2],
    /// T in hours (fast, dense).
    pub t_h: [f64; 2],
    /// Every check that failed, as sentences.
    pub failures: Vec<String>,
}

/// Compute Table 1 and the natural frequencies with both solvers, and check them.
pub fn compute(model: &RotorModel) -> Result<Verification, CliError> {
    let ns = model.rated_speed_rpm.ok_or_else(|| {
        CliError::input("the verification model needs rated_speed_rpm (n_s of eq. 20)")
    })?;
    let w0 = 2.0 * std::f64::consts::PI * ns / 60.0;
    let mut fast = FastSolver::new(model.clone());
    let mut rows = Vec::new();
    for (ex, om, p, pa, pnu, pt, ra, rnu) in TABLE1 {
        let op = OperatingPoint {
            speed_rad_s: om * w0,
            oil_c: None,
        };
        let mut spec = ThermalSpec::from_model(model, 0, None);
        spec.param = p;
        spec.q_per_s = 1e-3 * w0;
        let f = fast
            .eigenvalues(&op, &[spec])
            .map_err(|e| CliError::failure(e.to_string()))?[0];
        let d = dense::thermal_eigenvalues(model, &op, &[spec])
            .map_err(|e| CliError::failure(e.to_string()))?
            .eigenvalues[0];
        let mut row = Row {
            ex,
            alpha: [0.0; 2],
            nu: [0.0; 2],
            t_h: [0.0; 2],
            failures: Vec::new(),
        };
        for (k, (ev, name)) in [(f, "fast"), (d, "dense")].into_iter().enumerate() {
            let alpha = ev.alpha_per_s / w0 * 1e5;
            let nu = ev.nu_rad_s() / w0;
            let t_h = ev.period_s() / 3600.0;
            row.alpha[k] = alpha;
            row.nu[k] = nu;
            row.t_h[k] = t_h;
            let mut fail = |c: bool, what: String| {
                if !c {
                    row.failures.push(format!("example {ex} ({name}): {what}"));
                }
            };
            fail(
                (alpha - ra).abs() <= 0.5e-6,
                format!("alpha {alpha:.6} differs from the reference {ra:.6} in the digits shown"),
            );
            fail(
                (nu - rnu).abs() <= 0.5e-8,
                format!("nu {nu:.8} differs from the reference {rnu:.8} in the digits shown"),
            );
            fail(
                alpha.signum() == pa.signum(),
                format!("alpha {alpha:.4} has another sign than the paper's {pa}"),
            );
            // The paper's T comes from eq. (20) with its own nu (5 decimals) and is printed
            // to 3 decimals: compare within that rounding plus what the 1e-5 tolerance on
            // nu does to T (dT/dnu = T / |Omega - nu|).
            let t_tol = 0.5e-3 + t_h / (om - nu).abs() * 1e-5;
            fail(
                (t_h - pt).abs() <= t_tol,
                format!("T {t_h:.4} h is more than {t_tol:.4} h from the paper's {pt} h"),
            );
            fail(
                (nu - pnu).abs() <= 1e-5,
                format!("nu {nu:.6} is more than 1e-5 from the paper's {pnu}"),
            );
            fail(
                (alpha - pa).abs() <= 0.3,
                format!("alpha {alpha:.4} is more than 0.3e-5 from the paper's {pa}"),
            );
            fail(
                nu < om,
                "the spiral does not turn against rotation as the paper says".into(),
            );
        }
        rows.push(row);
    }
    let nat = modes::modes(
        model,
        &OperatingPoint {
            speed_rad_s: 0.0,
            oil_c: None,
        },
        true,
        10.0 * ns / 60.0,
    )
    .map_err(|e| CliError::failure(e.to_string()))?;
    let mut freqs: Vec<f64> = nat.iter().map(|m| m.eigenvalue.im / w0).collect();
    freqs.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
    let mut failures = Vec::new();
    for (k, want) in NATURAL.iter().enumerate() {
        match freqs.get(k) {
            Some(f) if (f - want).abs() <= 1e-6 => {}
            Some(f) => failures.push(format!(
                "natural frequency {} is {f:.7} omega0, eq. (17) says {want}",
                k + 1
            )),
            None => failures.push(format!("natural frequency {} is missing", k + 1)),
        }
    }
    Ok((rows, freqs, failures))
}

/// Run `verify`.
pub fn run(a: Args) -> CliResult {
    let model = match &a.model {
        Some(p) => super::load_model(p)?,
        None => RotorModel::from_toml_str(
            KELLENBERGER_TOML,
            "config/models/kellenberger.toml (embedded)",
            None,
        )
        .map_err(|e| CliError::failure(e.to_string()))?,
    };
    let (rows, freqs, nat_fail) = compute(&model)?;
    let all: Vec<String> = rows
        .iter()
        .flat_map(|r| r.failures.iter().cloned())
        .chain(nat_fail.iter().cloned())
        .collect();
    if a.json {
        let r: Vec<_> = rows
            .iter()
            .zip(TABLE1.iter())
            .map(|(r, t)| {
                json!({"example": r.ex, "omega_over_omega0": t.1, "p": t.2,
                       "fast": {"alpha_1e5": r.alpha[0], "nu": r.nu[0], "t_h": r.t_h[0]},
                       "dense": {"alpha_1e5": r.alpha[1], "nu": r.nu[1], "t_h": r.t_h[1]},
                       "paper": {"alpha_1e5": t.3, "nu": t.4, "t_h": t.5},
                       "reference": {"alpha_1e5": t.6, "nu": t.7}})
            })
            .collect();
        print_json(
            &json!({"table1": r, "natural_frequencies_omega0": freqs.iter().take(2).collect::<Vec<_>>(), "failures": all, "pass": all.is_empty()}),
        );
    } else {
        println!(
            "Table 1 of the paper (alpha in 1e-5 omega0, nu in omega0, T in h for n_s = 1000 1/min)"
        );
        println!(
            "{:>3} {:>6} {:>9} | {:>10} {:>10} {:>10} {:>10} | {:>11} {:>11} {:>11} {:>11} | {:>6} {:>6} {:>6}",
            "ex",
            "Om/w0",
            "p",
            "alpha fast",
            "dense",
            "paper",
            "reference",
            "nu fast",
            "dense",
            "paper",
            "reference",
            "T fast",
            "dense",
            "paper"
        );
        for (r, t) in rows.iter().zip(TABLE1.iter()) {
            println!(
                "{:>3} {:>6} {:>9.3e} | {:>10.6} {:>10.6} {:>10.4} {:>10.6} | {:>11.8} {:>11.8} {:>11.5} {:>11.8} | {:>6.3} {:>6.3} {:>6.3}",
                r.ex,
                t.1,
                t.2,
                r.alpha[0],
                r.alpha[1],
                t.3,
                t.6,
                r.nu[0],
                r.nu[1],
                t.4,
                t.7,
                r.t_h[0],
                r.t_h[1],
                t.5
            );
        }
        println!(
            "T is eq. (20) with nu at full precision; the paper used its nu rounded to 5 decimals."
        );
        println!(
            "undamped natural frequencies (eq. 17): {} omega0 (paper: 0.471, 1.333)",
            freqs
                .iter()
                .take(2)
                .map(|f| format!("{f:.7}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
        if all.is_empty() {
            println!("verify: all values within the paper's tolerances and the reference digits");
        }
    }
    if all.is_empty() {
        Ok(())
    } else {
        Err(CliError::failure(format!(
            "verification failed: {}",
            all.join("; ")
        )))
    }
}
