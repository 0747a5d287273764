//! The fleet settings of a daemon (SPEC.md "Deployment and scale"): which machines it
//! takes input for (`partition`), who it is (`daemon_id`), and whether it runs alone or
//! as one member of a hot-standby pair (`role`, `group`, `takeover_s`).
//!
//! A partition is a list of machine-id patterns, each one Zenoh key-expression chunk
//! (`tg1`, `unit3-$*`, `*`): the daemon subscribes to `<prefix>/<pattern>/vector1x/*`,
//! `<prefix>/<pattern>/oil/*` and `<prefix>/<pattern>/ack` for each, so a router sends
//! it only its own machines' traffic.

use super::ConfigFileError;
use ::zenoh::key_expr::keyexpr;

/// How a daemon shares its machines with others.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Alone: it publishes everything it computes.
    Single,
    /// One member of a hot-standby group: every member ingests the same samples, only
    /// the leader publishes warnings and status and answers queries.
    ActiveStandby,
}

impl Role {
    /// The config spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            Role::Single => "single",
            Role::ActiveStandby => "active-standby",
        }
    }
}

/// The validated fleet settings.
#[derive(Debug, Clone, PartialEq)]
pub struct FleetSettings {
    /// This daemon's id: one plain key chunk, unique on the site; in a standby group
    /// the lowest id takes a vacant lead.
    pub daemon_id: String,
    /// Single or active-standby.
    pub role: Role,
    /// Machine-id patterns this daemon takes input for (one key chunk each); None: its
    /// configured machines (`accept_unconfigured = false`) or every machine (`true`).
    pub partition: Option<Vec<String>>,
    /// Standby group name (one plain key chunk): members of a group back each other up.
    pub group: String,
    /// Longest time from the leader's loss to the standby's takeover, s: the Zenoh link
    /// lease is set below it so that a cut link is noticed in time.
    pub takeover_s: f64,
}

/// Most patterns in `partition`.
pub const MAX_PATTERNS: usize = 256;
/// Bounds of `takeover_s`, s.
pub const TAKEOVER_S: (f64, f64) = (0.5, 600.0);
/// Default of `takeover_s`, s.
pub const DEFAULT_TAKEOVER_S: f64 = 5.0;
/// Longest daemon id or group name, bytes.
pub const MAX_NAME_BYTES: usize = 64;

/// A plain key chunk (no wildcard, no '/', not verbatim `@`), at most 64 bytes: None,
/// or what is wrong with it.
fn plain_chunk_problem(s: &str) -> Option<String> {
    if s.is_empty() {
        return Some("is empty".into());
    }
    if s.len() > MAX_NAME_BYTES {
        return Some(format!("is longer than {MAX_NAME_BYTES} bytes"));
    }
    if s.contains(['/', '*', '$', '?', '#', '@']) || s.chars().any(char::is_whitespace) {
        return Some(
            "must be one plain key chunk (no '/', '*', '$', '?', '#', '@' or spaces)".into(),
        );
    }
    if keyexpr::new(s).is_err() {
        return Some("is not a valid Zenoh key chunk".into());
    }
    None
}

/// The default daemon id: `<hostname>-<pid>` made a plain key chunk.
fn default_daemon_id() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "spiralwatch".into());
    let host: String = host
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .take(40)
        .collect();
    format!("{host}-{}", std::process::id())
}

/// A group name derived from the partition (or the machines): `g-` and 16 hex digits
/// of an FNV-1a hash of the sorted list, so both members of a pair configured alike
/// land in the same group without naming it.
fn derived_group(items: &[String]) -> String {
    let mut v: Vec<&str> = items.iter().map(String::as_str).collect();
    v.sort_unstable();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for s in v {
        for b in s.bytes().chain(std::iter::once(0u8)) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("g-{h:016x}")
}

/// What the config file says, before validation.
pub(super) struct RawFleet {
    pub partition: Option<Vec<String>>,
    pub daemon_id: Option<String>,
    pub role: Option<String>,
    pub group: Option<String>,
    pub takeover_s: Option<f64>,
}

/// Validates the fleet fields of `origin` against its machines. Err: one sentence
/// naming the field and the value.
pub(super) fn validate(
    origin: &str,
    raw: RawFleet,
    machines: &[String],
) -> Result<FleetSettings, ConfigFileError> {
    let bad = |msg: String| Err(ConfigFileError::Invalid(format!("{origin}: {msg}")));
    let role = match raw.role.as_deref() {
        None | Some("single") => Role::Single,
        Some("active-standby") => Role::ActiveStandby,
        Some(other) => {
            return bad(format!(
                "field `role` must be \"single\" or \"active-standby\", got {other:?}."
            ));
        }
    };
    let daemon_id = match raw.daemon_id {
        Some(id) => {
            if let Some(why) = plain_chunk_problem(&id) {
                return bad(format!("field `daemon_id` {id:?} {why}."));
            }
            id
        }
        None if role == Role::ActiveStandby => {
            return bad(
                "field `daemon_id` is required with `role = \"active-standby\"` (the lowest id of a group takes a vacant lead, so it must not change across restarts)."
                    .into(),
            );
        }
        None => default_daemon_id(),
    };
    let takeover_s = raw.takeover_s.unwrap_or(DEFAULT_TAKEOVER_S);
    if !(takeover_s.is_finite() && takeover_s >= TAKEOVER_S.0 && takeover_s <= TAKEOVER_S.1) {
        return bad(format!(
            "field `takeover_s` must be between {} and {} s, got {takeover_s}.",
            TAKEOVER_S.0, TAKEOVER_S.1
        ));
    }
    if let Some(p) = &raw.partition {
        if p.is_empty() {
            return bad("field `partition` is empty; list at least one machine-id pattern (e.g. [\"tg1\", \"unit3-$*\"]) or leave it out.".into());
        }
        if p.len() > MAX_PATTERNS {
            return bad(format!(
                "field `partition` lists {} patterns, at most {MAX_PATTERNS} are allowed.",
                p.len()
            ));
        }
        for pat in p {
            let why = if pat.is_empty() {
                Some("is empty".to_string())
            } else if pat.contains('/') {
                Some("spans more than one key chunk ('/'); a pattern matches one machine id".into())
            } else if pat == "**" {
                Some("matches any number of chunks; use \"*\" for every machine".into())
            } else if pat.starts_with('@') {
                Some("is a verbatim chunk ('@'), reserved for the daemons' own keys".into())
            } else if pat.contains('*') && pat != "*" && !pat.contains("$*") {
                Some("uses '*' inside a chunk; Zenoh spells that \"$*\" (e.g. \"unit3-$*\")".into())
            } else {
                keyexpr::new(pat.as_str())
                    .err()
                    .map(|e| format!("is not a valid Zenoh key chunk ({e})"))
            };
            if let Some(why) = why {
                return bad(format!("field `partition`: pattern {pat:?} {why}."));
            }
        }
        for (i, a) in p.iter().enumerate() {
            for b in &p[i + 1..] {
                let (ka, kb) = (keyexpr::new(a.as_str()), keyexpr::new(b.as_str()));
                if let (Ok(ka), Ok(kb)) = (ka, kb)
                    && ka.intersects(kb)
                {
                    return bad(format!(
                        "field `partition`: patterns {a:?} and {b:?} overlap (a machine matching both would be taken twice)."
                    ));
                }
            }
        }
        for m in machines {
            let Ok(km) = keyexpr::new(m.as_str()) else {
                return bad(format!(
                    "machine {m:?} is not a valid Zenoh key chunk, so it cannot be in a partition."
                ));
            };
            let inside = p
                .iter()
                .filter_map(|pat| keyexpr::new(pat.as_str()).ok())
                .any(|kp| kp.includes(km));
            if !inside {
                return bad(format!(
                    "machine {m:?} is configured but outside the `partition` {p:?}: this daemon would never receive its samples."
                ));
            }
        }
    }
    let group = match raw.group {
        Some(g) => {
            if let Some(why) = plain_chunk_problem(&g) {
                return bad(format!("field `group` {g:?} {why}."));
            }
            g
        }
        None => derived_group(raw.partition.as_deref().unwrap_or(machines)),
    };
    Ok(FleetSettings {
        daemon_id,
        role,
        partition: raw.partition,
        group,
        takeover_s,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(p: &[&str]) -> Option<Vec<String>> {
        Some(p.iter().map(|s| s.to_string()).collect())
    }

    fn check(partition: Option<Vec<String>>, machines: &[&str]) -> Result<FleetSettings, String> {
        let m: Vec<String> = machines.iter().map(|s| s.to_string()).collect();
        validate(
            "x.toml",
            RawFleet {
                partition,
                daemon_id: Some("d1".into()),
                role: None,
                group: None,
                takeover_s: None,
            },
            &m,
        )
        .map_err(|e| e.to_string())
    }

    #[test]
    fn partitions_are_validated_with_one_sentence() {
        check(v(&["tg1", "tg2", "unit3-$*"]), &["tg1", "unit3-a"]).unwrap();
        check(v(&["*"]), &["tg1"]).unwrap();
        for (p, m, needle) in [
            (v(&[]), vec![], "is empty"),
            (v(&["a/b"]), vec![], "more than one key chunk"),
            (v(&["**"]), vec![], "any number of chunks"),
            (v(&["unit3-*"]), vec![], "\"$*\""),
            (v(&["@x"]), vec![], "verbatim"),
            (v(&["tg$*", "tg1"]), vec![], "overlap"),
            (v(&["tg1"]), vec!["tg2"], "outside the `partition`"),
        ] {
            let e = check(p.clone(), &m).unwrap_err();
            assert!(
                e.starts_with("x.toml: ") && e.contains(needle) && !e.contains('\n'),
                "{p:?}: {e}"
            );
        }
    }

    #[test]
    fn standby_needs_an_id_and_groups_derive_from_the_partition() {
        let e = validate(
            "x.toml",
            RawFleet {
                partition: None,
                daemon_id: None,
                role: Some("active-standby".into()),
                group: None,
                takeover_s: None,
            },
            &[],
        )
        .unwrap_err();
        assert!(e.to_string().contains("`daemon_id` is required"), "{e}");
        let a = check(v(&["tg2", "tg1"]), &[]).unwrap();
        let b = check(v(&["tg1", "tg2"]), &[]).unwrap();
        assert_eq!(a.group, b.group);
        assert_ne!(a.group, check(v(&["tg1"]), &[]).unwrap().group);
        assert_eq!(a.takeover_s, DEFAULT_TAKEOVER_S);
        assert!(plain_chunk_problem(&default_daemon_id()).is_none());
    }
}
