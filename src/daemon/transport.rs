//! The transport abstraction: what a source/sink of the daemon (Zenoh now, ROS 2 next)
//! gets from the shell and gives back. A transport never sees the Monitor: it hands
//! decoded [`Inbound`] items to an [`InboundSink`], asks the shell for status through
//! [`Control`], and consumes [`Outbound`] items from a broadcast ring.
//!
//! Backpressure: [`InboundSink::send`] runs the item through the Monitor on the
//! source's own thread and returns when it is done, so a source can never deliver
//! faster than the Monitor takes samples (Zenoh then pushes back on the publisher) and
//! accepted input is never dropped; there is no queue to overflow and no thread to wake
//! per sample. Outputs go through a broadcast ring per sink: a slow sink loses the
//! oldest items, which it counts in [`ShellCounters::outputs_dropped`], and the Monitor
//! never waits for it.
//!
//! Every transport decodes with [`decode_payload`] and hands each payload over with
//! [`InboundSink::deliver`], which counts it: one decode-and-count path.

use std::future::Future;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use serde::Serialize;
use tokio::sync::{broadcast, mpsc, oneshot};

use crate::io::payload::{self, Encoding, MessageKind};
use crate::monitor::RejectReason;
use crate::monitor::event::Event;
use crate::sample::{Sample, StampNs};

/// One item from a source to the shell.
#[derive(Debug)]
pub enum Inbound {
    /// Decoded, validated samples (one payload may carry a batch).
    Samples(Vec<Sample>),
    /// A payload that could not be used; the shell hands it to `Monitor::reject`.
    Rejected(Rejection),
    /// An operator acknowledged a machine's alarm.
    Ack {
        /// Machine id.
        machine: String,
        /// Stamp of the acknowledgement, ns; None: the machine's latest sample time.
        stamp_ns: Option<StampNs>,
        /// Who acknowledged (free text from the payload: `operator`, or the older
        /// `by`), for the log and the alarm journal.
        by: Option<String>,
        /// The operator's comment (free text from the payload), for the journal.
        comment: Option<String>,
    },
}

/// A rejected input: what the key said and why it was refused.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejection {
    /// Stamp, if one could be read, ns.
    pub stamp_ns: Option<StampNs>,
    /// Machine from the key, if any.
    pub machine: Option<String>,
    /// Probe or bearing from the key, if any.
    pub probe: Option<String>,
    /// Why it was refused (the Monitor's counter key).
    pub reason: RejectReason,
    /// What is wrong, completing "reason: ..." (one clause, no final period needed).
    pub detail: String,
}

/// Sends the shell a request and waits for its answer; None once the shell is gone.
pub(crate) async fn ask<T>(
    control: &mpsc::Sender<Control>,
    make: impl FnOnce(oneshot::Sender<T>) -> Control,
) -> Option<T> {
    let (tx, rx) = oneshot::channel();
    control.send(make(tx)).await.ok()?;
    rx.await.ok()
}

/// Requests from a transport that need an answer from the shell.
#[derive(Debug)]
pub enum Control {
    /// Current status of every watched machine (the transport filters by key).
    Status {
        /// Where the answer goes.
        reply: oneshot::Sender<Vec<StatusReport>>,
    },
    /// The live report of every watched machine: (machine, one HTML page with the
    /// polar and APHT plots of the Monitor's history and fit, the level timeline and
    /// the latest events). The transport filters by key.
    Report {
        /// Where the answer goes.
        reply: oneshot::Sender<Vec<(String, String)>>,
    },
    /// An operator's alarm command for a machine (`crate::alarm::command`'s JSON):
    /// the journal entry it made (JSON), or why it was refused; None: the machine is
    /// not watched here.
    Alarm {
        /// Machine id from the key.
        machine: String,
        /// The command's JSON body.
        body: Vec<u8>,
        /// Where the answer goes.
        reply: oneshot::Sender<Option<Result<String, String>>>,
    },
    /// The alarm journal of the machines matching `machine` (an id or `*`): (machine,
    /// JSON lines).
    Journal {
        /// Machine id or `*`.
        machine: String,
        /// Time and count bounds.
        query: crate::alarm::JournalQuery,
        /// Where the answer goes.
        reply: oneshot::Sender<Vec<(String, String)>>,
    },
}

/// One machine's status as published on `<prefix>/<machine>/status`.
#[derive(Debug, Clone, Serialize)]
pub struct StatusReport {
    /// Machine id.
    pub machine: String,
    /// The JSON object published (Monitor status plus daemon counters).
    pub json: serde_json::Value,
}

/// One item from the shell to every sink.
#[derive(Debug, Clone)]
pub enum Outbound {
    /// An event from the Monitor.
    Event(Arc<Event>),
    /// Periodic status of all machines.
    Status(Arc<Vec<StatusReport>>),
    /// The set of watched machines (liveliness tokens follow it).
    Watching(Arc<Vec<String>>),
    /// Every input the Monitor takes now (kind, machine, probe or bearing id), sent
    /// when it learnt new ones from the data; transports may prepare for them as for
    /// [`TransportCtx::expected_inputs`].
    Inputs(Arc<Vec<(MessageKind, String, String)>>),
    /// The machine-id patterns the daemon takes input for changed (a reload): sources
    /// re-declare their subscriptions ([`super::fleet::input_scope`]).
    Scope(Arc<Vec<String>>),
}

/// Counters of the shell itself (the Monitor counts what it accepts and rejects).
#[derive(Debug, Default)]
pub struct ShellCounters {
    /// Payloads received from all sources.
    pub payloads_in: AtomicU64,
    /// Payloads rejected before the Monitor (decode, size, key mismatch).
    pub payloads_rejected: AtomicU64,
    /// Samples handed to the Monitor.
    pub samples_in: AtomicU64,
    /// Inputs a source knows were lost before the daemon could take them (ROS 2 DDS:
    /// gaps in a writer's sequence numbers, i.e. the reader's history was overrun
    /// while the daemon fell behind; raise `[ros2] input_history_depth`).
    pub inputs_lost: AtomicU64,
    /// UDP datagrams the kernel dropped on the ROS 2 DDS participant's sockets: the
    /// fragments of samples over the size limit, refused by the socket filter before
    /// reassembly (`daemon::ros2::dds_limits`), and datagrams a full receive buffer
    /// lost.
    pub datagrams_dropped: AtomicU64,
    /// Outputs a slow sink lost (broadcast ring overrun).
    pub outputs_dropped: AtomicU64,
    /// Outputs a sink failed to publish (transport error).
    pub outputs_failed: AtomicU64,
    /// Items the recorder dropped (queue full or write error).
    pub recorder_dropped: AtomicU64,
    /// State snapshots written.
    pub snapshots_written: AtomicU64,
    /// State snapshots that failed to write.
    pub snapshot_errors: AtomicU64,
    /// Items whose processing hit an internal error (a panic, i.e. a bug): the item
    /// is lost, the daemon and its sources keep running.
    pub internal_errors: AtomicU64,
    /// Acknowledgements refused: body over [`super::limits::MAX_ACK_BYTES`], a key
    /// segment over the id limit, or a machine the daemon does not watch.
    pub acks_refused: AtomicU64,
    /// Acknowledgements dropped by the per-machine rate limit
    /// ([`super::limits::ACK_BURST`], then one per [`super::limits::ACK_REFILL`]).
    pub acks_rate_limited: AtomicU64,
    /// Log lines not written because their machine exceeded
    /// [`super::limits::LOG_LINES_PER_WINDOW`] (level changes are always logged).
    pub log_lines_suppressed: AtomicU64,
    /// Samples written and fsynced into the write-ahead journal (super::journal).
    pub journal_written: AtomicU64,
    /// Samples not journalled (bound reached or write error): the Monitor took them,
    /// but a crash before the next snapshot would lose them.
    pub journal_dropped: AtomicU64,
}

impl ShellCounters {
    /// Adds `n` to a counter, saturating at `u64::MAX` (a hostile peer's sequence jump
    /// of ~9.2e18 into `inputs_lost` must not wrap it back to a small number).
    pub fn add(c: &AtomicU64, n: u64) {
        let _ = c.fetch_update(Ordering::Relaxed, Ordering::Relaxed, |v| {
            Some(v.saturating_add(n))
        });
    }
    /// JSON view for the status reports.
    pub fn to_json(&self) -> serde_json::Value {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        serde_json::json!({
            "payloads_in": g(&self.payloads_in),
            "payloads_rejected": g(&self.payloads_rejected),
            "samples_in": g(&self.samples_in),
            "inputs_lost": g(&self.inputs_lost),
            "datagrams_dropped": g(&self.datagrams_dropped),
            "outputs_dropped": g(&self.outputs_dropped),
            "outputs_failed": g(&self.outputs_failed),
            "recorder_dropped": g(&self.recorder_dropped),
            "snapshots_written": g(&self.snapshots_written),
            "snapshot_errors": g(&self.snapshot_errors),
            "internal_errors": g(&self.internal_errors),
            "acks_refused": g(&self.acks_refused),
            "acks_rate_limited": g(&self.acks_rate_limited),
            "log_lines_suppressed": g(&self.log_lines_suppressed),
            "journal_written": g(&self.journal_written),
            "journal_dropped": g(&self.journal_dropped),
        })
    }
}

pub use super::shutdown::Shutdown;

/// Where a source delivers its items (cloned into every callback or task of a
/// transport). The shell knows its sources have all stopped when the last clone is
/// dropped.
#[derive(Clone)]
pub struct InboundSink {
    deliver: Arc<dyn Fn(Inbound) -> bool + Send + Sync>,
    _alive: flume::Sender<()>,
}

/// The shell no longer takes input (it is shutting down).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Closed;

impl InboundSink {
    /// A sink that hands every item to `deliver` (false: closed), and the receiver
    /// whose `recv` fails once every clone of the sink is gone.
    pub fn new(
        deliver: impl Fn(Inbound) -> bool + Send + Sync + 'static,
    ) -> (Self, flume::Receiver<()>) {
        let (tx, rx) = flume::bounded(1);
        (
            InboundSink {
                deliver: Arc::new(deliver),
                _alive: tx,
            },
            rx,
        )
    }

    /// Runs the item through the shell (the Monitor, then the sinks' rings) and returns
    /// when it has been taken: the caller's thread does the work, which is the
    /// backpressure. Err once the shell has stopped taking input.
    pub fn send(&self, item: Inbound) -> Result<(), Closed> {
        if (self.deliver)(item) {
            Ok(())
        } else {
            Err(Closed)
        }
    }

    /// [`send`](Self::send) for one received payload, counted the same way whichever
    /// transport it came by: `payloads_in`, and `payloads_rejected` when it was refused.
    pub fn deliver(&self, counters: &ShellCounters, item: Inbound) -> Result<(), Closed> {
        ShellCounters::add(&counters.payloads_in, 1);
        if let Inbound::Rejected(_) = item {
            ShellCounters::add(&counters.payloads_rejected, 1);
        }
        self.send(item)
    }
}

/// Everything a transport gets from the shell.
pub struct TransportCtx {
    /// Decoded input goes here; `send` returns once the Monitor has taken it.
    pub inbound: InboundSink,
    /// Status requests.
    pub control: mpsc::Sender<Control>,
    /// Outputs (events, status, watched machines).
    pub outbound: broadcast::Receiver<Outbound>,
    /// Shell counters, shared.
    pub counters: Arc<ShellCounters>,
    /// Stop signal.
    pub shutdown: Shutdown,
    /// The daemon's clock (leadership claims are stamped with it).
    pub clock: Arc<dyn super::clock::Clock>,
    /// Payload size limit, bytes.
    pub max_payload_bytes: usize,
    /// Machines the daemon watches at start.
    pub watching: Vec<String>,
    /// Inputs the configured machines are expected to send (kind, machine, probe or
    /// bearing id).
    pub expected_inputs: Vec<(MessageKind, String, String)>,
    /// The daemon's place in the fleet: its input scope (partition), id, role and
    /// leadership; a standby transport publishes nothing while it is not leading.
    pub fleet: Arc<super::fleet::FleetView>,
}

/// A running transport: resolves when its sources have stopped and its sinks have
/// drained the output ring.
pub type TransportTask = Pin<Box<dyn Future<Output = ()> + Send>>;

/// Why a transport could not start: its own error type (e.g.
/// [`super::zenoh::ZenohError`]), one sentence; the shell prefixes the transport's name.
pub type StartError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Future returned by [`Transport::start`].
pub type StartFuture = Pin<Box<dyn Future<Output = Result<TransportTask, StartError>> + Send>>;

/// A source and sink of samples and events. Zenoh implements it; a ROS 2 transport
/// plugs in the same way, without touching the Monitor.
pub trait Transport: Send {
    /// Short name for logs (`zenoh`, `ros2`).
    fn name(&self) -> &'static str;
    /// Connects, declares inputs and outputs, and returns the running task once the
    /// transport is ready to receive (so READY=1 means really ready). Err: one sentence.
    fn start(self: Box<Self>, ctx: TransportCtx) -> StartFuture;
}

/// Where a payload came from, which says where its ids are and how a rejection names
/// it.
#[derive(Debug, Clone, Copy)]
pub enum Origin<'a> {
    /// A Zenoh key naming the machine and the probe or bearing: the payload must agree.
    Key {
        /// Machine id from the key.
        machine: &'a str,
        /// Probe or bearing id from the key.
        id: &'a str,
    },
    /// A ROS 2 topic, which carries every machine: the ids come from the message.
    Topic {
        /// The ROS 2 type name (`spiral_msgs/msg/Vector1X`).
        type_name: &'a str,
        /// The topic name relative to the namespace (`spiral/vector1x`).
        name: &'a str,
    },
}

/// Decodes one payload, checking its size and, for a key, that the key and the payload
/// agree. The one place every transport turns bytes into [`Inbound`] (decoding itself
/// is `io::payload::decode`, shared with traces).
pub fn decode_payload(
    kind: MessageKind,
    encoding: Encoding,
    origin: Origin<'_>,
    bytes: &[u8],
    max_payload_bytes: usize,
) -> Inbound {
    let (key_machine, key_id) = match origin {
        Origin::Key { machine, id } => (Some(machine), Some(id)),
        Origin::Topic { .. } => (None, None),
    };
    let reject = |stamp_ns: Option<StampNs>,
                  ids: (Option<String>, Option<String>),
                  reason: RejectReason,
                  detail: String| {
        Inbound::Rejected(Rejection {
            stamp_ns,
            machine: ids.0,
            probe: ids.1,
            reason,
            detail,
        })
    };
    let key_ids = || (key_machine.map(str::to_string), key_id.map(str::to_string));
    if bytes.len() > max_payload_bytes {
        let what = match origin {
            Origin::Key { .. } => "payload".to_string(),
            Origin::Topic { type_name, .. } => format!("a {type_name} message"),
        };
        return reject(
            None,
            key_ids(),
            RejectReason::TooLarge,
            format!(
                "{what} of {} bytes exceeds the limit of {max_payload_bytes} bytes",
                bytes.len()
            ),
        );
    }
    let samples = match payload::decode(kind, encoding, bytes) {
        Ok(s) => s,
        Err(e) => {
            return match origin {
                Origin::Key { .. } => {
                    reject(e.stamp_ns, key_ids(), e.kind.reject_reason(), e.to_string())
                }
                // What could be read of the message names the machine, if anything.
                Origin::Topic { type_name, name } => reject(
                    e.stamp_ns,
                    peek_ids(bytes),
                    e.kind.reject_reason(),
                    format!("{type_name} on ROS 2 topic /{name}: {e}"),
                ),
            };
        }
    };
    let (Some(key_machine), Some(key_id)) = (key_machine, key_id) else {
        return Inbound::Samples(samples);
    };
    for s in &samples {
        let (m, id, what) = match s {
            Sample::Vector(v) => (&v.machine, &v.probe, "probe"),
            Sample::Oil(o) => (&o.machine, &o.bearing, "bearing"),
        };
        if m != key_machine || id != key_id {
            return reject(
                Some(s.stamp_ns()),
                key_ids(),
                RejectReason::KeyMismatch,
                format!(
                    "the key names machine {key_machine:?} {what} {key_id:?} but the payload says machine {m:?} {what} {id:?}"
                ),
            );
        }
    }
    Inbound::Samples(samples)
}

/// Machine and probe ids of a CDR message that did not decode, when its first strings
/// can be read and are plausible ids (bounded, printable).
fn peek_ids(bytes: &[u8]) -> (Option<String>, Option<String>) {
    let Ok(mut r) = crate::io::cdr::CdrReader::new(bytes) else {
        return (None, None);
    };
    let ok = |s: &str| {
        !s.is_empty() && s.len() <= payload::MAX_ID_BYTES && s.chars().all(|c| c.is_ascii_graphic())
    };
    if r.i32("stamp.sec").is_err() || r.u32("stamp.nanosec").is_err() {
        return (None, None);
    }
    let m = r
        .string("machine")
        .ok()
        .filter(|s| ok(s))
        .map(str::to_string);
    let p = r.string("probe").ok().filter(|s| ok(s)).map(str::to_string);
    (m, p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_counters_saturate_instead_of_wrapping() {
        let c = ShellCounters::default();
        ShellCounters::add(&c.inputs_lost, 3);
        // A hostile rmw_zenoh peer's sequence jump, three times: stays at the top.
        for _ in 0..3 {
            ShellCounters::add(&c.inputs_lost, 9_200_000_000_000_000_000);
        }
        assert_eq!(c.inputs_lost.load(Ordering::Relaxed), u64::MAX);
        ShellCounters::add(&c.inputs_lost, 1);
        assert_eq!(c.inputs_lost.load(Ordering::Relaxed), u64::MAX);
        ShellCounters::add(&c.samples_in, 2);
        ShellCounters::add(&c.samples_in, 5);
        assert_eq!(c.samples_in.load(Ordering::Relaxed), 7);
    }
}
