//! The CDR form of the input messages: the ROS 2 `spiral_msgs` message, little endian,
//! behind the 4-byte encapsulation header, with its stamp as `builtin_interfaces/Time`
//! (int32 seconds, uint32 nanoseconds). Field order is the schema's (`io::schema`).

use super::MessageKind;
use super::error::{DecodeError, DecodeErrorKind};
use crate::io::cdr::{CdrReader, CdrWriter};
use crate::sample::{OilState, Sample, StampNs, Vector1X};

/// Reads one message of `kind` (not yet validated: the caller checks the limits).
pub(super) fn decode(kind: MessageKind, bytes: &[u8]) -> Result<Sample, DecodeError> {
    let mut r = CdrReader::new(bytes).map_err(|e| DecodeError::from_cdr(kind, e))?;
    let cdr = |e| DecodeError::from_cdr(kind, e);
    let sec = r.i32("stamp.sec").map_err(cdr)?;
    let nanosec = r.u32("stamp.nanosec").map_err(cdr)?;
    if nanosec >= 1_000_000_000 {
        return Err(DecodeError::new(
            DecodeErrorKind::OutOfRange,
            kind,
            Some("stamp.nanosec"),
            format!("is {nanosec}, not below 1000000000"),
        ));
    }
    let stamp_ns = i64::from(sec) * 1_000_000_000 + i64::from(nanosec);
    let machine = r.string("machine").map_err(cdr)?;
    let id = r
        .string(match kind {
            MessageKind::Vector1X => "probe",
            MessageKind::OilState => "bearing",
        })
        .map_err(cdr)?;
    let with_ctx = |mut e: DecodeError| {
        e.stamp_ns = Some(stamp_ns);
        e.machine = Some(machine.to_string());
        e.source_id = Some(id.to_string());
        e
    };
    Ok(match kind {
        MessageKind::Vector1X => {
            let speed_rpm = r.f64("speed_rpm").map_err(cdr).map_err(with_ctx)?;
            let amplitude_um_pp = r.f64("amplitude_um_pp").map_err(cdr).map_err(with_ctx)?;
            let phase_lag_deg = r.f64("phase_lag_deg").map_err(cdr).map_err(with_ctx)?;
            Sample::Vector(Vector1X {
                stamp_ns,
                machine: machine.to_string(),
                probe: id.to_string(),
                speed_rpm,
                amplitude_um_pp,
                phase_lag_deg,
            })
        }
        MessageKind::OilState => {
            let inlet_temperature_c = r
                .f64("inlet_temperature_c")
                .map_err(cdr)
                .map_err(with_ctx)?;
            let flow_l_min = r.f64("flow_l_min").map_err(cdr).map_err(with_ctx)?;
            Sample::Oil(OilState {
                stamp_ns,
                machine: machine.to_string(),
                bearing: id.to_string(),
                inlet_temperature_c,
                flow_l_min,
            })
        }
    })
}

/// Writes one sample as its ROS 2 message. Stamps outside the `builtin_interfaces/Time`
/// range saturate ([`split_stamp`]).
pub(super) fn encode(sample: &Sample) -> Vec<u8> {
    let (sec, nanosec) = split_stamp(sample.stamp_ns());
    match sample {
        Sample::Vector(v) => {
            let mut w = CdrWriter::new(48 + v.machine.len() + v.probe.len());
            w.i32(sec);
            w.u32(nanosec);
            w.string(&v.machine);
            w.string(&v.probe);
            w.f64(v.speed_rpm);
            w.f64(v.amplitude_um_pp);
            w.f64(v.phase_lag_deg);
            w.finish()
        }
        Sample::Oil(o) => {
            let mut w = CdrWriter::new(40 + o.machine.len() + o.bearing.len());
            w.i32(sec);
            w.u32(nanosec);
            w.string(&o.machine);
            w.string(&o.bearing);
            w.f64(o.inlet_temperature_c);
            w.f64(o.flow_l_min);
            w.finish()
        }
    }
}

/// Splits ns since the epoch into `builtin_interfaces/Time` (sec, nanosec), saturating
/// at the int32 range.
pub fn split_stamp(stamp_ns: StampNs) -> (i32, u32) {
    let sec = stamp_ns.div_euclid(1_000_000_000);
    let nanosec = stamp_ns.rem_euclid(1_000_000_000) as u32;
    if sec > i64::from(i32::MAX) {
        (i32::MAX, 999_999_999)
    } else if sec < i64::from(i32::MIN) {
        (i32::MIN, 0)
    } else {
        (sec as i32, nanosec)
    }
}

/// Whether a stamp fits `builtin_interfaces/Time` exactly.
pub fn stamp_fits_ros_time(stamp_ns: StampNs) -> bool {
    let sec = stamp_ns.div_euclid(1_000_000_000);
    (i64::from(i32::MIN)..=i64::from(i32::MAX)).contains(&sec)
}
