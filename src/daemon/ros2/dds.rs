//! The DDS backend: a ros2-client node `spiralwatch` (name and namespace configurable)
//! on its own RustDDS participant, with DDS readers and writers that carry the
//! messages' CDR as bytes.
//!
//! Readers and writers are RustDDS entities on the node's participant with byte
//! adapters ([`RawCdr`]) rather than ros2-client's typed ones, so a Vector1X that comes
//! over DDS is decoded, validated and rejected (with the same sentence) by the same
//! decoder as one from Zenoh or a trace, and a SpiralWarning is written by the same
//! encoder. The node itself is ros2-client's, so `ros2 node list` shows it; its
//! endpoints are plain DDS endpoints (ROS 2 tools see them by topic: `ros2 topic
//! list`, `ros2 topic info -v`, `ros2 topic echo` work; `ros2 node info` lists none).
//!
//! QoS (ROS2.md): inputs reliable, volatile, keep last `input_history_depth` (10000 by
//! default: a burst of 1000 samples loses none); outputs reliable, volatile, keep last
//! 100. The domain comes from the config or `ROS_DOMAIN_ID` (ros2-client's default
//! context would ignore it). `[ros2] interfaces` restricts discovery and data to the
//! given interfaces (RustDDS `with_only_networks`).

use std::sync::Arc;
use std::time::{Duration, Instant};

use futures::StreamExt;
use ros2_client::dds::rustdds::{
    self, DomainParticipant, DomainParticipantBuilder, QosPolicies, QosPolicyBuilder,
    RepresentationIdentifier, TopicKind, no_key, policy,
};
use ros2_client::{Context, Node, NodeName, NodeOptions};
use tracing::{debug, info, warn};

use super::dds_limits::SocketDrops;
use super::gaps::{Gaps, LossNote};
use super::msgs::{self, Topic};
use super::reorder::Reorder;
use super::{OutTopic, Publish, PublishFuture, Ros2Settings, decode_message};
use crate::daemon::transport::{
    Inbound, InboundSink, ShellCounters, Shutdown, StartFuture, Transport, TransportCtx,
};
use crate::io::payload::MessageKind;

/// One message as CDR with its 4-byte encapsulation header (what `io::payload` reads
/// and `io::warning` writes).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

/// RustDDS adapter that passes the CDR through as bytes, both ways.
pub struct RawAdapter;

/// The decoder of [`RawAdapter`]: puts the encapsulation header back in front. A
/// sample over `max` bytes (header included) is not copied: the decoder gives an empty
/// [`RawCdr`] (never a message: one has at least its 4-byte header) and records the
/// sample's size in `oversized`, so the reader task refuses it without holding a
/// second copy of it.
#[derive(Debug, Clone)]
pub struct RawDecoder {
    /// Largest sample copied, bytes.
    pub max: usize,
    /// Where the size of the last sample over `max` is put.
    pub oversized: Option<Arc<std::sync::atomic::AtomicUsize>>,
}

/// Encodings a reader accepts: plain CDR (XCDR1) and plain CDR2, either byte order.
pub const ACCEPTED: [RepresentationIdentifier; 4] = [
    RepresentationIdentifier::CDR_LE,
    RepresentationIdentifier::CDR_BE,
    RepresentationIdentifier::XCDR2_LE,
    RepresentationIdentifier::XCDR2_BE,
];

impl<'de> no_key::Decode<'de, RawCdr> for RawDecoder {
    type Error = std::convert::Infallible;

    fn decode_bytes(
        self,
        input_bytes: &'de [u8],
        encoding: RepresentationIdentifier,
    ) -> Result<RawCdr, std::convert::Infallible> {
        let len = input_bytes.len() + 4;
        if len > self.max {
            if let Some(o) = &self.oversized {
                o.store(len, std::sync::atomic::Ordering::Relaxed);
            }
            return Ok(RawCdr(Vec::new()));
        }
        let mut v = Vec::with_capacity(input_bytes.len() + 4);
        v.extend_from_slice(&encoding.to_bytes());
        v.extend_from_slice(&[0, 0]);
        v.extend_from_slice(input_bytes);
        Ok(RawCdr(v))
    }
}

impl no_key::DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = std::convert::Infallible;
    type Decoded = RawCdr;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &ACCEPTED
    }

    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl no_key::DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder {
        max: usize::MAX,
        oversized: None,
    };
}

/// Why a message could not be written as it is: not CDR little endian with a header.
#[derive(Debug)]
pub struct NotCdrLe;

impl std::fmt::Display for NotCdrLe {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("the message is not CDR little endian with its encapsulation header")
    }
}

impl std::error::Error for NotCdrLe {}

impl no_key::SerializerAdapter<RawCdr> for RawAdapter {
    type Error = NotCdrLe;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &RawCdr) -> Result<rustdds::bytes::Bytes, NotCdrLe> {
        match value.0.get(..2) {
            Some([0, 1]) => Ok(rustdds::bytes::Bytes::copy_from_slice(&value.0[4..])),
            _ => Err(NotCdrLe),
        }
    }
}

/// A reader of one topic.
pub type RawReader = no_key::SimpleDataReader<RawCdr, RawAdapter>;
/// A writer of one topic.
pub type RawWriter = no_key::DataWriter<RawCdr, RawAdapter>;

/// A DDS sample of `kind` as [`RawDecoder`] handed it over, as an inbound item: an
/// empty [`RawCdr`] is a sample the decoder refused to copy, of `oversized_bytes`
/// (counted as `too_large`); anything else goes through the one decoder
/// ([`decode_message`]).
pub fn decode_sample(
    kind: MessageKind,
    raw: RawCdr,
    oversized_bytes: usize,
    max_payload_bytes: usize,
) -> Inbound {
    if raw.0.is_empty() {
        let topic = msgs::input_topic(kind);
        return Inbound::Rejected(crate::daemon::transport::Rejection {
            stamp_ns: None,
            machine: None,
            probe: None,
            reason: crate::monitor::RejectReason::TooLarge,
            detail: format!(
                "a {} message of {oversized_bytes} bytes exceeds the limit of {max_payload_bytes} bytes",
                topic.type_name
            ),
        });
    }
    decode_message(kind, &raw.0, max_payload_bytes)
}

/// Reliable, volatile, keep last `depth` (None: keep all); writers block up to
/// `max_blocking` when the history is full of unacknowledged samples.
pub fn qos(depth: Option<usize>, max_blocking: Duration) -> QosPolicies {
    let history = match depth {
        Some(d) => policy::History::KeepLast {
            depth: d.min(i32::MAX as usize) as i32,
        },
        None => policy::History::KeepAll,
    };
    QosPolicyBuilder::new()
        .reliability(policy::Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_std(max_blocking),
        })
        .durability(policy::Durability::Volatile)
        .history(history)
        .build()
}

pub use super::interfaces::{InterfaceError, interface_addresses};

/// A ROS 2 node on its own DDS participant, with raw readers and writers.
pub struct DdsNode {
    // Field order is drop order: endpoints' participant after the node and context.
    node: Node,
    context: Context,
    participant: DomainParticipant,
    subscriber: rustdds::Subscriber,
    publisher: rustdds::Publisher,
    namespace: String,
}

/// Why a DDS entity (participant, context, node, topic, reader, writer) could not be
/// created: names the entity; the DDS library's own message follows (its error types do
/// not all implement `Error`, so it is kept as text).
#[derive(Debug, thiserror::Error)]
pub enum DdsError {
    /// `[ros2] interfaces` names no usable interface.
    #[error(transparent)]
    Interfaces(#[from] InterfaceError),
    /// The node name is not a valid ROS 2 name.
    #[error("ROS 2 node name {name}: {detail}.")]
    NodeName {
        /// `namespace/name` as configured.
        name: String,
        /// Why ros2-client refused it.
        detail: String,
    },
    /// An entity could not be created.
    #[error("cannot {what}: {detail}.")]
    Create {
        /// What was being created, e.g. `join DDS domain 0`, `create a DDS reader of
        /// /spiral/vector1x`.
        what: String,
        /// RustDDS's or ros2-client's message.
        detail: String,
    },
}

fn create(what: impl Into<String>) -> impl FnOnce(String) -> DdsError {
    let what = what.into();
    move |detail| DdsError::Create { what, detail }
}

impl DdsNode {
    /// Joins `domain` as node `name` in `namespace`, discovery and data only on
    /// `interfaces` (names or addresses; empty: all).
    pub fn new(
        domain: u16,
        namespace: &str,
        name: &str,
        interfaces: &[String],
    ) -> Result<DdsNode, DdsError> {
        let mut b = DomainParticipantBuilder::new(domain);
        if !interfaces.is_empty() {
            b = b.with_only_networks(interface_addresses(interfaces)?);
        }
        let participant = b
            .build()
            .map_err(|e| create(format!("join DDS domain {domain}"))(e.to_string()))?;
        let context = Context::from_domain_participant(participant.clone())
            .map_err(|e| create("start the ROS 2 context")(e.to_string()))?;
        let node_name = NodeName::new(namespace, name).map_err(|e| DdsError::NodeName {
            name: format!("{namespace}/{name}"),
            detail: format!("{e:?}"),
        })?;
        let node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| create(format!("create the ROS 2 node {name}"))(format!("{e:?}")))?;
        let dq = QosPolicyBuilder::new().build();
        let subscriber = participant
            .create_subscriber(&dq)
            .map_err(|e| create("create a DDS subscriber")(e.to_string()))?;
        let publisher = participant
            .create_publisher(&dq)
            .map_err(|e| create("create a DDS publisher")(e.to_string()))?;
        Ok(DdsNode {
            node,
            context,
            participant,
            subscriber,
            publisher,
            namespace: namespace.to_string(),
        })
    }

    /// The DDS topic of `t` (`rt/<fully qualified name>`).
    fn topic(&self, t: &Topic, q: &QosPolicies) -> Result<rustdds::Topic, DdsError> {
        let fq = t.qualified(&self.namespace);
        self.participant
            .create_topic(format!("rt{fq}"), t.dds_type(), q, TopicKind::NoKey)
            .map_err(|e| create(format!("create the DDS topic rt{fq}"))(e.to_string()))
    }

    /// A reader of `t` keeping up to `depth` samples.
    pub fn reader(&self, t: &Topic, depth: usize) -> Result<RawReader, DdsError> {
        let q = qos(Some(depth), Duration::from_millis(100));
        let topic = self.topic(t, &q)?;
        self.subscriber
            .create_simple_datareader_no_key::<RawCdr, RawAdapter>(&topic, Some(q))
            .map_err(|e| create(format!("create a DDS reader of {}", t.name))(e.to_string()))
    }

    /// A writer of `t`: keep last `depth` (None: keep all, `write` blocks while the
    /// history is full of unacknowledged samples, up to `max_blocking`).
    pub fn writer(
        &self,
        t: &Topic,
        depth: Option<usize>,
        max_blocking: Duration,
    ) -> Result<RawWriter, DdsError> {
        let q = qos(depth, max_blocking);
        let topic = self.topic(t, &q)?;
        self.publisher
            .create_datawriter_no_key::<RawCdr, RawAdapter>(&topic, Some(q))
            .map_err(|e| create(format!("create a DDS writer of {}", t.name))(e.to_string()))
    }

    /// Refuses, in the kernel, every datagram of a sample over `max_payload_bytes`
    /// (at least [`FRAGMENT_FLOOR_BYTES`]) on this participant's UDP sockets, before
    /// RustDDS reassembles it (`dds_limits`); None (logged) where no filter can be
    /// attached: the decoder still refuses such samples, after reassembly.
    pub fn refuse_oversized_fragments(&self, max_payload_bytes: usize) -> Option<SocketDrops> {
        let limit = max_payload_bytes.max(FRAGMENT_FLOOR_BYTES);
        let ports = super::dds_limits::participant_ports(
            self.context.domain_id(),
            self.participant.participant_id(),
        );
        match SocketDrops::attach(&ports, u32::try_from(limit).unwrap_or(u32::MAX)) {
            Ok(d) => {
                info!(
                    sockets = d.sockets(),
                    limit_bytes = limit,
                    "DDS samples over the limit are refused before reassembly (socket filter)"
                );
                Some(d)
            }
            Err(e) => {
                warn!(
                    "DDS samples over the limit cannot be refused before reassembly here ({e}); they are refused after it"
                );
                None
            }
        }
    }

    /// The node's fully qualified name.
    pub fn name(&self) -> String {
        self.node.fully_qualified_name()
    }

    /// The DDS domain.
    pub fn domain(&self) -> u16 {
        self.context.domain_id()
    }
}

/// Waits up to `limit` for `w` to match a reader (its publication-matched status);
/// false when none came.
pub async fn wait_for_reader(w: &RawWriter, limit: Duration) -> bool {
    use rustdds::{DataWriterStatus, StatusEvented};
    let until = tokio::time::Instant::now() + limit;
    loop {
        while let Some(st) = w.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { current, .. } = st
                && current.count() > 0
            {
                return true;
            }
        }
        if tokio::time::Instant::now() >= until {
            return false;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// The DDS transport of the daemon.
pub struct DdsTransport {
    settings: Ros2Settings,
}

impl DdsTransport {
    /// A transport with these settings (not started).
    pub fn new(settings: Ros2Settings) -> Self {
        DdsTransport { settings }
    }
}

/// History depth of the output writers, samples.
const OUTPUT_DEPTH: usize = 100;

/// The writers of the output topics.
struct Writers {
    warnings: RawWriter,
    diagnostics: RawWriter,
}

impl Publish for Writers {
    fn publish(&mut self, topic: OutTopic, cdr: Vec<u8>) -> PublishFuture<'_> {
        let w = match topic {
            OutTopic::Warnings => &self.warnings,
            OutTopic::Diagnostics => &self.diagnostics,
        };
        Box::pin(async move {
            w.async_write(RawCdr(cdr), None)
                .await
                .map_err(|e| super::PublishError {
                    operation: "DDS write".into(),
                    detail: e.to_string(),
                })
        })
    }
}

/// Most items taken from one reader in one pass (the other reader's turn comes after).
const PASS_MAX: usize = 4096;

/// The input topics in [`Reorder`]'s numbering.
const INPUT_KINDS: [MessageKind; 2] = [MessageKind::Vector1X, MessageKind::OilState];

/// What the reader task keeps between samples: the limits, the gaps per writer, the
/// decoder that refuses oversized samples without copying them, the kernel's drop
/// counts of the participant's sockets.
struct Intake {
    max_payload_bytes: usize,
    /// Sequence numbers per writer (RTPS numbers each writer's samples from 1).
    gaps: Gaps<rustdds::GUID>,
    /// The capped log line about `inputs_lost`.
    lost_note: LossNote,
    counters: Arc<ShellCounters>,
    decoder: RawDecoder,
    oversized: Arc<std::sync::atomic::AtomicUsize>,
    drops: Option<SocketDrops>,
    /// Dropped datagrams not yet said in the log, and when it was last said.
    unsaid: u64,
    said_at: Option<Instant>,
    /// A large sample was refused since the heap was last trimmed.
    trim: bool,
}

impl Intake {
    fn new(
        max_payload_bytes: usize,
        counters: Arc<ShellCounters>,
        drops: Option<SocketDrops>,
    ) -> Self {
        let oversized = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        Intake {
            max_payload_bytes,
            gaps: Gaps::default(),
            lost_note: LossNote::default(),
            counters,
            decoder: RawDecoder {
                max: max_payload_bytes,
                oversized: Some(oversized.clone()),
            },
            oversized,
            drops,
            unsaid: 0,
            said_at: None,
            trim: false,
        }
    }

    /// One taken DDS sample (or a read error) as a merge item: its stamp, source
    /// timestamp and the decoded inbound item; counts the samples lost before it.
    fn taken(
        &mut self,
        i: usize,
        r: rustdds::dds::ReadResult<rustdds::no_key::DeserializedCacheChange<RawCdr>>,
    ) -> (Option<i64>, Option<u64>, Inbound) {
        let kind = INPUT_KINDS[i];
        let topic = msgs::input_topic(kind);
        match r {
            Ok(dcc) => {
                let lost = self
                    .gaps
                    .lost_before(dcc.writer_guid, i64::from(dcc.sequence_number));
                ShellCounters::add(&self.counters.inputs_lost, lost);
                if let Some(lost) = self.lost_note.add(lost, Instant::now()) {
                    warn!(
                        lost,
                        topic = topic.name,
                        "DDS samples lost before the daemon took them (the reader's history was overrun, or the writer gave up samples that never arrived whole: see datagrams_dropped; raise [ros2] input_history_depth for the first)"
                    );
                }
                let src = dcc.write_options.source_timestamp().map(|t| t.to_ticks());
                let raw = dcc.into_value();
                // The decoder refused to copy it (RawDecoder): over the limit.
                self.trim |= raw.0.is_empty();
                let oversized = self.oversized.load(std::sync::atomic::Ordering::Relaxed);
                let item = decode_sample(kind, raw, oversized, self.max_payload_bytes);
                let stamp = match &item {
                    Inbound::Samples(v) => v.first().map(|s| s.stamp_ns()),
                    Inbound::Rejected(r) => r.stamp_ns,
                    Inbound::Ack { .. } => None,
                };
                (stamp, src, item)
            }
            Err(e) => {
                // A sample RustDDS could not hand over (not CDR, ...): counted as a
                // rejected payload, the reader goes on.
                debug!("DDS read on {}: {e}", topic.name);
                let item = super::wrong_type(
                    &topic.qualified("/"),
                    &format!("a sample that cannot be read ({e})"),
                    topic.type_name,
                );
                (None, None, item)
            }
        }
    }

    /// Counts the datagrams the kernel dropped on the participant's sockets since the
    /// last call, and gives the heap back after a large sample was refused.
    fn housekeeping(&mut self) {
        if let Some(d) = self.drops.as_mut() {
            let n = d.take_new();
            ShellCounters::add(&self.counters.datagrams_dropped, n);
            self.unsaid += n;
            // Said at once, then at most once per window (a writer whose refused
            // sample is never acknowledged sends its fragments again and again).
            let due = self
                .said_at
                .is_none_or(|t| t.elapsed() >= crate::daemon::limits::LOG_WINDOW);
            if self.unsaid > 0 && due {
                self.said_at = Some(Instant::now());
                let n = std::mem::take(&mut self.unsaid);
                warn!(
                    dropped = n,
                    "DDS datagrams dropped by the kernel: fragments of samples over the limit of {} bytes (refused unread), or a full socket receive buffer",
                    self.max_payload_bytes.max(FRAGMENT_FLOOR_BYTES)
                );
            }
        }
        if std::mem::take(&mut self.trim) {
            super::dds_limits::trim_heap();
        }
    }
}

/// The smallest sample size the socket filter refuses, bytes: below it (when
/// `max_payload_bytes` is smaller) samples are reassembled and refused by the decoder,
/// so that ROS 2's own larger discovery samples (`ros_discovery_info`) still pass.
pub const FRAGMENT_FLOOR_BYTES: usize = 256 * 1024;

/// How often the kernel's drop counts are read.
const HOUSEKEEPING: Duration = Duration::from_secs(1);

/// The input side: waits for a sample on either topic (or the merge's next deadline),
/// then reads both readers until empty, and hands what the merge releases, in order,
/// to a thread that runs it through the Monitor. At shutdown what is still held is
/// delivered, in order.
///
/// Taking and delivering are apart because RustDDS hides the samples of a writer that
/// has left (its participant closed; `forget_reliable_writer`) from `take`, even those
/// it received and acknowledged: a publisher that writes a burst faster than the
/// Monitor takes it and then exits (`play --rate max`) would lose whatever was still
/// in the reader. So the samples leave the reader as fast as DDS brings them, into the
/// merge and a queue of `queue` items; only when that is full do they wait in the
/// reader (where a daemon further behind than `input_history_depth` loses the oldest,
/// counted in `inputs_lost`).
async fn read_inputs(
    readers: [RawReader; 2],
    mut merge: Reorder<Inbound>,
    inbound: InboundSink,
    mut intake: Intake,
    queue: usize,
    mut shutdown: Shutdown,
    node: Arc<DdsNode>,
) {
    let (tx, rx) = flume::bounded::<Inbound>(queue.max(1));
    let c = intake.counters.clone();
    let deliverer = tokio::task::spawn_blocking(move || {
        for item in rx.iter() {
            if inbound.deliver(&c, item).is_err() {
                break;
            }
        }
    });
    let s0 = readers[0].as_async_stream_with(intake.decoder.clone());
    let s1 = readers[1].as_async_stream_with(intake.decoder.clone());
    futures::pin_mut!(s0, s1);
    let mut open = true;
    let mut tick = tokio::time::interval(HOUSEKEEPING);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    'run: loop {
        let deadline = merge.deadline().map(tokio::time::Instant::from_std);
        let first = tokio::select! {
            _ = shutdown.wait() => break 'run,
            _ = tick.tick() => {
                intake.housekeeping();
                continue 'run;
            }
            n = s0.next() => Some((0, n)),
            n = s1.next() => Some((1, n)),
            _ = tokio::time::sleep_until(deadline.unwrap_or_else(tokio::time::Instant::now)),
                if deadline.is_some() => None,
        };
        if let Some((i, n)) = first {
            let Some(r) = n else { break 'run };
            merge.begin_pass();
            let (stamp, src, item) = intake.taken(i, r);
            merge.push(i, stamp, src, item, Instant::now());
        }
        for (i, reader) in readers.iter().enumerate() {
            reader.drain_read_notifications();
            let pass = merge.begin_pass();
            let now = Instant::now();
            let mut n = 0;
            loop {
                if n == PASS_MAX {
                    break;
                }
                match reader.try_take_one_with(intake.decoder.clone()) {
                    Ok(None) => {
                        merge.read_empty(i, pass);
                        break;
                    }
                    r => {
                        let r = r.map(|o| o.expect("Ok(None) is matched above"));
                        let (stamp, src, item) = intake.taken(i, r);
                        merge.push(i, stamp, src, item, now);
                    }
                }
                n += 1;
            }
        }
        let now = Instant::now();
        while let Some(item) = merge.pop_ready(now) {
            if tx.send_async(item).await.is_err() {
                // The Monitor takes no more input (the shell is stopping).
                open = false;
                break 'run;
            }
        }
    }
    if open {
        for item in merge.drain() {
            if tx.send_async(item).await.is_err() {
                break;
            }
        }
    }
    drop(tx);
    let _ = deliverer.await;
    drop(node);
}

impl Transport for DdsTransport {
    fn name(&self) -> &'static str {
        "ros2 (dds)"
    }

    fn start(self: Box<Self>, ctx: TransportCtx) -> StartFuture {
        Box::pin(async move {
            let s = self.settings;
            let node = DdsNode::new(s.domain_id, &s.namespace, &s.node_name, &s.interfaces)?;
            let node = Arc::new(node);
            // One task reads both input topics and merges them in sample-time order
            // (reorder.rs): DDS orders each topic, not the two together.
            let readers = [
                node.reader(
                    &msgs::input_topic(MessageKind::Vector1X),
                    s.input_history_depth,
                )?,
                node.reader(
                    &msgs::input_topic(MessageKind::OilState),
                    s.input_history_depth,
                )?,
            ];
            let merge = Reorder::new(s.reorder_window, s.input_history_depth);
            let drops = node.refuse_oversized_fragments(ctx.max_payload_bytes);
            let intake = Intake::new(ctx.max_payload_bytes, ctx.counters.clone(), drops);
            let source = tokio::spawn(read_inputs(
                readers,
                merge,
                ctx.inbound.clone(),
                intake,
                s.input_history_depth,
                ctx.shutdown.clone(),
                node.clone(),
            ));
            let writers = Writers {
                warnings: node.writer(
                    &msgs::TOPIC_WARNINGS,
                    Some(OUTPUT_DEPTH),
                    Duration::from_millis(100),
                )?,
                diagnostics: node.writer(
                    &msgs::TOPIC_DIAGNOSTICS,
                    Some(OUTPUT_DEPTH),
                    Duration::from_millis(100),
                )?,
            };
            info!(
                domain = node.domain(),
                node = %node.name(),
                interfaces = ?s.interfaces,
                input_history_depth = s.input_history_depth,
                reorder_window_s = s.reorder_window.as_secs_f64(),
                "ros2 transport ready (dds)"
            );
            let outputs = tokio::spawn(super::run_outputs(
                writers,
                ctx.outbound,
                ctx.control.clone(),
                ctx.counters.clone(),
                ctx.shutdown.clone(),
                ctx.clock.clone(),
            ));
            drop(ctx.inbound);
            let task: crate::daemon::transport::TransportTask = Box::pin(async move {
                let _ = source.await;
                let _ = outputs.await;
                // The participant leaves (and tells its peers) when the last handle goes.
                if Arc::strong_count(&node) > 1 {
                    warn!("the DDS node is still in use at shutdown");
                }
                drop(node);
            });
            Ok(task)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustdds::no_key::{Decode, DefaultDecoder, SerializerAdapter};

    #[test]
    fn raw_adapter_round_trips_the_header() {
        let b = RawAdapter::DECODER
            .decode_bytes(&[1, 2, 3], RepresentationIdentifier::CDR_LE)
            .unwrap();
        assert_eq!(b.0, vec![0, 1, 0, 0, 1, 2, 3]);
        let out = <RawAdapter as SerializerAdapter<RawCdr>>::to_bytes(&b).unwrap();
        assert_eq!(&out[..], &[1, 2, 3]);
        assert!(
            <RawAdapter as SerializerAdapter<RawCdr>>::to_bytes(&RawCdr(vec![0, 0, 0, 0])).is_err()
        );
    }

    #[test]
    fn sequence_number_jumps_are_counted_per_writer() {
        let (a, b) = (
            rustdds::GUID::from_bytes([1; 16]),
            rustdds::GUID::from_bytes([2; 16]),
        );
        let sn = |n: i64| i64::from(rustdds::SequenceNumber::new(n));
        let mut g = Gaps::default();
        assert_eq!(g.lost_before(a, sn(1)), 0);
        assert_eq!(g.lost_before(a, sn(2)), 0);
        assert_eq!(
            g.lost_before(b, sn(40)),
            0,
            "a writer first seen mid-stream"
        );
        assert_eq!(g.lost_before(a, sn(10)), 7, "3..=9 lost");
        assert_eq!(g.lost_before(a, sn(11)), 0);
        assert_eq!(g.lost_before(b, sn(41)), 0);
        assert_eq!(g.lost_before(a, sn(5)), 0, "an old one is not a loss");
        assert_eq!(g.lost_before(a, sn(12)), 0);
    }
}
