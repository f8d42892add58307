//! contact_terrain process: SensorFrame(k) + BodyState(k-1) + GaitState(k-1) -> TerrainEstimate(k),
//! ContactState(k). Triggered by SensorFrame(k); the loop is `contact_terrain::serve`.

use anyhow::{Context, Result};
use clap::Parser;
use contact_terrain::{ContactTerrain, ContactTerrainParams};
use robot::RobotParams;
use sd_runtime::{ServiceArgs, Shell};
use shm_types::ServiceId;

#[derive(Parser, Debug)]
#[command(about = "stairdog contact and terrain estimator process")]
struct Args {
    #[command(flatten)]
    shell: ServiceArgs,
}

fn main() {
    sd_runtime::service_main("contact_terrain", run);
}

fn run() -> Result<()> {
    let args = Args::parse();
    let robot = RobotParams::load_or_shipped(args.shell.robot_config.as_deref())
        .context("loading the robot parameters")?;
    let config = args
        .shell
        .required_config("services/contact_terrain/config/contact_terrain.toml")?;
    let params = ContactTerrainParams::load(&config)
        .with_context(|| format!("loading {}", config.display()))?;
    let mut core = ContactTerrain::new(params, robot).context("setting up contact_terrain")?;
    let mut shell = Shell::start(
        ServiceId::ContactTerrain,
        &args.shell,
        contact_terrain::serve::BUDGET,
    )?;
    contact_terrain::serve::serve(&mut shell, &mut core)?;
    Ok(())
}
