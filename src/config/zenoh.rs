//! The `[zenoh]` section of the daemon config: the Zenoh session's mode, endpoints,
//! scouting, json5 passthrough file, key prefix and session bound, validated into
//! [`ZenohSettings`] (command-line endpoints win over the file's). Kept apart from the
//! rest of the file so a transport setting is found under its own name.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::error::{ConfigFileError, within_int};

/// Default of `zenoh.max_sessions`.
pub const DEFAULT_MAX_SESSIONS: u64 = 64;
/// Bounds of `zenoh.max_sessions`, sessions.
pub const MAX_SESSIONS: (u64, u64) = (1, 1000);
/// Most endpoints in `zenoh.listen` or `zenoh.connect`.
pub const MAX_ENDPOINTS: usize = 64;

/// `[zenoh]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawZenoh {
    #[serde(default = "super::yes")]
    enabled: bool,
    mode: Option<String>,
    #[serde(default)]
    listen: Vec<String>,
    #[serde(default)]
    connect: Vec<String>,
    multicast_scouting: Option<bool>,
    gossip_scouting: Option<bool>,
    config_file: Option<PathBuf>,
    key_prefix: Option<String>,
    #[serde(default = "default_max_sessions")]
    max_sessions: u64,
}

impl Default for RawZenoh {
    // A config without a [zenoh] table gets the same as an empty one: enabled.
    fn default() -> Self {
        toml::from_str("").expect("empty zenoh table")
    }
}

fn default_max_sessions() -> u64 {
    DEFAULT_MAX_SESSIONS
}

/// Zenoh mode of the daemon's session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZenohMode {
    /// Embedded peer: no router needed (the default).
    Peer,
    /// Client of one or more routers (`connect` endpoints).
    Client,
    /// The daemon is itself a router.
    Router,
}

impl ZenohMode {
    /// The zenoh config spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

/// Zenoh transport settings. Fields left unset keep what the json5 passthrough file
/// (or zenoh's defaults) say; set fields override it.
#[derive(Debug, Clone, PartialEq)]
pub struct ZenohSettings {
    /// Whether the Zenoh transport runs at all.
    pub enabled: bool,
    /// Session mode; None keeps the json5 file's (zenoh's default is peer).
    pub mode: Option<ZenohMode>,
    /// Listen endpoints, e.g. `tcp/127.0.0.1:7447`; empty keeps the file's.
    pub listen: Vec<String>,
    /// Connect endpoints (peers or routers); empty keeps the file's.
    pub connect: Vec<String>,
    /// Multicast scouting on/off; None keeps the file's.
    pub multicast_scouting: Option<bool>,
    /// Gossip scouting (peers learn of each other through the peers they reach) on/off;
    /// None keeps the file's (zenoh's default is on).
    pub gossip_scouting: Option<bool>,
    /// A zenoh json5 config file for everything else (TLS, auth, ACL, ...).
    pub config_file: Option<PathBuf>,
    /// Key prefix of every key (INTERFACES.md: `spiral`).
    pub key_prefix: String,
    /// Most zenoh sessions (peers, routers, clients) connected to the daemon at once
    /// (zenoh's `transport/unicast/max_sessions`); bounds the memory peers can hold.
    pub max_sessions: u64,
}

impl RawZenoh {
    /// Validates the section; `listen`, `connect` and `config_file` are the command
    /// line's (empty or None: the file's stay), `resolve` makes the file's paths
    /// absolute. Err: one sentence naming the field and the value.
    pub(super) fn settings(
        self,
        origin: &str,
        resolve: impl Fn(&Path) -> PathBuf,
        listen: &[String],
        connect: &[String],
        config_file: Option<&PathBuf>,
    ) -> Result<ZenohSettings, ConfigFileError> {
        let mode = match self.mode.as_deref() {
            None => None,
            Some("peer") => Some(ZenohMode::Peer),
            Some("client") => Some(ZenohMode::Client),
            Some("router") => Some(ZenohMode::Router),
            Some(other) => {
                return Err(ConfigFileError::Invalid(format!(
                    "{origin}: field `zenoh.mode` must be \"peer\", \"client\" or \"router\", got {other:?}."
                )));
            }
        };
        let key_prefix = self.key_prefix.unwrap_or_else(|| "spiral".into());
        if let Some(why) = key_prefix_problem(&key_prefix) {
            return Err(ConfigFileError::Invalid(format!(
                "{origin}: field `zenoh.key_prefix` must be a plain key without wildcards or leading/trailing '/' ({why}), got {key_prefix:?}."
            )));
        }
        let mut zenoh = ZenohSettings {
            enabled: self.enabled,
            mode,
            listen: self.listen,
            connect: self.connect,
            multicast_scouting: self.multicast_scouting,
            gossip_scouting: self.gossip_scouting,
            config_file: self.config_file.as_deref().map(resolve),
            key_prefix,
            max_sessions: self.max_sessions,
        };
        within_int(
            origin,
            "zenoh.max_sessions",
            zenoh.max_sessions,
            MAX_SESSIONS,
        )?;
        if !listen.is_empty() {
            zenoh.listen = listen.to_vec();
        }
        if !connect.is_empty() {
            zenoh.connect = connect.to_vec();
        }
        if let Some(f) = config_file {
            zenoh.config_file = Some(f.clone());
        }
        for (field, eps) in [
            ("zenoh.listen", &zenoh.listen),
            ("zenoh.connect", &zenoh.connect),
        ] {
            if eps.len() > MAX_ENDPOINTS {
                return Err(ConfigFileError::Invalid(format!(
                    "{origin}: `{field}` lists {} endpoints, at most {MAX_ENDPOINTS} are allowed.",
                    eps.len()
                )));
            }
            for ep in eps {
                if let Some(why) = endpoint_problem(ep, field == "zenoh.listen") {
                    return Err(ConfigFileError::Invalid(format!(
                        "{origin}: `{field}` endpoint {ep:?} {why}."
                    )));
                }
            }
        }
        Ok(zenoh)
    }
}

/// Why `p` cannot prefix the daemon's keys (None: it can). Zenoh refuses empty chunks
/// (`a//b`), wildcards and the verbatim marker in the keys the daemon declares, which
/// used to surface only at start ("cannot subscribe to a//b/tg1/ack").
pub fn key_prefix_problem(p: &str) -> Option<&'static str> {
    if p.is_empty() {
        Some("it is empty")
    } else if p.starts_with('/') || p.ends_with('/') {
        Some("it starts or ends with '/'")
    } else if p.contains("//") {
        Some("it has an empty segment, '//'")
    } else if p.contains(['*', '$', '?', '#']) {
        Some("it has a wildcard or one of '$', '?', '#'")
    } else if p.chars().any(char::is_control) {
        Some("it has a control character")
    } else {
        None
    }
}

/// The protocols this build's zenoh speaks (its `transport_*` features).
pub const PROTOCOLS: [&str; 3] = ["tcp", "tls", "udp"];

/// Why `ep` is not an endpoint this build can listen on (`listen`) or connect to (None:
/// it is): `PROTOCOL/HOST:PORT` with a protocol of [`PROTOCOLS`], a port, an IP address or
/// a host name (one to listen on must resolve now), optional `?metadata` and `#config`.
/// Zenoh itself would accept some of these and then listen nowhere without a word
/// (`tcp/not-an-address`), or fail only at start (`xyz/127.0.0.1:17499`).
pub fn endpoint_problem(ep: &str, listen: bool) -> Option<String> {
    let Some((proto, rest)) = ep.split_once('/') else {
        return Some("is not of the form PROTOCOL/ADDRESS (e.g. tcp/127.0.0.1:7447)".into());
    };
    if !PROTOCOLS.contains(&proto) {
        return Some(format!(
            "has protocol {proto:?}; this build speaks {}",
            PROTOCOLS.join(", ")
        ));
    }
    let addr = rest.split(['?', '#']).next().unwrap_or_default();
    let Some((host, port)) = addr.rsplit_once(':') else {
        return Some(format!(
            "has address {addr:?} without a port (HOST:PORT, e.g. 127.0.0.1:7447)"
        ));
    };
    if port.parse::<u16>().is_err() {
        return Some(format!("has port {port:?}, not a number from 0 to 65535"));
    }
    let host = host
        .strip_prefix('[')
        .and_then(|h| h.strip_suffix(']'))
        .unwrap_or(host);
    if host.is_empty() {
        return Some("has no host (HOST:PORT, e.g. 127.0.0.1:7447)".into());
    }
    if host.parse::<std::net::IpAddr>().is_ok() {
        return None;
    }
    let name_ok = host.len() <= 253
        && host.split('.').all(|l| {
            !l.is_empty()
                && l.len() <= 63
                && l.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')
                && !l.starts_with('-')
                && !l.ends_with('-')
        });
    if !name_ok {
        return Some(format!(
            "has host {host:?}, neither an IP address nor a host name"
        ));
    }
    if listen {
        use std::net::ToSocketAddrs;
        if (host, 0u16)
            .to_socket_addrs()
            .map_or(true, |mut a| a.next().is_none())
        {
            return Some(format!(
                "has host {host:?}, which does not resolve to an address of this host to listen on"
            ));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each endpoint used to pass `--check` (or fail only at start): refused now with
    /// what is wrong; good ones pass.
    #[test]
    fn endpoints_are_checked_before_start() {
        for (ep, why) in [
            ("tcp/not-an-address", "without a port"),
            ("xyz/127.0.0.1:17499", "protocol \"xyz\""),
            ("tcp127.0.0.1:7447", "PROTOCOL/ADDRESS"),
            ("tcp/127.0.0.1:99999", "port \"99999\""),
            ("tcp/:7447", "no host"),
            ("tcp/bad_host!:7447", "neither an IP address"),
        ] {
            let e = endpoint_problem(ep, true).unwrap_or_else(|| panic!("{ep} accepted"));
            assert!(e.contains(why), "{ep}: {e}");
        }
        for ep in [
            "tcp/127.0.0.1:7447",
            "tcp/[::1]:0",
            "udp/0.0.0.0:7447",
            "tls/localhost:7447",
            "tcp/127.0.0.1:7447#iface=lo",
        ] {
            assert_eq!(endpoint_problem(ep, true), None, "{ep}");
        }
        // A name to connect to need not resolve at check time.
        assert_eq!(
            endpoint_problem("tcp/router.plant.example:7447", false),
            None
        );
    }

    #[test]
    fn key_prefixes_zenoh_would_refuse_are_refused() {
        for p in ["a//b", "", "/a", "a/", "a/*", "a$b", "a\nb"] {
            assert!(key_prefix_problem(p).is_some(), "{p:?}");
        }
        for p in ["spiral", "plant/unit1", "a-b_c.d"] {
            assert_eq!(key_prefix_problem(p), None, "{p:?}");
        }
    }
}
