//! The `[ros2]` section of the daemon config and the `run --ros2*` overrides.
//!
//! ```toml
//! [ros2]
//! enabled = true            # or `run --ros2`
//! backend = "dds"           # "dds" (RustDDS via ros2-client) or "zenoh" (rmw_zenoh wire format)
//! domain = 0                # else ROS_DOMAIN_ID, else 0 (`run --ros2-domain N` wins)
//! namespace = "/"           # node namespace; topics are relative to it (/diagnostics is not)
//! node_name = "spiralwatch"
//! interfaces = ["lo"]       # DDS: discovery and data only on these interfaces (names or IPv4 addresses)
//! input_history_depth = 10000  # DDS: samples a reader holds before the Monitor takes them
//! reorder_window_s = 0.002  # DDS: hold-back that merges vector1x and oil_state by stamp
//! zenoh_connect = ["tcp/127.0.0.1:7447"]  # zenoh backend: the rmw_zenoh router (rmw_zenohd)
//! zenoh_listen = []
//! ```

use serde::Deserialize;

use crate::config::ConfigFileError;

/// Which ROS 2 middleware the transport speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ros2Backend {
    /// DDS/RTPS through ros2-client and RustDDS (the default RMW of most sites).
    Dds,
    /// The rmw_zenoh wire format (ROS 2 Jazzy and later with `RMW_IMPLEMENTATION=rmw_zenoh_cpp`).
    Zenoh,
}

impl Ros2Backend {
    /// Parses `dds` / `zenoh`.
    pub fn parse(s: &str) -> Option<Ros2Backend> {
        match s {
            "dds" => Some(Ros2Backend::Dds),
            "zenoh" | "rmw_zenoh" => Some(Ros2Backend::Zenoh),
            _ => None,
        }
    }
    /// The config spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            Ros2Backend::Dds => "dds",
            Ros2Backend::Zenoh => "zenoh",
        }
    }
}

/// Largest DDS domain id whose RTPS ports fit (7400 + 250 * domain + offsets < 65536).
pub const MAX_DOMAIN_ID: u16 = 232;

/// The validated ROS 2 transport settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Ros2Settings {
    /// Whether the ROS 2 transport runs (beside Zenoh, if that is enabled too).
    pub enabled: bool,
    /// Middleware.
    pub backend: Ros2Backend,
    /// ROS 2 domain id (DDS domain; the first key segment on rmw_zenoh).
    pub domain_id: u16,
    /// Node namespace, absolute (`/` or `/site/a`).
    pub namespace: String,
    /// Node name.
    pub node_name: String,
    /// DDS: the network interfaces (names such as `lo`, `eth1`, or IPv4 addresses)
    /// discovery and data may use; empty: every interface (RustDDS's default).
    pub interfaces: Vec<String>,
    /// DDS: history depth of the input readers (samples held until the Monitor takes
    /// them; a burst larger than this from one writer can overrun it), samples.
    pub input_history_depth: usize,
    /// DDS: how long an input is held back so that the two input topics can be merged
    /// in sample-stamp order (`reorder_window_s`; see `daemon/ros2/reorder.rs`). The latency it
    /// adds to every input.
    pub reorder_window: std::time::Duration,
    /// Zenoh backend: endpoints to connect to (the rmw_zenoh router).
    pub zenoh_connect: Vec<String>,
    /// Zenoh backend: endpoints to listen on.
    pub zenoh_listen: Vec<String>,
}

/// `[ros2]` as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawRos2 {
    #[serde(default)]
    enabled: bool,
    #[serde(default)]
    backend: Option<String>,
    #[serde(default)]
    domain: Option<i64>,
    #[serde(default)]
    namespace: Option<String>,
    #[serde(default)]
    node_name: Option<String>,
    #[serde(default)]
    interfaces: Vec<String>,
    #[serde(default)]
    input_history_depth: Option<usize>,
    #[serde(default)]
    reorder_window_s: Option<f64>,
    #[serde(default)]
    zenoh_connect: Option<Vec<String>>,
    #[serde(default)]
    zenoh_listen: Vec<String>,
}

impl Default for RawRos2 {
    fn default() -> Self {
        toml::from_str("").expect("empty ros2 table")
    }
}

/// Command-line overrides of the ROS 2 settings (`run --ros2 --ros2-domain N
/// --ros2-backend B`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Ros2Overrides {
    /// `--ros2`: enable the transport.
    pub enable: bool,
    /// `--ros2-domain`.
    pub domain: Option<u16>,
    /// `--ros2-backend`.
    pub backend: Option<String>,
}

/// Default input reader depth, samples.
pub const DEFAULT_INPUT_DEPTH: usize = 10_000;

/// Default hold-back of the DDS input merge, s: above the spread of two publishers on
/// one host or LAN, well below the daemon's latency target (20 ms).
pub const DEFAULT_REORDER_WINDOW_S: f64 = 0.002;

/// Largest hold-back of the DDS input merge, s.
pub const MAX_REORDER_WINDOW_S: f64 = 1.0;

/// A ROS 2 name segment (node name, namespace part): `[A-Za-z_][A-Za-z0-9_]*`.
fn ros_name_ok(s: &str) -> bool {
    !s.is_empty()
        && !s.starts_with(|c: char| c.is_ascii_digit())
        && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
}

impl RawRos2 {
    /// Validates the section; `env_domain` is `ROS_DOMAIN_ID` (None when unset).
    pub(crate) fn settings(
        self,
        origin: &str,
        ov: &Ros2Overrides,
        env_domain: Option<&str>,
    ) -> Result<Ros2Settings, ConfigFileError> {
        let err = |m: String| Err(ConfigFileError::Invalid(format!("{origin}: {m}")));
        let backend_s = ov
            .backend
            .clone()
            .or(self.backend)
            .unwrap_or_else(|| "dds".into());
        let Some(backend) = Ros2Backend::parse(&backend_s) else {
            return err(format!(
                "field `ros2.backend` must be \"dds\" or \"zenoh\", got {backend_s:?}."
            ));
        };
        let domain_id = match (ov.domain, self.domain, env_domain) {
            (Some(d), _, _) => i64::from(d),
            (None, Some(d), _) => d,
            (None, None, Some(e)) if !e.trim().is_empty() => match e.trim().parse::<i64>() {
                Ok(d) => d,
                Err(_) => {
                    return err(format!(
                        "ROS_DOMAIN_ID={e:?} is not a number (set it to 0..={MAX_DOMAIN_ID} or set `ros2.domain`)."
                    ));
                }
            },
            _ => 0,
        };
        if !(0..=i64::from(MAX_DOMAIN_ID)).contains(&domain_id) {
            return err(format!(
                "the ROS 2 domain must be 0..={MAX_DOMAIN_ID}, got {domain_id}."
            ));
        }
        let namespace = self.namespace.unwrap_or_else(|| "/".into());
        let ns_ok = namespace == "/"
            || (namespace.starts_with('/')
                && !namespace.ends_with('/')
                && namespace[1..].split('/').all(ros_name_ok));
        if !ns_ok {
            return err(format!(
                "field `ros2.namespace` must be \"/\" or an absolute ROS 2 namespace such as \"/site_a\", got {namespace:?}."
            ));
        }
        let node_name = self.node_name.unwrap_or_else(|| "spiralwatch".into());
        if !ros_name_ok(&node_name) {
            return err(format!(
                "field `ros2.node_name` must be a ROS 2 name (letters, digits, '_'), got {node_name:?}."
            ));
        }
        for i in &self.interfaces {
            if i.is_empty() || i.contains(char::is_whitespace) {
                return err(format!(
                    "field `ros2.interfaces` entry {i:?} is not an interface name or an IPv4 address."
                ));
            }
        }
        let input_history_depth = self.input_history_depth.unwrap_or(DEFAULT_INPUT_DEPTH);
        if input_history_depth == 0 || input_history_depth > 1_000_000 {
            return err(format!(
                "field `ros2.input_history_depth` must be 1..=1000000 samples, got {input_history_depth}."
            ));
        }
        let reorder_window_s = self.reorder_window_s.unwrap_or(DEFAULT_REORDER_WINDOW_S);
        if !(0.0..=MAX_REORDER_WINDOW_S).contains(&reorder_window_s) {
            return err(format!(
                "field `ros2.reorder_window_s` must be between 0 and {MAX_REORDER_WINDOW_S} s, got {reorder_window_s}."
            ));
        }
        let zenoh_connect = self
            .zenoh_connect
            .unwrap_or_else(|| vec!["tcp/127.0.0.1:7447".into()]);
        for (field, eps) in [
            ("ros2.zenoh_connect", &zenoh_connect),
            ("ros2.zenoh_listen", &self.zenoh_listen),
        ] {
            for ep in eps {
                if !ep.contains('/') {
                    return err(format!(
                        "`{field}` endpoint {ep:?} is not of the form PROTOCOL/ADDRESS (e.g. tcp/127.0.0.1:7447)."
                    ));
                }
            }
        }
        Ok(Ros2Settings {
            enabled: self.enabled || ov.enable,
            backend,
            domain_id: domain_id as u16,
            namespace,
            node_name,
            interfaces: self.interfaces,
            input_history_depth,
            reorder_window: std::time::Duration::from_secs_f64(reorder_window_s),
            zenoh_connect,
            zenoh_listen: self.zenoh_listen,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str, ov: &Ros2Overrides, env: Option<&str>) -> Result<Ros2Settings, String> {
        let raw: RawRos2 = toml::from_str(t).map_err(|e| e.to_string())?;
        raw.settings("x.toml", ov, env).map_err(|e| e.to_string())
    }

    #[test]
    fn defaults_env_and_overrides() {
        let s = parse("", &Ros2Overrides::default(), None).unwrap();
        assert!(!s.enabled);
        assert_eq!(
            (s.backend, s.domain_id, s.namespace.as_str()),
            (Ros2Backend::Dds, 0, "/")
        );
        assert_eq!(s.node_name, "spiralwatch");
        assert_eq!(s.reorder_window, std::time::Duration::from_millis(2));
        let s = parse("", &Ros2Overrides::default(), Some("7")).unwrap();
        assert_eq!(s.domain_id, 7, "ROS_DOMAIN_ID is read");
        let s = parse("domain = 3", &Ros2Overrides::default(), Some("7")).unwrap();
        assert_eq!(s.domain_id, 3, "the config wins over ROS_DOMAIN_ID");
        let ov = Ros2Overrides {
            enable: true,
            domain: Some(9),
            backend: Some("zenoh".into()),
        };
        let s = parse("domain = 3", &ov, Some("7")).unwrap();
        assert!(s.enabled);
        assert_eq!((s.domain_id, s.backend), (9, Ros2Backend::Zenoh));
    }

    #[test]
    fn bad_values_are_named() {
        let d = Ros2Overrides::default();
        let e = parse("backend = \"corba\"", &d, None).unwrap_err();
        assert!(e.contains("ros2.backend") && e.contains("corba"), "{e}");
        let e = parse("", &d, Some("x1")).unwrap_err();
        assert!(e.contains("ROS_DOMAIN_ID"), "{e}");
        let e = parse("domain = 300", &d, None).unwrap_err();
        assert!(e.contains("0..=232") && e.contains("300"), "{e}");
        let e = parse("namespace = \"site\"", &d, None).unwrap_err();
        assert!(e.contains("ros2.namespace"), "{e}");
        let e = parse("node_name = \"a-b\"", &d, None).unwrap_err();
        assert!(e.contains("ros2.node_name"), "{e}");
        let e = parse("input_history_depth = 0", &d, None).unwrap_err();
        assert!(e.contains("input_history_depth"), "{e}");
        let e = parse("reorder_window_s = -0.1", &d, None).unwrap_err();
        assert!(
            e.contains("ros2.reorder_window_s") && e.contains("-0.1"),
            "{e}"
        );
        let e = parse("reorder_window_s = nan", &d, None).unwrap_err();
        assert!(e.contains("ros2.reorder_window_s"), "{e}");
        assert_eq!(
            parse("reorder_window_s = 0", &d, None)
                .unwrap()
                .reorder_window,
            std::time::Duration::ZERO
        );
        let e = parse("zenoh_connect = [\"localhost\"]", &d, None).unwrap_err();
        assert!(e.contains("ros2.zenoh_connect"), "{e}");
        assert!(parse("namespace = \"/site_a/hall2\"", &d, None).is_ok());
        assert!(
            parse("speed = 1", &d, None).is_err(),
            "unknown fields are errors"
        );
    }
}
