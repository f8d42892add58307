//! estimator process: SensorFrame(k) + ContactState(k) + TerrainEstimate(k) (+ GaitState(k-1)
//! for stance phases) -> BodyState(k) with relative height. Triggered by ContactState(k); the
//! loop is `estimator::serve`.

use anyhow::{Context, Result};
use clap::Parser;
use estimator::{Estimator, EstimatorParams};
use robot::RobotParams;
use sd_runtime::{ServiceArgs, Shell};
use shm_types::ServiceId;

#[derive(Parser, Debug)]
#[command(about = "stairdog state estimator process (odometry with relative height)")]
struct Args {
    #[command(flatten)]
    shell: ServiceArgs,
}

fn main() {
    sd_runtime::service_main("estimator", run);
}

fn run() -> Result<()> {
    let args = Args::parse();
    let robot = RobotParams::load_or_shipped(args.shell.robot_config.as_deref())
        .context("loading the robot parameters")?;
    let config = args
        .shell
        .required_config("services/estimator/config/estimator.toml")?;
    let params =
        EstimatorParams::load(&config).with_context(|| format!("loading {}", config.display()))?;
    let mut core = Estimator::new(params, robot).context("setting up the estimator")?;
    let mut shell = Shell::start(ServiceId::Estimator, &args.shell, estimator::serve::BUDGET)?;
    estimator::serve::serve(&mut shell, &mut core)?;
    Ok(())
}
