//! The zenoh session: its configuration from the daemon's `[zenoh]` settings (a json5
//! passthrough file, then the explicit settings, then the limits that bound what peers
//! can make the daemon hold), and the plain session of the client tools.

use ::zenoh::{Config, Session};

use crate::config::ZenohSettings;

/// Why a zenoh session could not be configured or opened: one sentence naming the file
/// or setting; zenoh's own error is the [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum ZenohError {
    /// The json5 passthrough file is unreadable or invalid.
    #[error("zenoh config {}: {}.", path.display(), crate::daemon::redact::plain_error(&source.to_string()))]
    ConfigFile {
        /// The file.
        path: std::path::PathBuf,
        /// Zenoh's error.
        source: ::zenoh::Error,
    },
    /// A setting was refused.
    #[error("zenoh setting {key} = {value}: {}.", crate::daemon::redact::plain_error(&source.to_string()))]
    Setting {
        /// The setting's path, e.g. `listen/endpoints`.
        key: String,
        /// The value, as json5.
        value: String,
        /// Zenoh's error.
        source: ::zenoh::Error,
    },
    /// The session did not open (endpoints, TLS files, ...).
    #[error("cannot open a zenoh session: {}.", crate::daemon::redact::plain_error(&.0.to_string()))]
    Open(#[source] ::zenoh::Error),
    /// A subscription, queryable or liveliness token could not be declared.
    #[error("cannot {what} {key}: {}.", crate::daemon::redact::plain_error(&source.to_string()))]
    Declare {
        /// What was tried (`subscribe to`, `declare the queryable`, ...).
        what: &'static str,
        /// The key expression.
        key: String,
        /// Zenoh's error.
        source: ::zenoh::Error,
    },
}

impl ZenohError {
    /// A declaration of `what` on `key` failed.
    pub fn declare(what: &'static str, key: &str, source: ::zenoh::Error) -> Self {
        ZenohError::Declare {
            what,
            key: key.to_string(),
            source,
        }
    }
}

/// Sets one setting (`key` as zenoh's config path, `v` as json5).
pub(super) fn set(c: &mut Config, key: &str, v: String) -> Result<(), ZenohError> {
    c.insert_json5(key, &v)
        .map_err(|source| ZenohError::Setting {
            key: key.to_string(),
            value: v,
            source,
        })
}

/// Builds the zenoh session config: the json5 passthrough file (if any), then the
/// daemon's explicit settings on top.
pub fn zenoh_config(s: &ZenohSettings) -> Result<Config, ZenohError> {
    let mut c = match &s.config_file {
        Some(p) => Config::from_file(p).map_err(|source| ZenohError::ConfigFile {
            path: p.clone(),
            source,
        })?,
        None => Config::default(),
    };
    if let Some(m) = s.mode {
        set(&mut c, "mode", format!("{:?}", m.as_str()))?;
    }
    if !s.listen.is_empty() {
        set(
            &mut c,
            "listen/endpoints",
            serde_json::to_string(&s.listen).unwrap_or_default(),
        )?;
    }
    if !s.connect.is_empty() {
        set(
            &mut c,
            "connect/endpoints",
            serde_json::to_string(&s.connect).unwrap_or_default(),
        )?;
    }
    if let Some(m) = s.multicast_scouting {
        set(&mut c, "scouting/multicast/enabled", m.to_string())?;
    }
    if let Some(g) = s.gossip_scouting {
        set(&mut c, "scouting/gossip/enabled", g.to_string())?;
    }
    Ok(c)
}

/// Room for what a zenoh message carries besides its payload (key expression,
/// encoding, timestamp, attachment, framing), bytes: zenoh reassembles at most
/// `max_payload_bytes` plus this per message.
pub const MESSAGE_OVERHEAD_BYTES: usize = 64 * 1024;

/// The session config of the daemon: [`zenoh_config`] plus the limits that bound what
/// peers can make it hold. Zenoh drops a message whose fragments add up to more than
/// `transport/link/rx/max_message_size` while reassembling it, before it is complete
/// (and keeps the link up), so a put or query larger than `max_payload_bytes` plus
/// [`MESSAGE_OVERHEAD_BYTES`] never reaches the daemon on any key; smaller oversized
/// payloads are refused (and counted) by the daemon's own check before decoding. At most
/// `max_sessions` peers are connected at once, each reassembling at most one message per
/// reliability channel.
pub fn session_config(s: &ZenohSettings, max_payload_bytes: usize) -> Result<Config, ZenohError> {
    let mut c = zenoh_config(s)?;
    let max_message = max_payload_bytes.saturating_add(MESSAGE_OVERHEAD_BYTES);
    for (key, v) in [
        (
            "transport/link/rx/max_message_size",
            max_message.to_string(),
        ),
        ("transport/unicast/max_sessions", s.max_sessions.to_string()),
    ] {
        set(&mut c, key, v)?;
    }
    Ok(c)
}

/// Opens a plain zenoh session for a client tool (`play`, tests, benchmarks): peer mode,
/// multicast and gossip scouting off (it talks to the given endpoints and nothing else),
/// listening only where asked (nowhere by default).
pub async fn client_session(connect: &[String], listen: &[String]) -> Result<Session, ZenohError> {
    let settings = ZenohSettings {
        enabled: true,
        mode: Some(crate::config::ZenohMode::Peer),
        listen: listen.to_vec(),
        connect: connect.to_vec(),
        multicast_scouting: Some(false),
        gossip_scouting: Some(false),
        config_file: None,
        key_prefix: crate::io::key::DEFAULT_PREFIX.into(),
        max_sessions: crate::config::DEFAULT_MAX_SESSIONS,
    };
    let mut cfg = zenoh_config(&settings)?;
    if listen.is_empty() {
        set(&mut cfg, "listen/endpoints", "[]".into())?;
    }
    ::zenoh::open(cfg).await.map_err(ZenohError::Open)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shipped json5 passthrough file gives a valid zenoh config on top of the
    /// shipped daemon config.
    #[test]
    fn shipped_zenoh_files_are_valid() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("config");
        let c =
            crate::config::DaemonConfig::load(&dir.join("spiralwatch.toml"), &Default::default())
                .unwrap_or_else(|e| panic!("{e}"));
        for f in ["tls", "usrpwd", "acl", "router-client"] {
            let z = ZenohSettings {
                config_file: Some(dir.join("zenoh").join(format!("{f}.json5"))),
                ..c.zenoh.clone()
            };
            zenoh_config(&z).unwrap_or_else(|e| panic!("{f}: {e}"));
        }
    }

    #[test]
    fn the_embedded_default_listens_on_loopback_only() {
        let c =
            crate::config::DaemonConfig::embedded(&crate::config::Overrides::default()).unwrap();
        let z = super::session_config(&c.zenoh, c.max_payload_bytes).unwrap();
        let listen: Vec<String> =
            serde_json::from_str(&z.get_json("listen/endpoints").unwrap()).unwrap();
        assert!(!listen.is_empty());
        for ep in &listen {
            assert!(ep.starts_with("tcp/127.0.0.1:"), "{ep}");
        }
        assert_eq!(z.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(
            z.get_json("transport/link/rx/max_message_size").unwrap(),
            ((1usize << 20) + super::MESSAGE_OVERHEAD_BYTES).to_string()
        );
    }
}
