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
        if key_prefix.is_empty()
            || key_prefix.starts_with('/')
            || key_prefix.ends_with('/')
            || key_prefix.contains(['*', '$', '?', '#'])
        {
            return Err(ConfigFileError::Invalid(format!(
                "{origin}: field `zenoh.key_prefix` must be a plain key without wildcards or leading/trailing '/', got {key_prefix:?}."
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
                if !ep.contains('/') {
                    return Err(ConfigFileError::Invalid(format!(
                        "{origin}: `{field}` endpoint {ep:?} is not of the form PROTOCOL/ADDRESS (e.g. tcp/127.0.0.1:7447)."
                    )));
                }
            }
        }
        Ok(zenoh)
    }
}
