//! The rmw_zenoh backend: the daemon as a ROS 2 Jazzy node on rmw_zenoh, written with
//! the zenoh crate directly.
//!
//! Why not ros2-client's Zenoh backend: it knows REP 2011 type hashes only for a
//! built-in table of standard types and publishes `RIHS01_000...0` for every other
//! type. A C++ rmw_zenoh subscriber declares the exact key, hash included, so it never
//! receives such samples. Here the hashes are computed from the `.msg` files
//! ([`super::type_hash`], [`super::msgs::type_hash`]) and every key, attachment and
//! liveliness token is written as rmw_zenoh writes it:
//!
//! - data key `<domain>/<fully qualified topic without leading '/'>/<dds type>/RIHS01_<hash>`,
//!   payload the CDR message with its 4-byte encapsulation header;
//! - attachment (zenoh-ext serialization, 33 bytes): i64 sequence number from 1, i64
//!   source timestamp in ns, the 16-byte publisher GID preceded by its length 0x10;
//! - liveliness tokens `@ros2_lv/<domain>/<zid>/<nid>/<eid>/<NN|MP|MS>/<enclave>/<ns>/<node>`
//!   and, for endpoints, `/<topic>/<dds type>/<hash>/<qos>` with '/' written as '%'.
//!
//! Inputs: every type and hash on `/spiral/vector1x` and `/spiral/oil_state` is taken
//! (`<domain>/spiral/vector1x/*/*`), so a wrong type on our topic is a counted
//! rejection rather than silence; samples without an attachment (which C++ rmw_zenoh
//! drops) are accepted.

use std::sync::Arc;

use ::zenoh::Session;
use ::zenoh::bytes::ZBytes;
use ::zenoh::qos::CongestionControl;
use sha2::{Digest, Sha256};
use tracing::{info, warn};

use super::gaps::{Gaps, LossNote};
use super::msgs::{self, Topic};
use super::{OutTopic, Publish, PublishFuture, Ros2Settings, decode_message, wrong_type};
use crate::config::{ZenohMode, ZenohSettings};
use crate::daemon::transport::{
    Inbound, Rejection, ShellCounters, StartFuture, Transport, TransportCtx,
};
use crate::daemon::zenoh::ZenohError;
use crate::io::key::{RmwDataKey, RmwEndpoint, RmwToken, rmw_qos, rmw_tokens_of_domain};
use crate::io::payload::MessageKind;
use crate::monitor::RejectReason;

pub use crate::io::key::RmwEntity as EntityKind;

/// rmw_zenoh's attachment of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// Sequence number of the publisher, from 1.
    pub sequence_number: i64,
    /// Source timestamp, ns since the Unix epoch.
    pub source_timestamp_ns: i64,
    /// Publisher GID.
    pub gid: [u8; 16],
}

impl Attachment {
    /// The 33 bytes: two little-endian i64 (zenoh-ext serialization), the GID length as
    /// a LEB128 varint (16 = one byte), the GID.
    pub fn encode(&self) -> [u8; 33] {
        let mut b = [0u8; 33];
        b[..8].copy_from_slice(&self.sequence_number.to_le_bytes());
        b[8..16].copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        b[16] = 16;
        b[17..].copy_from_slice(&self.gid);
        b
    }

    /// Reads the 33 bytes.
    pub fn decode(b: &[u8]) -> Result<Attachment, BadAttachment> {
        if b.len() != 33 || b[16] != 16 {
            return Err(BadAttachment { len: b.len() });
        }
        let i = |r: std::ops::Range<usize>| i64::from_le_bytes(b[r].try_into().expect("8 bytes"));
        Ok(Attachment {
            sequence_number: i(0..8),
            source_timestamp_ns: i(8..16),
            gid: b[17..].try_into().expect("16 bytes"),
        })
    }
}

/// An attachment that is not rmw_zenoh's 33 bytes (sequence number, source timestamp,
/// GID length 16, GID).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("an rmw_zenoh attachment has 33 bytes with the GID length 16 at byte 16; got {len} bytes")]
pub struct BadAttachment {
    /// The attachment's length, bytes.
    pub len: usize,
}

/// The data key of `topic` in `namespace` on `domain` (`io::key::RmwDataKey`).
pub fn data_key(domain: u16, namespace: &str, topic: &Topic) -> String {
    let fq = topic.qualified(namespace);
    let (dds_type, hash) = (topic.dds_type(), msgs::type_hash(topic.type_name));
    RmwDataKey {
        domain,
        topic: &fq,
        dds_type: &dds_type,
        type_hash: &hash,
    }
    .to_string()
}

/// The data keys of `topic` in `namespace` on `domain` with any type and hash: what
/// the daemon subscribes to, so a wrong type on our topic is a counted rejection.
pub fn any_type_key(domain: u16, namespace: &str, topic: &Topic) -> String {
    RmwDataKey::any_type(domain, &topic.qualified(namespace)).to_string()
}

/// Every liveliness token of `domain` (`@ros2_lv/<domain>/**`).
pub fn domain_tokens(domain: u16) -> String {
    rmw_tokens_of_domain(domain)
}

/// The liveliness token of an entity of our node (`eid` 0 is the node itself), with
/// the topic and the depth announced for an endpoint (`io::key::RmwToken`).
pub fn liveliness_token(
    s: &Ros2Settings,
    zid: &str,
    eid: u32,
    kind: EntityKind,
    topic: Option<(&Topic, usize)>,
) -> String {
    RmwToken {
        domain: s.domain_id,
        zid: zid.to_string(),
        node_id: 0,
        entity_id: eid,
        kind,
        enclave: "/".into(),
        namespace: s.namespace.clone(),
        node: s.node_name.clone(),
        endpoint: topic.map(|(topic, depth)| RmwEndpoint {
            topic: topic.qualified(&s.namespace),
            dds_type: topic.dds_type(),
            type_hash: msgs::type_hash(topic.type_name).to_string(),
            qos: rmw_qos(depth),
        }),
    }
    .to_string()
}

/// What the subscription of one input topic keeps between samples: the size limit,
/// the sequence numbers of each publisher (by GID) and the capped log line about the
/// samples they numbered but the daemon never got.
///
/// A sample over `max_payload_bytes` + 64 KiB never reaches the daemon: zenoh drops it
/// while reassembling it (`transport/link/rx/max_message_size`), without a counter or
/// a log line above trace level. Its publisher numbered it, so the next sample of that
/// publisher shows the jump, counted in `inputs_lost` as on DDS. A publisher that sends
/// no attachment (C++ rmw_zenoh always does) cannot be followed.
pub struct RmwIntake {
    kind: MessageKind,
    topic: String,
    type_name: &'static str,
    expected_type: String,
    max_payload_bytes: usize,
    gaps: Gaps<[u8; 16]>,
    lost_note: LossNote,
}

impl RmwIntake {
    /// The intake of the input topic of `kind` in `namespace`.
    pub fn new(kind: MessageKind, namespace: &str, max_payload_bytes: usize) -> Self {
        let topic = msgs::input_topic(kind);
        RmwIntake {
            kind,
            topic: topic.qualified(namespace),
            type_name: topic.type_name,
            expected_type: topic.dds_type(),
            max_payload_bytes,
            gaps: Gaps::default(),
            lost_note: LossNote::default(),
        }
    }

    /// One sample as zenoh handed it over: its key, payload and attachment (None: the
    /// publisher sent none). The samples, or a rejection with one sentence: a key that
    /// is not a data key of ours, another type on our topic, an attachment that is not
    /// rmw_zenoh's, a payload too large or not a message. Samples of the publisher that
    /// never arrived (a jump in its sequence numbers) are added to `inputs_lost`.
    pub fn take(
        &mut self,
        key: &str,
        payload: &[u8],
        attachment: Option<&[u8]>,
        counters: &ShellCounters,
    ) -> Inbound {
        let malformed = |detail: String| {
            Inbound::Rejected(Rejection {
                stamp_ns: None,
                machine: None,
                probe: None,
                reason: RejectReason::Malformed,
                detail,
            })
        };
        let Some(k) = RmwDataKey::parse(key) else {
            return malformed(format!(
                "{} on ROS 2 topic {}: the key {key:?} is not an rmw_zenoh data key (<domain>/<topic>/<type>/<hash>)",
                self.type_name, self.topic
            ));
        };
        if k.dds_type != self.expected_type {
            // Escaped: a key may hold any character, a newline too (one line in the log).
            let got = k.dds_type.escape_debug().to_string();
            return wrong_type(&self.topic, &got, &self.expected_type);
        }
        if let Some(a) = attachment {
            let a = match Attachment::decode(a) {
                Ok(a) if a.sequence_number >= 1 => a,
                Ok(a) => {
                    return malformed(format!(
                        "{} on ROS 2 topic {}: the attachment's sequence number is {}, rmw_zenoh counts from 1",
                        self.type_name, self.topic, a.sequence_number
                    ));
                }
                Err(e) => {
                    return malformed(format!(
                        "{} on ROS 2 topic {}: {e}",
                        self.type_name, self.topic
                    ));
                }
            };
            let lost = self.gaps.lost_before(a.gid, a.sequence_number);
            ShellCounters::add(&counters.inputs_lost, lost);
            if let Some(lost) = self.lost_note.add(lost, std::time::Instant::now()) {
                warn!(
                    lost,
                    topic = %self.topic,
                    "rmw_zenoh samples lost before the daemon took them (a jump in a publisher's sequence numbers: a sample over the message size limit of {} bytes that zenoh dropped while reassembling it, or one lost on the way)",
                    self.max_payload_bytes + crate::daemon::zenoh::MESSAGE_OVERHEAD_BYTES
                );
            }
        }
        decode_message(self.kind, payload, self.max_payload_bytes)
    }
}

/// A GID for a token: 16 bytes of the SHA-256 of its key (rmw_zenoh hashes the same
/// key, with XXH3; any stable value unique per entity serves).
pub fn gid_of(token: &str) -> [u8; 16] {
    let d = Sha256::digest(token.as_bytes());
    d[..16].try_into().expect("16 bytes")
}

/// The rmw_zenoh transport of the daemon.
pub struct RmwZenohTransport {
    settings: Ros2Settings,
}

impl RmwZenohTransport {
    /// A transport with these settings (not connected until started).
    pub fn new(settings: Ros2Settings) -> Self {
        RmwZenohTransport { settings }
    }
}

/// The zenoh config of the rmw_zenoh session: peer, multicast scouting off, the
/// configured endpoints, and the daemon's message-size and session limits (as the
/// Zenoh transport has them).
pub fn session_config(
    s: &Ros2Settings,
    max_payload_bytes: usize,
) -> Result<::zenoh::Config, ZenohError> {
    let z = ZenohSettings {
        enabled: true,
        mode: Some(ZenohMode::Peer),
        listen: s.zenoh_listen.clone(),
        connect: s.zenoh_connect.clone(),
        multicast_scouting: Some(false),
        gossip_scouting: None,
        config_file: None,
        key_prefix: "spiral".into(),
        max_sessions: crate::config::DEFAULT_MAX_SESSIONS,
    };
    let mut cfg = crate::daemon::zenoh::session_config(&z, max_payload_bytes)?;
    if s.zenoh_listen.is_empty() {
        cfg.insert_json5("listen/endpoints", "[]")
            .map_err(|source| ZenohError::Setting {
                key: "listen/endpoints".into(),
                value: "[]".into(),
                source,
            })?;
    }
    Ok(cfg)
}

/// Opens the rmw_zenoh session ([`session_config`]).
pub async fn open_session(
    s: &Ros2Settings,
    max_payload_bytes: usize,
) -> Result<Session, ZenohError> {
    let cfg = session_config(s, max_payload_bytes)?;
    ::zenoh::open(cfg).await.map_err(ZenohError::Open)
}

/// Input depth announced in the subscriptions' tokens (the Monitor takes each sample
/// on zenoh's receive thread, so this is only what a ROS 2 tool shows).
const TOKEN_INPUT_DEPTH: usize = 1000;
/// Output depth announced in the publishers' tokens.
const TOKEN_OUTPUT_DEPTH: usize = 10;

/// The writers of the output topics.
struct Writers {
    session: Session,
    keys: [String; 2],
    gids: [[u8; 16]; 2],
    seq: [i64; 2],
    /// The daemon's clock: the attachments' source timestamps.
    clock: Arc<dyn crate::daemon::clock::Clock>,
}

impl Publish for Writers {
    fn publish(&mut self, topic: OutTopic, cdr: Vec<u8>) -> PublishFuture<'_> {
        let i = match topic {
            OutTopic::Warnings => 0,
            OutTopic::Diagnostics => 1,
        };
        self.seq[i] += 1;
        let att = Attachment {
            sequence_number: self.seq[i],
            source_timestamp_ns: self.clock.wall_ns(),
            gid: self.gids[i],
        };
        Box::pin(async move {
            self.session
                .put(&self.keys[i], cdr)
                .attachment(ZBytes::from(att.encode().to_vec()))
                .congestion_control(CongestionControl::Block)
                .await
                .map_err(|e| super::PublishError {
                    operation: format!("zenoh put on {}", self.keys[i]),
                    detail: e.to_string(),
                })
        })
    }
}

impl Transport for RmwZenohTransport {
    fn name(&self) -> &'static str {
        "ros2 (rmw_zenoh)"
    }

    fn start(self: Box<Self>, ctx: TransportCtx) -> StartFuture {
        Box::pin(async move {
            let s = self.settings;
            let session = open_session(&s, ctx.max_payload_bytes).await?;
            let zid = session.zid().to_string();
            let mut tokens = Vec::new();
            let declare = |t: String| {
                let session = session.clone();
                async move {
                    session
                        .liveliness()
                        .declare_token(t.clone())
                        .await
                        .map_err(|e| format!("cannot declare the liveliness token {t}: {e}."))
                }
            };
            tokens.push(declare(liveliness_token(&s, &zid, 0, EntityKind::Node, None)).await?);

            let mut subscribers = Vec::new();
            for (eid, kind) in [(1u32, MessageKind::Vector1X), (2, MessageKind::OilState)] {
                let topic = msgs::input_topic(kind);
                let ke = any_type_key(s.domain_id, &s.namespace, &topic);
                let intake = std::sync::Mutex::new(RmwIntake::new(
                    kind,
                    &s.namespace,
                    ctx.max_payload_bytes,
                ));
                let inbound = ctx.inbound.clone();
                let counters = ctx.counters.clone();
                let sub = session
                    .declare_subscriber(&ke)
                    .callback(move |zs| {
                        let attachment = zs.attachment().map(|a| a.to_bytes());
                        let item = intake
                            .lock()
                            .unwrap_or_else(std::sync::PoisonError::into_inner)
                            .take(
                                zs.key_expr().as_str(),
                                &zs.payload().to_bytes(),
                                attachment.as_deref(),
                                &counters,
                            );
                        let _ = inbound.deliver(&counters, item);
                    })
                    .await
                    .map_err(|e| format!("cannot subscribe to {ke}: {e}."))?;
                subscribers.push(sub);
                tokens.push(
                    declare(liveliness_token(
                        &s,
                        &zid,
                        eid,
                        EntityKind::Subscription,
                        Some((&topic, TOKEN_INPUT_DEPTH)),
                    ))
                    .await?,
                );
            }

            let outs = [msgs::TOPIC_WARNINGS, msgs::TOPIC_DIAGNOSTICS];
            let mut gids = [[0u8; 16]; 2];
            for (i, topic) in outs.iter().enumerate() {
                let t = liveliness_token(
                    &s,
                    &zid,
                    3 + i as u32,
                    EntityKind::Publisher,
                    Some((topic, TOKEN_OUTPUT_DEPTH)),
                );
                gids[i] = gid_of(&t);
                tokens.push(declare(t).await?);
            }
            let writers = Writers {
                session: session.clone(),
                keys: [
                    data_key(s.domain_id, &s.namespace, &outs[0]),
                    data_key(s.domain_id, &s.namespace, &outs[1]),
                ],
                gids,
                clock: ctx.clock.clone(),
                seq: [0, 0],
            };
            info!(
                domain = s.domain_id,
                namespace = %s.namespace,
                node = %s.node_name,
                connect = ?s.zenoh_connect,
                listen = ?s.zenoh_listen,
                warnings = %writers.keys[0],
                "ros2 transport ready (rmw_zenoh)"
            );

            let mut shutdown = ctx.shutdown.clone();
            let stop_sources = tokio::spawn(async move {
                shutdown.wait().await;
                for sub in subscribers {
                    let _ = sub.undeclare().await;
                }
            });
            let outputs = tokio::spawn(super::run_outputs(
                writers,
                ctx.outbound,
                ctx.control.clone(),
                Arc::clone(&ctx.counters),
                ctx.shutdown.clone(),
                ctx.clock.clone(),
            ));
            drop(ctx.inbound);
            let task: crate::daemon::transport::TransportTask = Box::pin(async move {
                let _ = stop_sources.await;
                let _ = outputs.await;
                for t in tokens {
                    let _ = t.undeclare().await;
                }
                if let Err(e) = session.close().await {
                    warn!("closing the rmw_zenoh session: {e}");
                }
            });
            Ok(task)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::daemon::ros2::settings::Ros2Backend;

    fn settings() -> Ros2Settings {
        Ros2Settings {
            enabled: true,
            backend: Ros2Backend::Zenoh,
            domain_id: 0,
            namespace: "/".into(),
            node_name: "spiralwatch".into(),
            interfaces: vec![],
            input_history_depth: 10,
            reorder_window: std::time::Duration::ZERO,
            zenoh_connect: vec![],
            zenoh_listen: vec![],
        }
    }

    #[test]
    fn attachment_is_33_bytes_and_round_trips() {
        let a = Attachment {
            sequence_number: 1,
            source_timestamp_ns: 1_765_584_000_000_000_000,
            gid: [7; 16],
        };
        let b = a.encode();
        assert_eq!(b.len(), 33);
        assert_eq!(&b[..8], &[1, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(b[16], 0x10);
        assert_eq!(Attachment::decode(&b).unwrap(), a);
        assert!(Attachment::decode(&b[..32]).is_err());
    }

    #[test]
    fn the_intake_counts_jumps_and_refuses_bad_attachments_in_one_sentence() {
        let c = ShellCounters::default();
        let mut i = RmwIntake::new(MessageKind::Vector1X, "/", 1 << 20);
        let key = data_key(0, "/", &msgs::TOPIC_VECTOR1X);
        let att = |sn: i64| {
            Attachment {
                sequence_number: sn,
                source_timestamp_ns: 0,
                gid: [3; 16],
            }
            .encode()
        };
        let sentence = |item: Inbound| match item {
            Inbound::Rejected(r) => {
                assert!(!r.detail.is_empty() && !r.detail.contains('\n'), "{r:?}");
                r.detail
            }
            other => panic!("not refused: {other:?}"),
        };
        // A payload that is not a message: refused, the attachment still followed.
        i.take(&key, b"x", Some(&att(1)), &c);
        i.take(&key, b"x", Some(&att(4)), &c);
        assert_eq!(c.inputs_lost.load(std::sync::atomic::Ordering::Relaxed), 2);
        let d = sentence(i.take(&key, b"x", Some(&att(5)[..20]), &c));
        assert!(d.contains("33 bytes") && d.contains("got 20"), "{d}");
        let d = sentence(i.take(&key, b"x", Some(&att(0)), &c));
        assert!(d.contains("counts from 1"), "{d}");
        let d = sentence(i.take("0/spiral/vector1x", b"x", None, &c));
        assert!(d.contains("not an rmw_zenoh data key"), "{d}");
        let d = sentence(i.take(
            "0/spiral/vector1x/std_msgs::msg::dds_::String_/RIHS01_0",
            b"x",
            None,
            &c,
        ));
        assert!(d.contains("wrong type"), "{d}");
        // A type with a newline (a key may hold one) stays on one line.
        let d = sentence(i.take("0/spiral/vector1x/a\nb/RIHS01_0", b"x", None, &c));
        assert!(d.contains("a\\nb"), "{d}");
        assert_eq!(c.inputs_lost.load(std::sync::atomic::Ordering::Relaxed), 2);
    }

    #[test]
    fn keys_and_tokens_follow_rmw_zenoh() {
        let s = settings();
        let k = data_key(0, "/", &msgs::TOPIC_VECTOR1X);
        assert!(
            k.starts_with("0/spiral/vector1x/spiral_msgs::msg::dds_::Vector1X_/RIHS01_"),
            "{k}"
        );
        assert_eq!(
            k.len(),
            "0/spiral/vector1x/spiral_msgs::msg::dds_::Vector1X_/".len() + 71
        );
        assert!(
            data_key(3, "/site", &msgs::TOPIC_DIAGNOSTICS)
                .starts_with("3/diagnostics/diagnostic_msgs::msg::dds_::DiagnosticArray_/RIHS01_")
        );
        assert_eq!(
            liveliness_token(&s, "abc", 0, EntityKind::Node, None),
            "@ros2_lv/0/abc/0/0/NN/%/%/spiralwatch"
        );
        let t = liveliness_token(
            &s,
            "abc",
            3,
            EntityKind::Publisher,
            Some((&msgs::TOPIC_WARNINGS, 10)),
        );
        assert!(
            t.starts_with(
                "@ros2_lv/0/abc/0/3/MP/%/%/spiralwatch/%spiral%warnings/spiral_msgs::msg::dds_::SpiralWarning_/RIHS01_"
            ) && t.ends_with("/::,10:,:,:,,"),
            "{t}"
        );
    }
}
