//! What would make an identified spiral decay: the oil inlet temperature of the hot
//! spot's bearing, and the nearest shaft speed, at which the model predicts
//! alpha <= -margin. The margin (the Monitor's `diagnosis.advice_margin_per_s`, 2e-5
//! 1/s by default; 0 in [`advise`]) keeps the advice from aiming at the bare threshold,
//! where a tenth of a degree of error in the oil reading or in the identification
//! turns "decays" into "grows".
//!
//! The heat parameters come from the measurement, not from the model file: p and q
//! identified at the current operating point (PHYSICS.md §6) are carried to other oil
//! temperatures with the model's own oil dependence, scaled to the identified values,
//! `p(T) = p_id / p_model(T0) * p_model(T)` and the same for q (T0 the current oil
//! temperature). The bearing tables are interpolated as everywhere else (bilinear,
//! clamped), so the search stays inside the tables' ranges: beyond them the model has
//! nothing to say, and the advice is "none within the tables".
//!
//! Each search walks from the current point outward in both directions on a grid
//! (alpha is evaluated with the fast solver, about 0.1 ms a point on tg9), brackets the
//! first sign change on each side and refines it by the Illinois variant of regula
//! falsi, keeping the stable end of the bracket. The answer is then rounded (0.1 degC,
//! 1 rpm) away from the unstable side and checked again, so that the advised point
//! itself has alpha <= 0 in the model.

use super::structure::OperatingPoint;
use super::thermal::{FastSolver, SolveError, ThermalSpec};
use crate::model::RotorModel;
use crate::sample::rpm_to_rad_s;

/// Lowest speed the speed search goes down to, rpm (a monitoring system gives no 1X
/// vectors below it, and the thermal eigenvalue needs a turning shaft).
pub const MIN_ADVICE_SPEED_RPM: f64 = 60.0;

/// Grid steps of the outward walk per table range.
const OIL_STEPS: f64 = 50.0;
const SPEED_STEPS: f64 = 120.0;

/// An operating point and the heat parameters identified there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdviceRequest {
    /// Index of the hot spot into `model.hot_spots`.
    pub hot_spot: usize,
    /// Current shaft speed, rpm.
    pub speed_rpm: f64,
    /// Current oil inlet temperature of the oil bearing, degC (None: not measured; no
    /// oil advice then).
    pub oil_c: Option<f64>,
    /// Identified heat parameter at the current point: p [-] (p* [s^2] for the
    /// acceleration law).
    pub param: f64,
    /// Identified q at the current point, 1/s.
    pub q_per_s: f64,
}

/// One advised operating point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Target {
    /// The advised value: oil inlet temperature (degC) or speed (rpm).
    pub value: f64,
    /// The model's alpha there with the scaled parameters, 1/s (<= -margin).
    pub alpha_per_s: f64,
}

/// The outcome of one search.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Search {
    /// Already decaying at the current point (alpha <= 0): nothing to change.
    AlreadyStable,
    /// The nearest point with alpha <= 0.
    Found(Target),
    /// No point with alpha <= 0 within the searched range.
    NoneWithinTables,
    /// The search is not possible (one sentence why: no oil reading, no oil
    /// dependence in the model).
    NotApplicable(&'static str),
}

impl Search {
    /// The advised value, if a change is advised.
    pub fn value(&self) -> Option<f64> {
        match self {
            Search::Found(t) => Some(t.value),
            _ => None,
        }
    }
}

/// What the model says would make the spiral decay.
#[derive(Debug, Clone, PartialEq)]
pub struct Advice {
    /// Hot-spot name.
    pub hot_spot: String,
    /// Bearing whose oil inlet temperature is meant (the hot spot's oil bearing).
    pub oil_bearing: Option<String>,
    /// Speed the advice starts from, rpm.
    pub speed_rpm: f64,
    /// Oil temperature the advice starts from, degC.
    pub oil_c: Option<f64>,
    /// The model's alpha at the current point with the identified parameters, 1/s
    /// (reproduces the measured growth rate when identification converged).
    pub alpha_now_per_s: f64,
    /// Oil temperature searched over, degC (None: no oil dependence).
    pub oil_range_c: Option<[f64; 2]>,
    /// Speed range searched over, rpm.
    pub speed_range_rpm: [f64; 2],
    /// Oil inlet temperature at the current speed.
    pub oil: Search,
    /// Speed at the current oil temperature.
    pub speed: Search,
    /// The margin aimed at: advised points have alpha <= -this, 1/s.
    pub margin_per_s: f64,
}

/// The hot spot's parameters at oil temperature `oil`, scaled to the identified ones.
#[derive(Debug, Clone, Copy)]
struct Scaled {
    hot_spot: usize,
    param_ratio: f64,
    q_ratio: f64,
    param: f64,
    q: f64,
}

impl Scaled {
    fn new(model: &RotorModel, req: &AdviceRequest) -> Self {
        let (p0, q0) = model.hot_spots[req.hot_spot].params.at(req.oil_c);
        // A model value of zero cannot be scaled: keep the identified value constant.
        let ratio = |id: f64, m: f64| if m != 0.0 { id / m } else { f64::NAN };
        Scaled {
            hot_spot: req.hot_spot,
            param_ratio: ratio(req.param, p0),
            q_ratio: ratio(req.q_per_s, q0),
            param: req.param,
            q: req.q_per_s,
        }
    }

    fn spec(&self, model: &RotorModel, oil: Option<f64>) -> ThermalSpec {
        let h = &model.hot_spots[self.hot_spot];
        let (pm, qm) = h.params.at(oil);
        ThermalSpec {
            hot_spot: self.hot_spot,
            law: h.law,
            param: if self.param_ratio.is_finite() {
                self.param_ratio * pm
            } else {
                self.param
            },
            q_per_s: if self.q_ratio.is_finite() {
                self.q_ratio * qm
            } else {
                self.q
            },
        }
    }
}

/// The heat parameters (p or p*, q) of hot spot `req.hot_spot` at oil temperature
/// `oil_c`, scaled to the identified values as the advice does: what to give `eigen
/// --p --q` to check an advised oil temperature.
pub fn scaled_params(model: &RotorModel, req: &AdviceRequest, oil_c: Option<f64>) -> (f64, f64) {
    let s = Scaled::new(model, req).spec(model, oil_c);
    (s.param, s.q_per_s)
}

/// Oil temperatures over which the hot spot's parameters or its oil bearing's
/// coefficients are tabulated, degC (None: nothing depends on oil).
pub fn oil_range(model: &RotorModel, hot_spot: usize) -> Option<[f64; 2]> {
    let h = &model.hot_spots[hot_spot];
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    if h.params.oil_c.len() > 1 {
        lo = lo.min(h.params.oil_c[0]);
        hi = hi.max(h.params.oil_c[h.params.oil_c.len() - 1]);
    }
    // The hot spot's own bearing, else every bearing whose table depends on oil (the
    // operating point carries one oil temperature for the machine).
    let bearings: Vec<&crate::model::Bearing> = match h.oil_bearing {
        Some(b) => vec![&model.bearings[b]],
        None => model.bearings.iter().collect(),
    };
    for b in bearings {
        if b.table.depends_on_oil() {
            lo = lo.min(b.table.oil_c[0]);
            hi = hi.max(b.table.oil_c[b.table.oil_c.len() - 1]);
        }
    }
    (lo < hi).then_some([lo, hi])
}

/// Speeds over which the bearing tables are given, rpm, from
/// [`MIN_ADVICE_SPEED_RPM`]; a model with constant coefficients only gives
/// `[MIN_ADVICE_SPEED_RPM, 1.2 x rated or current speed]`.
pub fn speed_range(model: &RotorModel, current_rpm: f64) -> [f64; 2] {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for b in &model.bearings {
        let s = &b.table.speeds_rpm;
        if s.len() > 1 {
            lo = lo.min(s[0]);
            hi = hi.max(s[s.len() - 1]);
        }
    }
    if !(lo < hi) {
        lo = 0.0;
        hi = 1.2
            * model
                .rated_speed_rpm
                .unwrap_or(current_rpm)
                .max(current_rpm);
    }
    [lo.max(MIN_ADVICE_SPEED_RPM), hi.max(MIN_ADVICE_SPEED_RPM)]
}

/// Oil-temperature and speed advice for one hot spot aiming at the bare threshold
/// (alpha <= 0); see [`advise_with_margin`].
pub fn advise(solver: &mut FastSolver, req: &AdviceRequest) -> Result<Advice, SolveError> {
    advise_with_margin(solver, req, 0.0)
}

/// Oil-temperature and speed advice for one hot spot (see the module docs): the
/// nearest points where the model's alpha is at most `-margin_per_s` (1/s, >= 0).
/// Err only when the current point itself cannot be evaluated, or the margin is not a
/// finite number >= 0.
pub fn advise_with_margin(
    solver: &mut FastSolver,
    req: &AdviceRequest,
    margin_per_s: f64,
) -> Result<Advice, SolveError> {
    if !(margin_per_s.is_finite() && margin_per_s >= 0.0) {
        return Err(SolveError::Input(format!(
            "the advice margin must be a finite number >= 0 in 1/s, got {margin_per_s}"
        )));
    }
    if !(req.speed_rpm.is_finite() && req.speed_rpm > 0.0) {
        return Err(SolveError::Input(format!(
            "advice needs a turning shaft, got {} rpm",
            req.speed_rpm
        )));
    }
    if req.hot_spot >= solver.model().hot_spots.len() {
        return Err(SolveError::Input(format!(
            "hot spot index {} is out of range",
            req.hot_spot
        )));
    }
    if !(req.q_per_s.is_finite() && req.q_per_s > 0.0 && req.param.is_finite()) {
        return Err(SolveError::Input(format!(
            "advice needs identified heat parameters with q > 0, got {} and q = {} 1/s",
            req.param, req.q_per_s
        )));
    }
    let model = solver.model_arc();
    let scaled = Scaled::new(&model, req);
    let alpha = |solver: &mut FastSolver, rpm: f64, oil: Option<f64>| -> Result<f64, SolveError> {
        let spec = scaled.spec(&model, oil);
        let op = OperatingPoint {
            speed_rad_s: rpm_to_rad_s(rpm),
            oil_c: oil,
        };
        Ok(solver.eigenvalues(&op, &[spec])?[0].alpha_per_s)
    };
    let alpha_now = alpha(solver, req.speed_rpm, req.oil_c)?;
    // The searches look for `alpha + margin <= 0`; the targets report alpha itself.
    let past = |a: f64| a + margin_per_s;
    let stable_now = past(alpha_now) <= 0.0;
    let unshift = |s: Search| match s {
        Search::Found(t) => Search::Found(Target {
            value: t.value,
            alpha_per_s: t.alpha_per_s - margin_per_s,
        }),
        other => other,
    };
    let hot = &model.hot_spots[req.hot_spot];
    let oil_bearing = hot.oil_bearing.map(|b| model.bearings[b].tag.clone());
    let range_c = oil_range(&model, req.hot_spot);
    let speeds = speed_range(&model, req.speed_rpm);

    let oil = match (req.oil_c, range_c) {
        (None, _) => Search::NotApplicable("no oil inlet temperature is measured"),
        (Some(_), None) => Search::NotApplicable(
            "the model's hot spot and bearing do not depend on oil temperature",
        ),
        (Some(_), Some(_)) if stable_now => Search::AlreadyStable,
        (Some(t0), Some([lo, hi])) => unshift(nearest_stable(
            |x| alpha(solver, req.speed_rpm, Some(x)).map(past),
            t0.clamp(lo, hi),
            lo,
            hi,
            (hi - lo) / OIL_STEPS,
            0.01,
            0.1,
        )),
    };
    let speed = if stable_now {
        Search::AlreadyStable
    } else {
        let [lo, hi] = speeds;
        unshift(nearest_stable(
            |x| alpha(solver, x, req.oil_c).map(past),
            req.speed_rpm.clamp(lo, hi),
            lo,
            hi,
            (hi - lo) / SPEED_STEPS,
            0.5,
            1.0,
        ))
    };
    Ok(Advice {
        hot_spot: hot.name.clone(),
        oil_bearing,
        speed_rpm: req.speed_rpm,
        oil_c: req.oil_c,
        alpha_now_per_s: alpha_now,
        oil_range_c: range_c,
        speed_range_rpm: speeds,
        oil,
        speed,
        margin_per_s,
    })
}

/// The point nearest `x0` in `[lo, hi]` where `f <= 0`, given `f(x0) > 0`: an outward
/// walk in steps of `step` on both sides, the first bracket on each side refined to
/// `tol` (keeping the stable end), the nearer of the two, rounded to a multiple of
/// `round` away from `x0` when that keeps `f <= 0`. Points where `f` fails are
/// skipped (never bracketed across).
fn nearest_stable(
    mut f: impl FnMut(f64) -> Result<f64, SolveError>,
    x0: f64,
    lo: f64,
    hi: f64,
    step: f64,
    tol: f64,
    round: f64,
) -> Search {
    let step = step.max(tol);
    // Per direction: the last evaluated point with f > 0 and the bracket once found.
    let mut last: [Option<(f64, f64)>; 2] = [None, None];
    let mut done = [false, false];
    let mut found: [Option<(f64, f64, f64, f64)>; 2] = [None, None];
    match f(x0) {
        Ok(v) if v <= 0.0 => {
            return Search::Found(Target {
                value: x0,
                alpha_per_s: v,
            });
        }
        Ok(v) => last = [Some((x0, v)), Some((x0, v))],
        Err(_) => {}
    }
    let mut k = 1.0;
    while !(done[0] && done[1]) {
        for (d, sign) in [(0usize, 1.0), (1usize, -1.0)] {
            if done[d] {
                continue;
            }
            let x = (x0 + sign * k * step).clamp(lo, hi);
            let at_end = (x - hi).abs() <= 0.0 || (x - lo).abs() <= 0.0;
            match f(x) {
                Ok(v) if v <= 0.0 => {
                    if let Some((xp, vp)) = last[d] {
                        found[d] = Some((xp, vp, x, v));
                    } else {
                        // Stable right after a point that could not be evaluated: no
                        // bracket, take the grid point itself.
                        found[d] = Some((x, v, x, v));
                    }
                    done[d] = true;
                }
                Ok(v) => last[d] = Some((x, v)),
                Err(_) => last[d] = None,
            }
            if at_end {
                done[d] = true;
            }
        }
        // Once one side has found a bracket, the other side need not walk farther.
        let dist = |b: &Option<(f64, f64, f64, f64)>| b.map(|b| (b.2 - x0).abs());
        if let Some(d0) = dist(&found[0])
            .into_iter()
            .chain(dist(&found[1]))
            .reduce(f64::min)
            && k * step > d0
        {
            break;
        }
        k += 1.0;
    }
    let mut best: Option<Target> = None;
    for (xu, fu, xs, fs) in found.into_iter().flatten() {
        let t = refine(&mut f, xu, fu, xs, fs, tol);
        if best.is_none_or(|b| (t.value - x0).abs() < (b.value - x0).abs()) {
            best = Some(t);
        }
    }
    let Some(t) = best else {
        return Search::NoneWithinTables;
    };
    // Round away from the unstable side, inside the range; keep it only if stable.
    let away = if t.value >= x0 {
        (t.value / round - 1e-9).ceil() * round
    } else {
        (t.value / round + 1e-9).floor() * round
    };
    let away = away.clamp(lo, hi);
    if away != t.value
        && let Ok(v) = f(away)
        && v <= 0.0
    {
        return Search::Found(Target {
            value: away,
            alpha_per_s: v,
        });
    }
    Search::Found(t)
}

/// Illinois regula falsi on a bracket `f(xu) > 0 >= f(xs)`, to a bracket width of
/// `tol`; returns the stable end.
fn refine(
    f: &mut impl FnMut(f64) -> Result<f64, SolveError>,
    mut xu: f64,
    mut fu: f64,
    mut xs: f64,
    mut fs: f64,
    tol: f64,
) -> Target {
    let mut side = 0i32;
    for _ in 0..60 {
        if (xs - xu).abs() <= tol {
            break;
        }
        let den = fu - fs;
        let mut x = if den != 0.0 && den.is_finite() {
            xs - fs * (xs - xu) / (fs - fu)
        } else {
            0.5 * (xu + xs)
        };
        // Keep strictly inside the bracket, and not glued to one end.
        let (a, b) = (xu.min(xs), xu.max(xs));
        let margin = 0.1 * tol;
        if !(x > a + margin && x < b - margin) {
            x = 0.5 * (xu + xs);
        }
        match f(x) {
            Ok(v) if v <= 0.0 => {
                xs = x;
                fs = v;
                if side == -1 {
                    fu *= 0.5;
                }
                side = -1;
            }
            Ok(v) => {
                xu = x;
                fu = v;
                if side == 1 {
                    fs *= 0.5;
                }
                side = 1;
            }
            // An unusable point inside the bracket: bisect the half toward the
            // unstable end by moving the stable end no closer.
            Err(_) => {
                xu = x;
                side = 0;
            }
        }
    }
    // fs may have been halved by the Illinois rule; evaluate the stable end again.
    let alpha = f(xs).unwrap_or(fs);
    Target {
        value: xs,
        alpha_per_s: alpha,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_stable_finds_the_nearer_crossing_and_rounds_away() {
        // f > 0 on (2.0, 7.37), stable outside: from 6 the nearer crossing is 7.37.
        let f = |x: f64| Ok((x - 2.0) * (7.37 - x));
        match nearest_stable(f, 6.0, 0.0, 10.0, 0.5, 1e-4, 0.1) {
            Search::Found(t) => {
                assert!((t.value - 7.4).abs() < 1e-9, "{t:?}");
                assert!(t.alpha_per_s <= 0.0);
            }
            s => panic!("{s:?}"),
        }
        // From 3 the nearer is 2.0 (below): rounding down keeps 2.0.
        match nearest_stable(f, 3.0, 0.0, 10.0, 0.5, 1e-6, 0.1) {
            Search::Found(t) => assert!((t.value - 2.0).abs() < 1e-6 && t.alpha_per_s <= 0.0),
            s => panic!("{s:?}"),
        }
        // Unstable everywhere in the range.
        assert_eq!(
            nearest_stable(|_| Ok(1.0), 5.0, 0.0, 10.0, 0.5, 1e-3, 0.1),
            Search::NoneWithinTables
        );
        // A failing evaluation is not bracketed across.
        let g = |x: f64| {
            if (x - 8.0).abs() < 0.3 {
                Err(SolveError::Singular)
            } else if x > 8.0 {
                Ok(-1.0)
            } else {
                Ok(1.0)
            }
        };
        match nearest_stable(g, 5.0, 0.0, 10.0, 0.5, 1e-3, 0.1) {
            Search::Found(t) => assert!(t.value >= 8.3 - 1e-9, "{t:?}"),
            s => panic!("{s:?}"),
        }
    }
}
