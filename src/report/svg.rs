//! The one SVG writer (the report's plots, the stability chart and the Campbell
//! diagram): a document buffer, escaping, nice axis ticks. Hand-written so the pictures
//! are small, deterministic (fixed number formatting) and dependency-free.

use std::fmt::Write;

/// Escapes text for XML content and attribute values.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '&' => o.push_str("&amp;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// An SVG document being written.
pub struct Svg {
    buf: String,
}

impl Svg {
    /// Starts a document of `w` x `h` pixels with a white background.
    pub fn new(w: f64, h: f64) -> Self {
        let mut buf = String::with_capacity(16 * 1024);
        let _ = write!(
            buf,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="DejaVu Sans, Arial, sans-serif" font-size="11">"#
        );
        let _ = write!(buf, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
        Svg { buf }
    }

    /// Appends raw SVG.
    pub fn raw(&mut self, s: &str) {
        self.buf.push_str(s);
    }

    /// A line.
    pub fn line(&mut self, x1: f64, y1: f64, x2: f64, y2: f64, style: &str) {
        let _ = write!(
            self.buf,
            r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" {style}/>"#
        );
    }

    /// Text; `anchor` is start, middle or end.
    pub fn text(&mut self, x: f64, y: f64, anchor: &str, style: &str, s: &str) {
        let _ = write!(
            self.buf,
            r#"<text x="{x:.1}" y="{y:.1}" text-anchor="{anchor}" {style}>{}</text>"#,
            esc(s)
        );
    }

    /// A polyline through the points (pixels); nothing for fewer than two.
    pub fn polyline(&mut self, pts: &[(f64, f64)], style: &str) {
        if pts.len() < 2 {
            return;
        }
        self.buf.push_str("<polyline points=\"");
        for (x, y) in pts {
            let _ = write!(self.buf, "{x:.1},{y:.1} ");
        }
        let _ = write!(self.buf, "\" fill=\"none\" {style}/>");
    }

    /// A path with the SVG path data `d`; nothing when `d` is empty.
    pub fn path(&mut self, d: &str, style: &str) {
        if d.trim().is_empty() {
            return;
        }
        let _ = write!(self.buf, r#"<path d="{}" {style}/>"#, d.trim_end());
    }

    /// A circle.
    pub fn circle(&mut self, x: f64, y: f64, r: f64, style: &str) {
        let _ = write!(
            self.buf,
            r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r:.1}" {style}/>"#
        );
    }

    /// A rectangle.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, style: &str) {
        let _ = write!(
            self.buf,
            r#"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" {style}/>"#
        );
    }

    /// Closes the document.
    pub fn finish(mut self) -> String {
        self.buf.push_str("</svg>\n");
        self.buf
    }
}

/// "Nice" tick step (1, 2 or 5 times a power of ten) giving about `n` intervals over
/// `span`: the smallest nice step at least `span / n`, so there are at most `n`.
pub fn nice_step(span: f64, n: f64) -> f64 {
    nice(span, n, [1.0, 2.0, 5.0], |m, bound| m <= bound)
}

/// The nice step nearest `span / n` (on a log scale, roughly): a few more or fewer
/// intervals than `n`, for axes whose density matters more than their count (the
/// Campbell diagram).
pub fn nice_step_nearest(span: f64, n: f64) -> f64 {
    nice(span, n, [1.5, 3.5, 7.5], |m, bound| m < bound)
}

/// 1, 2, 5 or 10 times the power of ten below `span / n`, the first whose `bounds`
/// entry the mantissa is `within`.
fn nice(span: f64, n: f64, bounds: [f64; 3], within: impl Fn(f64, f64) -> bool) -> f64 {
    if !(span > 0.0) || !span.is_finite() {
        return 1.0;
    }
    let raw = span / n;
    let p = 10f64.powf(raw.log10().floor());
    let m = raw / p;
    let k = [1.0, 2.0, 5.0]
        .into_iter()
        .zip(bounds)
        .find(|&(_, bound)| within(m, bound))
        .map_or(10.0, |(k, _)| k);
    k * p
}

/// Formats a tick value without float noise (`0.1`, `50`, `2.5`).
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    format!("{v:.decimals$}")
}

/// Colour from light to dark blue for a time fraction in [0, 1] (trend age).
pub fn time_colour(f: f64) -> String {
    let f = f.clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| (a + (b - a) * f).round() as u8;
    format!(
        "#{:02x}{:02x}{:02x}",
        lerp(160.0, 8.0),
        lerp(200.0, 48.0),
        lerp(240.0, 140.0)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice() {
        assert_eq!(nice_step(100.0, 5.0), 20.0);
        assert_eq!(nice_step(7.0, 4.0), 2.0);
        assert_eq!(nice_step(0.3, 3.0), 0.1);
        assert_eq!(nice_step(100.0, 7.0), 20.0);
        assert_eq!(nice_step_nearest(100.0, 7.0), 10.0);
        assert_eq!(nice_step_nearest(3600.0, 8.0), 500.0);
        assert_eq!(nice_step_nearest(70.0, 7.0), 10.0);
        assert_eq!(nice_step_nearest(0.0, 7.0), 1.0);
        assert_eq!(tick_label(0.30000000000000004, 0.1), "0.3");
        assert_eq!(esc("a<b&\"c\""), "a&lt;b&amp;&quot;c&quot;");
    }
}
