//! can_driver process: the 500 Hz clock on the robot. Each tick: motor replies -> SensorFrame(k);
//! JointCommand(k) (waited for until the tick's deadline) -> safety layer -> one motion frame per
//! motor. The loop is `can_driver::serve`; this file reads the configuration.

use anyhow::{Context, Result};
use can_driver::serve::{COMMAND_DEADLINE, serve};
use can_driver::{DriverConfig, DriverCore};
use clap::Parser;
use robot::RobotParams;
use sd_runtime::{ServiceArgs, Shell};
use shm_types::ServiceId;

#[derive(Parser, Debug)]
#[command(about = "stairdog CAN motor driver process")]
struct Args {
    #[command(flatten)]
    shell: ServiceArgs,
}

fn main() {
    sd_runtime::service_main("can_driver", run);
}

fn run() -> Result<()> {
    let args = Args::parse();
    let config = args
        .shell
        .required_config("services/can_driver/config/sim.toml")?;
    let cfg =
        DriverConfig::load(&config).with_context(|| format!("loading {}", config.display()))?;
    let robot = RobotParams::load_or_shipped(args.shell.robot_config.as_deref())
        .context("loading the robot parameters")?;
    cfg.validate_against_robot(&robot)
        .with_context(|| format!("{}: joint limits", config.display()))?;
    let kind = cfg.bus.kind;
    let interfaces = cfg.bus.interfaces.clone();
    let mut core = DriverCore::new(cfg).context("setting up the driver")?;
    let mut shell = Shell::start(ServiceId::CanDriver, &args.shell, COMMAND_DEADLINE)?;
    serve(&mut shell, &mut core, kind, &interfaces, args.shell.clock)?;
    Ok(())
}
