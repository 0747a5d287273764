//! The ROS 2 messages of the transport: names, DDS type names, REP 2011 type hashes
//! (computed from the `.msg` files of `config/ros2/spiral_msgs`, compiled in, and the
//! standard definitions below), and the CDR of `diagnostic_msgs/msg/DiagnosticArray`.
//! Vector1X and OilState are read by `io::payload` and SpiralWarning written by
//! `io::warning`, the same codecs as traces and Zenoh use.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use super::type_hash::{MsgLibrary, dds_type_name};
use crate::io::cdr::{CdrReader, CdrWriter};
use crate::io::payload::{MessageKind, split_stamp};

/// `spiral_msgs/msg/Vector1X`.
pub const VECTOR1X: &str = "spiral_msgs/msg/Vector1X";
/// `spiral_msgs/msg/OilState`.
pub const OIL_STATE: &str = "spiral_msgs/msg/OilState";
/// `spiral_msgs/msg/SpiralWarning`.
pub const SPIRAL_WARNING: &str = "spiral_msgs/msg/SpiralWarning";
/// `spiral_msgs/msg/SpiralPrediction`.
pub const SPIRAL_PREDICTION: &str = "spiral_msgs/msg/SpiralPrediction";
/// `spiral_msgs/msg/SpiralCandidate`.
pub const SPIRAL_CANDIDATE: &str = "spiral_msgs/msg/SpiralCandidate";
/// `spiral_msgs/msg/SpiralAdvice`.
pub const SPIRAL_ADVICE: &str = "spiral_msgs/msg/SpiralAdvice";
/// `diagnostic_msgs/msg/DiagnosticArray`.
pub const DIAGNOSTIC_ARRAY: &str = "diagnostic_msgs/msg/DiagnosticArray";

/// The `.msg` files of the package `spiral_msgs`, as shipped in `config/ros2`.
const SPIRAL_MSGS: [(&str, &str); 6] = [
    (
        VECTOR1X,
        include_str!("../../../config/ros2/spiral_msgs/msg/Vector1X.msg"),
    ),
    (
        OIL_STATE,
        include_str!("../../../config/ros2/spiral_msgs/msg/OilState.msg"),
    ),
    (
        SPIRAL_WARNING,
        include_str!("../../../config/ros2/spiral_msgs/msg/SpiralWarning.msg"),
    ),
    (
        SPIRAL_PREDICTION,
        include_str!("../../../config/ros2/spiral_msgs/msg/SpiralPrediction.msg"),
    ),
    (
        SPIRAL_CANDIDATE,
        include_str!("../../../config/ros2/spiral_msgs/msg/SpiralCandidate.msg"),
    ),
    (
        SPIRAL_ADVICE,
        include_str!("../../../config/ros2/spiral_msgs/msg/SpiralAdvice.msg"),
    ),
];

/// The standard definitions our messages use (field lines of the ROS 2 Jazzy packages
/// `builtin_interfaces`, `std_msgs`, `diagnostic_msgs`; comments do not enter the hash).
const STANDARD_MSGS: [(&str, &str); 5] = [
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n"),
    (
        "std_msgs/msg/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    (
        DIAGNOSTIC_ARRAY,
        "std_msgs/Header header\nDiagnosticStatus[] status\n",
    ),
    (
        "diagnostic_msgs/msg/DiagnosticStatus",
        "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\nstring message\nstring hardware_id\nKeyValue[] values\n",
    ),
    ("diagnostic_msgs/msg/KeyValue", "string key\nstring value\n"),
];

/// Every definition the transport knows.
pub fn library() -> &'static MsgLibrary {
    static LIB: OnceLock<MsgLibrary> = OnceLock::new();
    LIB.get_or_init(|| {
        let mut lib = MsgLibrary::new();
        for (name, text) in SPIRAL_MSGS.iter().chain(STANDARD_MSGS.iter()) {
            lib.insert(name, text);
        }
        lib
    })
}

/// The RIHS01 hash of one of our types (cached; the definitions are compiled in, so a
/// failure is a bug caught by the tests).
pub fn type_hash(type_name: &str) -> String {
    static HASHES: OnceLock<BTreeMap<&'static str, String>> = OnceLock::new();
    let all = HASHES.get_or_init(|| {
        [
            VECTOR1X,
            OIL_STATE,
            SPIRAL_WARNING,
            SPIRAL_PREDICTION,
            SPIRAL_CANDIDATE,
            SPIRAL_ADVICE,
            DIAGNOSTIC_ARRAY,
        ]
        .into_iter()
        .map(|t| {
            let h = library()
                .type_hash(t)
                .unwrap_or_else(|e| panic!("compiled-in .msg of {t}: {e}"));
            (t, h)
        })
        .collect()
    });
    all.get(type_name)
        .cloned()
        .unwrap_or_else(|| library().type_hash(type_name).unwrap_or_default())
}

/// One topic of the transport: ROS 2 name, message type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topic {
    /// ROS 2 topic name relative to the node's namespace (`spiral/vector1x`) or
    /// absolute (`/diagnostics`).
    pub name: &'static str,
    /// Message type, `pkg/msg/Name`.
    pub type_name: &'static str,
}

impl Topic {
    /// DDS type name (`spiral_msgs::msg::dds_::Vector1X_`).
    pub fn dds_type(&self) -> String {
        dds_type_name(self.type_name)
    }
    /// Fully qualified ROS 2 name in `namespace` (`/` or `/site/a`).
    pub fn qualified(&self, namespace: &str) -> String {
        if self.name.starts_with('/') {
            return self.name.to_string();
        }
        let ns = namespace.trim_end_matches('/');
        format!("{ns}/{}", self.name)
    }
}

/// Input: 1X vectors.
pub const TOPIC_VECTOR1X: Topic = Topic {
    name: "spiral/vector1x",
    type_name: VECTOR1X,
};
/// Input: oil states.
pub const TOPIC_OIL_STATE: Topic = Topic {
    name: "spiral/oil_state",
    type_name: OIL_STATE,
};
/// Output: one SpiralWarning per event.
pub const TOPIC_WARNINGS: Topic = Topic {
    name: "spiral/warnings",
    type_name: SPIRAL_WARNING,
};
/// Output: the standard diagnostics topic (always absolute, as ROS 2 tools expect).
pub const TOPIC_DIAGNOSTICS: Topic = Topic {
    name: "/diagnostics",
    type_name: DIAGNOSTIC_ARRAY,
};

/// The input topic of a message kind.
pub fn input_topic(kind: MessageKind) -> Topic {
    match kind {
        MessageKind::Vector1X => TOPIC_VECTOR1X,
        MessageKind::OilState => TOPIC_OIL_STATE,
    }
}

/// `diagnostic_msgs/msg/DiagnosticStatus` levels.
pub mod level {
    /// Everything fine.
    pub const OK: u8 = 0;
    /// Attention needed.
    pub const WARN: u8 = 1;
    /// Action needed.
    pub const ERROR: u8 = 2;
    /// No (recent) data.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosticStatus {
    /// One of [`level`].
    pub level: u8,
    /// Component name (`spiralwatch: tg1`, `spiralwatch: tg1/B8-journal`).
    pub name: String,
    /// One sentence.
    pub message: String,
    /// The machine id.
    pub hardware_id: String,
    /// Key-values, in order.
    pub values: Vec<(String, String)>,
}

/// `diagnostic_msgs/msg/DiagnosticArray`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosticArray {
    /// Header stamp, ns since the Unix epoch.
    pub stamp_ns: i64,
    /// Header frame id (empty).
    pub frame_id: String,
    /// One status per machine and per hot-spot candidate.
    pub status: Vec<DiagnosticStatus>,
}

impl DiagnosticArray {
    /// CDR (XCDR1 little endian with its encapsulation header).
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new(256);
        let (sec, nanosec) = split_stamp(self.stamp_ns);
        w.i32(sec);
        w.u32(nanosec);
        w.string(&self.frame_id);
        w.u32(self.status.len() as u32);
        for s in &self.status {
            w.u8(s.level);
            w.string(&s.name);
            w.string(&s.message);
            w.string(&s.hardware_id);
            w.u32(s.values.len() as u32);
            for (k, v) in &s.values {
                w.string(k);
                w.string(v);
            }
        }
        w.finish()
    }

    /// Reads the CDR of a DiagnosticArray (any ROS 2 publisher's).
    pub fn decode(bytes: &[u8]) -> Result<DiagnosticArray, DiagnosticDecodeError> {
        let mut r = CdrReader::new(bytes)?;
        let sec = r.i32("header.stamp.sec")?;
        let nanosec = r.u32("header.stamp.nanosec")?;
        let frame_id = r.string("header.frame_id")?.to_string();
        let n = r.u32("status")? as usize;
        if n > bytes.len() {
            return Err(DiagnosticDecodeError::Count {
                field: "status",
                count: n,
            });
        }
        let mut status = Vec::with_capacity(n);
        for _ in 0..n {
            let level = r.u8("status.level")?;
            let name = r.string("status.name")?.to_string();
            let message = r.string("status.message")?.to_string();
            let hardware_id = r.string("status.hardware_id")?.to_string();
            let m = r.u32("status.values")? as usize;
            if m > bytes.len() {
                return Err(DiagnosticDecodeError::Count {
                    field: "status.values",
                    count: m,
                });
            }
            let mut values = Vec::with_capacity(m);
            for _ in 0..m {
                let k = r.string("status.values.key")?.to_string();
                let v = r.string("status.values.value")?.to_string();
                values.push((k, v));
            }
            status.push(DiagnosticStatus {
                level,
                name,
                message,
                hardware_id,
                values,
            });
        }
        Ok(DiagnosticArray {
            stamp_ns: i64::from(sec) * 1_000_000_000 + i64::from(nanosec),
            frame_id,
            status,
        })
    }
}

/// Why the CDR of a DiagnosticArray could not be read: names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiagnosticDecodeError {
    /// A field cannot be read (truncated, misaligned, not UTF-8, ...).
    #[error("DiagnosticArray {0}")]
    Field(#[from] crate::io::cdr::CdrError),
    /// A sequence claims more entries than the message has bytes.
    #[error("DiagnosticArray field {field} claims {count} entries")]
    Count {
        /// The sequence field.
        field: &'static str,
        /// The claimed length.
        count: usize,
    },
}

impl DiagnosticStatus {
    /// The value of `key`, if present.
    pub fn value(&self, key: &str) -> Option<&str> {
        self.values
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn our_types_hash_and_topics_qualify() {
        for t in [VECTOR1X, OIL_STATE, SPIRAL_WARNING, DIAGNOSTIC_ARRAY] {
            let h = type_hash(t);
            assert!(h.starts_with("RIHS01_") && h.len() == 71, "{t}: {h}");
        }
        assert_eq!(TOPIC_VECTOR1X.qualified("/"), "/spiral/vector1x");
        assert_eq!(TOPIC_VECTOR1X.qualified("/site"), "/site/spiral/vector1x");
        assert_eq!(TOPIC_DIAGNOSTICS.qualified("/site"), "/diagnostics");
    }

    #[test]
    fn diagnostic_array_round_trips() {
        let a = DiagnosticArray {
            stamp_ns: 1_765_584_000_123_456_789,
            frame_id: String::new(),
            status: vec![DiagnosticStatus {
                level: level::ERROR,
                name: "spiralwatch: tg1".into(),
                message: "alarm".into(),
                hardware_id: "tg1".into(),
                values: vec![("level".into(), "alarm".into()), ("k".into(), "".into())],
            }],
        };
        let b = a.encode();
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(DiagnosticArray::decode(&b).unwrap(), a);
        assert!(DiagnosticArray::decode(&b[..b.len() - 3]).is_err());
    }
}
