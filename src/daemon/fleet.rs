//! The daemon in a fleet: which machines it takes input for (its scope), what it tells
//! others about itself, and the hot-standby logic (leadership, events held until the
//! leader has published them), kept free of Zenoh so it can be tested on its own.
//!
//! Leadership (role `active-standby`): every member of a group holds a liveliness token
//! `<prefix>/@group/<group>/member/<daemon_id>`; the leader also holds
//! `<prefix>/@group/<group>/leader/<daemon_id>/<since_ns>` (when it claimed the lead).
//! When no leader token is live, the member with the lowest id among the live members
//! claims the lead (no election protocol: every member computes the same answer from
//! the same tokens). A leader keeps the lead while it lives: a returning member with a
//! lower id does not take it back (its Monitor may be behind, and every change of
//! leader is a moment in which an event can be published twice), so the hand-back
//! happens only when the leader stops. If two leaders see each other (a healed network
//! split, a frozen leader that comes back), the later claim keeps the lead and the
//! other steps down: the later one took over because the other was gone, so it is the
//! one that kept ingesting (equal claims: the lower id keeps it).

use std::collections::{BTreeMap, BTreeSet, HashSet, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use crate::config::{DaemonConfig, FleetSettings, Role};
use crate::io::key;
pub use crate::io::key::GroupToken as Token;
use crate::monitor::event::Event;
use crate::sample::StampNs;

/// The machine-id patterns a daemon takes input for: its partition, else its
/// configured machines (`accept_unconfigured = false`), else every machine (`*`).
pub fn input_scope(cfg: &DaemonConfig) -> Vec<String> {
    match &cfg.fleet.partition {
        Some(p) => p.clone(),
        None if !cfg.monitor.accept_unconfigured => cfg.machine_ids(),
        None => vec!["*".into()],
    }
}

/// The input key expressions of a scope: `<prefix>/<pattern>/vector1x/*`,
/// `<prefix>/<pattern>/oil/*` and `<prefix>/<pattern>/ack` per pattern.
pub fn input_keys(prefix: &str, scope: &[String]) -> Vec<String> {
    scope
        .iter()
        .flat_map(|p| key::input_patterns(prefix, p))
        .collect()
}

/// The deterministic id of an event (16 hex digits of an FNV-1a 64 hash of its
/// machine, stamp, kind, reason, levels, probes and message): two daemons that ingest
/// the same samples give their events the same ids, so a standby knows which ones the
/// leader has published and a consumer can drop duplicates.
pub fn event_id(e: &Event) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |s: &str| {
        for b in s.bytes().chain(std::iter::once(0u8)) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    eat(&e.machine);
    eat(&e.stamp_ns.to_string());
    eat(&format!("{:?}", e.kind));
    eat(&format!("{:?}", e.reason()));
    eat(e.level.as_str());
    eat(e.previous_level.as_str());
    for p in &e.probes {
        eat(p);
    }
    eat(&e.message);
    format!("{h:016x}")
}

/// The published JSON of an event in a standby group: the event plus `event_id` and
/// `published_by` (the daemon id that put it).
pub fn event_json(e: &Event, id: &str, by: &str) -> serde_json::Value {
    let mut v = serde_json::to_value(e).unwrap_or_default();
    if let Some(o) = v.as_object_mut() {
        o.insert("event_id".into(), id.into());
        o.insert("published_by".into(), by.into());
    }
    v
}

/// What the daemon shows about its place in the fleet (status JSON, the
/// `<prefix>/@daemons/<daemon_id>` queryable), shared by the shell and the transport.
#[derive(Debug)]
pub struct FleetView {
    /// The settings it started with (daemon id, role, group).
    pub settings: FleetSettings,
    /// Whether this daemon publishes now: always for a single daemon, only while
    /// leading for a member of a standby group.
    publishing: AtomicBool,
    /// Events held as pending (a standby's own events the leader has not published yet).
    pending: AtomicU64,
    /// Standby honesty (`daemon::zenoh::group_follow`): samples missed that the leader
    /// took, held events discarded (the leader processed their samples and did not
    /// publish them, or they rest on a state that missed samples), wall-clock notices
    /// not held, and whether this daemon may lead now.
    missed: AtomicU64,
    discarded: AtomicU64,
    not_held: AtomicU64,
    eligible: AtomicBool,
    /// The fit window of every configured machine, s (a standby that missed samples
    /// is eligible again once it has seen one), and the default for others.
    pub fit_windows_s: Vec<(String, f64)>,
    /// The fit window of machines not configured, s.
    pub default_fit_window_s: f64,
    inner: Mutex<ViewInner>,
}

#[derive(Debug, Default)]
struct ViewInner {
    scope: Vec<String>,
    leader: Option<String>,
    since_ns: Option<StampNs>,
    takeovers: u64,
}

impl FleetView {
    /// The view of a daemon starting with `cfg`.
    pub fn new(cfg: &DaemonConfig) -> Arc<FleetView> {
        let single = cfg.fleet.role == Role::Single;
        Arc::new(FleetView {
            settings: cfg.fleet.clone(),
            publishing: AtomicBool::new(single),
            pending: AtomicU64::new(0),
            missed: AtomicU64::new(0),
            discarded: AtomicU64::new(0),
            not_held: AtomicU64::new(0),
            eligible: AtomicBool::new(true),
            fit_windows_s: cfg
                .monitor
                .machines
                .iter()
                .map(|m| (m.machine.clone(), m.fit.window_s))
                .collect(),
            default_fit_window_s: crate::monitor::config::FitConfig::default().window_s,
            inner: Mutex::new(ViewInner {
                scope: input_scope(cfg),
                leader: single.then(|| cfg.fleet.daemon_id.clone()),
                since_ns: None,
                takeovers: 0,
            }),
        })
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, ViewInner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Whether this daemon publishes warnings and status and answers queries now.
    pub fn publishing(&self) -> bool {
        self.publishing.load(Ordering::Relaxed)
    }

    /// The input scope now (it changes on reload).
    pub fn scope(&self) -> Vec<String> {
        self.lock().scope.clone()
    }

    /// Records a new input scope (reload).
    pub fn set_scope(&self, scope: Vec<String>) {
        self.lock().scope = scope;
    }

    /// Records the leadership as the transport sees it.
    pub fn set_leadership(&self, l: &Leadership, pending: usize) {
        self.publishing.store(l.leading(), Ordering::Relaxed);
        self.pending.store(pending as u64, Ordering::Relaxed);
        let mut g = self.lock();
        g.leader = l.leader();
        g.since_ns = l.since_ns;
        g.takeovers = l.takeovers;
    }

    /// Records what the standby rules found: samples missed in all, held events
    /// discarded in all, wall-clock notices not held in all, eligibility now.
    pub fn set_honesty(&self, missed: u64, discarded: u64, not_held: u64, eligible: bool) {
        self.missed.store(missed, Ordering::Relaxed);
        self.discarded.store(discarded, Ordering::Relaxed);
        self.not_held.store(not_held, Ordering::Relaxed);
        self.eligible.store(eligible, Ordering::Relaxed);
    }

    /// The `leadership` object: role (`single`, `leader`, `standby`), the leader's id,
    /// since when this daemon has its role (ns, wall clock), takeovers it made, events
    /// it holds pending; for a group member also the samples it missed that the leader
    /// took, the held events it discarded, the wall-clock notices it did not hold and
    /// whether it may lead now (`eligible`).
    pub fn leadership_json(&self) -> serde_json::Value {
        let g = self.lock();
        let role = match (self.settings.role, self.publishing()) {
            (Role::Single, _) => "single",
            (Role::ActiveStandby, true) => "leader",
            (Role::ActiveStandby, false) => "standby",
        };
        serde_json::json!({
            "role": role,
            "leader": g.leader,
            "since_ns": g.since_ns,
            "takeovers": g.takeovers,
            "pending_events": self.pending.load(Ordering::Relaxed),
            "missed_samples": self.missed.load(Ordering::Relaxed),
            "discarded_events": self.discarded.load(Ordering::Relaxed),
            "notices_not_held": self.not_held.load(Ordering::Relaxed),
            "eligible": self.eligible.load(Ordering::Relaxed),
        })
    }

    /// The fields every status object carries: `daemon_id`, `role`, `group`,
    /// `partition` (the input scope), `leader` and `leadership`.
    pub fn status_fields(&self) -> serde_json::Map<String, serde_json::Value> {
        let lead = self.leadership_json();
        let mut m = serde_json::Map::new();
        m.insert("daemon_id".into(), self.settings.daemon_id.clone().into());
        m.insert("role".into(), self.settings.role.as_str().into());
        m.insert("group".into(), self.settings.group.clone().into());
        m.insert("partition".into(), self.scope().into());
        m.insert("leader".into(), lead["leader"].clone());
        m.insert("leadership".into(), lead);
        m
    }
}

/// A change of this daemon's leadership, to act on (tokens, pending events, log).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Change {
    /// Nothing changed.
    None,
    /// This daemon now leads; `previous` is the leader it replaces (None at the first
    /// claim of an empty group).
    BecameLeader {
        /// The leader before, if one was seen.
        previous: Option<String>,
    },
    /// Another (lower) leader is live: this daemon is standby again.
    SteppedDown {
        /// The leader it yields to.
        to: String,
    },
}

/// The leadership state of one member, fed with the group's liveliness tokens.
#[derive(Debug)]
pub struct Leadership {
    me: String,
    members: BTreeSet<String>,
    /// Other live leader tokens: id -> when it claimed, ns.
    leaders: BTreeMap<String, StampNs>,
    leading: bool,
    /// The initial view of the group has been read (before it, nobody is claimed).
    ready: bool,
    /// The last leader seen other than this daemon.
    last_other: Option<String>,
    /// When this daemon got its current role, ns (wall clock).
    pub since_ns: Option<StampNs>,
    /// Takeovers this daemon made (it became leader after another leader was gone).
    pub takeovers: u64,
    /// Whether this daemon may claim the lead while another member lives (false while
    /// it resynchronises after missing samples).
    eligible: bool,
}

impl Leadership {
    /// The state of member `me`, before its first view of the group.
    pub fn new(me: &str) -> Self {
        Leadership {
            me: me.to_string(),
            members: BTreeSet::new(),
            leaders: BTreeMap::new(),
            leading: false,
            ready: false,
            last_other: None,
            since_ns: None,
            takeovers: 0,
            eligible: true,
        }
    }

    /// Sets whether this daemon may claim the lead while another member lives: a
    /// member that missed samples does not, until it has resynchronised (its member
    /// token is withdrawn meanwhile, so the others do not wait for it); alone, it
    /// still claims a vacant lead (late warnings are better than none).
    pub fn set_eligible(&mut self, eligible: bool) {
        self.eligible = eligible;
    }

    /// Whether this daemon leads.
    pub fn leading(&self) -> bool {
        self.leading
    }

    /// The other leader that wins among the live leader tokens: the latest claim, the
    /// lower id on equal claims.
    fn other_leader(&self) -> Option<(&String, StampNs)> {
        self.leaders
            .iter()
            .map(|(id, since)| (id, *since))
            .max_by(|a, b| a.1.cmp(&b.1).then_with(|| b.0.cmp(a.0)))
    }

    /// The leader: this daemon, or the winning live leader token; None while vacant.
    pub fn leader(&self) -> Option<String> {
        if self.leading {
            Some(self.me.clone())
        } else {
            self.other_leader().map(|(id, _)| id.clone())
        }
    }

    /// The leader token of this daemon's claim.
    pub fn claim(&self) -> Token {
        Token::Leader(self.me.clone(), self.since_ns.unwrap_or(0))
    }

    /// A token appeared (`alive`) or went away. Tokens of this daemon itself are
    /// ignored (it knows its own state).
    pub fn token(&mut self, t: Token, alive: bool) {
        match t {
            Token::Member(id) if id != self.me => {
                if alive {
                    self.members.insert(id);
                } else {
                    self.members.remove(&id);
                }
            }
            Token::Leader(id, since) if id != self.me => {
                if alive {
                    self.leaders.insert(id, since);
                } else if self.leaders.get(&id) == Some(&since) {
                    self.leaders.remove(&id);
                }
            }
            _ => {}
        }
        if let Some((l, _)) = self.other_leader() {
            self.last_other = Some(l.clone());
        }
    }

    /// The initial view of the group is complete: decisions may be taken.
    pub fn ready(&mut self) {
        self.ready = true;
    }

    /// Applies the rule to the current tokens; `now_ns` stamps a change.
    pub fn decide(&mut self, now_ns: StampNs) -> Change {
        if !self.ready {
            return Change::None;
        }
        if self.leading {
            let mine = self.since_ns.unwrap_or(0);
            if let Some((l, since)) = self.other_leader()
                && (since > mine || (since == mine && *l < self.me))
            {
                let to = l.clone();
                self.leading = false;
                self.since_ns = Some(now_ns);
                return Change::SteppedDown { to };
            }
            return Change::None;
        }
        let lowest = if self.eligible {
            self.members.first().is_none_or(|m| *m > self.me)
        } else {
            self.members.is_empty()
        };
        if self.leaders.is_empty() && lowest {
            self.leading = true;
            self.since_ns = Some(now_ns);
            let previous = self.last_other.clone();
            if previous.is_some() {
                self.takeovers += 1;
            }
            return Change::BecameLeader { previous };
        }
        if self.since_ns.is_none() {
            self.since_ns = Some(now_ns);
        }
        Change::None
    }
}

/// Most events a standby holds pending (the oldest are dropped beyond, counted).
pub const MAX_PENDING: usize = 4096;
/// Most event ids remembered as published by the leader.
pub const MAX_SEEN: usize = 16_384;

/// A standby's own events not yet seen from the leader, and the ids the leader has
/// published (bounded FIFOs).
#[derive(Debug, Default)]
pub struct Pending {
    held: VecDeque<(String, Arc<Event>)>,
    seen: HashSet<String>,
    seen_order: VecDeque<String>,
    /// Pending events dropped because [`MAX_PENDING`] was reached.
    pub dropped: u64,
    /// Held events discarded: stamped at or before the leader's horizon (the leader
    /// processed their samples and did not publish them), or of a machine whose
    /// samples this daemon missed.
    pub discarded: u64,
}

impl Pending {
    /// Whether the leader has published the event `id`.
    pub fn seen(&self, id: &str) -> bool {
        self.seen.contains(id)
    }

    /// The leader (or this daemon) published `id`: it is no longer pending.
    pub fn mark_seen(&mut self, id: &str) {
        if let Some(k) = self.held.iter().position(|(h, _)| h == id) {
            self.held.remove(k);
        }
        if self.seen.insert(id.to_string()) {
            self.seen_order.push_back(id.to_string());
            if self.seen_order.len() > MAX_SEEN
                && let Some(old) = self.seen_order.pop_front()
            {
                self.seen.remove(&old);
            }
        }
    }

    /// Holds an own event until the leader publishes it (or this daemon takes over).
    pub fn hold(&mut self, id: String, e: Arc<Event>) {
        if self.held.len() >= MAX_PENDING {
            self.held.pop_front();
            self.dropped += 1;
        }
        self.held.push_back((id, e));
    }

    /// Discards the held events of `machine` stamped at or before `horizon_ns` (the
    /// leader's horizon; None: nothing is known of it, nothing goes); returns how many.
    pub fn prune(&mut self, machine: &str, horizon_ns: Option<StampNs>) -> usize {
        let Some(h) = horizon_ns else {
            return 0;
        };
        self.discard_where(|e| e.machine == machine && e.stamp_ns <= h)
    }

    /// Discards every held event of `machine`; returns how many.
    pub fn discard_machine(&mut self, machine: &str) -> usize {
        self.discard_where(|e| e.machine == machine)
    }

    fn discard_where(&mut self, gone: impl Fn(&Event) -> bool) -> usize {
        let before = self.held.len();
        self.held.retain(|(_, e)| !gone(e));
        let n = before - self.held.len();
        self.discarded += n as u64;
        n
    }

    /// The held events, oldest first, emptied (published on takeover).
    pub fn take(&mut self) -> Vec<(String, Arc<Event>)> {
        self.held.drain(..).collect()
    }

    /// Events held now.
    pub fn len(&self) -> usize {
        self.held.len()
    }

    /// Whether nothing is held.
    pub fn is_empty(&self) -> bool {
        self.held.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ready(me: &str) -> Leadership {
        let mut l = Leadership::new(me);
        l.ready();
        l
    }

    #[test]
    fn the_lowest_live_member_claims_a_vacant_lead_and_the_holder_keeps_it() {
        let mut b = ready("b");
        b.token(Token::Member("a".into()), true);
        assert_eq!(b.decide(1), Change::None, "a is lower: a claims");
        b.token(Token::Leader("a".into(), 1), true);
        assert_eq!(b.decide(2), Change::None);
        assert_eq!(b.leader().as_deref(), Some("a"));
        // a dies: both its tokens go.
        b.token(Token::Leader("a".into(), 1), false);
        b.token(Token::Member("a".into()), false);
        assert_eq!(
            b.decide(3),
            Change::BecameLeader {
                previous: Some("a".into())
            }
        );
        assert_eq!(b.takeovers, 1);
        assert_eq!(b.claim(), Token::Leader("b".into(), 3));
        // a comes back: it is lower, but b keeps the lead (no preemption).
        b.token(Token::Member("a".into()), true);
        assert_eq!(b.decide(4), Change::None);
        assert!(b.leading());
        let mut a = ready("a");
        a.token(Token::Member("b".into()), true);
        a.token(Token::Leader("b".into(), 3), true);
        assert_eq!(a.decide(5), Change::None);
        assert!(!a.leading());
        assert_eq!(a.leader().as_deref(), Some("b"));
    }

    #[test]
    fn of_two_leaders_the_later_claim_keeps_the_lead() {
        // a led since 1, froze; b took over at 5; a comes back and sees b's claim.
        let mut a = ready("a");
        assert_eq!(a.decide(1), Change::BecameLeader { previous: None });
        assert_eq!(a.takeovers, 0, "a first claim is not a takeover");
        a.token(Token::Leader("b".into(), 5), true);
        assert_eq!(a.decide(6), Change::SteppedDown { to: "b".into() });
        let mut b = ready("b");
        assert!(matches!(b.decide(5), Change::BecameLeader { .. }));
        b.token(Token::Leader("a".into(), 1), true);
        assert_eq!(b.decide(6), Change::None, "b's claim is later: it keeps it");
        // Equal claims: the lower id keeps the lead.
        let mut c = ready("c");
        assert!(matches!(c.decide(7), Change::BecameLeader { .. }));
        c.token(Token::Leader("b".into(), 7), true);
        assert_eq!(c.decide(8), Change::SteppedDown { to: "b".into() });
        // A stale removal (an older claim of the same id) keeps the newer one.
        let mut d = ready("d");
        d.token(Token::Member("a".into()), true);
        d.token(Token::Leader("a".into(), 9), true);
        d.token(Token::Leader("a".into(), 2), false);
        assert_eq!(d.leader().as_deref(), Some("a"));
    }

    #[test]
    fn nobody_claims_before_the_first_view() {
        let mut a = Leadership::new("a");
        assert_eq!(a.decide(1), Change::None);
        a.ready();
        assert!(matches!(a.decide(2), Change::BecameLeader { .. }));
    }

    #[test]
    fn pending_events_are_bounded_and_released_when_seen() {
        let e = |stamp| {
            let line = include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/tests/golden/b8_decreasing.model_free.jsonl"
            ))
            .lines()
            .next()
            .unwrap_or_default();
            let mut ev: Event = serde_json::from_str(line).unwrap_or_else(|err| panic!("{err}"));
            ev.stamp_ns = stamp;
            Arc::new(ev)
        };
        let (e1, e2) = (e(1), e(2));
        let (i1, i2) = (event_id(&e1), event_id(&e2));
        assert_ne!(i1, i2);
        assert_eq!(i1, event_id(&e(1)), "ids are deterministic");
        let mut p = Pending::default();
        p.hold(i1.clone(), e1);
        p.hold(i2.clone(), e2);
        p.mark_seen(&i1);
        assert!(p.seen(&i1) && !p.seen(&i2));
        let left = p.take();
        assert_eq!(left.len(), 1);
        assert_eq!(left[0].0, i2);
        for k in 0..(MAX_PENDING + 5) {
            p.hold(format!("{k}"), e(k as i64));
        }
        assert_eq!(p.len(), MAX_PENDING);
        assert_eq!(p.dropped, 5);
        let j = event_json(&e(3), "abc", "d1");
        assert_eq!(j["event_id"], "abc");
        assert_eq!(j["published_by"], "d1");
    }
}
