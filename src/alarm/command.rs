//! The operator's commands to the alarm management, as they come over the wire: a JSON
//! object `{"action": "shelve", "for_s": 7200, "reason": "...", "operator": "..."}`
//! (`action` one of `shelve`, `unshelve`, `out_of_service`, `in_service`; `probe`
//! for a probe out of / back in service), read into a [`Request`] or refused with one
//! sentence ([`Refused`]). Only the form is checked here; what the machine's state
//! allows is checked when the request is applied (`super::AlarmBook::command`).

use serde::Deserialize;

/// Longest operator name, characters.
pub const MAX_OPERATOR_CHARS: usize = 64;
/// Longest reason or comment, characters.
pub const MAX_TEXT_CHARS: usize = 500;
/// Largest command body read, bytes.
pub const MAX_COMMAND_BYTES: usize = 4096;

/// A command, checked for form.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// Shelve the machine's alarm for `for_s` seconds.
    Shelve {
        /// How long, s (positive, at most `[alarms] max_shelve_h`).
        for_s: f64,
        /// Who.
        operator: String,
        /// Why (required).
        reason: String,
    },
    /// Lift the shelf before it expires.
    Unshelve {
        /// Who.
        operator: String,
        /// Why (optional).
        reason: Option<String>,
    },
    /// Take the machine, or one of its probes, out of service.
    OutOfService {
        /// The probe (None: the whole machine).
        probe: Option<String>,
        /// Who.
        operator: String,
        /// Why (required).
        reason: String,
    },
    /// Return the machine, or one of its probes, to service.
    InService {
        /// The probe (None: the whole machine).
        probe: Option<String>,
        /// Who.
        operator: String,
        /// Why (optional).
        reason: Option<String>,
    },
}

impl Request {
    /// The wire name of the action.
    pub fn name(&self) -> &'static str {
        match self {
            Request::Shelve { .. } => "shelve",
            Request::Unshelve { .. } => "unshelve",
            Request::OutOfService { .. } => "out_of_service",
            Request::InService { .. } => "in_service",
        }
    }

    /// Who asked.
    pub fn operator(&self) -> &str {
        match self {
            Request::Shelve { operator, .. }
            | Request::Unshelve { operator, .. }
            | Request::OutOfService { operator, .. }
            | Request::InService { operator, .. } => operator,
        }
    }
}

/// A refused command: what was asked and by whom (as far as could be read), and why
/// not, in one sentence.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refused {
    /// The action asked for, if it could be read.
    pub requested: Option<String>,
    /// The operator, if named.
    pub operator: Option<String>,
    /// Why it was refused: one sentence.
    pub why: String,
}

/// The body as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    action: String,
    #[serde(default)]
    for_s: Option<f64>,
    #[serde(default)]
    probe: Option<String>,
    #[serde(default)]
    operator: Option<String>,
    #[serde(default)]
    reason: Option<String>,
}

/// A free-text field: trimmed, at most `max` characters, no control characters;
/// empty is None. Err: the sentence naming the field.
pub fn text(field: &str, v: Option<&str>, max: usize) -> Result<Option<String>, String> {
    let Some(v) = v.map(str::trim).filter(|v| !v.is_empty()) else {
        return Ok(None);
    };
    if v.chars().count() > max {
        return Err(format!("the {field} is longer than {max} characters."));
    }
    if v.chars().any(char::is_control) {
        return Err(format!("the {field} contains control characters."));
    }
    Ok(Some(v.to_string()))
}

/// Reads a command body. Err: what could be read of it and the one sentence why not.
pub fn parse(body: &[u8]) -> Result<Request, Refused> {
    let refuse = |requested: Option<String>, operator: Option<String>, why: String| Refused {
        requested,
        operator,
        why,
    };
    if body.len() > MAX_COMMAND_BYTES {
        return Err(refuse(
            None,
            None,
            format!(
                "the command of {} bytes is larger than {MAX_COMMAND_BYTES} bytes.",
                body.len()
            ),
        ));
    }
    let raw: Raw = serde_json::from_slice(body).map_err(|e| {
        refuse(
            None,
            None,
            format!("the command is not a JSON object of the alarm commands: {e}."),
        )
    })?;
    let requested = Some(raw.action.clone()).filter(|a| a.len() <= 32);
    let operator = text("operator", raw.operator.as_deref(), MAX_OPERATOR_CHARS)
        .map_err(|why| refuse(requested.clone(), None, why))?;
    let fail = |why: String| refuse(requested.clone(), operator.clone(), why);
    let Some(who) = operator.clone() else {
        return Err(fail("the command names no operator.".into()));
    };
    let reason = text("reason", raw.reason.as_deref(), MAX_TEXT_CHARS).map_err(&fail)?;
    let probe = text("probe", raw.probe.as_deref(), 128).map_err(&fail)?;
    let need_reason = |what: &str| fail(format!("{what} needs a reason."));
    let no_probe = |r: Request| match probe {
        Some(_) => Err(fail(format!(
            "{} applies to the whole machine, not to a probe.",
            r.name()
        ))),
        None => Ok(r),
    };
    if raw.for_s.is_some() && raw.action != "shelve" {
        return Err(fail(format!(
            "for_s belongs to shelve, not to {}.",
            raw.action
        )));
    }
    match raw.action.as_str() {
        "shelve" => {
            let for_s = raw
                .for_s
                .ok_or_else(|| fail("shelve needs a duration (for_s, seconds).".into()))?;
            if !(for_s.is_finite() && for_s > 0.0) {
                return Err(fail(format!(
                    "the shelving time must be a positive number of seconds, got {for_s}."
                )));
            }
            let reason = reason.ok_or_else(|| need_reason("shelving"))?;
            no_probe(Request::Shelve {
                for_s,
                operator: who,
                reason,
            })
        }
        "unshelve" => no_probe(Request::Unshelve {
            operator: who,
            reason,
        }),
        "out_of_service" => Ok(Request::OutOfService {
            probe,
            operator: who,
            reason: reason.ok_or_else(|| need_reason("taking out of service"))?,
        }),
        "in_service" => Ok(Request::InService {
            probe,
            operator: who,
            reason,
        }),
        other => Err(fail(format!(
            "{:?} is not an alarm command (shelve, unshelve, out_of_service, in_service).",
            clip(other, 32)
        ))),
    }
}

/// `s` cut to `max` characters (for echoing wire text in a sentence).
pub fn clip(s: &str, max: usize) -> String {
    let mut out: String = s.chars().take(max).collect();
    if s.chars().nth(max).is_some() {
        out.push_str("...");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Result<Request, Refused> {
        parse(s.as_bytes())
    }

    #[test]
    fn commands_read_and_bad_ones_are_refused_with_one_sentence() {
        assert_eq!(
            p(r#"{"action":"shelve","for_s":7200,"reason":" probe work ","operator":"alice"}"#),
            Ok(Request::Shelve {
                for_s: 7200.0,
                operator: "alice".into(),
                reason: "probe work".into()
            })
        );
        assert_eq!(
            p(r#"{"action":"out_of_service","probe":"B8X","reason":"cable","operator":"bob"}"#)
                .unwrap(),
            Request::OutOfService {
                probe: Some("B8X".into()),
                operator: "bob".into(),
                reason: "cable".into()
            }
        );
        assert!(matches!(
            p(r#"{"action":"in_service","operator":"bob"}"#),
            Ok(Request::InService {
                probe: None,
                reason: None,
                ..
            })
        ));
        for (body, says) in [
            ("not json", "not a JSON object"),
            (
                r#"{"action":"shelve","for_s":60,"reason":"x"}"#,
                "names no operator",
            ),
            (
                r#"{"action":"shelve","reason":"x","operator":"a"}"#,
                "needs a duration",
            ),
            (
                r#"{"action":"shelve","for_s":-5,"reason":"x","operator":"a"}"#,
                "positive",
            ),
            (
                r#"{"action":"shelve","for_s":60,"operator":"a"}"#,
                "shelving needs a reason",
            ),
            (
                r#"{"action":"out_of_service","operator":"a"}"#,
                "needs a reason",
            ),
            (
                r#"{"action":"unshelve","probe":"B8X","operator":"a"}"#,
                "whole machine",
            ),
            (
                r#"{"action":"reboot","operator":"a"}"#,
                "not an alarm command",
            ),
            (
                r#"{"action":"unshelve","operator":"a\u0007"}"#,
                "control characters",
            ),
            (
                r#"{"action":"in_service","for_s":3,"operator":"a"}"#,
                "belongs to shelve",
            ),
            (
                r#"{"action":"unshelve","operator":"a","extra":1}"#,
                "unknown field",
            ),
        ] {
            let e = p(body).unwrap_err();
            assert!(e.why.contains(says), "{body}: {}", e.why);
            assert!(e.why.ends_with('.'), "{}", e.why);
        }
        let long = format!(r#"{{"action":"unshelve","operator":"{}"}}"#, "x".repeat(65));
        assert!(p(&long).unwrap_err().why.contains("longer than 64"));
        let e = p(r#"{"action":"shelve","for_s":60,"operator":"carol"}"#).unwrap_err();
        assert_eq!(
            (e.requested.as_deref(), e.operator.as_deref()),
            (Some("shelve"), Some("carol"))
        );
    }
}
