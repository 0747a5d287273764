//! The pure state machine: shelving with expiry, out of service, suppression by the
//! machine state, acknowledgements, the journal and the summary, the state read back.

use super::*;
use crate::monitor::event::EventKind;

const S: i64 = 1_000_000_000;
const T0: i64 = 1_772_345_600 * S;

fn at(s: i64) -> At {
    At {
        stamp_ns: T0 + s * S,
        wall_ns: T0 + s * S + 5,
    }
}

fn settings() -> AlarmSettings {
    AlarmSettings {
        max_shelve_s: 4.0 * 3600.0,
        journal_max_entries: 1000,
        journal_max_bytes: 1 << 20,
    }
}

/// A level event of tg1 (spiral) from `prev` to `level` at `s`, on B8X and B8Y.
fn level_event(s: i64, prev: Level, level: Level) -> Event {
    let mut e = bare_event("tg1", level);
    e.stamp_ns = T0 + s * S;
    e.previous_level = prev;
    e.probes = vec!["B8X".into(), "B8Y".into()];
    e.message = format!("Increasing spiral on tg1: {}.", level.as_str());
    e.details.reason = EventReason::Level;
    e
}

fn data_quality(s: i64, probe: &str) -> Event {
    let mut e = bare_event("tg1", Level::Alarm);
    e.stamp_ns = T0 + s * S;
    e.kind = EventKind::DataQuality;
    e.probes = vec![probe.into()];
    e.details = EventDetails::reason(EventReason::StaleProbe);
    e
}

fn shelve(for_s: f64) -> Request {
    Request::Shelve {
        for_s,
        operator: "alice".into(),
        reason: "probe cable work".into(),
    }
}

/// tg1's alarm shelved for an hour by alice at 10 s: the journal entry and any event
/// it announces.
fn shelve_an_hour(b: &mut AlarmBook) -> (Entry, Option<Event>) {
    b.command(
        "tg1",
        shelve(3600.0),
        &probes(),
        Level::Alarm,
        false,
        at(10),
    )
    .unwrap()
}

fn actions(b: &AlarmBook) -> Vec<&'static str> {
    b.journal()
        .query(None, None, 1000)
        .iter()
        .map(|e| e.action.as_str())
        .collect()
}

fn probes() -> Vec<String> {
    vec!["B8X".into(), "B8Y".into()]
}

#[test]
fn a_shelved_alarm_is_recorded_not_annunciated_and_announced_again_at_expiry() {
    let mut b = AlarmBook::new(&settings());
    b.learn_state("tg1", RunState::AtSpeed);
    let mut e = level_event(0, Level::Warning, Level::Alarm);
    b.observe(&mut e, at(0));
    assert_eq!(e.annunciation, None, "annunciated");
    let (j, again) = shelve_an_hour(&mut b);
    assert_eq!(j.action, Action::Shelved);
    assert_eq!(j.until_ns, Some(T0 + 3610 * S));
    assert!(again.is_none());
    // While shelved: the alarm's events are marked, data quality is not.
    let mut e = level_event(600, Level::Alarm, Level::Alarm);
    e.details.reason = EventReason::Diagnosis;
    b.observe(&mut e, at(600));
    assert_eq!(e.annunciation, Some(Annunciation::Shelved));
    let mut dq = data_quality(610, "B8X");
    b.observe(&mut dq, at(610));
    assert_eq!(dq.annunciation, None);
    let s = b.summary("tg1", Level::Alarm, false);
    assert_eq!(s.annunciation, Some(Annunciation::Shelved));
    assert!(s.active && s.unacknowledged);
    // Not due yet; then due: the shelf ends and the alarm is announced again.
    assert!(
        b.expire(at(3609), |_| Some((Level::Alarm, false)))
            .is_empty()
    );
    let again = b.expire(at(3700), |_| Some((Level::Alarm, false)));
    assert_eq!(again.len(), 1);
    let r = &again[0];
    assert_eq!(r.reason(), EventReason::Reannounced);
    assert_eq!((r.level, r.previous_level), (Level::Alarm, Level::Alarm));
    assert_eq!(r.stamp_ns, T0 + 3700 * S);
    assert_eq!(r.annunciation, None);
    assert!(r.message.contains("the shelf expired"), "{}", r.message);
    assert!(
        r.message.contains("Increasing spiral on tg1"),
        "{}",
        r.message
    );
    assert_eq!(b.summary("tg1", Level::Alarm, false).shelved, None);
    assert_eq!(
        actions(&b),
        ["level", "shelved", "shelf_expired", "reannounced"]
    );
    // A shelf that runs out after the alarm cleared announces nothing.
    b.command(
        "tg1",
        shelve(60.0),
        &probes(),
        Level::Normal,
        false,
        at(4000),
    )
    .unwrap();
    assert!(
        b.expire(at(4100), |_| Some((Level::Normal, false)))
            .is_empty()
    );
}

#[test]
fn shelving_longer_than_allowed_or_unshelving_an_unshelved_machine_is_refused() {
    let mut b = AlarmBook::new(&settings());
    let why = b
        .command(
            "tg1",
            shelve(5.0 * 3600.0),
            &probes(),
            Level::Alarm,
            false,
            at(0),
        )
        .unwrap_err();
    assert_eq!(
        why,
        "shelving tg1 for 5 h is longer than the longest shelf allowed, 4 h ([alarms] max_shelve_h)."
    );
    let why = b
        .command(
            "tg1",
            Request::Unshelve {
                operator: "bob".into(),
                reason: None,
            },
            &probes(),
            Level::Alarm,
            false,
            at(1),
        )
        .unwrap_err();
    assert_eq!(why, "tg1 is not shelved.");
    let j = b.journal().query(None, None, 10);
    assert_eq!(j.len(), 2);
    assert_eq!(j[0].action, Action::Refused);
    assert_eq!(j[0].requested.as_deref(), Some("shelve"));
    assert_eq!(j[0].operator, "alice");
    assert!(j[0].refusal.as_deref().unwrap().contains("longest shelf"));
}

#[test]
fn out_of_service_holds_back_the_machine_or_what_rests_on_a_probe() {
    let mut b = AlarmBook::new(&settings());
    let oos = |probe: Option<&str>| Request::OutOfService {
        probe: probe.map(str::to_string),
        operator: "bob".into(),
        reason: "bearing inspection".into(),
    };
    let ins = |probe: Option<&str>| Request::InService {
        probe: probe.map(str::to_string),
        operator: "bob".into(),
        reason: None,
    };
    // One probe: its data-quality events are held back, the spiral on both is not.
    b.command(
        "tg1",
        oos(Some("B8X")),
        &probes(),
        Level::Normal,
        false,
        at(0),
    )
    .unwrap();
    let mut dq = data_quality(5, "B8X");
    b.observe(&mut dq, at(5));
    assert_eq!(dq.annunciation, Some(Annunciation::OutOfService));
    let mut e = level_event(10, Level::Watch, Level::Warning);
    b.observe(&mut e, at(10));
    assert_eq!(e.annunciation, None);
    let why = b
        .command(
            "tg1",
            oos(Some("B9X")),
            &probes(),
            Level::Normal,
            false,
            at(11),
        )
        .unwrap_err();
    assert_eq!(why, "\"B9X\" is not a probe of tg1 (its probes: B8X, B8Y).");
    // The whole machine: everything is held back, and a return to service announces
    // the still-active alarm again.
    b.command("tg1", oos(None), &probes(), Level::Warning, false, at(20))
        .unwrap();
    assert!(
        b.command("tg1", oos(None), &probes(), Level::Warning, false, at(21))
            .unwrap_err()
            .starts_with("tg1 is already out of service (since ")
    );
    let mut e = level_event(30, Level::Warning, Level::Alarm);
    b.observe(&mut e, at(30));
    assert_eq!(e.annunciation, Some(Annunciation::OutOfService));
    let s = b.summary("tg1", Level::Alarm, false);
    assert_eq!(s.annunciation, Some(Annunciation::OutOfService));
    assert_eq!(s.probes_out_of_service.len(), 1);
    let (j, again) = b
        .command("tg1", ins(None), &probes(), Level::Alarm, false, at(40))
        .unwrap();
    assert_eq!(j.action, Action::InService);
    let again = again.expect("re-announced");
    assert_eq!(again.level, Level::Alarm);
    assert!(again.message.contains("returned to service by bob"));
    let (_, again) = b
        .command(
            "tg1",
            ins(Some("B8X")),
            &probes(),
            Level::Alarm,
            false,
            at(50),
        )
        .unwrap();
    assert!(
        again.is_none(),
        "the alarm rested on both probes: never held back"
    );
    assert_eq!(
        b.command(
            "tg1",
            ins(Some("B8X")),
            &probes(),
            Level::Alarm,
            false,
            at(51)
        )
        .unwrap_err(),
        "probe B8X of tg1 is not out of service."
    );
}

#[test]
fn a_coast_down_suppresses_the_alarm_and_its_end_announces_it_again() {
    let mut b = AlarmBook::new(&settings());
    b.learn_state("tg1", RunState::AtSpeed);
    let mut e = level_event(0, Level::Warning, Level::Alarm);
    b.observe(&mut e, at(0));
    assert!(
        b.machine_state("tg1", RunState::AtSpeed, Level::Alarm, false, at(1))
            .is_none()
    );
    assert!(
        b.machine_state("tg1", RunState::CoastDown, Level::Alarm, false, at(100))
            .is_none()
    );
    assert_eq!(
        b.summary("tg1", Level::Alarm, false).suppressed,
        Some(RunState::CoastDown)
    );
    let mut e = level_event(200, Level::Alarm, Level::Alarm);
    e.details.reason = EventReason::Diagnosis;
    b.observe(&mut e, at(200));
    assert_eq!(e.annunciation, Some(Annunciation::Suppressed));
    // Slow roll, then a run-up: still suppressed, nothing journaled in between.
    for s in [RunState::SlowRoll, RunState::RunUp] {
        assert!(
            b.machine_state("tg1", s, Level::Alarm, false, at(300))
                .is_none()
        );
    }
    let again = b
        .machine_state("tg1", RunState::AtSpeed, Level::Alarm, true, at(400))
        .expect("the alarm is still active");
    assert_eq!(again.reason(), EventReason::Reannounced);
    assert!(again.spiral().unwrap().acknowledged);
    assert!(
        again
            .message
            .contains("no longer suppressed: machine state at_speed")
    );
    assert_eq!(
        actions(&b),
        ["level", "suppressed", "unsuppressed", "reannounced"]
    );
    let j = b.journal().query(None, None, 10);
    assert_eq!(j[1].machine_state, Some(RunState::CoastDown));
    // A watch is not an active alarm: its end of suppression announces nothing.
    b.machine_state("tg1", RunState::CoastDown, Level::Watch, false, at(500));
    assert!(
        b.machine_state("tg1", RunState::AtSpeed, Level::Watch, false, at(600))
            .is_none()
    );
}

#[test]
fn acknowledgements_carry_operator_and_comment_into_the_journal_and_summary() {
    let mut b = AlarmBook::new(&settings());
    let j = b.acknowledged(
        "tg1",
        "carol",
        Some("oil temperature raised"),
        Level::Alarm,
        at(5),
    );
    assert_eq!(j.action, Action::Acknowledged);
    assert_eq!(j.comment.as_deref(), Some("oil temperature raised"));
    let s = b.summary("tg1", Level::Alarm, true);
    assert!(s.active && !s.unacknowledged);
    let a = s.last_acknowledgement.as_ref().unwrap();
    assert_eq!((a.operator.as_str(), a.stamp_ns), ("carol", T0 + 5 * S));
    assert!(
        s.sentence().contains("last acknowledged"),
        "{}",
        s.sentence()
    );
    let mut c = Counts::default();
    c.add(&s);
    c.add(&b.summary("tg2", Level::Normal, false));
    assert_eq!((c.active, c.unacknowledged, c.shelved), (1, 0, 0));
}

#[test]
fn the_state_and_the_journal_read_back_after_a_restart() {
    let mut b = AlarmBook::new(&settings());
    let mut journal = String::new();
    let mut state = String::new();
    let mut write = |b: &mut AlarmBook| {
        if let Some(p) = b.take_persist() {
            match p.journal {
                Some(JournalWrite::Append(s)) => journal.push_str(&s),
                Some(JournalWrite::Rewrite(s)) => journal = s,
                None => {}
            }
            if let Some(s) = p.state {
                state = s;
            }
        }
    };
    let mut e = level_event(0, Level::Warning, Level::Alarm);
    b.observe(&mut e, at(0));
    shelve_an_hour(&mut b);
    write(&mut b);
    b.command(
        "tg1",
        Request::OutOfService {
            probe: Some("B8Y".into()),
            operator: "dan".into(),
            reason: "noisy".into(),
        },
        &probes(),
        Level::Alarm,
        false,
        at(20),
    )
    .unwrap();
    write(&mut b);
    assert!(b.take_persist().is_none(), "nothing new");
    let (mut r, report) = AlarmBook::restore(&settings(), Some(&journal), Some(&state));
    assert_eq!(report.journal.kept, 3);
    assert_eq!((report.state_error, report.machines), (None, 1));
    assert_eq!(
        r.journal().query(None, None, 10),
        b.journal().query(None, None, 10)
    );
    let s = r.summary("tg1", Level::Alarm, false);
    assert_eq!(s.shelved.as_ref().map(|s| s.until_ns), Some(T0 + 3610 * S));
    assert!(s.probes_out_of_service.contains_key("B8Y"));
    // The restored shelf still expires, and the kept level event is announced.
    let again = r.expire(at(4000), |_| Some((Level::Alarm, false)));
    assert!(
        again[0]
            .message
            .contains("Increasing spiral on tg1: alarm.")
    );
    // A damaged state file is ignored, said in one sentence.
    let (_, report) = AlarmBook::restore(
        &settings(),
        None,
        Some("{\"version\": 7, \"machines\": {}}"),
    );
    assert_eq!(
        report.state_error.as_deref(),
        Some("the alarm state has format version 7, this build reads 1.")
    );
}
