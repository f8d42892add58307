//! `stairdog command`: a new operator command for a live run. It starts from the command in
//! force (only the options given change), is checked against the run's planner limits here,
//! sent to the supervisor on `stairdog/operator_request` and counts as done only when the
//! supervisor publishes it on `stairdog/operator_command` (it checks the limits again).

use crate::operator::{Limits, describe, same_command, walk_gait_named};
use crate::runfile::RunFile;
use anyhow::{Context, Result, bail};
use sd_runtime::{LatestPublisher, LatestSubscriber, Received, clock::now_ns, open_node};
use shm_types::{OperatorCommandV1, OperatorMode, Validate, topics};
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct CommandArgs {
    /// Prefix of the run (default: the newest live run).
    #[arg(long)]
    pub prefix: Option<String>,
    /// passive | stand | walk | stairs | stairs_up | stairs_down. A robot held down after a
    /// loss (`recover = "stay_down"`) stands up again on any command.
    #[arg(long)]
    pub mode: Option<String>,
    /// Forward speed, m/s (body frame).
    #[arg(long)]
    pub vx: Option<f64>,
    /// Sideways speed, m/s (body frame, left positive).
    #[arg(long)]
    pub vy: Option<f64>,
    /// Yaw rate, rad/s.
    #[arg(long)]
    pub wz: Option<f64>,
    /// Body height above the support plane, m.
    #[arg(long)]
    pub body_height: Option<f64>,
    /// Step height, m.
    #[arg(long)]
    pub step_height: Option<f64>,
    /// Walking gait: trot | slow_trot.
    #[arg(long)]
    pub gait: Option<String>,
    /// How long to wait for the supervisor to adopt the command, s.
    #[arg(long, default_value_t = 2.0)]
    pub timeout_s: f64,
}

/// The command in force with the options of `a` applied.
fn edited(a: &CommandArgs, mut c: OperatorCommandV1) -> Result<OperatorCommandV1> {
    if let Some(m) = &a.mode {
        let names: Vec<&str> = OperatorMode::ALL.iter().map(|m| m.config_name()).collect();
        c.mode = OperatorMode::from_config_name(m)
            .with_context(|| format!("--mode {m:?}: must be one of {}", names.join(", ")))?
            .as_u8();
    }
    if let Some(g) = &a.gait {
        c.walk_gait = walk_gait_named(g)
            .with_context(|| format!("--gait {g:?}: must be trot or slow_trot"))?
            .as_u8();
    }
    for (v, field) in [
        (a.vx, &mut c.vx_m_s),
        (a.vy, &mut c.vy_m_s),
        (a.wz, &mut c.wz_rad_s),
        (a.body_height, &mut c.body_height_m),
        (a.step_height, &mut c.step_height_m),
    ] {
        if let Some(v) = v {
            *field = v;
        }
    }
    Ok(c)
}

/// Refuses `c` outside the robot's range (with the limits, when the run names its planner
/// config) or malformed.
fn check(c: &OperatorCommandV1, limits: Option<&Limits>) -> Result<()> {
    if let Some(why) = limits.and_then(|l| l.refusal(c)) {
        bail!("command refused: {why}");
    }
    c.validate()
        .map_err(|e| anyhow::anyhow!("command refused: {e}"))
}

/// Waits until `sub` has a sample that `done` accepts, or `timeout`.
fn wait_for(
    sub: &mut LatestSubscriber<OperatorCommandV1>,
    timeout: Duration,
    mut each_100_ms: impl FnMut() -> Result<()>,
    done: impl Fn(&OperatorCommandV1) -> bool,
) -> Result<Option<OperatorCommandV1>> {
    let t0 = Instant::now();
    let mut last = None::<Instant>;
    while t0.elapsed() < timeout {
        if last.is_none_or(|t| t.elapsed() >= Duration::from_millis(100)) {
            each_100_ms()?;
            last = Some(Instant::now());
        }
        if let Received::New(c) = sub.receive()
            && done(&c)
        {
            return Ok(Some(c));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(None)
}

pub fn run(a: &CommandArgs) -> Result<()> {
    if !(a.timeout_s.is_finite() && a.timeout_s > 0.0 && a.timeout_s <= 60.0) {
        bail!("--timeout-s {}: must be in (0, 60] s", a.timeout_s);
    }
    let timeout = Duration::from_secs_f64(a.timeout_s);
    let runs = RunFile::list_live();
    let run = match &a.prefix {
        Some(p) => runs.into_iter().find(|r| &r.prefix == p),
        None => runs.into_iter().next_back(),
    };
    let Some(run) = run else {
        bail!("no live stairdog run found (start one with `stairdog up` or `stairdog sim`)")
    };
    let node = open_node(&run.prefix, "command")?;
    let mut current = LatestSubscriber::new(&node, &topics::OPERATOR_COMMAND)?;
    // The supervisor re-publishes the command in force every 100 ms.
    let now = wait_for(&mut current, timeout, || Ok(()), |_| true)?.with_context(|| {
        format!(
            "run {}: no operator command seen within {:.1} s (is its supervisor alive?)",
            run.prefix, a.timeout_s
        )
    })?;
    let wanted = edited(a, now)?;
    let limits = run.planner_config.clone().map(Limits::load).transpose()?;
    check(&wanted, limits.as_ref())?;
    let mut request = LatestPublisher::new(&node, &topics::OPERATOR_REQUEST)?;
    let sent_ns = now_ns();
    request.continue_after(sent_ns);
    // Adopted: the supervisor publishes it with the request's time as its source time.
    let adopted = wait_for(
        &mut current,
        timeout,
        || Ok(request.publish(wanted)?),
        |c| same_command(c, &wanted) && c.header.t_sensor_ns >= sent_ns,
    )?;
    match adopted {
        Some(c) => {
            println!("run {}: operator command now {}", run.prefix, describe(&c));
            Ok(())
        }
        None => bail!(
            "run {}: the supervisor did not adopt {} within {:.1} s (its log says why)",
            run.prefix,
            describe(&wanted),
            a.timeout_s
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;
    use shm_types::{GaitId, Zeroed};

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        a: CommandArgs,
    }

    fn args(v: &[&str]) -> CommandArgs {
        Cli::parse_from(std::iter::once("command").chain(v.iter().copied())).a
    }

    fn in_force() -> OperatorCommandV1 {
        let mut c = OperatorCommandV1::zeroed();
        c.mode = OperatorMode::Walk.as_u8();
        c.walk_gait = GaitId::Trot.as_u8();
        c.vx_m_s = 0.3;
        c.body_height_m = 0.25;
        c.step_height_m = 0.05;
        c
    }

    #[test]
    fn only_the_options_given_change_the_command_in_force() {
        let c = edited(&args(&["--mode", "stand", "--vy", "0.1"]), in_force()).unwrap();
        assert_eq!(c.mode, OperatorMode::Stand.as_u8());
        assert_eq!((c.vx_m_s, c.vy_m_s, c.body_height_m), (0.3, 0.1, 0.25));
        assert_eq!(c.walk_gait, GaitId::Trot.as_u8());
        let c = edited(&args(&["--gait", "slow_trot"]), in_force()).unwrap();
        assert_eq!(c.walk_gait, GaitId::SlowTrot.as_u8());
    }

    #[test]
    fn unknown_names_and_malformed_values_are_refused_naming_them() {
        let e = edited(&args(&["--mode", "run"]), in_force()).unwrap_err();
        assert!(
            format!("{e:#}").contains("--mode \"run\": must be one of passive"),
            "{e:#}"
        );
        let e = edited(&args(&["--gait", "gallop"]), in_force()).unwrap_err();
        assert!(format!("{e:#}").contains("trot or slow_trot"), "{e:#}");
        let nan = edited(&args(&["--vx", "NaN"]), in_force()).unwrap();
        let e = check(&nan, None).unwrap_err();
        assert!(format!("{e:#}").contains("vx_m_s"), "{e:#}");
    }
}
