//! Historical CSV logs (INTERFACES.md): one row per 1X sample, columns
//! `timestamp,machine,probe,speed_rpm,amplitude_um_pp,phase_lag_deg` in any order (extra
//! columns ignored), `timestamp` in RFC 3339 or Unix seconds (fractions exact to the ns).
//! Bad rows are reported with their line number and reason and counted; the rest are
//! converted.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;

use super::payload::{self, Encoding};
use super::trace::{TraceError, TraceWriter};
use crate::sample::{Sample, StampNs, Vector1X};

/// Columns a log must have.
pub const COLUMNS: [&str; 6] = [
    "timestamp",
    "machine",
    "probe",
    "speed_rpm",
    "amplitude_um_pp",
    "phase_lag_deg",
];

/// A row that was not converted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BadRow {
    /// 1-based line number in the file.
    pub line: u64,
    /// Why, one clause naming the column and value.
    pub reason: String,
}

/// Outcome of an import.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ImportSummary {
    /// Data rows read (header excluded).
    pub rows: u64,
    /// Samples written.
    pub written: u64,
    /// Rows skipped, the first [`ImportSummary::MAX_LISTED`] of them listed.
    pub skipped: u64,
    /// Skipped rows by category (`bad_timestamp`, `out_of_range`, ...).
    pub skipped_by_reason: BTreeMap<String, u64>,
    /// The first skipped rows, with line and reason.
    pub bad_rows: Vec<BadRow>,
    /// Rows whose timestamp is earlier than the row before (kept; replay reorders).
    pub out_of_order: u64,
    /// First and last sample stamp written, ns since the epoch.
    pub first_stamp_ns: Option<StampNs>,
    /// See `first_stamp_ns`.
    pub last_stamp_ns: Option<StampNs>,
}

impl ImportSummary {
    /// Bad rows listed in full; the rest are only counted.
    pub const MAX_LISTED: usize = 100;
}

/// Why an import could not run at all.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The log cannot be read or its header lacks a column (bad input).
    #[error("{0}")]
    Input(String),
    /// The trace cannot be written.
    #[error(transparent)]
    Trace(TraceError),
}

/// Why a timestamp text is not a time: names the text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TimestampError {
    /// The cell is empty.
    #[error("timestamp is empty")]
    Empty,
    /// Neither digits with an optional fraction nor RFC 3339.
    #[error("timestamp {text:?} is neither Unix seconds nor RFC 3339 ({source})")]
    Unreadable {
        /// The text.
        text: String,
        /// Why RFC 3339 parsing failed.
        source: chrono::ParseError,
    },
    /// Not representable as i64 nanoseconds since 1970.
    #[error("timestamp {0:?} is outside the years 1677 to 2262")]
    OutOfRange(String),
    /// A non-zero digit beyond the ninth decimal.
    #[error("timestamp {0:?} has more than nanosecond precision")]
    TooPrecise(String),
}

/// Parses a timestamp: RFC 3339 (`2025-12-13T00:00:00.5Z`, offsets allowed) or Unix
/// seconds with an optional fraction (`1765584000.25`), exact to the nanosecond.
pub fn parse_timestamp(text: &str) -> Result<StampNs, TimestampError> {
    let t = text.trim();
    if t.is_empty() {
        return Err(TimestampError::Empty);
    }
    let (neg, body) = match t.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, t.strip_prefix('+').unwrap_or(t)),
    };
    let (int, frac) = body.split_once('.').unwrap_or((body, ""));
    let unix = !int.is_empty()
        && int.bytes().all(|b| b.is_ascii_digit())
        && frac.bytes().all(|b| b.is_ascii_digit());
    let bad = || TimestampError::OutOfRange(t.to_string());
    if !unix {
        let dt = chrono::DateTime::parse_from_rfc3339(t).map_err(|source| {
            TimestampError::Unreadable {
                text: t.to_string(),
                source,
            }
        })?;
        return dt.timestamp_nanos_opt().ok_or_else(bad);
    }
    if frac.len() > 9 && frac[9..].bytes().any(|b| b != b'0') {
        return Err(TimestampError::TooPrecise(t.to_string()));
    }
    let secs: i64 = int.parse().map_err(|_| bad())?;
    let mut ns_frac: i64 = 0;
    for (i, b) in frac.bytes().take(9).enumerate() {
        ns_frac += i64::from(b - b'0') * 10i64.pow(8 - i as u32);
    }
    let ns = secs
        .checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(ns_frac))
        .ok_or_else(bad)?;
    Ok(if neg { -ns } else { ns })
}

fn number(row: &csv::StringRecord, col: usize, name: &str) -> Result<f64, (String, String)> {
    let v = row.get(col).unwrap_or("").trim();
    v.parse::<f64>().map_err(|_| {
        (
            "not_a_number".to_string(),
            format!("{name} {v:?} is not a number"),
        )
    })
}

/// Converts `csv_path` to an MCAP trace at `out` in encoding `enc`.
pub fn import(csv_path: &Path, out: &Path, enc: Encoding) -> Result<ImportSummary, ImportError> {
    let name = csv_path.display();
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::Headers)
        .comment(Some(b'#'))
        .from_path(csv_path)
        .map_err(|e| ImportError::Input(format!("CSV log {name} cannot be read: {e}")))?;
    let headers = rdr
        .headers()
        .map_err(|e| ImportError::Input(format!("CSV log {name} has no readable header: {e}")))?
        .clone();
    let mut col = [0usize; 6];
    for (i, c) in COLUMNS.iter().enumerate() {
        col[i] = headers.iter().position(|h| h == *c).ok_or_else(|| {
            ImportError::Input(format!(
                "CSV log {name} has no column {c:?} (header is {:?}; needed: {})",
                headers.iter().collect::<Vec<_>>().join(","),
                COLUMNS.join(",")
            ))
        })?;
    }
    let mut w = TraceWriter::create(out, enc).map_err(ImportError::Trace)?;
    let mut sum = ImportSummary::default();
    let mut last: Option<StampNs> = None;
    let mut row = csv::StringRecord::new();
    loop {
        let line = rdr.position().line();
        match rdr.read_record(&mut row) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                // A broken line (bad UTF-8, unbalanced quote): count it and go on.
                sum.rows += 1;
                skip(&mut sum, line, "unreadable".into(), format!("{e}"));
                continue;
            }
        }
        let line = row.position().map_or(line, |p| p.line());
        sum.rows += 1;
        let parsed = (|| -> Result<Sample, (String, String)> {
            if row.len() < headers.len() {
                return Err((
                    "missing_columns".into(),
                    format!(
                        "has {} columns, the header has {}",
                        row.len(),
                        headers.len()
                    ),
                ));
            }
            let stamp_ns = parse_timestamp(row.get(col[0]).unwrap_or(""))
                .map_err(|e| ("bad_timestamp".to_string(), e.to_string()))?;
            let s = Sample::Vector(Vector1X {
                stamp_ns,
                machine: row.get(col[1]).unwrap_or("").trim().to_string(),
                probe: row.get(col[2]).unwrap_or("").trim().to_string(),
                speed_rpm: number(&row, col[3], "speed_rpm")?,
                amplitude_um_pp: number(&row, col[4], "amplitude_um_pp")?,
                phase_lag_deg: number(&row, col[5], "phase_lag_deg")?,
            });
            if !payload::stamp_fits_ros_time(stamp_ns) || stamp_ns < 0 {
                return Err((
                    "bad_timestamp".into(),
                    "timestamp is before 1970 or after 2038, outside what a trace can hold".into(),
                ));
            }
            payload::validate(s).map_err(|e| (e.kind.as_str().to_string(), e.reason()))
        })();
        match parsed {
            Ok(s) => {
                let t = s.stamp_ns();
                if last.is_some_and(|l| t < l) {
                    sum.out_of_order += 1;
                }
                last = Some(last.map_or(t, |l| l.max(t)));
                sum.first_stamp_ns.get_or_insert(t);
                sum.first_stamp_ns = sum.first_stamp_ns.map(|f| f.min(t));
                sum.last_stamp_ns = Some(sum.last_stamp_ns.map_or(t, |l| l.max(t)));
                w.write(&s).map_err(ImportError::Trace)?;
                sum.written += 1;
            }
            Err((kind, reason)) => skip(&mut sum, line, kind, reason),
        }
    }
    w.finish().map_err(ImportError::Trace)?;
    Ok(sum)
}

fn skip(sum: &mut ImportSummary, line: u64, kind: String, reason: String) {
    sum.skipped += 1;
    *sum.skipped_by_reason.entry(kind).or_insert(0) += 1;
    if sum.bad_rows.len() < ImportSummary::MAX_LISTED {
        sum.bad_rows.push(BadRow { line, reason });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timestamps_parse_exactly() {
        assert_eq!(
            parse_timestamp("1765584000").unwrap(),
            1_765_584_000_000_000_000
        );
        assert_eq!(
            parse_timestamp("1765584000.000000001").unwrap(),
            1_765_584_000_000_000_001
        );
        assert_eq!(
            parse_timestamp("1765584000.25").unwrap(),
            1_765_584_000_250_000_000
        );
        assert_eq!(
            parse_timestamp("2025-12-13T00:00:00.25Z").unwrap(),
            1_765_584_000_250_000_000
        );
        assert_eq!(
            parse_timestamp("2025-12-13T01:00:00+01:00").unwrap(),
            1_765_584_000_000_000_000
        );
        assert!(
            parse_timestamp("yesterday")
                .unwrap_err()
                .to_string()
                .contains("neither Unix seconds nor RFC 3339")
        );
        assert!(
            parse_timestamp("2025-13-01T00:00:00Z")
                .unwrap_err()
                .to_string()
                .contains("RFC 3339")
        );
        assert!(parse_timestamp("99999999999999").is_err());
        assert!(parse_timestamp("1.0000000001").is_err());
        assert!(parse_timestamp("").is_err());
    }
}
