//! Real iceoryx2 round trips through the latest-value ports, isolated by prefix.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use sd_runtime::{
    LatestPublisher, LatestSubscriber, Received, cleanup_domain, open_node, remove_domain_files,
    shm_files_of_prefix,
};
use shm_types::{GaitId, JointCommandV1, MessageRejectError, Validity, Zeroed, topics};

fn prefix(tag: &str) -> String {
    format!("sdt_{}_{}_", tag, std::process::id() % 100_000)
}

fn command(q0: f64) -> JointCommandV1 {
    let mut c = JointCommandV1::zeroed();
    c.validity = Validity::Valid.as_u8();
    c.gait = GaitId::Stand.as_u8();
    c.q_des_rad[0] = q0;
    c
}

#[test]
fn latest_value_semantics_validation_and_isolation() {
    let p = prefix("a");
    let other = prefix("b");
    {
        let node = open_node(&p, "pub").expect("node");
        let node_b = open_node(&other, "sub").expect("node b");
        let mut publisher = LatestPublisher::new(&node, &topics::JOINT_COMMAND).expect("publisher");
        let mut sub = LatestSubscriber::new(&node, &topics::JOINT_COMMAND).expect("subscriber");
        let mut foreign =
            LatestSubscriber::new(&node_b, &topics::JOINT_COMMAND).expect("foreign subscriber");
        assert!(matches!(sub.receive(), Received::Nothing));
        publisher.publish(command(0.1)).expect("send");
        publisher.publish(command(0.2)).expect("send");
        match sub.receive() {
            Received::New(c) => {
                assert_eq!(c.q_des_rad[0], 0.2, "only the newest sample is delivered");
                assert_eq!(c.header.seq, 2);
                assert!(c.header.t_publish_ns > 0);
            }
            other => panic!("expected a new sample, got {other:?}"),
        }
        assert!(
            matches!(sub.receive(), Received::Nothing),
            "no duplicate delivery"
        );
        let mut bad = command(0.3);
        bad.tau_ff_nm[2] = f64::NAN;
        publisher.publish(bad).expect("send");
        assert!(matches!(
            sub.receive(),
            Received::Rejected(MessageRejectError::NonFinite { field: "tau_ff_nm" })
        ));
        assert_eq!(sub.rejected, 1);
        assert_eq!(
            sub.latest().map(|c| c.q_des_rad[0]),
            Some(0.2),
            "a rejected sample never replaces a good one"
        );
        assert!(
            matches!(foreign.receive(), Received::Nothing),
            "another prefix must not see this run"
        );
    }
    let _ = cleanup_domain(&p);
    let _ = cleanup_domain(&other);
    assert!(remove_domain_files(&p).expect("remove") >= 1);
    let _ = remove_domain_files(&other);
    assert!(
        shm_files_of_prefix(&p).is_empty(),
        "shm files left: {:?}",
        shm_files_of_prefix(&p)
    );
}

/// Two publishers on one topic (a producer and an injected `nan:` fault, or a restarted
/// producer overlapping the old one): a bad sample is counted even when the other publisher's
/// good one is pending in the same receive.
#[test]
fn a_bad_sample_beside_a_good_one_is_still_counted() {
    let p = prefix("c");
    {
        let node = open_node(&p, "two").expect("node");
        let mut good = LatestPublisher::new(&node, &topics::JOINT_COMMAND).expect("publisher");
        let mut poison = LatestPublisher::new(&node, &topics::JOINT_COMMAND).expect("second");
        let mut sub = LatestSubscriber::new(&node, &topics::JOINT_COMMAND).expect("subscriber");
        let mut stats = sd_runtime::LoopStats::new(2_000_000);
        // The producer has been running (its seq is past the injected publisher's).
        for _ in 0..5 {
            good.publish(command(0.0)).expect("send");
            let _ = sub.take(&mut stats);
        }
        for (q_bad, q_good) in [(0.5, 0.1), (0.6, 0.2)] {
            let mut bad = command(q_bad);
            bad.q_des_rad[1] = f64::NAN;
            // Either order of the two pending samples.
            if q_good < 0.15 {
                poison.publish(bad).expect("send");
                good.publish(command(q_good)).expect("send");
            } else {
                good.publish(command(q_good)).expect("send");
                poison.publish(bad).expect("send");
            }
            let got = sub.take(&mut stats).map(|c| c.q_des_rad[0]);
            assert_eq!(got, Some(q_good), "the good sample is delivered");
        }
        assert_eq!(sub.rejected, 2);
        assert_eq!(stats.rejected_inputs, 2, "each bad sample is counted once");
    }
    let _ = cleanup_domain(&p);
    let _ = remove_domain_files(&p);
}
