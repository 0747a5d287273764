//! The Campbell diagram of `spiralwatch campbell` as an SVG picture, in the look of the
//! stability chart ([`super::chart`]): damped natural frequency against speed, one line
//! per tracked mode (forward whirl solid red, backward whirl dashed blue, heavily damped
//! modes thin grey), the 1X line, the critical speeds marked and labelled with the
//! track numbers `spiralwatch campbell` prints, and, when given, the operating speed
//! with the separation margin of the nearest critical speed (API 684: `|n_c - n| / n`).
//! Labels are placed where they overlap no other label and no marker. The solver
//! (`solve::campbell`) computes the diagram; this file only draws it, with the one SVG
//! writer ([`super::svg`]).

use std::fmt::Write as _;

use super::chart::speed_axis;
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
const OPERATING: &str = r##"stroke="#1a7a1a" stroke-width="1.5" stroke-dasharray="8 3""##;
/// Text on a white halo, so that a track under it does not hide it.
const HALO: &str = r#"stroke="white" stroke-width="3" paint-order="stroke""#;
/// Label font size, px, and the width of one character at it (DejaVu Sans digits are
/// 0.64 em; a little more keeps a margin).
const LABEL_PX: f64 = 11.0;
const CHAR_W: f64 = 0.68 * LABEL_PX;
/// Radius of a critical-speed dot, px.
const DOT_R: f64 = 4.5;

/// An axis-aligned box on the picture, px: left, top, right, bottom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Box2 {
    /// Left edge.
    pub x0: f64,
    /// Top edge.
    pub y0: f64,
    /// Right edge.
    pub x1: f64,
    /// Bottom edge.
    pub y1: f64,
}

impl Box2 {
    fn around(cx: f64, cy: f64, w: f64, h: f64) -> Self {
        Box2 {
            x0: cx - w / 2.0,
            y0: cy - h / 2.0,
            x1: cx + w / 2.0,
            y1: cy + h / 2.0,
        }
    }
    /// Whether the two boxes share any area.
    pub fn overlaps(&self, o: &Box2) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    /// Whether `self` lies inside `o`.
    pub fn inside(&self, o: &Box2) -> bool {
        self.x0 >= o.x0 && self.x1 <= o.x1 && self.y0 >= o.y0 && self.y1 <= o.y1
    }
}

/// A label placed near its marker: its text, the box it covers, and the marker.
#[derive(Debug, Clone, PartialEq)]
pub struct Placed {
    /// The text.
    pub text: String,
    /// The box the text covers.
    pub bounds: Box2,
    /// The marker it belongs to (the dot's centre), px.
    pub marker: (f64, f64),
}

/// Places one label of `w` x `h` px near `marker`: the first of a ring of candidate
/// positions (off the 1X line first: above-left, below-right; then the other
/// directions; then twice and three times as far) whose box stays inside `frame` and
/// overlaps none of `taken`. Falls back to the first candidate inside the frame.
fn place(marker: (f64, f64), w: f64, h: f64, frame: &Box2, taken: &[Box2]) -> Box2 {
    let (mx, my) = marker;
    let dirs: [(f64, f64); 8] = [
        (-1.0, -1.0),
        (1.0, 1.0),
        (-1.0, 0.0),
        (1.0, 0.0),
        (0.0, -1.0),
        (0.0, 1.0),
        (1.0, -1.0),
        (-1.0, 1.0),
    ];
    let mut fallback = None;
    for scale in [1.0, 2.0, 3.2, 4.5] {
        for (dx, dy) in dirs {
            let cx = mx + dx * (DOT_R + 2.0 + w / 2.0) * scale;
            let cy = my + dy * (DOT_R + 2.0 + h / 2.0) * scale;
            let b = Box2::around(cx, cy, w, h);
            if !b.inside(frame) {
                continue;
            }
            fallback.get_or_insert(b);
            if !taken.iter().any(|t| t.overlaps(&b)) {
                return b;
            }
        }
    }
    fallback.unwrap_or_else(|| Box2::around(mx, my - DOT_R - h, w, h))
}

/// Lays out the labels of the critical speeds (`(text, marker)`, in the order given)
/// and then `extra` (e.g. the "1X" label, with the candidate markers it may sit by, in
/// order of preference) inside `frame`, avoiding each other and every dot in `dots`.
pub fn layout_labels(
    labels: &[(String, (f64, f64))],
    extra: &[(String, Vec<(f64, f64)>)],
    dots: &[(f64, f64)],
    frame: &Box2,
) -> Vec<Placed> {
    let mut taken: Vec<Box2> = dots
        .iter()
        .map(|&(x, y)| Box2::around(x, y, 2.0 * DOT_R + 2.0, 2.0 * DOT_R + 2.0))
        .collect();
    let mut out = Vec::new();
    for (text, marker) in labels {
        let w = CHAR_W * text.chars().count() as f64;
        let b = place(*marker, w, LABEL_PX, frame, &taken);
        taken.push(b);
        out.push(Placed {
            text: text.clone(),
            bounds: b,
            marker: *marker,
        });
    }
    for (text, markers) in extra {
        let w = CHAR_W * text.chars().count() as f64;
        let mut chosen = None;
        for m in markers {
            let b = place(*m, w, LABEL_PX, frame, &taken);
            if !taken.iter().any(|t| t.overlaps(&b)) {
                chosen = Some((b, *m));
                break;
            }
        }
        if let Some((b, m)) = chosen.or_else(|| {
            markers
                .first()
                .map(|m| (place(*m, w, LABEL_PX, frame, &taken), *m))
        }) {
            taken.push(b);
            out.push(Placed {
                text: text.clone(),
                bounds: b,
                marker: m,
            });
        }
    }
    out
}

/// A legend row's symbol.
enum Symbol {
    Line(&'static str),
    Dot,
    Open,
}

/// Render `c` with `title`; `operating_rpm` (the machine's running speed, e.g. the
/// model's rated speed) is marked with the separation of the nearest critical speed.
pub fn render(title: &str, c: &Campbell, operating_rpm: Option<f64>) -> String {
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
    speed_axis(
        &mut s,
        (x0, x1, step),
        xs,
        |t| format!("{t:.0}"),
        (left, top, pw, ph),
        h,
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
    let criticals: Vec<_> = c.crossings.iter().filter(|x| x.critical).collect();
    let frame = Box2 {
        x0: left,
        y0: top,
        x1: left + pw,
        y1: top + ph,
    };
    let op = operating_rpm.filter(|r| r.is_finite() && *r >= x0 && *r <= x1);
    let nearest = op.and_then(|n| {
        criticals
            .iter()
            .min_by(|a, b| (a.speed_rpm - n).abs().total_cmp(&(b.speed_rpm - n).abs()))
            .map(|cr| (*cr, n))
    });
    // The operating speed: a vertical line with its label at the top, and a bracket
    // from the nearest critical speed to it.
    if let Some(n) = op {
        s.line(xs(n), top, xs(n), top + ph, OPERATING);
        s.text(
            xs(n) - 4.0,
            top + ph - 8.0,
            "end",
            &format!(r##"fill="#1a7a1a" {HALO}"##),
            &format!("operating {n:.0} rpm"),
        );
    }
    // Markers: critical speeds as dots, the other crossings as open circles.
    let dots: Vec<(f64, f64)> = criticals
        .iter()
        .map(|cr| (xs(cr.speed_rpm), ys(cr.frequency_hz)))
        .collect();
    for &(x, y) in &dots {
        s.circle(x, y, DOT_R, CRITICAL_DOT);
    }
    for cr in c.crossings.iter().filter(|x| !x.critical) {
        s.circle(xs(cr.speed_rpm), ys(cr.frequency_hz), 3.5, OPEN_DOT);
    }
    // Labels: each critical speed by its track number (as `spiralwatch campbell`
    // prints it), then "1X" by the line, nearest its top end first.
    let labels: Vec<(String, (f64, f64))> = criticals
        .iter()
        .zip(&dots)
        .map(|(cr, d)| (cr.track.to_string(), *d))
        .collect();
    let top_rpm = x1.min(y1 * 60.0);
    let one_x_spots: Vec<(f64, f64)> = (0..12)
        .map(|k| {
            let r = top_rpm - (top_rpm - x0) * 0.04 * k as f64;
            (xs(r), ys(r / 60.0))
        })
        .collect();
    let mut margin_label = Vec::new();
    if let Some((cr, n)) = nearest {
        let (xa, xb) = (xs(cr.speed_rpm), xs(n));
        let y = ys(cr.frequency_hz);
        s.line(xa, y, xb, y, r##"stroke="#1a7a1a" stroke-width="1.2""##);
        s.line(
            xb,
            y - 4.0,
            xb,
            y + 4.0,
            r##"stroke="#1a7a1a" stroke-width="1.2""##,
        );
        let pct = 100.0 * (cr.speed_rpm - n).abs() / n;
        margin_label.push((format!("{pct:.1} %"), vec![((xa + xb) / 2.0, y)]));
    }
    let extra: Vec<(String, Vec<(f64, f64)>)> = std::iter::once(("1X".to_string(), one_x_spots))
        .chain(margin_label)
        .collect();
    let placed = layout_labels(&labels, &extra, &dots, &frame);
    for p in &placed {
        let (cx, cy) = (
            (p.bounds.x0 + p.bounds.x1) / 2.0,
            (p.bounds.y0 + p.bounds.y1) / 2.0,
        );
        // A leader line when the label had to move away from its marker.
        let far = (cx - p.marker.0).hypot(cy - p.marker.1) > 3.0 * LABEL_PX;
        if far && p.text != "1X" {
            s.line(
                p.marker.0,
                p.marker.1,
                cx,
                cy,
                r##"stroke="#777" stroke-width="0.8""##,
            );
        }
        let colour = if p.text.ends_with('%') {
            "#1a7a1a"
        } else {
            "black"
        };
        s.text(
            cx,
            cy + 0.36 * LABEL_PX,
            "middle",
            &format!(r#"font-size="{LABEL_PX}" fill="{colour}" {HALO}"#),
            &p.text,
        );
    }
    // Legend, in the panel.
    let lx = left + pw + 24.0;
    let mut rows: Vec<(Symbol, String)> = vec![
        (Symbol::Line(FORWARD), "forward whirl".into()),
        (Symbol::Line(BACKWARD), "backward whirl".into()),
        (
            Symbol::Line(DAMPED),
            format!("damping ratio >= {CRITICAL_DAMPING_MAX}"),
        ),
        (Symbol::Line(ONE_X), "1X (running speed)".into()),
        (Symbol::Dot, "critical speed (track number)".into()),
        (Symbol::Open, "1X crossing, not critical".into()),
    ];
    if let Some(n) = op {
        rows.push((
            Symbol::Line(OPERATING),
            format!("operating speed {n:.0} rpm"),
        ));
    }
    for (i, (symbol, label)) in rows.iter().enumerate() {
        let y = top + 10.0 + 18.0 * i as f64;
        match symbol {
            Symbol::Dot => s.circle(lx + 12.0, y, 4.5, CRITICAL_DOT),
            Symbol::Open => s.circle(lx + 12.0, y, 3.5, OPEN_DOT),
            Symbol::Line(style) => s.line(lx, y, lx + 24.0, y, style),
        }
        s.text(lx + 32.0, y + 4.0, "start", "", label);
    }
    // The nearest critical speed and its separation margin, then every critical
    // speed by track number.
    let mut y = top + 10.0 + 18.0 * rows.len() as f64 + 12.0;
    if let Some((cr, n)) = nearest {
        let pct = 100.0 * (cr.speed_rpm - n).abs() / n;
        let lines = [
            format!(
                "nearest critical: track {}, {:.0} rpm,",
                cr.track, cr.speed_rpm
            ),
            format!(
                "{pct:.1} % {} the operating speed",
                if cr.speed_rpm < n { "below" } else { "above" }
            ),
        ];
        for l in lines {
            s.text(lx, y, "start", r##"font-size="12" fill="#1a7a1a""##, &l);
            y += 15.0;
        }
        y += 6.0;
    }
    s.text(
        lx,
        y,
        "start",
        r#"font-weight="bold""#,
        "critical speeds (track)",
    );
    for cr in &criticals {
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
                cr.track,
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
                track: 7,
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
        let svg = render(r#"tg9 "rated" <oil> & 'cold'"#, &diagram(), None);
        assert!(svg.starts_with("<svg") && svg.ends_with("</svg>\n"));
        assert!(
            svg.contains("tg9 &quot;rated&quot; &lt;oil&gt; &amp; &apos;cold&apos;"),
            "{svg}"
        );
        // Ticks every 10 Hz and every 500 rpm, the forward track, the critical speed.
        assert!(svg.contains(">70</text>") && svg.contains(">3000</text>"));
        assert!(svg.contains(r##"<path d="M90.00,"##) && svg.contains(FORWARD));
        assert!(svg.contains(" 7. 1500 rpm, forward, damping 0.050</text>"));
        assert!(!svg.contains("operating"), "no operating speed given");
    }

    /// A critical speed 2.75 % below the operating speed, three crowded at the low end
    /// and one near the top of the 1X line: every label is its track number, no label
    /// overlaps another or a dot, all stay in the plot, and the operating speed and
    /// the nearest critical's margin are drawn.
    #[test]
    fn labels_keep_clear_and_the_operating_margin_is_marked() {
        let mut c = diagram();
        c.speeds_rad_s = vec![rpm_to_rad_s(0.0), rpm_to_rad_s(3600.0)];
        c.crossings.clear();
        for (track, rpm) in [
            (2, 746.0),
            (3, 814.0),
            (4, 854.0),
            (17, 2917.5),
            (20, 3543.0),
        ] {
            c.crossings.push(Crossing {
                track,
                speed_rpm: rpm,
                frequency_hz: rpm / 60.0,
                damping_ratio: 0.08,
                whirl: Whirl::Backward,
                critical: true,
            });
        }
        let svg = render("tg", &c, Some(3000.0));
        assert!(svg.contains("operating 3000 rpm"), "{svg}");
        assert!(
            svg.contains("nearest critical: track 17, 2918 rpm,"),
            "{svg}"
        );
        assert!(svg.contains("2.8 % below the operating speed"), "{svg}");
        assert!(svg.contains(">2.8 %</text>"));
        for n in ["2", "3", "4", "17", "20", "1X"] {
            assert!(svg.contains(&format!("{HALO}>{n}</text>")), "label {n}");
        }
        // The layout itself, on the same geometry as render's.
        let frame = Box2 {
            x0: 90.0,
            y0: 50.0,
            x1: 810.0,
            y1: 500.0,
        };
        let xs = |r: f64| 90.0 + r / 3600.0 * 720.0;
        let ys = |f: f64| 500.0 - f / 70.0 * 450.0;
        let dots: Vec<(f64, f64)> = c
            .crossings
            .iter()
            .map(|x| (xs(x.speed_rpm), ys(x.frequency_hz)))
            .collect();
        let labels: Vec<(String, (f64, f64))> = c
            .crossings
            .iter()
            .zip(&dots)
            .map(|(x, d)| (x.track.to_string(), *d))
            .collect();
        let one_x = vec![(xs(3600.0), ys(60.0)), (xs(3400.0), ys(3400.0 / 60.0))];
        let placed = layout_labels(&labels, &[("1X".into(), one_x)], &dots, &frame);
        assert_eq!(placed.len(), 6);
        for (i, a) in placed.iter().enumerate() {
            assert!(
                a.bounds.inside(&frame),
                "{} outside the plot: {:?}",
                a.text,
                a.bounds
            );
            for b in &placed[i + 1..] {
                assert!(
                    !a.bounds.overlaps(&b.bounds),
                    "{} overlaps {}",
                    a.text,
                    b.text
                );
            }
            for d in &dots {
                let dot = Box2::around(d.0, d.1, 2.0 * DOT_R, 2.0 * DOT_R);
                assert!(!a.bounds.overlaps(&dot), "{} covers a dot", a.text);
            }
        }
    }
}
