//! Samples at the boundary: the 1X vector and oil-state messages of INTERFACES.md.
//!
//! Amplitudes and phase lags arrive as the outside world writes them (um pp, degrees
//! of lag); the complex phasor used inside, and its convention, live in
//! [`crate::physics`] ([`Phasor`] is re-exported here for the callers at the edges).

use serde::{Deserialize, Serialize};

pub use crate::physics::{Phasor, rad_s_to_rpm, rpm_to_rad_s};

/// Nanoseconds since the Unix epoch (the message stamp; trace time in replay).
pub type StampNs = i64;

/// One 1X vibration vector of one probe (`spiral_msgs/msg/Vector1X`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vector1X {
    /// Sample time, nanoseconds since the Unix epoch.
    pub stamp_ns: StampNs,
    /// Machine id, e.g. `"tg1"`.
    pub machine: String,
    /// Probe id from the machine config, e.g. `"B8X"`.
    pub probe: String,
    /// Shaft speed at the sample, rpm.
    pub speed_rpm: f64,
    /// 1X amplitude, micrometres peak-to-peak.
    pub amplitude_um_pp: f64,
    /// 1X phase lag, degrees (any real value; wrapped on input).
    pub phase_lag_deg: f64,
}

/// Oil supply state of one bearing (`spiral_msgs/msg/OilState`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OilState {
    /// Sample time, nanoseconds since the Unix epoch.
    pub stamp_ns: StampNs,
    /// Machine id.
    pub machine: String,
    /// Bearing id from the machine config, e.g. `"B8"`.
    pub bearing: String,
    /// Oil inlet temperature, degC.
    pub inlet_temperature_c: f64,
    /// Oil flow, litres per minute; NaN when not measured (JSON: `null` or absent).
    #[serde(
        default = "nan",
        serialize_with = "ser_nan_as_null",
        deserialize_with = "de_null_as_nan"
    )]
    pub flow_l_min: f64,
}

fn nan() -> f64 {
    f64::NAN
}

fn ser_nan_as_null<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    if v.is_finite() {
        s.serialize_f64(*v)
    } else {
        s.serialize_none()
    }
}

fn de_null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Any input sample the Monitor accepts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Sample {
    /// A 1X vibration vector.
    Vector(Vector1X),
    /// An oil-state reading.
    Oil(OilState),
}

impl Sample {
    /// Sample time, nanoseconds since the Unix epoch.
    pub fn stamp_ns(&self) -> StampNs {
        match self {
            Sample::Vector(v) => v.stamp_ns,
            Sample::Oil(o) => o.stamp_ns,
        }
    }
    /// Machine id of the sample.
    pub fn machine(&self) -> &str {
        match self {
            Sample::Vector(v) => &v.machine,
            Sample::Oil(o) => &o.machine,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_form_matches_interfaces() {
        let s = r#"{"stamp_ns":1765584000000000000,"machine":"tg1","probe":"B8X","speed_rpm":3000.0,"amplitude_um_pp":48.2,"phase_lag_deg":131.5}"#;
        let v: Vector1X = serde_json::from_str(s).unwrap();
        assert_eq!(v.probe, "B8X");
        let o: OilState = serde_json::from_str(
            r#"{"stamp_ns":1,"machine":"tg1","bearing":"B8","inlet_temperature_c":45.0}"#,
        )
        .unwrap();
        assert!(o.flow_l_min.is_nan());
        assert!(
            serde_json::to_string(&o)
                .unwrap()
                .contains("\"flow_l_min\":null")
        );
    }
}
