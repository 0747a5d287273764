//! The alarm queryables of the Zenoh transport: `<prefix>/*/alarm` takes an operator's
//! command (a get whose payload is the command's JSON, `crate::alarm::command`) and
//! answers with the journal entry it made, or an error reply with the one sentence why
//! it was refused; `<prefix>/*/journal` answers the alarm journal, one reply of JSON
//! lines per machine the query's key expression intersects, bounded by the selector's
//! parameters `since=<ns>` (the daemon's time) and `limit=<n>` (the newest n). A
//! daemon stays silent about machines it does not watch (another one may), and a
//! standby applies commands without answering (the leader answers for the group), so
//! both keep the same shelves.

use ::zenoh::bytes::Encoding as ZEncoding;
use tracing::debug;

use super::super::transport::{Control, ask};
use super::queryables::{Answerer, reply_each};
use crate::alarm::JournalQuery;
use crate::alarm::command::MAX_COMMAND_BYTES;
use crate::io::key::{Leaf, MachineKey};

/// Answers alarm commands on `<prefix>/*/alarm` until shutdown.
pub(super) async fn answer_commands(mut a: Answerer) {
    while let Some(q) = a.next().await {
        let (control, prefix, fleet) = (&a.control, a.prefix.as_str(), &a.fleet);
        // A command names one machine: `<prefix>/<machine>/alarm`.
        let Some(key) = MachineKey::parse(prefix, q.key_expr().as_str()) else {
            continue;
        };
        if key.leaf != Leaf::Alarm || key.machine.contains(['*', '$', '?', '#']) {
            continue;
        }
        let machine = key.machine.to_string();
        let body = q
            .payload()
            .map(|p| p.to_bytes().to_vec())
            .unwrap_or_default();
        let answer = if body.len() > MAX_COMMAND_BYTES {
            Some(Err(format!(
                "the command of {} bytes is larger than {MAX_COMMAND_BYTES} bytes.",
                body.len()
            )))
        } else {
            let Some(a) = ask(control, |reply| Control::Alarm {
                machine: machine.clone(),
                body,
                reply,
            })
            .await
            else {
                break;
            };
            a
        };
        // Not watched here, or a standby: silent.
        let Some(answer) = answer else { continue };
        if !fleet.publishing() {
            continue;
        }
        let key = MachineKey::new(prefix, &machine, Leaf::Alarm).to_string();
        let r = match answer {
            Ok(entry) => {
                q.reply(key, entry)
                    .encoding(ZEncoding::APPLICATION_JSON)
                    .await
            }
            Err(why) => q.reply_err(why).await,
        };
        if let Err(e) = r {
            debug!("alarm command reply failed: {e}");
        }
    }
    a.close().await;
}

/// The journal query of a selector's parameters (`since`, `limit`); bad values are
/// ignored (the whole journal).
fn journal_query(q: &::zenoh::query::Query) -> JournalQuery {
    let p = q.parameters();
    JournalQuery {
        since_ns: p.get("since").and_then(|v| v.parse().ok()),
        limit: p.get("limit").and_then(|v| v.parse().ok()),
    }
}

/// Answers `<prefix>/*/journal` until shutdown.
pub(super) async fn answer_journal(mut a: Answerer) {
    while let Some(q) = a.next().await {
        let (control, prefix) = (&a.control, a.prefix.as_str());
        if !a.fleet.publishing() {
            continue;
        }
        let query = journal_query(&q);
        let Some(replies) = ask(control, |reply| Control::Journal {
            machine: "*".into(),
            query,
            reply,
        })
        .await
        else {
            break;
        };
        let replies = replies
            .into_iter()
            .map(|(m, lines)| (m, lines.into_bytes(), ZEncoding::TEXT_PLAIN));
        reply_each(&q, prefix, Leaf::Journal, replies).await;
    }
    a.close().await;
}
