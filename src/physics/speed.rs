//! Shaft speed units: operators and files speak rpm, the formulas rad/s; these two
//! conversions are the only place the factor `pi / 30` is written.

/// Rotational speed conversion: rpm to rad/s.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::PI / 30.0
}

/// Rotational speed conversion: rad/s to rpm.
pub fn rad_s_to_rpm(rad_s: f64) -> f64 {
    rad_s * 30.0 / std::f64::consts::PI
}
