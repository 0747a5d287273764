//! The Campbell diagram: damped natural frequencies and damping ratios against speed,
//! each mode followed across speeds by the continuity of its shape, and the critical
//! speeds where a mode's damped frequency crosses the 1X line.
//!
//! - **Tracking**: between consecutive speeds, the modal assurance criterion
//!   `MAC = |x^H y|^2 / (|x|^2 |y|^2)` of every old shape with every new one; pairs are
//!   taken greedily in descending MAC, each mode at most once, and only with
//!   MAC >= [`MAC_MIN`]. A mode without partner starts a new track (it entered the
//!   band); a track without partner ends. Sorting by frequency is never used, so
//!   crossing and veering modes keep their identity.
//! - **Continuation**: the modes at the previous speeds, extrapolated linearly in speed,
//!   start the structured solver's secant at the next speed; the argument principle
//!   still counts the band at every speed, so a mode entering it is found too.
//! - **Whirl**: [`super::modal::whirl_of`] (orbit sense at the node of largest
//!   amplitude).
//! - **Critical speeds**: where `Im lambda(Omega) - Omega` of a track changes sign
//!   between two speeds, refined by the Illinois (regula falsi) method on
//!   `Omega`, following the mode's root with the secant at each trial speed. Crossings
//!   of modes with a damping ratio of [`CRITICAL_DAMPING_MAX`] or more (amplification
//!   factor `1 / (2 zeta)` below 2.5, API 684) are listed but not called critical.

use std::sync::Arc;

use num_complex::Complex64 as C64;

use super::modal::{ModalSolver, Whirl, whirl_of};
use super::structure::OperatingPoint;
use super::thermal::SolveError;
use crate::model::RotorModel;
use crate::sample::rad_s_to_rpm;

/// Shapes with a MAC below this are never the same mode.
pub const MAC_MIN: f64 = 0.5;

/// Damping ratio from which a 1X crossing is not a critical speed (API 684: an
/// amplification factor `1 / (2 zeta)` below 2.5).
pub const CRITICAL_DAMPING_MAX: f64 = 0.2;

/// One mode at one speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackPoint {
    /// Index into [`Campbell::speeds_rad_s`].
    pub speed_index: usize,
    /// Eigenvalue, 1/s.
    pub eigenvalue: C64,
    /// Damped natural frequency `Im lambda / 2 pi`, Hz.
    pub frequency_hz: f64,
    /// Damping ratio `-Re lambda / |lambda|`, -.
    pub damping_ratio: f64,
    /// Sense of whirl.
    pub whirl: Whirl,
    /// Share of the shaft's translational motion in h, 0..1.
    pub h_share: f64,
}

/// One mode followed across speeds (consecutive speed indices).
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// 1-based track number, in order of the frequency where the track starts.
    pub number: usize,
    /// Points, in ascending speed index, without gaps.
    pub points: Vec<TrackPoint>,
}

/// A crossing of a tracked mode with the 1X line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Track number.
    pub track: usize,
    /// Speed of the crossing, rpm.
    pub speed_rpm: f64,
    /// Damped frequency there (equal to the speed), Hz.
    pub frequency_hz: f64,
    /// Damping ratio there, -.
    pub damping_ratio: f64,
    /// Sense of whirl there.
    pub whirl: Whirl,
    /// Whether it is a critical speed (damping ratio below [`CRITICAL_DAMPING_MAX`]).
    pub critical: bool,
}

/// A Campbell diagram.
#[derive(Debug, Clone, PartialEq)]
pub struct Campbell {
    /// The speeds, rad/s, ascending.
    pub speeds_rad_s: Vec<f64>,
    /// Oil inlet temperature, degC (None: each table's reference state).
    pub oil_c: Option<f64>,
    /// Highest frequency of the band, Hz.
    pub max_hz: f64,
    /// Modes counted in the band at each speed (argument principle; all were found).
    pub counts: Vec<usize>,
    /// The tracked modes.
    pub tracks: Vec<Track>,
    /// Crossings with 1X, ascending in speed.
    pub crossings: Vec<Crossing>,
    /// Evaluations of `det Z` used.
    pub evaluations: usize,
}

impl Campbell {
    /// The critical speed nearest `speed_rpm`, if any.
    pub fn nearest_critical(&self, speed_rpm: f64) -> Option<Crossing> {
        nearest_critical_in(&self.crossings, speed_rpm)
    }
}

/// The critical speed among `crossings` nearest `speed_rpm`, if any.
pub fn nearest_critical_in(crossings: &[Crossing], speed_rpm: f64) -> Option<Crossing> {
    crossings
        .iter()
        .filter(|c| c.critical)
        .min_by(|a, b| {
            (a.speed_rpm - speed_rpm)
                .abs()
                .total_cmp(&(b.speed_rpm - speed_rpm).abs())
        })
        .copied()
}

/// MAC of two shapes.
pub fn mac(x: &[C64], y: &[C64]) -> f64 {
    let mut xy = C64::new(0.0, 0.0);
    let (mut xx, mut yy) = (0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        xy += a.conj() * b;
        xx += a.norm_sqr();
        yy += b.norm_sqr();
    }
    if xx > 0.0 && yy > 0.0 {
        xy.norm_sqr() / (xx * yy)
    } else {
        0.0
    }
}

/// Check speeds: finite, zero or positive, strictly ascending, at least two.
fn check_speeds(speeds: &[f64]) -> Result<(), SolveError> {
    if speeds.len() < 2 {
        return Err(SolveError::Input(format!(
            "a Campbell diagram needs at least two speeds, got {}",
            speeds.len()
        )));
    }
    if let Some(s) = speeds.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
        return Err(SolveError::Input(format!(
            "speeds must be zero or positive, got {s} rad/s"
        )));
    }
    if speeds.windows(2).any(|w| !(w[1] > w[0])) {
        return Err(SolveError::Input(
            "speeds must be strictly ascending".into(),
        ));
    }
    Ok(())
}

/// The Campbell diagram of `model` at `speeds_rad_s` (ascending), oil inlet
/// temperature `oil_c`, modes up to `max_hz`.
pub fn campbell(
    model: impl Into<Arc<RotorModel>>,
    speeds_rad_s: &[f64],
    oil_c: Option<f64>,
    max_hz: f64,
) -> Result<Campbell, SolveError> {
    check_speeds(speeds_rad_s)?;
    let mut solver = ModalSolver::new(model);
    let e0 = solver.evaluations();
    // Open tracks: index into `tracks`, with the last shape.
    let mut tracks: Vec<Track> = Vec::new();
    let mut open: Vec<(usize, Vec<C64>)> = Vec::new();
    let mut counts = Vec::with_capacity(speeds_rad_s.len());
    for (k, &omega) in speeds_rad_s.iter().enumerate() {
        let op = OperatingPoint {
            speed_rad_s: omega,
            oil_c,
        };
        // Guesses: open tracks extrapolated linearly in speed.
        let guesses: Vec<C64> = open
            .iter()
            .map(|(t, _)| {
                let p = &tracks[*t].points;
                let last = p[p.len() - 1];
                if p.len() >= 2 {
                    let prev = p[p.len() - 2];
                    let (w0, w1) = (
                        speeds_rad_s[prev.speed_index],
                        speeds_rad_s[last.speed_index],
                    );
                    let f = (omega - w1) / (w1 - w0);
                    last.eigenvalue + f * (last.eigenvalue - prev.eigenvalue)
                } else {
                    last.eigenvalue
                }
            })
            .collect();
        let set = solver
            .solve_from(&op, max_hz, &guesses)
            .map_err(|e| match e {
                SolveError::Modal(m) => {
                    SolveError::Modal(format!("{m} at {:.1} rpm", rad_s_to_rpm(omega)))
                }
                other => other,
            })?;
        counts.push(set.counted);
        // Greedy assignment in descending MAC.
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, (_, shape)) in open.iter().enumerate() {
            for (j, y) in set.shapes.iter().enumerate() {
                let m = mac(shape, y);
                if m >= MAC_MIN {
                    pairs.push((m, i, j));
                }
            }
        }
        pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut old_taken = vec![false; open.len()];
        let mut new_of = vec![None; set.eigenvalues.len()];
        for (_, i, j) in pairs {
            if !old_taken[i] && new_of[j].is_none() {
                old_taken[i] = true;
                new_of[j] = Some(open[i].0);
            }
        }
        let mut next_open = Vec::with_capacity(set.eigenvalues.len());
        for (j, (&l, shape)) in set.eigenvalues.iter().zip(&set.shapes).enumerate() {
            let (whirl, h_share) = whirl_of(shape);
            let point = TrackPoint {
                speed_index: k,
                eigenvalue: l,
                frequency_hz: l.im / (2.0 * std::f64::consts::PI),
                damping_ratio: -l.re / l.norm(),
                whirl,
                h_share,
            };
            let t = match new_of[j] {
                Some(t) => t,
                None => {
                    tracks.push(Track {
                        number: 0,
                        points: Vec::new(),
                    });
                    tracks.len() - 1
                }
            };
            tracks[t].points.push(point);
            next_open.push((t, shape.clone()));
        }
        open = next_open;
    }
    // Number tracks by the frequency where they start (then by starting speed).
    let mut order: Vec<usize> = (0..tracks.len()).collect();
    order.sort_by(|&a, &b| {
        let (pa, pb) = (tracks[a].points[0], tracks[b].points[0]);
        pa.speed_index
            .min(1)
            .cmp(&pb.speed_index.min(1))
            .then(pa.frequency_hz.total_cmp(&pb.frequency_hz))
            .then(pa.speed_index.cmp(&pb.speed_index))
    });
    let mut sorted: Vec<Track> = order.iter().map(|&i| tracks[i].clone()).collect();
    for (n, t) in sorted.iter_mut().enumerate() {
        t.number = n + 1;
    }
    let mut crossings = Vec::new();
    for t in &sorted {
        for w in t.points.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (wa, wb) = (speeds_rad_s[a.speed_index], speeds_rad_s[b.speed_index]);
            let (ga, gb) = (a.eigenvalue.im - wa, b.eigenvalue.im - wb);
            if ga == 0.0 || ga.signum() != gb.signum() {
                if let Some(c) = refine_crossing(&mut solver, t.number, oil_c, (wa, a), (wb, b)) {
                    crossings.push(c);
                }
            }
        }
    }
    crossings.sort_by(|a, b| a.speed_rpm.total_cmp(&b.speed_rpm));
    Ok(Campbell {
        speeds_rad_s: speeds_rad_s.to_vec(),
        oil_c,
        max_hz,
        counts,
        tracks: sorted,
        crossings,
        evaluations: solver.evaluations() - e0,
    })
}

/// Refine a crossing `Im lambda(Omega) = Omega` between two tracked points by the
/// Illinois method on Omega; the mode's root is followed by the secant from the
/// eigenvalue interpolated between the bracket's ends.
fn refine_crossing(
    solver: &mut ModalSolver,
    track: usize,
    oil_c: Option<f64>,
    a: (f64, TrackPoint),
    b: (f64, TrackPoint),
) -> Option<Crossing> {
    let (mut wa, mut la) = (a.0, a.1.eigenvalue);
    let (mut wb, mut lb) = (b.0, b.1.eigenvalue);
    let (mut ga, mut gb) = (la.im - wa, lb.im - wb);
    let mut side = 0i8;
    let mut w = wa;
    let mut l = la;
    for _ in 0..60 {
        if ga == gb {
            break;
        }
        w = (wa * gb - wb * ga) / (gb - ga);
        let t = (w - wa) / (wb - wa);
        let guess = la + t * (lb - la);
        let op = OperatingPoint {
            speed_rad_s: w,
            oil_c,
        };
        l = solver.root_near(&op, guess)?;
        let g = l.im - w;
        if g.abs() <= 1e-12 * w.abs().max(1.0) || (wb - wa).abs() <= 1e-12 * wb.abs() {
            break;
        }
        if g.signum() == gb.signum() {
            wb = w;
            lb = l;
            gb = g;
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        } else {
            wa = w;
            la = l;
            ga = g;
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        }
    }
    let op = OperatingPoint {
        speed_rad_s: w,
        oil_c,
    };
    solver.prepare(&op);
    let shape = solver.shape(l);
    let (whirl, _) = whirl_of(&shape);
    let damping_ratio = -l.re / l.norm();
    Some(Crossing {
        track,
        speed_rpm: rad_s_to_rpm(w),
        frequency_hz: l.im / (2.0 * std::f64::consts::PI),
        damping_ratio,
        whirl,
        critical: damping_ratio < CRITICAL_DAMPING_MAX,
    })
}

/// Crossings with 1X of `model` at oil temperature `oil_c` between standstill and
/// `max_rpm`, from a Campbell diagram of `count` speeds (the band reaches 10 % above
/// the top speed's 1X, so every crossing below `max_rpm` is in it).
pub fn critical_speeds(
    model: impl Into<Arc<RotorModel>>,
    oil_c: Option<f64>,
    max_rpm: f64,
    count: usize,
) -> Result<Campbell, SolveError> {
    if !(max_rpm.is_finite() && max_rpm > 0.0) {
        return Err(SolveError::Input(format!(
            "the top speed must be positive, got {max_rpm} rpm"
        )));
    }
    let count = count.max(2);
    let top = crate::sample::rpm_to_rad_s(max_rpm);
    let speeds: Vec<f64> = (0..count)
        .map(|i| top * i as f64 / (count - 1) as f64)
        .collect();
    campbell(model, &speeds, oil_c, 1.1 * max_rpm / 60.0)
}

/// Speeds of the Campbell diagram behind [`nearest_critical_speed`].
pub const CRITICAL_SEARCH_SPEEDS: usize = 48;

/// The top of the speed range searched for critical speeds around `speed_rpm`: 25 %
/// above the larger of the model's rated speed and `speed_rpm`, rpm.
pub fn critical_search_top(model: &RotorModel, speed_rpm: f64) -> f64 {
    1.25 * model.rated_speed_rpm.unwrap_or(0.0).max(speed_rpm).max(1.0)
}

/// The critical speed (damping ratio below [`CRITICAL_DAMPING_MAX`]) nearest
/// `speed_rpm` at oil temperature `oil_c`, searched from standstill to
/// [`critical_search_top`]; None when there is none in that range.
pub fn nearest_critical_speed(
    model: impl Into<Arc<RotorModel>>,
    speed_rpm: f64,
    oil_c: Option<f64>,
) -> Result<Option<Crossing>, SolveError> {
    if !(speed_rpm.is_finite() && speed_rpm >= 0.0) {
        return Err(SolveError::Input(format!(
            "the speed must be zero or positive, got {speed_rpm} rpm"
        )));
    }
    let model: Arc<RotorModel> = model.into();
    let top = critical_search_top(&model, speed_rpm);
    let c = critical_speeds(model, oil_c, top, CRITICAL_SEARCH_SPEEDS)?;
    Ok(c.nearest_critical(speed_rpm))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mac_is_one_for_scaled_shapes_and_zero_for_orthogonal() {
        let x = vec![C64::new(1.0, 2.0), C64::new(-0.5, 0.1)];
        let y: Vec<C64> = x.iter().map(|v| v * C64::new(0.3, -2.0)).collect();
        assert!((mac(&x, &y) - 1.0).abs() < 1e-14);
        let z = vec![C64::new(0.0, 0.0), C64::new(1.0, 0.0)];
        let w = vec![C64::new(1.0, 0.0), C64::new(0.0, 0.0)];
        assert_eq!(mac(&z, &w), 0.0);
    }

    #[test]
    fn bad_speeds_are_one_sentence() {
        let e = check_speeds(&[10.0]).unwrap_err().to_string();
        assert!(e.contains("at least two"), "{e}");
        let e = check_speeds(&[10.0, 5.0]).unwrap_err().to_string();
        assert!(e.contains("ascending"), "{e}");
        let e = check_speeds(&[f64::NAN, 5.0]).unwrap_err().to_string();
        assert!(e.contains("zero or positive"), "{e}");
    }
}
