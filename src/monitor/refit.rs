//! One refit of a machine's spiral: the probes' histories over the fit window as
//! observations with the measured inputs as covariates, the step test (a change point
//! cuts the data before it out of the fit), the joint fit ([`super::fit`]) and its
//! assessment: the measured spiral, rotation, material growth, the trend
//! ([`super::trend`]) and, for an increasing spiral only, the time to danger.

use num_complex::Complex64;

use super::changepoint::{self, StepTest};
use super::detect::Covariates;
use super::event::{Direction, Event, Level, Measured};
use super::finding::{Finding, ProbeFit};
use super::fit::{self, FitOptions, MAX_COV, Obs, SpiralFit};
use super::history::Bin;
use super::machine::MachineState;
use super::schedule;
use super::time::{secs, to_ns};
use super::trend::{self, Trend, TrendFacts};
use super::vector_change;
use crate::sample::StampNs;

/// The window's observations of every probe with enough bins (suspect probes left
/// out), with the covariates filled in; with the probe ids, the oldest bin time (s
/// from the segment start) and the active covariates.
struct Window {
    series: Vec<Vec<Obs>>,
    ids: Vec<String>,
    covariates: Vec<&'static str>,
}

impl Window {
    fn t_min(&self) -> f64 {
        self.series
            .iter()
            .filter_map(|s| s.first().map(|o| o.t))
            .fold(f64::MAX, f64::min)
    }
}

/// The buffers a refit reuses from one evaluation to the next: the histories' bins,
/// observation vectors (their capacity kept) and the fit's workspace, so that a
/// refit allocates little more than the finding it makes.
#[derive(Default)]
pub(super) struct Scratch {
    bins: Vec<Bin>,
    spare: Vec<Vec<Obs>>,
    fit: fit::Workspace,
}

impl Scratch {
    /// An empty observation vector, from the spare ones when there is one.
    fn take(&mut self) -> Vec<Obs> {
        let mut v = self.spare.pop().unwrap_or_default();
        v.clear();
        v
    }

    /// Observation vectors back to the spare ones.
    fn give(&mut self, vs: Vec<Vec<Obs>>) {
        self.spare.extend(vs);
    }
}

fn observations(m: &mut MachineState, scratch: &mut Scratch, t_now: f64) -> Window {
    let window = m.config.fit.window_s;
    m.detect.inputs.forget_before(t_now - window);
    m.detect.inputs.bins(&mut scratch.bins);
    let cov = Covariates::of(&scratch.bins, &m.config.trend);
    let mut series: Vec<Vec<Obs>> = Vec::with_capacity(m.probes.len());
    let mut ids: Vec<String> = Vec::new();
    for p in m.probes.iter_mut() {
        p.history.forget_before(t_now - window);
        if p.suspect.is_some() {
            continue; // sensor validation: a suspect probe stays out of the fit
        }
        p.history.bins(&mut scratch.bins);
        if scratch.bins.len() >= 8 {
            let mut obs = scratch.take();
            obs.extend(scratch.bins.iter().map(|b| Obs {
                t: b.t,
                h: (3.0 * b.tvar as f64).sqrt(),
                y: b.y(),
                n: b.n as f64,
                u: [0.0; MAX_COV],
            }));
            cov.fill(&mut obs);
            series.push(obs);
            ids.push(p.id.clone());
        }
    }
    Window {
        series,
        ids,
        covariates: cov.names,
    }
}

/// The bearing partner of probe `id` among the window's probes (same bearing tag in
/// the machine config), if any.
fn partner(m: &MachineState, w: &Window, id: &str) -> Option<usize> {
    let bearing = m
        .config
        .probes
        .iter()
        .find(|p| p.id == id)?
        .bearing
        .as_deref()?;
    w.ids.iter().position(|other| {
        other != id
            && m.config
                .probes
                .iter()
                .any(|p| &p.id == other && p.bearing.as_deref() == Some(bearing))
    })
}

/// The step test on every probe of the window; a change point (the largest
/// statistic passing `[change]`, not a jump of one probe that its bearing partner
/// does not show: that is the sensor validation's business) is noted and told, and
/// the data before it leaves the histories and the window.
fn change_points(
    m: &mut MachineState,
    w: &mut Window,
    scratch: &mut Scratch,
    seg_start: StampNs,
    t_now: f64,
    now: StampNs,
    events: &mut Vec<Event>,
) {
    let c = m.config.change.clone();
    // A fit gets its chance after a change point: no other one within `fit.min_fit_s`.
    let min_gap = to_ns(m.config.fit.min_fit_s);
    if m.detect
        .last_change_ns
        .is_some_and(|t| now.saturating_sub(t) < min_gap)
    {
        return;
    }
    // The test runs on what the latest spiral fit leaves unexplained: a smooth spiral
    // leaves noise, a step leaves a jump. Without a fit of this segment, on the data.
    let last_fit = m
        .fit
        .finding
        .as_ref()
        .filter(|f| f.segment_start_ns == seg_start);
    // Each probe's residuals over the step test's window, once (the basis along the
    // series by recurrence: the fit's s is shared by the probes).
    let residuals: Vec<Vec<Obs>> = w
        .series
        .iter()
        .zip(&w.ids)
        .map(|(obs, id)| {
            let first = obs.partition_point(|o| o.t < t_now - c.window_s);
            let obs = &obs[first..];
            let mut r = scratch.take();
            let Some(pf) = last_fit.and_then(|f| f.fits.iter().find(|p| p.probe == *id)) else {
                r.extend_from_slice(obs);
                return r;
            };
            let s = Complex64::new(pf.s_per_s[0], pf.s_per_s[1]);
            let x = Complex64::new(pf.x_now_um_pp[0], pf.x_now_um_pp[1]);
            let v = Complex64::new(pf.velocity_um_pp_per_s[0], pf.velocity_um_pp_per_s[1]);
            let t_ref = secs(pf.t0_ns.saturating_sub(seg_start));
            let mut walk = fit::BasisWalk::new(s);
            r.extend(obs.iter().rev().map(|o| Obs {
                y: o.y - (x + v * walk.next_value(o.t - t_ref, o.h)),
                ..*o
            }));
            r.reverse();
            r
        })
        .collect();
    step_from(m, w, &residuals, seg_start, t_now, now, events);
    scratch.give(residuals);
}

/// The step test of [`change_points`] on the probes' `residuals` over its window.
fn step_from(
    m: &mut MachineState,
    w: &mut Window,
    residuals: &[Vec<Obs>],
    seg_start: StampNs,
    t_now: f64,
    now: StampNs,
    events: &mut Vec<Event>,
) {
    let c = &m.config.change;
    let noise = &m.detect.noise;
    let passing = |s: &StepTest| {
        s.statistic >= c.threshold && s.jump.norm() >= c.min_step_um_pp && s.misfit <= c.max_misfit
    };
    let mut best: Option<(usize, StepTest)> = None;
    for (i, (res, id)) in residuals.iter().zip(&w.ids).enumerate() {
        let fitted = noise.iter().find(|(p, _)| p == id).map(|n| n.1);
        if let Some(s) = changepoint::best_step(res, t_now, c, fitted)
            && passing(&s)
            && best.is_none_or(|b| s.statistic > b.1.statistic)
        {
            best = Some((i, s));
        }
    }
    let Some((i, step)) = best else {
        return;
    };
    let jumps: Vec<(String, Complex64)> = residuals
        .iter()
        .zip(&w.ids)
        .filter_map(|(res, id)| {
            changepoint::jump_at(res, t_now, c.window_s, step.at_t).map(|d| (id.clone(), d))
        })
        .collect();
    if let Some(pi) = partner(m, w, &w.ids[i]) {
        let mine = step.jump.norm();
        let theirs = jumps
            .iter()
            .find(|(id, _)| id == &w.ids[pi])
            .map_or(0.0, |(_, d)| d.norm());
        if theirs < 0.25 * mine {
            return;
        }
    }
    let at_t = step.at_t;
    let at_ns = seg_start.saturating_add(to_ns(at_t));
    vector_change::step(m, now, at_ns, jumps, events);
    for p in m.probes.iter_mut() {
        p.history.forget_before(at_t);
    }
    m.detect.inputs.forget_before(at_t);
    for obs in w.series.iter_mut() {
        obs.retain(|o| o.t >= at_t);
    }
    let keep: Vec<bool> = w.series.iter().map(|s| s.len() >= 8).collect();
    let mut k = keep.iter();
    w.series.retain(|_| *k.next().unwrap_or(&false));
    let mut k = keep.iter();
    w.ids.retain(|_| *k.next().unwrap_or(&false));
}

/// Refits the current segment once it has `fit.min_fit_s` of data (after the step
/// test); the finding of this evaluation replaces the previous one (None when there is
/// no fit) and the machine's trend is classified. Returns whether a fit was
/// attempted.
pub(super) fn refit(
    m: &mut MachineState,
    scratch: &mut Scratch,
    now: StampNs,
    events: &mut Vec<Event>,
) -> bool {
    let mut fitted = false;
    let mut finding = None;
    let seg_start = m.operating.segment.as_ref().map(|s| s.start_ns);
    // Machine state (run_state.rs): no spiral fit in a run-up, coast-down or slow roll.
    if let Some(seg_start) = seg_start.filter(|_| m.run.state.allows_spiral_fit()) {
        if schedule::idle(m, seg_start, now) {
            // A quiet machine whose newest data the last fit still describes.
            m.detect.trend = m
                .fit
                .finding
                .as_ref()
                .map_or(Trend::InsufficientData, |f| f.trend);
            return false;
        }
        let t_now = secs(now.saturating_sub(seg_start));
        let mut w = observations(m, scratch, t_now);
        change_points(m, &mut w, scratch, seg_start, t_now, now, events);
        let t_min = w.t_min();
        let span_ok = t_min < f64::MAX && t_now - t_min >= m.config.fit.min_fit_s;
        if span_ok && !w.series.is_empty() {
            fitted = true;
            // Explore other starting points on every 8th refit of a segment (and
            // whenever there is no previous fit); otherwise refine the last s.
            m.fit.segment_fits += 1;
            let opt = FitOptions {
                max_rate: std::f64::consts::PI / (2.0 * m.config.fit.resolution_s),
                explore: m.fit.segment_fits % 8 == 1,
                covariates: w.covariates.len(),
                ..FitOptions::default()
            };
            let warm = m.fit.warm_s.map(|w| Complex64::new(w[0], w[1]));
            let mut f = fit::fit_in(&mut scratch.fit, &w.series, warm, &opt);
            if f.is_none() && w.series.len() > 1 {
                // Fallback: the probe with the largest spread on its own.
                let best = (0..w.series.len())
                    .max_by(|&a, &b| spread(&w.series[a]).total_cmp(&spread(&w.series[b])))
                    .unwrap_or(0);
                f = fit::fit_in(
                    &mut scratch.fit,
                    std::slice::from_ref(&w.series[best]),
                    warm,
                    &opt,
                );
                if f.is_some() {
                    w.ids = vec![w.ids[best].clone()];
                }
            }
            if let Some(f) = f {
                m.fit.warm_s = Some([f.s.re, f.s.im]);
                m.detect.noise = w
                    .ids
                    .iter()
                    .zip(&f.probe_sigma)
                    .map(|(id, s)| (id.clone(), *s))
                    .collect();
                finding = Some(assess(m, seg_start, now, &f, &w.ids, &w.covariates));
            }
        }
        scratch.give(w.series);
    }
    m.detect.trend = match &finding {
        Some(f) => f.trend,
        None => no_fit_trend(m, now),
    };
    m.fit.finding = finding.clone();
    if let Some(f) = finding {
        m.fit.last_finding = Some(f);
    }
    fitted
}

/// The trend when there is no fit: a transient while stopped, a step shortly after a
/// change point, else not enough data.
fn no_fit_trend(m: &MachineState, now: StampNs) -> Trend {
    let facts = TrendFacts {
        steady: m.operating.segment.is_some() && m.run.state.allows_spiral_fit(),
        since_change_s: since_change(m, now),
        ..TrendFacts::default()
    };
    trend::classify(
        &facts,
        &m.config.trend,
        false,
        m.config.levels.deadband_sigma,
    )
}

/// Seconds since the last change point of the segment.
fn since_change(m: &MachineState, now: StampNs) -> Option<f64> {
    m.detect
        .last_change_ns
        .map(|t| secs(now.saturating_sub(t)).max(0.0))
}

/// Weighted spread of a series about its mean, um pp^2.
fn spread(obs: &[Obs]) -> f64 {
    let n: f64 = obs.iter().map(|o| o.n).sum();
    let mean: Complex64 = obs.iter().map(|o| o.y * o.n).sum::<Complex64>() / n;
    obs.iter()
        .map(|o| o.n * (o.y - mean).norm_sqr())
        .sum::<f64>()
        / n
}

/// The materiality margin of probe `i` of a fit (`[trend]`): the largest of the noise
/// allowance, the share of |X0| and the floor, um pp; with the spiral's current radius
/// |B| (None for a pure drift).
fn margin_and_radius(m: &MachineState, f: &SpiralFit, i: usize) -> Option<(f64, f64)> {
    let t = &m.config.trend;
    let (x0, b) = f.centre_and_radius(i)?;
    let sigma = f.probe_sigma.get(i).copied().unwrap_or(0.0);
    let margin = (t.growth_noise_sigmas * sigma)
        .max(t.growth_rel_x0 * x0.norm())
        .max(t.growth_min_um_pp)
        .max(1e-9);
    Some((margin, b.norm()))
}

/// The largest ratio over the probes of the spiral radius's growth within the window
/// to its materiality margin: 0 for a decaying or neutral spiral.
fn growth_margin_ratio(m: &MachineState, f: &SpiralFit) -> f64 {
    // One standard deviation below the fitted rate: the point estimate of a short or
    // sparse window scatters by its own sigma, and the radius's growth is judged on
    // what the data support at any density, not on where the estimate happened to fall.
    let alpha = f.s.re - f.sigma_s;
    if !(alpha > 0.0) {
        return 0.0;
    }
    let shrink = (-alpha * f.span).exp();
    (0..f.probes.len())
        .filter_map(|i| {
            let (margin, radius) = margin_and_radius(m, f, i)?;
            Some(radius * (1.0 - shrink) / margin)
        })
        .fold(0.0, f64::max)
}

/// The arc the fitted spiral swept while its radius was material (at least the
/// margin) within the window, largest over the probes, radians. The fit's own arc
/// `|rate| x span` would count the turning of a component too small to see: the
/// onset of a straight drift fits as a tiny spiral that turns for an hour before it
/// is a few micrometres wide.
fn material_arc(m: &MachineState, f: &SpiralFit) -> f64 {
    // Conservative by one standard deviation of the rate (shared by alpha and beta):
    // the slowest turning and, for a growing spiral, the shortest material time the
    // data support, so that a sparse window's scatter does not claim rotation sooner.
    let sig = f.sigma_s.max(0.0);
    let rate = (f.s.im.abs() - sig).max(0.0);
    let alpha = if f.s.re > 0.0 { f.s.re + sig } else { f.s.re };
    let span = f.span;
    (0..f.probes.len())
        .filter_map(|i| {
            let (margin, radius) = margin_and_radius(m, f, i)?;
            // |B(tau)| = radius exp(alpha tau), tau in [-span, 0]: how long it is above
            // the margin.
            let l = (radius / margin).ln();
            let material = if alpha > 0.0 {
                l / alpha
            } else if alpha < 0.0 {
                span + l / -alpha
            } else if l >= 0.0 {
                span
            } else {
                0.0
            };
            Some(rate * material.clamp(0.0, span))
        })
        .fold(0.0, f64::max)
}

/// Turn a fit into a finding: measured spiral, intervals, rotation, trend, and the
/// time to danger of an increasing spiral.
fn assess(
    m: &MachineState,
    seg_start: StampNs,
    now: StampNs,
    f: &SpiralFit,
    ids: &[String],
    covariates: &[&'static str],
) -> Finding {
    let cfg = &m.config;
    let alpha = f.s.re;
    let beta = f.s.im;
    let half = 1.96 * f.sigma_s;
    let arc = material_arc(m, f);
    // Period and direction are told as soon as the rate's interval excludes zero at
    // the configured confidence and the spiral has swept `fit.min_arc_deg` while its
    // radius was material.
    let rotation =
        arc >= cfg.fit.min_arc_deg.to_radians() && beta.abs() > cfg.fit.rotation_z * f.sigma_s;
    let growth_z = if f.sigma_s > 0.0 {
        alpha / f.sigma_s
    } else {
        0.0
    };
    let facts = TrendFacts {
        steady: true,
        fitted: true,
        significant: f.significance() > f.significance_threshold(),
        inputs_explain: f.covariate_significance() > f.covariate_threshold(),
        arc_deg: arc.to_degrees(),
        rotation_z: if f.sigma_s > 0.0 {
            beta.abs() / f.sigma_s
        } else {
            0.0
        },
        growth_z,
        growth_margin_ratio: growth_margin_ratio(m, f),
        since_change_s: since_change(m, now),
    };
    let relaxed = m.levels.level >= Level::Warning;
    let trend = trend::classify(&facts, &cfg.trend, relaxed, cfg.levels.deadband_sigma);
    let t0_ns = seg_start.saturating_add(to_ns(f.t_ref));
    let start_ns = seg_start.saturating_add(to_ns(f.t_ref - f.span));
    let mut lead_amp = -1.0;
    let mut fits = Vec::new();
    let mut ttd: Option<f64> = None;
    let limit = 10.0 * cfg.levels.horizon_s;
    for (i, id) in ids.iter().enumerate() {
        let sol = f.probes[i];
        let amp = sol.x_now.norm();
        if amp > lead_amp {
            lead_amp = amp;
        }
        let cr = f.centre_and_radius(i);
        fits.push(ProbeFit {
            probe: id.clone(),
            x0_um_pp: cr.map(|(x0, _)| [x0.re, x0.im]),
            b_um_pp: cr.map(|(_, b)| [b.re, b.im]),
            x_now_um_pp: [sol.x_now.re, sol.x_now.im],
            velocity_um_pp_per_s: [sol.v.re, sol.v.im],
            s_per_s: [alpha, beta],
            t0_ns,
            start_ns,
        });
        if trend == Trend::IncreasingSpiral
            && let Some(t) = f.time_to_amplitude(i, cfg.danger(), limit)
        {
            ttd = Some(ttd.map_or(t, |x: f64| x.min(t)));
        }
    }
    let measured = Measured {
        growth_rate_per_s: alpha,
        growth_rate_ci95: [alpha - half, alpha + half],
        spiral_period_s: rotation.then_some(std::f64::consts::TAU / beta.abs()),
        direction: rotation.then_some(Direction::of_rate(beta)),
        amplitude_um_pp: lead_amp.max(0.0),
        fit_window_s: f.span,
        samples: f.samples.round() as usize,
    };
    Finding {
        stamp_ns: now,
        segment_start_ns: seg_start,
        measured,
        s_per_s: [alpha, beta],
        sigma_s_per_s: f.sigma_s,
        growth_z,
        significance: f.significance().min(1e300),
        significance_threshold: f.significance_threshold(),
        rotation,
        time_to_danger_s: ttd,
        probes: ids.to_vec(),
        fits,
        trend,
        covariates: covariates.iter().map(|c| c.to_string()).collect(),
        growth_margin_ratio: facts.growth_margin_ratio,
    }
}
