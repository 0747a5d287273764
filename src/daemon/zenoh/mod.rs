//! The Zenoh transport (INTERFACES.md "Zenoh"): subscriptions on
//! `<prefix>/<m>/vector1x/*`, `<prefix>/<m>/oil/*` and `<prefix>/<m>/ack` for each
//! machine pattern `<m>` of the daemon's input scope ([`super::fleet::input_scope`]:
//! its partition, its configured machines, or `*`), re-declared on reload; puts on
//! `<prefix>/<machine>/warning` and `<prefix>/<machine>/status`; queryables on
//! `<prefix>/*/status` (JSON) and `<prefix>/*/report` (the live report, one HTML page
//! per machine), `<prefix>/*/alarm` (alarm commands) and `<prefix>/*/journal` (the
//! alarm journal); a liveliness token `<prefix>/<machine>/monitor` per watched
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
//!
//! - `session`: the session config (json5 file, settings, limits) and client sessions;
//! - `inputs`: the subscriptions and the callback that decodes and counts;
//! - `sink`: warnings, status, liveliness tokens, declared keys, standby publication;
//! - `group`: the standby group's tokens and subscriptions;
//! - `queryables`: status, report and daemon-info answers;
//! - `alarm`: alarm commands and the alarm journal;
//! - `proc_net`: the bound TCP endpoints, read from `/proc`.
//!
//! Every key is spelt by [`crate::io::key`].

mod alarm;
mod group;
mod group_follow;
mod inputs;
mod proc_net;
mod queryables;
mod session;
mod sink;

use std::collections::BTreeMap;

use tracing::{info, warn};

use super::transport::{StartFuture, Transport, TransportCtx, TransportTask};
use crate::config::{Role, ZenohSettings};
use crate::io::key::{DaemonKey, Leaf, MachineKey};
use group::Group;
use inputs::Inputs;
pub use proc_net::bound_tcp_endpoints;
use queryables::{Answer, Answerer, answer, answer_info};
pub use session::{
    MESSAGE_OVERHEAD_BYTES, ZenohError, client_session, session_config, zenoh_config,
};
use sink::{Keys, Sink};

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
                    session::set(&mut cfg, key, v)?;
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

            let answerer = |queryable| Answerer {
                queryable,
                control: ctx.control.clone(),
                shutdown: ctx.shutdown.clone(),
                prefix: prefix.clone(),
                fleet: fleet.clone(),
            };
            // Queryables: `<prefix>/<machine>/status` (JSON) and
            // `<prefix>/<machine>/report` (one HTML page with the live plots); a standby
            // does not answer them.
            for what in [Answer::Status, Answer::Report] {
                let ke = MachineKey::new(&prefix, "*", what.leaf()).to_string();
                let queryable = session
                    .declare_queryable(&ke)
                    .await
                    .map_err(|e| ZenohError::declare("declare the queryable", &ke, e))?;
                tasks.push(tokio::spawn(answer(what, answerer(queryable))));
            }
            // Alarm commands (`<prefix>/<machine>/alarm`) and the alarm journal
            // (`<prefix>/<machine>/journal`).
            for leaf in [Leaf::Alarm, Leaf::Journal] {
                let ke = MachineKey::new(&prefix, "*", leaf).to_string();
                let queryable = session
                    .declare_queryable(&ke)
                    .await
                    .map_err(|e| ZenohError::declare("declare the queryable", &ke, e))?;
                let a = answerer(queryable);
                tasks.push(match leaf {
                    Leaf::Alarm => tokio::spawn(alarm::answer_commands(a)),
                    _ => tokio::spawn(alarm::answer_journal(a)),
                });
            }
            // Who this daemon is: a liveliness token and a queryable on
            // `<prefix>/@daemons/<daemon_id>` (id, role, partition, leadership, counters).
            let info_key = DaemonKey {
                prefix: &prefix,
                daemon_id: &me,
            }
            .to_string();
            let info_token = session
                .liveliness()
                .declare_token(&info_key)
                .await
                .map_err(|e| ZenohError::declare("declare the liveliness token", &info_key, e))?;
            let info_q = session
                .declare_queryable(&info_key)
                .await
                .map_err(|e| ZenohError::declare("declare the queryable", &info_key, e))?;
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
                clock: ctx.clock.clone(),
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
            let task: TransportTask = Box::pin(async move {
                for t in tasks {
                    let _ = t.await;
                }
                let _ = sink_task.await;
                if let Err(e) = session.close().await {
                    warn!(
                        "closing the zenoh session: {}",
                        crate::daemon::redact::plain_error(&e.to_string())
                    );
                }
            });
            Ok(task)
        })
    }
}
