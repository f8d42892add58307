//! The in-process flavour (`Local`): the same latest-value ports and doorbells between threads
//! of one process, each thread with its own node (what `stairdog profile --single-process` runs).
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use sd_runtime::{
    Flow, LatestPublisher, LatestSubscriber, Local, Received, Shell, Wake, open_node_as,
};
use shm_types::{
    GaitId, JointCommandV1, OperatorCommandV1, OperatorMode, ServiceId, Validity, Zeroed, topics,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

fn command(q0: f64) -> JointCommandV1 {
    let mut c = JointCommandV1::zeroed();
    c.validity = Validity::Valid.as_u8();
    c.gait = GaitId::Stand.as_u8();
    c.q_des_rad[0] = q0;
    c
}

fn operator(vx_m_s: f64) -> OperatorCommandV1 {
    let mut o = OperatorCommandV1::zeroed();
    o.mode = OperatorMode::Stand.as_u8();
    o.walk_gait = GaitId::Trot.as_u8();
    o.body_height_m = 0.25;
    o.vx_m_s = vx_m_s;
    o
}

/// A shell loop in one thread, triggered over `Local` by a publisher in another, answers each
/// joint command with an operator command of twice its q; every answer comes back.
#[test]
fn a_shell_thread_serves_over_the_local_flavour() {
    let prefix = format!("sdl_{}_", std::process::id() % 100_000);
    let stop = Arc::new(AtomicBool::new(false));
    let (p, flag) = (prefix.clone(), stop.clone());
    let server = std::thread::spawn(move || {
        let node = open_node_as::<Local>(&p, "server").expect("node");
        let mut shell =
            Shell::in_thread(ServiceId::Estimator, node, flag, Duration::from_millis(1))
                .expect("shell");
        let mut input = shell.subscriber(&topics::JOINT_COMMAND).expect("sub");
        let mut output = shell.publisher(&topics::OPERATOR_COMMAND).expect("pub");
        let trigger = shell.trigger(&topics::JOINT_COMMAND).expect("trigger");
        shell
            .run(&trigger, Duration::from_millis(20), |wake, stats| {
                if wake == Wake::Input
                    && let Some(c) = input.take(stats)
                {
                    output.publish(operator(2.0 * c.q_des_rad[0]))?;
                }
                Ok(Flow::Continue)
            })
            .expect("loop");
        shell.stats.cycles
    });
    let node = open_node_as::<Local>(&prefix, "client").expect("node");
    let mut echo: LatestSubscriber<OperatorCommandV1, Local> =
        LatestSubscriber::new(&node, &topics::OPERATOR_COMMAND).expect("sub");
    let mut publisher: LatestPublisher<JointCommandV1, Local> =
        LatestPublisher::new(&node, &topics::JOINT_COMMAND).expect("pub");
    for k in 1..=20 {
        let q = f64::from(k) * 0.01;
        let t0 = Instant::now();
        // Re-sent until answered (the server may not be subscribed yet); an answer to an
        // earlier re-send of the previous command may still come first.
        loop {
            publisher.publish(command(q)).expect("send");
            std::thread::sleep(Duration::from_millis(1));
            if let Received::New(c) = echo.receive()
                && (c.vx_m_s - 2.0 * q).abs() < 1e-12
            {
                break;
            }
            assert!(t0.elapsed() < Duration::from_secs(5), "no answer to {q}");
        }
    }
    stop.store(true, Ordering::SeqCst);
    let cycles = server.join().expect("server");
    assert!(cycles >= 20, "the loop stepped {cycles} times");
}
