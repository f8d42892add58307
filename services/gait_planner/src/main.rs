//! gait_planner process: SensorFrame/ContactState/Terrain/BodyState(k) -> JointCommand(k),
//! GaitState(k), and an MpcRequest every M ticks. Triggered by BodyState(k); the loop (and the
//! MPC timing) is `gait_planner::serve`.

use anyhow::{Context, Result};
use clap::Parser;
use gait_planner::{GaitPlanner, PlannerParams};
use robot::RobotParams;
use sd_runtime::{ServiceArgs, Shell};
use shm_types::ServiceId;

#[derive(Parser, Debug)]
#[command(about = "stairdog gait planner and leg controller process")]
struct Args {
    #[command(flatten)]
    shell: ServiceArgs,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("gait_planner: error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let args = Args::parse();
    let robot = load_robot(&args.shell)?;
    // --config, else the lookup order ($STAIRDOG_CONFIG_DIR, /etc/stairdog, the source tree).
    let path = args
        .shell
        .required_config("services/gait_planner/config/planner.toml")?;
    let params =
        PlannerParams::load(&path).with_context(|| format!("loading {}", path.display()))?;
    let limits = params.command_limits.clone();
    let mut planner = GaitPlanner::new(params, robot).context("setting up the planner")?;
    let mut shell = Shell::start(
        ServiceId::GaitPlanner,
        &args.shell,
        gait_planner::serve::BUDGET,
    )?;
    gait_planner::serve::serve(&mut shell, &mut planner, &limits, args.shell.clock)?;
    Ok(())
}

fn load_robot(args: &ServiceArgs) -> Result<RobotParams> {
    let path = args
        .robot_config
        .clone()
        .unwrap_or_else(robot::default_config_path);
    RobotParams::load(&path).with_context(|| format!("loading robot parameters {}", path.display()))
}
