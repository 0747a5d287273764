//! The Zenoh transport (INTERFACES.md "Zenoh"): subscriptions on
//! `<prefix>/<m>/vector1x/*`, `<prefix>/<m>/oil/*` and `<prefix>/<m>/ack` for each
//! machine pattern `<m>` of the daemon's input scope ([`super::fleet::input_scope`]:
//! its partition, its configured machines, or `*`), re-declared on reload; puts on
//! `<prefix>/<machine>/warning` and `<prefix>/<machine>/status`; queryables on
//! `<prefix>/*/status` (JSON) and `<prefix>/*/report` (the live report, one HTML page
//! per machine); a liveliness token `<prefix>/<machine>/monitor` per watched
//! machine; a liveliness token and a queryable `<prefix>/@daemons/<daemon_id>` (who the
//! daemon is: id, role, partition, leadership, counters). A member of a standby group
//! (`role = "active-standby"`) also holds its group's tokens and publishes only while it
//! leads ([`super::fleet`]).
//!
//! Subscriber callbacks decode and run each item through the Monitor on zenoh's receive
//! thread ([`super::transport::InboundSink`]): a burst the Monitor cannot follow pushes
//! back through zenoh on the publisher (reliable, `CongestionControl::Block`) instead of
//! losing samples. The keys of the configured machines' inputs are declared on the
//! session, so zenoh computes their routes once.

use std::collections::BTreeMap;
use std::sync::Arc;

use ::zenoh::bytes::Encoding as ZEncoding;
use ::zenoh::key_expr::KeyExpr;
use ::zenoh::qos::CongestionControl;
use ::zenoh::sample::SampleKind;
use ::zenoh::{Config, Session};
use tokio::sync::{broadcast, mpsc, oneshot};
use tracing::{debug, info, warn};

use super::fleet::{self, Change, FleetView, Leadership, Pending, event_id, event_json};
use super::limits;
use super::transport::{
    Control, Inbound, Outbound, Rejection, ShellCounters, StartFuture, Transport, TransportCtx,
    decode_payload,
};
use crate::config::{Role, ZenohSettings};
use crate::io::payload::{Encoding, MAX_ID_BYTES, MessageKind};
use crate::monitor::RejectReason;
use crate::monitor::event::Event;

/// Why a zenoh session could not be configured or opened: one sentence naming the file
/// or setting; zenoh's own error is the [`source`](std::error::Error::source).
#[derive(Debug, thiserror::Error)]
pub enum ZenohError {
    /// The json5 passthrough file is unreadable or invalid.
    #[error("zenoh config {}: {source}.", path.display())]
    ConfigFile {
        /// The file.
        path: std::path::PathBuf,
        /// Zenoh's error.
        source: ::zenoh::Error,
    },
    /// A setting was refused.
    #[error("zenoh setting {key} = {value}: {source}.")]
    Setting {
        /// The setting's path, e.g. `listen/endpoints`.
        key: String,
        /// The value, as json5.
        value: String,
        /// Zenoh's error.
        source: ::zenoh::Error,
    },
    /// The session did not open (endpoints, TLS files, ...).
    #[error("cannot open a zenoh session: {0}.")]
    Open(#[source] ::zenoh::Error),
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
    let set = |c: &mut Config, key: &str, v: String| {
        c.insert_json5(key, &v)
            .map_err(|source| ZenohError::Setting {
                key: key.to_string(),
                value: v.clone(),
                source,
            })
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
        c.insert_json5(key, &v)
            .map_err(|source| ZenohError::Setting {
                key: key.to_string(),
                value: v.clone(),
                source,
            })?;
    }
    Ok(c)
}

/// The Zenoh transport of the daemon.
pub struct ZenohTransport {
    settings: ZenohSettings,
}

impl ZenohTransport {
    /// A transport with these settings (not connected until started).
    pub fn new(settings: ZenohSettings) -> Self {
        ZenohTransport { settings }
    }
}

/// Which input a key is, and its machine and probe/bearing ids.
#[derive(Debug, PartialEq)]
enum KeyKind<'a> {
    Input(MessageKind, &'a str, &'a str),
    Ack(&'a str),
}

/// Parses `<prefix>/<machine>/vector1x/<probe>`, `<prefix>/<machine>/oil/<bearing>` or
/// `<prefix>/<machine>/ack`.
fn parse_key<'a>(prefix: &str, key: &'a str) -> Option<KeyKind<'a>> {
    let rest = key.strip_prefix(prefix)?.strip_prefix('/')?;
    let mut parts = rest.split('/');
    let (m, what, id, extra) = (parts.next()?, parts.next()?, parts.next(), parts.next());
    match (what, id, extra) {
        ("vector1x", Some(p), None) => Some(KeyKind::Input(MessageKind::Vector1X, m, p)),
        ("oil", Some(b), None) => Some(KeyKind::Input(MessageKind::OilState, m, b)),
        ("ack", None, None) => Some(KeyKind::Ack(m)),
        _ => None,
    }
}

/// The payload encoding from the zenoh encoding; untagged payloads are sniffed (a CDR
/// encapsulation header starts with a zero byte, JSON never does).
fn wire_encoding(enc: &ZEncoding, bytes: &[u8]) -> Result<Encoding, String> {
    if *enc == ZEncoding::APPLICATION_JSON || *enc == ZEncoding::TEXT_JSON {
        return Ok(Encoding::Json);
    }
    if *enc == ZEncoding::APPLICATION_CDR {
        return Ok(Encoding::Cdr);
    }
    let s = enc.to_string();
    if s.starts_with("application/cdr") {
        Ok(Encoding::Cdr)
    } else if s.starts_with("application/json") || s.starts_with("text/json") {
        Ok(Encoding::Json)
    } else if *enc == ZEncoding::default() {
        Ok(if bytes.first() == Some(&0) {
            Encoding::Cdr
        } else {
            Encoding::Json
        })
    } else {
        Err(format!(
            "{s:?} (expected application/json or application/cdr)"
        ))
    }
}

/// Turns one zenoh sample into an [`Inbound`] item. None: a key we do not handle, or an
/// acknowledgement refused (too large a body or key segment; counted by the caller).
fn to_inbound(prefix: &str, s: &::zenoh::sample::Sample, max: usize) -> Option<Inbound> {
    let key = s.key_expr().as_str();
    let kind = parse_key(prefix, key)?;
    let long = |seg: &str| seg.len() > MAX_ID_BYTES;
    match kind {
        KeyKind::Input(_, m, id) if long(m) || long(id) => Some(Inbound::Rejected(Rejection {
            stamp_ns: None,
            machine: None,
            probe: None,
            reason: RejectReason::BadId,
            detail: format!(
                "the key {} names an id of more than {MAX_ID_BYTES} bytes",
                limits::clip(key, 80)
            ),
        })),
        KeyKind::Input(kind, m, id) => {
            let bytes = s.payload().to_bytes();
            Some(match wire_encoding(s.encoding(), &bytes) {
                Ok(enc) => decode_payload(kind, enc, m, id, &bytes, max),
                Err(detail) => Inbound::Rejected(Rejection {
                    stamp_ns: None,
                    machine: Some(m.to_string()),
                    probe: Some(id.to_string()),
                    reason: RejectReason::UnsupportedEncoding,
                    detail,
                }),
            })
        }
        KeyKind::Ack(m) => {
            if long(m) || s.payload().len() > limits::MAX_ACK_BYTES {
                return None;
            }
            let bytes = s.payload().to_bytes();
            // Optional JSON body {"stamp_ns": N, "by": "name"}; an empty body is fine.
            let v: serde_json::Value = if bytes.is_empty() {
                serde_json::Value::Null
            } else {
                serde_json::from_slice(&bytes).unwrap_or(serde_json::Value::Null)
            };
            Some(Inbound::Ack {
                machine: m.to_string(),
                stamp_ns: v.get("stamp_ns").and_then(|x| x.as_i64()),
                by: v
                    .get("by")
                    .and_then(|x| x.as_str())
                    .map(|b| limits::clip(b, limits::MAX_BY_CHARS)),
            })
        }
    }
}

impl Transport for ZenohTransport {
    fn name(&self) -> &'static str {
        "zenoh"
    }

    fn start(self: Box<Self>, ctx: TransportCtx) -> StartFuture {
        Box::pin(async move {
            let s = self.settings;
            let fleet = ctx.fleet.clone();
            let standby = fleet.settings.role == Role::ActiveStandby;
            let mut cfg = session_config(&s, ctx.max_payload_bytes)?;
            if standby {
                // A cut link is noticed within the lease (zenoh then drops the peer's
                // tokens): below takeover_s, so the standby takes over in time.
                let lease_ms = ((fleet.settings.takeover_s * 800.0) as u64).clamp(400, 10_000);
                for (key, v) in [
                    ("transport/link/tx/lease", lease_ms.to_string()),
                    ("transport/link/tx/keep_alive", "4".to_string()),
                ] {
                    cfg.insert_json5(key, &v)
                        .map_err(|source| ZenohError::Setting {
                            key: key.to_string(),
                            value: v.clone(),
                            source,
                        })?;
                }
            }
            let session = ::zenoh::open(cfg).await.map_err(ZenohError::Open)?;
            let prefix = s.key_prefix.clone();
            let me = fleet.settings.daemon_id.clone();
            let mut tasks = Vec::new();
            // The keys the configured machines publish on, declared before the first
            // sample; those of machines and probes learnt later follow (Sink).
            let mut keys = Keys::default();
            keys.declare(&session, &prefix, &ctx.expected_inputs).await;
            // Subscriptions on the daemon's input scope only (its partition, its
            // configured machines, or every machine): a router forwards nothing else.
            let mut inputs = Inputs {
                session: session.clone(),
                prefix: prefix.clone(),
                inbound: ctx.inbound,
                counters: ctx.counters.clone(),
                max: ctx.max_payload_bytes,
                subs: BTreeMap::new(),
            };
            inputs.apply(&fleet.scope()).await?;
            let (scope_tx, mut scope_rx) = tokio::sync::watch::channel(fleet.scope());
            {
                let mut shutdown = ctx.shutdown.clone();
                tasks.push(tokio::spawn(async move {
                    loop {
                        tokio::select! {
                            _ = shutdown.wait() => break,
                            r = scope_rx.changed() => {
                                if r.is_err() {
                                    shutdown.wait().await;
                                    break;
                                }
                                let scope = scope_rx.borrow_and_update().clone();
                                if let Err(e) = inputs.apply(&scope).await {
                                    warn!("{e}");
                                }
                            }
                        }
                    }
                    // Undeclared (and their sinks dropped) before the shell drains, so
                    // the queue closes once the last callback is done.
                    inputs.close().await;
                }));
            }

            // Queryables: `<prefix>/<machine>/status` (JSON) and
            // `<prefix>/<machine>/report` (one HTML page with the live plots); a standby
            // does not answer them.
            for what in [Answer::Status, Answer::Report] {
                let ke = format!("{prefix}/*/{}", what.suffix());
                let queryable = session
                    .declare_queryable(&ke)
                    .await
                    .map_err(|e| format!("cannot declare the queryable {ke}: {e}."))?;
                tasks.push(tokio::spawn(answer(
                    what,
                    queryable,
                    ctx.control.clone(),
                    ctx.shutdown.clone(),
                    prefix.clone(),
                    fleet.clone(),
                )));
            }
            // Who this daemon is: a liveliness token and a queryable on
            // `<prefix>/@daemons/<daemon_id>` (id, role, partition, leadership, counters).
            let info_key = format!("{prefix}/@daemons/{me}");
            let info_token = session
                .liveliness()
                .declare_token(&info_key)
                .await
                .map_err(|e| format!("cannot declare the liveliness token {info_key}: {e}."))?;
            let info_q = session
                .declare_queryable(&info_key)
                .await
                .map_err(|e| format!("cannot declare the queryable {info_key}: {e}."))?;
            tasks.push(tokio::spawn(answer_info(
                info_q,
                info_key.clone(),
                fleet.clone(),
                ctx.counters.clone(),
                ctx.shutdown.clone(),
            )));

            let group = if standby {
                Some(Group::join(&session, &prefix, &fleet).await?)
            } else {
                None
            };
            let sink = Sink {
                session: session.clone(),
                prefix: prefix.clone(),
                counters: ctx.counters.clone(),
                tokens: BTreeMap::new(),
                keys,
                fleet: fleet.clone(),
                scope_tx,
                group,
                _info_token: info_token,
            };
            let sink_task = tokio::spawn(sink.run(ctx.outbound, ctx.watching));
            // The endpoints actually bound: with `tcp/ADDR:0` the system chose the port,
            // and whoever connects (an operator, a test) reads it here.
            for ep in bound_tcp_endpoints() {
                info!("zenoh listening on {ep}");
            }
            info!(
                mode = s.mode.map(|m| m.as_str()).unwrap_or("from zenoh config"),
                listen = ?s.listen,
                connect = ?s.connect,
                prefix = %prefix,
                daemon_id = %me,
                "zenoh transport ready"
            );
            let task: super::transport::TransportTask = Box::pin(async move {
                for t in tasks {
                    let _ = t.await;
                }
                let _ = sink_task.await;
                if let Err(e) = session.close().await {
                    warn!("closing the zenoh session: {e}");
                }
            });
            Ok(task)
        })
    }
}

/// The input subscriptions of the daemon, one set per pattern of its scope, re-declared
/// when the scope changes (only what changed: the others keep delivering).
struct Inputs {
    session: Session,
    prefix: String,
    inbound: super::transport::InboundSink,
    counters: Arc<ShellCounters>,
    max: usize,
    subs: BTreeMap<String, ::zenoh::pubsub::Subscriber<()>>,
}

impl Inputs {
    /// Declares the subscriptions of `scope`, undeclaring those it no longer has.
    /// Err: a key that could not be subscribed (the others are in place).
    async fn apply(&mut self, scope: &[String]) -> Result<(), String> {
        let want: std::collections::BTreeSet<String> =
            fleet::input_keys(&self.prefix, scope).into_iter().collect();
        let gone: Vec<String> = self
            .subs
            .keys()
            .filter(|k| !want.contains(*k))
            .cloned()
            .collect();
        for k in gone {
            if let Some(sub) = self.subs.remove(&k) {
                let _ = sub.undeclare().await;
            }
        }
        let mut failed = None;
        for ke in want {
            if self.subs.contains_key(&ke) {
                continue;
            }
            // Callbacks decode on zenoh's receive threads and hand items straight to
            // the Monitor; while it works the callback does not return, which is
            // zenoh's own backpressure (as its FIFO handler does), so nothing is lost.
            let inbound = self.inbound.clone();
            let counters = self.counters.clone();
            let prefix = self.prefix.clone();
            let max = self.max;
            let r = self
                .session
                .declare_subscriber(&ke)
                .callback(move |zs| {
                    ShellCounters::add(&counters.payloads_in, 1);
                    let Some(item) = to_inbound(&prefix, &zs, max) else {
                        if matches!(
                            parse_key(&prefix, zs.key_expr().as_str()),
                            Some(KeyKind::Ack(_))
                        ) {
                            ShellCounters::add(&counters.acks_refused, 1);
                        }
                        return;
                    };
                    if let Inbound::Rejected(_) = item {
                        ShellCounters::add(&counters.payloads_rejected, 1);
                    }
                    // Err only once the shell has stopped reading: nothing to do.
                    let _ = inbound.send(item);
                })
                .await;
            match r {
                Ok(sub) => {
                    debug!("subscribed to {ke}");
                    self.subs.insert(ke, sub);
                }
                Err(e) => {
                    failed.get_or_insert(format!("cannot subscribe to {ke}: {e}."));
                }
            }
        }
        failed.map_or(Ok(()), Err)
    }

    /// Undeclares every subscription and lets go of the shell's input.
    async fn close(self) {
        for (_, s) in self.subs {
            let _ = s.undeclare().await;
        }
    }
}

/// Answers `<prefix>/@daemons/<daemon_id>` until shutdown: who this daemon is.
async fn answer_info(
    queryable: ::zenoh::query::Queryable<
        ::zenoh::handlers::FifoChannelHandler<::zenoh::query::Query>,
    >,
    key: String,
    fleet: Arc<FleetView>,
    counters: Arc<ShellCounters>,
    mut shutdown: super::transport::Shutdown,
) {
    loop {
        let q = tokio::select! {
            _ = shutdown.wait() => break,
            r = queryable.recv_async() => match r { Ok(q) => q, Err(_) => break },
        };
        let mut v = serde_json::Value::Object(fleet.status_fields());
        v["counters"] = counters.to_json();
        let body = serde_json::to_vec(&v).unwrap_or_default();
        if let Err(e) = q
            .reply(key.as_str(), body)
            .encoding(ZEncoding::APPLICATION_JSON)
            .await
        {
            debug!("daemon info reply failed: {e}");
        }
    }
    let _ = queryable.undeclare().await;
}

/// What the group's subscriptions tell the sink, in the order zenoh delivered it (a
/// leader's last warnings arrive before the removal of its token, on the same link).
#[derive(Debug)]
enum GroupMsg {
    /// A warning published by `by` with id `id`.
    Seen { id: String, by: String },
    /// A liveliness token of the group appeared or went away.
    Token { key: String, alive: bool },
    /// The initial view of the group has been read.
    Ready,
}

/// Capacity of the queue from the group's subscriptions to the sink, messages.
const GROUP_QUEUE: usize = 65_536;

/// This daemon's membership of a standby group.
struct Group {
    base: String,
    lead: Leadership,
    pending: Pending,
    rx: mpsc::Receiver<GroupMsg>,
    _member: ::zenoh::liveliness::LivelinessToken,
    leader_token: Option<::zenoh::liveliness::LivelinessToken>,
    subs: Vec<::zenoh::pubsub::Subscriber<()>>,
    /// Group messages lost because the queue was full.
    lost: Arc<std::sync::atomic::AtomicU64>,
}

impl Group {
    /// Subscribes to the group's tokens and to the published warnings, declares the
    /// member token, and reads the current members (then sends Ready).
    async fn join(session: &Session, prefix: &str, fleet: &FleetView) -> Result<Group, String> {
        let me = fleet.settings.daemon_id.clone();
        let base = fleet::group_key(prefix, &fleet.settings.group);
        let (tx, rx) = mpsc::channel(GROUP_QUEUE);
        let lost = Arc::new(std::sync::atomic::AtomicU64::new(0));
        let send = {
            let (tx, lost) = (tx.clone(), lost.clone());
            move |m: GroupMsg| {
                if tx.try_send(m).is_err() {
                    lost.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            }
        };
        let mut subs = Vec::new();
        let warnings = format!("{prefix}/*/warning");
        let s2 = send.clone();
        subs.push(
            session
                .declare_subscriber(&warnings)
                .callback(move |zs| {
                    if zs.payload().len() > limits::MAX_WARNING_BYTES {
                        return;
                    }
                    let bytes = zs.payload().to_bytes();
                    let Ok(v) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
                        return;
                    };
                    if let (Some(id), Some(by)) =
                        (v["event_id"].as_str(), v["published_by"].as_str())
                    {
                        s2(GroupMsg::Seen {
                            id: id.to_string(),
                            by: by.to_string(),
                        });
                    }
                })
                .await
                .map_err(|e| format!("cannot subscribe to {warnings}: {e}."))?,
        );
        let all = format!("{base}/**");
        let s3 = send.clone();
        subs.push(
            session
                .liveliness()
                .declare_subscriber(&all)
                .history(true)
                .callback(move |zs| {
                    s3(GroupMsg::Token {
                        key: zs.key_expr().as_str().to_string(),
                        alive: zs.kind() == SampleKind::Put,
                    });
                })
                .await
                .map_err(|e| format!("cannot subscribe to the tokens {all}: {e}."))?,
        );
        let member_key = format!("{base}/member/{me}");
        let member = session
            .liveliness()
            .declare_token(&member_key)
            .await
            .map_err(|e| format!("cannot declare the liveliness token {member_key}: {e}."))?;
        // A liveliness get after the subscriber: its answer comes after the history
        // the subscriber was sent, so once it is in, the view is complete.
        let timeout = std::time::Duration::from_secs_f64(fleet.settings.takeover_s.min(10.0));
        let session2 = session.clone();
        tokio::spawn(async move {
            if let Ok(r) = session2.liveliness().get(&all).timeout(timeout).await {
                while r.recv_async().await.is_ok() {}
            }
            let _ = tx.send(GroupMsg::Ready).await;
        });
        info!(group = %base, daemon_id = %me, "joined the standby group");
        Ok(Group {
            base,
            lead: Leadership::new(&me),
            pending: Pending::default(),
            rx,
            _member: member,
            leader_token: None,
            subs,
            lost,
        })
    }
}

/// The TCP endpoints this process listens on (`tcp/ADDR:PORT`), read from the kernel:
/// the sockets in `/proc/self/fd` that `/proc/self/net/tcp{,6}` lists as listening.
/// Zenoh is the daemon's only listener, so these are its endpoints, with the port the
/// system chose for `:0`. Empty where `/proc` is not available.
pub fn bound_tcp_endpoints() -> Vec<String> {
    let mut inodes = std::collections::BTreeSet::new();
    if let Ok(dir) = std::fs::read_dir("/proc/self/fd") {
        for e in dir.flatten() {
            if let Ok(target) = std::fs::read_link(e.path()) {
                let t = target.to_string_lossy();
                if let Some(n) = t
                    .strip_prefix("socket:[")
                    .and_then(|r| r.strip_suffix(']'))
                    .and_then(|n| n.parse::<u64>().ok())
                {
                    inodes.insert(n);
                }
            }
        }
    }
    let mut out = Vec::new();
    for table in ["/proc/self/net/tcp", "/proc/self/net/tcp6"] {
        let Ok(text) = std::fs::read_to_string(table) else {
            continue;
        };
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            // sl local_address rem_address st tx:rx tr:when retrnsmt uid timeout inode
            if f.len() < 10 || f[3] != "0A" {
                continue;
            }
            let Ok(inode) = f[9].parse::<u64>() else {
                continue;
            };
            if !inodes.contains(&inode) {
                continue;
            }
            if let Some(addr) = proc_net_addr(f[1]) {
                out.push(format!("tcp/{addr}"));
            }
        }
    }
    out.sort();
    out.dedup();
    out
}

/// `0100007F:1F90` (IPv4) or 32 hex digits + port (IPv6), as `/proc/net/tcp` writes a
/// local address (each 32-bit word in host byte order).
fn proc_net_addr(field: &str) -> Option<std::net::SocketAddr> {
    let (ip, port) = field.split_once(':')?;
    let port = u16::from_str_radix(port, 16).ok()?;
    let words: Vec<u32> = (0..ip.len() / 8)
        .map(|k| u32::from_str_radix(&ip[8 * k..8 * k + 8], 16).ok())
        .collect::<Option<_>>()?;
    let ip: std::net::IpAddr = match words.as_slice() {
        [w] => std::net::Ipv4Addr::from(w.to_ne_bytes()).into(),
        [a, b, c, d] => {
            let mut bytes = [0u8; 16];
            for (k, w) in [a, b, c, d].iter().enumerate() {
                bytes[4 * k..4 * k + 4].copy_from_slice(&w.to_ne_bytes());
            }
            std::net::Ipv6Addr::from(bytes).into()
        }
        _ => return None,
    };
    Some(std::net::SocketAddr::new(ip, port))
}

/// What a queryable answers.
#[derive(Debug, Clone, Copy)]
enum Answer {
    Status,
    Report,
}

impl Answer {
    fn suffix(self) -> &'static str {
        match self {
            Answer::Status => "status",
            Answer::Report => "report",
        }
    }
}

/// Sends the shell a request and waits for its answer; None once the shell is gone.
async fn ask<T>(
    control: &tokio::sync::mpsc::Sender<Control>,
    make: impl FnOnce(oneshot::Sender<T>) -> Control,
) -> Option<T> {
    let (tx, rx) = oneshot::channel();
    control.send(make(tx)).await.ok()?;
    rx.await.ok()
}

/// Answers the queries of one queryable until shutdown: asks the shell, replies once
/// per machine whose key the query's key expression intersects.
async fn answer(
    what: Answer,
    queryable: ::zenoh::query::Queryable<
        ::zenoh::handlers::FifoChannelHandler<::zenoh::query::Query>,
    >,
    control: tokio::sync::mpsc::Sender<Control>,
    mut shutdown: super::transport::Shutdown,
    prefix: String,
    fleet: Arc<FleetView>,
) {
    loop {
        let q = tokio::select! {
            _ = shutdown.wait() => break,
            r = queryable.recv_async() => match r { Ok(q) => q, Err(_) => break },
        };
        // A standby stays silent: the leader answers for the group.
        if !fleet.publishing() {
            continue;
        }
        let replies: Vec<(String, Vec<u8>, ZEncoding)> = match what {
            Answer::Status => {
                let Some(reports) = ask(&control, |reply| Control::Status { reply }).await else {
                    break;
                };
                reports
                    .iter()
                    .map(|r| {
                        let body = serde_json::to_vec(&r.json).unwrap_or_default();
                        (r.machine.clone(), body, ZEncoding::APPLICATION_JSON)
                    })
                    .collect()
            }
            Answer::Report => {
                let Some(pages) = ask(&control, |reply| Control::Report { reply }).await else {
                    break;
                };
                pages
                    .into_iter()
                    .map(|(m, html)| (m, html.into_bytes(), ZEncoding::TEXT_HTML))
                    .collect()
            }
        };
        for (machine, body, enc) in replies {
            let key = format!("{prefix}/{machine}/{}", what.suffix());
            let Ok(ke) = KeyExpr::try_from(key) else {
                continue;
            };
            if !q.key_expr().intersects(&ke) {
                continue;
            }
            if let Err(e) = q.reply(ke, body).encoding(enc).await {
                debug!("{} reply failed: {e}", what.suffix());
            }
        }
    }
    let _ = queryable.undeclare().await;
}

/// Most input keys declared on the session (configured and learnt inputs).
const MAX_DECLARED_KEYS: usize = 4096;

/// The input keys declared on the session: zenoh then keeps the route from each of
/// them to our subscribers instead of matching every sample's key against the
/// subscriptions again (about 3x the ingest rate on loopback).
#[derive(Default)]
struct Keys {
    declared: BTreeMap<String, KeyExpr<'static>>,
}

impl Keys {
    async fn declare(
        &mut self,
        session: &Session,
        prefix: &str,
        inputs: &[(MessageKind, String, String)],
    ) {
        for (kind, m, id) in inputs {
            if self.declared.len() >= MAX_DECLARED_KEYS {
                return;
            }
            let key = match kind {
                MessageKind::Vector1X => format!("{prefix}/{m}/vector1x/{id}"),
                MessageKind::OilState => format!("{prefix}/{m}/oil/{id}"),
            };
            if self.declared.contains_key(&key) {
                continue;
            }
            match session.declare_keyexpr(key.clone()).await {
                Ok(k) => {
                    self.declared.insert(key, k);
                }
                Err(e) => debug!("cannot declare the key {key}: {e}"),
            }
        }
    }
}

/// The output side: warnings, status, liveliness tokens, declared input keys, and in a
/// standby group the leadership and the events held until the leader publishes them.
struct Sink {
    session: Session,
    prefix: String,
    counters: Arc<ShellCounters>,
    tokens: BTreeMap<String, ::zenoh::liveliness::LivelinessToken>,
    keys: Keys,
    fleet: Arc<FleetView>,
    scope_tx: tokio::sync::watch::Sender<Vec<String>>,
    group: Option<Group>,
    _info_token: ::zenoh::liveliness::LivelinessToken,
}

/// The next message of the group, or never (no group).
async fn group_recv(g: &mut Option<Group>) -> Option<GroupMsg> {
    match g {
        Some(g) => g.rx.recv().await,
        None => std::future::pending().await,
    }
}

/// Publishes `body` on `key` (reliable, blocking congestion control).
async fn put(session: &Session, counters: &ShellCounters, key: String, body: Vec<u8>) {
    let r = session
        .put(&key, body)
        .encoding(ZEncoding::APPLICATION_JSON)
        .congestion_control(CongestionControl::Block)
        .await;
    if let Err(e) = r {
        ShellCounters::add(&counters.outputs_failed, 1);
        warn!("publishing on {key} failed: {e}");
    }
}

impl Sink {
    async fn run(mut self, mut rx: broadcast::Receiver<Outbound>, watching: Vec<String>) {
        self.watch(&watching).await;
        loop {
            let item = tokio::select! {
                r = rx.recv() => r,
                Some(m) = group_recv(&mut self.group) => {
                    self.on_group(m).await;
                    continue;
                }
            };
            match item {
                Ok(Outbound::Event(e)) => self.event(e).await,
                Ok(Outbound::Status(reports)) => {
                    if !self.fleet.publishing() {
                        continue;
                    }
                    for r in reports.iter() {
                        let key = format!("{}/{}/status", self.prefix, r.machine);
                        let body = serde_json::to_vec(&r.json).unwrap_or_default();
                        put(&self.session, &self.counters, key, body).await;
                    }
                }
                Ok(Outbound::Watching(m)) => self.watch(&m).await,
                Ok(Outbound::Inputs(v)) => {
                    let (session, prefix) = (self.session.clone(), self.prefix.clone());
                    self.keys.declare(&session, &prefix, &v).await;
                }
                Ok(Outbound::Scope(p)) => {
                    let _ = self.scope_tx.send(p.to_vec());
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    ShellCounters::add(&self.counters.outputs_dropped, n);
                    warn!(dropped = n, "zenoh sink too slow: outputs dropped");
                }
                Err(broadcast::error::RecvError::Closed) => break,
            }
        }
        for (_, t) in std::mem::take(&mut self.tokens) {
            let _ = t.undeclare().await;
        }
        if let Some(g) = self.group.take() {
            if let Some(t) = g.leader_token {
                let _ = t.undeclare().await;
            }
            for s in g.subs {
                let _ = s.undeclare().await;
            }
        }
    }

    /// One event of the Monitor: published at once by a single daemon or the leader
    /// (with `event_id` and `published_by` in a group), held by a standby until the
    /// leader publishes it; never published twice by the group's members when the
    /// leader's publication has been seen.
    async fn event(&mut self, e: Arc<Event>) {
        let key = format!("{}/{}/warning", self.prefix, key_segment(&e.machine));
        let Some(g) = self.group.as_mut() else {
            let body = serde_json::to_vec(&*e).unwrap_or_default();
            put(&self.session, &self.counters, key, body).await;
            return;
        };
        let id = event_id(&e);
        if g.pending.seen(&id) {
            return;
        }
        if g.lead.leading() {
            g.pending.mark_seen(&id);
            let body = serde_json::to_vec(&event_json(&e, &id, &self.fleet.settings.daemon_id))
                .unwrap_or_default();
            put(&self.session, &self.counters, key, body).await;
        } else {
            g.pending.hold(id, e);
            self.fleet.set_leadership(&g.lead, g.pending.len());
        }
    }

    /// A message of the group: a warning the leader published, a token, the first view.
    async fn on_group(&mut self, m: GroupMsg) {
        let me = self.fleet.settings.daemon_id.clone();
        let Some(g) = self.group.as_mut() else {
            return;
        };
        match m {
            GroupMsg::Seen { id, by } => {
                if by != me {
                    g.pending.mark_seen(&id);
                }
            }
            GroupMsg::Token { key, alive } => {
                if let Some(t) = fleet::parse_token(&g.base, &key) {
                    g.lead.token(t, alive);
                }
            }
            GroupMsg::Ready => g.lead.ready(),
        }
        let lost = g.lost.load(std::sync::atomic::Ordering::Relaxed);
        if lost > 0 {
            warn!(lost, "standby group messages lost (queue full)");
            g.lost.store(0, std::sync::atomic::Ordering::Relaxed);
        }
        match g.lead.decide(wall_ns()) {
            Change::None => {}
            Change::BecameLeader { previous } => {
                let key = g.lead.claim_key(&g.base);
                match self.session.liveliness().declare_token(&key).await {
                    Ok(t) => g.leader_token = Some(t),
                    Err(e) => warn!("cannot declare the leader token {key}: {e}"),
                }
                // The events the old leader had not published, oldest first, then live.
                let held = g.pending.take();
                let n = held.len();
                for (id, e) in held {
                    g.pending.mark_seen(&id);
                    let key = format!("{}/{}/warning", self.prefix, key_segment(&e.machine));
                    let body = serde_json::to_vec(&event_json(&e, &id, &me)).unwrap_or_default();
                    put(&self.session, &self.counters, key, body).await;
                }
                match previous {
                    Some(p) => warn!(
                        group = %g.base, previous = %p, published_pending = n,
                        takeovers = g.lead.takeovers,
                        "takeover: {me} now leads the group ({p} is gone); {n} pending event(s) published"
                    ),
                    None => info!(group = %g.base, "{me} leads the group"),
                }
            }
            Change::SteppedDown { to } => {
                if let Some(t) = g.leader_token.take() {
                    let _ = t.undeclare().await;
                }
                warn!(group = %g.base, leader = %to, "stepping down: {to} leads the group (its claim is later); {me} is standby");
            }
        }
        self.fleet.set_leadership(&g.lead, g.pending.len());
    }

    /// Liveliness tokens follow the set of watched machines.
    async fn watch(&mut self, machines: &[String]) {
        let gone: Vec<String> = self
            .tokens
            .keys()
            .filter(|m| !machines.contains(m))
            .cloned()
            .collect();
        for m in gone {
            if let Some(t) = self.tokens.remove(&m) {
                let _ = t.undeclare().await;
            }
        }
        for m in machines {
            if self.tokens.contains_key(m) {
                continue;
            }
            let key = format!("{}/{}/monitor", self.prefix, m);
            match self.session.liveliness().declare_token(&key).await {
                Ok(t) => {
                    self.tokens.insert(m.clone(), t);
                }
                Err(e) => warn!("cannot declare liveliness token {key}: {e}"),
            }
        }
    }
}

/// The wall clock, ns since the Unix epoch.
fn wall_ns() -> i64 {
    chrono::Utc::now().timestamp_nanos_opt().unwrap_or(i64::MAX)
}

/// A machine id as one key segment: ids that cannot be one (empty, wildcards, '/',
/// as in events about input from an unknown source) go to `_unknown`.
fn key_segment(id: &str) -> &str {
    if id.is_empty() || id.contains(['/', '*', '$', '?', '#']) {
        "_unknown"
    } else {
        id
    }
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
        key_prefix: "spiral".into(),
        max_sessions: crate::config::DEFAULT_MAX_SESSIONS,
    };
    let mut cfg = zenoh_config(&settings)?;
    if listen.is_empty() {
        cfg.insert_json5("listen/endpoints", "[]")
            .map_err(|source| ZenohError::Setting {
                key: "listen/endpoints".into(),
                value: "[]".into(),
                source,
            })?;
    }
    ::zenoh::open(cfg).await.map_err(ZenohError::Open)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The kernel's view of our own listening socket is read back exactly.
    #[test]
    fn bound_endpoints_include_a_listener_of_ours() {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = l.local_addr().unwrap().port();
        let eps = bound_tcp_endpoints();
        if std::path::Path::new("/proc/self/net/tcp").exists() {
            assert!(eps.contains(&format!("tcp/127.0.0.1:{port}")), "{eps:?}");
        }
        assert_eq!(
            proc_net_addr("0100007F:1F90"),
            Some("127.0.0.1:8080".parse().unwrap())
        );
    }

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
    fn keys_parse() {
        assert_eq!(
            parse_key("spiral", "spiral/tg1/vector1x/B8X"),
            Some(KeyKind::Input(MessageKind::Vector1X, "tg1", "B8X"))
        );
        assert_eq!(
            parse_key("site/a", "site/a/tg1/oil/B8"),
            Some(KeyKind::Input(MessageKind::OilState, "tg1", "B8"))
        );
        assert_eq!(
            parse_key("spiral", "spiral/tg1/ack"),
            Some(KeyKind::Ack("tg1"))
        );
        assert_eq!(parse_key("spiral", "spiral/tg1/warning"), None);
        assert_eq!(parse_key("spiral", "spiral/tg1/vector1x"), None);
        assert_eq!(parse_key("spiral", "spiral/tg1/vector1x/B8X/extra"), None);
        assert_eq!(parse_key("spiral", "spiral/tg1/ack/x"), None);
        assert_eq!(parse_key("spiral", "spiralx/tg1/ack"), None);
    }

    #[test]
    fn encodings_resolve() {
        assert_eq!(
            wire_encoding(&ZEncoding::APPLICATION_CDR, b"\0\x01\0\0"),
            Ok(Encoding::Cdr)
        );
        assert_eq!(
            wire_encoding(&ZEncoding::default(), b"{}"),
            Ok(Encoding::Json)
        );
        assert_eq!(
            wire_encoding(&ZEncoding::default(), b"\0\x01"),
            Ok(Encoding::Cdr)
        );
        assert!(wire_encoding(&ZEncoding::IMAGE_PNG, b"x").is_err());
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
