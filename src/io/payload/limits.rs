//! The credible limits of a sample (amplitudes, speeds, oil state, ids) and the one
//! check against them ([`validate`]), which every decoder path and the daemon's other
//! sources end in, so a value is refused with the same sentence wherever it came from.

use super::MessageKind;
use super::error::{DecodeError, DecodeErrorKind};
use crate::sample::Sample;

/// Largest credible 1X amplitude, um pp (0.1 m: far beyond any bearing clearance).
pub const MAX_AMPLITUDE_UM_PP: f64 = 1e5;
/// Largest credible shaft speed magnitude, rpm.
pub const MAX_SPEED_RPM: f64 = 1e5;
/// Credible oil inlet temperatures, degC.
pub const OIL_TEMPERATURE_RANGE_C: (f64, f64) = (-60.0, 300.0);
/// Largest credible oil flow, l/min.
pub const MAX_FLOW_L_MIN: f64 = 1e6;
/// Longest machine, probe or bearing id, bytes.
pub const MAX_ID_BYTES: usize = 128;

/// Checks one sample against the limits of this module and wraps its phase lag to
/// [0, 360) degrees. Every decoder path ends here; the daemon's other sources (ROS 2)
/// call it too.
pub fn validate(mut sample: Sample) -> Result<Sample, DecodeError> {
    check(&sample)?;
    if let Sample::Vector(v) = &mut sample {
        let w = v.phase_lag_deg.rem_euclid(360.0);
        // rem_euclid can round up to exactly 360 for tiny negative inputs.
        v.phase_lag_deg = if w >= 360.0 { 0.0 } else { w };
    }
    Ok(sample)
}

fn check(sample: &Sample) -> Result<(), DecodeError> {
    let (kind, stamp, machine, id, id_field) = match sample {
        Sample::Vector(v) => (
            MessageKind::Vector1X,
            v.stamp_ns,
            &v.machine,
            &v.probe,
            "probe",
        ),
        Sample::Oil(o) => (
            MessageKind::OilState,
            o.stamp_ns,
            &o.machine,
            &o.bearing,
            "bearing",
        ),
    };
    let ctx = |mut e: DecodeError| {
        e.stamp_ns = Some(stamp);
        if !machine.is_empty() {
            e.machine = Some(machine.clone());
        }
        if !id.is_empty() {
            e.source_id = Some(id.clone());
        }
        e
    };
    check_id(kind, "machine", machine).map_err(ctx)?;
    check_id(kind, id_field, id).map_err(ctx)?;
    match sample {
        Sample::Vector(v) => {
            finite(kind, "speed_rpm", v.speed_rpm).map_err(ctx)?;
            if v.speed_rpm.abs() > MAX_SPEED_RPM {
                return Err(ctx(range(
                    kind,
                    "speed_rpm",
                    format!(
                        "is {} rpm, beyond the credible +/-{MAX_SPEED_RPM} rpm",
                        v.speed_rpm
                    ),
                )));
            }
            finite(kind, "amplitude_um_pp", v.amplitude_um_pp).map_err(ctx)?;
            if !(0.0..=MAX_AMPLITUDE_UM_PP).contains(&v.amplitude_um_pp) {
                return Err(ctx(range(
                    kind,
                    "amplitude_um_pp",
                    format!(
                        "is {} um pp, outside 0 to {MAX_AMPLITUDE_UM_PP} um pp",
                        v.amplitude_um_pp
                    ),
                )));
            }
            finite(kind, "phase_lag_deg", v.phase_lag_deg).map_err(ctx)?;
        }
        Sample::Oil(o) => {
            finite(kind, "inlet_temperature_c", o.inlet_temperature_c).map_err(ctx)?;
            let (lo, hi) = OIL_TEMPERATURE_RANGE_C;
            if !(lo..=hi).contains(&o.inlet_temperature_c) {
                return Err(ctx(range(
                    kind,
                    "inlet_temperature_c",
                    format!(
                        "is {} degC, outside {lo} to {hi} degC",
                        o.inlet_temperature_c
                    ),
                )));
            }
            // NaN means "not measured"; infinities and negative flows are errors.
            if !o.flow_l_min.is_nan() && !(0.0..=MAX_FLOW_L_MIN).contains(&o.flow_l_min) {
                return Err(ctx(range(
                    kind,
                    "flow_l_min",
                    format!(
                        "is {} l/min, outside 0 to {MAX_FLOW_L_MIN} l/min (NaN or null when not measured)",
                        o.flow_l_min
                    ),
                )));
            }
        }
    }
    Ok(())
}

fn range(kind: MessageKind, field: &'static str, what: String) -> DecodeError {
    DecodeError::new(DecodeErrorKind::OutOfRange, kind, Some(field), what)
}

fn finite(kind: MessageKind, field: &'static str, v: f64) -> Result<(), DecodeError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(DecodeError::new(
            DecodeErrorKind::NonFinite,
            kind,
            Some(field),
            format!("is {v}, not a finite number"),
        ))
    }
}

/// Ids end up in Zenoh keys and file names: non-empty, at most [`MAX_ID_BYTES`], no
/// whitespace, control characters or key-expression specials (`/ * $ ? #`).
fn check_id(kind: MessageKind, field: &'static str, id: &str) -> Result<(), DecodeError> {
    let bad = |what: String| DecodeError::new(DecodeErrorKind::BadId, kind, Some(field), what);
    if id.is_empty() {
        return Err(bad("is empty".into()));
    }
    if id.len() > MAX_ID_BYTES {
        return Err(bad(format!(
            "is {} bytes long, more than {MAX_ID_BYTES}",
            id.len()
        )));
    }
    // The usual id is short ASCII: one pass over the bytes decides it.
    let plain = |b: &u8| b.is_ascii_graphic() && !matches!(b, b'/' | b'*' | b'$' | b'?' | b'#');
    if id.bytes().all(|b| plain(&b)) {
        return Ok(());
    }
    if let Some(c) = id
        .chars()
        .find(|c| c.is_whitespace() || c.is_control() || "/*$?#".contains(*c))
    {
        return Err(bad(format!("{id:?} contains {c:?}, not allowed in an id")));
    }
    Ok(())
}
