//! The Campbell diagram as an SVG picture, in the look of the stability chart
//! (`chart_svg`): damped natural frequency against speed, one line per tracked mode
//! (forward whirl solid red, backward whirl dashed blue, heavily damped modes thin
//! grey), the 1X line, and the critical speeds marked and labelled.

use std::fmt::Write;

use super::campbell::{CRITICAL_DAMPING_MAX, Campbell};
use super::modal::Whirl;
use crate::sample::rad_s_to_rpm;

const FORWARD: &str = r##"stroke="#b00000" stroke-width="1.8" fill="none""##;
const BACKWARD: &str =
    r##"stroke="#0040a0" stroke-width="1.5" stroke-dasharray="6 4" fill="none""##;
const DAMPED: &str = r##"stroke="#9a9a9a" stroke-width="1" fill="none""##;

/// Render `c` with `title`.
pub fn render(title: &str, c: &Campbell) -> String {
    // The legend and the list of critical speeds sit in a panel right of the plot, so
    // that they never cover a track or each other.
    let (w, h) = (1100.0, 560.0);
    let (left, right, top, bottom) = (90.0, 290.0, 50.0, 60.0);
    let (pw, ph) = (w - left - right, h - top - bottom);
    let rpm: Vec<f64> = c.speeds_rad_s.iter().map(|s| rad_s_to_rpm(*s)).collect();
    let x0 = rpm.first().copied().unwrap_or(0.0);
    let x1 = rpm.last().copied().unwrap_or(1.0).max(x0 + 1.0);
    let y1 = c.max_hz.max(1e-9);
    let xs = |r: f64| left + (r - x0) / (x1 - x0) * pw;
    let ys = |f: f64| top + ph - f / y1 * ph;
    let mut s = String::new();
    let _ = write!(
        s,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="13">
<rect width="100%" height="100%" fill="white"/>
<text x="{}" y="28" text-anchor="middle" font-size="16">{}</text>
<defs><clipPath id="plot"><rect x="{left}" y="{top}" width="{pw}" height="{ph}"/></clipPath></defs>
"##,
        w / 2.0,
        escape(title)
    );
    // Grid and axes.
    let _ = writeln!(
        s,
        r##"<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"##
    );
    let fstep = nice_step(y1 / 7.0);
    let mut f = 0.0;
    while f <= y1 + 1e-9 {
        let y = ys(f);
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{y:.2}" x2="{}" y2="{y:.2}" stroke="#cccccc"/><text x="{}" y="{:.2}" text-anchor="end">{}</text>"##,
            left + pw,
            left - 6.0,
            y + 4.0,
            trim(f)
        );
        f += fstep;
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
        r##"<text x="22" y="{}" text-anchor="middle" transform="rotate(-90 22 {})">damped natural frequency [Hz]</text>"##,
        top + ph / 2.0,
        top + ph / 2.0
    );
    // Tracks: one path per run of points drawn in the same style.
    let _ = writeln!(s, r##"<g clip-path="url(#plot)">"##);
    for tr in &c.tracks {
        let style_of = |p: &super::campbell::TrackPoint| {
            if p.damping_ratio >= CRITICAL_DAMPING_MAX {
                DAMPED
            } else if p.whirl == Whirl::Forward {
                FORWARD
            } else {
                BACKWARD
            }
        };
        let mut i = 0;
        while i + 1 < tr.points.len() {
            let style = style_of(&tr.points[i]);
            let mut d = String::new();
            let p = tr.points[i];
            let _ = write!(
                d,
                "M{:.2},{:.2} ",
                xs(rpm[p.speed_index]),
                ys(p.frequency_hz)
            );
            let mut j = i + 1;
            loop {
                let q = tr.points[j];
                let _ = write!(
                    d,
                    "L{:.2},{:.2} ",
                    xs(rpm[q.speed_index]),
                    ys(q.frequency_hz)
                );
                if j + 1 >= tr.points.len() || style_of(&tr.points[j]) != style {
                    break;
                }
                j += 1;
            }
            let _ = writeln!(s, r##"<path d="{}" {style}/>"##, d.trim_end());
            i = j;
        }
    }
    // 1X.
    let _ = writeln!(
        s,
        r##"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="black" stroke-width="1.2" stroke-dasharray="2 3"/>"##,
        xs(x0),
        ys(x0 / 60.0),
        xs(x1),
        ys(x1 / 60.0)
    );
    let _ = writeln!(s, "</g>");
    if x1 / 60.0 <= y1 {
        let _ = writeln!(
            s,
            r##"<text x="{:.2}" y="{:.2}" text-anchor="end">1X</text>"##,
            xs(x1) - 4.0,
            ys(x1 / 60.0) - 6.0
        );
    } else {
        let _ = writeln!(
            s,
            r##"<text x="{:.2}" y="{:.2}" text-anchor="end">1X</text>"##,
            xs(y1 * 60.0) - 6.0,
            top + 14.0
        );
    }
    // Crossings: critical ones numbered on the plot (alternately above and below the
    // 1X line) and listed in the panel; the others as open circles.
    let criticals: Vec<_> = c.crossings.iter().filter(|x| x.critical).collect();
    for (k, cr) in criticals.iter().enumerate() {
        let (x, y) = (xs(cr.speed_rpm), ys(cr.frequency_hz));
        let (dx, dy, anchor) = if k % 2 == 0 {
            (-6.0, -6.0, "end")
        } else {
            (7.0, 13.0, "start")
        };
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.2}" cy="{y:.2}" r="4.5" fill="black"/><text x="{:.2}" y="{:.2}" font-size="11" text-anchor="{anchor}">{}</text>"##,
            x + dx,
            y + dy,
            k + 1
        );
    }
    for cr in c.crossings.iter().filter(|x| !x.critical) {
        let (x, y) = (xs(cr.speed_rpm), ys(cr.frequency_hz));
        let _ = writeln!(
            s,
            r##"<circle cx="{x:.2}" cy="{y:.2}" r="3.5" fill="white" stroke="#6a6a6a"/>"##
        );
    }
    // Legend, in the panel.
    let lx = left + pw + 24.0;
    let rows: [(&str, String); 6] = [
        (FORWARD, "forward whirl".into()),
        (BACKWARD, "backward whirl".into()),
        (DAMPED, format!("damping ratio >= {CRITICAL_DAMPING_MAX}")),
        (
            r##"stroke="black" stroke-width="1.2" stroke-dasharray="2 3""##,
            "1X (running speed)".into(),
        ),
        ("dot", "critical speed (numbered)".into()),
        ("open", "1X crossing, not critical".into()),
    ];
    for (i, (style, label)) in rows.iter().enumerate() {
        let y = top + 10.0 + 18.0 * i as f64;
        match *style {
            "dot" => {
                let _ = writeln!(
                    s,
                    r##"<circle cx="{}" cy="{y:.2}" r="4.5" fill="black"/>"##,
                    lx + 12.0
                );
            }
            "open" => {
                let _ = writeln!(
                    s,
                    r##"<circle cx="{}" cy="{y:.2}" r="3.5" fill="white" stroke="#6a6a6a"/>"##,
                    lx + 12.0
                );
            }
            _ => {
                let _ = writeln!(
                    s,
                    r##"<line x1="{lx}" y1="{y:.2}" x2="{}" y2="{y:.2}" {style}/>"##,
                    lx + 24.0
                );
            }
        }
        let _ = writeln!(
            s,
            r##"<text x="{}" y="{:.2}">{}</text>"##,
            lx + 32.0,
            y + 4.0,
            escape(label)
        );
    }
    // The critical speeds, listed.
    let mut y = top + 10.0 + 18.0 * rows.len() as f64 + 16.0;
    let _ = writeln!(
        s,
        r##"<text x="{lx}" y="{y:.2}" font-weight="bold">critical speeds</text>"##
    );
    for (k, cr) in criticals.iter().enumerate() {
        y += 15.0;
        if y > h - 10.0 {
            break;
        }
        let _ = writeln!(
            s,
            r##"<text x="{lx}" y="{y:.2}" font-size="12">{:>2}. {:.0} rpm, {}, damping {:.3}</text>"##,
            k + 1,
            cr.speed_rpm,
            cr.whirl.as_str(),
            cr.damping_ratio
        );
    }
    s.push_str("</svg>\n");
    s
}

fn trim(v: f64) -> String {
    let t = format!("{v:.3}");
    t.trim_end_matches('0').trim_end_matches('.').to_string()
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
