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

/// Points of the fitted curve over its window.
fn fit_samples(f: &FitCurve, n: usize) -> Vec<(StampNs, Complex64)> {
    let (a, b) = (f.start_ns, f.t0_ns);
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
    let fit = t.fit.map(|f| fit_samples(&f, 200)).unwrap_or_default();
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
    svg.text(
        w / 2.0,
        22.0,
        "middle",
        r#"font-size="14" font-weight="bold""#,
        &format!("{machine} {probe}: 1X polar trend"),
    );
    svg.text(
        w / 2.0,
        40.0,
        "middle",
        r##"fill="#555""##,
        "amplitude um pp, phase lag deg; 0 deg at the probe, lag increasing against rotation",
    );
    // Rings and their labels.
    for k in 1..=(rings as usize) {
        let rr = k as f64 * step / full * r;
        svg.circle(cx, cy, rr, r##"fill="none" stroke="#ccc""##);
        // Along the 15 deg direction: clear of the 0 deg spoke label at the top.
        let (ls, lc) = 15f64.to_radians().sin_cos();
        svg.text(
            cx + rr * ls + 2.0,
            cy - rr * lc - 2.0,
            "start",
            r##"fill="#777" font-size="10""##,
            &format!("{} um pp", tick_label(k as f64 * step, step)),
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
                svg.text(
                    cx - 3.0,
                    cy + v / full * r - 3.0,
                    "end",
                    &format!(r#"fill="{c}" font-size="10""#),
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
    svg.text(
        w / 2.0,
        22.0,
        "middle",
        r#"font-size="14" font-weight="bold""#,
        &format!("{machine} {probe}: amplitude and phase against time (APHT)"),
    );
    let fit = t.fit.map(|f| fit_samples(&f, 300)).unwrap_or_default();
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
    let mut k = 0.0;
    while k <= atop + 1e-9 {
        svg.line(x0, ya(k), x0 + pw, ya(k), r##"stroke="#eee""##);
        svg.text(
            x0 - 6.0,
            ya(k) + 4.0,
            "end",
            r##"fill="#555""##,
            &tick_label(k, astep),
        );
        k += astep;
    }
    for d in [0.0, 90.0, 180.0, 270.0, 360.0] {
        svg.line(x0, yp(d), x0 + pw, yp(d), r##"stroke="#eee""##);
        svg.text(
            x0 - 6.0,
            yp(d) + 4.0,
            "end",
            r##"fill="#555""##,
            &format!("{d}"),
        );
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
    let amp: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| (ax.x(p.stamp_ns), ya(p.x.norm())))
        .collect();
    svg.polyline(&amp, r##"stroke="#08308c" stroke-width="1""##);
    // Phase: break the line where it wraps.
    let phase_runs = |series: &[(StampNs, Complex64)]| {
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        let mut prev: Option<f64> = None;
        for (ts, x) in series {
            let l = lag_deg(*x);
            if prev.is_some_and(|p| (l - p).abs() > 180.0) {
                runs.push(Vec::new());
            }
            runs.last_mut().expect("non-empty").push((ax.x(*ts), yp(l)));
            prev = Some(l);
        }
        runs
    };
    let measured: Vec<(StampNs, Complex64)> = pts.iter().map(|p| (p.stamp_ns, p.x)).collect();
    for run in phase_runs(&measured) {
        svg.polyline(&run, r##"stroke="#08308c" stroke-width="1""##);
        if run.len() == 1 {
            svg.circle(run[0].0, run[0].1, 1.2, r##"fill="#08308c""##);
        }
    }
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
        for run in phase_runs(&fit) {
            svg.polyline(
                &run,
                r##"stroke="#d00000" stroke-width="1.6" stroke-dasharray="7 3""##,
            );
        }
    }
    // Speed, small, under the title.
    if let (Some(a), Some(b)) = (pts.first(), pts.last()) {
        svg.text(
            w / 2.0,
            40.0,
            "middle",
            r##"fill="#555""##,
            &format!(
                "speed {:.0} to {:.0} rpm; blue measured, red fitted spiral",
                a.speed_rpm, b.speed_rpm
            ),
        );
    }
    svg.finish()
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
    svg.text(
        w / 2.0,
        22.0,
        "middle",
        r#"font-size="14" font-weight="bold""#,
        &format!("{machine}: level timeline"),
    );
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
    fn lag_is_measured_clockwise_from_the_top() {
        // 90 deg of lag: to the right of the centre on the screen (clockwise).
        let x = crate::sample::Phasor::from_lag(10.0, 90.0).0;
        assert!((lag_deg(x) - 90.0).abs() < 1e-9);
        assert_eq!(utc(1_765_584_000_000_000_000), "2025-12-13 00:00:00");
    }
}
