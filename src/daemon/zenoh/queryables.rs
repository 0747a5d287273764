//! The queryables of the Zenoh transport: `<prefix>/*/status` (JSON) and
//! `<prefix>/*/report` (one HTML page per machine), answered by asking the shell
//! through [`Control`] and replying once per machine the query's key expression
//! intersects; and `<prefix>/@daemons/<daemon_id>` (who the daemon is). A standby does
//! not answer the machine queryables: the leader answers for the group.

use std::sync::Arc;

use ::zenoh::bytes::Encoding as ZEncoding;
use ::zenoh::key_expr::KeyExpr;
use tracing::debug;

use super::super::fleet::FleetView;
use super::super::transport::{Control, ShellCounters, Shutdown, ask};
use crate::io::key::{Leaf, MachineKey};

/// A queryable of the Zenoh transport, its queries taken from a FIFO channel.
pub(super) type Queryable =
    ::zenoh::query::Queryable<::zenoh::handlers::FifoChannelHandler<::zenoh::query::Query>>;

/// What a task answering a machine queryable holds: the queryable, the way to ask
/// the shell, the shutdown, the key prefix and the group's view (whether this daemon
/// publishes).
pub(super) struct Answerer {
    pub queryable: Queryable,
    pub control: tokio::sync::mpsc::Sender<Control>,
    pub shutdown: Shutdown,
    pub prefix: String,
    pub fleet: Arc<FleetView>,
}

impl Answerer {
    /// The next query, or `None` at shutdown or when the queryable is closed.
    pub async fn next(&mut self) -> Option<::zenoh::query::Query> {
        next_query(&self.queryable, &mut self.shutdown).await
    }

    /// Undeclares the queryable (the task is done).
    pub async fn close(self) {
        let _ = self.queryable.undeclare().await;
    }
}

/// The next query of `queryable`, or `None` at shutdown or when it is closed.
pub(super) async fn next_query(
    queryable: &Queryable,
    shutdown: &mut Shutdown,
) -> Option<::zenoh::query::Query> {
    tokio::select! {
        _ = shutdown.wait() => None,
        r = queryable.recv_async() => r.ok(),
    }
}

/// Replies to `q` once per (machine, body, encoding) whose key
/// `<prefix>/<machine>/<leaf>` the query's key expression intersects.
pub(super) async fn reply_each(
    q: &::zenoh::query::Query,
    prefix: &str,
    leaf: Leaf<'_>,
    replies: impl IntoIterator<Item = (String, Vec<u8>, ZEncoding)>,
) {
    for (machine, body, enc) in replies {
        let key = MachineKey::new(prefix, &machine, leaf).to_string();
        let Ok(ke) = KeyExpr::try_from(key) else {
            continue;
        };
        if !q.key_expr().intersects(&ke) {
            continue;
        }
        if let Err(e) = q.reply(ke, body).encoding(enc).await {
            debug!("{leaf} reply failed: {e}");
        }
    }
}

/// What a queryable answers.
#[derive(Debug, Clone, Copy)]
pub(super) enum Answer {
    Status,
    Report,
}

impl Answer {
    /// The key leaf it answers on.
    pub(super) fn leaf(self) -> Leaf<'static> {
        match self {
            Answer::Status => Leaf::Status,
            Answer::Report => Leaf::Report,
        }
    }
}

/// Answers the queries of one queryable until shutdown: asks the shell, replies once
/// per machine whose key the query's key expression intersects.
pub(super) async fn answer(what: Answer, mut a: Answerer) {
    while let Some(q) = a.next().await {
        let (control, prefix) = (&a.control, a.prefix.as_str());
        // A standby stays silent: the leader answers for the group.
        if !a.fleet.publishing() {
            continue;
        }
        let replies: Vec<(String, Vec<u8>, ZEncoding)> = match what {
            Answer::Status => {
                let Some(reports) = ask(control, |reply| Control::Status { reply }).await else {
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
                let Some(pages) = ask(control, |reply| Control::Report { reply }).await else {
                    break;
                };
                pages
                    .into_iter()
                    .map(|(m, html)| (m, html.into_bytes(), ZEncoding::TEXT_HTML))
                    .collect()
            }
        };
        reply_each(&q, prefix, what.leaf(), replies).await;
    }
    a.close().await;
}

/// Answers `<prefix>/@daemons/<daemon_id>` until shutdown: who this daemon is.
pub(super) async fn answer_info(
    queryable: Queryable,
    key: String,
    fleet: Arc<FleetView>,
    counters: Arc<ShellCounters>,
    mut shutdown: Shutdown,
) {
    while let Some(q) = next_query(&queryable, &mut shutdown).await {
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
