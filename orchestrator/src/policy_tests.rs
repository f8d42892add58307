//! The decision core driven with fake time: `t(ms)` is an instant `ms` after a fixed origin.

use super::*;
use std::sync::OnceLock;

fn t(ms: u64) -> Instant {
    static ORIGIN: OnceLock<Instant> = OnceLock::new();
    *ORIGIN.get_or_init(Instant::now) + Duration::from_millis(ms)
}

fn policy(restart: RestartPolicy, on_loss: OnLoss) -> Policy {
    Policy {
        restart,
        max_restarts: 2,
        restart_window: Duration::from_secs(10),
        heartbeat_timeout: Duration::from_millis(500),
        ready_timeout: Duration::from_secs(5),
        chain_stall_timeout: None,
        on_loss,
        recover: Recover::Stand,
    }
}

/// A core with the given services, each started at t = 0 and running (first heartbeat at 10 ms).
fn running(policies: Vec<Policy>) -> Supervision {
    let n = policies.len();
    let mut s = Supervision::new(policies);
    for i in 0..n {
        assert!(s.on_event(t(0), svc(i, ServiceEvent::Started)).is_empty());
        assert!(s.on_event(t(10), hb(i, 1)).is_empty(), "first start: quiet");
    }
    s
}

fn svc(i: usize, e: ServiceEvent) -> Event {
    Event::Service(i, e)
}

fn hb(i: usize, seq: u64) -> Event {
    svc(i, ServiceEvent::Heartbeat { seq })
}

fn exited(i: usize, success: bool) -> Event {
    svc(
        i,
        ServiceEvent::Exited {
            success,
            how: if success {
                "exited with code 0".into()
            } else {
                "killed by signal SIGKILL".into()
            },
        },
    )
}

fn kinds(actions: &[Action]) -> Vec<String> {
    actions
        .iter()
        .map(|a| match a {
            Action::Restart(i) => format!("restart {i}"),
            Action::Kill(i) => format!("kill {i}"),
            Action::SafeStop { cause } => format!("safe_stop {cause}"),
            Action::ReleaseSafeStop => "release".into(),
            Action::Report(i, r) => format!("report {i}: {r}"),
        })
        .collect()
}

#[test]
fn a_failed_service_is_restarted_and_its_return_reported() {
    let mut s = running(vec![policy(RestartPolicy::OnFailure, OnLoss::Degrade)]);
    let a = kinds(&s.on_event(t(1000), exited(0, false)));
    assert_eq!(
        a,
        [
            "report 0: killed by signal SIGKILL: restart 1 of at most 2 in 10 s",
            "restart 0"
        ]
    );
    assert!(
        s.on_event(t(1001), svc(0, ServiceEvent::Started))
            .is_empty()
    );
    let a = kinds(&s.on_event(t(1250), hb(0, 1)));
    assert_eq!(
        a,
        ["report 0: back: first heartbeat of the new instance 250 ms after the loss"]
    );
    assert!(matches!(s.phase(0), Phase::Running { .. }));
    assert!(
        s.healthy() && !s.safe_stop_active(),
        "degrade: no safe stop"
    );
}

#[test]
fn restart_policies_decide_which_exits_are_restarted() {
    for (policy_kind, success, restarted) in [
        (RestartPolicy::Never, false, false),
        (RestartPolicy::Never, true, false),
        (RestartPolicy::OnFailure, false, true),
        (RestartPolicy::OnFailure, true, false),
        (RestartPolicy::Always, true, true),
        (RestartPolicy::Always, false, true),
    ] {
        let mut s = running(vec![policy(policy_kind, OnLoss::Degrade)]);
        let a = s.on_event(t(100), exited(0, success));
        assert_eq!(
            a.contains(&Action::Restart(0)),
            restarted,
            "{policy_kind:?} success {success}: {a:?}"
        );
        if !restarted {
            assert_eq!(s.phase(0), Phase::Stopped);
            assert!(kinds(&a)[0].contains("not restarted (restart = "), "{a:?}");
        }
    }
}

#[test]
fn a_silent_service_is_killed_after_its_heartbeat_timeout_then_restarted() {
    let mut s = running(vec![policy(RestartPolicy::OnFailure, OnLoss::SafeStop)]);
    // Heartbeats every 100 ms keep it alive.
    for k in 1..=5 {
        assert!(s.on_event(t(10 + 100 * k), hb(0, 1 + k)).is_empty());
        assert!(s.on_event(t(15 + 100 * k), Event::Tick).is_empty());
    }
    // A repeated sample is not a heartbeat: the silence counts from 510 ms.
    assert!(s.on_event(t(600), hb(0, 6)).is_empty());
    assert!(
        s.on_event(t(1010), Event::Tick).is_empty(),
        "500 ms: not yet"
    );
    let a = kinds(&s.on_event(t(1011), Event::Tick));
    assert_eq!(
        a,
        [
            "report 0: stalled: no heartbeat for 0.50 s: SIGKILL",
            "kill 0",
            "safe_stop 0"
        ]
    );
    assert!(s.safe_stop_active());
    // No second kill while waiting for the exit.
    assert!(s.on_event(t(1500), Event::Tick).is_empty());
    // SIGKILL of a stopped process: a failure, restarted; the safe stop holds until it is back.
    let a = kinds(&s.on_event(t(1520), exited(0, false)));
    assert_eq!(a.last().map(String::as_str), Some("restart 0"), "{a:?}");
    assert!(
        s.on_event(t(1521), svc(0, ServiceEvent::Started))
            .is_empty()
    );
    let a = kinds(&s.on_event(t(1800), hb(0, 1)));
    assert_eq!(
        a,
        [
            "report 0: back: first heartbeat of the new instance 789 ms after the loss",
            "release"
        ]
    );
}

#[test]
fn a_kill_for_a_stall_is_a_failure_even_if_the_process_exits_cleanly() {
    let mut s = running(vec![policy(RestartPolicy::OnFailure, OnLoss::Degrade)]);
    let a = kinds(&s.on_event(t(600), Event::Tick));
    assert_eq!(a.last().map(String::as_str), Some("kill 0"));
    let a = s.on_event(t(610), exited(0, true));
    assert!(a.contains(&Action::Restart(0)), "{a:?}");
}

#[test]
fn a_restart_without_a_first_heartbeat_is_killed_after_the_ready_timeout() {
    let mut s = running(vec![policy(RestartPolicy::OnFailure, OnLoss::Degrade)]);
    s.on_event(t(100), exited(0, false));
    s.on_event(t(100), svc(0, ServiceEvent::Started));
    // The heartbeat timeout does not apply before the first heartbeat: the ready timeout does.
    assert!(s.on_event(t(5100), Event::Tick).is_empty());
    let a = kinds(&s.on_event(t(5101), Event::Tick));
    assert_eq!(
        a,
        [
            "report 0: no first heartbeat 5.0 s after the start: SIGKILL",
            "kill 0"
        ]
    );
}

#[test]
fn an_exhausted_restart_budget_gives_up_with_a_latched_safe_stop() {
    let mut s = running(vec![
        policy(RestartPolicy::Always, OnLoss::Degrade),
        policy(RestartPolicy::OnFailure, OnLoss::Degrade),
    ]);
    // Two restarts within the window are allowed...
    for (k, at) in [(1, 1000), (2, 2000)] {
        let a = s.on_event(t(at), exited(0, false));
        assert!(a.contains(&Action::Restart(0)), "restart {k}: {a:?}");
        s.on_event(t(at + 1), svc(0, ServiceEvent::Started));
        s.on_event(t(at + 100), hb(0, 1));
    }
    // ...the third exit within 10 s is one too many, even for a degrade service.
    let a = kinds(&s.on_event(t(3000), exited(0, false)));
    assert_eq!(
        a,
        [
            "report 0: killed by signal SIGKILL: restart budget exhausted (2 restarts in 10 s): given up, safe stop",
            "safe_stop 0"
        ]
    );
    assert_eq!(s.phase(0), Phase::GaveUp);
    assert!(!s.healthy());
    // Latched: nothing releases it, and the given-up service is not started again.
    assert!(s.on_event(t(3100), hb(0, 9)).is_empty());
    assert!(s.on_event(t(59_900), hb(1, 2)).is_empty());
    assert!(s.on_event(t(60_000), Event::Tick).is_empty());
    assert!(s.safe_stop_active());
    // The other service is unaffected.
    assert!(matches!(s.phase(1), Phase::Running { .. }));
}

#[test]
fn the_restart_window_slides() {
    let mut s = running(vec![policy(RestartPolicy::Always, OnLoss::Degrade)]);
    for at in [0u64, 6_000, 12_000, 18_000, 24_000] {
        // Never more than 2 exits in any 10 s: every one is restarted.
        let a = s.on_event(t(1000 + at), exited(0, false));
        assert!(a.contains(&Action::Restart(0)), "at {at}: {a:?}");
        s.on_event(t(1001 + at), svc(0, ServiceEvent::Started));
        s.on_event(t(1100 + at), hb(0, 1));
    }
    assert!(s.healthy());
}

#[test]
fn a_start_failure_uses_up_the_budget_like_an_exit() {
    let mut s = running(vec![policy(RestartPolicy::Always, OnLoss::Degrade)]);
    let mut a = s.on_event(t(100), exited(0, false));
    let mut n = 0;
    while a.contains(&Action::Restart(0)) {
        n += 1;
        a = s.on_event(
            t(100 + n),
            svc(
                0,
                ServiceEvent::StartFailed {
                    why: "cannot start /x/estimator: No such file".into(),
                },
            ),
        );
    }
    assert_eq!(n, 2, "two restarts, then given up: {a:?}");
    assert!(kinds(&a)[0].starts_with("report 0: cannot start /x/estimator"));
    assert_eq!(s.phase(0), Phase::GaveUp);
}

#[test]
fn the_safe_stop_lasts_while_any_safe_stop_service_is_lost() {
    let mut s = running(vec![
        policy(RestartPolicy::OnFailure, OnLoss::SafeStop),
        policy(RestartPolicy::OnFailure, OnLoss::SafeStop),
        policy(RestartPolicy::OnFailure, OnLoss::Degrade),
    ]);
    let a = kinds(&s.on_event(t(100), exited(2, false)));
    assert!(
        !a.iter().any(|k| k.starts_with("safe_stop")),
        "degrade: {a:?}"
    );
    // The safe stop comes before the (slow) restart.
    let a = kinds(&s.on_event(t(200), exited(0, false)));
    assert_eq!(a[1..], ["safe_stop 0", "restart 0"], "{a:?}");
    // A second loss does not ask again.
    let a = kinds(&s.on_event(t(300), exited(1, false)));
    assert!(!a.iter().any(|k| k.starts_with("safe_stop")), "{a:?}");
    for i in 0..3 {
        s.on_event(t(400), svc(i, ServiceEvent::Started));
    }
    let a = kinds(&s.on_event(t(500), hb(0, 1)));
    assert!(
        !a.contains(&"release".to_string()),
        "service 1 still lost: {a:?}"
    );
    let a = kinds(&s.on_event(t(600), hb(1, 1)));
    assert_eq!(a.last().map(String::as_str), Some("release"));
    assert!(!s.safe_stop_active());
}

#[test]
fn a_service_not_restarted_with_safe_stop_keeps_the_robot_stopped() {
    let mut s = running(vec![policy(RestartPolicy::Never, OnLoss::SafeStop)]);
    let a = kinds(&s.on_event(t(100), exited(0, false)));
    assert_eq!(a.last().map(String::as_str), Some("safe_stop 0"));
    assert!(s.on_event(t(100_000), Event::Tick).is_empty());
    assert!(s.safe_stop_active());
    // Not a given-up restart budget: supervision itself is still healthy.
    assert!(s.healthy());
}

#[test]
fn events_of_unknown_services_and_late_exits_are_ignored() {
    let mut s = running(vec![policy(RestartPolicy::OnFailure, OnLoss::SafeStop)]);
    assert!(s.on_event(t(100), exited(7, false)).is_empty());
    s.on_event(t(100), exited(0, false));
    // A second exit report for the same (already handled) instance changes nothing.
    assert!(s.on_event(t(101), exited(0, false)).is_empty());
    assert_eq!(s.phase(0), Phase::Idle);
}

fn chained(timeout_ms: u64) -> Policy {
    Policy {
        chain_stall_timeout: Some(Duration::from_millis(timeout_ms)),
        // Long enough to stay out of the chain tests' way.
        heartbeat_timeout: Duration::from_secs(100),
        ..policy(RestartPolicy::OnFailure, OnLoss::SafeStop)
    }
}

fn chain(i: usize, input_tick: u64, output_tick: u64) -> Event {
    svc(
        i,
        ServiceEvent::ChainTicks {
            input_tick,
            output_tick,
        },
    )
}

#[test]
fn a_chain_service_stuck_behind_its_input_is_killed_after_its_chain_stall_timeout() {
    let mut s = running(vec![chained(100)]);
    // In step: input and output at the same tick, then the output one tick behind and moving.
    assert!(s.on_event(t(20), chain(0, 10, 10)).is_empty());
    for k in 0..30 {
        assert!(
            s.on_event(t(25 + 5 * k), chain(0, 12 + k, 11 + k))
                .is_empty()
        );
    }
    // Stuck at 50 from t = 300 ms while the input moves on.
    for k in 0..=20 {
        assert!(s.on_event(t(300 + 5 * k), chain(0, 51 + k, 50)).is_empty());
    }
    let a = kinds(&s.on_event(t(401), chain(0, 72, 50)));
    assert_eq!(
        a,
        [
            "report 0: stalled: its input is at tick 72, its output at tick 50 for 101 ms: SIGKILL",
            "kill 0",
            "safe_stop 0"
        ]
    );
    // Once: no second kill while waiting for the exit.
    assert!(s.on_event(t(450), chain(0, 80, 50)).is_empty());
    let a = kinds(&s.on_event(t(460), exited(0, false)));
    assert_eq!(a.last().map(String::as_str), Some("restart 0"), "{a:?}");
}

#[test]
fn a_chain_service_is_not_killed_when_its_input_stops_too_or_without_a_timeout() {
    // The upstream stalled: output == input, however long.
    let mut s = running(vec![chained(100)]);
    for k in 0..100 {
        assert!(s.on_event(t(20 + 5 * k), chain(0, 50, 50)).is_empty());
    }
    // Behind but moving every 50 ms (a slow step): the clock restarts each time.
    for k in 0..20 {
        assert!(
            s.on_event(t(600 + 50 * k), chain(0, 200, 100 + k))
                .is_empty()
        );
    }
    // No chain_stall_timeout (a lockstep run, or the deployment leaves it out): never.
    let mut s = running(vec![policy(RestartPolicy::OnFailure, OnLoss::SafeStop)]);
    for k in 0..100 {
        assert!(s.on_event(t(20 + 5 * k), chain(0, 100 + k, 50)).is_empty());
    }
}

#[test]
fn no_chain_stall_kill_while_a_service_is_lost_or_within_the_settle_time_of_its_return() {
    let mut s = running(vec![chained(100), chained(100)]);
    // Service 1 exits and is restarted; meanwhile service 0 waits behind its input.
    s.on_event(t(100), exited(1, false));
    s.on_event(t(101), svc(1, ServiceEvent::Started));
    for k in 0..60 {
        assert!(s.on_event(t(110 + 5 * k), chain(0, 60 + k, 50)).is_empty());
    }
    // Back at 500 ms: still no kill until CHAIN_SETTLE after it.
    let a = kinds(&s.on_event(t(500), hb(1, 1)));
    assert!(a[0].starts_with("report 1: back"), "{a:?}");
    let settle = CHAIN_SETTLE.as_millis() as u64;
    for k in 0..(settle / 10) {
        assert!(
            s.on_event(t(500 + 10 * k), chain(0, 200 + k, 50))
                .is_empty()
        );
    }
    let a = kinds(&s.on_event(t(500 + settle), chain(0, 999, 50)));
    assert_eq!(a.get(1).map(String::as_str), Some("kill 0"), "{a:?}");
}

#[test]
fn a_restarted_chain_service_starts_its_stall_clock_afresh() {
    let mut s = running(vec![chained(100)]);
    // Behind for 90 ms, then restarted (e.g. killed by the heartbeat timeout).
    for k in 0..10 {
        assert!(s.on_event(t(20 + 10 * k), chain(0, 60 + k, 50)).is_empty());
    }
    // Behind while starting: not judged (no heartbeat yet).
    s.on_event(t(111), exited(0, false));
    s.on_event(t(112), svc(0, ServiceEvent::Started));
    assert!(s.on_event(t(200), chain(0, 80, 50)).is_empty());
    s.on_event(t(300), hb(0, 1));
    // Settled again CHAIN_SETTLE after the return; the clock starts at the first behind reading.
    let back = 300 + CHAIN_SETTLE.as_millis() as u64;
    assert!(s.on_event(t(back), chain(0, 90, 50)).is_empty());
    assert!(s.on_event(t(back + 100), chain(0, 140, 50)).is_empty());
    let a = kinds(&s.on_event(t(back + 101), chain(0, 141, 50)));
    assert_eq!(a.get(1).map(String::as_str), Some("kill 0"), "{a:?}");
}

fn staying_down() -> Policy {
    Policy {
        recover: Recover::StayDown,
        ..policy(RestartPolicy::OnFailure, OnLoss::SafeStop)
    }
}

#[test]
fn a_stay_down_service_keeps_the_safe_stop_after_its_return_until_an_operator_command() {
    let mut s = running(vec![staying_down()]);
    let a = kinds(&s.on_event(t(1000), exited(0, false)));
    assert_eq!(a.len(), 4, "{a:?}");
    assert_eq!(a[1], "safe_stop 0", "{a:?}");
    assert_eq!(a[2], "restart 0", "{a:?}");
    assert!(
        a[3].contains("stays down until an operator command"),
        "{a:?}"
    );
    s.on_event(t(1001), svc(0, ServiceEvent::Started));
    let back = kinds(&s.on_event(t(1050), hb(0, 1)));
    assert_eq!(back.len(), 1, "back, but no release: {back:?}");
    assert!(back[0].contains("back"), "{back:?}");
    assert!(s.safe_stop_active());
    assert_eq!(s.held_down(), Some(0));
    // Time passing changes nothing.
    assert!(s.on_event(t(60_000), hb(0, 2)).is_empty());
    assert!(s.safe_stop_active());
    let a = kinds(&s.on_event(t(60_001), Event::OperatorCommand));
    assert_eq!(a.len(), 2, "{a:?}");
    assert!(a[0].contains("released"), "{a:?}");
    assert_eq!(a[1], "release");
    assert!(!s.safe_stop_active());
    assert_eq!(s.held_down(), None);
}

#[test]
fn an_operator_command_while_the_stay_down_service_is_still_lost_lets_it_stand_once_back() {
    let mut s = running(vec![staying_down()]);
    s.on_event(t(1000), exited(0, false));
    let a = kinds(&s.on_event(t(1010), Event::OperatorCommand));
    assert_eq!(a.len(), 1, "{a:?}");
    assert!(a[0].contains("released"), "{a:?}");
    // The loss itself still damps, and is not held again.
    assert!(s.safe_stop_active());
    assert_eq!(s.held_down(), None);
    s.on_event(t(1011), svc(0, ServiceEvent::Started));
    let back = kinds(&s.on_event(t(1050), hb(0, 1)));
    assert_eq!(back.last().map(String::as_str), Some("release"), "{back:?}");
    // A later loss is held again.
    let again = kinds(&s.on_event(t(5000), exited(0, false)));
    assert!(again.iter().any(|a| a.contains("stays down")), "{again:?}");
    assert_eq!(s.held_down(), Some(0));
}

#[test]
fn a_stand_service_releases_the_safe_stop_when_it_is_back_and_commands_change_nothing() {
    let mut s = running(vec![policy(RestartPolicy::OnFailure, OnLoss::SafeStop)]);
    s.on_event(t(1000), exited(0, false));
    s.on_event(t(1001), svc(0, ServiceEvent::Started));
    let a = kinds(&s.on_event(t(1050), hb(0, 1)));
    assert_eq!(a.last().map(String::as_str), Some("release"), "{a:?}");
    assert!(s.on_event(t(1060), Event::OperatorCommand).is_empty());
    assert_eq!(s.held_down(), None);
}
