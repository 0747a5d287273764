//! Monitor events on the wire: the warning JSON of INTERFACES.md, or the ROS 2 message
//! `spiral_msgs/msg/SpiralWarning` in CDR (optional JSON values become NaN, `""` or
//! `has_measured = false`; `event_json` keeps the complete event).

use super::cdr::{CdrReader, CdrWriter};
use super::payload::{Encoding, split_stamp};
use crate::monitor::event::Event;

/// Encodes one event: the JSON object (one line), or the CDR `SpiralWarning`.
pub fn encode_event(e: &Event, enc: Encoding) -> Vec<u8> {
    let json = serde_json::to_vec(e).expect("events serialise to JSON");
    match enc {
        Encoding::Json => json,
        Encoding::Cdr => {
            let mut w = CdrWriter::new(256 + json.len());
            let (sec, nanosec) = split_stamp(e.stamp_ns);
            w.i32(sec);
            w.u32(nanosec);
            w.string(&e.machine);
            w.string(e.level.as_str());
            w.string(e.previous_level.as_str());
            w.string(match e.kind {
                crate::monitor::event::EventKind::Spiral => "spiral",
                crate::monitor::event::EventKind::ModelAdvisory => "model_advisory",
                crate::monitor::event::EventKind::DataQuality => "data_quality",
            });
            w.u32(e.probes.len() as u32);
            for p in &e.probes {
                w.string(p);
            }
            let m = e.measured.as_ref();
            w.bool(m.is_some());
            w.f64(m.map_or(f64::NAN, |m| m.growth_rate_per_s));
            let ci = m.map_or([f64::NAN; 2], |m| m.growth_rate_ci95);
            w.f64(ci[0]);
            w.f64(ci[1]);
            w.f64(m.and_then(|m| m.spiral_period_s).unwrap_or(f64::NAN));
            w.string(m.and_then(|m| m.direction).map_or("", |d| d.as_str()));
            w.f64(m.map_or(f64::NAN, |m| m.amplitude_um_pp));
            w.f64(m.map_or(f64::NAN, |m| m.fit_window_s));
            w.u32(m.map_or(0, |m| m.samples.min(u32::MAX as usize) as u32));
            w.u32(e.predicted.len() as u32);
            for p in &e.predicted {
                w.string(&p.hot_spot);
                w.f64(p.alpha_per_s);
                w.f64(p.spiral_period_s);
                w.string(p.direction.as_str());
                w.f64(p.speed_rpm);
                w.f64(p.oil_inlet_temperature_c.unwrap_or(f64::NAN));
            }
            w.f64(e.time_to_danger_s.unwrap_or(f64::NAN));
            w.string(&e.message);
            w.string(std::str::from_utf8(&json).expect("serde_json writes UTF-8"));
            w.finish()
        }
    }
}

/// Why a CDR `SpiralWarning` could not be decoded: one sentence naming the field.
#[derive(Debug, thiserror::Error)]
pub enum WarningDecodeError {
    /// A field cannot be read (truncated, misaligned, not UTF-8, ...).
    #[error("SpiralWarning {0}")]
    Field(#[from] super::cdr::CdrError),
    /// A sequence claims more entries than the message has bytes.
    #[error("SpiralWarning field {field} claims {count} entries")]
    Count {
        /// The sequence field.
        field: &'static str,
        /// The claimed length.
        count: u32,
    },
    /// `event_json` does not hold an event.
    #[error("SpiralWarning field event_json is not an event: {0}")]
    Json(#[source] serde_json::Error),
    /// The structured fields (machine, level, stamp) disagree with `event_json`.
    #[error("SpiralWarning fields disagree with its event_json")]
    Disagree,
}

/// Decodes a CDR `SpiralWarning`, walking every field (so a layout error shows), and
/// returns the event from its `event_json`, checked against the structured fields.
pub fn decode_event_cdr(bytes: &[u8]) -> Result<Event, WarningDecodeError> {
    let mut r = CdrReader::new(bytes)?;
    let sec = r.i32("stamp.sec")?;
    let nanosec = r.u32("stamp.nanosec")?;
    let machine = r.string("machine")?.to_string();
    let level = r.string("level")?.to_string();
    r.string("previous_level")?;
    r.string("kind")?;
    let n = r.u32("probes")?;
    if n as usize > bytes.len() {
        return Err(WarningDecodeError::Count {
            field: "probes",
            count: n,
        });
    }
    for _ in 0..n {
        r.string("probes")?;
    }
    // bool has_measured is one byte; the next f64 realigns.
    r.u8("has_measured")?;
    for f in [
        "growth_rate_per_s",
        "growth_rate_ci95",
        "growth_rate_ci95",
        "spiral_period_s",
    ] {
        r.f64(f)?;
    }
    r.string("direction")?;
    r.f64("amplitude_um_pp")?;
    r.f64("fit_window_s")?;
    r.u32("samples")?;
    let n = r.u32("predicted")?;
    if n as usize > bytes.len() {
        return Err(WarningDecodeError::Count {
            field: "predicted",
            count: n,
        });
    }
    for _ in 0..n {
        r.string("predicted.hot_spot")?;
        r.f64("predicted.alpha_per_s")?;
        r.f64("predicted.spiral_period_s")?;
        r.string("predicted.direction")?;
        r.f64("predicted.speed_rpm")?;
        r.f64("predicted.oil_inlet_temperature_c")?;
    }
    r.f64("time_to_danger_s")?;
    r.string("message")?;
    let json = r.string("event_json")?;
    let ev: Event = serde_json::from_str(json).map_err(WarningDecodeError::Json)?;
    let stamp = i64::from(sec) * 1_000_000_000 + i64::from(nanosec);
    if ev.machine != machine || ev.level.as_str() != level || ev.stamp_ns != stamp {
        return Err(WarningDecodeError::Disagree);
    }
    Ok(ev)
}
