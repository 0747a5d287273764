//! `/diagnostics` from the daemon's status (INTERFACES.md "ROS 2"): one
//! `DiagnosticStatus` per machine and one per hot-spot candidate of its model, so that
//! `rqt_robot_monitor`, the diagnostic aggregator or `ros2 topic echo /diagnostics`
//! show the monitor without a plugin. Levels: normal = OK, watch and warning = WARN,
//! alarm = ERROR, no data (never a sample, or every probe stale) = STALE.
//!
//! Built from the status JSON the shell answers (the Monitor's `MachineStatus` plus
//! counters), read field by field, so a field the Monitor adds later costs nothing. The
//! alarm management's state (`alarms`) adds `alarm_annunciation`,
//! `alarm_shelved_until_ns`, `alarm_shelved_by`, `alarm_suppressed`,
//! `alarm_out_of_service` and `alarm_probes_out_of_service`; the level stays the
//! machine's (a shelved alarm is still an alarm).

use serde_json::Value;

use super::msgs::{DiagnosticArray, DiagnosticStatus, level};
use crate::daemon::transport::StatusReport;

/// Prefix of every status name (the node's name, as ROS 2 diagnostics name components).
pub const NAME_PREFIX: &str = "spiralwatch";

/// A number as a key-value (shortest round-trip form), `n/a` when absent or not finite.
fn num(v: Option<&Value>) -> String {
    match v.and_then(Value::as_f64) {
        Some(x) if x.is_finite() => format!("{x}"),
        _ => "n/a".into(),
    }
}

/// A string as a key-value, `n/a` when absent.
fn text(v: Option<&Value>) -> String {
    v.and_then(Value::as_str).unwrap_or("n/a").to_string()
}

/// The diagnostic level of a monitor level (`normal` ... `alarm`).
pub fn level_of(monitor_level: &str) -> u8 {
    match monitor_level {
        "normal" => level::OK,
        "watch" | "warning" => level::WARN,
        "alarm" => level::ERROR,
        _ => level::STALE,
    }
}

/// Whether the machine has no usable data: no sample yet, or every probe stale.
fn stale(st: &Value) -> bool {
    if st.get("stamp_ns").is_none_or(Value::is_null) {
        return true;
    }
    match st.get("probes").and_then(Value::as_array) {
        Some(p) if !p.is_empty() => p
            .iter()
            .all(|p| p.get("stale").and_then(Value::as_bool).unwrap_or(false)),
        _ => false,
    }
}

/// The statuses of one machine: itself, then each hot-spot candidate.
fn machine_statuses(r: &StatusReport, out: &mut Vec<DiagnosticStatus>) {
    let st = &r.json;
    let machine = r.machine.as_str();
    let mon_level = st.get("level").and_then(Value::as_str).unwrap_or("normal");
    let is_stale = stale(st);
    let lvl = if is_stale {
        level::STALE
    } else {
        level_of(mon_level)
    };
    let m = st.get("measured").filter(|m| !m.is_null());
    let identified = st.get("identified").filter(|i| !i.is_null());
    let best = st.get("best_candidate").and_then(Value::as_str);
    let ci = m.and_then(|m| m.get("growth_rate_ci95"));
    let ci_s = match ci.and_then(Value::as_array) {
        Some(a) if a.len() == 2 => format!("[{}, {}]", num(a.first()), num(a.get(1))),
        _ => "n/a".into(),
    };
    let stale_probes: Vec<&str> = st
        .get("probes")
        .and_then(Value::as_array)
        .map(|ps| {
            ps.iter()
                .filter(|p| p.get("stale").and_then(Value::as_bool).unwrap_or(false))
                .filter_map(|p| p.get("probe").and_then(Value::as_str))
                .collect()
        })
        .unwrap_or_default();
    let counters = st.get("counters");
    let message = if is_stale {
        if st.get("stamp_ns").is_none_or(Value::is_null) {
            "no data received yet".to_string()
        } else {
            format!(
                "no recent data: every probe is stale ({})",
                stale_probes.join(", ")
            )
        }
    } else {
        let mut s = format!("level {mon_level}");
        if let Some(m) = m {
            let g = m.get("growth_rate_per_s").and_then(Value::as_f64);
            let dir = m.get("direction").and_then(Value::as_str);
            if let Some(g) = g {
                s.push_str(&format!(
                    "; measured spiral growth rate {g:.3e} 1/s{}",
                    dir.map(|d| format!(", {}", d.replace('_', " ")))
                        .unwrap_or_default()
                ));
            }
        }
        if let Some(t) = st.get("time_to_danger_s").and_then(Value::as_f64) {
            s.push_str(&format!("; danger amplitude in {t:.0} s"));
        }
        if let Some(b) = best {
            s.push_str(&format!("; best candidate {b}"));
        }
        s
    };
    let values = vec![
        ("level".to_string(), mon_level.to_string()),
        ("condition".into(), text(st.get("condition"))),
        (
            "acknowledged".into(),
            st.get("acknowledged")
                .and_then(Value::as_bool)
                .map_or("n/a".into(), |b| b.to_string()),
        ),
        (
            "growth_rate_per_s".into(),
            num(m.and_then(|m| m.get("growth_rate_per_s"))),
        ),
        ("growth_rate_ci95_per_s".into(), ci_s),
        (
            "spiral_period_s".into(),
            num(m.and_then(|m| m.get("spiral_period_s"))),
        ),
        ("direction".into(), text(m.and_then(|m| m.get("direction")))),
        (
            "amplitude_um_pp".into(),
            num(m.and_then(|m| m.get("amplitude_um_pp"))),
        ),
        ("best_candidate".into(), best.unwrap_or("n/a").to_string()),
        (
            "stability_margin".into(),
            num(identified.and_then(|i| i.get("margin"))),
        ),
        ("time_to_danger_s".into(), num(st.get("time_to_danger_s"))),
        ("speed_rpm".into(), num(st.get("speed_rpm"))),
        (
            "nearest_critical_speed_rpm".into(),
            num(st
                .get("nearest_critical_speed")
                .and_then(|c| c.get("speed_rpm"))),
        ),
        (
            "critical_speed_separation_percent".into(),
            num(st
                .get("nearest_critical_speed")
                .and_then(|c| c.get("separation_percent"))),
        ),
        (
            "oil_inlet_temperature_c".into(),
            num(st.get("oil_inlet_temperature_c")),
        ),
        ("alert_um_pp".into(), num(st.get("alert_um_pp"))),
        ("danger_um_pp".into(), num(st.get("danger_um_pp"))),
        (
            "stale_probes".into(),
            if stale_probes.is_empty() {
                "none".into()
            } else {
                stale_probes.join(",")
            },
        ),
        (
            "samples_accepted".into(),
            num(counters.and_then(|c| c.get("accepted"))),
        ),
        (
            "samples_rejected".into(),
            num(counters.and_then(|c| c.get("rejected"))),
        ),
        ("stamp_ns".into(), num(st.get("stamp_ns"))),
    ];
    let mut values = values;
    values.extend(alarm_values(st.get("alarms")));
    out.push(DiagnosticStatus {
        level: lvl,
        name: format!("{NAME_PREFIX}: {machine}"),
        message,
        hardware_id: machine.to_string(),
        values,
    });

    // One status per hot-spot candidate: WARN when the model predicts an increasing
    // spiral for it here (or the identified margin is negative); the candidate the
    // measured spiral is attributed to carries the machine's level when that is worse.
    for p in st
        .get("predicted")
        .and_then(Value::as_array)
        .into_iter()
        .flatten()
    {
        let Some(hs) = p.get("hot_spot").and_then(Value::as_str) else {
            continue;
        };
        let alpha = p.get("alpha_per_s").and_then(Value::as_f64);
        // Its entry in the Monitor's ranking (match score, shape, eigenvalue distance).
        let rank = st
            .get("ranking")
            .and_then(Value::as_array)
            .into_iter()
            .flatten()
            .find(|r| r.get("hot_spot").and_then(Value::as_str) == Some(hs));
        let margin = identified
            .filter(|i| i.get("hot_spot").and_then(Value::as_str) == Some(hs))
            .and_then(|i| i.get("margin"));
        let unstable = alpha.is_some_and(|a| a > 0.0)
            || margin.and_then(Value::as_f64).is_some_and(|m| m < 0.0);
        let mut l = if unstable { level::WARN } else { level::OK };
        if best == Some(hs) && !is_stale {
            l = l.max(level_of(mon_level));
        }
        if is_stale {
            l = level::STALE;
        }
        let message = match (is_stale, unstable) {
            (true, _) => "no recent data".to_string(),
            (false, true) => format!(
                "model predicts an increasing spiral (alpha {} 1/s)",
                num(p.get("alpha_per_s"))
            ),
            (false, false) => format!(
                "model predicts a decreasing spiral (alpha {} 1/s)",
                num(p.get("alpha_per_s"))
            ),
        };
        out.push(DiagnosticStatus {
            level: l,
            name: format!("{NAME_PREFIX}: {machine}/{hs}"),
            message,
            hardware_id: machine.to_string(),
            values: vec![
                ("hot_spot".into(), hs.to_string()),
                ("alpha_per_s".into(), num(p.get("alpha_per_s"))),
                ("spiral_period_s".into(), num(p.get("spiral_period_s"))),
                ("direction".into(), text(p.get("direction"))),
                ("speed_rpm".into(), num(p.get("speed_rpm"))),
                (
                    "oil_inlet_temperature_c".into(),
                    num(p.get("oil_inlet_temperature_c")),
                ),
                ("best_candidate".into(), (best == Some(hs)).to_string()),
                (
                    "match_score".into(),
                    num(rank.and_then(|r| r.get("match_score"))),
                ),
                (
                    "shape_correlation".into(),
                    num(rank.and_then(|r| r.get("shape_correlation"))),
                ),
                (
                    "eigenvalue_distance".into(),
                    num(rank.and_then(|r| r.get("eigenvalue_distance"))),
                ),
                ("stability_margin".into(), num(margin)),
            ],
        });
    }
}

/// The DiagnosticArray of every machine in `reports`, stamped `stamp_ns`.
pub fn diagnostics(reports: &[StatusReport], stamp_ns: i64) -> DiagnosticArray {
    let mut status = Vec::new();
    for r in reports {
        machine_statuses(r, &mut status);
    }
    DiagnosticArray {
        stamp_ns,
        frame_id: String::new(),
        status,
    }
}

/// Each machine's monitor level in `reports`, to tell when diagnostics must go out
/// at once (a level change) rather than at the next 1 Hz tick.
pub fn levels(a: &DiagnosticArray) -> Vec<(String, u8)> {
    a.status.iter().map(|s| (s.name.clone(), s.level)).collect()
}

/// The alarm management's key-values of a machine's status (`alarms`): why its alarm
/// is not annunciated (`annunciated`, `shelved`, `suppressed`, `out_of_service`), the
/// shelf's end (ns) and who shelved it, the suppressing machine state, the probes out
/// of service.
fn alarm_values(a: Option<&Value>) -> Vec<(String, String)> {
    let Some(a) = a.filter(|a| a.is_object()) else {
        return Vec::new();
    };
    let text = |v: Option<&Value>| {
        v.and_then(Value::as_str)
            .map_or_else(|| "none".to_string(), str::to_string)
    };
    let shelf = a.get("shelved").filter(|s| !s.is_null());
    let probes: Vec<&str> = a
        .get("probes_out_of_service")
        .and_then(Value::as_object)
        .map(|m| m.keys().map(String::as_str).collect())
        .unwrap_or_default();
    vec![
        (
            "alarm_annunciation".into(),
            a.get("annunciation")
                .and_then(Value::as_str)
                .unwrap_or("annunciated")
                .to_string(),
        ),
        (
            "alarm_shelved_until_ns".into(),
            shelf
                .and_then(|s| s.get("until_ns"))
                .and_then(Value::as_i64)
                .map_or_else(|| "none".into(), |t| t.to_string()),
        ),
        (
            "alarm_shelved_by".into(),
            text(shelf.and_then(|s| s.get("operator"))),
        ),
        ("alarm_suppressed".into(), text(a.get("suppressed"))),
        (
            "alarm_out_of_service".into(),
            a.get("out_of_service")
                .is_some_and(|o| !o.is_null())
                .to_string(),
        ),
        (
            "alarm_probes_out_of_service".into(),
            if probes.is_empty() {
                "none".into()
            } else {
                probes.join(",")
            },
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn report(v: Value) -> StatusReport {
        StatusReport {
            machine: v["machine"].as_str().unwrap().to_string(),
            json: v,
        }
    }

    #[test]
    fn machine_and_candidates_get_their_levels() {
        let r = report(json!({
            "machine": "tg1", "level": "alarm", "condition": "alarm", "acknowledged": false,
            "stamp_ns": 5, "speed_rpm": 3000.0, "oil_inlet_temperature_c": 40.0,
            "measured": {"growth_rate_per_s": 2e-4, "growth_rate_ci95": [1e-4, 3e-4],
                "spiral_period_s": 5400.0, "direction": "with_rotation",
                "amplitude_um_pp": 150.0, "fit_window_s": 3600.0, "samples": 100},
            "time_to_danger_s": 1200.0, "best_candidate": "B8-journal",
            "ranking": [{"hot_spot": "B8-journal", "match_score": 0.97,
                "shape_correlation": 0.999, "eigenvalue_distance": 0.7}],
            "identified": {"hot_spot": "B8-journal", "p": 1.0, "q_per_s": 1.0, "margin": -0.2},
            "predicted": [
                {"hot_spot": "B8-journal", "alpha_per_s": 1.9e-4, "spiral_period_s": 5395.0,
                 "direction": "with_rotation", "speed_rpm": 3000.0, "oil_inlet_temperature_c": 40.0},
                {"hot_spot": "sliprings", "alpha_per_s": -3e-4, "spiral_period_s": 900.0,
                 "direction": "against_rotation", "speed_rpm": 3000.0, "oil_inlet_temperature_c": null}
            ],
            "nearest_critical_speed": {"speed_rpm": 2917.5, "frequency_hz": 48.625,
                "damping_ratio": 0.074, "whirl": "backward", "oil_inlet_temperature_c": 40.0,
                "separation_rpm": -82.5, "separation_percent": 2.75},
            "alert_um_pp": 165.0, "danger_um_pp": 250.0,
            "probes": [{"probe": "B8X", "stale": false}, {"probe": "B8Y", "stale": true}],
            "counters": {"accepted": 10, "rejected": 2}
        }));
        let a = diagnostics(&[r], 7);
        assert_eq!(a.status.len(), 3);
        let m = &a.status[0];
        assert_eq!((m.level, m.hardware_id.as_str()), (level::ERROR, "tg1"));
        assert_eq!(m.value("growth_rate_per_s"), Some("0.0002"));
        assert_eq!(m.value("best_candidate"), Some("B8-journal"));
        assert_eq!(m.value("stability_margin"), Some("-0.2"));
        assert_eq!(m.value("time_to_danger_s"), Some("1200"));
        assert_eq!(m.value("nearest_critical_speed_rpm"), Some("2917.5"));
        assert_eq!(m.value("critical_speed_separation_percent"), Some("2.75"));
        assert_eq!(m.value("stale_probes"), Some("B8Y"));
        assert_eq!(a.status[1].name, "spiralwatch: tg1/B8-journal");
        assert_eq!(a.status[1].level, level::ERROR);
        assert_eq!(a.status[2].level, level::OK);
        assert_eq!(a.status[2].value("oil_inlet_temperature_c"), Some("n/a"));
        assert_eq!(a.status[1].value("match_score"), Some("0.97"));
        assert_eq!(a.status[1].value("shape_correlation"), Some("0.999"));
        assert_eq!(a.status[1].value("eigenvalue_distance"), Some("0.7"));
        assert_eq!(a.status[2].value("match_score"), Some("n/a"));
    }

    #[test]
    fn the_alarm_management_shows_as_key_values() {
        let r = report(json!({"machine": "tg1", "level": "alarm", "stamp_ns": 9,
            "probes": [{"probe": "B8X", "stale": false}],
            "alarms": {"annunciation": "shelved", "suppressed": null, "out_of_service": null,
                "shelved": {"until_ns": 1234, "operator": "alice", "since_ns": 1, "reason": "x"},
                "probes_out_of_service": {"B8Y": {"since_ns": 1, "operator": "bob", "reason": "y"}}}}));
        let m = &diagnostics(&[r], 0).status[0];
        assert_eq!(m.value("alarm_annunciation"), Some("shelved"));
        assert_eq!(m.value("alarm_shelved_until_ns"), Some("1234"));
        assert_eq!(m.value("alarm_shelved_by"), Some("alice"));
        assert_eq!(m.value("alarm_suppressed"), Some("none"));
        assert_eq!(m.value("alarm_out_of_service"), Some("false"));
        assert_eq!(m.value("alarm_probes_out_of_service"), Some("B8Y"));
        // A status without the section (replay, an older daemon) adds none.
        let r = report(json!({"machine": "tg1", "level": "normal", "stamp_ns": 9, "probes": []}));
        assert_eq!(
            diagnostics(&[r], 0).status[0].value("alarm_annunciation"),
            None
        );
    }

    #[test]
    fn no_data_is_stale() {
        let r = report(
            json!({"machine": "tg2", "level": "normal", "stamp_ns": null,
            "probes": [{"probe": "B1X", "stale": false}]}),
        );
        let a = diagnostics(&[r], 0);
        assert_eq!(a.status[0].level, level::STALE);
        let r = report(json!({"machine": "tg2", "level": "watch", "stamp_ns": 9,
            "probes": [{"probe": "B1X", "stale": true}]}));
        assert_eq!(diagnostics(&[r], 0).status[0].level, level::STALE);
        let r = report(json!({"machine": "tg2", "level": "watch", "stamp_ns": 9,
            "probes": [{"probe": "B1X", "stale": false}]}));
        assert_eq!(diagnostics(&[r], 0).status[0].level, level::WARN);
    }
}
