//! mpc_solver process: answers each MpcRequest with an MpcSolution (clarabel convex MPC).
//! A failed or rejected solve is published as a status; the process keeps serving. The loop is
//! `mpc_solver::serve`.

use anyhow::{Context, Result};
use clap::Parser;
use mpc_solver::{MpcParams, MpcSolver};
use sd_runtime::{ServiceArgs, Shell};
use shm_types::ServiceId;

#[derive(Parser, Debug)]
#[command(about = "stairdog convex MPC solver process")]
struct Args {
    #[command(flatten)]
    shell: ServiceArgs,
}

fn main() {
    sd_runtime::service_main("mpc_solver", run);
}

fn run() -> Result<()> {
    let args = Args::parse();
    let params = match &args.shell.config {
        Some(p) => MpcParams::load(p).with_context(|| format!("loading {}", p.display()))?,
        None => MpcParams::cyberdog2_defaults(),
    };
    let mut solver = MpcSolver::new(params).context("setting up the MPC")?;
    let mut shell = Shell::start(ServiceId::MpcSolver, &args.shell, mpc_solver::serve::BUDGET)?;
    mpc_solver::serve::serve(&mut shell, &mut solver)?;
    Ok(())
}
