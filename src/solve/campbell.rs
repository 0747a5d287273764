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
//! - **Continuation**: the modes at the previous speeds, extrapolated in speed,
//!   start the structured solver's secant at the next speed; the argument principle
//!   still counts the band at every speed, so a mode entering it is found too. Long
//!   diagrams are solved in contiguous chunks on one thread per core (see
//!   [`campbell`]), joined by the same MAC assignment.
//! - **Whirl**: [`super::modal::whirl_of`] (orbit sense at the node of largest
//!   amplitude).
//! - **Critical speeds**: where `Im lambda(Omega) - Omega` of a track changes sign
//!   between two speeds, refined by the Illinois (regula falsi) method on
//!   `Omega`, following the mode's root with the secant at each trial speed. Crossings
//!   of modes with a damping ratio of [`CRITICAL_DAMPING_MAX`] or more (amplification
//!   factor `1 / (2 zeta)` below 2.5, API 684) are listed but not called critical.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use num_complex::Complex64 as C64;

use super::modal::{ModalSet, ModalSolver, Whirl, whirl_of};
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

/// Fewest speeds a chunk of the diagram solved on a thread of its own has (a chunk
/// starts without guesses, which costs about three followed speeds).
pub const MIN_CHUNK_SPEEDS: usize = 25;

/// Most threads a Campbell diagram uses.
pub const MAX_THREADS: usize = 8;

/// The modes at consecutive speeds of one chunk, each linked to its partner at the
/// speed before.
struct Chunk {
    sets: Vec<ModalSet>,
    /// Per set after the first: for each mode, the index of its partner in the set
    /// before (greedy MAC), if it has one.
    links: Vec<Vec<Option<usize>>>,
    evaluations: usize,
}

/// Greedy assignment in descending MAC (at least [`MAC_MIN`]): for each of `new`, the
/// index of its partner among `old`, each used at most once.
fn assign(old: &[Vec<C64>], new: &[Vec<C64>]) -> Vec<Option<usize>> {
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, x) in old.iter().enumerate() {
        for (j, y) in new.iter().enumerate() {
            let m = mac(x, y);
            if m >= MAC_MIN {
                pairs.push((m, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut old_taken = vec![false; old.len()];
    let mut new_of = vec![None; new.len()];
    for (_, i, j) in pairs {
        if !old_taken[i] && new_of[j].is_none() {
            old_taken[i] = true;
            new_of[j] = Some(i);
        }
    }
    new_of
}

/// Solve the speeds of one chunk in order, each from the modes of the speeds before
/// (extrapolated in speed along the links: quadratically through the last three,
/// linearly while a mode has only two).
fn solve_chunk(
    model: Arc<RotorModel>,
    speeds: &[f64],
    oil_c: Option<f64>,
    max_hz: f64,
    alone: bool,
    done: Option<&AtomicUsize>,
) -> Result<Chunk, SolveError> {
    let mut solver = ModalSolver::new(model);
    // A chunk alone may split each solve over two threads; chunks side by side keep
    // every core busy already.
    if !alone {
        solver.set_parallel(false);
    }
    let e0 = solver.evaluations();
    let mut sets: Vec<ModalSet> = Vec::with_capacity(speeds.len());
    let mut links: Vec<Vec<Option<usize>>> = Vec::with_capacity(speeds.len());
    for (k, &omega) in speeds.iter().enumerate() {
        let op = OperatingPoint {
            speed_rad_s: omega,
            oil_c,
        };
        let guesses: Vec<C64> = match sets.last() {
            None => Vec::new(),
            Some(last) => last
                .eigenvalues
                .iter()
                .enumerate()
                .map(|(j, &l)| {
                    // Back along the links: the mode one and two speeds before.
                    let b1 = (k >= 2).then(|| links[k - 2][j]).flatten();
                    let b2 = b1.and_then(|i| (k >= 3).then(|| links[k - 3][i]).flatten());
                    let w = |i: usize| speeds[i];
                    match (b1, b2) {
                        // Quadratic through the last three (Lagrange in speed).
                        (Some(i1), Some(i2)) => {
                            let (l1, l2) =
                                (sets[k - 2].eigenvalues[i1], sets[k - 3].eigenvalues[i2]);
                            let (x0, x1, x2, x) = (w(k - 1), w(k - 2), w(k - 3), omega);
                            let c0 = (x - x1) * (x - x2) / ((x0 - x1) * (x0 - x2));
                            let c1 = (x - x0) * (x - x2) / ((x1 - x0) * (x1 - x2));
                            let c2 = (x - x0) * (x - x1) / ((x2 - x0) * (x2 - x1));
                            l * c0 + l1 * c1 + l2 * c2
                        }
                        (Some(i1), _) => {
                            let p = sets[k - 2].eigenvalues[i1];
                            let f = (omega - w(k - 1)) / (w(k - 1) - w(k - 2));
                            l + f * (l - p)
                        }
                        _ => l,
                    }
                })
                .collect(),
        };
        let set = solver
            .solve_from(&op, max_hz, &guesses)
            .map_err(|e| match e {
                SolveError::Modal(m) => {
                    SolveError::Modal(format!("{m} at {:.1} rpm", rad_s_to_rpm(omega)))
                }
                other => other,
            })?;
        if let Some(last) = sets.last() {
            links.push(assign(&last.shapes, &set.shapes));
        }
        sets.push(set);
        if let Some(d) = done {
            d.fetch_add(1, Ordering::Relaxed);
        }
    }
    Ok(Chunk {
        sets,
        links,
        evaluations: solver.evaluations() - e0,
    })
}

/// Threads for `jobs` pieces of work: the machine's parallelism, at most
/// [`MAX_THREADS`] and at most `jobs`, at least one.
fn threads_for(jobs: usize) -> usize {
    std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(MAX_THREADS)
        .min(jobs)
        .max(1)
}

/// How many chunks (threads) [`campbell`] solves a diagram of `speeds` speeds in.
pub fn chunks_for(speeds: usize) -> usize {
    threads_for(speeds / MIN_CHUNK_SPEEDS)
}

/// The Campbell diagram of `model` at `speeds_rad_s` (ascending), oil inlet
/// temperature `oil_c`, modes up to `max_hz`.
///
/// The speeds are cut into contiguous chunks of at least [`MIN_CHUNK_SPEEDS`], solved
/// on threads of their own (one per core, at most [`MAX_THREADS`]); each chunk
/// follows its modes from speed to speed, and the tracks are joined across the
/// chunks' ends by the same MAC assignment. The crossings are refined on as many
/// threads.
pub fn campbell(
    model: impl Into<Arc<RotorModel>>,
    speeds_rad_s: &[f64],
    oil_c: Option<f64>,
    max_hz: f64,
) -> Result<Campbell, SolveError> {
    campbell_in_chunks(
        model,
        speeds_rad_s,
        oil_c,
        max_hz,
        chunks_for(speeds_rad_s.len()),
    )
}

/// [`campbell`] with the speeds cut into `chunks` chunks (at least one, at most one per
/// speed), each on a thread of its own: the diagram is the same for any number.
pub fn campbell_in_chunks(
    model: impl Into<Arc<RotorModel>>,
    speeds_rad_s: &[f64],
    oil_c: Option<f64>,
    max_hz: f64,
    chunks: usize,
) -> Result<Campbell, SolveError> {
    campbell_counted(model, speeds_rad_s, oil_c, max_hz, chunks, None)
}

/// [`campbell`] counting the speeds solved in `done` as it goes (for a progress bar
/// drawn by another thread); the diagram is the same.
pub fn campbell_with_progress(
    model: impl Into<Arc<RotorModel>>,
    speeds_rad_s: &[f64],
    oil_c: Option<f64>,
    max_hz: f64,
    done: &AtomicUsize,
) -> Result<Campbell, SolveError> {
    let chunks = chunks_for(speeds_rad_s.len());
    campbell_counted(model, speeds_rad_s, oil_c, max_hz, chunks, Some(done))
}

fn campbell_counted(
    model: impl Into<Arc<RotorModel>>,
    speeds_rad_s: &[f64],
    oil_c: Option<f64>,
    max_hz: f64,
    chunks: usize,
    done: Option<&AtomicUsize>,
) -> Result<Campbell, SolveError> {
    check_speeds(speeds_rad_s)?;
    let model: Arc<RotorModel> = model.into();
    let n = speeds_rad_s.len();
    let chunks = chunks.clamp(1, n);
    let bounds: Vec<(usize, usize)> = (0..chunks)
        .map(|c| (c * n / chunks, (c + 1) * n / chunks))
        .collect();
    let solved: Vec<Result<Chunk, SolveError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = bounds
            .iter()
            .map(|&(a, b)| {
                let model = model.clone();
                let speeds = &speeds_rad_s[a..b];
                scope.spawn(move || solve_chunk(model, speeds, oil_c, max_hz, chunks == 1, done))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let mut sets: Vec<ModalSet> = Vec::with_capacity(n);
    let mut links: Vec<Vec<Option<usize>>> = Vec::with_capacity(n);
    let mut evaluations = 0;
    for chunk in solved {
        let chunk = chunk?;
        evaluations += chunk.evaluations;
        if let (Some(last), Some(first)) = (sets.last(), chunk.sets.first()) {
            links.push(assign(&last.shapes, &first.shapes));
        }
        links.extend(chunk.links);
        sets.extend(chunk.sets);
    }
    let counts = sets.iter().map(|s| s.counted).collect();
    // Tracks from the links: a mode without partner starts a new track.
    let mut tracks: Vec<Track> = Vec::new();
    let mut track_of: Vec<usize> = Vec::new();
    for (k, set) in sets.iter().enumerate() {
        let mut next = Vec::with_capacity(set.eigenvalues.len());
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
            let partner = if k == 0 { None } else { links[k - 1][j] };
            let t = match partner {
                Some(i) => track_of[i],
                None => {
                    tracks.push(Track {
                        number: 0,
                        points: Vec::new(),
                    });
                    tracks.len() - 1
                }
            };
            tracks[t].points.push(point);
            next.push(t);
        }
        track_of = next;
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
    // The crossings: each bracket of a sign change of Im lambda - Omega along a track,
    // refined on threads of their own.
    let mut jobs = Vec::new();
    for t in &sorted {
        for w in t.points.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (wa, wb) = (speeds_rad_s[a.speed_index], speeds_rad_s[b.speed_index]);
            let (ga, gb) = (a.eigenvalue.im - wa, b.eigenvalue.im - wb);
            if ga == 0.0 || ga.signum() != gb.signum() {
                jobs.push((t.number, (wa, a), (wb, b)));
            }
        }
    }
    let workers = threads_for(jobs.len() / 2);
    let refined: Vec<(Vec<Crossing>, usize)> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|w| {
                let model = model.clone();
                let mine: Vec<_> = jobs.iter().skip(w).step_by(workers).copied().collect();
                scope.spawn(move || {
                    let mut solver = ModalSolver::new(model);
                    solver.set_parallel(false);
                    let found = mine
                        .into_iter()
                        .filter_map(|(track, a, b)| {
                            refine_crossing(&mut solver, track, oil_c, a, b)
                        })
                        .collect();
                    (found, solver.evaluations())
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e)))
            .collect()
    });
    let mut crossings = Vec::new();
    for (c, e) in refined {
        crossings.extend(c);
        evaluations += e;
    }
    crossings.sort_by(|a, b| a.speed_rpm.total_cmp(&b.speed_rpm));
    Ok(Campbell {
        speeds_rad_s: speeds_rad_s.to_vec(),
        oil_c,
        max_hz,
        counts,
        tracks: sorted,
        crossings,
        evaluations,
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
