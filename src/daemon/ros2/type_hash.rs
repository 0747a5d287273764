//! REP 2011 type hashes (`RIHS01_<sha256>`) computed from `.msg` text, as rosidl's
//! `rosidl_generator_type_description` computes them at build time of a ROS 2 package.
//!
//! rmw_zenoh puts the hash in every data key (`<domain>/<topic>/<dds type>/RIHS01_<hash>`)
//! and in every liveliness token; a C++ rmw_zenoh subscriber declares the exact key, so a
//! publisher with another hash (ros2-client's Zenoh backend sends all zeros for types
//! outside its built-in table) is never matched. Computing the hash here from the very
//! `.msg` files the ROS 2 package `spiral_msgs` is built from keeps both in step.
//!
//! The hashed text is the JSON of the type description with every referenced type
//! (deduplicated, sorted by name), default values left out, constants not part of it,
//! written as Python's `json.dumps(..., separators=(', ', ': '), ensure_ascii=True)`
//! writes it.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

/// `type_description_interfaces/msg/FieldType` ids of the primitive types.
fn primitive_id(base: &str) -> Option<u8> {
    Some(match base {
        "int8" => 2,
        // A .msg `char` is an IDL uint8, `byte` an octet.
        "uint8" | "char" => 3,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => 17,
        "wstring" => 18,
        _ => return None,
    })
}

/// Field type id of a nested message.
const NESTED_TYPE: u8 = 1;
/// Field type ids of bounded strings.
const BOUNDED_STRING: u8 = 21;
const BOUNDED_WSTRING: u8 = 22;
/// Added to the element's id for a fixed array, a bounded and an unbounded sequence.
const ARRAY: u8 = 48;
const BOUNDED_SEQUENCE: u8 = 96;
const UNBOUNDED_SEQUENCE: u8 = 144;

/// The type of one field, as a type description has it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldType {
    /// `FieldType` id (element id plus 48 / 96 / 144 for arrays and sequences).
    pub type_id: u8,
    /// Array size or sequence bound; 0 otherwise.
    pub capacity: u64,
    /// Bound of a bounded string; 0 otherwise.
    pub string_capacity: u64,
    /// `pkg/msg/Name` of a nested message; empty otherwise.
    pub nested_type_name: String,
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Field name.
    pub name: String,
    /// Its type.
    pub ty: FieldType,
}

/// One message type: its name (`pkg/msg/Name`) and fields in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TypeDescription {
    /// `pkg/msg/Name`.
    pub type_name: String,
    /// Fields, in the order of the `.msg` file.
    pub fields: Vec<Field>,
}

/// Why a `.msg` definition could not be hashed: one clause naming the type (and the
/// line).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MsgError {
    /// The type name is not `pkg/msg/Name`.
    #[error("type name {0:?} has no package")]
    NoPackage(String),
    /// A type it uses has no definition in the library.
    #[error("no .msg definition of {0} is known")]
    Unknown(String),
    /// A line of the definition is not a field, a constant or a comment.
    #[error("{type_name} line {line}: {what}")]
    Line {
        /// `pkg/msg/Name`.
        type_name: String,
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        what: String,
    },
}

/// Parses one field type (`float64`, `string<=8`, `Time[]`, `pkg/Name[<=3]`, `int32[4]`)
/// of a message of package `package`.
fn field_type(spec: &str, package: &str) -> Result<FieldType, String> {
    let (elem, array) = match spec.find('[') {
        Some(i) => {
            let inner = spec[i + 1..]
                .strip_suffix(']')
                .ok_or_else(|| format!("field type {spec:?} has an unclosed '['"))?;
            (&spec[..i], Some(inner))
        }
        None => (spec, None),
    };
    let (base, string_bound) = match elem.split_once("<=") {
        Some((b, n)) => (
            b,
            Some(
                n.parse::<u64>()
                    .map_err(|_| format!("field type {spec:?} has a bad string bound {n:?}"))?,
            ),
        ),
        None => (elem, None),
    };
    let (mut type_id, nested) = match primitive_id(base) {
        Some(id) => {
            let id = match (string_bound, base) {
                (None, _) => id,
                (Some(_), "string") => BOUNDED_STRING,
                (Some(_), "wstring") => BOUNDED_WSTRING,
                (Some(_), _) => return Err(format!("field type {spec:?} bounds a non-string")),
            };
            (id, String::new())
        }
        None => {
            if string_bound.is_some() {
                return Err(format!("field type {spec:?} bounds a non-string"));
            }
            let name = match base.split_once('/') {
                Some((pkg, name)) => {
                    let name = name.rsplit('/').next().unwrap_or(name);
                    format!("{pkg}/msg/{name}")
                }
                None if base == "Header" => "std_msgs/msg/Header".to_string(),
                None => format!("{package}/msg/{base}"),
            };
            let ok = |s: &str| {
                !s.is_empty()
                    && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                    && !s.starts_with(|c: char| c.is_ascii_digit())
            };
            if !name.split('/').all(ok) {
                return Err(format!("field type {spec:?} is not a type name"));
            }
            (NESTED_TYPE, name)
        }
    };
    let mut capacity = 0;
    if let Some(a) = array {
        if a.is_empty() {
            type_id += UNBOUNDED_SEQUENCE;
        } else if let Some(n) = a.strip_prefix("<=") {
            type_id += BOUNDED_SEQUENCE;
            capacity = n
                .parse()
                .map_err(|_| format!("field type {spec:?} has a bad sequence bound {n:?}"))?;
        } else {
            type_id += ARRAY;
            capacity = a
                .parse()
                .map_err(|_| format!("field type {spec:?} has a bad array size {a:?}"))?;
        }
    }
    Ok(FieldType {
        type_id,
        capacity,
        string_capacity: string_bound.unwrap_or(0),
        nested_type_name: nested,
    })
}

/// Parses the `.msg` text of `type_name` (`pkg/msg/Name`): fields in order; comments,
/// constants and default values left out. A message without fields gets rosidl's one
/// `uint8 structure_needs_at_least_one_member`.
pub fn parse_msg(type_name: &str, text: &str) -> Result<TypeDescription, MsgError> {
    let package = type_name
        .split('/')
        .next()
        .filter(|p| !p.is_empty())
        .ok_or_else(|| MsgError::NoPackage(type_name.to_string()))?;
    let at = |i: usize, what: String| MsgError::Line {
        type_name: type_name.to_string(),
        line: i + 1,
        what,
    };
    let mut fields = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut parts = line.split_whitespace();
        let spec = parts.next().unwrap_or_default();
        let rest = parts
            .next()
            .ok_or_else(|| at(i, format!("{line:?} has a type but no field name")))?;
        // `TYPE NAME=VALUE` or `TYPE NAME = VALUE` is a constant, not a field.
        let after = parts.next();
        if rest.contains('=') || after.is_some_and(|a| a.starts_with('=')) {
            continue;
        }
        let name: String = rest.split('#').next().unwrap_or_default().to_string();
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(at(i, format!("field name {name:?} is not an identifier")));
        }
        let ty = field_type(spec, package).map_err(|e| at(i, e))?;
        fields.push(Field { name, ty });
    }
    if fields.is_empty() {
        fields.push(Field {
            name: "structure_needs_at_least_one_member".into(),
            ty: FieldType {
                type_id: 3,
                capacity: 0,
                string_capacity: 0,
                nested_type_name: String::new(),
            },
        });
    }
    Ok(TypeDescription {
        type_name: type_name.to_string(),
        fields,
    })
}

/// `.msg` texts by type name (`pkg/msg/Name`), to hash a type with every type it uses.
#[derive(Debug, Clone, Default)]
pub struct MsgLibrary {
    texts: BTreeMap<String, String>,
}

impl MsgLibrary {
    /// An empty library.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds (or replaces) the `.msg` text of `type_name` (`pkg/msg/Name`).
    pub fn insert(&mut self, type_name: &str, text: &str) -> &mut Self {
        self.texts.insert(type_name.to_string(), text.to_string());
        self
    }

    /// The description of `type_name` and of every type it refers to, directly or not
    /// (sorted by name, each once).
    pub fn describe(
        &self,
        type_name: &str,
    ) -> Result<(TypeDescription, Vec<TypeDescription>), MsgError> {
        let parse = |name: &str| {
            let text = self
                .texts
                .get(name)
                .ok_or_else(|| MsgError::Unknown(name.to_string()))?;
            parse_msg(name, text)
        };
        let top = parse(type_name)?;
        let mut referenced: BTreeMap<String, TypeDescription> = BTreeMap::new();
        let mut queue: Vec<String> = top
            .fields
            .iter()
            .map(|f| f.ty.nested_type_name.clone())
            .filter(|n| !n.is_empty())
            .collect();
        while let Some(name) = queue.pop() {
            if referenced.contains_key(&name) {
                continue;
            }
            let d = parse(&name)?;
            queue.extend(
                d.fields
                    .iter()
                    .map(|f| f.ty.nested_type_name.clone())
                    .filter(|n| !n.is_empty()),
            );
            referenced.insert(name, d);
        }
        Ok((top, referenced.into_values().collect()))
    }

    /// The JSON text that is hashed (rosidl's hashable representation).
    pub fn hashable_json(&self, type_name: &str) -> Result<String, MsgError> {
        let (top, refs) = self.describe(type_name)?;
        let mut s = String::with_capacity(512);
        s.push_str("{\"type_description\": ");
        write_description(&mut s, &top);
        s.push_str(", \"referenced_type_descriptions\": [");
        for (i, d) in refs.iter().enumerate() {
            if i > 0 {
                s.push_str(", ");
            }
            write_description(&mut s, d);
        }
        s.push_str("]}");
        Ok(s)
    }

    /// The REP 2011 type hash of `type_name`: `RIHS01_` and 64 lowercase hex digits.
    pub fn type_hash(&self, type_name: &str) -> Result<String, MsgError> {
        let json = self.hashable_json(type_name)?;
        let digest = Sha256::digest(json.as_bytes());
        let mut out = String::with_capacity(71);
        out.push_str("RIHS01_");
        for b in digest {
            let _ = write!(out, "{b:02x}");
        }
        Ok(out)
    }
}

fn write_description(s: &mut String, d: &TypeDescription) {
    s.push_str("{\"type_name\": ");
    json_str(s, &d.type_name);
    s.push_str(", \"fields\": [");
    for (i, f) in d.fields.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        s.push_str("{\"name\": ");
        json_str(s, &f.name);
        let _ = write!(
            s,
            ", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": ",
            f.ty.type_id, f.ty.capacity, f.ty.string_capacity
        );
        json_str(s, &f.ty.nested_type_name);
        s.push_str("}}");
    }
    s.push_str("]}");
}

/// A JSON string as Python's json.dumps(ensure_ascii=True) writes it.
fn json_str(s: &mut String, v: &str) {
    s.push('"');
    for c in v.chars() {
        match c {
            '"' => s.push_str("\\\""),
            '\\' => s.push_str("\\\\"),
            '\n' => s.push_str("\\n"),
            '\r' => s.push_str("\\r"),
            '\t' => s.push_str("\\t"),
            c if (c as u32) < 0x20 || (c as u32) > 0x7e => {
                let mut buf = [0u16; 2];
                for u in c.encode_utf16(&mut buf) {
                    let _ = write!(s, "\\u{u:04x}");
                }
            }
            c => s.push(c),
        }
    }
    s.push('"');
}

/// The DDS type name of a ROS 2 message type: `pkg/msg/Name` -> `pkg::msg::dds_::Name_`.
pub fn dds_type_name(type_name: &str) -> String {
    let mut parts: Vec<&str> = type_name.split('/').collect();
    let name = parts.pop().unwrap_or_default();
    format!("{}::dds_::{name}_", parts.join("::"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_types_parse() {
        let t = |s: &str| field_type(s, "pkg").unwrap();
        assert_eq!(t("float64").type_id, 11);
        assert_eq!(t("byte").type_id, 16);
        assert_eq!(t("char").type_id, 3);
        let b = t("string<=8");
        assert_eq!((b.type_id, b.string_capacity), (21, 8));
        let a = t("int32[4]");
        assert_eq!((a.type_id, a.capacity), (6 + 48, 4));
        let s = t("float64[<=3]");
        assert_eq!((s.type_id, s.capacity), (11 + 96, 3));
        let n = t("Other[]");
        assert_eq!(
            (n.type_id, n.nested_type_name.as_str()),
            (1 + 144, "pkg/msg/Other")
        );
        assert_eq!(t("Header").nested_type_name, "std_msgs/msg/Header");
        assert_eq!(
            t("builtin_interfaces/Time").nested_type_name,
            "builtin_interfaces/msg/Time"
        );
        assert!(field_type("int32<=3", "pkg").is_err());
        assert!(field_type("int32[x]", "pkg").is_err());
        assert!(field_type("a-b", "pkg").is_err());
    }

    #[test]
    fn constants_comments_and_defaults_are_not_fields() {
        let d = parse_msg(
            "p/msg/M",
            "# c\nbyte OK=0\nbyte WARN = 1\nstring S=\"a#b\"\nfloat64 w 1.0 # default\nint32 x  # note\n",
        )
        .unwrap();
        let names: Vec<&str> = d.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["w", "x"]);
        let e = parse_msg("p/msg/E", "# nothing\n").unwrap();
        assert_eq!(e.fields[0].name, "structure_needs_at_least_one_member");
        assert!(parse_msg("p/msg/Bad", "float64\n").is_err());
    }

    #[test]
    fn dds_names() {
        assert_eq!(
            dds_type_name("spiral_msgs/msg/Vector1X"),
            "spiral_msgs::msg::dds_::Vector1X_"
        );
    }
}
