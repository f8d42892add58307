//! `sd_publish_probe --prefix P TOPIC`: tries to publish one zeroed message on a command topic of
//! the run `P` (`joint_command`, `safety_command` or `can_tx`) and reports which step failed.
//! Exit 0: published; 3: the node could not be opened; 4: the topic could not be opened or
//! published. Used by tests/permissions.rs, run as another user, to show that only the stack's
//! own user can command the motors (docs/PERMISSIONS.md).

use anyhow::{Context, Result};
use iceoryx2::node::Node;
use iceoryx2::prelude::ZeroCopySend;
use sd_runtime::HasHeader;
use sd_runtime::{Ipc, LatestPublisher, open_node};
use shm_types::Zeroed;
use shm_types::topics::{self, Topic};

fn publish<T>(node: &Node<Ipc>, topic: &Topic<T>) -> Result<()>
where
    T: std::fmt::Debug + ZeroCopySend + Copy + HasHeader + Zeroed + 'static,
{
    let mut p = LatestPublisher::new(node, topic).context("opening the publisher")?;
    p.publish(T::zeroed()).context("publishing")?;
    println!("published");
    // A sample lives in its publisher's data segment: stay until the subscribers have read it.
    std::thread::sleep(std::time::Duration::from_millis(1500));
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (prefix, topic) = match args.as_slice() {
        [flag, prefix, topic] if flag == "--prefix" => (prefix.clone(), topic.clone()),
        _ => {
            eprintln!(
                "usage: sd_publish_probe --prefix PREFIX joint_command|safety_command|can_tx"
            );
            return std::process::ExitCode::from(2);
        }
    };
    let node = match open_node(&prefix, "publish_probe") {
        Ok(n) => n,
        Err(e) => {
            eprintln!("sd_publish_probe: node: {e}");
            return std::process::ExitCode::from(3);
        }
    };
    let r: Result<()> = match topic.as_str() {
        "joint_command" => publish(&node, &topics::JOINT_COMMAND),
        "safety_command" => publish(&node, &topics::SAFETY_COMMAND),
        "can_tx" => publish(&node, &topics::SIM_CAN_TX),
        other => Err(anyhow::anyhow!("unknown topic {other}")),
    };
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sd_publish_probe: {topic}: {e:#}");
            std::process::ExitCode::from(4)
        }
    }
}
