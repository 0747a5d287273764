//! The Zenoh key scheme of INTERFACES.md, as types: every key the project reads or
//! writes is built by [`Display`](std::fmt::Display) and read back by `parse` here,
//! so the transport, the fleet, `play` and the trace reader cannot disagree on a
//! segment (and no other file spells one).
//!
//! - [`MachineKey`]: `<prefix>/<machine>/vector1x/<probe>`, `.../oil/<bearing>` (inputs),
//!   `.../ack` (acknowledgements), `.../warning`, `.../status`, `.../report`,
//!   `.../monitor` (outputs, queryables, the liveliness token of a watched machine),
//!   `.../alarm` (the queryable taking alarm commands: shelve, out of service, ...) and
//!   `.../journal` (the queryable answering the alarm journal). With
//!   `*` as the machine or id the same type spells the key expressions subscribed to.
//! - [`DaemonKey`]: `<prefix>/@daemons/<daemon_id>` (who a daemon is).
//! - [`GroupKey`] and [`GroupToken`]: `<prefix>/@group/<group>/member/<id>` and
//!   `<prefix>/@group/<group>/leader/<id>/<since_ns>` (hot-standby leadership).
//!
//! - [`RmwDataKey`], [`RmwToken`] and [`rmw_tokens_of_domain`]: the keys of ROS 2 over
//!   rmw_zenoh (`<domain>/<topic>/<dds type>/<type hash>`, and the liveliness tokens
//!   `@ros2_lv/<domain>/...` of the ROS graph), outside the prefix.
//!
//! The prefix may have several segments (`site/a`); machine and probe ids are one
//! segment each.

use std::fmt;

use super::payload::MessageKind;
use crate::sample::{Sample, StampNs};

/// Default key prefix (INTERFACES.md).
pub const DEFAULT_PREFIX: &str = "spiral";

/// What a key under `<prefix>/<machine>/` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Leaf<'a> {
    /// `vector1x/<probe>`: a 1X vector input.
    Vector1X(&'a str),
    /// `oil/<bearing>`: an oil-state input.
    Oil(&'a str),
    /// `ack`: an operator's acknowledgement.
    Ack,
    /// `warning`: the Monitor's events.
    Warning,
    /// `status`: the periodic status and its queryable.
    Status,
    /// `report`: the live report queryable.
    Report,
    /// `monitor`: the liveliness token of a watched machine.
    Monitor,
    /// `alarm`: the queryable of alarm commands (a get with a JSON payload).
    Alarm,
    /// `journal`: the queryable of the alarm journal (JSON lines).
    Journal,
}

impl<'a> Leaf<'a> {
    /// The input leaf of a message kind and its probe or bearing id.
    pub fn input(kind: MessageKind, id: &'a str) -> Self {
        match kind {
            MessageKind::Vector1X => Leaf::Vector1X(id),
            MessageKind::OilState => Leaf::Oil(id),
        }
    }

    /// The message kind and id of an input leaf; None for the others.
    pub fn as_input(self) -> Option<(MessageKind, &'a str)> {
        match self {
            Leaf::Vector1X(p) => Some((MessageKind::Vector1X, p)),
            Leaf::Oil(b) => Some((MessageKind::OilState, b)),
            _ => None,
        }
    }

    /// Parses the segments after the machine.
    fn parse(what: &'a str, id: Option<&'a str>) -> Option<Self> {
        Some(match (what, id) {
            ("vector1x", Some(p)) if !p.is_empty() => Leaf::Vector1X(p),
            ("oil", Some(b)) if !b.is_empty() => Leaf::Oil(b),
            ("ack", None) => Leaf::Ack,
            ("warning", None) => Leaf::Warning,
            ("status", None) => Leaf::Status,
            ("report", None) => Leaf::Report,
            ("monitor", None) => Leaf::Monitor,
            ("alarm", None) => Leaf::Alarm,
            ("journal", None) => Leaf::Journal,
            _ => return None,
        })
    }
}

impl fmt::Display for Leaf<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Leaf::Vector1X(p) => write!(f, "vector1x/{p}"),
            Leaf::Oil(b) => write!(f, "oil/{b}"),
            Leaf::Ack => f.write_str("ack"),
            Leaf::Warning => f.write_str("warning"),
            Leaf::Status => f.write_str("status"),
            Leaf::Report => f.write_str("report"),
            Leaf::Monitor => f.write_str("monitor"),
            Leaf::Alarm => f.write_str("alarm"),
            Leaf::Journal => f.write_str("journal"),
        }
    }
}

/// A key about one machine: `<prefix>/<machine>/<leaf>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MachineKey<'a> {
    /// The key prefix (one or more segments).
    pub prefix: &'a str,
    /// The machine id (or a pattern such as `*` in a key expression).
    pub machine: &'a str,
    /// What the key names.
    pub leaf: Leaf<'a>,
}

impl<'a> MachineKey<'a> {
    /// `<prefix>/<machine>/<leaf>`.
    pub fn new(prefix: &'a str, machine: &'a str, leaf: Leaf<'a>) -> Self {
        MachineKey {
            prefix,
            machine,
            leaf,
        }
    }

    /// The input key of a sample.
    pub fn of_sample(prefix: &'a str, s: &'a Sample) -> Self {
        match s {
            Sample::Vector(v) => Self::new(prefix, &v.machine, Leaf::Vector1X(&v.probe)),
            Sample::Oil(o) => Self::new(prefix, &o.machine, Leaf::Oil(&o.bearing)),
        }
    }

    /// An output key of a machine named in an event or status: an id that cannot be
    /// one key segment ([`segment`]) goes to `_unknown`.
    pub fn output(prefix: &'a str, machine: &'a str, leaf: Leaf<'a>) -> Self {
        Self::new(prefix, segment(machine), leaf)
    }

    /// Parses a key under `prefix`; None for any other key.
    pub fn parse(prefix: &'a str, key: &'a str) -> Option<Self> {
        let rest = key.strip_prefix(prefix)?.strip_prefix('/')?;
        let mut parts = rest.split('/');
        let (m, what, id) = (parts.next()?, parts.next()?, parts.next());
        if parts.next().is_some() || m.is_empty() {
            return None;
        }
        Some(Self::new(prefix, m, Leaf::parse(what, id)?))
    }

    /// Parses an input key whatever its prefix (traces from elsewhere): the last three
    /// segments are `<machine>/vector1x/<probe>` or `<machine>/oil/<bearing>`, after at
    /// least one prefix segment. A leading `/` is ignored.
    pub fn parse_input_any_prefix(key: &'a str) -> Option<Self> {
        let key = key.trim_start_matches('/');
        let mut it = key.rsplitn(4, '/');
        let (id, what, m, prefix) = (it.next()?, it.next()?, it.next()?, it.next()?);
        if m.is_empty() || !matches!(what, "vector1x" | "oil") {
            return None;
        }
        Some(Self::new(prefix, m, Leaf::parse(what, Some(id))?))
    }
}

impl fmt::Display for MachineKey<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}/{}", self.prefix, self.machine, self.leaf)
    }
}

/// Whether a key or topic, whatever its prefix, names a Monitor output
/// (`.../warning`, `.../status`): a trace that recorded the daemon's own output.
pub fn is_output_any_prefix(key: &str) -> bool {
    let last = key.rsplit('/').next().unwrap_or("");
    key.contains('/') && matches!(Leaf::parse(last, None), Some(Leaf::Warning | Leaf::Status))
}

/// The key expressions of the inputs of one machine pattern:
/// `<prefix>/<pattern>/vector1x/*`, `<prefix>/<pattern>/oil/*`, `<prefix>/<pattern>/ack`.
pub fn input_patterns(prefix: &str, pattern: &str) -> [String; 3] {
    [Leaf::Vector1X("*"), Leaf::Oil("*"), Leaf::Ack]
        .map(|l| MachineKey::new(prefix, pattern, l).to_string())
}

/// A machine id as one key segment: ids that cannot be one (empty, wildcards, '/', as
/// in events about input from an unknown source) go to `_unknown`.
pub fn segment(id: &str) -> &str {
    if id.is_empty() || id.contains(['/', '*', '$', '?', '#']) {
        "_unknown"
    } else {
        id
    }
}

/// `<prefix>/@daemons/<daemon_id>`: the liveliness token and queryable of a daemon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DaemonKey<'a> {
    /// The key prefix.
    pub prefix: &'a str,
    /// The daemon's id (`*` in a key expression).
    pub daemon_id: &'a str,
}

impl<'a> DaemonKey<'a> {
    /// Parses a daemon key under `prefix`.
    pub fn parse(prefix: &'a str, key: &'a str) -> Option<Self> {
        let id = key.strip_prefix(prefix)?.strip_prefix("/@daemons/")?;
        (!id.is_empty() && !id.contains('/')).then_some(DaemonKey {
            prefix,
            daemon_id: id,
        })
    }
}

impl fmt::Display for DaemonKey<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/@daemons/{}", self.prefix, self.daemon_id)
    }
}

/// The liveliness keys of a standby group, under `<prefix>/@group/<group>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GroupKey {
    base: String,
}

/// What a liveliness token of a group says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GroupToken {
    /// `<base>/member/<id>`.
    Member(String),
    /// `<base>/leader/<id>/<since_ns>`.
    Leader(String, StampNs),
}

impl GroupKey {
    /// The group `group` under `prefix`.
    pub fn new(prefix: &str, group: &str) -> Self {
        GroupKey {
            base: format!("{prefix}/@group/{group}"),
        }
    }

    /// Every token of the group: `<base>/**`.
    pub fn all(&self) -> String {
        format!("{}/**", self.base)
    }

    /// The key of a token of the group.
    pub fn token(&self, t: &GroupToken) -> String {
        match t {
            GroupToken::Member(id) => format!("{}/member/{id}", self.base),
            GroupToken::Leader(id, since) => format!("{}/leader/{id}/{since}", self.base),
        }
    }

    /// Parses a token key of this group.
    pub fn parse(&self, key: &str) -> Option<GroupToken> {
        let rest = key.strip_prefix(&self.base)?.strip_prefix('/')?;
        let (what, id) = rest.split_once('/')?;
        match what {
            "member" if !id.is_empty() && !id.contains('/') => {
                Some(GroupToken::Member(id.to_string()))
            }
            "leader" => {
                let (id, since) = id.split_once('/')?;
                if id.is_empty() || since.contains('/') {
                    return None;
                }
                Some(GroupToken::Leader(id.to_string(), since.parse().ok()?))
            }
            _ => None,
        }
    }
}

impl fmt::Display for GroupKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.base)
    }
}

/// The data key of an rmw_zenoh topic: `<domain>/<topic>/<dds type>/<type hash>`, the
/// topic fully qualified without its leading `/` (`5/spiral/vector1x/
/// spiral_msgs::msg::dds_::Vector1X_/RIHS01_<64 hex>`). With `*` as the type and the
/// hash it spells the key expression of a topic whatever its type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RmwDataKey<'a> {
    /// The ROS domain id.
    pub domain: u16,
    /// The fully qualified topic (`spiral/vector1x`; a leading `/` is not written).
    pub topic: &'a str,
    /// The DDS type name (`spiral_msgs::msg::dds_::Vector1X_`).
    pub dds_type: &'a str,
    /// The REP 2011 type hash (`RIHS01_<64 hex digits>`).
    pub type_hash: &'a str,
}

impl<'a> RmwDataKey<'a> {
    /// The key expression of `topic` with any type and hash: `<domain>/<topic>/*/*`.
    pub fn any_type(domain: u16, topic: &'a str) -> Self {
        RmwDataKey {
            domain,
            topic,
            dds_type: "*",
            type_hash: "*",
        }
    }

    /// Parses a data key: a domain (0 to 65535), a topic of one or more non-empty
    /// segments, the type, the hash; None for any other key.
    pub fn parse(key: &'a str) -> Option<Self> {
        let (domain, rest) = key.split_once('/')?;
        let (rest, type_hash) = rest.rsplit_once('/')?;
        let (topic, dds_type) = rest.rsplit_once('/')?;
        if !domain.bytes().all(|b| b.is_ascii_digit())
            || type_hash.is_empty()
            || dds_type.is_empty()
            || topic.split('/').any(str::is_empty)
        {
            return None;
        }
        Some(RmwDataKey {
            domain: domain.parse().ok()?,
            topic,
            dds_type,
            type_hash,
        })
    }
}

impl fmt::Display for RmwDataKey<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}/{}/{}/{}",
            self.domain,
            self.topic.trim_start_matches('/'),
            self.dds_type,
            self.type_hash
        )
    }
}

/// The kinds of rmw_zenoh liveliness tokens the daemon declares and reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RmwEntity {
    /// `NN`: a node.
    Node,
    /// `MP`: a publisher.
    Publisher,
    /// `MS`: a subscription.
    Subscription,
}

impl RmwEntity {
    fn code(self) -> &'static str {
        match self {
            RmwEntity::Node => "NN",
            RmwEntity::Publisher => "MP",
            RmwEntity::Subscription => "MS",
        }
    }

    fn parse(code: &str) -> Option<Self> {
        Some(match code {
            "NN" => RmwEntity::Node,
            "MP" => RmwEntity::Publisher,
            "MS" => RmwEntity::Subscription,
            _ => return None,
        })
    }
}

/// What an endpoint's liveliness token adds to its node's: the topic, its type and
/// hash, and the QoS ([`rmw_qos`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RmwEndpoint {
    /// The fully qualified topic (`/spiral/warnings`).
    pub topic: String,
    /// The DDS type name.
    pub dds_type: String,
    /// The REP 2011 type hash.
    pub type_hash: String,
    /// The QoS in rmw_zenoh's token form ([`rmw_qos`]).
    pub qos: String,
}

/// An rmw_zenoh liveliness token:
/// `@ros2_lv/<domain>/<zid>/<nid>/<eid>/<NN|MP|MS>/<enclave>/<namespace>/<node>`, and for
/// an endpoint `/<topic>/<dds type>/<hash>/<qos>`; in the enclave, the namespace and
/// the topic `/` is written `%` (so `/` is `%`), as rmw_zenoh mangles names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RmwToken {
    /// The ROS domain id.
    pub domain: u16,
    /// The Zenoh session id of the node's process.
    pub zid: String,
    /// The node's id in its session.
    pub node_id: u32,
    /// The entity's id (the node itself has its own).
    pub entity_id: u32,
    /// What the entity is.
    pub kind: RmwEntity,
    /// The security enclave (`/`).
    pub enclave: String,
    /// The node's namespace (`/`, `/site`).
    pub namespace: String,
    /// The node's name.
    pub node: String,
    /// The topic of a publisher or subscription; None for a node.
    pub endpoint: Option<RmwEndpoint>,
}

/// The key expression of every liveliness token of `domain`: `@ros2_lv/<domain>/**`.
pub fn rmw_tokens_of_domain(domain: u16) -> String {
    format!("{RMW_TOKEN_ROOT}/{domain}/**")
}

/// The first segment of every rmw_zenoh liveliness token.
const RMW_TOKEN_ROOT: &str = "@ros2_lv";

/// Reliability, durability, history and depth in rmw_zenoh's token form: only what
/// differs from rmw_zenoh's default (reliable, volatile, keep last 42) is written
/// (`::,10:,:,:,,` for keep last 10).
pub fn rmw_qos(depth: usize) -> String {
    let d = if depth == 42 {
        String::new()
    } else {
        depth.to_string()
    };
    format!("::,{d}:,:,:,,")
}

/// '/' as '%', as rmw_zenoh mangles names in liveliness tokens.
pub fn rmw_mangle(name: &str) -> String {
    name.replace('/', "%")
}

impl RmwToken {
    /// Parses a liveliness token; None for a key that is not one of a node, publisher
    /// or subscription.
    pub fn parse(key: &str) -> Option<RmwToken> {
        let rest = key.strip_prefix(RMW_TOKEN_ROOT)?.strip_prefix('/')?;
        let s: Vec<&str> = rest.split('/').collect();
        if (s.len() != 8 && s.len() != 12) || s.iter().any(|p| p.is_empty()) {
            return None;
        }
        let unmangle = |p: &str| p.replace('%', "/");
        let kind = RmwEntity::parse(s[4])?;
        let endpoint = (s.len() == 12).then(|| RmwEndpoint {
            topic: unmangle(s[8]),
            dds_type: s[9].to_string(),
            type_hash: s[10].to_string(),
            qos: s[11].to_string(),
        });
        if endpoint.is_some() == (kind == RmwEntity::Node) {
            return None;
        }
        Some(RmwToken {
            domain: s[0].parse().ok()?,
            zid: s[1].to_string(),
            node_id: s[2].parse().ok()?,
            entity_id: s[3].parse().ok()?,
            kind,
            enclave: unmangle(s[5]),
            namespace: unmangle(s[6]),
            node: s[7].to_string(),
            endpoint,
        })
    }
}

impl fmt::Display for RmwToken {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{RMW_TOKEN_ROOT}/{}/{}/{}/{}/{}/{}/{}/{}",
            self.domain,
            self.zid,
            self.node_id,
            self.entity_id,
            self.kind.code(),
            rmw_mangle(&self.enclave),
            rmw_mangle(&self.namespace),
            self.node
        )?;
        if let Some(e) = &self.endpoint {
            write!(
                f,
                "/{}/{}/{}/{}",
                rmw_mangle(&e.topic),
                e.dds_type,
                e.type_hash,
                e.qos
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_keys_are_told_from_inputs_whatever_the_prefix() {
        for k in ["spiral/tg1/warning", "/site/a/tg1/status", "x/warning"] {
            assert!(is_output_any_prefix(k), "{k}");
        }
        for k in [
            "spiral/tg1/vector1x/B8X",
            "spiral/tg1/ack",
            "warning",
            "spiral/tg1/warnings",
        ] {
            assert!(!is_output_any_prefix(k), "{k}");
        }
    }

    #[test]
    fn machine_keys_parse_and_display_back() {
        for (prefix, key) in [
            ("spiral", "spiral/tg1/vector1x/B8X"),
            ("site/a", "site/a/tg1/oil/B8"),
            ("spiral", "spiral/tg1/ack"),
            ("spiral", "spiral/tg1/warning"),
            ("spiral", "spiral/tg1/status"),
            ("spiral", "spiral/tg1/report"),
            ("spiral", "spiral/tg1/monitor"),
            ("spiral", "spiral/tg1/alarm"),
            ("site/a", "site/a/tg1/journal"),
        ] {
            let k = MachineKey::parse(prefix, key).unwrap_or_else(|| panic!("{key}"));
            assert_eq!(k.to_string(), key);
        }
        let k = MachineKey::parse("spiral", "spiral/tg1/vector1x/B8X").unwrap();
        assert_eq!(k.machine, "tg1");
        assert_eq!(k.leaf.as_input(), Some((MessageKind::Vector1X, "B8X")));
        for bad in [
            "spiral/tg1/vector1x",
            "spiral/tg1/vector1x/B8X/extra",
            "spiral/tg1/ack/x",
            "spiralx/tg1/ack",
            "spiral/tg1/other",
            "spiral//ack",
        ] {
            assert_eq!(MachineKey::parse("spiral", bad), None, "{bad}");
        }
        assert_eq!(
            input_patterns("spiral", "unit3-*"),
            [
                "spiral/unit3-*/vector1x/*",
                "spiral/unit3-*/oil/*",
                "spiral/unit3-*/ack"
            ]
        );
        assert_eq!(
            MachineKey::output("spiral", "a/b", Leaf::Warning).to_string(),
            "spiral/_unknown/warning"
        );
    }

    #[test]
    fn input_keys_parse_under_any_prefix() {
        let k = MachineKey::parse_input_any_prefix("site/a/spiral/tg2/oil/B8").unwrap();
        assert_eq!(
            (k.prefix, k.machine, k.leaf),
            ("site/a/spiral", "tg2", Leaf::Oil("B8"))
        );
        let k = MachineKey::parse_input_any_prefix("spiral/tg1/vector1x/B8X").unwrap();
        assert_eq!(k.leaf.as_input(), Some((MessageKind::Vector1X, "B8X")));
        assert_eq!(
            MachineKey::parse_input_any_prefix("spiral/tg1/warning"),
            None
        );
        assert_eq!(MachineKey::parse_input_any_prefix("/spiral/vector1x"), None);
        assert_eq!(MachineKey::parse_input_any_prefix("tg1/vector1x/B8X"), None);
    }

    #[test]
    fn daemon_and_group_keys_read_back() {
        let d = DaemonKey {
            prefix: "spiral",
            daemon_id: "a",
        };
        assert_eq!(d.to_string(), "spiral/@daemons/a");
        assert_eq!(DaemonKey::parse("spiral", "spiral/@daemons/a"), Some(d));
        assert_eq!(DaemonKey::parse("spiral", "spiral/@daemons/a/b"), None);
        let g = GroupKey::new("spiral", "g1");
        assert_eq!(g.to_string(), "spiral/@group/g1");
        assert_eq!(g.all(), "spiral/@group/g1/**");
        for t in [
            GroupToken::Member("a".into()),
            GroupToken::Leader("b".into(), 17),
        ] {
            assert_eq!(g.parse(&g.token(&t)), Some(t));
        }
        assert_eq!(g.parse("spiral/@group/g1/leader/b"), None);
        assert_eq!(g.parse("spiral/@group/g1/other/b"), None);
        assert_eq!(g.parse("spiral/@group/g2/member/b"), None);
    }

    #[test]
    fn rmw_zenoh_data_keys_parse_and_display_back() {
        let h = format!("RIHS01_{}", "ab".repeat(32));
        let k = format!("5/spiral/vector1x/spiral_msgs::msg::dds_::Vector1X_/{h}");
        let d = RmwDataKey::parse(&k).unwrap();
        assert_eq!(
            (d.domain, d.topic, d.dds_type, d.type_hash),
            (
                5,
                "spiral/vector1x",
                "spiral_msgs::msg::dds_::Vector1X_",
                h.as_str()
            )
        );
        assert_eq!(d.to_string(), k);
        let written = RmwDataKey {
            topic: "/diagnostics",
            ..d
        };
        assert!(written.to_string().starts_with("5/diagnostics/spiral_msgs"));
        assert_eq!(
            RmwDataKey::any_type(0, "/spiral/oil_state").to_string(),
            "0/spiral/oil_state/*/*"
        );
        for bad in [
            "spiral/vector1x/T/H",
            "70000/spiral/vector1x/T/H",
            "5/T/H",
            "5//vector1x/T/H",
            "5/spiral/vector1x/T/",
            "-1/spiral/T/H",
            "+5/spiral/T/H",
        ] {
            assert_eq!(RmwDataKey::parse(bad), None, "{bad}");
        }
    }

    #[test]
    fn rmw_zenoh_tokens_parse_and_display_back() {
        let node = RmwToken {
            domain: 0,
            zid: "abc".into(),
            node_id: 0,
            entity_id: 0,
            kind: RmwEntity::Node,
            enclave: "/".into(),
            namespace: "/".into(),
            node: "spiralwatch".into(),
            endpoint: None,
        };
        assert_eq!(node.to_string(), "@ros2_lv/0/abc/0/0/NN/%/%/spiralwatch");
        let publisher = RmwToken {
            entity_id: 3,
            kind: RmwEntity::Publisher,
            namespace: "/site/a".into(),
            endpoint: Some(RmwEndpoint {
                topic: "/site/a/spiral/warnings".into(),
                dds_type: "spiral_msgs::msg::dds_::SpiralWarning_".into(),
                type_hash: "RIHS01_00".into(),
                qos: rmw_qos(10),
            }),
            ..node.clone()
        };
        let t = publisher.to_string();
        assert_eq!(
            t,
            "@ros2_lv/0/abc/0/3/MP/%/%site%a/spiralwatch/%site%a%spiral%warnings/spiral_msgs::msg::dds_::SpiralWarning_/RIHS01_00/::,10:,:,:,,"
        );
        for tok in [&node, &publisher] {
            assert_eq!(RmwToken::parse(&tok.to_string()).as_ref(), Some(tok));
        }
        assert_eq!(rmw_qos(42), "::,:,:,:,,");
        assert_eq!(rmw_tokens_of_domain(7), "@ros2_lv/7/**");
        for bad in [
            "@ros2_lv/0/abc/0/0/NN/%/%",
            "@ros2_lv/0/abc/0/0/XX/%/%/n",
            "@ros2_lv/0/abc/0/0/NN/%/%/n/%t/T/H/q",
            "@ros2_lv/0/abc/0/3/MP/%/%/n",
            "ros2_lv/0/abc/0/0/NN/%/%/n",
            "@ros2_lv/0/abc/x/0/NN/%/%/n",
        ] {
            assert_eq!(RmwToken::parse(bad), None, "{bad}");
        }
    }
}
