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

/// Decodes a CDR `SpiralWarning`, walking every field (so a layout error shows), and
/// returns the event from its `event_json`, checked against the structured fields.
pub fn decode_event_cdr(bytes: &[u8]) -> Result<Event, String> {
    let e = |e: super::cdr::CdrError| format!("SpiralWarning field {} {}", e.field, e.what);
    let mut r = CdrReader::new(bytes).map_err(e)?;
    let sec = r.i32("stamp.sec").map_err(e)?;
    let nanosec = r.u32("stamp.nanosec").map_err(e)?;
    let machine = r.string("machine").map_err(e)?.to_string();
    let level = r.string("level").map_err(e)?.to_string();
    r.string("previous_level").map_err(e)?;
    r.string("kind").map_err(e)?;
    let n = r.u32("probes").map_err(e)?;
    if n as usize > bytes.len() {
        return Err(format!("SpiralWarning field probes claims {n} entries"));
    }
    for _ in 0..n {
        r.string("probes").map_err(e)?;
    }
    // bool has_measured is one byte; the next f64 realigns.
    r.u8("has_measured").map_err(e)?;
    for f in [
        "growth_rate_per_s",
        "growth_rate_ci95",
        "growth_rate_ci95",
        "spiral_period_s",
    ] {
        r.f64(f).map_err(e)?;
    }
    r.string("direction").map_err(e)?;
    r.f64("amplitude_um_pp").map_err(e)?;
    r.f64("fit_window_s").map_err(e)?;
    r.u32("samples").map_err(e)?;
    let n = r.u32("predicted").map_err(e)?;
    if n as usize > bytes.len() {
        return Err(format!("SpiralWarning field predicted claims {n} entries"));
    }
    for _ in 0..n {
        r.string("predicted.hot_spot").map_err(e)?;
        r.f64("predicted.alpha_per_s").map_err(e)?;
        r.f64("predicted.spiral_period_s").map_err(e)?;
        r.string("predicted.direction").map_err(e)?;
        r.f64("predicted.speed_rpm").map_err(e)?;
        r.f64("predicted.oil_inlet_temperature_c").map_err(e)?;
    }
    r.f64("time_to_danger_s").map_err(e)?;
    r.string("message").map_err(e)?;
    let json = r.string("event_json").map_err(e)?;
    let ev: Event = serde_json::from_str(json)
        .map_err(|x| format!("SpiralWarning field event_json is not an event: {x}"))?;
    let stamp = i64::from(sec) * 1_000_000_000 + i64::from(nanosec);
    if ev.machine != machine || ev.level.as_str() != level || ev.stamp_ns != stamp {
        return Err("SpiralWarning fields disagree with its event_json".into());
    }
    Ok(ev)
}
