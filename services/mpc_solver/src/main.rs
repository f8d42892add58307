//! mpc_solver process: answers each MpcRequest with an MpcSolution (clarabel convex MPC).
//! A failed or rejected solve is published as a status; the process keeps serving.

use anyhow::{Context, Result};
use clap::Parser;
use mpc_solver::wire::input_from_request;
use mpc_solver::{MpcOutput, MpcParams, MpcProblemInput, MpcSolver, MpcStatus};
use sd_runtime::{Flow, Received, ServiceArgs, Shell, Wake, clock::now_ns};
use shm_types::{MpcRequestV1, MpcSolutionV1, MpcStatusCode, ServiceId, Zeroed, topics};
use std::time::Duration;

/// Heartbeat counters of this service.
use shm_types::counters::mpc as counter;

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
    // Budget: the solve must fit in the MPC period (5 ticks at 100 Hz is the tightest we run).
    let mut shell = Shell::start(ServiceId::MpcSolver, &args.shell, Duration::from_millis(10))?;
    let mut requests = shell.subscriber(&topics::MPC_REQUEST)?;
    let mut solutions = shell.publisher(&topics::MPC_SOLUTION)?;
    let trigger = shell.trigger(&topics::MPC_REQUEST)?;
    let mut input = MpcProblemInput::standing(10, 0.03, 0.4, [0.0; 12]);
    let mut output = MpcOutput::default();
    let mut last_seq = 0u64;
    shell.run(&trigger, Duration::from_millis(100), |wake, stats| {
        if wake != Wake::Input {
            return Ok(Flow::Continue);
        }
        let req = match requests.receive() {
            Received::New(r) => r,
            Received::Nothing => return Ok(Flow::Continue),
            Received::Rejected(_) => {
                stats.rejected_inputs += 1;
                stats.counters[counter::REJECTED_REQUESTS] += 1;
                return Ok(Flow::Continue);
            }
        };
        // A restarted planner begins again at seq 1: only a forward jump counts as skipped.
        if last_seq != 0 && req.header.seq > last_seq + 1 {
            stats.counters[counter::SKIPPED_REQUESTS] += req.header.seq - last_seq - 1;
        }
        last_seq = req.header.seq;
        stats.slow_step(req.header.tick);
        input_from_request(&req, &mut input);
        let t0 = now_ns();
        let status = solver.solve(&input, &mut output);
        let solve_us = now_ns().saturating_sub(t0) as f64 / 1e3;
        stats.counters[counter::SOLVES] += 1;
        stats.counters[counter::LAST_ITERATIONS] = u64::from(output.iterations);
        if !status.is_usable() {
            stats.counters[counter::UNUSABLE] += 1;
        }
        let msg = to_solution(&req, &output, status, solve_us);
        solutions.publish(msg)?;
        Ok(Flow::Continue)
    })?;
    Ok(())
}

fn to_solution(
    req: &MpcRequestV1,
    out: &MpcOutput,
    status: MpcStatus,
    solve_us: f64,
) -> MpcSolutionV1 {
    let mut m = MpcSolutionV1::zeroed();
    m.header.tick = req.header.tick;
    m.header.t_sensor_ns = req.header.t_sensor_ns;
    m.request_seq = req.header.seq;
    m.status = match status {
        MpcStatus::Solved => MpcStatusCode::Solved,
        MpcStatus::AlmostSolved => MpcStatusCode::AlmostSolved,
        MpcStatus::MaxIterations => MpcStatusCode::MaxIterations,
        MpcStatus::Failed => MpcStatusCode::Failed,
        MpcStatus::RejectedInput(_) => MpcStatusCode::RejectedInput,
    }
    .as_u8();
    if status.is_usable() {
        m.forces_world_n = out.forces_world_n;
        m.predicted_x = out.predicted_x;
    }
    m.iterations = out.iterations;
    m.horizon = req.horizon;
    m.solve_time_us = solve_us;
    m
}
