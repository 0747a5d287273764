//! The stability chart as an SVG picture in the style of the paper's Fig. 10/11:
//! threshold against speed, the unstable region shaded, first-order curve dashed,
//! operating points marked. Logarithmic ordinate, because thresholds shoot up near
//! critical speeds. Drawn with the report's SVG writer ([`super::svg`]).

use std::fmt::Write;

use super::svg::{Svg, nice_step, tick_label};
use crate::sample::rad_s_to_rpm;
use crate::solve::chart::Threshold;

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

/// The shaft-speed abscissa of a plot framed by `(left, top, pw, ph)` in a picture
/// `h` high: a grey grid line and a tick label (`label`) at every multiple of `step`
/// from `x0` to `x1` (`xs` maps rpm to x), and the axis title. The Campbell diagram
/// draws its speed axis with it too.
pub(super) fn speed_axis(
    s: &mut Svg,
    (x0, x1, step): (f64, f64, f64),
    xs: impl Fn(f64) -> f64,
    label: impl Fn(f64) -> String,
    (left, top, pw, ph): (f64, f64, f64, f64),
    h: f64,
) {
    let mut t = (x0 / step).ceil() * step;
    while t <= x1 + 1e-9 {
        let x = xs(t);
        s.line(x, top, x, top + ph, r##"stroke="#cccccc""##);
        s.text(x, top + ph + 18.0, "middle", "", &label(t));
        t += step;
    }
    s.text(
        left + pw / 2.0,
        h - 18.0,
        "middle",
        "",
        "shaft speed n [rpm]",
    );
}

/// Renders the chart (860 x 520 px). `param_label` names the ordinate, e.g. `"p/q [s]"`.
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
    let mut s = Svg::new(w, h);
    s.text(w / 2.0, 28.0, "middle", r#"font-size="16""#, title);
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
        s.rect(
            xa,
            top,
            (xb - xa).max(0.5),
            y - top,
            r##"fill="#f4b6b6" stroke="none" shape-rendering="crispEdges""##,
        );
    }
    // Grid and axes.
    s.rect(left, top, pw, ph, r#"fill="none" stroke="black""#);
    for d in (ly0 as i32)..=(ly1 as i32) {
        let y = ys(10f64.powi(d));
        s.line(left, y, left + pw, y, r##"stroke="#cccccc""##);
        s.text(left - 6.0, y + 4.0, "end", "", &format!("1e{d}"));
    }
    let step = nice_step(x1 - x0, 8.0);
    speed_axis(
        &mut s,
        (x0, x1, step),
        xs,
        |t| tick_label(t, step),
        (left, top, pw, ph),
        h,
    );
    s.text(
        22.0,
        top + ph / 2.0,
        "middle",
        &format!(r#"transform="rotate(-90 22 {:.1})""#, top + ph / 2.0),
        &format!("stability threshold {param_label}"),
    );
    // Curves: the exact threshold solid, the first-order one dashed; a gap where the
    // threshold is undefined.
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
        s.path(&d, style);
    }
    for m in markers {
        let (x, y) = (xs(m.speed_rpm), ys(m.value).clamp(top, top + ph));
        s.circle(x, y, 5.0, r#"fill="black""#);
        s.text(x + 8.0, y - 6.0, "start", "", &m.label);
    }
    // Legend.
    let lx = left + 12.0;
    s.rect(
        lx - 6.0,
        top + 4.0,
        250.0,
        58.0,
        r##"fill="white" fill-opacity="0.85" stroke="#888888""##,
    );
    s.rect(lx, top + 10.0, 14.0, 10.0, r##"fill="#f4b6b6""##);
    s.text(
        lx + 20.0,
        top + 19.0,
        "start",
        "",
        "increasing spiral (unstable)",
    );
    s.line(
        lx,
        top + 32.0,
        lx + 14.0,
        top + 32.0,
        r##"stroke="#b00000" stroke-width="2""##,
    );
    s.text(
        lx + 20.0,
        top + 36.0,
        "start",
        "",
        "exact threshold (alpha = 0)",
    );
    s.line(
        lx,
        top + 50.0,
        lx + 14.0,
        top + 50.0,
        r##"stroke="#0040a0" stroke-dasharray="6 4""##,
    );
    s.text(
        lx + 20.0,
        top + 54.0,
        "start",
        "",
        "first order 1/(Omega Re h)",
    );
    s.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chart_escapes_text_and_draws_both_curves() {
        let points: Vec<Threshold> = (1..=5)
            .map(|k| Threshold {
                speed_rad_s: 100.0 * k as f64,
                exact: Some(1e-3 * k as f64),
                first_order: Some(1.2e-3 * k as f64),
                spiral_rate_rad_s: None,
            })
            .collect();
        let svg = render(
            "a <b> & c",
            "p/q [s]",
            &points,
            &[Marker {
                speed_rpm: 3000.0,
                value: 2e-3,
                label: "B8 <now>".into(),
            }],
        );
        assert!(svg.contains("a &lt;b&gt; &amp; c") && svg.contains("B8 &lt;now&gt;"));
        assert_eq!(svg.matches("<path ").count(), 2, "{svg}");
        assert!(svg.starts_with("<svg ") && svg.ends_with("</svg>\n"));
    }
}
