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
    /// This daemon did not run for `gap` (stopped, starved or suspended): its view of
    /// the group and its inputs may have gaps; it claims nothing until the hold ends.
    Stalled { gap: std::time::Duration },
    /// The hold after a stall is over: decide again.
    Recheck,
}

/// A stall watch: a task that ticks every [`TICK`] and notices when it did not run for
/// longer than the threshold; while the watch holds (the stall itself, and a grace
/// after it in which the links come back and the group's tokens are announced again)
/// the member claims no lead: a member that was stopped past its lease sees every
/// token gone and would otherwise take the lead with a state that missed samples.
#[derive(Debug)]
pub(super) struct StallWatch {
    epoch: std::time::Instant,
    /// Last tick, ms since `epoch`.
    last_tick_ms: std::sync::atomic::AtomicU64,
    /// No claim before this, ms since `epoch`.
    hold_until_ms: std::sync::atomic::AtomicU64,
    threshold: std::time::Duration,
}

/// Period of the stall watch.
const TICK: std::time::Duration = std::time::Duration::from_millis(100);

impl StallWatch {
    fn ms(&self, t: std::time::Instant) -> u64 {
        t.duration_since(self.epoch).as_millis() as u64
    }

    /// Whether claims wait now: the watch has not ticked for longer than the threshold
    /// (a stall not yet noticed), or the grace after one is running.
    pub(super) fn holding(&self) -> bool {
        use std::sync::atomic::Ordering::Relaxed;
        let now = self.ms(std::time::Instant::now());
        now.saturating_sub(self.last_tick_ms.load(Relaxed)) > self.threshold.as_millis() as u64
            || now < self.hold_until_ms.load(Relaxed)
    }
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
    /// The stall watch.
    pub(super) stall: Arc<StallWatch>,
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
                    let Some(v) = json_of(&zs) else {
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
                    let Some(v) = json_of(&zs) else {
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
        let stall_tx = tx.clone();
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
        // Stalls over half the takeover time (the lease is shorter than it) hold claims
        // for three takeover times (at least 10 s): the link to the router comes back
        // and the leader's tokens are announced again meanwhile.
        let takeover = std::time::Duration::from_secs_f64(fleet.settings.takeover_s);
        let stall = Arc::new(StallWatch {
            epoch: std::time::Instant::now(),
            last_tick_ms: std::sync::atomic::AtomicU64::new(0),
            hold_until_ms: std::sync::atomic::AtomicU64::new(0),
            threshold: (takeover / 2).max(std::time::Duration::from_secs(1)),
        });
        let (watch, tx2) = (stall.clone(), stall_tx);
        let grace = (takeover * 3).max(std::time::Duration::from_secs(10));
        tokio::spawn(async move {
            use std::sync::atomic::Ordering::Relaxed;
            let mut last = std::time::Instant::now();
            let mut held = false;
            loop {
                tokio::time::sleep(TICK).await;
                let now = std::time::Instant::now();
                let gap = now.duration_since(last);
                last = now;
                watch.last_tick_ms.store(watch.ms(now), Relaxed);
                if gap > watch.threshold {
                    watch.hold_until_ms.store(watch.ms(now + grace), Relaxed);
                    held = true;
                    if tx2.send(GroupMsg::Stalled { gap }).await.is_err() {
                        return;
                    }
                } else if held && !watch.holding() {
                    held = false;
                    if tx2.send(GroupMsg::Recheck).await.is_err() {
                        return;
                    }
                }
            }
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
            stall,
        })
    }
}

/// A group subscriber's sample as JSON; `None` when it is larger than
/// [`limits::MAX_WARNING_BYTES`] or is not JSON.
fn json_of(zs: &::zenoh::sample::Sample) -> Option<serde_json::Value> {
    if zs.payload().len() > limits::MAX_WARNING_BYTES {
        return None;
    }
    serde_json::from_slice(&zs.payload().to_bytes()).ok()
}
