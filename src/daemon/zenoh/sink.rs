//! The output side of the Zenoh transport: warnings, status, the liveliness tokens of
//! the watched machines, the input keys declared on the session; in a standby group the
//! leadership and the events held until the leader has published them.

use std::collections::BTreeMap;
use std::sync::Arc;

use ::zenoh::Session;
use ::zenoh::bytes::Encoding as ZEncoding;
use ::zenoh::key_expr::KeyExpr;
use ::zenoh::qos::CongestionControl;
use tokio::sync::broadcast;
use tracing::{debug, info, warn};

use super::super::clock::Clock;
use super::super::fleet::{Change, FleetView, event_id, event_json};
use super::super::transport::{Outbound, ShellCounters};
use super::group::{Group, GroupMsg};
use super::group_follow::{Missed, Progress};
use crate::io::key::{Leaf, MachineKey};
use crate::io::payload::MessageKind;
use crate::monitor::event::Event;
use crate::monitor::reason::EventReason;

/// Most input keys declared on the session (configured and learnt inputs).
const MAX_DECLARED_KEYS: usize = 4096;

/// The input keys declared on the session: zenoh then keeps the route from each of
/// them to our subscribers instead of matching every sample's key against the
/// subscriptions again (about 3x the ingest rate on loopback).
#[derive(Default)]
pub(super) struct Keys {
    declared: BTreeMap<String, KeyExpr<'static>>,
}

impl Keys {
    pub(super) async fn declare(
        &mut self,
        session: &Session,
        prefix: &str,
        inputs: &[(MessageKind, String, String)],
    ) {
        for (kind, m, id) in inputs {
            if self.declared.len() >= MAX_DECLARED_KEYS {
                return;
            }
            let key = MachineKey::new(prefix, m, Leaf::input(*kind, id)).to_string();
            if self.declared.contains_key(&key) {
                continue;
            }
            match session.declare_keyexpr(key.clone()).await {
                Ok(k) => {
                    self.declared.insert(key, k);
                }
                Err(e) => debug!("cannot declare the key {key}: {e}"),
            }
        }
    }
}

/// The output side: warnings, status, liveliness tokens, declared input keys, and in a
/// standby group the leadership and the events held until the leader publishes them.
pub(super) struct Sink {
    pub(super) session: Session,
    pub(super) prefix: String,
    pub(super) counters: Arc<ShellCounters>,
    pub(super) tokens: BTreeMap<String, ::zenoh::liveliness::LivelinessToken>,
    pub(super) keys: Keys,
    pub(super) fleet: Arc<FleetView>,
    pub(super) scope_tx: tokio::sync::watch::Sender<Vec<String>>,
    pub(super) group: Option<Group>,
    pub(super) _info_token: ::zenoh::liveliness::LivelinessToken,
    /// The daemon's clock: leadership claims are stamped with it.
    pub(super) clock: Arc<dyn Clock>,
}

/// The next message of the group, or never (no group).
async fn group_recv(g: &mut Option<Group>) -> Option<GroupMsg> {
    match g {
        Some(g) => g.rx.recv().await,
        None => std::future::pending().await,
    }
}

/// Publishes `body` on `key` (reliable, blocking congestion control).
async fn put(session: &Session, counters: &ShellCounters, key: String, body: Vec<u8>) {
    let r = session
        .put(&key, body)
        .encoding(ZEncoding::APPLICATION_JSON)
        .congestion_control(CongestionControl::Block)
        .await;
    if let Err(e) = r {
        ShellCounters::add(&counters.outputs_failed, 1);
        warn!(
            "publishing on {key} failed: {}",
            crate::daemon::redact::plain_error(&e.to_string())
        );
    }
}

impl Sink {
    pub(super) async fn run(
        mut self,
        mut rx: broadcast::Receiver<Outbound>,
        watching: Vec<String>,
    ) {
        self.watch(&watching).await;
        loop {
            let item = tokio::select! {
                r = rx.recv() => r,
                Some(m) = group_recv(&mut self.group) => {
                    self.on_group(m).await;
                    continue;
                }
            };
            match item {
                Ok(Outbound::Event(e)) => self.event(e).await,
                Ok(Outbound::Status(reports)) => {
                    if self.group.is_some() {
                        self.own_progress(&reports).await;
                    }
                    if !self.fleet.publishing() {
                        continue;
                    }
                    for r in reports.iter() {
                        let key =
                            MachineKey::new(&self.prefix, &r.machine, Leaf::Status).to_string();
                        let body = serde_json::to_vec(&r.json).unwrap_or_default();
                        put(&self.session, &self.counters, key, body).await;
                    }
                }
                Ok(Outbound::Watching(m)) => self.watch(&m).await,
                Ok(Outbound::Inputs(v)) => {
                    let (session, prefix) = (self.session.clone(), self.prefix.clone());
                    self.keys.declare(&session, &prefix, &v).await;
                }
                Ok(Outbound::Scope(p)) => {
                    let _ = self.scope_tx.send(p.to_vec());
                }
                Err(broadcast::error::RecvError::Lagged(n)) => {
                    ShellCounters::add(&self.counters.outputs_dropped, n);
                    warn!(dropped = n, "zenoh sink too slow: outputs dropped");
                }
                Err(broadcast::error::RecvError::Closed) => break,
            }
        }
        for (_, t) in std::mem::take(&mut self.tokens) {
            let _ = t.undeclare().await;
        }
        if let Some(g) = self.group.take() {
            if let Some(t) = g.leader_token {
                let _ = t.undeclare().await;
            }
            for s in g.subs {
                let _ = s.undeclare().await;
            }
        }
    }

    /// One event of the Monitor: published at once by a single daemon or the leader
    /// (with `event_id` and `published_by` in a group), held by a standby until the
    /// leader publishes it; never published twice by the group's members when the
    /// leader's publication has been seen.
    async fn event(&mut self, e: Arc<Event>) {
        let key = MachineKey::output(&self.prefix, &e.machine, Leaf::Warning).to_string();
        let Some(g) = self.group.as_mut() else {
            let body = serde_json::to_vec(&*e).unwrap_or_default();
            put(&self.session, &self.counters, key, body).await;
            return;
        };
        let id = event_id(&e);
        if g.pending.seen(&id) {
            return;
        }
        if g.lead.leading() {
            g.pending.mark_seen(&id);
            let body = serde_json::to_vec(&event_json(&e, &id, &self.fleet.settings.daemon_id))
                .unwrap_or_default();
            put(&self.session, &self.counters, key, body).await;
        } else if matches!(
            e.reason(),
            EventReason::StaleProbe | EventReason::ProbeResumed
        ) {
            // A wall-clock notice: about this daemon's own clock and inputs now, not
            // the samples; a later leader raises its own when it sees the same.
            g.not_held += 1;
            self.honesty();
        } else if g
            .follow
            .horizon(&e.machine)
            .is_some_and(|h| e.stamp_ns <= h)
        {
            // The leader has processed this sample time and did not publish it.
            g.pending.discarded += 1;
            self.honesty();
        } else {
            g.pending.hold(id, e);
            self.fleet.set_leadership(&g.lead, g.pending.len());
        }
    }

    /// Shows the standby rules' counts and eligibility in the status and the
    /// `@daemons` answer.
    fn honesty(&self) {
        if let Some(g) = self.group.as_ref() {
            self.fleet.set_honesty(
                g.follow.missed,
                g.pending.discarded,
                g.not_held,
                g.follow.eligible(),
            );
        }
    }

    /// This daemon's own statuses: its progress per machine, against the leader's.
    async fn own_progress(&mut self, reports: &[crate::daemon::transport::StatusReport]) {
        let Some(g) = self.group.as_mut() else {
            return;
        };
        let mut missed = Vec::new();
        for r in reports {
            if let Some(p) = Progress::of_status(&r.json)
                && let Some(m) = g.follow.own_status(&r.machine, p)
            {
                missed.push(m);
            }
        }
        for m in missed {
            self.missed(m);
        }
        self.eligibility().await;
    }

    /// This daemon missed samples the leader took: it says so and drops what it
    /// holds for the machine (its state no longer matches the leader's).
    fn missed(&mut self, m: Missed) {
        let me = self.fleet.settings.daemon_id.clone();
        let Some(g) = self.group.as_mut() else {
            return;
        };
        let dropped = g.pending.discard_machine(&m.machine);
        let leader = g.lead.leader().unwrap_or_default();
        warn!(
            group = %g.key, machine = %m.machine, missed = m.samples, leader = %leader,
            discarded = dropped,
            "{me} missed at least {} sample(s) of {} that {leader} took (its link was cut or it was stopped): {dropped} held event(s) discarded; resynchronising, not eligible to lead until it has seen a full fit window again",
            m.samples, m.machine
        );
        self.honesty();
    }

    /// Withdraws the member token while this daemon is not eligible to lead (so the
    /// others do not wait for it), declares it again once it is.
    async fn eligibility(&mut self) {
        let me = self.fleet.settings.daemon_id.clone();
        let Some(g) = self.group.as_mut() else {
            return;
        };
        let eligible = g.follow.eligible();
        g.lead.set_eligible(eligible);
        if !eligible && g.member.is_some() {
            if let Some(t) = g.member.take() {
                let _ = t.undeclare().await;
            }
            info!(group = %g.key, resyncing = ?g.follow.resyncing(), "{me} withdraws its member token until it has resynchronised");
        } else if eligible && g.member.is_none() {
            match self.session.liveliness().declare_token(&g.member_key).await {
                Ok(t) => {
                    g.member = Some(t);
                    info!(group = %g.key, "{me} has resynchronised: eligible to lead again");
                }
                Err(e) => warn!("cannot declare the member token {}: {e}", g.member_key),
            }
        }
        self.honesty();
    }

    /// A message of the group: a warning the leader published, a token, the first view.
    async fn on_group(&mut self, m: GroupMsg) {
        let me = self.fleet.settings.daemon_id.clone();
        let Some(g) = self.group.as_mut() else {
            return;
        };
        let mut found = None;
        match m {
            GroupMsg::Seen {
                id,
                by,
                machine,
                stamp_ns,
            } => {
                if by != me {
                    g.pending.mark_seen(&id);
                    if let Some(t) = stamp_ns {
                        g.follow.leader_event(&machine, t);
                        g.pending.prune(&machine, g.follow.horizon(&machine));
                    }
                }
            }
            GroupMsg::Status {
                by,
                machine,
                progress,
            } => {
                if by != me {
                    let missed = g.follow.leader_status(&by, &machine, progress);
                    g.pending.prune(&machine, g.follow.horizon(&machine));
                    found = missed;
                }
            }
            GroupMsg::Token { key, alive } => {
                if let Some(t) = g.key.parse(&key) {
                    g.lead.token(t, alive);
                }
            }
            GroupMsg::Ready => g.lead.ready(),
            GroupMsg::Stalled { gap } => warn!(
                group = %g.key, stalled_s = gap.as_secs_f64(),
                "{me} did not run for {:.1} s (stopped, starved or suspended): it claims no lead until its links and the group's tokens are back",
                gap.as_secs_f64()
            ),
            GroupMsg::Recheck => {}
        }
        let lost = g.lost.load(std::sync::atomic::Ordering::Relaxed);
        if lost > 0 {
            warn!(lost, "standby group messages lost (queue full)");
            g.lost.store(0, std::sync::atomic::Ordering::Relaxed);
        }
        // After a stall a member claims nothing for a while; a leader still steps down.
        let change = if g.stall.holding() && !g.lead.leading() {
            Change::None
        } else {
            g.lead.decide(self.clock.wall_ns())
        };
        match change {
            Change::None => {}
            Change::BecameLeader { previous } => {
                let key = g.key.token(&g.lead.claim());
                match self.session.liveliness().declare_token(&key).await {
                    Ok(t) => g.leader_token = Some(t),
                    Err(e) => warn!("cannot declare the leader token {key}: {e}"),
                }
                // The events the old leader had not published, oldest first, then live;
                // never one stamped at or before what the old leader had processed.
                let machines: Vec<String> = g
                    .pending
                    .take()
                    .into_iter()
                    .map(|(id, e)| {
                        let m = e.machine.clone();
                        g.pending.hold(id, e);
                        m
                    })
                    .collect();
                for m in machines {
                    let h = g.follow.horizon(&m);
                    g.pending.prune(&m, h);
                }
                let held = g.pending.take();
                let n = held.len();
                for (id, e) in held {
                    g.pending.mark_seen(&id);
                    let key =
                        MachineKey::output(&self.prefix, &e.machine, Leaf::Warning).to_string();
                    let body = serde_json::to_vec(&event_json(&e, &id, &me)).unwrap_or_default();
                    put(&self.session, &self.counters, key, body).await;
                }
                match previous {
                    Some(p) => warn!(
                        group = %g.key, previous = %p, published_pending = n,
                        takeovers = g.lead.takeovers,
                        "takeover: {me} now leads the group ({p} is gone); {n} pending event(s) published"
                    ),
                    None => info!(group = %g.key, "{me} leads the group"),
                }
            }
            Change::SteppedDown { to } => {
                if let Some(t) = g.leader_token.take() {
                    let _ = t.undeclare().await;
                }
                warn!(group = %g.key, leader = %to, "stepping down: {to} leads the group (its claim is later); {me} is standby");
            }
        }
        self.fleet.set_leadership(&g.lead, g.pending.len());
        if let Some(m) = found {
            self.missed(m);
            self.eligibility().await;
        }
        self.honesty();
    }

    /// Liveliness tokens follow the set of watched machines.
    async fn watch(&mut self, machines: &[String]) {
        let gone: Vec<String> = self
            .tokens
            .keys()
            .filter(|m| !machines.contains(m))
            .cloned()
            .collect();
        for m in gone {
            if let Some(t) = self.tokens.remove(&m) {
                let _ = t.undeclare().await;
            }
        }
        for m in machines {
            if self.tokens.contains_key(m) {
                continue;
            }
            let key = MachineKey::new(&self.prefix, m, Leaf::Monitor).to_string();
            match self.session.liveliness().declare_token(&key).await {
                Ok(t) => {
                    self.tokens.insert(m.clone(), t);
                }
                Err(e) => warn!("cannot declare liveliness token {key}: {e}"),
            }
        }
    }
}
