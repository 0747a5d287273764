//! Output for people on a terminal: events as one line each and machine status as a
//! table. Both read the JSON the commands print for programs (the events of `replay`,
//! the status of `status`), so the terminal form can never say something the JSON does
//! not; piped output, or `--json`, stays the JSON lines byte for byte.

use std::fmt::Write as _;
use std::io::Write;

use serde_json::Value;

use super::progress::Progress;

/// UTC time of a stamp in ns, to the second (`2026-03-01 06:05:00`).
pub fn utc(ns: i64) -> String {
    chrono::DateTime::from_timestamp(ns.div_euclid(1_000_000_000), 0)
        .map(|d| d.format("%Y-%m-%d %H:%M:%S").to_string())
        .unwrap_or_else(|| format!("{ns} ns"))
}

/// A duration for people: seconds below 2 min, minutes below 2 h, hours above (the
/// page's [`duration`](crate::report::diagnosis::duration)); `-` when there is none.
pub fn duration(s: f64) -> String {
    if s.is_finite() {
        crate::report::diagnosis::duration(s)
    } else {
        "-".into()
    }
}

fn words(key: &str) -> String {
    key.replace('_', " ")
}

/// One event as one line: time, machine, level, kind, the message.
pub fn event_line(e: &Value) -> String {
    let time = e["stamp_ns"]
        .as_i64()
        .map(utc)
        .unwrap_or_else(|| "-".into());
    let level = e["level"].as_str().unwrap_or("?");
    let prev = e["previous_level"].as_str().unwrap_or(level);
    let level = if prev != level {
        format!("{level} (was {prev})")
    } else {
        level.to_string()
    };
    format!(
        "{time}  {}  {level:<20}  {:<14}  {}",
        e["machine"].as_str().unwrap_or("?"),
        e["kind"].as_str().unwrap_or("?"),
        e["message"].as_str().unwrap_or("")
    )
}

/// What the Monitor sees on a machine: the trend and the measured spiral.
fn seen(st: &Value) -> String {
    let trend = st["trend"].as_str().map(words).unwrap_or_default();
    let m = &st["measured"];
    if m.is_null() {
        return if trend.is_empty() { "-".into() } else { trend };
    }
    let mut s = trend;
    if let Some(g) = m["growth_rate_per_s"].as_f64() {
        let _ = write!(s, ", growth {g:.2e} 1/s");
    }
    match (m["spiral_period_s"].as_f64(), m["direction"].as_str()) {
        (Some(p), Some(d)) => {
            let _ = write!(s, ", period {} {}", duration(p), words(d));
        }
        _ => s.push_str(", no rotation"),
    }
    if let Some(a) = m["amplitude_um_pp"].as_f64() {
        let _ = write!(s, ", {a:.0} um pp");
    }
    if st["finding_current"] == false {
        s.push_str(" (previous segment)");
    }
    s
}

/// Where the spiral is: the best candidate and its match score, or why none.
fn place(st: &Value) -> String {
    if let Some(b) = st["best_candidate"].as_str() {
        let score = st["ranking"]
            .as_array()
            .and_then(|r| r.iter().find(|c| c["hot_spot"] == b))
            .and_then(|c| c["match_score"].as_f64());
        return match score {
            Some(x) => format!("{b} (match {x:.2})"),
            None => b.to_string(),
        };
    }
    if let Some(top) = st["ranking"].as_array().and_then(|r| r.first()) {
        return format!(
            "no candidate matches (best {} at {:.2})",
            top["hot_spot"].as_str().unwrap_or("?"),
            top["match_score"].as_f64().unwrap_or(f64::NAN)
        );
    }
    if st["model_free"] == true {
        "model-free".into()
    } else {
        "-".into()
    }
}

/// How close to danger: the time to the danger amplitude and the stability margin, or
/// the amplitude against the alert limit.
fn closeness(st: &Value) -> String {
    let mut parts = Vec::new();
    if let Some(t) = st["time_to_danger_s"].as_f64() {
        parts.push(format!(
            "danger {:.0} um pp in {}",
            st["danger_um_pp"].as_f64().unwrap_or(f64::NAN),
            duration(t)
        ));
    }
    if let Some(m) = st["identified"]["margin"].as_f64() {
        parts.push(format!("margin {:+.0}%", 100.0 * m));
    }
    if parts.is_empty()
        && let (Some(a), Some(alert)) = (
            st["measured"]["amplitude_um_pp"].as_f64(),
            st["alert_um_pp"].as_f64(),
        )
    {
        parts.push(format!("{a:.0} of {alert:.0} um pp alert"));
    }
    if parts.is_empty() {
        "-".into()
    } else {
        parts.join(", ")
    }
}

/// The machine state and since when (the time the level's evidence rests on).
fn state_since(st: &Value) -> String {
    let state = st["machine_state"].as_str().map(words).unwrap_or_default();
    match st["machine_state_since_ns"].as_i64() {
        Some(t) => format!("{state} since {}", utc(t)),
        None if state.is_empty() => "-".into(),
        None => state,
    }
}

/// Machine status (the status JSON, one object per machine) as a table: machine,
/// level, machine state and since when, what is seen, where, how close.
pub fn status_table(statuses: &[Value]) -> String {
    let head = ["MACHINE", "LEVEL", "STATE", "SEEN", "WHERE", "HOW CLOSE"];
    let rows: Vec<[String; 6]> = statuses
        .iter()
        .map(|st| {
            let mut level = st["level"].as_str().unwrap_or("?").to_string();
            if st["acknowledged"] == true {
                level.push_str(" (ack)");
            }
            [
                st["machine"].as_str().unwrap_or("?").to_string(),
                level,
                state_since(st),
                seen(st),
                place(st),
                closeness(st),
            ]
        })
        .collect();
    let mut width = head.map(str::len);
    for r in &rows {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let mut out = String::new();
    let mut line = |cells: &[&str]| {
        let mut l = String::new();
        for (k, (c, w)) in cells.iter().zip(width).enumerate() {
            if k + 1 == cells.len() {
                l.push_str(c);
            } else {
                let _ = write!(l, "{c:<w$}  ");
            }
        }
        out.push_str(l.trim_end());
        out.push('\n');
    };
    line(&head);
    for r in &rows {
        line(&r.each_ref().map(String::as_str));
    }
    out
}

/// A writer that takes JSON lines (the events) and writes them as [`event_line`]s,
/// with the progress bar taken off the terminal while it writes. A line that is not
/// JSON is written as it came.
pub struct EventLines<W: Write> {
    out: W,
    pending: Vec<u8>,
    progress: Progress,
}

impl<W: Write> EventLines<W> {
    /// Event lines to `out`, around `progress`.
    pub fn new(out: W, progress: Progress) -> Self {
        EventLines {
            out,
            pending: Vec::new(),
            progress,
        }
    }

    fn line(&mut self, raw: &[u8]) -> std::io::Result<()> {
        let text = match serde_json::from_slice::<Value>(raw) {
            Ok(v) => event_line(&v),
            Err(_) => String::from_utf8_lossy(raw).into_owned(),
        };
        let out = &mut self.out;
        self.progress.suspend(|| {
            writeln!(out, "{text}")?;
            out.flush()
        })
    }
}

impl<W: Write> Write for EventLines<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.pending.extend_from_slice(buf);
        while let Some(n) = self.pending.iter().position(|b| *b == b'\n') {
            let raw: Vec<u8> = self.pending.drain(..=n).collect();
            self.line(&raw[..n])?;
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if !self.pending.is_empty() {
            let raw = std::mem::take(&mut self.pending);
            self.line(&raw)?;
        }
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    #[test]
    fn an_event_is_one_line_with_time_machine_level_kind_and_message() {
        let e = json!({"stamp_ns": 1_772_345_940_000_000_000i64, "machine": "tg1",
            "level": "warning", "previous_level": "watch", "kind": "spiral",
            "message": "Warning on tg1: increasing spiral."});
        assert_eq!(
            event_line(&e),
            "2026-03-01 06:19:00  tg1  warning (was watch)   spiral          Warning on tg1: increasing spiral."
        );
    }

    #[test]
    fn the_status_table_says_what_where_and_how_close() {
        let st = json!({"machine": "tg1", "level": "alarm", "acknowledged": true,
            "machine_state": "at_speed", "machine_state_since_ns": 1_772_344_800_000_000_000i64,
            "trend": "increasing_spiral", "finding_current": true,
            "measured": {"growth_rate_per_s": 2.7e-4, "spiral_period_s": 5527.9,
                         "direction": "with_rotation", "amplitude_um_pp": 43.2},
            "best_candidate": "B8-journal",
            "ranking": [{"hot_spot": "B8-journal", "match_score": 0.97}],
            "identified": {"margin": -0.09}, "time_to_danger_s": 9724.0,
            "danger_um_pp": 240.0, "alert_um_pp": 120.0});
        let none = json!({"machine": "tg2", "level": "watch", "trend": "steady_rotating",
            "measured": null, "ranking": [{"hot_spot": "sliprings", "match_score": 0.0}],
            "best_candidate": null});
        let t = status_table(&[st, none]);
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 3, "{t}");
        assert!(lines[0].starts_with("MACHINE  LEVEL"), "{t}");
        assert!(lines[1].contains("alarm (ack)"), "{t}");
        assert!(
            lines[1].contains("at speed since 2026-03-01 06:00:00"),
            "{t}"
        );
        assert!(
            lines[1].contains(
                "increasing spiral, growth 2.70e-4 1/s, period 92 min with rotation, 43 um pp"
            ),
            "{t}"
        );
        assert!(lines[1].contains("B8-journal (match 0.97)"), "{t}");
        assert!(
            lines[1].ends_with("danger 240 um pp in 2.7 h, margin -9%"),
            "{t}"
        );
        assert!(
            lines[2].contains("no candidate matches (best sliprings at 0.00)"),
            "{t}"
        );
    }

    #[test]
    fn event_lines_turns_json_lines_into_lines_and_keeps_the_rest() {
        let mut out = Vec::new();
        {
            let mut w = EventLines::new(&mut out, Progress::hidden());
            let e = json!({"stamp_ns": 0, "machine": "m", "level": "normal",
                "previous_level": "normal", "kind": "data_quality", "message": "hi"});
            let text = format!("{e}\nnot json\n{e}");
            // In two pieces, the second line split in the middle.
            w.write_all(&text.as_bytes()[..20]).unwrap();
            w.write_all(&text.as_bytes()[20..]).unwrap();
            w.flush().unwrap();
        }
        let s = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(lines.len(), 3, "{s}");
        assert!(
            lines[0].starts_with("1970-01-01 00:00:00  m  normal"),
            "{s}"
        );
        assert!(lines[0].ends_with("data_quality    hi"), "{s}");
        assert_eq!(lines[1], "not json");
    }
}
