//! The input side of the Zenoh transport: subscriptions on the daemon's input scope
//! (re-declared on reload, only what changed), and the callback that turns a zenoh
//! sample into an [`Inbound`] item on zenoh's receive thread: the key says what it is
//! ([`MachineKey`]), the zenoh encoding how to decode it, and the one decode-and-count
//! path of the transports ([`decode_payload`], [`InboundSink::deliver`]) does the rest.

use std::collections::BTreeMap;
use std::sync::Arc;

use ::zenoh::Session;
use ::zenoh::bytes::Encoding as ZEncoding;
use tracing::debug;

use super::super::fleet;
use super::super::limits;
use super::super::transport::{
    Inbound, InboundSink, Origin, Rejection, ShellCounters, decode_payload,
};
use super::ZenohError;
use crate::io::key::{Leaf, MachineKey};
use crate::io::payload::{Encoding, MAX_ID_BYTES};
use crate::monitor::RejectReason;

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
fn to_inbound(key: MachineKey<'_>, s: &::zenoh::sample::Sample, max: usize) -> Option<Inbound> {
    let long = |seg: &str| seg.len() > MAX_ID_BYTES;
    let m = key.machine;
    if let Some((kind, id)) = key.leaf.as_input() {
        if long(m) || long(id) {
            return Some(Inbound::Rejected(Rejection {
                stamp_ns: None,
                machine: None,
                probe: None,
                reason: RejectReason::BadId,
                detail: format!(
                    "the key {} names an id of more than {MAX_ID_BYTES} bytes",
                    limits::clip(s.key_expr().as_str(), 80)
                ),
            }));
        }
        let bytes = s.payload().to_bytes();
        return Some(match wire_encoding(s.encoding(), &bytes) {
            Ok(enc) => decode_payload(kind, enc, Origin::Key { machine: m, id }, &bytes, max),
            Err(detail) => Inbound::Rejected(Rejection {
                stamp_ns: None,
                machine: Some(m.to_string()),
                probe: Some(id.to_string()),
                reason: RejectReason::UnsupportedEncoding,
                detail,
            }),
        });
    }
    if key.leaf != Leaf::Ack || long(m) || s.payload().len() > limits::MAX_ACK_BYTES {
        return None;
    }
    let bytes = s.payload().to_bytes();
    // Optional JSON body {"stamp_ns": N, "operator": "name", "comment": "text"} (the
    // older {"by": "name"} too); an empty body is fine.
    let v: serde_json::Value = if bytes.is_empty() {
        serde_json::Value::Null
    } else {
        serde_json::from_slice(&bytes).unwrap_or(serde_json::Value::Null)
    };
    let text = |k: &str, max: usize| {
        v.get(k)
            .and_then(|x| x.as_str())
            .map(|b| limits::clip(b, max))
    };
    Some(Inbound::Ack {
        machine: m.to_string(),
        stamp_ns: v.get("stamp_ns").and_then(|x| x.as_i64()),
        by: text("operator", limits::MAX_BY_CHARS).or_else(|| text("by", limits::MAX_BY_CHARS)),
        comment: text("comment", limits::MAX_COMMENT_CHARS),
    })
}

/// The input subscriptions of the daemon, one set per pattern of its scope, re-declared
/// when the scope changes (only what changed: the others keep delivering).
pub(super) struct Inputs {
    pub(super) session: Session,
    pub(super) prefix: String,
    pub(super) inbound: InboundSink,
    pub(super) counters: Arc<ShellCounters>,
    pub(super) max: usize,
    pub(super) subs: BTreeMap<String, ::zenoh::pubsub::Subscriber<()>>,
}

impl Inputs {
    /// Declares the subscriptions of `scope`, undeclaring those it no longer has.
    /// Err: a key that could not be subscribed (the others are in place).
    pub(super) async fn apply(&mut self, scope: &[String]) -> Result<(), ZenohError> {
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
                    // Only our input keys: the subscriptions are on them.
                    let Some(key) = MachineKey::parse(&prefix, zs.key_expr().as_str()) else {
                        ShellCounters::add(&counters.payloads_in, 1);
                        return;
                    };
                    match to_inbound(key, &zs, max) {
                        // Err only once the shell has stopped reading: nothing to do.
                        Some(item) => {
                            let _ = inbound.deliver(&counters, item);
                        }
                        None => {
                            ShellCounters::add(&counters.payloads_in, 1);
                            if key.leaf == Leaf::Ack {
                                ShellCounters::add(&counters.acks_refused, 1);
                            }
                        }
                    }
                })
                .await;
            match r {
                Ok(sub) => {
                    debug!("subscribed to {ke}");
                    self.subs.insert(ke, sub);
                }
                Err(e) => {
                    failed.get_or_insert(ZenohError::declare("subscribe to", &ke, e));
                }
            }
        }
        failed.map_or(Ok(()), Err)
    }

    /// Undeclares every subscription and lets go of the shell's input.
    pub(super) async fn close(self) {
        for (_, s) in self.subs {
            let _ = s.undeclare().await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
