//! `replay --report DIR`: pictures of what the Monitor saw, per machine. For each probe a
//! polar plot of the 1X trend with the fitted spiral overlaid and an APHT plot (amplitude
//! and phase against time); the machine's level timeline; an `index.html` showing them
//! together with the events.
//!
//! The collector keeps bounded memory whatever the trace length: each probe's trend is
//! decimated (every k-th sample, k doubling as needed) to at most [`MAX_POINTS`].
//!
//! Also the stability chart picture of `spiralwatch chart` ([`chart`]) and the Campbell
//! diagram of `spiralwatch campbell` ([`campbell`]); every picture is written with
//! [`svg`].

pub mod campbell;
pub mod chart;
pub mod diagnosis;
mod plots;
pub mod svg;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use num_complex::Complex64;

use crate::monitor::event::{Event, Level};
use crate::sample::{Phasor, Sample, StampNs};

/// Most trend points kept per probe.
pub const MAX_POINTS: usize = 4000;
/// Most events listed per machine in `index.html`.
pub const MAX_LISTED_EVENTS: usize = 500;

impl From<&crate::monitor::ProbeFit> for FitCurve {
    /// The report's overlay from the Monitor's fit of one probe.
    fn from(f: &crate::monitor::ProbeFit) -> Self {
        let c = |v: [f64; 2]| Complex64::new(v[0], v[1]);
        FitCurve {
            x_now: c(f.x_now_um_pp),
            velocity: c(f.velocity_um_pp_per_s),
            s: c(f.s_per_s),
            t0_ns: f.t0_ns,
            start_ns: f.start_ns,
        }
    }
}

/// One 1X sample as plotted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrendPoint {
    /// Sample time, ns since the epoch.
    pub stamp_ns: StampNs,
    /// 1X phasor, lead convention, um pp.
    pub x: Complex64,
    /// Speed, rpm.
    pub speed_rpm: f64,
}

/// A fitted spiral of one probe: `X(t) = x_now + v (exp(s (t - t0)) - 1) / s` over
/// `[start, t0]`, phasors in the lead convention (um pp), s in 1/s. With
/// `x0 = x_now - v/s` and `b = v/s` this is `X0 + B exp(s (t - t0))`; the form with `v`
/// also holds for a pure drift (`s -> 0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitCurve {
    /// Fitted vector at t0, um pp.
    pub x_now: Complex64,
    /// Fitted velocity at t0, um pp/s.
    pub velocity: Complex64,
    /// Exponent s = alpha + i (nu - Omega), 1/s.
    pub s: Complex64,
    /// Reference (newest) time of the fit, ns.
    pub t0_ns: StampNs,
    /// Oldest data in the fit, ns.
    pub start_ns: StampNs,
}

impl FitCurve {
    /// The fitted vector at time `t_ns`.
    pub fn at(&self, t_ns: StampNs) -> Complex64 {
        let dt = (t_ns - self.t0_ns) as f64 * 1e-9;
        let z = self.s * dt;
        // (exp(z) - 1)/s, with its series near s = 0 (drift).
        let factor = if z.norm() < 1e-6 {
            Complex64::new(dt, 0.0) * (1.0 + z / 2.0)
        } else {
            (z.exp() - 1.0) / self.s
        };
        self.x_now + self.velocity * factor
    }

    /// The spiral's centre X0 = x_now - v/s, when it is a spiral (not a drift).
    pub fn centre(&self) -> Option<Complex64> {
        (self.s.norm() > 1e-12).then(|| self.x_now - self.velocity / self.s)
    }
}

/// Trend of one probe, decimated.
#[derive(Debug, Clone, Default)]
pub struct ProbeTrend {
    points: Vec<TrendPoint>,
    stride: u64,
    seen: u64,
    fit: Option<FitCurve>,
}

impl ProbeTrend {
    fn push(&mut self, p: TrendPoint) {
        if self.stride == 0 {
            self.stride = 1;
        }
        if self.seen % self.stride == 0 {
            if self.points.len() >= MAX_POINTS {
                let mut i = 0;
                self.points.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
                if self.seen % self.stride != 0 {
                    self.seen += 1;
                    return;
                }
            }
            self.points.push(p);
        }
        self.seen += 1;
    }

    /// The kept points, in arrival order.
    pub fn points(&self) -> &[TrendPoint] {
        &self.points
    }

    /// Samples seen (before decimation).
    pub fn samples(&self) -> u64 {
        self.seen
    }
}

/// What the report shows of one machine.
#[derive(Debug, Clone, Default)]
pub struct MachineReport {
    /// Per probe.
    pub probes: BTreeMap<String, ProbeTrend>,
    /// Level after each level change, with its time (starts at normal).
    pub levels: Vec<(StampNs, Level)>,
    /// Events (the first [`MAX_LISTED_EVENTS`]).
    pub events: Vec<Event>,
    /// Events in all.
    pub event_count: u64,
    /// First and last sample time, ns.
    pub span_ns: Option<(StampNs, StampNs)>,
    /// Alert and danger amplitudes to draw, um pp.
    pub alert_danger_um_pp: Option<(f64, f64)>,
    /// The Monitor's status at the end of the replay (or now, live): the diagnosis
    /// block at the top of the page.
    pub status: Option<crate::monitor::MachineStatus>,
    /// The daemon's alarm summary (live report only: shelved, suppressed, out of
    /// service, the latest acknowledgement), shown under the diagnosis.
    pub alarms: Option<crate::alarm::Summary>,
}

/// Collects samples, events and fits during a replay, then writes the report.
#[derive(Debug, Clone, Default)]
pub struct ReportData {
    /// Per machine.
    pub machines: BTreeMap<String, MachineReport>,
}

impl ReportData {
    /// A new, empty collector.
    pub fn new() -> Self {
        Self::default()
    }

    /// One accepted sample.
    pub fn add_sample(&mut self, s: &Sample) {
        let Sample::Vector(v) = s else { return };
        let m = self.machines.entry(v.machine.clone()).or_default();
        m.span_ns = Some(match m.span_ns {
            None => (v.stamp_ns, v.stamp_ns),
            Some((a, b)) => (a.min(v.stamp_ns), b.max(v.stamp_ns)),
        });
        let p = match m.probes.get_mut(&v.probe) {
            Some(p) => p,
            None => m.probes.entry(v.probe.clone()).or_default(),
        };
        p.push(TrendPoint {
            stamp_ns: v.stamp_ns,
            x: Phasor::from_lag(v.amplitude_um_pp, v.phase_lag_deg).0,
            speed_rpm: v.speed_rpm,
        });
    }

    /// One event of the Monitor.
    pub fn add_event(&mut self, e: &Event) {
        let m = self.machines.entry(e.machine.clone()).or_default();
        if e.level != e.previous_level || m.levels.is_empty() {
            m.levels.push((e.stamp_ns, e.level));
        }
        m.event_count += 1;
        if m.events.len() < MAX_LISTED_EVENTS {
            m.events.push(e.clone());
        }
    }

    /// The latest fitted spiral of a probe.
    pub fn set_fit(&mut self, machine: &str, probe: &str, fit: FitCurve) {
        if let Some(p) = self
            .machines
            .get_mut(machine)
            .and_then(|m| m.probes.get_mut(probe))
        {
            p.fit = Some(fit);
        }
    }

    /// Alert and danger amplitudes of a machine, drawn as rings and lines.
    pub fn set_limits(&mut self, machine: &str, alert_um_pp: f64, danger_um_pp: f64) {
        if let Some(m) = self.machines.get_mut(machine) {
            m.alert_danger_um_pp = Some((alert_um_pp, danger_um_pp));
        }
    }

    /// The Monitor's status of a machine, shown as its diagnosis.
    pub fn set_status(&mut self, status: crate::monitor::MachineStatus) {
        let m = self.machines.entry(status.machine.clone()).or_default();
        m.status = Some(status);
    }

    /// Replaces a probe's trend (the daemon's live report draws the Monitor's history
    /// bins, not every sample).
    pub fn set_trend(&mut self, machine: &str, probe: &str, points: Vec<TrendPoint>) {
        let m = self.machines.entry(machine.to_string()).or_default();
        let t = m.probes.entry(probe.to_string()).or_default();
        t.seen = points.len() as u64;
        t.stride = 1;
        t.points = points;
        t.points.truncate(MAX_POINTS);
    }

    /// Writes the SVGs and `index.html` into `dir` (created if needed); returns the
    /// files written.
    pub fn write(&self, dir: &Path) -> std::io::Result<Vec<PathBuf>> {
        std::fs::create_dir_all(dir)?;
        let mut written = Vec::new();
        let mut html = String::new();
        html_head(&mut html, "spiralwatch replay report");
        html.push_str("<h1>spiralwatch replay report</h1>\n");
        if self.machines.is_empty() {
            html.push_str("<p>No samples were replayed.</p>\n");
        }
        let mut failed = None;
        for (name, m) in &self.machines {
            machine_section(&mut html, name, m, "Trace", &mut |file, alt, svg| {
                if let Err(e) = std::fs::write(dir.join(file), svg) {
                    failed.get_or_insert(e);
                }
                written.push(dir.join(file));
                format!("<img src=\"{file}\" alt=\"{}\">", svg::esc(alt))
            });
            if let Some(e) = failed.take() {
                return Err(e);
            }
        }
        html.push_str("</body></html>\n");
        std::fs::write(dir.join("index.html"), html)?;
        written.push(dir.join("index.html"));
        Ok(written)
    }

    /// One machine's report as a single HTML page with the SVGs inline (the daemon's
    /// live report: no files to fetch besides the page). None: no such machine.
    pub fn page(&self, machine: &str, title: &str) -> Option<String> {
        let m = self.machines.get(machine)?;
        let mut html = String::new();
        html_head(&mut html, title);
        let _ = writeln!(html, "<h1>{}</h1>", svg::esc(title));
        machine_section(&mut html, machine, m, "History", &mut |_, _, svg| svg);
        html.push_str("</body></html>\n");
        Some(html)
    }
}

/// The live report of one machine (the daemon's `report` queryable) as one HTML page;
/// see [`live_data`]. None when the Monitor does not know the machine.
pub fn live_page(
    monitor: &crate::monitor::Monitor,
    status: &crate::monitor::MachineStatus,
    levels: Vec<(StampNs, Level)>,
    events: Vec<Event>,
    event_count: u64,
) -> Option<String> {
    let (r, title) = live_data(monitor, status, levels, events, event_count);
    r.page(&status.machine, &title)
}

/// What the live report of one machine shows, and its title: the history bins the
/// Monitor's fit sees now, the fitted spirals, the alert and danger limits, the
/// diagnosis from `status`, and the recent `levels` changes and `events` the shell
/// kept (`event_count` in all).
pub fn live_data(
    monitor: &crate::monitor::Monitor,
    status: &crate::monitor::MachineStatus,
    levels: Vec<(StampNs, Level)>,
    events: Vec<Event>,
    event_count: u64,
) -> (ReportData, String) {
    let name = status.machine.as_str();
    let mut r = ReportData::new();
    let mut span: Option<(StampNs, StampNs)> = None;
    for t in monitor.trends(name) {
        let pts: Vec<TrendPoint> = t
            .bins
            .iter()
            .map(|b| TrendPoint {
                stamp_ns: b.stamp_ns,
                x: b.x_um_pp,
                speed_rpm: t.speed_rpm,
            })
            .collect();
        if let (Some(a), Some(b)) = (pts.first(), pts.last()) {
            span = Some(span.map_or((a.stamp_ns, b.stamp_ns), |(x, y)| {
                (x.min(a.stamp_ns), y.max(b.stamp_ns))
            }));
        }
        r.set_trend(name, &t.probe, pts);
    }
    for f in monitor.fits(name) {
        r.set_fit(name, &f.probe, FitCurve::from(&f));
    }
    let m = r.machines.entry(name.to_string()).or_default();
    m.span_ns = span;
    m.levels = levels;
    m.events = events;
    m.event_count = event_count;
    r.set_limits(name, status.alert_um_pp, status.danger_um_pp);
    r.set_status(status.clone());
    let title = format!(
        "spiralwatch live report: {name}, level {}",
        status.level.as_str()
    );
    (r, title)
}

/// The HTML of one machine: summary, level timeline, per-probe polar and APHT plots,
/// events. `image(file name, alt text, svg)` returns what stands for each picture.
fn machine_section(
    html: &mut String,
    name: &str,
    m: &MachineReport,
    span_word: &str,
    image: &mut dyn FnMut(&str, &str, String) -> String,
) {
    let stem = file_stem(name);
    let highest = m.levels.iter().map(|l| l.1).max().unwrap_or(Level::Normal);
    let _ = write!(
        html,
        "<section><h2 id=\"machine-{stem}\">Machine {}</h2>\n<p>Highest level: <b class=\"{}\">{}</b>; {} events; {} probes.",
        svg::esc(name),
        highest.as_str(),
        highest.as_str(),
        m.event_count,
        m.probes.len()
    );
    if let Some((a, b)) = m.span_ns {
        let _ = write!(
            html,
            " {span_word} from {} to {} ({:.2} h).",
            plots::utc(a),
            plots::utc(b),
            (b - a) as f64 / 3.6e12
        );
    }
    html.push_str("</p>\n");
    if let Some(st) = &m.status {
        html.push_str(&diagnosis::html(st));
    }
    if let Some(a) = &m.alarms {
        let _ = writeln!(html, "<p class=\"alarms\">{}</p>", svg::esc(&a.sentence()));
    }
    let tl = image(
        &format!("{stem}_levels.svg"),
        &format!("level timeline of {name}"),
        plots::timeline(name, m),
    );
    let _ = writeln!(html, "<h3>Level timeline</h3>\n{tl}");
    let order = probe_order(m);
    let anchor = |probe: &str| format!("probe-{stem}-{}", file_stem(probe));
    events_table(html, m, &stem, &anchor);
    if m.probes.is_empty() {
        html.push_str("<p>No 1X history to draw: no samples yet, the machine is stopped, or a new steady segment has just begun.</p>\n");
    } else {
        // The probes, strongest spiral first, each a link to its plots.
        let _ = write!(
            html,
            "<h3 id=\"probes-{stem}\">Probes</h3>\n<p class=\"nav\">Strongest spiral first:"
        );
        for (probe, _) in &order {
            let _ = write!(
                html,
                " <a href=\"#{}\">{}</a>",
                anchor(probe),
                svg::esc(probe)
            );
        }
        html.push_str("</p>\n");
    }
    for (probe, trend) in order {
        let ps = format!("{stem}_{}", file_stem(probe));
        let polar = image(
            &format!("{ps}_polar.svg"),
            &format!("polar plot of {probe}"),
            plots::polar(name, probe, m, trend),
        );
        let apht = image(
            &format!("{ps}_apht.svg"),
            &format!("APHT plot of {probe}"),
            plots::apht(name, probe, m, trend),
        );
        let _ = writeln!(
            html,
            "<h3 id=\"{id}\">Probe {p} <a class=\"up\" href=\"#machine-{stem}\">(top)</a></h3>\n<div class=\"row\">{polar}{apht}</div>",
            id = anchor(probe),
            p = svg::esc(probe)
        );
    }
    html.push_str("</section>\n");
}

/// The events of a machine, newest last, in a scrolling box: time, level, kind, the
/// probes the event concerns (each a link to its plots) and the message.
fn events_table(html: &mut String, m: &MachineReport, stem: &str, anchor: &dyn Fn(&str) -> String) {
    let _ = writeln!(html, "<h3 id=\"events-{stem}\">Events</h3>");
    if m.events.is_empty() {
        html.push_str("<p>No events.</p>\n");
        return;
    }
    html.push_str("<div class=\"events\"><table><tr><th>time (UTC)</th><th>level</th><th>kind</th><th>probes</th><th>message</th></tr>\n");
    for e in &m.events {
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td class=\"{}\">{} &larr; {}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            plots::utc(e.stamp_ns),
            e.level.as_str(),
            e.level.as_str(),
            e.previous_level.as_str(),
            svg::esc(e.kind.as_str()),
            probes_cell(&e.probes, m, stem, anchor),
            svg::esc(&e.message)
        );
    }
    html.push_str("</table></div>\n");
    if m.event_count > m.events.len() as u64 {
        let _ = writeln!(
            html,
            "<p>{} more events not listed (see the JSON-lines output).</p>",
            m.event_count - m.events.len() as u64
        );
    }
}

/// The probes cell of an event: a link to each probe it names that has plots, or, for
/// a finding that rests on (nearly) every probe of the machine (a spiral is one
/// exponent shared by all probes), "all N probes" with the few it leaves out.
fn probes_cell(
    probes: &[String],
    m: &MachineReport,
    stem: &str,
    anchor: &dyn Fn(&str) -> String,
) -> String {
    let link = |p: &str| {
        if m.probes.contains_key(p) {
            format!("<a href=\"#{}\">{}</a>", anchor(p), svg::esc(p))
        } else {
            svg::esc(p)
        }
    };
    let missing: Vec<&String> = m.probes.keys().filter(|k| !probes.contains(k)).collect();
    let named = probes.iter().filter(|p| m.probes.contains_key(*p)).count();
    if probes.len() > 3 && named == probes.len() && missing.len() <= 2 {
        let all = format!(
            "<a href=\"#probes-{stem}\">all {} probes</a>",
            m.probes.len()
        );
        if missing.is_empty() {
            return all;
        }
        let but: Vec<String> = missing.iter().map(|p| link(p)).collect();
        return format!("{} of {all} (not {})", probes.len(), but.join(", "));
    }
    probes
        .iter()
        .map(|p| link(p))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Probes with a fitted spiral by the size of its radius |B| (strongest first: where
/// the bow shows most), then the others in id order.
fn probe_order(m: &MachineReport) -> Vec<(&String, &ProbeTrend)> {
    let radius = |t: &ProbeTrend| {
        t.fit
            .and_then(|f| f.centre().map(|c| (f.x_now - c).norm()))
            .filter(|r| r.is_finite())
    };
    let mut v: Vec<(&String, &ProbeTrend, Option<f64>)> =
        m.probes.iter().map(|(k, t)| (k, t, radius(t))).collect();
    v.sort_by(|a, b| match (a.2, b.2) {
        (Some(x), Some(y)) => y.total_cmp(&x).then(a.0.cmp(b.0)),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => a.0.cmp(b.0),
    });
    v.into_iter().map(|(k, t, _)| (k, t)).collect()
}

/// A file-name-safe form of an id.
fn file_stem(id: &str) -> String {
    id.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Starts a page: doctype, `title`, the style sheet, the body.
fn html_head(html: &mut String, title: &str) {
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title>\n{STYLE}",
        svg::esc(title)
    );
}

const STYLE: &str = r#"<style>
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 1.5em; color: #222; }
.row { display: flex; flex-wrap: wrap; gap: 12px; align-items: flex-start; }
img { border: 1px solid #ddd; }
table { border-collapse: collapse; font-size: 12px; }
td, th { border: 1px solid #ccc; padding: 2px 6px; text-align: left; }
.diagnosis { border: 2px solid #999; padding: 0 1em 0.6em; margin-bottom: 1em; max-width: 60em; }
.diagnosis li { margin: 0.2em 0; }
tr.best td { font-weight: bold; background: #f4f4f4; }
.normal { color: #2a7a2a; } .watch { color: #9a8a00; } .warning { color: #d06000; } .alarm { color: #c00000; }
.events { max-height: 22em; overflow-y: auto; border: 1px solid #ddd; display: inline-block; max-width: 100%; }
.nav a, a.up { margin-right: 0.5em; } a.up { font-size: 12px; font-weight: normal; }
</style></head><body>
"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trend_is_decimated_to_a_bound_and_keeps_the_span() {
        let mut t = ProbeTrend::default();
        for i in 0..100_000 {
            t.push(TrendPoint {
                stamp_ns: i,
                x: Complex64::new(1.0, 0.0),
                speed_rpm: 3000.0,
            });
        }
        assert!(t.points().len() <= MAX_POINTS);
        assert!(t.points().len() > MAX_POINTS / 4);
        assert_eq!(t.points()[0].stamp_ns, 0);
        assert!(t.points().last().unwrap().stamp_ns > 90_000);
        assert!(t.points().windows(2).all(|w| w[0].stamp_ns < w[1].stamp_ns));
        assert_eq!(t.samples(), 100_000);
    }

    #[test]
    fn live_page_is_self_contained_and_says_when_there_is_nothing_to_draw() {
        let mut r = ReportData::new();
        r.machines.insert("tg2".into(), MachineReport::default());
        let empty = r.page("tg2", "live").unwrap();
        assert!(empty.contains("No 1X history to draw"));
        assert!(r.page("tg3", "live").is_none());
        let pts = (0..50)
            .map(|i| TrendPoint {
                stamp_ns: i * 60_000_000_000,
                x: Complex64::from_polar(40.0, i as f64 * 0.05),
                speed_rpm: 3000.0,
            })
            .collect();
        r.set_trend("tg2", "B1X", pts);
        let page = r.page("tg2", "live").unwrap();
        assert!(!page.contains("No 1X history to draw"));
        assert!(!page.contains("<img"), "pictures are inline");
        assert_eq!(page.matches("<svg").count(), 3, "timeline, polar, APHT");
        assert_eq!(r.machines["tg2"].probes["B1X"].samples(), 50);
    }

    #[test]
    fn fit_curve_is_the_spiral_formula() {
        let s = Complex64::new(1e-4, -8.7e-4);
        let x0 = Complex64::new(20.0, -10.0);
        let b = Complex64::new(5.0, 3.0);
        let f = FitCurve {
            x_now: x0 + b,
            velocity: b * s,
            s,
            t0_ns: 1_000_000_000_000,
            start_ns: 0,
        };
        let t = 400_000_000_000i64;
        let want = x0 + b * (s * ((t - f.t0_ns) as f64 * 1e-9)).exp();
        assert!((f.at(t) - want).norm() < 1e-9);
        assert!((f.centre().unwrap() - x0).norm() < 1e-9);
    }
}
