//! The `spiral_msgs` schemas as MCAP stores them: `ros2msg` text (the `.msg` files of
//! `config/ros2/spiral_msgs`, with their dependencies appended the way `ros2 bag record`
//! does) and `jsonschema` for the JSON channels; plus the check that a foreign file's
//! schema has the fields, in the order, our decoder reads.

use super::payload::MessageKind;

/// Topic of 1X vectors in ROS 2 traces.
pub const TOPIC_VECTOR1X: &str = "/spiral/vector1x";
/// Topic of oil states in ROS 2 traces.
pub const TOPIC_OIL_STATE: &str = "/spiral/oil_state";
/// Topic of monitor events in ROS 2 traces.
pub const TOPIC_WARNINGS: &str = "/spiral/warnings";

/// `.msg` texts, embedded from the ROS 2 package so trace and package cannot drift.
pub const VECTOR1X_MSG: &str = include_str!("../../config/ros2/spiral_msgs/msg/Vector1X.msg");
/// See [`VECTOR1X_MSG`].
pub const OIL_STATE_MSG: &str = include_str!("../../config/ros2/spiral_msgs/msg/OilState.msg");
/// See [`VECTOR1X_MSG`].
pub const SPIRAL_WARNING_MSG: &str =
    include_str!("../../config/ros2/spiral_msgs/msg/SpiralWarning.msg");
/// See [`VECTOR1X_MSG`].
pub const SPIRAL_PREDICTION_MSG: &str =
    include_str!("../../config/ros2/spiral_msgs/msg/SpiralPrediction.msg");
/// See [`VECTOR1X_MSG`].
pub const SPIRAL_CANDIDATE_MSG: &str =
    include_str!("../../config/ros2/spiral_msgs/msg/SpiralCandidate.msg");
/// See [`VECTOR1X_MSG`].
pub const SPIRAL_ADVICE_MSG: &str =
    include_str!("../../config/ros2/spiral_msgs/msg/SpiralAdvice.msg");

const TIME_MSG: &str = "int32 sec\nuint32 nanosec\n";
const SEPARATOR: &str =
    "================================================================================\n";

/// The ROS 2 type name (`spiral_msgs/msg/Vector1X`).
pub fn ros2_type(kind: MessageKind) -> &'static str {
    match kind {
        MessageKind::Vector1X => "spiral_msgs/msg/Vector1X",
        MessageKind::OilState => "spiral_msgs/msg/OilState",
    }
}

/// The ROS 2 topic of a message kind.
pub fn ros2_topic(kind: MessageKind) -> &'static str {
    match kind {
        MessageKind::Vector1X => TOPIC_VECTOR1X,
        MessageKind::OilState => TOPIC_OIL_STATE,
    }
}

/// Full `ros2msg` schema text: the message, then each dependency after a separator
/// line and `MSG: <type>` (the rosbag2 / mcap_ros2 convention).
pub fn ros2msg_schema(kind: MessageKind) -> String {
    let main = match kind {
        MessageKind::Vector1X => VECTOR1X_MSG,
        MessageKind::OilState => OIL_STATE_MSG,
    };
    format!("{main}{SEPARATOR}MSG: builtin_interfaces/Time\n{TIME_MSG}")
}

/// Full `ros2msg` schema text of `spiral_msgs/msg/SpiralWarning`.
pub fn warning_schema() -> String {
    format!(
        "{SPIRAL_WARNING_MSG}{SEPARATOR}MSG: builtin_interfaces/Time\n{TIME_MSG}{SEPARATOR}MSG: spiral_msgs/SpiralPrediction\n{SPIRAL_PREDICTION_MSG}{SEPARATOR}MSG: spiral_msgs/SpiralCandidate\n{SPIRAL_CANDIDATE_MSG}{SEPARATOR}MSG: spiral_msgs/SpiralAdvice\n{SPIRAL_ADVICE_MSG}"
    )
}

/// JSON schema of the JSON form of a message (`jsonschema` schema encoding).
pub fn json_schema(kind: MessageKind) -> String {
    let (id, fields): (&str, &[(&str, &str)]) = match kind {
        MessageKind::Vector1X => (
            "probe",
            &[
                ("speed_rpm", "shaft speed, rpm"),
                ("amplitude_um_pp", "1X amplitude, um peak-to-peak"),
                ("phase_lag_deg", "1X phase lag, degrees"),
            ],
        ),
        MessageKind::OilState => (
            "bearing",
            &[
                ("inlet_temperature_c", "oil inlet temperature, degC"),
                ("flow_l_min", "oil flow, l/min; null when not measured"),
            ],
        ),
    };
    let mut props = serde_json::Map::new();
    props.insert(
        "stamp_ns".into(),
        serde_json::json!({"type": "integer", "description": "sample time, ns since the Unix epoch"}),
    );
    props.insert("machine".into(), serde_json::json!({"type": "string"}));
    props.insert(id.into(), serde_json::json!({"type": "string"}));
    let mut required = vec!["stamp_ns", "machine", id];
    for (f, d) in fields {
        let ty = if *f == "flow_l_min" {
            serde_json::json!(["number", "null"])
        } else {
            serde_json::json!("number")
        };
        props.insert(
            (*f).into(),
            serde_json::json!({"type": ty, "description": d}),
        );
        if *f != "flow_l_min" {
            required.push(f);
        }
    }
    serde_json::to_string(&serde_json::json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": format!("spiral_msgs/{}", kind.name()),
        "type": "object",
        "properties": props,
        "required": required,
    }))
    .expect("static JSON")
}

/// The (type, name) field list of the main message of a `ros2msg` text, comments and
/// constants dropped, up to the first dependency separator.
fn fields(text: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for line in text.lines() {
        if line.starts_with("====") {
            break;
        }
        let line = line.split('#').next().unwrap_or("").trim();
        let mut parts = line.split_whitespace();
        let (Some(ty), Some(name)) = (parts.next(), parts.next()) else {
            continue;
        };
        if name.contains('=') || parts.next().is_some_and(|p| p.starts_with('=')) {
            continue; // a constant
        }
        // `Time` and `builtin_interfaces/msg/Time` are spellings of the same type.
        let ty = ty
            .trim_start_matches("builtin_interfaces/")
            .trim_start_matches("msg/");
        out.push((ty.to_string(), name.to_string()));
    }
    out
}

/// Checks a foreign `ros2msg` schema against ours: same field types and names in the
/// same order (CDR has no field names on the wire, so a reordered definition would
/// silently decode to nonsense).
pub fn check_ros2msg(kind: MessageKind, text: &str) -> Result<(), SchemaMismatch> {
    let ours = fields(&ros2msg_schema(kind));
    let theirs = fields(text);
    if ours == theirs {
        return Ok(());
    }
    let show = |f: &[(String, String)]| {
        f.iter()
            .map(|(t, n)| format!("{t} {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    Err(SchemaMismatch {
        type_name: ros2_type(kind).to_string(),
        theirs: show(&theirs),
        ours: show(&ours),
    })
}

/// A foreign `ros2msg` definition whose fields differ from ours (a clause: "its
/// `<type>` definition has fields (...) instead of (...)").
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("its {type_name} definition has fields ({theirs}) instead of ({ours})")]
pub struct SchemaMismatch {
    /// Our ROS 2 type name.
    pub type_name: String,
    /// Their fields, `type name` comma-separated.
    pub theirs: String,
    /// Our fields.
    pub ours: String,
}

/// Which message a ROS 2 type name denotes (`spiral_msgs/msg/Vector1X`, also the
/// ROS 1 style `spiral_msgs/Vector1X`).
pub fn kind_of_type(name: &str) -> Option<MessageKind> {
    match name {
        "spiral_msgs/msg/Vector1X" | "spiral_msgs/Vector1X" => Some(MessageKind::Vector1X),
        "spiral_msgs/msg/OilState" | "spiral_msgs/OilState" => Some(MessageKind::OilState),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn our_schemas_pass_their_own_check_and_a_reordered_one_fails() {
        for k in [MessageKind::Vector1X, MessageKind::OilState] {
            check_ros2msg(k, &ros2msg_schema(k)).unwrap();
        }
        // mcap_ros2 / rosbag2 often write the dependency fully qualified.
        check_ros2msg(
            MessageKind::Vector1X,
            "builtin_interfaces/msg/Time stamp\nstring machine\nstring probe\nfloat64 speed_rpm\nfloat64 amplitude_um_pp\nfloat64 phase_lag_deg\n",
        )
        .unwrap();
        let e = check_ros2msg(
            MessageKind::Vector1X,
            "builtin_interfaces/Time stamp\nstring machine\nstring probe\nfloat64 amplitude_um_pp\nfloat64 speed_rpm\nfloat64 phase_lag_deg\n",
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .contains("float64 amplitude_um_pp, float64 speed_rpm"),
            "{e}"
        );
        serde_json::from_str::<serde_json::Value>(&json_schema(MessageKind::OilState)).unwrap();
    }
}
