//! The one decoder for input messages, whether they come as Zenoh payloads or as MCAP
//! messages: JSON (`stamp_ns` form, one object or an array batch) or CDR (the ROS 2
//! message with its 4-byte encapsulation header), validated here so every source rejects
//! the same things with the same sentence.
//!
//! By concept: the two wire forms ([`json_message`], [`cdr_message`]), the credible
//! limits every decoded sample is checked against ([`limits`]) and the error a rejected
//! payload gives ([`error`]); this file holds the encodings, the size check and the
//! dispatch. The public items are re-exported here (`io::payload::decode`, ...).

pub mod cdr_message;
pub mod error;
pub mod json_message;
pub mod limits;

pub use cdr_message::{split_stamp, stamp_fits_ros_time};
pub use error::{DecodeError, DecodeErrorKind};
pub use limits::{
    MAX_AMPLITUDE_UM_PP, MAX_FLOW_L_MIN, MAX_ID_BYTES, MAX_SPEED_RPM, OIL_TEMPERATURE_RANGE_C,
    validate,
};

use crate::sample::Sample;

/// Largest payload accepted, bytes (1 MiB): a batch of ~8000 JSON vectors. Bigger
/// payloads are rejected before parsing so a hostile publisher cannot make us allocate.
pub const MAX_PAYLOAD_BYTES: usize = 1 << 20;

/// How a payload is encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Encoding {
    /// UTF-8 JSON, the `stamp_ns` form of INTERFACES.md (Zenoh `application/json`,
    /// MCAP message encoding `json`).
    Json,
    /// CDR-encoded ROS 2 message with its encapsulation header (Zenoh
    /// `application/cdr`, MCAP message encoding `cdr`).
    Cdr,
}

impl Encoding {
    /// The MCAP message-encoding name (`"json"` or `"cdr"`).
    pub fn mcap_name(&self) -> &'static str {
        match self {
            Encoding::Json => "json",
            Encoding::Cdr => "cdr",
        }
    }
    /// The Zenoh encoding string (`application/json`, `application/cdr`).
    pub fn zenoh_name(&self) -> &'static str {
        match self {
            Encoding::Json => "application/json",
            Encoding::Cdr => "application/cdr",
        }
    }
    /// Parses `json`/`cdr` (also the MIME forms), case-insensitive.
    pub fn parse(s: &str) -> Option<Encoding> {
        match s.to_ascii_lowercase().as_str() {
            "json" | "application/json" | "text/json" => Some(Encoding::Json),
            "cdr" | "application/cdr" | "ros2" => Some(Encoding::Cdr),
            _ => None,
        }
    }
}

/// Which message a payload is expected to be (from its Zenoh key or MCAP topic).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MessageKind {
    /// `spiral_msgs/msg/Vector1X`.
    Vector1X,
    /// `spiral_msgs/msg/OilState`.
    OilState,
}

impl MessageKind {
    /// The message name used in error sentences and schema names (`Vector1X`).
    pub fn name(&self) -> &'static str {
        match self {
            MessageKind::Vector1X => "Vector1X",
            MessageKind::OilState => "OilState",
        }
    }
}

/// Decodes one payload strictly: all samples, or the first error.
///
/// JSON: one object or an array (batch) of objects of the expected `kind`. CDR: one
/// message. Every sample is validated (see [`validate`]); phase lags are wrapped to
/// [0, 360) degrees.
pub fn decode(kind: MessageKind, enc: Encoding, bytes: &[u8]) -> Result<Vec<Sample>, DecodeError> {
    let mut out = Vec::new();
    let mut first_err = None;
    decode_each(kind, enc, bytes, |r| match r {
        Ok(s) => out.push(s),
        Err(e) => {
            if first_err.is_none() {
                first_err = Some(e)
            }
        }
    });
    match first_err {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

/// Decodes one payload leniently: each sample of a JSON batch is passed to `sink` on its
/// own, so one bad value does not discard its valid neighbours. A payload that cannot be
/// parsed at all gives a single `Err`.
pub fn decode_each(
    kind: MessageKind,
    enc: Encoding,
    bytes: &[u8],
    mut sink: impl FnMut(Result<Sample, DecodeError>),
) {
    if bytes.len() > MAX_PAYLOAD_BYTES {
        sink(Err(DecodeError::new(
            DecodeErrorKind::TooLarge,
            kind,
            None,
            format!(
                "is {} bytes, larger than the {} byte limit",
                bytes.len(),
                MAX_PAYLOAD_BYTES
            ),
        )));
        return;
    }
    match enc {
        Encoding::Cdr => sink(cdr_message::decode(kind, bytes).and_then(validate)),
        Encoding::Json => json_message::decode(kind, bytes, &mut sink),
    }
}

/// Encodes one sample. JSON: the `stamp_ns` object of INTERFACES.md. CDR: the ROS 2
/// message, little endian, with the encapsulation header `00 01 00 00`. Stamps outside
/// the `builtin_interfaces/Time` range (int32 seconds, 1901..2038) saturate in CDR;
/// [`super::trace::TraceWriter`] rejects them instead.
pub fn encode(sample: &Sample, enc: Encoding) -> Vec<u8> {
    match enc {
        Encoding::Json => json_message::encode(sample),
        Encoding::Cdr => cdr_message::encode(sample),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sample::{OilState, Vector1X};

    fn v() -> Sample {
        Sample::Vector(Vector1X {
            stamp_ns: 1_765_584_000_123_456_789,
            machine: "tg1".into(),
            probe: "B8X".into(),
            speed_rpm: 3000.0,
            amplitude_um_pp: 48.2,
            phase_lag_deg: 131.5,
        })
    }

    #[test]
    fn cdr_layout_matches_ros2() {
        let b = encode(&v(), Encoding::Cdr);
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        // sec, nanosec, "tg1\0" (len 4), "B8X\0" (len 4), then f64 at body offset 24.
        assert_eq!(
            i32::from_le_bytes(b[4..8].try_into().unwrap()),
            1_765_584_000
        );
        assert_eq!(
            u32::from_le_bytes(b[8..12].try_into().unwrap()),
            123_456_789
        );
        assert_eq!(u32::from_le_bytes(b[12..16].try_into().unwrap()), 4);
        assert_eq!(&b[16..20], b"tg1\0");
        assert_eq!(&b[24..28], b"B8X\0");
        assert_eq!(f64::from_le_bytes(b[28..36].try_into().unwrap()), 3000.0);
        assert_eq!(b.len(), 4 + 48);
    }

    #[test]
    fn both_encodings_decode_to_the_same_sample() {
        for enc in [Encoding::Json, Encoding::Cdr] {
            let got = decode(MessageKind::Vector1X, enc, &encode(&v(), enc)).unwrap();
            assert_eq!(got, vec![v()], "{enc:?}");
        }
    }

    #[test]
    fn big_endian_and_cdr2_are_read() {
        // Big-endian XCDR1 by hand.
        let mut b = vec![0u8, 0, 0, 0];
        b.extend_from_slice(&1i32.to_be_bytes());
        b.extend_from_slice(&5u32.to_be_bytes());
        b.extend_from_slice(&2u32.to_be_bytes());
        b.extend_from_slice(b"m\0");
        b.extend_from_slice(&[0, 0]);
        b.extend_from_slice(&2u32.to_be_bytes());
        b.extend_from_slice(b"p\0");
        b.extend_from_slice(&[0, 0]); // align 8 from body offset 22
        for x in [3000.0f64, 10.0, -90.0] {
            b.extend_from_slice(&x.to_be_bytes());
        }
        let s = decode(MessageKind::Vector1X, Encoding::Cdr, &b).unwrap();
        let Sample::Vector(x) = &s[0] else { panic!() };
        assert_eq!(x.stamp_ns, 1_000_000_005);
        assert_eq!(x.phase_lag_deg, 270.0);
        // Plain CDR2 LE: doubles aligned to 4 only.
        let mut c = vec![0u8, 7, 0, 0];
        c.extend_from_slice(&1i32.to_le_bytes());
        c.extend_from_slice(&5u32.to_le_bytes());
        c.extend_from_slice(&2u32.to_le_bytes());
        c.extend_from_slice(b"m\0\0\0");
        c.extend_from_slice(&2u32.to_le_bytes());
        c.extend_from_slice(b"p\0\0\0");
        for x in [3000.0f64, 10.0, -90.0] {
            c.extend_from_slice(&x.to_le_bytes());
        }
        assert_eq!(decode(MessageKind::Vector1X, Encoding::Cdr, &c).unwrap(), s);
    }

    #[test]
    fn bad_values_name_the_field() {
        let mut s = v();
        if let Sample::Vector(x) = &mut s {
            x.amplitude_um_pp = -3.0;
        }
        let e = decode(
            MessageKind::Vector1X,
            Encoding::Cdr,
            &encode(&s, Encoding::Cdr),
        )
        .unwrap_err();
        assert_eq!(e.kind, DecodeErrorKind::OutOfRange);
        assert_eq!(e.machine.as_deref(), Some("tg1"));
        assert!(e.to_string().contains("amplitude_um_pp is -3"), "{e}");
        if let Sample::Vector(x) = &mut s {
            x.amplitude_um_pp = f64::NAN;
        }
        let e = decode(
            MessageKind::Vector1X,
            Encoding::Cdr,
            &encode(&s, Encoding::Cdr),
        )
        .unwrap_err();
        assert_eq!(e.kind, DecodeErrorKind::NonFinite);
        let e = decode(
            MessageKind::Vector1X,
            Encoding::Json,
            br#"{"stamp_ns":1,"machine":"tg1","probe":"","speed_rpm":1,"amplitude_um_pp":1,"phase_lag_deg":1}"#,
        )
        .unwrap_err();
        assert_eq!(e.to_string(), "Vector1X field probe is empty");
        // An id refused for a newline is named escaped: the sentence stays one line.
        let e = decode(
            MessageKind::Vector1X,
            Encoding::Json,
            br#"{"stamp_ns":1,"machine":"tg\n1","probe":"B8X","speed_rpm":1,"amplitude_um_pp":1,"phase_lag_deg":1}"#,
        )
        .unwrap_err();
        assert_eq!(e.kind, DecodeErrorKind::BadId);
        assert!(!e.to_string().contains('\n'), "{e}");
        let e = decode(MessageKind::Vector1X, Encoding::Json, br#"{"stamp_ns":1}"#).unwrap_err();
        assert_eq!(e.to_string(), "Vector1X field machine is missing");
        let e = decode(MessageKind::Vector1X, Encoding::Cdr, &[0, 1, 0, 0, 1]).unwrap_err();
        assert!(e.to_string().contains("stamp.sec is cut off"), "{e}");
        let big = vec![b' '; MAX_PAYLOAD_BYTES + 1];
        let e = decode(MessageKind::Vector1X, Encoding::Json, &big).unwrap_err();
        assert_eq!(e.kind, DecodeErrorKind::TooLarge);
    }

    #[test]
    fn json_batch_keeps_good_neighbours() {
        let body = br#"[{"stamp_ns":1,"machine":"tg1","probe":"B8X","speed_rpm":3000,"amplitude_um_pp":1,"phase_lag_deg":-10},
                        {"stamp_ns":2,"machine":"tg1","probe":"B8X","speed_rpm":3000,"amplitude_um_pp":-1,"phase_lag_deg":1},
                        {"stamp_ns":3,"machine":"tg1","probe":"B8X","speed_rpm":3000,"amplitude_um_pp":2,"phase_lag_deg":721}]"#;
        let mut ok = vec![];
        let mut bad = vec![];
        decode_each(MessageKind::Vector1X, Encoding::Json, body, |r| match r {
            Ok(s) => ok.push(s),
            Err(e) => bad.push(e),
        });
        assert_eq!(ok.len(), 2);
        assert_eq!(bad.len(), 1);
        assert_eq!(bad[0].stamp_ns, Some(2));
        let Sample::Vector(a) = &ok[0] else { panic!() };
        assert_eq!(a.phase_lag_deg, 350.0);
        let Sample::Vector(c) = &ok[1] else { panic!() };
        assert!((c.phase_lag_deg - 1.0).abs() < 1e-12);
        assert!(decode(MessageKind::Vector1X, Encoding::Json, body).is_err());
    }

    #[test]
    fn oil_flow_nan_is_allowed_negative_is_not() {
        let o = |flow: f64| {
            Sample::Oil(OilState {
                stamp_ns: 5,
                machine: "tg1".into(),
                bearing: "B8".into(),
                inlet_temperature_c: 45.0,
                flow_l_min: flow,
            })
        };
        for enc in [Encoding::Json, Encoding::Cdr] {
            let got = decode(MessageKind::OilState, enc, &encode(&o(f64::NAN), enc)).unwrap();
            let Sample::Oil(g) = &got[0] else { panic!() };
            assert!(g.flow_l_min.is_nan());
            let e = decode(MessageKind::OilState, enc, &encode(&o(-1.0), enc)).unwrap_err();
            assert_eq!(e.field, Some("flow_l_min"));
        }
    }
}
