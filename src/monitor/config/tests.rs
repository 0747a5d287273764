//! Unit tests of the parent module.

use super::*;

const MINIMAL: &str = r#"
machine = "m1"
rotation = "h_to_v"
speed_class_rpm = 3000
[[probes]]
id = "P1"
bearing = "B1"
angle_deg = 45
"#;

#[test]
fn iso_defaults_fill_thresholds() {
    let c = MachineConfig::from_toml_str(MINIMAL, "m1.toml").unwrap();
    assert_eq!(c.alert(), 165.0);
    assert_eq!(c.danger(), 240.0);
    assert_eq!(c.min_speed(), 300.0);
}

#[test]
fn unknown_field_is_named() {
    let text = format!("{MINIMAL}\nbogus = 1\n");
    let e = MachineConfig::from_toml_str(&text, "m1.toml").unwrap_err();
    let s = e.to_string();
    assert!(s.contains("m1.toml") && s.contains("bogus"), "{s}");
}

#[test]
fn missing_field_is_named() {
    let text = MINIMAL.replace("rotation = \"h_to_v\"\n", "");
    let s = MachineConfig::from_toml_str(&text, "m1.toml")
        .unwrap_err()
        .to_string();
    assert!(s.contains("rotation"), "{s}");
}

#[test]
fn bad_values_name_the_field() {
    let cases = [
        ("[levels]\non_delay_s = -1", "levels.on_delay_s"),
        ("[fit]\nwindow_s = 0", "fit.window_s"),
        ("danger_um_pp = 100", "danger_um_pp"),
    ];
    for (extra, field) in cases {
        // Put top-level keys before the probe table.
        let text = if extra.starts_with('[') {
            format!("{MINIMAL}\n{extra}\n")
        } else {
            format!("{extra}\n{MINIMAL}")
        };
        let e = MachineConfig::from_toml_str(&text, "m1.toml").unwrap_err();
        assert_eq!(e.field, field, "{e}");
    }
    let no_class = MINIMAL.replace("3000", "2500");
    let e = MachineConfig::from_toml_str(&no_class, "m1.toml").unwrap_err();
    assert_eq!(e.field, "alert_um_pp");
    let dup = format!("{MINIMAL}\n[[probes]]\nid = \"P1\"\nnode = 3\nangle_deg = 0\n");
    let e = MachineConfig::from_toml_str(&dup, "m1.toml").unwrap_err();
    assert_eq!(e.field, "probes[1].id");
}
