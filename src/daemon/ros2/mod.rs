//! The ROS 2 transport (INTERFACES.md "ROS 2"; design notes in ROS2.md): the daemon as
//! a ROS 2 node `spiralwatch` that subscribes to `/spiral/vector1x` (Vector1X) and
//! `/spiral/oil_state` (OilState) and publishes `/spiral/warnings` (SpiralWarning, one
//! per event) and `/diagnostics` (DiagnosticArray, at 1 Hz and at once on every level
//! change), over one of two middlewares:
//!
//! - [`dds`]: DDS/RTPS through ros2-client and RustDDS (the default RMW of most sites);
//! - [`rmw_zenoh`]: the rmw_zenoh wire format (keys with REP 2011 type hashes, the
//!   33-byte attachment, liveliness tokens), written with the zenoh crate directly.
//!
//! Both plug into the shell behind [`Transport`] like the Zenoh transport: decoded
//! samples go into the same [`super::transport::InboundSink`] (so a sample is taken,
//! and counted, once whichever way it came; a copy arriving both ways is the
//! Monitor's `duplicate`), and outputs come from the same broadcast ring. Bad input
//! (a wrong type, NaN, an unknown machine, huge strings) becomes a counted rejection
//! with one sentence, never an error of the transport.

pub mod dds;
pub mod dds_limits;
pub mod diagnostics;
pub mod gaps;
pub mod interfaces;
pub mod msgs;
pub mod reorder;
pub mod rmw_zenoh;
/// The `[ros2]` settings live in the config layer (`crate::config::ros2`).
pub use crate::config::ros2 as settings;
pub mod type_hash;

use std::future::Future;
use std::pin::Pin;
use std::time::Duration;

use tokio::sync::{broadcast, mpsc, oneshot};
use tracing::warn;

pub use settings::{Ros2Backend, Ros2Settings};

use super::transport::{
    Control, Inbound, Origin, Outbound, Rejection, ShellCounters, Shutdown, StatusReport,
    Transport, decode_payload,
};
use crate::io::payload::{self, Encoding, MessageKind};
use crate::io::warning::encode_event;
use crate::monitor::RejectReason;
use crate::sample::Sample;

/// The ROS 2 transport of the daemon, for [`super::ServeOptions::extra_transports`].
pub fn transport(settings: &Ros2Settings) -> Box<dyn Transport> {
    match settings.backend {
        Ros2Backend::Dds => Box::new(dds::DdsTransport::new(settings.clone())),
        Ros2Backend::Zenoh => Box::new(rmw_zenoh::RmwZenohTransport::new(settings.clone())),
    }
}

/// Decodes one ROS 2 message of `kind` (CDR with its encapsulation header) into an
/// inbound item: the samples, or a rejection naming what is wrong. On ROS 2 the
/// machine and probe come from the message itself (one topic carries every machine).
pub fn decode_message(kind: MessageKind, bytes: &[u8], max_payload_bytes: usize) -> Inbound {
    let topic = msgs::input_topic(kind);
    let origin = Origin::Topic {
        type_name: topic.type_name,
        name: topic.name,
    };
    decode_payload(kind, Encoding::Cdr, origin, bytes, max_payload_bytes)
}

/// A rejection for a message of another type on one of our topics (counted as
/// `malformed`: it cannot be read as ours).
pub fn wrong_type(topic: &str, got: &str, expected: &str) -> Inbound {
    Inbound::Rejected(Rejection {
        stamp_ns: None,
        machine: None,
        probe: None,
        reason: RejectReason::Malformed,
        detail: format!("wrong type: ROS 2 topic {topic} carries {got}, expected {expected}"),
    })
}

/// The CDR of a sample as its ROS 2 message (what `play --ros2` publishes).
pub fn sample_cdr(s: &Sample) -> Vec<u8> {
    payload::encode(s, Encoding::Cdr)
}

/// The output topics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutTopic {
    /// `/spiral/warnings`.
    Warnings,
    /// `/diagnostics`.
    Diagnostics,
}

/// A future returned by [`Publish::publish`].
pub type PublishFuture<'a> = Pin<Box<dyn Future<Output = Result<(), PublishError>> + Send + 'a>>;

/// A message could not be written: the backend's operation (`DDS write`, `zenoh put on
/// <key>`) and its message (the libraries' error types are not all `Error`).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{operation}: {detail}")]
pub struct PublishError {
    /// What was being done.
    pub operation: String,
    /// The library's message.
    pub detail: String,
}

/// One backend's writers of the output topics (CDR with its encapsulation header).
pub trait Publish: Send {
    /// Publishes one message.
    fn publish(&mut self, topic: OutTopic, cdr: Vec<u8>) -> PublishFuture<'_>;
}

/// Diagnostics go out this often (and at once when a level changes).
pub const DIAGNOSTICS_PERIOD: Duration = Duration::from_secs(1);

/// Longest wait for the shell's answer to a status request.
const STATUS_WAIT: Duration = Duration::from_secs(2);

/// Sends the shell a status request and waits for the answer; None once it is gone.
async fn statuses(control: &mpsc::Sender<Control>) -> Option<Vec<StatusReport>> {
    let (tx, rx) = oneshot::channel();
    control.send(Control::Status { reply: tx }).await.ok()?;
    rx.await.ok()
}

/// The output side shared by both backends: one SpiralWarning per event, and the
/// DiagnosticArray every [`DIAGNOSTICS_PERIOD`] and whenever an event changes a level.
/// Runs until the output ring closes (the shell has drained).
pub(crate) async fn run_outputs<P: Publish>(
    mut out: P,
    mut rx: broadcast::Receiver<Outbound>,
    control: mpsc::Sender<Control>,
    counters: std::sync::Arc<ShellCounters>,
    mut shutdown: Shutdown,
    clock: std::sync::Arc<dyn super::clock::Clock>,
) {
    let mut tick = tokio::time::interval(DIAGNOSTICS_PERIOD);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut stopping = false;
    loop {
        let mut diagnose = false;
        tokio::select! {
            r = rx.recv() => match r {
                Ok(Outbound::Event(e)) => {
                    let cdr = encode_event(&e, Encoding::Cdr);
                    if let Err(why) = out.publish(OutTopic::Warnings, cdr).await {
                        ShellCounters::add(&counters.outputs_failed, 1);
                        warn!("publishing on /spiral/warnings failed: {why}");
                    }
                    diagnose = e.level != e.previous_level;
                }
                // The shell's final status at shutdown: the last diagnostics.
                Ok(Outbound::Status(reports)) if stopping => {
                    let a = diagnostics::diagnostics(&reports, clock.wall_ns());
                    if let Err(why) = out.publish(OutTopic::Diagnostics, a.encode()).await {
                        ShellCounters::add(&counters.outputs_failed, 1);
                        warn!("publishing on /diagnostics failed: {why}");
                    }
                }
                Ok(_) => {}
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    ShellCounters::add(&counters.outputs_dropped, n);
                    warn!(dropped = n, "ros2 sink too slow: outputs dropped");
                }
                Err(broadcast::error::RecvError::Closed) => break,
            },
            _ = tick.tick(), if !stopping => diagnose = true,
            _ = shutdown.wait(), if !stopping => stopping = true,
        }
        // While draining, the shell answers status requests until its sources stop;
        // after that the ring closes and this loop ends.
        if diagnose && !stopping {
            // Bounded: a shell that has begun to drain may no longer answer.
            let asked = tokio::time::timeout(STATUS_WAIT, statuses(&control)).await;
            let reports = match asked {
                Ok(Some(r)) => r,
                // The shell is gone: nothing more to ask.
                Ok(None) => {
                    stopping = true;
                    continue;
                }
                // Busy: the next tick asks again.
                Err(_) => continue,
            };
            let a = diagnostics::diagnostics(&reports, clock.wall_ns());
            if let Err(why) = out.publish(OutTopic::Diagnostics, a.encode()).await {
                ShellCounters::add(&counters.outputs_failed, 1);
                warn!("publishing on /diagnostics failed: {why}");
            }
        }
    }
}
