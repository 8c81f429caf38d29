use super::*;
use crate::config::Config;
use crate::sim::vehicle::{options_from_config, Severity, Vehicle};

fn flying() -> (Vehicle, Snapshot) {
    let cfg = Config::default();
    let mut v = Vehicle::new_airborne(&cfg, options_from_config(&cfg), 10.0).unwrap();
    for _ in 0..10 {
        v.step();
    }
    v.events.clear();
    let s = v.snapshot();
    (v, s)
}

fn later(s: &Snapshot) -> Snapshot {
    let mut n = s.clone();
    n.tick += 1;
    n.time_s += 0.001;
    n
}

fn event(text: &str) -> Event {
    Event {
        severity: Severity::Info,
        text: text.into(),
        reached: None,
    }
}

#[test]
fn a_steady_hover_keeps_every_promise() {
    let (mut v, _) = flying();
    let mut m = Monitor::default();
    for _ in 0..2000 {
        v.step();
        let ev = std::mem::take(&mut v.events);
        m.tick(&v.snapshot(), &ev);
    }
    assert!(m.violations().is_empty(), "{:?}", m.violations());
}

#[test]
fn each_broken_promise_is_named() {
    let (_, s) = flying();
    let broke = |f: &dyn Fn(&mut Monitor, &Snapshot) -> Snapshot, evs: &[Event]| {
        let mut m = Monitor::default();
        m.tick(&s, &[]);
        let n = f(&mut m, &s);
        m.tick(&n, evs);
        m.take_violations()
            .into_iter()
            .map(|v| v.invariant)
            .collect::<Vec<_>>()
    };
    // numbers
    let v = broke(
        &|_, s| {
            let mut n = later(s);
            n.truth.state.vel[1] = f64::NAN;
            n
        },
        &[],
    );
    assert_eq!(v, vec![Invariant::Numbers]);
    // a disarm in the air, unexplained; then forced, explained
    let v = broke(
        &|_, s| {
            let mut n = later(s);
            n.armed = false;
            n
        },
        &[event("Disarmed")],
    );
    assert_eq!(v, vec![Invariant::Disarm]);
    let v = broke(
        &|m, s| {
            let slot = m.command(CommandKind::of(&Command::Disarm { force: true }));
            m.answer(slot, s.time_s, Answer::Accepted);
            let mut n = later(s);
            n.armed = false;
            n
        },
        &[event("Disarmed in the air (forced)")],
    );
    assert!(v.is_empty(), "{v:?}");
    // a mode left with no command and no announcement
    let v = broke(
        &|_, s| {
            let mut n = later(s);
            n.mode = FlightMode::Land;
            n
        },
        &[],
    );
    assert!(v.contains(&Invariant::Modes), "{v:?}");
    // the same text twice within a second
    let v = broke(&|_, s| later(s), &[event("Low"), event("Low")]);
    assert_eq!(v, vec![Invariant::Messages]);
    // refusals need a reason, answers come once
    let v = broke(
        &|m, s| {
            let slot = m.command(CommandKind::default());
            m.answer(slot, s.time_s, Answer::Refused(" ".into()));
            later(s)
        },
        &[],
    );
    assert_eq!(v, vec![Invariant::Commands]);
    let v = broke(
        &|m, s| {
            m.command(CommandKind::default());
            later(s)
        },
        &[],
    );
    assert_eq!(v, vec![Invariant::Commands], "an unanswered command");
    // below the ground while armed, no crash
    let v = broke(
        &|_, s| {
            let mut n = later(s);
            n.truth.state.pos[2] = -0.5;
            n
        },
        &[],
    );
    assert!(v.contains(&Invariant::Ground), "{v:?}");
}

#[test]
fn the_fence_allows_a_braking_distance_from_the_crossing_and_no_more() {
    let (_, s) = flying();
    let mut s = s;
    s.fence.max_ver_m = 10.5;
    s.fence.action = FenceAction::Hold;
    s.truth.state.pos[2] = 10.0;
    s.truth.state.vel = [0.0, 0.0, 1.0];
    let mut m = Monitor::default();
    m.tick(&s, &[]);
    // crosses at 1 m/s: allowed 2 + 1 + 1/(2a) above the ceiling
    let mut n = later(&s);
    n.truth.state.pos[2] = 10.6;
    m.tick(&n, &[]);
    n = later(&n);
    n.truth.state.pos[2] = 13.0;
    m.tick(&n, &[]);
    assert!(m.violations().is_empty(), "{:?}", m.violations());
    n = later(&n);
    n.truth.state.pos[2] = 30.0;
    m.tick(&n, &[]);
    assert_eq!(m.violations()[0].invariant, Invariant::Fence);
    // with GF_ACTION warn the fence promises nothing
    let mut m = Monitor::default();
    s.fence.action = FenceAction::Warn;
    m.tick(&s, &[]);
    n.fence.action = FenceAction::Warn;
    m.tick(&n, &[]);
    assert!(m.violations().is_empty());
}
