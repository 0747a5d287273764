//! Unit tests of the daemon core, and the test core other files' tests build on.

use super::*;
use crate::config::Overrides;

/// A core on the embedded configuration (the bundled demo machine), persisting.
pub(crate) fn core() -> Core {
    let cfg = DaemonConfig::embedded(&Overrides::default()).unwrap();
    let predictors = super::super::check::validate(&cfg).unwrap();
    Core::new(CoreSetup {
        monitor: Monitor::new(cfg.monitor.clone(), predictors),
        state_report: serde_json::json!({"state_restored": false}),
        counters: Arc::default(),
        fleet: FleetView::new(&cfg),
        record_inputs: false,
        record_events: false,
        persist: true,
        alarms: AlarmBook::new(&cfg.alarms),
        cfg,
    })
}

pub(crate) const WALL: StampNs = 1_800_000_000_000_000_000;

pub(crate) fn at(t0: Instant, s: f64) -> Now {
    Now {
        wall_ns: WALL + (s * 1e9) as i64,
        mono: t0 + std::time::Duration::from_secs_f64(s),
    }
}

fn logs(c: &mut Core) -> Vec<Log> {
    c.outputs()
        .filter_map(|o| match o {
            Output::Log(l) => Some(l),
            _ => None,
        })
        .collect()
}

fn machine(c: &Core) -> String {
    c.cfg().machine_ids()[0].clone()
}

#[test]
fn stamps_far_ahead_or_before_1970_are_refused_with_their_key() {
    let wall = WALL;
    let tol = 300_000_000_000;
    assert_eq!(stamp_problem(wall, wall, tol), None);
    assert_eq!(stamp_problem(wall + tol, wall, tol), None);
    assert_eq!(stamp_problem(0, wall, tol), None, "history is fine");
    let reason = |s| stamp_problem(s, wall, tol).unwrap().0;
    assert_eq!(reason(wall + tol + 1), RejectReason::FutureStamp);
    assert_eq!(reason(i64::MAX), RejectReason::FutureStamp);
    assert_eq!(reason(-1), RejectReason::BadStamp);
}

#[test]
fn a_future_sample_is_counted_by_reason_and_never_moves_the_clock() {
    let mut c = core();
    let t0 = Instant::now();
    let m = machine(&c);
    let s = Sample::Vector(crate::sample::Vector1X {
        stamp_ns: WALL + 3_600_000_000_000,
        machine: m.clone(),
        probe: "B8X".into(),
        speed_rpm: 3000.0,
        amplitude_um_pp: 40.0,
        phase_lag_deg: 120.0,
    });
    assert!(c.input(Inbound::Samples(vec![s]), at(t0, 0.0)));
    assert_eq!(c.now_ns(at(t0, 1.0)), None, "the clock did not move");
    assert_eq!(
        c.monitor().counters().rejected_by_reason[&RejectReason::FutureStamp],
        1
    );
    assert!(logs(&mut c).iter().any(|l| matches!(
        l,
        Log::Rejected {
            reason: RejectReason::FutureStamp,
            ..
        }
    )));
}

#[test]
fn acks_are_rate_limited_per_machine_and_refused_for_unwatched_machines() {
    let mut c = core();
    let t0 = Instant::now();
    let m = machine(&c);
    let ack = |m: &str| Inbound::Ack {
        machine: m.to_string(),
        stamp_ns: Some(WALL),
        by: Some("op".into()),
        comment: None,
    };
    for _ in 0..20 {
        c.input(ack(&m), at(t0, 0.0));
    }
    let n = limits::ACK_BURST as u64;
    let g = |a: &std::sync::atomic::AtomicU64| a.load(std::sync::atomic::Ordering::Relaxed);
    assert_eq!(g(&c.counters.acks_rate_limited), 20 - n);
    // The bucket refills in (injected) time.
    c.input(ack(&m), at(t0, limits::ACK_REFILL.as_secs_f64() * 1.5));
    assert_eq!(g(&c.counters.acks_rate_limited), 20 - n);
    c.input(ack("nobody"), at(t0, 2.0));
    assert_eq!(g(&c.counters.acks_refused), 1);
    let l = logs(&mut c);
    assert_eq!(
        l.iter()
            .filter(|l| matches!(l, Log::Acknowledged { .. }))
            .count() as u64,
        n + 1
    );
    assert!(l.iter().any(|l| matches!(l, Log::AckUnwatched { .. })));
}

#[test]
fn rejection_logs_are_rate_limited_per_machine_and_say_what_they_dropped() {
    let mut c = core();
    let t0 = Instant::now();
    let rej = |m: &str| {
        Inbound::Rejected(Rejection {
            stamp_ns: Some(WALL),
            machine: Some(m.to_string()),
            probe: Some("p".into()),
            reason: RejectReason::Malformed,
            detail: "not JSON".into(),
        })
    };
    let per = limits::LOG_LINES_PER_WINDOW as usize;
    for _ in 0..per + 7 {
        c.input(rej("x"), at(t0, 0.0));
    }
    c.input(rej("y"), at(t0, 0.0));
    let rejected = |l: &Vec<Log>| {
        l.iter()
            .filter(|l| matches!(l, Log::Rejected { .. }))
            .count()
    };
    assert_eq!(rejected(&logs(&mut c)), per + 1, "a window per machine");
    let g = c
        .counters
        .log_lines_suppressed
        .load(std::sync::atomic::Ordering::Relaxed);
    assert_eq!(g, 7);
    c.input(rej("x"), at(t0, limits::LOG_WINDOW.as_secs_f64()));
    let l = logs(&mut c);
    assert!(matches!(
        l[..],
        [Log::Rejected {
            suppressed_before: 7,
            ..
        }]
    ));
    // Every rejection reached the Monitor, logged or not.
    assert_eq!(c.monitor().counters().rejected as usize, per + 9);
}

#[test]
fn the_clock_between_samples_runs_in_monotonic_time() {
    let mut c = core();
    let t0 = Instant::now();
    let m = machine(&c);
    let stamp = WALL - 86_400_000_000_000; // a day old: history is fine
    let s = Sample::Oil(crate::sample::OilState {
        stamp_ns: stamp,
        machine: m,
        bearing: "B8".into(),
        inlet_temperature_c: 45.0,
        flow_l_min: f64::NAN,
    });
    c.input(Inbound::Samples(vec![s]), at(t0, 0.0));
    assert_eq!(c.now_ns(at(t0, 2.0)), Some(stamp + 2_000_000_000));
    let out: Vec<_> = c.outputs().collect();
    assert!(
        !out.iter().any(|o| matches!(o, Output::Save(_))),
        "no level change, no immediate save"
    );
    c.snapshot_due();
    assert!(c.outputs().any(|o| matches!(o, Output::Save(_))));
    c.snapshot_due();
    assert_eq!(c.outputs().count(), 0, "nothing changed since");
}

#[test]
fn a_closed_core_takes_no_input_and_says_its_last_status() {
    let mut c = core();
    c.close();
    let out: Vec<_> = c.outputs().collect();
    assert!(matches!(out[0], Output::Out(Outbound::Status(_))));
    assert!(matches!(out[1], Output::Save(_)));
    assert!(!c.input(Inbound::Samples(vec![]), at(Instant::now(), 0.0)));
}
