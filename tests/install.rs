//! `scripts/install.sh` into a temporary root: binaries, the configuration with rewritten paths,
//! the configuration lookup order, and the systemd unit checked by `systemd-analyze verify`.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests may panic on broken setup

use stairdog::{repo_root, target_bin};
use std::path::{Path, PathBuf};
use std::process::Command;

struct Installed {
    base: PathBuf,
}

impl Installed {
    fn prefix(&self) -> PathBuf {
        self.base.join("usr")
    }
    fn etc(&self) -> PathBuf {
        self.base.join("etc/stairdog")
    }
    fn unit(&self) -> PathBuf {
        self.base.join("units/stairdog.service")
    }
}

impl Drop for Installed {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.base);
    }
}

/// Runs install.sh with the binaries of this test's profile into a fresh temporary root.
fn install(tag: &str) -> Installed {
    let base = std::env::temp_dir().join(format!("sd-install-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let i = Installed { base };
    run_install(&i);
    i
}

fn run_install(i: &Installed) {
    let bin_dir = target_bin("stairdog")
        .unwrap()
        .parent()
        .unwrap()
        .to_path_buf();
    let out = Command::new("bash")
        .arg(repo_root().join("scripts/install.sh"))
        .arg("--prefix")
        .arg(i.prefix())
        .arg("--etc")
        .arg(i.etc())
        .arg("--unit-dir")
        .arg(i.base.join("units"))
        .arg("--sysusers-dir")
        .arg(i.base.join("sysusers"))
        .arg("--udev-dir")
        .arg(i.base.join("udev"))
        .arg("--binaries")
        .arg(&bin_dir)
        .output()
        .expect("run install.sh");
    assert!(
        out.status.success(),
        "install.sh failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

fn stairdog_check(bin: &Path, env_dir: Option<&Path>) -> String {
    let mut c = Command::new(bin);
    c.args(["up", "--check"]).env_remove("STAIRDOG_CONFIG_DIR");
    if let Some(d) = env_dir {
        c.env("STAIRDOG_CONFIG_DIR", d);
    }
    let out = c.output().expect("stairdog up --check");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn install_puts_binaries_and_a_self_contained_configuration_in_place() {
    let i = install("cfg");
    for b in [
        "stairdog",
        "can_driver",
        "estimator",
        "contact_terrain",
        "gait_planner",
        "mpc_solver",
    ] {
        assert!(
            i.prefix().join("bin").join(b).is_file(),
            "{b} not installed"
        );
    }
    assert!(
        !i.prefix().join("bin/sim").exists(),
        "the simulator has no place on the robot"
    );
    let deployment = std::fs::read_to_string(i.etc().join("stairdog.toml")).unwrap();
    assert!(
        !deployment.contains("../"),
        "relative paths left:\n{deployment}"
    );
    let etc = i.etc().display().to_string();
    for f in [
        "robot.toml",
        "can_driver.toml",
        "estimator.toml",
        "contact_terrain.toml",
        "gait_planner.toml",
        "mpc_solver.toml",
    ] {
        assert!(
            deployment.contains(&format!("\"{etc}/{f}\"")),
            "{f} not named:\n{deployment}"
        );
        assert!(i.etc().join(f).is_file(), "{f} not installed");
    }
    // The lookup: $STAIRDOG_CONFIG_DIR first, else /etc/stairdog, else the source tree.
    let bin = i.prefix().join("bin/stairdog");
    let found = stairdog_check(&bin, Some(&i.etc()));
    assert!(
        found.starts_with(&format!("{etc}/stairdog.toml: valid, 5 services")),
        "{found}"
    );
    let empty = i.base.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let found = stairdog_check(&bin, Some(&empty));
    let system = Path::new("/etc/stairdog/stairdog.toml");
    let expect = if system.is_file() {
        system.display().to_string()
    } else {
        repo_root()
            .join("orchestrator/config/sim.toml")
            .display()
            .to_string()
    };
    assert!(
        found.contains(&expect) || found.contains("config/sim.toml: valid, 6 services"),
        "{found}"
    );
    // Installing again over an edited file keeps the edit as .old.
    let mpc = i.etc().join("mpc_solver.toml");
    std::fs::write(&mpc, "# edited\n").unwrap();
    run_install(&i);
    assert_eq!(
        std::fs::read_to_string(i.etc().join("mpc_solver.toml.old")).unwrap(),
        "# edited\n"
    );
}

#[test]
fn the_systemd_unit_passes_systemd_analyze_verify() {
    let i = install("unit");
    let unit = std::fs::read_to_string(i.unit()).unwrap();
    for key in [
        "Type=notify",
        "WatchdogSec=",
        "User=stairdog",
        "Group=stairdog",
        "CPUAffinity=",
        "LimitMEMLOCK=infinity",
        "LimitRTPRIO=",
    ] {
        assert!(unit.contains(key), "{key} missing:\n{unit}");
    }
    assert!(!unit.contains('@'), "placeholders left:\n{unit}");
    let Ok(out) = Command::new("systemd-analyze")
        .arg("verify")
        .arg(i.unit())
        .output()
    else {
        // .ci/run installs systemd; a developer machine may not have it.
        println!(
            "SKIPPED: systemd-analyze not found (apt-get install systemd), the unit is not verified"
        );
        return;
    };
    // systemd-analyze exits 0 on some bad values: any output is a finding.
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success() && text.trim().is_empty(),
        "systemd-analyze verify {}:\n{text}",
        i.unit().display()
    );
    // The user and group: systemd-sysusers creates them in a scratch root.
    let root = i.base.join("sysroot");
    std::fs::create_dir_all(root.join("etc")).unwrap();
    let out = Command::new("systemd-sysusers")
        .arg(format!("--root={}", root.display()))
        .arg(i.base.join("sysusers/stairdog.conf"))
        .output()
        .expect("systemd-sysusers comes with systemd");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let passwd = std::fs::read_to_string(root.join("etc/passwd")).unwrap();
    let group = std::fs::read_to_string(root.join("etc/group")).unwrap();
    assert!(
        passwd.lines().any(|l| l.starts_with("stairdog:")),
        "{passwd}"
    );
    assert!(group.lines().any(|l| l.starts_with("stairdog:")), "{group}");
}

#[test]
fn the_udev_rule_lets_the_service_group_hold_the_cpu_latency_limit() {
    let i = install("udev");
    // The same group may hold the CPU latency limit the deployment asks for.
    let rule = std::fs::read_to_string(i.base.join("udev/60-stairdog-cpu-latency.rules")).unwrap();
    let line = rule
        .lines()
        .find(|l| !l.trim_start().starts_with('#') && !l.trim().is_empty())
        .unwrap_or_else(|| panic!("no rule in:\n{rule}"));
    for part in [
        "KERNEL==\"cpu_dma_latency\"",
        "GROUP=\"stairdog\"",
        "MODE=\"0660\"",
    ] {
        assert!(line.contains(part), "{part} not in {line}");
    }
    // ... and the installed deployment asks for one (`stairdog up --check` in install.sh has
    // validated the file; here only that the key is set).
    let deployment = std::fs::read_to_string(i.etc().join("stairdog.toml")).unwrap();
    assert!(
        deployment
            .lines()
            .any(|l| l.trim_start().starts_with("cpu_latency_limit_us = ")),
        "no cpu_latency_limit_us in:\n{deployment}"
    );
}
