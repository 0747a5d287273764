//! The one decoder for input messages, whether they come as Zenoh payloads or as MCAP
//! messages: JSON (`stamp_ns` form, one object or an array batch) or CDR (the ROS 2
//! message with its 4-byte encapsulation header), validated here so every source rejects
//! the same things with the same sentence.

use super::cdr::{CdrError, CdrReader, CdrWriter};
use super::json::{self, Scanner, Value};
use crate::monitor::RejectReason;
use crate::sample::{OilState, Sample, StampNs, Vector1X};

/// Largest payload accepted, bytes (1 MiB): a batch of ~8000 JSON vectors. Bigger
/// payloads are rejected before parsing so a hostile publisher cannot make us allocate.
pub const MAX_PAYLOAD_BYTES: usize = 1 << 20;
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

/// Short, stable category of a [`DecodeError`], for counters (the sentence varies).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DecodeErrorKind {
    /// Larger than [`MAX_PAYLOAD_BYTES`].
    TooLarge,
    /// Not parseable JSON or CDR, or a field is missing or has the wrong type.
    Malformed,
    /// A number is NaN or infinite where a finite value is required.
    NonFinite,
    /// A number is outside its credible range.
    OutOfRange,
    /// An id is empty, too long or contains characters not allowed in a Zenoh key.
    BadId,
    /// The payload names another machine or probe than its key or topic.
    KeyMismatch,
}

impl DecodeErrorKind {
    /// Snake-case name for counters and JSON (`"out_of_range"`).
    pub fn as_str(&self) -> &'static str {
        match self {
            DecodeErrorKind::TooLarge => "too_large",
            DecodeErrorKind::Malformed => "malformed",
            DecodeErrorKind::NonFinite => "non_finite",
            DecodeErrorKind::OutOfRange => "out_of_range",
            DecodeErrorKind::BadId => "bad_id",
            DecodeErrorKind::KeyMismatch => "key_mismatch",
        }
    }

    /// The Monitor's rejection reason for this category (same key).
    pub fn reject_reason(&self) -> RejectReason {
        match self {
            DecodeErrorKind::TooLarge => RejectReason::TooLarge,
            DecodeErrorKind::Malformed => RejectReason::Malformed,
            DecodeErrorKind::NonFinite => RejectReason::NonFinite,
            DecodeErrorKind::OutOfRange => RejectReason::OutOfRange,
            DecodeErrorKind::BadId => RejectReason::BadId,
            DecodeErrorKind::KeyMismatch => RejectReason::KeyMismatch,
        }
    }
}

/// A payload that could not be turned into a valid sample. Display is one sentence
/// naming the message, the field and what is wrong; what was readable of the sample
/// (stamp, machine, probe/bearing) is kept so the rejection can be attributed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}", self.sentence())]
pub struct DecodeError {
    /// Category, for counters.
    pub kind: DecodeErrorKind,
    /// Message expected.
    pub message: MessageKind,
    /// Field at fault, if one field is.
    pub field: Option<&'static str>,
    /// What is wrong with it (completes the sentence "field ... `<what>`").
    pub what: String,
    /// Sample stamp, if it was readable.
    pub stamp_ns: Option<StampNs>,
    /// Machine id, if it was readable.
    pub machine: Option<String>,
    /// Probe (Vector1X) or bearing (OilState) id, if it was readable.
    pub source_id: Option<String>,
}

impl DecodeError {
    fn new(
        kind: DecodeErrorKind,
        message: MessageKind,
        field: Option<&'static str>,
        what: impl Into<String>,
    ) -> Self {
        DecodeError {
            kind,
            message,
            field,
            what: what.into(),
            stamp_ns: None,
            machine: None,
            source_id: None,
        }
    }

    fn from_cdr(message: MessageKind, e: CdrError) -> Self {
        DecodeError::new(DecodeErrorKind::Malformed, message, Some(e.field), e.what)
    }

    /// The reason without the context prefix, e.g. "amplitude_um_pp is -3, below 0".
    pub fn reason(&self) -> String {
        match self.field {
            Some(f) => format!("{f} {}", self.what),
            None => self.what.clone(),
        }
    }
}

impl DecodeError {
    /// The one sentence: message kind, machine/probe when known, field, what is wrong.
    fn sentence(&self) -> String {
        let mut s = format!("{} ", self.message.name());
        if let (Some(m), Some(p)) = (&self.machine, &self.source_id) {
            s += &format!("of {m}/{p} ");
        }
        match self.field {
            Some(field) => s += &format!("field {field} {}", self.what),
            None => s += &format!("payload {}", self.what),
        }
        s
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
        Encoding::Cdr => sink(decode_cdr(kind, bytes).and_then(validate)),
        Encoding::Json => decode_json(kind, bytes, &mut sink),
    }
}

fn decode_cdr(kind: MessageKind, bytes: &[u8]) -> Result<Sample, DecodeError> {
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

fn decode_json(
    kind: MessageKind,
    bytes: &[u8],
    sink: &mut impl FnMut(Result<Sample, DecodeError>),
) {
    let malformed = |what: String| DecodeError::new(DecodeErrorKind::Malformed, kind, None, what);
    let mut sc = match Scanner::new(bytes) {
        Ok(sc) => sc,
        Err(e) => return sink(Err(malformed(e))),
    };
    let result = (|| -> Result<(), String> {
        if sc.peek() == Some(b'[') {
            sc.open_array()?;
            let mut first = true;
            while sc.next_element(first)? {
                first = false;
                sink(json_message(kind, &mut sc)?.and_then(validate));
            }
        } else {
            sink(json_message(kind, &mut sc)?.and_then(validate));
        }
        sc.end()
    })();
    if let Err(e) = result {
        sink(Err(malformed(e)));
    }
}

/// Field names of a message in order: stamp_ns, machine, id, then the numbers.
fn json_fields(kind: MessageKind) -> &'static [&'static str] {
    match kind {
        MessageKind::Vector1X => &[
            "stamp_ns",
            "machine",
            "probe",
            "speed_rpm",
            "amplitude_um_pp",
            "phase_lag_deg",
        ],
        MessageKind::OilState => &[
            "stamp_ns",
            "machine",
            "bearing",
            "inlet_temperature_c",
            "flow_l_min",
        ],
    }
}

/// One message object. Outer `Err`: the JSON itself is broken (stop the batch); inner
/// `Err`: this message is unusable (its neighbours in a batch are still read).
fn json_message(
    kind: MessageKind,
    sc: &mut Scanner<'_>,
) -> Result<Result<Sample, DecodeError>, String> {
    let names = json_fields(kind);
    let mut found: [Option<Value<'_>>; 6] = [None; 6];
    let mut duplicate: Option<&'static str> = None;
    sc.object(|key, v| {
        if let Some(i) = names.iter().position(|n| *n == key) {
            if found[i].is_some() {
                duplicate = Some(names[i]);
            }
            found[i] = Some(v);
        }
        Ok(())
    })?;
    let fail = |kind_: DecodeErrorKind, field: &'static str, what: String| {
        DecodeError::new(kind_, kind, Some(field), what)
    };
    let string = |i: usize| -> Result<String, DecodeError> {
        match found[i] {
            Some(Value::Str {
                raw,
                escaped: false,
            }) => Ok(raw.to_string()),
            Some(Value::Str { raw, escaped: true }) => {
                json::unescape(raw).map_err(|e| fail(DecodeErrorKind::Malformed, names[i], e))
            }
            Some(other) => Err(fail(
                DecodeErrorKind::Malformed,
                names[i],
                format!("is {}, a string is required", describe(other)),
            )),
            None => Err(fail(
                DecodeErrorKind::Malformed,
                names[i],
                "is missing".into(),
            )),
        }
    };
    let machine = string(1);
    let id = string(2);
    let stamp = match found[0] {
        Some(Value::Number(n)) => n.parse::<i64>().map_err(|_| {
            fail(
                DecodeErrorKind::OutOfRange,
                "stamp_ns",
                format!("is {n}, not an integer number of nanoseconds in the i64 range"),
            )
        }),
        Some(other) => Err(fail(
            DecodeErrorKind::Malformed,
            "stamp_ns",
            format!("is {}, an integer is required", describe(other)),
        )),
        None => Err(fail(
            DecodeErrorKind::Malformed,
            "stamp_ns",
            "is missing".into(),
        )),
    };
    let mut nums = [0.0f64; 3];
    let mut num_err = None;
    for (k, i) in (3..names.len()).enumerate() {
        let nullable = names[i] == "flow_l_min";
        let r = match found[i] {
            // Grammar already checked: parse cannot fail; huge exponents give inf,
            // which validation rejects as non-finite.
            Some(Value::Number(n)) => Ok(n.parse::<f64>().unwrap_or(f64::NAN)),
            Some(Value::Null) | None if nullable => Ok(f64::NAN),
            None => Err(fail(
                DecodeErrorKind::Malformed,
                names[i],
                "is missing".into(),
            )),
            Some(Value::Null) => Err(fail(
                DecodeErrorKind::NonFinite,
                names[i],
                "is null, a number is required".into(),
            )),
            Some(other) => Err(fail(
                DecodeErrorKind::Malformed,
                names[i],
                format!("is {}, a number is required", describe(other)),
            )),
        };
        match r {
            Ok(x) => nums[k] = x,
            Err(e) => {
                num_err.get_or_insert(e);
            }
        }
    }
    let ctx = |mut e: DecodeError| {
        e.stamp_ns = stamp.as_ref().ok().copied();
        e.machine = machine.as_ref().ok().filter(|m| !m.is_empty()).cloned();
        e.source_id = id.as_ref().ok().filter(|m| !m.is_empty()).cloned();
        e
    };
    if let Some(d) = duplicate {
        return Ok(Err(ctx(fail(
            DecodeErrorKind::Malformed,
            d,
            "appears twice".into(),
        ))));
    }
    let first_err = [
        &stamp.as_ref().err(),
        &machine.as_ref().err(),
        &id.as_ref().err(),
    ]
    .into_iter()
    .flatten()
    .next()
    .map(|e| (*e).clone())
    .or(num_err);
    if let Some(e) = first_err {
        return Ok(Err(ctx(e)));
    }
    let (stamp_ns, machine, id) = (stamp.unwrap(), machine.unwrap(), id.unwrap());
    Ok(Ok(match kind {
        MessageKind::Vector1X => Sample::Vector(Vector1X {
            stamp_ns,
            machine,
            probe: id,
            speed_rpm: nums[0],
            amplitude_um_pp: nums[1],
            phase_lag_deg: nums[2],
        }),
        MessageKind::OilState => Sample::Oil(OilState {
            stamp_ns,
            machine,
            bearing: id,
            inlet_temperature_c: nums[0],
            flow_l_min: nums[1],
        }),
    }))
}

fn describe(v: Value<'_>) -> &'static str {
    match v {
        Value::Number(_) => "a number",
        Value::Str { .. } => "a string",
        Value::Null => "null",
        Value::Other(k) => k,
    }
}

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

/// Encodes one sample. JSON: the `stamp_ns` object of INTERFACES.md. CDR: the ROS 2
/// message, little endian, with the encapsulation header `00 01 00 00`. Stamps outside
/// the `builtin_interfaces/Time` range (int32 seconds, 1901..2038) saturate in CDR;
/// [`super::trace::TraceWriter`] rejects them instead.
pub fn encode(sample: &Sample, enc: Encoding) -> Vec<u8> {
    match enc {
        Encoding::Json => match sample {
            Sample::Vector(v) => serde_json::to_vec(v),
            Sample::Oil(o) => serde_json::to_vec(o),
        }
        .expect("samples serialise to JSON"),
        Encoding::Cdr => {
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

#[cfg(test)]
mod tests {
    use super::*;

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
