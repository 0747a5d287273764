//! REP 2011 type hashes computed from `.msg` text (src/daemon/ros2/type_hash.rs) against
//! the values ROS 2 Jazzy publishes for standard types (its `share/<pkg>/msg/<Name>.json`
//! files, as `ros2 topic info -v` and rmw_zenoh keys show them), and the shipped
//! `spiral_msgs` package against what the transport compiles in.

use spiralwatch::daemon::ros2::msgs;
use spiralwatch::daemon::ros2::type_hash::{MsgLibrary, dds_type_name};

/// Field lines of the standard definitions used below (comments do not enter the hash;
/// the constants and default values are there to show that they do not either).
fn library() -> MsgLibrary {
    let mut l = MsgLibrary::new();
    l.insert(
        "std_msgs/msg/String",
        "# deprecated as of Foxy\nstring data\n",
    )
    .insert("std_msgs/msg/Int32", "int32 data\n")
    .insert("std_msgs/msg/Bool", "bool data\n")
    .insert("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec\n")
    .insert(
        "std_msgs/msg/Header",
        "# Standard metadata\nbuiltin_interfaces/Time stamp\nstring frame_id\n",
    )
    .insert(
        "geometry_msgs/msg/Vector3",
        "float64 x\nfloat64 y\nfloat64 z\n",
    )
    .insert(
        "geometry_msgs/msg/Twist",
        "Vector3  linear\nVector3  angular\n",
    )
    .insert(
        "rcl_interfaces/msg/Log",
        "byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\nbyte FATAL=50\n\
         builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\n\
         string function\nuint32 line\n",
    )
    .insert(
        "rcl_interfaces/msg/ParameterEvent",
        "builtin_interfaces/Time stamp\nstring node\nParameter[] new_parameters\n\
         Parameter[] changed_parameters\nParameter[] deleted_parameters\n",
    )
    .insert(
        "rcl_interfaces/msg/Parameter",
        "string name\nParameterValue value\n",
    )
    .insert(
        "rcl_interfaces/msg/ParameterValue",
        "uint8 type\nbool bool_value\nint64 integer_value\nfloat64 double_value\n\
         string string_value\nbyte[] byte_array_value\nbool[] bool_array_value\n\
         int64[] integer_array_value\nfloat64[] double_array_value\nstring[] string_array_value\n",
    )
    .insert(
        "diagnostic_msgs/msg/DiagnosticArray",
        "std_msgs/Header header # for timestamp\nDiagnosticStatus[] status # an array of components\n",
    )
    .insert(
        "diagnostic_msgs/msg/DiagnosticStatus",
        "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\n\
         string message\nstring hardware_id\nKeyValue[] values\n",
    )
    .insert("diagnostic_msgs/msg/KeyValue", "string key\nstring value\n");
    l
}

/// Published Jazzy hashes: primitives, nesting, sequences of nested types, byte
/// arrays, constants that must not count.
const KNOWN: [(&str, &str); 9] = [
    (
        "std_msgs/msg/String",
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    ),
    (
        "std_msgs/msg/Int32",
        "RIHS01_b6578ded3c58c626cfe8d1a6fb6e04f706f97e9f03d2727c9ff4e74b1cef0deb",
    ),
    (
        "std_msgs/msg/Bool",
        "RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9",
    ),
    (
        "builtin_interfaces/msg/Time",
        "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
    ),
    (
        "std_msgs/msg/Header",
        "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
    ),
    (
        "geometry_msgs/msg/Twist",
        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    ),
    (
        "rcl_interfaces/msg/Log",
        "RIHS01_e28ce254ca8abc06abf92773b74602cdbf116ed34fbaf294fb9f81da9f318eac",
    ),
    (
        "rcl_interfaces/msg/ParameterEvent",
        "RIHS01_043e627780fcad87a22d225bc2a037361dba713fca6a6b9f4b869a5aa0393204",
    ),
    (
        "diagnostic_msgs/msg/DiagnosticArray",
        "RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e",
    ),
];

#[test]
fn type_hashes_match_the_published_ros2_jazzy_values() {
    let lib = library();
    for (name, want) in KNOWN {
        assert_eq!(lib.type_hash(name).unwrap(), want, "{name}");
    }
}

#[test]
fn hashable_json_is_rosidl_s() {
    let lib = library();
    assert_eq!(
        lib.hashable_json("std_msgs/msg/String").unwrap(),
        "{\"type_description\": {\"type_name\": \"std_msgs/msg/String\", \"fields\": [{\"name\": \"data\", \
         \"type\": {\"type_id\": 17, \"capacity\": 0, \"string_capacity\": 0, \"nested_type_name\": \"\"}}]}, \
         \"referenced_type_descriptions\": []}"
    );
    // A missing definition is named.
    let mut l = MsgLibrary::new();
    l.insert("a/msg/A", "b/B x\n");
    let e = l.type_hash("a/msg/A").unwrap_err();
    assert!(e.to_string().contains("b/msg/B"), "{e}");
}

#[test]
fn the_transport_uses_the_same_hashes() {
    // What the daemon puts in rmw_zenoh keys for /diagnostics is ROS 2's own hash.
    assert_eq!(
        msgs::type_hash(msgs::DIAGNOSTIC_ARRAY),
        KNOWN[8].1,
        "DiagnosticArray"
    );
    // Our own types: computed from the shipped .msg files, stable, distinct.
    let ours = [
        msgs::VECTOR1X,
        msgs::OIL_STATE,
        msgs::SPIRAL_WARNING,
        msgs::SPIRAL_PREDICTION,
        msgs::SPIRAL_CANDIDATE,
        msgs::SPIRAL_ADVICE,
    ];
    let hashes: std::collections::BTreeSet<String> =
        ours.iter().map(|t| msgs::type_hash(t)).collect();
    assert_eq!(hashes.len(), ours.len());
    assert_eq!(
        dds_type_name(msgs::SPIRAL_WARNING),
        "spiral_msgs::msg::dds_::SpiralWarning_"
    );
}

/// RIHS01 hashes of the shipped `spiral_msgs`, computed independently of the Rust
/// code by `tests/ros2_peer/type_hash.py` (written from REP 2011 and rosidl's
/// generator; it first reproduces the Jazzy hashes of std_msgs/String,
/// builtin_interfaces/Time, std_msgs/Header and diagnostic_msgs/DiagnosticArray):
/// `python3 tests/ros2_peer/type_hash.py config/ros2/spiral_msgs/msg`. A change of a
/// `.msg` file changes these on purpose: recompute them with that command.
const SPIRAL_MSGS_HASHES: [(&str, &str); 6] = [
    (
        "spiral_msgs/msg/OilState",
        "RIHS01_7ca30b97d9b6688c4870fa3da621d4b96c7f59d29f383526b58b22a4c0449312",
    ),
    (
        "spiral_msgs/msg/SpiralAdvice",
        "RIHS01_7c781e167cd081ba326b115c51978343319b912b87879ccee417bcb04d8008fe",
    ),
    (
        "spiral_msgs/msg/SpiralCandidate",
        "RIHS01_f573e2e4cd58f53422eb80c6b49725a9f2ba0e3450639d7f1f8dfbaa08dd750a",
    ),
    (
        "spiral_msgs/msg/SpiralPrediction",
        "RIHS01_76929b4539517e324325bf0dbf68e90d6d2782dcd5692eda37002477847f831a",
    ),
    (
        "spiral_msgs/msg/SpiralWarning",
        "RIHS01_8237733ac61d1edc8823d7dade1f289f14576494ce095db4c26bb1b7cb51f2bb",
    ),
    (
        "spiral_msgs/msg/Vector1X",
        "RIHS01_25137bd343d3abca7f166e3332d79233c2b00f3164f68b39ecf3b314a917a58f",
    ),
];

#[test]
fn spiral_msgs_hashes_match_an_independent_computation() {
    for (name, want) in SPIRAL_MSGS_HASHES {
        assert_eq!(msgs::type_hash(name), want, "{name}");
    }
    // And the Python computation itself, where a python3 is at hand: it must still
    // print exactly these (so the constants above cannot drift from the .msg files).
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = match std::process::Command::new("python3")
        .arg(root.join("tests/ros2_peer/type_hash.py"))
        .arg(root.join("config/ros2/spiral_msgs/msg"))
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            eprintln!(
                "spiral_msgs_hashes_match_an_independent_computation: python3 part SKIPPED: {e}"
            );
            return;
        }
    };
    assert!(
        out.status.success(),
        "type_hash.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let printed: Vec<(String, String)> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| {
            let (n, h) = l.split_once(' ').unwrap();
            (n.to_string(), h.to_string())
        })
        .collect();
    let want: Vec<(String, String)> = SPIRAL_MSGS_HASHES
        .iter()
        .map(|(n, h)| (n.to_string(), h.to_string()))
        .collect();
    assert_eq!(printed, want);
}

#[test]
fn the_spiral_msgs_package_lists_every_message() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config/ros2/spiral_msgs");
    let cmake = std::fs::read_to_string(root.join("CMakeLists.txt")).unwrap();
    let pkg = std::fs::read_to_string(root.join("package.xml")).unwrap();
    let mut files: Vec<String> = std::fs::read_dir(root.join("msg"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "OilState.msg",
            "SpiralAdvice.msg",
            "SpiralCandidate.msg",
            "SpiralPrediction.msg",
            "SpiralWarning.msg",
            "Vector1X.msg"
        ]
    );
    for f in &files {
        assert!(
            cmake.contains(&format!("\"msg/{f}\"")),
            "CMakeLists.txt lacks msg/{f}"
        );
        let name = format!("spiral_msgs/msg/{}", f.trim_end_matches(".msg"));
        assert!(msgs::library().type_hash(&name).is_ok(), "{name}");
    }
    assert!(pkg.contains("<depend>builtin_interfaces</depend>"));
    assert!(pkg.contains("<member_of_group>rosidl_interface_packages</member_of_group>"));
}
