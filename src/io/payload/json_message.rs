//! The JSON form of the input messages (INTERFACES.md, `stamp_ns` form): one object or
//! an array batch, read with the crate's own scanner (`io::json`) so a batch is streamed
//! without building a tree, and each message of a batch is judged on its own.

use super::MessageKind;
use super::error::{DecodeError, DecodeErrorKind};
use super::limits::validate;
use crate::io::json::{self, Scanner, Value};
use crate::sample::{OilState, Sample, Vector1X};

/// Reads a payload, passing each message (validated) to `sink`; JSON that cannot be
/// read at all gives a single `Err`.
pub(super) fn decode(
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
    // Fields usually come in the order of `names`: the next one is tried first.
    let mut next = 0;
    sc.object(|key, v| {
        let at = match names.get(next) {
            Some(n) if *n == key => Some(next),
            _ => names.iter().position(|n| *n == key),
        };
        if let Some(i) = at {
            next = i + 1;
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

/// Writes one sample as its JSON object.
pub(super) fn encode(sample: &Sample) -> Vec<u8> {
    match sample {
        Sample::Vector(v) => serde_json::to_vec(v),
        Sample::Oil(o) => serde_json::to_vec(o),
    }
    .expect("samples serialise to JSON")
}
