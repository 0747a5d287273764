//! The three pictures: polar (Bently orientation), APHT and level timeline.

use num_complex::Complex64;

use super::svg::{Svg, nice_step, tick_label, time_colour};
use super::{FitCurve, MachineReport, ProbeTrend};
use crate::monitor::event::Level;
use crate::sample::StampNs;

/// UTC time of a stamp, `2025-12-13 00:00:00`.
pub fn utc(ns: StampNs) -> String {
    chrono::DateTime::from_timestamp(ns.div_euclid(1_000_000_000), 0)
        .map(|d| d.format("%Y-%m-%d %H:%M:%S").to_string())
        .unwrap_or_else(|| format!("{ns} ns"))
}

/// Phase lag (degrees, [0, 360)) of a lead-convention phasor.
fn lag_deg(x: Complex64) -> f64 {
    let d = (-x.arg()).to_degrees().rem_euclid(360.0);
    if d >= 360.0 { 0.0 } else { d }
}

/// Points of the fitted curve over the part of its window the report shows: the fit
/// may reach back before the oldest history drawn (the live report draws the bins the
/// Monitor keeps, the fit window can be longer), and nothing is drawn outside the time
/// axis.
fn fit_samples(
    f: &FitCurve,
    n: usize,
    shown: Option<(StampNs, StampNs)>,
) -> Vec<(StampNs, Complex64)> {
    let (mut a, mut b) = (f.start_ns, f.t0_ns);
    if let Some((lo, hi)) = shown {
        a = a.max(lo);
        b = b.min(hi);
    }
    if b <= a {
        return Vec::new();
    }
    (0..=n)
        .map(|k| {
            let t = a + ((b - a) as f64 * k as f64 / n as f64) as StampNs;
            (t, f.at(t))
        })
        .collect()
}

const BAND: [(Level, &str); 4] = [
    (Level::Normal, "#3a9a3a"),
    (Level::Watch, "#d8c000"),
    (Level::Warning, "#f08000"),
    (Level::Alarm, "#d00000"),
];

/// A plot's bold title, centred at the top of a picture `w` wide.
fn title(svg: &mut Svg, w: f64, text: &str) {
    svg.text(
        w / 2.0,
        22.0,
        "middle",
        r#"font-size="14" font-weight="bold""#,
        text,
    );
}

fn level_colour(l: Level) -> &'static str {
    BAND.iter().find(|b| b.0 == l).map_or("#888", |b| b.1)
}

/// The polar plot of one probe. Bently orientation: 0 deg at the top, which is where the
/// probe is (the plot is drawn in the probe's own frame); phase lag increases against
/// rotation. Rotation is drawn counter-clockwise, so lag increases clockwise. Rings are
/// labelled in um pp.
pub fn polar(machine: &str, probe: &str, m: &MachineReport, t: &ProbeTrend) -> String {
    let (w, h) = (520.0, 600.0);
    let (cx, cy, r) = (260.0, 325.0, 200.0);
    let mut svg = Svg::new(w, h);
    let fit = t
        .fit
        .map(|f| fit_samples(&f, 200, m.span_ns))
        .unwrap_or_default();
    let mut amax = t
        .points()
        .iter()
        .map(|p| p.x.norm())
        .chain(fit.iter().map(|p| p.1.norm()))
        .fold(0.0f64, f64::max);
    if let Some((alert, _)) = m.alert_danger_um_pp {
        if alert < amax * 1.5 {
            amax = amax.max(alert);
        }
    }
    let step = nice_step(amax.max(1e-3), 4.0);
    let rings = (amax / step).ceil().max(1.0);
    let full = rings * step;
    // Screen position: lag measured clockwise from the top.
    let at = |x: Complex64| {
        let a = x.norm() / full * r;
        let th = lag_deg(x).to_radians();
        (cx + a * th.sin(), cy - a * th.cos())
    };
    title(&mut svg, w, &format!("{machine} {probe}: 1X polar trend"));
    svg.text(
        w / 2.0,
        40.0,
        "middle",
        r##"fill="#555""##,
        "amplitude um pp, phase lag deg; 0 deg at the probe, lag increasing against rotation",
    );
    // Rings; their labels go along the direction where they cover the fewest trend
    // and fit points, on a white halo, so the curve does not cross them.
    let screen: Vec<(f64, f64)> = t
        .points()
        .iter()
        .map(|p| at(p.x))
        .chain(fit.iter().map(|p| at(p.1)))
        .collect();
    let radii: Vec<f64> = (1..=(rings as usize))
        .map(|k| k as f64 * step / full * r)
        .collect();
    let label_th = label_angle(&screen, (cx, cy), &radii).to_radians();
    for (k, rr) in radii.iter().enumerate() {
        svg.circle(cx, cy, *rr, r##"fill="none" stroke="#ccc""##);
        let (ls, lc) = label_th.sin_cos();
        svg.text(
            cx + rr * ls,
            cy - rr * lc + 4.0,
            "middle",
            HALO_GREY,
            &format!("{} um pp", tick_label((k + 1) as f64 * step, step)),
        );
    }
    if let Some((alert, danger)) = m.alert_danger_um_pp {
        for (v, c, name) in [(alert, "#f08000", "alert"), (danger, "#d00000", "danger")] {
            if v <= full {
                svg.circle(
                    cx,
                    cy,
                    v / full * r,
                    &format!(r#"fill="none" stroke="{c}" stroke-dasharray="6 4""#),
                );
                // Inside the ring at the bottom, on a halo.
                svg.text(
                    cx,
                    cy + v / full * r - 6.0,
                    "middle",
                    &format!(
                        r#"fill="{c}" font-size="10" stroke="white" stroke-width="3" paint-order="stroke""#
                    ),
                    &format!("{name} {v} um pp"),
                );
            }
        }
    }
    // Spokes every 30 deg of lag.
    for k in 0..12 {
        let th = (k as f64 * 30.0).to_radians();
        let (sx, sy) = (th.sin(), -th.cos());
        svg.line(cx, cy, cx + r * sx, cy + r * sy, r##"stroke="#e4e4e4""##);
        svg.text(
            cx + (r + 14.0) * sx,
            cy + (r + 14.0) * sy + 4.0,
            "middle",
            r##"fill="#555""##,
            &format!("{}", k * 30),
        );
    }
    // Rotation arrow (counter-clockwise) and lag direction.
    svg.raw(&format!(
        r##"<path d="M {x1:.1} {y1:.1} A {rr:.1} {rr:.1} 0 0 0 {x2:.1} {y2:.1}" fill="none" stroke="#444" stroke-width="1.5" marker-end="url(#arr)"/>"##,
        rr = r + 32.0,
        x1 = cx + (r + 32.0) * (20f64).to_radians().sin(),
        y1 = cy - (r + 32.0) * (20f64).to_radians().cos(),
        x2 = cx - (r + 32.0) * (20f64).to_radians().sin(),
        y2 = cy - (r + 32.0) * (20f64).to_radians().cos(),
    ));
    svg.raw(r##"<defs><marker id="arr" markerWidth="8" markerHeight="8" refX="6" refY="3" orient="auto"><path d="M0,0 L6,3 L0,6 z" fill="#444"/></marker></defs>"##);
    svg.text(cx, cy - r - 40.0, "middle", r##"fill="#444""##, "rotation");
    // Trend, coloured by time.
    let pts = t.points();
    if let (Some(first), Some(last)) = (pts.first(), pts.last()) {
        let span = (last.stamp_ns - first.stamp_ns).max(1) as f64;
        let pieces = 12usize;
        for k in 0..pieces {
            let lo = first.stamp_ns as f64 + span * k as f64 / pieces as f64;
            let hi = first.stamp_ns as f64 + span * (k + 1) as f64 / pieces as f64;
            let seg: Vec<(f64, f64)> = pts
                .iter()
                .filter(|p| (p.stamp_ns as f64) >= lo - span * 0.002 && (p.stamp_ns as f64) <= hi)
                .map(|p| at(p.x))
                .collect();
            svg.polyline(
                &seg,
                &format!(
                    r#"stroke="{}" stroke-width="1.2""#,
                    time_colour((k as f64 + 0.5) / pieces as f64)
                ),
            );
        }
        let (x, y) = at(first.x);
        svg.circle(
            x,
            y,
            4.0,
            r##"fill="white" stroke="#08308c" stroke-width="1.5""##,
        );
        svg.text(x + 6.0, y - 6.0, "start", r##"fill="#08308c""##, "start");
        let (x, y) = at(last.x);
        svg.circle(x, y, 4.5, r##"fill="#08308c""##);
        svg.text(x + 6.0, y - 6.0, "start", r##"fill="#08308c""##, "end");
    }
    // Fitted spiral.
    if let Some(f) = &t.fit {
        let line: Vec<(f64, f64)> = fit.iter().map(|p| at(p.1)).collect();
        svg.polyline(
            &line,
            r##"class="fitted-spiral" stroke="#d00000" stroke-width="1.6" stroke-dasharray="7 3""##,
        );
        if let Some(c) = f.centre() {
            if c.norm() <= full {
                let (x, y) = at(c);
                svg.line(x - 5.0, y, x + 5.0, y, r##"stroke="#d00000""##);
                svg.line(x, y - 5.0, x, y + 5.0, r##"stroke="#d00000""##);
            }
        }
    }
    // Legend.
    let ly = h - 24.0;
    svg.line(
        20.0,
        ly,
        44.0,
        ly,
        r##"stroke="#08308c" stroke-width="1.5""##,
    );
    svg.text(
        50.0,
        ly + 4.0,
        "start",
        "",
        "measured 1X (light: old, dark: new)",
    );
    if t.fit.is_some() {
        svg.line(
            290.0,
            ly,
            314.0,
            ly,
            r##"stroke="#d00000" stroke-width="1.6" stroke-dasharray="7 3""##,
        );
        svg.text(
            320.0,
            ly + 4.0,
            "start",
            "",
            "fitted spiral, + its centre X0",
        );
    }
    svg.finish()
}

/// Ring labels in grey on a white halo (the stroke is painted under the fill).
const HALO_GREY: &str =
    r##"fill="#666" font-size="10" stroke="white" stroke-width="3" paint-order="stroke""##;

/// Direction (degrees clockwise from the top) along which to write the ring labels:
/// of the directions midway between the 30 deg spokes (clear of the spokes' labels),
/// the one whose labels, one on each ring of `radii` about `centre`, cover the fewest
/// of the drawn `points` (screen px); ties go to the one nearest 45 deg.
fn label_angle(points: &[(f64, f64)], centre: (f64, f64), radii: &[f64]) -> f64 {
    let covered = |th: f64| label_cover(points, centre, radii, th);
    let from45 = |c: f64| (c - 45.0).abs().min(360.0 - (c - 45.0).abs());
    (0..12)
        .map(|k| 15.0 + 30.0 * k as f64)
        .min_by(|a, b| {
            covered(*a)
                .cmp(&covered(*b))
                .then(from45(*a).total_cmp(&from45(*b)))
        })
        .unwrap_or(45.0)
}

/// How many of `points` the ring labels cover when written along `th` degrees
/// (clockwise from the top): a box of 60 x 18 px about each label's centre.
fn label_cover(points: &[(f64, f64)], centre: (f64, f64), radii: &[f64], th: f64) -> usize {
    let (cx, cy) = centre;
    let (s, c) = th.to_radians().sin_cos();
    radii
        .iter()
        .map(|rr| {
            let (lx, ly) = (cx + rr * s, cy - rr * c);
            points
                .iter()
                .filter(|(x, y)| (x - lx).abs() < 30.0 && (y - ly).abs() < 9.0)
                .count()
        })
        .sum()
}

/// Measurement noise of a trend, um pp per phasor component, from its second
/// differences (a straight or slowly curving trend cancels; the median keeps steps
/// and spikes out). For white noise of standard deviation sigma per component the
/// second difference has 6 sigma^2 per component, so its modulus is Rayleigh with
/// median `1.1774 sqrt(6) sigma`. 0 for fewer than five points.
fn noise_sigma(points: &[super::TrendPoint]) -> f64 {
    let mut d: Vec<f64> = points
        .windows(3)
        .map(|w| (w[2].x - 2.0 * w[1].x + w[0].x).norm())
        .filter(|v| v.is_finite())
        .collect();
    if d.len() < 3 {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    d[d.len() / 2] / (1.1774 * 6f64.sqrt())
}

/// Time axis shared by the APHT and timeline plots: hours since the first sample.
struct TimeAxis {
    t0: StampNs,
    hours: f64,
    x0: f64,
    width: f64,
}

impl TimeAxis {
    fn new(m: &MachineReport, x0: f64, width: f64) -> Self {
        let (a, b) = m.span_ns.unwrap_or((0, 3_600_000_000_000));
        TimeAxis {
            t0: a,
            hours: ((b - a) as f64 / 3.6e12).max(1e-6),
            x0,
            width,
        }
    }
    fn x(&self, t: StampNs) -> f64 {
        self.x0 + (t - self.t0) as f64 / 3.6e12 / self.hours * self.width
    }
    fn ticks(&self, svg: &mut Svg, y_top: f64, y_bottom: f64, labels: bool) {
        let step = nice_step(self.hours, 8.0);
        let mut k = 0.0;
        while k <= self.hours + 1e-9 {
            let x = self.x0 + k / self.hours * self.width;
            svg.line(x, y_top, x, y_bottom, r##"stroke="#eee""##);
            if labels {
                svg.text(
                    x,
                    y_bottom + 14.0,
                    "middle",
                    r##"fill="#555""##,
                    &tick_label(k, step),
                );
            }
            k += step;
        }
        if labels {
            svg.text(
                self.x0 + self.width / 2.0,
                y_bottom + 30.0,
                "middle",
                r##"fill="#333""##,
                &format!("hours since {} UTC", utc(self.t0)),
            );
        }
    }
}

/// Amplitude and phase lag against time (APHT), measured and fitted.
pub fn apht(machine: &str, probe: &str, m: &MachineReport, t: &ProbeTrend) -> String {
    let (w, h) = (760.0, 560.0);
    let (x0, pw) = (70.0, 660.0);
    let (a_top, a_h) = (50.0, 200.0);
    let (p_top, p_h) = (290.0, 200.0);
    let mut svg = Svg::new(w, h);
    let ax = TimeAxis::new(m, x0, pw);
    title(
        &mut svg,
        w,
        &format!("{machine} {probe}: amplitude and phase against time (APHT)"),
    );
    let fit = t
        .fit
        .map(|f| fit_samples(&f, 300, m.span_ns))
        .unwrap_or_default();
    let amax = t
        .points()
        .iter()
        .map(|p| p.x.norm())
        .chain(fit.iter().map(|p| p.1.norm()))
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let astep = nice_step(amax, 4.0);
    let atop = (amax / astep).ceil() * astep;
    let ya = |a: f64| a_top + a_h - a / atop * a_h;
    let yp = |p: f64| p_top + p / 360.0 * p_h; // lag grows downward, as on APHT charts
    // Frames and grids.
    for (top, hh) in [(a_top, a_h), (p_top, p_h)] {
        svg.rect(x0, top, pw, hh, r##"fill="none" stroke="#999""##);
        ax.ticks(&mut svg, top, top + hh, top == p_top);
    }
    // A horizontal grid line at height y, labelled left of the plot.
    let grid = |svg: &mut Svg, y: f64, label: &str| {
        svg.line(x0, y, x0 + pw, y, r##"stroke="#eee""##);
        svg.text(x0 - 6.0, y + 4.0, "end", r##"fill="#555""##, label);
    };
    let mut k = 0.0;
    while k <= atop + 1e-9 {
        grid(&mut svg, ya(k), &tick_label(k, astep));
        k += astep;
    }
    for d in [0.0, 90.0, 180.0, 270.0, 360.0] {
        grid(&mut svg, yp(d), &format!("{d}"));
    }
    svg.raw(&format!(
        r##"<text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle" fill="#333">1X amplitude, um pp</text>"##,
        a_top + a_h / 2.0
    ));
    svg.raw(&format!(
        r##"<text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle" fill="#333">phase lag, deg</text>"##,
        p_top + p_h / 2.0
    ));
    if let Some((alert, danger)) = m.alert_danger_um_pp {
        for (v, c, name) in [(alert, "#f08000", "alert"), (danger, "#d00000", "danger")] {
            if v <= atop {
                svg.line(
                    x0,
                    ya(v),
                    x0 + pw,
                    ya(v),
                    &format!(r#"stroke="{c}" stroke-dasharray="6 4""#),
                );
                // At the left end: a growing spiral crosses the line at the right.
                svg.text(
                    x0 + 4.0,
                    ya(v) - 3.0,
                    "start",
                    &format!(r#"fill="{c}""#),
                    &format!("{name} {v} um pp"),
                );
            }
        }
    }
    let pts = t.points();
    // Data are drawn inside their frames only: clipped, besides being restricted to
    // the time axis. The clip ids carry the probe, as the live page inlines every SVG.
    let mut clip = |top: f64, hh: f64, which: &str| {
        let id = format!("clip-{which}-{}", clip_id(machine, probe));
        svg.raw(&format!(
            r#"<defs><clipPath id="{id}"><rect x="{x0}" y="{top}" width="{pw}" height="{hh}"/></clipPath></defs>"#
        ));
        id
    };
    let clip_a = clip(a_top, a_h, "a");
    let clip_p = clip(p_top, p_h, "p");
    let amp: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| (ax.x(p.stamp_ns), ya(p.x.norm())))
        .collect();
    svg.raw(&format!(
        r#"<g class="amplitude" clip-path="url(#{clip_a})">"#
    ));
    svg.polyline(&amp, r##"stroke="#08308c" stroke-width="1""##);
    if !fit.is_empty() {
        let fa: Vec<(f64, f64)> = fit
            .iter()
            .map(|(ts, x)| (ax.x(*ts), ya(x.norm())))
            .collect();
        // Dashed, so the measurement under it stays visible.
        svg.polyline(
            &fa,
            r##"stroke="#d00000" stroke-width="1.6" stroke-dasharray="7 3""##,
        );
    }
    svg.raw("</g>");
    // Phase: not drawn where the amplitude is within the noise of zero (there the
    // phase is meaningless and would streak across the panel); the line breaks there
    // and where it wraps.
    let floor = 3.0 * noise_sigma(pts);
    let mut masked = false;
    let mut phase_runs = |series: &[(StampNs, Complex64)]| {
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        let mut prev: Option<f64> = None;
        for (ts, x) in series {
            if !(x.norm() >= floor) || x.norm() == 0.0 {
                masked = true;
                prev = None;
                runs.push(Vec::new());
                continue;
            }
            let l = lag_deg(*x);
            if prev.is_some_and(|p| (l - p).abs() > 180.0) {
                runs.push(Vec::new());
            }
            runs.last_mut().expect("non-empty").push((ax.x(*ts), yp(l)));
            prev = Some(l);
        }
        runs.retain(|r| !r.is_empty());
        runs
    };
    let measured: Vec<(StampNs, Complex64)> = pts.iter().map(|p| (p.stamp_ns, p.x)).collect();
    let measured_runs = phase_runs(&measured);
    let fit_runs = phase_runs(&fit);
    svg.raw(&format!(r#"<g class="phase" clip-path="url(#{clip_p})">"#));
    for run in measured_runs {
        svg.polyline(&run, r##"stroke="#08308c" stroke-width="1""##);
        if run.len() == 1 {
            svg.circle(run[0].0, run[0].1, 1.2, r##"fill="#08308c""##);
        }
    }
    for run in fit_runs {
        svg.polyline(
            &run,
            r##"stroke="#d00000" stroke-width="1.6" stroke-dasharray="7 3""##,
        );
    }
    svg.raw("</g>");
    if masked {
        svg.text(
            x0 + pw,
            p_top + p_h + 50.0,
            "end",
            r##"fill="#555" font-size="10""##,
            &format!("phase not drawn below {floor:.2} um pp (3 x the noise)"),
        );
    }
    // Speed, small, under the title: one figure when it held (to the rpm).
    let (lo, hi) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.speed_rpm), b.max(p.speed_rpm))
        });
    if lo.is_finite() && hi.is_finite() {
        let speed = if lo.round() == hi.round() {
            format!("speed {lo:.0} rpm")
        } else {
            format!("speed {lo:.0} to {hi:.0} rpm")
        };
        svg.text(
            w / 2.0,
            40.0,
            "middle",
            r##"fill="#555""##,
            &format!("{speed}; blue measured, red fitted spiral"),
        );
    }
    svg.finish()
}

/// An XML-id-safe form of machine and probe, for ids that must be unique on a page.
fn clip_id(machine: &str, probe: &str) -> String {
    format!("{machine}-{probe}")
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// The level steps to draw over the report's span: the level in force at the span's
/// start (the last change at or before it, else normal), then the changes inside the
/// span. A live history can start in the middle of a level whose change lies before
/// the oldest bin; that level is drawn from the start of the axis, not before it.
fn level_steps(m: &MachineReport) -> Vec<(StampNs, Level)> {
    let Some((start, end)) = m.span_ns else {
        return vec![(0, m.levels.last().map_or(Level::Normal, |l| l.1))];
    };
    let at_start = m
        .levels
        .iter()
        .take_while(|l| l.0 <= start)
        .last()
        .map_or(Level::Normal, |l| l.1);
    let mut steps = vec![(start, at_start)];
    steps.extend(
        m.levels
            .iter()
            .copied()
            .filter(|l| l.0 > start && l.0 <= end),
    );
    steps
}

/// The machine's level over time, as a step line across the four level bands.
pub fn timeline(machine: &str, m: &MachineReport) -> String {
    let (w, h) = (760.0, 205.0);
    let (x0, pw, top, bh) = (90.0, 640.0, 40.0, 30.0);
    let mut svg = Svg::new(w, h);
    let ax = TimeAxis::new(m, x0, pw);
    title(&mut svg, w, &format!("{machine}: level timeline"));
    let yb = |l: Level| top + (3 - l as usize) as f64 * bh;
    for (l, c) in BAND {
        svg.rect(
            x0,
            yb(l),
            pw,
            bh,
            &format!(r#"fill="{c}" fill-opacity="0.12""#),
        );
        svg.text(
            x0 - 6.0,
            yb(l) + bh / 2.0 + 4.0,
            "end",
            &format!(r#"fill="{c}""#),
            l.as_str(),
        );
    }
    ax.ticks(&mut svg, top, top + 4.0 * bh, true);
    let steps = level_steps(m);
    let end = m.span_ns.map_or(0, |s| s.1);
    for (i, (t, l)) in steps.iter().enumerate() {
        let t_next = steps.get(i + 1).map_or(end, |n| n.0).max(*t);
        let (xa, xb) = (ax.x(*t), ax.x(t_next));
        let y = yb(*l) + bh / 2.0;
        svg.line(
            xa,
            y,
            xb.max(xa + 1.0),
            y,
            &format!(r#"stroke="{}" stroke-width="4""#, level_colour(*l)),
        );
        if let Some((_, nl)) = steps.get(i + 1) {
            svg.line(
                xb,
                y,
                xb,
                yb(*nl) + bh / 2.0,
                r##"stroke="#666" stroke-width="1""##,
            );
        }
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timeline_starting_inside_a_level_stays_within_its_axes() {
        let h = 3_600_000_000_000i64;
        let m = MachineReport {
            // Warning since before the history, alarm inside it, a change after it.
            levels: vec![
                (0, Level::Watch),
                (h, Level::Warning),
                (5 * h, Level::Alarm),
                (9 * h, Level::Normal),
            ],
            span_ns: Some((3 * h, 8 * h)),
            ..MachineReport::default()
        };
        assert_eq!(
            level_steps(&m),
            vec![(3 * h, Level::Warning), (5 * h, Level::Alarm)]
        );
        let svg = timeline("tg1", &m);
        // Every x coordinate of a drawn line lies on the axis [90, 730].
        for part in svg.split("<line ").skip(1) {
            for key in ["x1=\"", "x2=\""] {
                let v: f64 = part
                    .split(key)
                    .nth(1)
                    .unwrap()
                    .split('"')
                    .next()
                    .unwrap()
                    .parse()
                    .unwrap();
                assert!((90.0 - 1e-9..=731.0).contains(&v), "x = {v} in {part}");
            }
        }
        // No history yet: the current level alone.
        let m0 = MachineReport {
            levels: vec![(h, Level::Watch)],
            ..MachineReport::default()
        };
        assert_eq!(level_steps(&m0), vec![(0, Level::Watch)]);
    }

    #[test]
    fn ring_labels_avoid_the_curve_and_noise_is_measured_on_a_moving_trend() {
        // A curve along the 45 deg direction (and 15 deg): the labels go elsewhere,
        // to the nearest free direction between the spokes.
        let (cx, cy) = (260.0, 325.0);
        let radii = [50.0, 100.0, 150.0, 200.0];
        let along = |deg: f64| {
            let (s, c) = deg.to_radians().sin_cos();
            (0..200).map(move |k| {
                let rr = k as f64;
                (cx + rr * s, cy - rr * c)
            })
        };
        let pts: Vec<(f64, f64)> = along(45.0).chain(along(15.0)).collect();
        assert_eq!(label_angle(&[], (cx, cy), &radii), 45.0);
        let th = label_angle(&pts, (cx, cy), &radii);
        assert!(th != 15.0 && th != 45.0, "{th}");
        assert!(label_cover(&pts, (cx, cy), &radii, 45.0) > 0);
        assert_eq!(label_cover(&pts, (cx, cy), &radii, th), 0, "{th}");
        // A spiralling trend with noise of 0.5 um pp per component (a deterministic
        // pseudo-random stream): the estimate is within 15 %.
        let mut seed = 12345u64;
        let mut uniform = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let mut gauss = || {
            let (u, v) = (uniform(), uniform());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let pts: Vec<super::super::TrendPoint> = (0..4000)
            .map(|i| {
                let t = i as f64 * 4.0;
                let clean =
                    Complex64::from_polar(40.0 + 0.01 * t, 2.0 * std::f64::consts::PI * t / 5400.0);
                super::super::TrendPoint {
                    stamp_ns: (t * 1e9) as i64,
                    x: clean + Complex64::new(0.5 * gauss(), 0.5 * gauss()),
                    speed_rpm: 3000.0,
                }
            })
            .collect();
        let sigma = noise_sigma(&pts);
        assert!((sigma / 0.5 - 1.0).abs() < 0.15, "sigma {sigma}");
        assert_eq!(noise_sigma(&pts[..3]), 0.0);
    }

    #[test]
    fn lag_is_measured_clockwise_from_the_top() {
        // 90 deg of lag: to the right of the centre on the screen (clockwise).
        let x = crate::sample::Phasor::from_lag(10.0, 90.0).0;
        assert!((lag_deg(x) - 90.0).abs() < 1e-9);
        assert_eq!(utc(1_765_584_000_000_000_000), "2025-12-13 00:00:00");
    }
}
