//! The stability chart as an SVG picture in the style of the paper's Fig. 10/11:
//! threshold against speed, the unstable region shaded, first-order curve dashed,
//! operating points marked. Logarithmic ordinate, because thresholds shoot up near
//! critical speeds.

use std::fmt::Write;

use super::chart::Threshold;
use crate::sample::rad_s_to_rpm;

/// An operating point to mark: speed (rpm), the law's parameter over q, a label.
#[derive(Debug, Clone, PartialEq)]
pub struct Marker {
    /// Speed, rpm.
    pub speed_rpm: f64,
    /// p/q (or p*/q), same unit as the chart.
    pub value: f64,
    /// Label shown next to the marker.
    pub label: String,
}

/// Render the chart. `param_unit` is e.g. `"p/q [s]"`.
pub fn render(title: &str, param_label: &str, points: &[Threshold], markers: &[Marker]) -> String {
    let (w, h) = (860.0, 520.0);
    let (left, right, top, bottom) = (90.0, 30.0, 50.0, 60.0);
    let (pw, ph) = (w - left - right, h - top - bottom);
    let speeds: Vec<f64> = points.iter().map(|p| rad_s_to_rpm(p.speed_rad_s)).collect();
    let (x0, x1) = (
        speeds.first().copied().unwrap_or(0.0),
        speeds
            .last()
            .copied()
            .unwrap_or(1.0)
            .max(speeds.first().copied().unwrap_or(0.0) + 1.0),
    );
    let vals: Vec<f64> = points
        .iter()
        .flat_map(|p| [p.exact, p.first_order])
        .flatten()
        .chain(markers.iter().map(|m| m.value))
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    let (mut lo, mut hi) = vals
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
    if !lo.is_finite() {
        lo = 1e-3;
        hi = 1.0;
    }
    let (ly0, ly1) = (
        (lo / 2.0).log10().floor(),
        (hi * 2.0)
            .log10()
            .ceil()
            .max((lo / 2.0).log10().floor() + 1.0),
    );
    let xs = |rpm: f64| left + (rpm - x0) / (x1 - x0) * pw;
    let ys = |v: f64| top + ph - (v.log10() - ly0) / (ly1 - ly0) * ph;
    let mut s = String::new();
    let _ = write!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="13">
<rect width="100%" height="100%" fill="white"/>
<text x="{}" y="28" text-anchor="middle" font-size="16">{}</text>
"##,
        w / 2.0,
        escape(title)
    );
    // Unstable region: above the exact threshold, column by column.
    for i in 0..points.len() {
        let Some(v) = points[i].exact else { continue };
        let xa = if i == 0 {
            xs(speeds[0])
        } else {
            0.5 * (xs(speeds[i - 1]) + xs(speeds[i]))
        };
        let xb = if i + 1 == points.len() {
            xs(speeds[i])
        } else {
            0.5 * (xs(speeds[i]) + xs(speeds[i + 1]))
        };
        let y = ys(v).clamp(top, top + ph);
        let _ = writeln!(
            s,
            r##"<rect x="{xa:.2}" y="{top}" width="{:.2}" height="{:.2}" fill="#f4b6b6" stroke="none"/>"##,
            (xb - xa).max(0.5),
            y - top
        );
    }
    // Grid and axes.
    let _ = writeln!(
        s,
        r##"<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"##
    );
    for d in (ly0 as i32)..=(ly1 as i32) {
        let y = ys(10f64.powi(d));
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{y:.2}" x2="{}" y2="{y:.2}" stroke="#cccccc"/><text x="{}" y="{:.2}" text-anchor="end">1e{d}</text>"##,
            left + pw,
            left - 6.0,
            y + 4.0
        );
    }
    let step = nice_step((x1 - x0) / 8.0);
    let mut t = (x0 / step).ceil() * step;
    while t <= x1 + 1e-9 {
        let x = xs(t);
        let _ = writeln!(
            s,
            r##"<line x1="{x:.2}" y1="{top}" x2="{x:.2}" y2="{}" stroke="#cccccc"/><text x="{x:.2}" y="{}" text-anchor="middle">{t:.0}</text>"##,
            top + ph,
            top + ph + 18.0
        );
        t += step;
    }
    let _ = writeln!(
        s,
        r##"<text x="{}" y="{}" text-anchor="middle">shaft speed n [rpm]</text>"##,
        left + pw / 2.0,
        h - 18.0
    );
    let _ = writeln!(
        s,
        r##"<text x="22" y="{}" text-anchor="middle" transform="rotate(-90 22 {})">stability threshold {}</text>"##,
        top + ph / 2.0,
        top + ph / 2.0,
        escape(param_label)
    );
    // Curves.
    for (pick, style) in [
        (0, r##"stroke="#b00000" stroke-width="2" fill="none""##),
        (
            1,
            r##"stroke="#0040a0" stroke-width="1.2" stroke-dasharray="6 4" fill="none""##,
        ),
    ] {
        let mut d = String::new();
        let mut pen = false;
        for (i, p) in points.iter().enumerate() {
            let v = if pick == 0 { p.exact } else { p.first_order };
            match v {
                Some(v) if v.is_finite() => {
                    let _ = write!(
                        d,
                        "{}{:.2},{:.2} ",
                        if pen { "L" } else { "M" },
                        xs(speeds[i]),
                        ys(v).clamp(top, top + ph)
                    );
                    pen = true;
                }
                _ => pen = false,
            }
        }
        if !d.is_empty() {
            let _ = writeln!(s, r##"<path d="{d}" {style}/>"##);
        }
    }
    for m in markers {
        let (x, y) = (xs(m.speed_rpm), ys(m.value).clamp(top, top + ph));
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.2}" cy="{y:.2}" r="5" fill="black"/><text x="{:.2}" y="{:.2}">{}</text>"##,
            x + 8.0,
            y - 6.0,
            escape(&m.label)
        );
    }
    // Legend.
    let lx = left + 12.0;
    let _ = writeln!(
        s,
        r##"<rect x="{}" y="{}" width="250" height="58" fill="white" fill-opacity="0.85" stroke="#888888"/>"##,
        lx - 6.0,
        top + 4.0
    );
    let _ = writeln!(
        s,
        r##"<rect x="{lx}" y="{}" width="14" height="10" fill="#f4b6b6"/><text x="{}" y="{}">increasing spiral (unstable)</text>
<line x1="{lx}" y1="{}" x2="{}" y2="{}" stroke="#b00000" stroke-width="2"/><text x="{}" y="{}">exact threshold (alpha = 0)</text>
<line x1="{lx}" y1="{}" x2="{}" y2="{}" stroke="#0040a0" stroke-dasharray="6 4"/><text x="{}" y="{}">first order 1/(Omega Re h)</text>"##,
        top + 10.0,
        lx + 20.0,
        top + 19.0,
        top + 32.0,
        lx + 14.0,
        top + 32.0,
        lx + 20.0,
        top + 36.0,
        top + 50.0,
        lx + 14.0,
        top + 50.0,
        lx + 20.0,
        top + 54.0,
    );
    s.push_str("</svg>\n");
    s
}

fn nice_step(raw: f64) -> f64 {
    let mag = 10f64.powf(raw.max(1e-9).log10().floor());
    let f = raw / mag;
    mag * if f < 1.5 {
        1.0
    } else if f < 3.5 {
        2.0
    } else if f < 7.5 {
        5.0
    } else {
        10.0
    }
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}
