//! Who may command the motors: the shared-memory resources of the command topics
//! (`JointCommand`, `SafetyCommand`, the CAN request batches `sim/can_tx`) are the stack user's
//! alone. A publisher run as another user (`nobody`, via `setpriv`) cannot publish on them, while
//! the same probe run as the stack's user can (so the probe itself is known to work).
//! docs/PERMISSIONS.md describes what iceoryx2 0.10 does and what is left.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use sd_runtime::{LatestSubscriber, Received, open_node, remove_domain_files};
use shm_types::topics;
use stairdog::{target_bin, unique_prefix};
use std::os::unix::fs::PermissionsExt;
use std::process::{Command, Output};

const COMMAND_TOPICS: [&str; 3] = ["joint_command", "safety_command", "can_tx"];

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
        .unwrap_or(false)
}

/// The probe copied into a world-readable directory (the target dir may not be).
fn probe_copy(dir: &std::path::Path) -> std::path::PathBuf {
    let src = target_bin("sd_publish_probe").unwrap();
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    let dst = dir.join("sd_publish_probe");
    std::fs::copy(&src, &dst).unwrap();
    std::fs::set_permissions(&dst, std::fs::Permissions::from_mode(0o755)).unwrap();
    dst
}

/// The probe run as `nobody`.
fn probe_as_nobody(bin: &std::path::Path, prefix: &str, topic: &str) -> Output {
    Command::new("setpriv")
        .args(["--reuid=65534", "--regid=65534", "--clear-groups", "--"])
        .arg(bin)
        .args(["--prefix", prefix, topic])
        .output()
        .unwrap()
}

/// Every file of the run in /dev/shm and iceoryx2's folders, with its mode.
fn files_with_modes(prefix: &str) -> Vec<(String, u32)> {
    let mut v = Vec::new();
    let root = sd_runtime::iceoryx2_root_dir();
    for dir in [
        "/dev/shm".to_string(),
        root.to_string(),
        format!("{root}/services"),
        format!("{root}/nodes"),
    ] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with(prefix)
                && let Ok(md) = e.metadata()
            {
                v.push((format!("{dir}/{name}"), md.permissions().mode() & 0o777));
            }
        }
    }
    v.sort();
    v
}

/// Removes the run's files however the test ends.
struct DomainFiles(String);

impl Drop for DomainFiles {
    fn drop(&mut self) {
        let _ = remove_domain_files(&self.0);
    }
}

#[test]
fn another_user_cannot_publish_motor_commands() {
    if !is_root() {
        // Switching to another user needs root (the CI runs as root).
        eprintln!("SKIPPED: not root, cannot run the probe as another user");
        return;
    }
    let prefix = unique_prefix("perm");
    let _cleanup = DomainFiles(prefix.clone());
    let tmp = tempfile::TempDir::new().unwrap();
    let bin = probe_copy(tmp.path());
    {
        // The stack's side: the command topics exist, as the driver and the sim open them.
        let node = open_node(&prefix, "perm_test").unwrap();
        let mut joint = LatestSubscriber::new(&node, &topics::JOINT_COMMAND).unwrap();
        let mut safety = LatestSubscriber::new(&node, &topics::SAFETY_COMMAND).unwrap();
        let mut can_tx = LatestSubscriber::new(&node, &topics::SIM_CAN_TX).unwrap();
        let mut arrived = |topic: &str| match topic {
            "joint_command" => !matches!(joint.receive(), Received::Nothing),
            "safety_command" => !matches!(safety.receive(), Received::Nothing),
            _ => !matches!(can_tx.receive(), Received::Nothing),
        };

        for topic in COMMAND_TOPICS {
            // Another user: refused, by the probe itself (exit 3 node, 4 topic), not by exec.
            let out = probe_as_nobody(&bin, &prefix, topic);
            let code = out.status.code();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(
                code == Some(3) || code == Some(4),
                "{topic} as nobody: exit {code:?}\n{stderr}"
            );
            eprintln!("as nobody, {topic}: exit {code:?}: {}", stderr.trim());
            assert!(!arrived(topic), "{topic}: a message of nobody arrived");

            // The stack's user: the same probe publishes and the subscriber gets it (while the
            // probe still runs: a sample lives in its publisher's segment).
            let child = Command::new(&bin)
                .args(["--prefix", &prefix, topic])
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap();
            let t0 = std::time::Instant::now();
            let mut got = false;
            while !got && t0.elapsed() < std::time::Duration::from_secs(5) {
                got = arrived(topic);
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            let out = child.wait_with_output().unwrap();
            assert!(
                out.status.success(),
                "{topic} as the owner: {:?}\n{}",
                out.status,
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(got, "{topic}: the owner's message did not arrive");
        }

        // No file of the run is writable by group or others, but iceoryx2's node registry
        // (`*global_mgmt`, 0666 by design: docs/PERMISSIONS.md).
        let files = files_with_modes(&prefix);
        assert!(files.len() > 3, "{files:?}");
        for (path, mode) in &files {
            if path.ends_with("global_mgmt") {
                continue;
            }
            assert_eq!(mode & 0o022, 0, "{path} has mode {mode:o}");
            assert_eq!(mode & 0o007, 0, "{path} is open to others: {mode:o}");
        }
        eprintln!("modes: {files:?}");
    }
}
