//! The hot-standby group on Zenoh (role `active-standby`, rules in [`super::super::fleet`]):
//! the member's liveliness token, the subscriptions on the group's tokens, on the
//! published warnings and on the published statuses (the leader's progress,
//! [`super::group_follow`]), and the queue that hands what they see to the sink in the
//! order zenoh delivered it.

use std::sync::Arc;

use ::zenoh::Session;
use ::zenoh::sample::SampleKind;
use tokio::sync::mpsc;
use tracing::info;

use super::super::fleet::{FleetView, Leadership, Pending, Token};
use super::super::limits;
use super::ZenohError;
use super::group_follow::{Follow, Progress};
use crate::io::key::{GroupKey, Leaf, MachineKey};

/// What the group's subscriptions tell the sink, in the order zenoh delivered it (a
/// leader's last warnings arrive before the removal of its token, on the same link).
#[derive(Debug)]
pub(super) enum GroupMsg {
    /// A warning published by `by` with id `id`, of `machine` stamped `stamp_ns`.
    Seen {
        id: String,
        by: String,
        machine: String,
        stamp_ns: Option<i64>,
    },
    /// A status of `machine` published by `by` (the leader).
    Status {
        by: String,
        machine: String,
        progress: Progress,
    },
    /// A liveliness token of the group appeared or went away.
    Token { key: String, alive: bool },
    /// The initial view of the group has been read.
    Ready,
}

/// Capacity of the queue from the group's subscriptions to the sink, messages.
const GROUP_QUEUE: usize = 65_536;

/// This daemon's membership of a standby group.
pub(super) struct Group {
    pub(super) key: GroupKey,
    pub(super) lead: Leadership,
    pub(super) pending: Pending,
    /// The leader's progress and this daemon's, per machine.
    pub(super) follow: Follow,
    pub(super) rx: mpsc::Receiver<GroupMsg>,
    /// The member token (withdrawn while this daemon is not eligible to lead).
    pub(super) member: Option<::zenoh::liveliness::LivelinessToken>,
    pub(super) member_key: String,
    /// Wall-clock notices (stale, resumed) not held while standby.
    pub(super) not_held: u64,
    pub(super) leader_token: Option<::zenoh::liveliness::LivelinessToken>,
    pub(super) subs: Vec<::zenoh::pubsub::Subscriber<()>>,
    /// Group messages lost because the queue was full.
    pub(super) lost: Arc<std::sync::atomic::AtomicU64>,
}

impl Group {
    /// Subscribes to the group's tokens and to the published warnings, declares the
    /// member token, and reads the current members (then sends Ready).
    pub(super) async fn join(
        session: &Session,
        prefix: &str,
        fleet: &FleetView,
    ) -> Result<Group, ZenohError> {
        let me = fleet.settings.daemon_id.clone();
        let key = GroupKey::new(prefix, &fleet.settings.group);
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
        let warnings = MachineKey::new(prefix, "*", Leaf::Warning).to_string();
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
                            machine: v["machine"].as_str().unwrap_or_default().to_string(),
                            stamp_ns: v["stamp_ns"].as_i64(),
                        });
                    }
                })
                .await
                .map_err(|e| ZenohError::declare("subscribe to", &warnings, e))?,
        );
        let statuses = MachineKey::new(prefix, "*", Leaf::Status).to_string();
        let s4 = send.clone();
        subs.push(
            session
                .declare_subscriber(&statuses)
                .callback(move |zs| {
                    if zs.payload().len() > limits::MAX_WARNING_BYTES {
                        return;
                    }
                    let bytes = zs.payload().to_bytes();
                    let Ok(v) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
                        return;
                    };
                    if let (Some(by), Some(machine), Some(progress)) = (
                        v["daemon_id"].as_str(),
                        v["machine"].as_str(),
                        Progress::of_status(&v),
                    ) {
                        s4(GroupMsg::Status {
                            by: by.to_string(),
                            machine: machine.to_string(),
                            progress,
                        });
                    }
                })
                .await
                .map_err(|e| ZenohError::declare("subscribe to", &statuses, e))?,
        );
        let all = key.all();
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
                .map_err(|e| ZenohError::declare("subscribe to the tokens", &all, e))?,
        );
        let member_key = key.token(&Token::Member(me.clone()));
        let member = session
            .liveliness()
            .declare_token(&member_key)
            .await
            .map_err(|e| ZenohError::declare("declare the liveliness token", &member_key, e))?;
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
        info!(group = %key, daemon_id = %me, "joined the standby group");
        Ok(Group {
            key,
            lead: Leadership::new(&me),
            pending: Pending::default(),
            follow: Follow::new(fleet.fit_windows_s.clone(), fleet.default_fit_window_s),
            rx,
            member: Some(member),
            member_key,
            not_held: 0,
            leader_token: None,
            subs,
            lost,
        })
    }
}
