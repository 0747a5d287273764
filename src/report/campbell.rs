//! The Campbell diagram of `spiralwatch campbell` as an SVG picture, in the look of the
//! stability chart ([`super::chart`]): damped natural frequency against speed, one line
//! per tracked mode (forward whirl solid red, backward whirl dashed blue, heavily damped
//! modes thin grey), the 1X line, and the critical speeds marked and labelled. The
//! solver (`solve::campbell`) computes the diagram; this file only draws it, with the
//! one SVG writer ([`super::svg`]).

use std::fmt::Write as _;

use super::svg::{Svg, nice_step_nearest, tick_label};
use crate::sample::rad_s_to_rpm;
use crate::solve::campbell::{CRITICAL_DAMPING_MAX, Campbell, TrackPoint};
use crate::solve::modal::Whirl;

const FORWARD: &str = r##"stroke="#b00000" stroke-width="1.8" fill="none""##;
const BACKWARD: &str =
    r##"stroke="#0040a0" stroke-width="1.5" stroke-dasharray="6 4" fill="none""##;
const DAMPED: &str = r##"stroke="#9a9a9a" stroke-width="1" fill="none""##;
const ONE_X: &str = r##"stroke="black" stroke-width="1.2" stroke-dasharray="2 3""##;
const GRID: &str = r##"stroke="#cccccc""##;
const CRITICAL_DOT: &str = r#"fill="black""#;
const OPEN_DOT: &str = r##"fill="white" stroke="#6a6a6a""##;

/// A legend row's symbol.
enum Symbol {
    Line(&'static str),
    Dot,
    Open,
}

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
    let mut s = Svg::new(w, h);
    // This picture's text is larger than the report's (it is read on its own).
    s.raw(r#"<g font-size="13">"#);
    s.text(w / 2.0, 28.0, "middle", r#"font-size="16""#, title);
    s.raw(&format!(
        r#"<defs><clipPath id="plot"><rect x="{left}" y="{top}" width="{pw}" height="{ph}"/></clipPath></defs>"#
    ));
    // Grid and axes.
    s.rect(left, top, pw, ph, r#"fill="none" stroke="black""#);
    let fstep = nice_step_nearest(y1, 7.0);
    let mut f = 0.0;
    while f <= y1 + 1e-9 {
        let y = ys(f);
        s.line(left, y, left + pw, y, GRID);
        s.text(left - 6.0, y + 4.0, "end", "", &tick_label(f, fstep));
        f += fstep;
    }
    let step = nice_step_nearest(x1 - x0, 8.0);
    let mut t = (x0 / step).ceil() * step;
    while t <= x1 + 1e-9 {
        let x = xs(t);
        s.line(x, top, x, top + ph, GRID);
        s.text(x, top + ph + 18.0, "middle", "", &format!("{t:.0}"));
        t += step;
    }
    s.text(
        left + pw / 2.0,
        h - 18.0,
        "middle",
        "",
        "shaft speed n [rpm]",
    );
    let mid = top + ph / 2.0;
    s.text(
        22.0,
        mid,
        "middle",
        &format!(r#"transform="rotate(-90 22 {mid})""#),
        "damped natural frequency [Hz]",
    );
    // Tracks: one path per run of points drawn in the same style.
    s.raw(r#"<g clip-path="url(#plot)">"#);
    let style_of = |p: &TrackPoint| {
        if p.damping_ratio >= CRITICAL_DAMPING_MAX {
            DAMPED
        } else if p.whirl == Whirl::Forward {
            FORWARD
        } else {
            BACKWARD
        }
    };
    for tr in &c.tracks {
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
            s.path(&d, style);
            i = j;
        }
    }
    // 1X.
    s.line(xs(x0), ys(x0 / 60.0), xs(x1), ys(x1 / 60.0), ONE_X);
    s.raw("</g>");
    if x1 / 60.0 <= y1 {
        s.text(xs(x1) - 4.0, ys(x1 / 60.0) - 6.0, "end", "", "1X");
    } else {
        s.text(xs(y1 * 60.0) - 6.0, top + 14.0, "end", "", "1X");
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
        s.circle(x, y, 4.5, CRITICAL_DOT);
        s.text(
            x + dx,
            y + dy,
            anchor,
            r#"font-size="11""#,
            &(k + 1).to_string(),
        );
    }
    for cr in c.crossings.iter().filter(|x| !x.critical) {
        s.circle(xs(cr.speed_rpm), ys(cr.frequency_hz), 3.5, OPEN_DOT);
    }
    // Legend, in the panel.
    let lx = left + pw + 24.0;
    let rows: [(Symbol, String); 6] = [
        (Symbol::Line(FORWARD), "forward whirl".into()),
        (Symbol::Line(BACKWARD), "backward whirl".into()),
        (
            Symbol::Line(DAMPED),
            format!("damping ratio >= {CRITICAL_DAMPING_MAX}"),
        ),
        (Symbol::Line(ONE_X), "1X (running speed)".into()),
        (Symbol::Dot, "critical speed (numbered)".into()),
        (Symbol::Open, "1X crossing, not critical".into()),
    ];
    for (i, (symbol, label)) in rows.iter().enumerate() {
        let y = top + 10.0 + 18.0 * i as f64;
        match symbol {
            Symbol::Dot => s.circle(lx + 12.0, y, 4.5, CRITICAL_DOT),
            Symbol::Open => s.circle(lx + 12.0, y, 3.5, OPEN_DOT),
            Symbol::Line(style) => s.line(lx, y, lx + 24.0, y, style),
        }
        s.text(lx + 32.0, y + 4.0, "start", "", label);
    }
    // The critical speeds, listed.
    let mut y = top + 10.0 + 18.0 * rows.len() as f64 + 16.0;
    s.text(lx, y, "start", r#"font-weight="bold""#, "critical speeds");
    for (k, cr) in criticals.iter().enumerate() {
        y += 15.0;
        if y > h - 10.0 {
            break;
        }
        s.text(
            lx,
            y,
            "start",
            r#"font-size="12""#,
            &format!(
                "{:>2}. {:.0} rpm, {}, damping {:.3}",
                k + 1,
                cr.speed_rpm,
                cr.whirl.as_str(),
                cr.damping_ratio
            ),
        );
    }
    s.raw("</g>");
    s.finish()
}

#[cfg(test)]
mod tests {
    use num_complex::Complex64;

    use super::*;
    use crate::physics::rpm_to_rad_s;
    use crate::solve::campbell::{Crossing, Track};

    /// Two speeds, one forward track crossing 1X at 1500 rpm (critical).
    fn diagram() -> Campbell {
        let point = |i: usize, hz: f64| TrackPoint {
            speed_index: i,
            eigenvalue: Complex64::new(-1.0, hz * std::f64::consts::TAU),
            frequency_hz: hz,
            damping_ratio: 0.05,
            whirl: Whirl::Forward,
            h_share: 1.0,
        };
        Campbell {
            speeds_rad_s: vec![rpm_to_rad_s(0.0), rpm_to_rad_s(3000.0)],
            oil_c: None,
            max_hz: 70.0,
            counts: vec![1, 1],
            tracks: vec![Track {
                number: 1,
                points: vec![point(0, 24.0), point(1, 26.0)],
            }],
            crossings: vec![Crossing {
                track: 1,
                speed_rpm: 1500.0,
                frequency_hz: 25.0,
                damping_ratio: 0.05,
                whirl: Whirl::Forward,
                critical: true,
            }],
            evaluations: 0,
        }
    }

    #[test]
    fn title_quotes_are_escaped_and_the_parts_are_drawn() {
        let svg = render(r#"tg9 "rated" <oil> & 'cold'"#, &diagram());
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert!(
            svg.contains("tg9 &quot;rated&quot; &lt;oil&gt; &amp; &apos;cold&apos;"),
            "{svg}"
        );
        // Ticks every 10 Hz and every 500 rpm, the forward track, the critical speed.
        assert!(svg.contains(">70</text>") && svg.contains(">3000</text>"));
        assert!(svg.contains(r##"<path d="M90.00,"##) && svg.contains(FORWARD));
        assert!(svg.contains(" 1. 1500 rpm, forward, damping 0.050</text>"));
    }
}
